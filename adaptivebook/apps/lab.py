"""The lab: reading a notebook's constants, checks on their own scale, claims gated on assumptions.

One concept: what a notebook needs so that every constant a student may change
either runs or says why, and so that what it prints at the end is true.

*Constants.* :func:`read` takes the notebook's namespace (``globals()``) and a
spec per constant (:func:`number`, :func:`integer`, :func:`numbers`,
:func:`choice`): a scalar where a list is expected is broadcast (``K = 2.0``
gives ``(2.0, 2.0)``), a string is read as a Python or YAML literal (``"[1, 2]"``,
what ``papermill -p`` passes), and anything else is refused in one
:class:`ParameterError` naming every constant that is wrong and why.

*Scale.* :func:`resolution` is the float resolution of a set of quantities
(a few units in the last place of the largest): a difference below it is
round-off, whatever the scale a check was written for. :func:`limit` is a
tolerance on a given scale floored at that resolution.

*Claims.* :class:`Checks` collects what a notebook says at its end: design
identities (always asserted), a theorem's claims (asserted only when the
theorem's assumptions hold; otherwise printed as measurements) and observations
(what the run shows, printed, never asserted). Its :meth:`Checks.finish` prints
one line per item and raises one ``AssertionError`` listing the claims that failed.

Examples
--------
>>> from adaptivebook.apps import lab
>>> ns = {"K": 2.0, "LAM": "0.5"}
>>> lab.read(ns, K=lab.numbers(size=2, positive=True), LAM=lab.number(positive=True))
{'K': (2.0, 2.0), 'LAM': 0.5}
>>> ns["K"]
(2.0, 2.0)
"""

from __future__ import annotations

import ast
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from ..core.validation import InputError

__all__ = ["ParameterError", "Spec", "number", "integer", "numbers", "rows", "choice", "read",
           "resolution", "limit", "dissipation_limit", "fmt", "Checks"]

#: units in the last place that a handful of float operations on a quantity can lose
ULPS = 64


class ParameterError(InputError):
    """A constant of a notebook's parameters cell has the wrong type or value (named)."""


def _literal(text: str):
    """A string constant read as a Python literal, else as YAML (papermill's ``-p`` / ``-y``)."""
    try:
        return ast.literal_eval(text.strip())
    except (ValueError, SyntaxError):
        pass
    try:
        import yaml
    except ImportError:  # pragma: no cover - PyYAML comes with Jupyter
        return text
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError:
        return text


def _real(value) -> float | None:
    """``value`` as a finite float, or None (bools are not numbers here)."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | float | np.number):
        return None
    v = float(value)
    return v if math.isfinite(v) else None


@dataclass(frozen=True)
class Spec:
    """What one constant must be (see :func:`number`, :func:`integer`, :func:`numbers`)."""

    form: str
    """``"number"``, ``"integer"``, ``"numbers"``, ``"choice"`` or ``"rows"``."""
    size: int | None = None
    """The number of entries of a list (``None``: any)."""
    positive: bool = False
    """Every value must be > 0."""
    nonnegative: bool = False
    """Every value must be >= 0."""
    negative: bool = False
    """Every value must be < 0."""
    low: float | None = None
    """Lowest value allowed (``None``: no bound)."""
    high: float | None = None
    """Highest value allowed (``None``: no bound)."""
    increasing: bool = False
    """A list must be strictly increasing."""
    none: bool = False
    """``None`` is accepted too."""
    options: tuple = ()
    """The values a ``"choice"`` accepts."""
    broadcast: bool = True
    """A single number is accepted for a list (repeated ``size`` times)."""
    why: str = ""
    """The reason for the rule, added to the error message."""

    def describe(self) -> str:
        """The expectation in words (for the error message)."""
        what = {"number": "a number", "integer": "an integer",
                "numbers": ("a number or " if self.broadcast else "")
                + ("a list of numbers" if self.size is None else f"a list of {self.size} numbers"),
                "choice": "one of " + ", ".join(repr(o) for o in self.options),
                "rows": f"a list of rows of {self.size} numbers"}[self.form]
        bounds = []
        if self.positive:
            bounds.append("> 0")
        if self.nonnegative:
            bounds.append(">= 0")
        if self.negative:
            bounds.append("< 0")
        if self.low is not None:
            bounds.append(f">= {self.low:g}")
        if self.high is not None:
            bounds.append(f"<= {self.high:g}")
        if bounds:
            what += (", each " if self.form == "numbers" else ", ") + " and ".join(bounds)
        if self.increasing:
            what += ", increasing"
        if self.none:
            what += " (or None)"
        return what

    def _bound(self, v: float) -> str | None:
        if self.positive and not v > 0:
            return f"{v:g} is not > 0"
        if self.nonnegative and not v >= 0:
            return f"{v:g} is negative"
        if self.negative and not v < 0:
            return f"{v:g} is not < 0"
        if self.low is not None and v < self.low:
            return f"{v:g} is below {self.low:g}"
        if self.high is not None and v > self.high:
            return f"{v:g} is above {self.high:g}"
        return None

    def parse(self, value):
        """The constant, normalised (tuple for lists); raises ``ValueError`` with the reason."""
        if isinstance(value, str) and self.form != "choice":
            value = _literal(value)
        if value is None:
            if self.none:
                return None
            raise ValueError("it is None")
        if self.form == "choice":
            if value not in self.options:
                raise ValueError(f"{value!r} is not one of them")
            return value
        if self.form in ("number", "integer"):
            v = _real(value)
            if v is None:
                raise ValueError(f"got {type(value).__name__} {value!r}, not a finite number")
            if self.form == "integer":
                if v != int(v):
                    raise ValueError(f"{value!r} is not a whole number")
                v = int(v)
            problem = self._bound(v)
            if problem:
                raise ValueError(problem)
            return v
        if self.form == "rows":
            if isinstance(value, str) or not isinstance(value, Sequence | np.ndarray) or not len(
                    value):
                raise ValueError(f"got {type(value).__name__} {value!r}")
            row = Spec("numbers", size=self.size, broadcast=False)
            out = []
            for i, r in enumerate(value):
                try:
                    out.append(row.parse(r))
                except ValueError as err:
                    raise ValueError(f"row {i}: {err}") from None
            return tuple(out)
        # numbers: a scalar is broadcast, a sequence is checked entry by entry
        if _real(value) is not None:
            if not self.broadcast:
                raise ValueError("got one number")
            items = [value] * (self.size or 1)
        elif isinstance(value, Sequence | np.ndarray) and not isinstance(value, str):
            items = list(np.asarray(value, dtype=object).ravel()) if isinstance(
                value, np.ndarray) else list(value)
        else:
            raise ValueError(f"got {type(value).__name__} {value!r}")
        if not items:
            raise ValueError("the list is empty")
        if self.size is not None and len(items) != self.size:
            raise ValueError(f"got {len(items)} entries")
        out = []
        for i, item in enumerate(items):
            if isinstance(item, str):  # papermill's YAML: "-p A '[1e-5, 1e-3]'" gives strings
                item = _literal(item)
            v = _real(item)
            if v is None:
                raise ValueError(f"entry {i} is {type(item).__name__} {item!r}, "
                                 "not a finite number")
            problem = self._bound(v)
            if problem:
                raise ValueError(f"entry {i}: {problem}")
            out.append(v)
        if self.increasing and any(b <= a for a, b in zip(out, out[1:])):
            raise ValueError(f"{out} is not increasing")
        return tuple(out)


def number(*, positive=False, nonnegative=False, negative=False, low=None, high=None,
           none=False, why="") -> Spec:
    """A real number (an int is accepted and returned as float).

    Examples
    --------
    >>> from adaptivebook.apps.lab import number
    >>> number(positive=True).parse(3)
    3.0
    """
    return Spec("number", positive=positive, nonnegative=nonnegative, negative=negative,
                low=low, high=high, none=none, why=why)


def integer(*, low=None, high=None, why="") -> Spec:
    """A whole number (``4.0`` is accepted as ``4``).

    Examples
    --------
    >>> from adaptivebook.apps.lab import integer
    >>> integer(low=2).parse(4.0)
    4
    """
    return Spec("integer", low=low, high=high, why=why)


def numbers(*, size=None, positive=False, nonnegative=False, low=None, high=None,
            increasing=False, broadcast=True, why="") -> Spec:
    """A tuple of real numbers; a single number is broadcast to ``size`` entries (or one).

    ``broadcast=False`` refuses a single number (where the entries mean different things).

    Examples
    --------
    >>> from adaptivebook.apps.lab import numbers
    >>> numbers(size=2).parse(1.5), numbers().parse(1e-4), numbers(increasing=True).parse("[1, 2]")
    ((1.5, 1.5), (0.0001,), (1.0, 2.0))
    """
    return Spec("numbers", size=size, positive=positive, nonnegative=nonnegative, low=low,
                high=high, increasing=increasing, broadcast=broadcast, why=why)


def rows(width: int, why="") -> Spec:
    """A list of rows of ``width`` numbers each (initial conditions, say).

    Examples
    --------
    >>> from adaptivebook.apps.lab import rows
    >>> rows(2).parse([[0.5, 0], (1, 3)])
    ((0.5, 0.0), (1.0, 3.0))
    """
    return Spec("rows", size=width, why=why)


def choice(*options, why="") -> Spec:
    """One of ``options`` (compared with ``==``).

    Examples
    --------
    >>> from adaptivebook.apps.lab import choice
    >>> choice("serial", "process").parse("serial")
    'serial'
    """
    return Spec("choice", options=tuple(options), why=why)


def read(namespace: dict, **specs: Spec) -> dict:
    """Check and normalise the constants ``specs`` names in ``namespace`` (in place).

    Every constant is checked; if any is wrong, one :class:`ParameterError`
    names each wrong constant, what it got and what it must be (and why, where
    the spec says). Returns the normalised values.

    Examples
    --------
    >>> from adaptivebook.apps import lab
    >>> lab.read({"K": [1, "a"], "TF": -1}, K=lab.numbers(size=2),
    ...          TF=lab.number(positive=True, why="the horizon"))  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    adaptivebook.apps.lab.ParameterError: parameters cell: K = [1, 'a']: entry 1 is str 'a', ...
    """
    out, problems = {}, []
    for name, spec in specs.items():
        if name not in namespace:
            problems.append(f"{name} is not defined (the parameters cell sets it)")
            continue
        value = namespace[name]
        try:
            out[name] = spec.parse(value)
        except ValueError as err:
            why = f" ({spec.why})" if spec.why else ""
            problems.append(f"{name} = {value!r}: {err}; expected {spec.describe()}{why}")
    if problems:
        raise ParameterError("parameters cell: " + "; ".join(problems))
    namespace.update(out)
    return out


def resolution(*quantities, ulps: int = ULPS) -> float:
    """The float resolution of ``quantities``: ``ulps`` units in the last place of the largest.

    A difference of quantities of this size below it is round-off: a check
    cannot tell it from zero.

    Examples
    --------
    >>> from adaptivebook.apps.lab import resolution
    >>> resolution([3.56e9, 1.0]) > 1e-6 > resolution(1.0)
    True
    """
    big = 0.0
    for q in quantities:
        a = np.abs(np.asarray(q, dtype=float))
        if a.size:
            finite = a[np.isfinite(a)]
            if finite.size:
                big = max(big, float(finite.max()))
    return ulps * float(np.finfo(float).eps) * big


def limit(rel: float, scale: float, *quantities, ulps: int = ULPS) -> float:
    """``rel * scale``, floored at the :func:`resolution` of ``quantities``.

    Examples
    --------
    >>> from adaptivebook.apps.lab import limit
    >>> limit(1e-6, 0.5, [3.56e9]) == limit(0.0, 0.0, [3.56e9]) > 1e-6 * 0.5
    True
    """
    return max(rel * abs(float(scale)), resolution(*quantities, ulps=ulps))


def dissipation_limit(dis, rel: float = 1e-6) -> float:
    """The largest dissipation margin that is not a violation (a ``Dissipation`` of the run).

    ``rel`` of what the run dissipates, floored at the float resolution of
    ``V`` and of the dissipated integral (``D`` is a difference of values of
    that size).

    Examples
    --------
    >>> from types import SimpleNamespace
    >>> from adaptivebook.apps.lab import dissipation_limit
    >>> d = SimpleNamespace(V=[3.56e9, 3.56e9], dissipated=0.52)
    >>> bool(dissipation_limit(d) > 1.2e-6 * 0.52)
    True
    """
    return limit(rel, dis.dissipated, dis.V, dis.dissipated)


def fmt(value, digits: int = 4) -> str:
    """A number, or a dict / list / tuple of them, printed with ``digits`` significant digits.

    numpy scalars print as plain numbers (not ``np.float64(...)``).

    Examples
    --------
    >>> import numpy as np
    >>> from adaptivebook.apps.lab import fmt
    >>> fmt({"AC": np.float64(0.123456), "Theorem1": (np.float64(2.0), 3)})
    '{AC: 0.1235, Theorem1: (2, 3)}'
    """
    if isinstance(value, Mapping):
        return "{" + ", ".join(f"{k}: {fmt(v, digits)}" for k, v in value.items()) + "}"
    if isinstance(value, list | tuple | np.ndarray):
        inner = ", ".join(fmt(v, digits) for v in value)
        return f"[{inner}]" if isinstance(value, list | np.ndarray) else f"({inner})"
    if isinstance(value, bool | np.bool_):
        return str(bool(value))
    if isinstance(value, int | float | np.number):
        return f"{float(value):.{digits}g}"
    return str(value)


@dataclass
class _Item:
    role: str  # "identity", "claim", "observation"
    what: str
    ok: bool
    detail: str


@dataclass
class Checks:
    """The end of a notebook: identities, claims gated on assumptions, observations.

    ``theorem`` names where the claims come from; ``assumptions`` maps each
    assumption to whether this run meets it (a bool, or ``(bool, detail)``). A
    claim is asserted only when every assumption holds; otherwise it is printed
    as a measurement and the summary says which assumption is broken.

    Examples
    --------
    >>> from adaptivebook.apps.lab import Checks
    >>> c = Checks("Theorem 1", {"Assumption 1": (False, "radius 0.5335 > DELTA = 0.5")})
    >>> c.claim("rate >= lambda", False, "rate 0.1, lambda 0.6")
    >>> c.observe("theta_hat far from the truth", True, "distance 26")
    >>> print(c.finish())  # doctest: +NORMALIZE_WHITESPACE
    not claimed (measured): rate >= lambda: no (rate 0.1, lambda 0.6)
    observed: theta_hat far from the truth (distance 26)
    Assumption 1 is broken (radius 0.5335 > DELTA = 0.5): Theorem 1 does not apply; its claims
    were measured, not asserted (1 of 1 would fail)
    """

    theorem: str
    """Where the claims come from (e.g. ``"Theorem 1"``)."""
    assumptions: Mapping = field(default_factory=dict)
    """Each assumption -> whether this run meets it (a bool, or ``(bool, detail)``)."""
    items: list = field(default_factory=list)
    """The identities, claims and observations recorded so far, in order."""

    def _assumption(self, name):
        v = self.assumptions[name]
        return (bool(v[0]), str(v[1])) if isinstance(v, tuple) else (bool(v), "")

    @property
    def broken(self) -> list:
        """The assumptions this run breaks, with their details."""
        return [(k, d) for k in self.assumptions for ok, d in [self._assumption(k)] if not ok]

    @property
    def applies(self) -> bool:
        """Whether every assumption holds (then the claims are asserted)."""
        return not self.broken

    def identity(self, what: str, ok, detail: str = "") -> None:
        """Something true whatever the constants (a design identity, a computation): asserted."""
        self.items.append(_Item("identity", what, bool(ok), detail))

    def claim(self, what: str, ok, detail: str = "") -> None:
        """A guarantee of the theorem: asserted only when its assumptions hold."""
        self.items.append(_Item("claim", what, bool(ok), detail))

    def observe(self, what: str, ok, detail: str = "") -> None:
        """What this run shows (not a guarantee): printed, never asserted."""
        self.items.append(_Item("observation", what, bool(ok), detail))

    def failures(self) -> list:
        """The items that are asserted and fail."""
        return [i for i in self.items
                if not i.ok and (i.role == "identity" or (i.role == "claim" and self.applies))]

    def lines(self) -> list:
        """One line per item."""
        out = []
        for i in self.items:
            d = f" ({i.detail})" if i.detail else ""
            if i.role == "observation":
                out.append(("observed: " if i.ok else "not observed on this run: ") + i.what + d)
            elif i.role == "claim" and not self.applies:
                out.append(f"not claimed (measured): {i.what}: {'yes' if i.ok else 'no'}{d}")
            else:
                out.append(("holds: " if i.ok else "FAILS: ") + i.what + d)
        return out

    def summary(self) -> str:
        """The last line: what was asserted, or why the theorem's claims were not."""
        claims = [i for i in self.items if i.role == "claim"]
        if not self.applies:
            broken = "; ".join(k + " is broken" + (f" ({d})" if d else "") for k, d in self.broken)
            bad = sum(not i.ok for i in claims)
            return (f"{broken}: {self.theorem} does not apply; its claims were "
                    f"measured, not asserted ({bad} of {len(claims)} would fail)")
        fails = self.failures()
        if fails:
            return f"{len(fails)} assertion(s) FAILED: " + "; ".join(
                i.what + (f" ({i.detail})" if i.detail else "") for i in fails)
        n = sum(i.role != "observation" for i in self.items)
        return f"all assertions passed ({n}: the identities and the claims of {self.theorem})"

    def finish(self) -> str:
        """The report (returned); raises ``AssertionError`` when an asserted item fails."""
        text = "\n".join(self.lines() + [self.summary()])
        if self.failures():
            raise AssertionError(text)
        return text
