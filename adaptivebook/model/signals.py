r"""Time-varying parameters theta(t) and b(t) that know their discontinuities.

The paper allows theta(t) to be only *piecewise continuous* (Assumption 1):
fast, even switching, variations around an unknown constant. The simulator
must stop and restart the solver at every jump, and the design must know the
radius :math:`\delta` of the variation. A :class:`Signal` provides both.

Notation: ``delta`` is the paper's known radius :math:`\delta_{\Delta_\theta}`: the
largest distance :math:`|\theta(t)-\ell_\theta|` between the parameter and a
constant :math:`\ell_\theta` (the "congealed" value).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from ..core import validation as _validation
from ..core.validation import InputError, InputTypeError

__all__ = [
    "ImmutableSignalError",
    "Signal",
    "Constant",
    "Switching",
    "Custom",
    "BreakpointWarning",
    "wingrock_b",
    "square_wave_breakpoints",
]


def _finite_vector(value, name: str) -> np.ndarray:
    if value is None or isinstance(value, (str, bytes)):
        raise InputTypeError(f"{name} must be a number or a 1-D sequence of numbers, "
                             f"got {value!r}")
    try:
        raw = np.asarray(value)
    except ValueError as err:  # ragged
        raise InputError(f"{name} must be a scalar or a 1-D sequence, got {value!r} "
                         f"({err})") from None
    if np.iscomplexobj(raw):
        raise InputTypeError(f"{name} must be real, got {raw.tolist()} (the imaginary part "
                             "would be dropped)")
    try:
        arr = np.atleast_1d(raw.astype(float))
    except (TypeError, ValueError):
        raise InputTypeError(f"{name} must be a number or a 1-D sequence of numbers, "
                             f"got {value!r}") from None
    if arr.ndim != 1:
        raise InputError(f"{name} must be a scalar or a 1-D sequence, got shape {arr.shape}")
    if arr.size == 0:
        raise InputError(f"{name} must have at least one entry")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name} must be finite, got {arr.tolist()}")
    return arr


def _finite_scalar(value, name: str) -> float:
    arr = _finite_vector(value, name)
    if arr.size != 1:
        raise InputError(f"{name} must be a scalar, got {arr.size} entries")
    return float(arr[0])


def checked_value(value, t: float, name: str, dim: int) -> np.ndarray:
    """The value a signal returned at ``t``, checked: real, finite, of shape ``(dim,)``.

    Examples
    --------
    >>> from adaptivebook.model.signals import checked_value
    >>> checked_value([1.0, 2.0, 3.0], 0.5, "theta", 2)
    Traceback (most recent call last):
    ...
    adaptivebook.core.validation.InputError: theta(t) returned shape (3,) at t = 0.5, expected (2,)
    """
    if value is None:
        raise InputTypeError(f"{name}(t) returned None at t = {t:.9g}, expected shape ({dim},)")
    try:
        raw = np.asarray(value)
    except ValueError as err:
        raise InputError(f"{name}(t) returned {value!r} at t = {t:.9g}: {err}") from None
    if np.iscomplexobj(raw):
        raise InputTypeError(f"{name}(t) returned the complex {raw.tolist()} at t = {t:.9g}: "
                             "the parameters of (1) are real")
    try:
        arr = np.atleast_1d(raw.astype(float))
    except (TypeError, ValueError):
        raise InputTypeError(
            f"{name}(t) returned {value!r} at t = {t:.9g}, expected numbers") from None
    if arr.shape != (dim,):
        raise InputError(
            f"{name}(t) returned shape {arr.shape} at t = {t:.9g}, expected ({dim},)")
    if not np.all(np.isfinite(arr)):
        what = "NaN" if np.isnan(arr).any() else "infinite"
        shown = f"{arr[0]}" if dim == 1 else f"{arr.tolist()}"
        raise InputError(f"{name}(t) is {what} at t = {t:.9g} ({shown})")
    return arr


def _count_square_wave_jumps(omega: float, t0: float, tf: float, phase: float = 0.0) -> int:
    """``len(square_wave_breakpoints(...))`` without listing them (exact up to the ends)."""
    if omega == 0 or tf <= t0:
        return 0
    w = abs(omega)
    ph = phase if omega > 0 else -phase
    # zeros at t = (k pi - ph)/w: k in ((w t0 + ph)/pi, (w tf + ph)/pi)
    lo, hi = (w * t0 + ph) / math.pi, (w * tf + ph) / math.pi
    return max(0, math.ceil(hi) - math.floor(lo) - 1)


def square_wave_breakpoints(omega: float, t0: float, tf: float, phase: float = 0.0) -> list[float]:
    r"""Instants in (t0, tf) where :math:`\operatorname{sgn}(\sin(\omega t+\mathrm{phase}))` jumps.

    Examples
    --------
    >>> from adaptivebook.model.signals import square_wave_breakpoints
    >>> [round(t, 4) for t in square_wave_breakpoints(3.0, 0.0, 2.5)]
    [1.0472, 2.0944]
    """
    if omega == 0:
        return []
    # sin(omega t + phase) = sgn(omega) sin(|omega| t + phase sgn(omega)): zeros at
    # t = (k pi - phase sgn(omega)) / |omega|
    w = abs(omega)
    ph = phase if omega > 0 else -phase
    k = math.floor((w * t0 + ph) / math.pi)
    out = []
    while True:
        t = (k * math.pi - ph) / w
        if t >= tf:
            break
        if t > t0:
            out.append(t)
        k += 1
        if len(out) > 10_000_000:  # pragma: no cover - guard
            raise InputError("more than 10 000 000 jumps of sgn(sin(omega t)): omega is too large "
                             "for this horizon (see adaptivebook.core.validation.check_segments)")
    return out


class ImmutableSignalError(InputTypeError, AttributeError):
    """A change to a signal after it was built (an ``AttributeError`` and an ``InputError``)."""


class _Immutable(type):
    """Signals are immutable once built: their public attributes are fixed after ``__init__``."""

    def __call__(cls, *args, **kwargs):
        obj = super().__call__(*args, **kwargs)
        for v in vars(obj).values():
            if isinstance(v, np.ndarray):
                v.flags.writeable = False
        object.__setattr__(obj, "_built", True)
        return obj


class Signal(metaclass=_Immutable):
    """A known-to-the-simulator, unknown-to-the-controller parameter signal.

    Subclasses implement :meth:`__call__` (value at ``t``, an array of shape
    ``(dim,)``) and :meth:`breakpoints`. ``nominal`` is the constant around
    which the signal varies (the natural ``ell`` of congelation of variables).

    A signal is immutable once built: setting ``nominal``, ``relative``,
    ``omega`` ... afterwards (or writing into their arrays) raises, since the
    simulation, the checks and the design read them at different moments
    (a change would be seen by some and not others). Build a new signal
    instead. Only ``label``, the name in messages, may be set later.

    Examples
    --------
    >>> from adaptivebook.model.signals import Constant
    >>> theta = Constant([1.0, -2.0])
    >>> theta(3.0).tolist()
    [1.0, -2.0]
    """

    nominal: np.ndarray
    #: the name used in messages ("theta", "b"); set by the plant that uses the signal
    label: str | None = None

    def __setattr__(self, name, value):
        if self.__dict__.get("_built") and not name.startswith("_") and name != "label":
            raise ImmutableSignalError(
                f"{type(self).__name__}.{name} cannot be changed after the signal is built: "
                "the simulation, the assumption checks and the design read it at different "
                f"moments, so a change would reach some of them only; build a new "
                f"{type(self).__name__}(...) instead")
        object.__setattr__(self, name, value)

    def __delattr__(self, name):
        if self.__dict__.get("_built") and not name.startswith("_"):
            raise ImmutableSignalError(f"{type(self).__name__}.{name} cannot be deleted after "
                                       "the signal is built (build a new one instead)")
        object.__delattr__(self, name)

    def gain(self) -> Signal:
        """This signal in the role of the plant's control gain :math:`b(t)`.

        Called by :meth:`~adaptivebook.model.systems.StrictFeedback.plant`: the
        plant says which signal is ``b``, whatever its ``label`` or ``nominal``.
        The library's closed-form signals are checked exactly before a run and
        are returned as they are; a :class:`Custom` one returns a copy whose
        every value the solver reads is sign-checked.
        """
        return self

    @property
    def _name(self) -> str:
        return self.label or "signal"

    @property
    def dim(self) -> int:
        return int(self.nominal.size)

    def __call__(self, t: float) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def breakpoints(self, t0: float, tf: float) -> list[float]:
        """Discontinuity instants strictly inside ``(t0, tf)``."""
        return []

    def n_breakpoints(self, t0: float, tf: float) -> int:
        """How many jumps in ``(t0, tf)``, without listing them when the rate is known."""
        return len(self.breakpoints(t0, tf))

    def value(self, t: float) -> float:
        """The value of a scalar signal as a float (the simulator's fast path)."""
        return float(self(t)[0])

    def segment_numbers(self, ta: float, tb: float) -> np.ndarray | None:
        """The numbers that fix the signal on a segment ``(ta, tb)`` between its jumps.

        With :meth:`segment_sx` they give the signal as an expression of ``t``
        on the segment (the compiled back end of the simulator integrates it
        without calling Python). ``None``: the signal has no such expression
        (a :class:`Custom` function).
        """
        return None

    def segment_sx(self, t, z) -> list | None:
        """The signal on a segment as CasADi expressions of ``t`` and its numbers ``z``.

        Examples
        --------
        >>> from adaptivebook.model.signals import Switching
        >>> import casadi as ca
        >>> th = Switching([2.0], relative=0.5, omega=1.0)
        >>> z = th.segment_numbers(0.0, 1.0)
        >>> t = ca.SX.sym("t")
        >>> float(ca.Function("f", [t], th.segment_sx(t, z))(0.5)), float(th(0.5)[0])
        (3.0, 3.0)
        """
        return None

    def sample_grid(self, t0: float, tf: float, n: int = 4001) -> np.ndarray:
        """Times on which to evaluate the signal, both sides of each jump."""
        ts = [np.linspace(t0, tf, n)]
        eps = 1e-9 * max(1.0, abs(tf))
        for tb in self.breakpoints(t0, tf):
            ts.append(np.array([tb - eps, tb + eps]))
        return np.unique(np.concatenate(ts))

    def values(self, times) -> np.ndarray:
        """Values at many times, shape ``(dim, len(times))``."""
        return np.column_stack([checked_value(self(float(t)), float(t), self._name, self.dim)
                                for t in np.atleast_1d(times)])

    def __getstate__(self):  # the kept samples are rebuilt, not pickled
        return {k: v for k, v in self.__dict__.items() if k != "_window_values"}

    #: whether the samples of a window may be kept (a signal of the library is immutable and
    #: pure; a Custom function of yours is called afresh every time)
    _keep_samples = True

    def _grid_values(self, t0: float, tf: float) -> np.ndarray:
        """:meth:`values` on :meth:`sample_grid` of ``[t0, tf]``, kept for the last windows
        (the checks of closed_loop, simulate and dissipation ask the same windows)."""
        if not self._keep_samples:
            return self.values(self.sample_grid(t0, tf))
        memo = self.__dict__.get("_window_values")
        if memo is None:
            memo = {}
            object.__setattr__(self, "_window_values", memo)
        key = (float(t0), float(tf))
        if key not in memo:
            if len(memo) >= 8:
                memo.pop(next(iter(memo)))
            vals = self.values(self.sample_grid(t0, tf))
            vals.setflags(write=False)
            memo[key] = vals
        return memo[key]

    def radius(self, center=None, t0: float = 0.0, tf: float = 20.0) -> float:
        r"""Largest :math:`|s(t) - \mathrm{center}|` (Euclidean) over ``[t0, tf]``, sampled.

        With ``center=None`` the nominal value is used. Compare the result with
        the design constant ``delta`` (Assumption 1).
        """
        c = self.nominal if center is None else _finite_vector(center, "center")
        vals = self._grid_values(t0, tf)
        return float(np.max(np.linalg.norm(vals - c[:, None], axis=0)))

    def min_abs(self, t0: float = 0.0, tf: float = 20.0) -> float:
        r"""Smallest :math:`|s(t)|` over ``[t0, tf]`` (scalar signals; Assumption 2)."""
        vals = self._grid_values(t0, tf)
        return float(np.min(np.abs(vals)))

    def closest_to_zero(self, t0: float = 0.0, tf: float = 20.0) -> float:
        r"""The value of smallest magnitude over ``[t0, tf]`` (scalar signals).

        For b(t) with a fixed sign this is the congealed ``ell_b`` that makes
        :math:`\Delta_b \hat\rho \ge 0` in the proof of Theorem 1.
        """
        vals = self._grid_values(t0, tf)[0]
        return float(vals[np.argmin(np.abs(vals))])

    def sign(self, t0: float = 0.0, tf: float = 20.0) -> int:
        """The control direction: +1 or -1 if the sign never changes, else 0."""
        vals = self._grid_values(t0, tf)[0]
        if np.all(vals > 0):
            return 1
        if np.all(vals < 0):
            return -1
        return 0

    def __repr__(self) -> str:
        return f"{type(self).__name__}(nominal={self.nominal.tolist()})"


class Constant(Signal):
    """A constant parameter (Section III-A).

    Examples
    --------
    >>> from adaptivebook.model.signals import Constant
    >>> Constant(2.0)(0.0).tolist()
    [2.0]
    """

    def __init__(self, value):
        self.nominal = _finite_vector(value, "value")

    def __call__(self, t: float) -> np.ndarray:
        return self.nominal.copy()

    def values(self, times) -> np.ndarray:
        """The value at many times, one column per time."""
        n = np.atleast_1d(times).size
        return np.repeat(self.nominal[:, None], n, axis=1)

    def segment_numbers(self, ta: float, tb: float) -> np.ndarray:
        """The value itself: a constant is fixed by its value on any segment."""
        return self.nominal.copy()

    def segment_sx(self, t, z) -> list:
        """The signal on a segment: its numbers ``z`` (the value)."""
        return [z[i] for i in range(self.dim)]

    def radius(self, center=None, t0: float = 0.0, tf: float = 20.0) -> float:
        """The distance of the value from ``center`` (0 when ``center`` is ``None``)."""
        c = self.nominal if center is None else _finite_vector(center, "center")
        return float(np.linalg.norm(self.nominal - c))


class Switching(Signal):
    r"""A switching parameter, elementwise: nominal value, relative jump, sign of a sine.

    .. math::

        \mathrm{nominal} \cdot (1 + \mathrm{relative} \cdot
        \operatorname{sgn}(\sin(\omega t + \mathrm{phase})))

    The Section V parameter: :math:`\theta_i(t) = \theta_i (1 + 0.02 \operatorname{sgn}(\sin 3t))`.
    It jumps every :math:`\pi / \omega` seconds.

    Parameters
    ----------
    nominal : array_like
        The constant part.
    relative : float or array_like
        Relative amplitude of the switching (0.02 for +-2 %).
    omega : float
        Angular frequency of the square wave, rad/s.
    phase : float
        Phase of the square wave, rad.

    Examples
    --------
    >>> from adaptivebook.model.signals import Switching
    >>> th = Switching([-26.6667, 0.67485], relative=0.02, omega=3.0)
    >>> th(0.5).round(4).tolist()
    [-27.2, 0.6883]
    >>> round(th.radius(), 4)
    0.5335
    """

    def __init__(self, nominal, relative=0.02, omega: float = 3.0, phase: float = 0.0):
        self.nominal = _finite_vector(nominal, "nominal")
        rel = _finite_vector(relative, "relative")
        try:
            self.relative = np.broadcast_to(rel, self.nominal.shape).copy()
        except ValueError:
            raise InputError(f"relative has {rel.size} entries, nominal has "
                             f"{self.nominal.size}: give one amplitude or one per entry") from None
        self.omega = _finite_scalar(omega, "omega")
        self.phase = _finite_scalar(phase, "phase")
        with np.errstate(over="ignore", invalid="ignore"):
            up, down = self.nominal * (1.0 + self.relative), self.nominal * (1.0 - self.relative)
            r = max(np.linalg.norm(up - self.nominal), np.linalg.norm(down - self.nominal))
        if not (np.all(np.isfinite(up)) and np.all(np.isfinite(down)) and math.isfinite(r)):
            raise InputError(
                f"relative={rel.tolist()} makes the levels nominal * (1 +- relative) = "
                f"{up.tolist()}, {down.tolist()} with radius {r:g}: too large for float64 "
                "(theta(t) and its radius delta must stay finite, Assumption 1)")
        self._levels = {1.0: up, 0.0: self.nominal.copy(), -1.0: down}
        for v in self._levels.values():
            v.flags.writeable = False

    def __call__(self, t: float) -> np.ndarray:
        sn = math.sin(self.omega * t + self.phase)
        return self._levels[1.0 if sn > 0 else (-1.0 if sn < 0 else 0.0)]

    def values(self, times) -> np.ndarray:
        """All samples in one numpy pass (the levels of :meth:`__call__`)."""
        sq = np.sign(np.sin(self.omega * np.atleast_1d(np.asarray(times, float)) + self.phase))
        return self.nominal[:, None] * (1.0 + self.relative[:, None] * sq[None, :])

    def breakpoints(self, t0: float, tf: float) -> list[float]:
        """The jump instants strictly inside ``(t0, tf)``."""
        return square_wave_breakpoints(self.omega, t0, tf, self.phase)

    def n_breakpoints(self, t0: float, tf: float) -> int:
        """How many jumps in ``(t0, tf)``, counted without listing them."""
        return _count_square_wave_jumps(self.omega, t0, tf, self.phase)

    def segment_numbers(self, ta: float, tb: float) -> np.ndarray:
        """The level on ``(ta, tb)`` (constant between jumps): its value at the midpoint."""
        return np.array(self(0.5 * (ta + tb)), float)

    def segment_sx(self, t, z) -> list:
        """The signal on a segment: its numbers ``z`` (the level)."""
        return [z[i] for i in range(self.dim)]

    def radius(self, center=None, t0: float = 0.0, tf: float = 20.0) -> float:
        """The larger distance of the two levels from ``center`` (the nominal value by default)."""
        c = self.nominal if center is None else _finite_vector(center, "center")
        up = self.nominal * (1 + self.relative)
        down = self.nominal * (1 - self.relative)
        return float(max(np.linalg.norm(up - c), np.linalg.norm(down - c)))


class BreakpointWarning(UserWarning):
    """A :class:`Custom` signal jumps where it declares no breakpoint (found by sampling)."""


#: how many undeclared jumps a warning lists
_JUMPS_SHOWN = 3


class Custom(Signal):
    r"""Any function of time, with its jump instants and nominal value given.

    The solver sees a signal only where it evaluates it, at its own steps;
    the declared ``breakpoints`` are where it stops and restarts. A jump, a
    NaN window or a sign flip of :math:`b(t)` narrower than the solver's steps and
    not declared passes unnoticed. So:

    * declare every jump with ``breakpoints`` (the solver restarts there);
      more than :data:`~adaptivebook.core.validation.MAX_SEGMENTS` in the run's
      span are refused at once (a ``SegmentBudgetError`` with the count), as
      for any signal;
    * a Custom signal without ``breakpoints`` that jumps on the checks' sample
      grid (``closed_loop`` and ``simulate`` sample theta(t) and b(t) on 4001
      points and both sides of each declared jump) gets a
      :class:`BreakpointWarning` saying where (located by bisection);
    * during a run, a scalar :math:`b(t)` whose value has the sign opposite to its
      ``nominal`` (or is 0) at a point the solver evaluates is an ``InputError``
      naming the time and Assumptions 2-3; a NaN is one too (as everywhere).

    Parameters
    ----------
    func : callable
        ``func(t)`` returning a scalar or a 1-D array.
    nominal : array_like
        The constant around which it varies.
    breakpoints : callable, optional
        ``breakpoints(t0, tf)`` returning the jump instants in ``(t0, tf)``.

    Examples
    --------
    >>> from adaptivebook.model.signals import Custom
    >>> import math
    >>> b = Custom(lambda t: 1.0 + 0.1 * math.cos(t), nominal=1.0)
    >>> round(float(b(0.0)[0]), 3)
    1.1
    """

    _keep_samples = False  # your function, called afresh every time

    def __init__(self, func: Callable, nominal, breakpoints: Callable | None = None,
                 label: str | None = None):
        if not callable(func):
            raise InputTypeError(f"func must be a callable f(t), got {func!r}")
        if breakpoints is not None and not callable(breakpoints):
            raise InputTypeError(
                f"breakpoints must be a callable breakpoints(t0, tf), got {breakpoints!r}")
        self.func = func
        self.nominal = _finite_vector(nominal, "nominal")
        self._breakpoints = breakpoints
        self.label = label
        self._jumps_warned = False
        self._gain_sign = None  # set on the copy that plays the plant's b (gain())
        try:  # a function of the wrong shape fails here, not mid-run
            self._value0 = self(0.0)
        except InputError as err:
            raise type(err)(f"{err} (the shape of nominal)") from None

    def gain(self) -> Custom:
        """A copy in the role of the plant's :math:`b(t)`: every value read is sign-checked.

        The sign to keep is that of ``nominal``, or, for a ``nominal`` of 0, that
        of :math:`b(0)` (a :math:`b(t)` that is 0 there too breaks Assumption 2
        at once). The label does not matter: the plant says which signal is b.

        Examples
        --------
        >>> from adaptivebook.model.signals import Custom
        >>> b = Custom(lambda t: -2.0 if t < 1 else 2.0, nominal=0.0, label="gain").gain()
        >>> b.value(0.5)
        -2.0
        >>> b.value(1.5)  # doctest: +ELLIPSIS
        Traceback (most recent call last):
        ...
        adaptivebook.core.validation.InputError: b(t) (the signal labelled 'gain') = 2 at ...
        """
        if self._gain_sign is not None or self.nominal.size != 1:
            return self
        import copy

        g = copy.copy(self)
        ref = float(self.nominal[0]) or float(self._value0[0])
        g._gain_sign = 0 if ref == 0 else (1 if ref > 0 else -1)
        return g

    @property
    def _name(self) -> str:
        return self.label or "func"

    def __call__(self, t: float) -> np.ndarray:
        return checked_value(self.func(t), t, self._name, self.nominal.size)

    def value(self, t: float) -> float:
        r"""The value at ``t`` as the simulator reads it: for :math:`b(t)`, its sign is checked."""
        v = float(self(t)[0])
        s0 = self._gain_sign
        if s0 is None and self.label == "b" and self.nominal.size == 1 and self.nominal[0]:
            s0 = 1 if self.nominal[0] > 0 else -1  # a b(t) used outside a plant
        if s0 is not None and not (v * s0 > 0 if s0 else v != 0):
            named = "" if self.label in (None, "b") else f" (the signal labelled {self.label!r})"
            nom = float(self.nominal[0])
            ref = ("it must not vanish" if not s0 else f"its nominal value is {nom:g}" if nom
                   else f"its nominal value is 0 and b(0) = {self._value0[0]:g}")
            raise InputError(
                f"b(t){named} = {v:g} at t = {t:.9g} s, but {ref}: b(t) "
                "changes sign or vanishes there (Assumptions 2-3 need b(t) bounded away "
                "from zero with a fixed sign). The solver met it at one of its own steps; "
                "the checks before the run (closed_loop, simulate; none with "
                "check_assumptions=False) sample b(t) on a grid and did not see it, so the "
                "change is narrower than that grid: declare it with breakpoints= (the "
                "solver then restarts there and the checks sample both sides)")
        return v

    def breakpoints(self, t0: float, tf: float) -> list[float]:
        """The declared jump instants strictly inside ``(t0, tf)``, checked and sorted."""
        if self._breakpoints is None:
            return []
        limit = _validation.MAX_SEGMENTS
        raw = self._breakpoints(t0, tf)
        if raw is None or isinstance(raw, (str, bytes)) or not hasattr(raw, "__iter__") or (
                isinstance(raw, np.ndarray) and raw.ndim != 1):
            raise InputTypeError(
                f"breakpoints({t0:g}, {tf:g}) returned {raw!r}: it must return the jump "
                "instants in (t0, tf) as a list (or 1-D array) of numbers ([] when there are "
                "none)")
        if hasattr(raw, "__len__"):
            count, more = len(raw), False
        else:  # an iterator: read no more than the budget allows
            import itertools

            raw = list(itertools.islice(raw, limit + 1))
            count, more = len(raw), len(raw) > limit
        if count > limit:
            name = self.label or "a Custom signal"
            sec = _validation.SEGMENT_COST[0] * count
            raise _validation.SegmentBudgetError(
                f"{name}: breakpoints({t0:g}, {tf:g}) declares {'more than ' if more else ''}"
                f"{limit if more else count} jumps, past the segment budget of {limit} solver "
                f"restarts (validation.MAX_SEGMENTS; about {_validation.format_duration(sec)} at "
                f"{_validation.SEGMENT_COST[0] * 1e3:g} ms per segment): refused before any "
                "work. Declare only the jumps the solver must see, or shorten the horizon")
        pts = _finite_vector(list(raw) or [t0], "breakpoints(t0, tf)")
        return sorted(float(t) for t in pts if t0 < t < tf)

    def values(self, times) -> np.ndarray:
        """Values at many times; on a sample grid, a jump not declared is warned about."""
        T = np.atleast_1d(np.asarray(times, float))
        vals = super().values(T)
        if self._breakpoints is None and not self._jumps_warned and T.size >= 100:
            self._jumps_warned = True
            jumps = self._undeclared_jumps(T, vals)
            import warnings

            h = float(np.max(np.diff(T))) if T.size > 1 else 0.0
            blind = (f"the checks sample it on {T.size} points of [{T[0]:g}, {T[-1]:g}] s "
                     f"(spacing {h:.3g} s) and the solver only at its own steps, so a jump, a "
                     f"NaN window or a sign flip narrower than that passes unnoticed")
            if jumps:
                shown = ", ".join(f"{t:.9g}" for t in jumps[:_JUMPS_SHOWN])
                msg = (f"{self._name}(t) jumps at t = {shown} s"
                       f"{' and more' if len(jumps) > _JUMPS_SHOWN else ''} (found on the "
                       "sample grid and located by bisection), but this Custom signal declares "
                       "no breakpoints: the solver will not restart there and may step across "
                       f"it; {blind}. Declare them: Custom(func, nominal, "
                       "breakpoints=lambda t0, tf: [...])")
            else:
                msg = (f"{self._name}(t) is a Custom signal without declared breakpoints: "
                       f"{blind}. Declare its jumps with breakpoints=lambda t0, tf: [...], or "
                       "breakpoints=lambda t0, tf: [] when it has none (that also silences "
                       "this warning)")
            warnings.warn(msg, BreakpointWarning, stacklevel=3)
        return vals

    def _undeclared_jumps(self, T, vals) -> list[float]:
        """Instants where neighbouring samples differ far more than their neighbours do and
        the difference stays when bisected down to round-off: jumps, not steep slopes."""
        if T.size < 3 or np.any(np.diff(T) <= 0):
            return []
        d = np.linalg.norm(np.diff(vals, axis=1), axis=0)
        scale = max(float(np.max(np.abs(vals))), 1e-300)
        left = np.concatenate([[0.0], d[:-1]])
        right = np.concatenate([d[1:], [0.0]])
        cand = np.flatnonzero((d > 1e-9 * scale) & (d > 10.0 * np.minimum(left, right)))
        found = []
        for i in cand[:20]:
            a, b = float(T[i]), float(T[i + 1])
            va, vb = vals[:, i], vals[:, i + 1]
            bad = None
            for _ in range(60):
                if b - a <= 4 * np.spacing(max(abs(a), abs(b), 1.0)):
                    break
                m = 0.5 * (a + b)
                try:
                    vm = self(m)
                except InputError:  # NaN or a bad shape inside: that is a jump too
                    bad = m
                    break
                if np.linalg.norm(vm - va) >= np.linalg.norm(vb - vm):
                    b, vb = m, vm
                else:
                    a, va = m, vm
            if bad is not None:
                found.append(bad)
            elif np.linalg.norm(vb - va) > 0.5 * d[i]:
                found.append(b)
        return found


class _SwitchedCosine(Signal):
    """``offset + amplitude * sgn(sin(omega t)) * cos(nu t)``."""

    def __init__(self, offset: float, amplitude: float, omega: float, nu: float):
        self.nominal = _finite_vector(offset, "offset")
        self._offset = float(self.nominal[0])
        self.amplitude = float(amplitude)
        self.omega = float(omega)
        self.nu = float(nu)

    def __call__(self, t: float) -> np.ndarray:
        return np.array([self.value(t)])

    def value(self, t: float) -> float:
        sn = math.sin(self.omega * t)
        sq = 1.0 if sn > 0 else (-1.0 if sn < 0 else 0.0)
        return self._offset + self.amplitude * sq * math.cos(self.nu * t)

    def values(self, times) -> np.ndarray:
        """All samples in one numpy pass."""
        T = np.atleast_1d(np.asarray(times, float))
        return (self._offset + self.amplitude * np.sign(np.sin(self.omega * T))
                * np.cos(self.nu * T))[None, :]

    def breakpoints(self, t0: float, tf: float) -> list[float]:
        return square_wave_breakpoints(self.omega, t0, tf)

    def n_breakpoints(self, t0: float, tf: float) -> int:
        return _count_square_wave_jumps(self.omega, t0, tf)

    def segment_numbers(self, ta: float, tb: float) -> np.ndarray:
        """``[offset, amplitude sgn(sin(omega t)), nu]`` on ``(ta, tb)`` (between jumps)."""
        sn = math.sin(self.omega * 0.5 * (ta + tb))
        sq = 1.0 if sn > 0 else (-1.0 if sn < 0 else 0.0)
        return np.array([self._offset, self.amplitude * sq, self.nu])

    def segment_sx(self, t, z) -> list:
        import casadi as ca

        return [z[0] + z[1] * ca.cos(z[2] * t)]

    def __repr__(self) -> str:
        return (
            f"b(t) = {self.nominal[0]:g} + {self.amplitude:g} sgn(sin({self.omega:g} t))"
            f" cos({self.nu:g} t)"
        )


def wingrock_b(offset: float = -2.0, amplitude: float = 0.2, omega: float = 3.0,
               nu: float = 1.0) -> Signal:
    r"""The Section V control gain :math:`b(t) = -2 + 0.2 \operatorname{sgn}(\sin 3t) \cos t`.

    ``offset=+2`` gives the same gain with the opposite (still unknown to
    Theorem 2) control direction.

    Examples
    --------
    >>> from adaptivebook.model.signals import wingrock_b
    >>> b = wingrock_b()
    >>> round(float(b(0.5)[0]), 4)
    -1.8245
    >>> b.sign(), round(b.closest_to_zero(), 3)
    (-1, -1.8)
    """
    offset = _finite_scalar(offset, "offset")
    amplitude = _finite_scalar(amplitude, "amplitude")
    omega = _finite_scalar(omega, "omega")
    nu = _finite_scalar(nu, "nu")
    if abs(amplitude) >= abs(offset):
        raise InputError(
            f"amplitude={amplitude} must be smaller than |offset|={abs(offset)}: b(t) must stay "
            "bounded away from zero (Assumptions 2 and 3)"
        )
    return _SwitchedCosine(offset, amplitude, omega, nu)


#: the shapes the paper fixes: b(t) is a scalar (theta's length q comes from the regressors)
_DIMS = {"b": 1}


def as_signal(value, name: str, dim: int | None = None) -> Signal:
    """Accept a Signal, a constant, or a callable ``f(t)``; ``dim`` is the expected length.

    Examples
    --------
    >>> from adaptivebook.model.signals import as_signal
    >>> as_signal(lambda t: [1.0, 2.0], "b")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    adaptivebook.core.validation.InputError: b(t) returned shape (2,) at t = 0, expected (1,)
    """
    dim = _DIMS.get(name) if dim is None else dim
    if isinstance(value, Signal):
        if value.label is None:
            value.label = name
        if dim is not None and value.dim != dim:
            raise InputError(f"{name} has {value.dim} entries, expected {dim}")
        return value
    if callable(value):
        v = value(0.0)
        v0 = checked_value(v, 0.0, name, dim if dim is not None else
                           np.size(np.asarray(v, dtype=object)))
        return Custom(value, nominal=v0, label=name)
    sig = Constant(_finite_vector(value, name))
    if dim is not None and sig.dim != dim:
        raise InputError(f"{name} has {sig.dim} entries, expected {dim}")
    sig.label = name
    return sig


def merged_breakpoints(signals: Sequence[Signal], t0: float, tf: float) -> list[float]:
    r"""Sorted union of the jump instants of several signals in ``(t0, tf)``.

    Instants closer than :math:`10^{-12} \max(1, |t|)` count as one (shared jumps such
    as the :math:`\operatorname{sgn}(\sin 3t)` of theta and of b in Section V).

    Examples
    --------
    >>> from adaptivebook.model.signals import Switching, merged_breakpoints
    >>> from adaptivebook.model.signals import wingrock_b
    >>> th, b = Switching([1.0], omega=3.0), wingrock_b()
    >>> len(merged_breakpoints([th, b], 0.0, 10.0))
    9
    """
    pts = sorted(t for s in signals for t in s.breakpoints(t0, tf) if t0 < t < tf)
    out: list[float] = []
    for t in pts:
        if not out or t - out[-1] > 1e-12 * max(1.0, abs(t)):
            out.append(t)
    return out
