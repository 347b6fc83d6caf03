"""The exercises of notebook 09: answer checkers and the student copy.

One concept: what a teacher needs to hand the exercises out.

*Checkers.* :func:`check_ex1` ... :func:`check_ex4` (and :func:`check_all`)
take the names a task asks for as keyword arguments, compare them with the
fingerprints of the answers (:mod:`adaptivebook.apps.answer_keys`: salted digests
of the cells within each tolerance, of an expression's values and derivatives at
fixed sample points; :func:`number_key`, :func:`expr_key`; the answers are not in
the package), and say for each answer: ``correct``, ``wrong``
(with a qualitative hint - sign, order of magnitude, which term or assumption -
never the reference value) or ``not answered`` (the answer is ``None``). They
never raise on a wrong or blank answer; they return a :class:`Report`, which is
true only when every answer it holds is correct.

*Student copy.* :func:`student_copy` strips every cell tagged ``solution`` from
the teacher notebook: a solution code cell whose metadata lists
``{"adaptivebook": {"answers": [names]}}`` becomes a stub that sets those
names to ``None`` (``# your answer``), every other solution cell (code or
Markdown) is removed, and all outputs are cleared. :func:`write_student_copy`
writes it; ``adaptivebook exercises --student DIR`` is the command.

Examples
--------
>>> from adaptivebook import exercises as ex
>>> report = ex.check_ex4(rates=None, lambda_is="b")
>>> [(a.name, a.status) for a in report.answers]
[('rates', 'not answered'), ('lambda_is', 'correct')]
>>> bool(report)
False
"""

from __future__ import annotations

import copy
import functools
import hashlib
import math
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import sympy as sp

__all__ = [
    "Answer", "Report", "Choice", "QUESTIONS", "ANSWERS",
    "check_ex1", "check_ex2", "check_ex3", "check_ex4", "check_all",
    "student_copy", "student_copy_text", "write_student_copy", "default_notebook",
    "add_parser", "run", "number_key", "expr_key", "bool_key",
]

CORRECT, WRONG, BLANK = "correct", "wrong", "not answered"


class _Unset:
    def __repr__(self):
        return "<not passed>"


_UNSET = _Unset()  # a checker's default: the name is left out of the report

#: Tag of the cells a student copy leaves out (code: stubbed or removed; Markdown: removed).
SOLUTION_TAG = "solution"

#: The teacher notebook, by name, inside the repository's ``notebooks/``.
NOTEBOOK = "09_exercises.ipynb"


# --------------------------------------------------------------------------- results


@dataclass(frozen=True)
class Answer:
    """The verdict on one answer: ``status`` is ``"correct"``, ``"wrong"`` or ``"not answered"``."""

    exercise: str
    """The exercise, as its tasks number it."""
    name: str
    """The answer's variable name in the notebook."""
    status: str
    """``"correct"``, ``"wrong"`` or ``"not answered"``."""
    message: str = ""
    """Why, for a wrong or a missing answer (empty when correct)."""

    def __bool__(self) -> bool:
        return self.status == CORRECT

    def __str__(self) -> str:
        mark = {CORRECT: "ok  ", WRONG: "FIX ", BLANK: "... "}[self.status]
        text = f"{mark}Ex. {self.exercise:4s} {self.name:17s} {self.status}"
        return text + (f": {self.message}" if self.message else "")


@dataclass
class Report:
    """The answers checked by one call; true when there is at least one and all are correct.

    Examples
    --------
    >>> from adaptivebook import exercises as ex
    >>> r = ex.check_ex1(W1=None)
    >>> r.blank[0].message
    'not answered yet: set W1 in the answer cell above and run it again'
    """

    answers: list[Answer] = field(default_factory=list)
    """Every answer checked, in order."""

    @property
    def correct(self) -> list[Answer]:
        """The answers marked correct."""
        return [a for a in self.answers if a.status == CORRECT]

    @property
    def wrong(self) -> list[Answer]:
        """The answers marked wrong."""
        return [a for a in self.answers if a.status == WRONG]

    @property
    def blank(self) -> list[Answer]:
        """The answers not given."""
        return [a for a in self.answers if a.status == BLANK]

    @property
    def all_correct(self) -> bool:
        """True when there is at least one answer and every one is correct."""
        return bool(self.answers) and len(self.correct) == len(self.answers)

    def __bool__(self) -> bool:
        return self.all_correct

    def __add__(self, other: Report) -> Report:
        return Report(self.answers + other.answers)

    def __getitem__(self, name: str) -> Answer:
        for a in self.answers:
            if a.name == name:
                return a
        raise KeyError(name)

    def __str__(self) -> str:
        lines = [str(a) for a in self.answers]
        lines.append(f"{len(self.correct)} correct, {len(self.wrong)} wrong, "
                     f"{len(self.blank)} not answered yet (of {len(self.answers)})")
        return "\n".join(lines)

    __repr__ = __str__


def _blank(ex, name):
    return Answer(ex, name, BLANK,
                  f"not answered yet: set {name} in the answer cell above and run it again")


def _ok(ex, name):
    return Answer(ex, name, CORRECT)


def _wrong(ex, name, message):
    return Answer(ex, name, WRONG, message)


# --------------------------------------------------------------------------- questions


def _digest(name: str, letter: str, purpose: str = "key") -> str:
    """A short SHA-256 digest of one option of one question (the keys are stored only hashed)."""
    text = f"adaptivebook-exercises/{purpose}/{name}/{letter}"
    return hashlib.sha256(text.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class Choice:
    """A multiple-choice question: ``options`` letter -> text (Markdown), a hashed answer key.

    No answer is stored in clear: ``key`` holds the digests of the correct
    letters and ``feedback`` maps the digest of a wrong letter to why it is
    wrong (shown when it is picked); :meth:`accepts` compares a pick with the
    digests, and no attribute lists the correct letters. ``missing`` is shown
    when a multi-answer question lacks a correct letter. (Like nbgrader's
    hidden tests, this keeps the answers out of sight of a student reading the
    installed package, not out of reach of one who tries every option on the
    checker: four letters are four tries. The grade of a submission is the
    teacher's: ``adaptivebook lab grade``.)

    Examples
    --------
    >>> from adaptivebook.apps.exercises import QUESTIONS
    >>> q = QUESTIONS["lambda_is"]
    >>> sorted(q.options), len(q.key), hasattr(q, "correct"), q.accepts({"a"})
    (['a', 'b', 'c', 'd'], 1, False, False)
    """

    name: str
    """The question's key in ``QUESTIONS``."""
    prompt: str
    """The question (Markdown)."""
    options: dict
    """Letter -> text of each option (Markdown)."""
    key: frozenset
    """Digests of the correct letters (never the letters themselves)."""
    feedback: dict
    """Digest of a wrong letter -> why it is wrong (shown when it is picked)."""
    multi: bool = False
    """Whether several letters are correct (pick all of them)."""
    missing: str = ""
    """Shown when a multi-answer pick lacks a correct letter."""

    def _right(self, letters) -> set:
        return {k for k in letters if _digest(self.name, k) in self.key}

    def accepts(self, letters) -> bool:
        """Whether ``letters`` (a set) is exactly the answer."""
        letters = set(letters)
        return len(self._right(letters)) == len(letters) == len(self.key)

    def why_wrong(self, letter: str) -> str | None:
        """The feedback for a wrong ``letter`` (None if there is none)."""
        return self.feedback.get(_digest(self.name, letter, "feedback"))

    def markdown(self) -> str:
        """The options as a Markdown list (the notebook's task text uses it verbatim)."""
        return "\n".join(f"- ({k}) {v}" for k, v in self.options.items())


QUESTIONS: dict[str, Choice] = {
    "new_terms": Choice(
        name="new_terms",
        prompt=r"Which terms of your $\alpha_1$ have no counterpart in the wing rock's "
               r"$\alpha_1=-(k_1+\lambda+\delta+\tfrac1{2\epsilon_\psi})x_1$? (a set of letters)",
        options={
            "a": r"a certainty-equivalence term $-\hat\theta_1x_1^2$ (so $\alpha_1$ depends on the "
                 r"estimate $\hat\theta$)",
            "b": r"a nonlinear damping term $-\tfrac\delta2x_1^3$",
            "c": r"a term $-\lambda x_1$ from the exponential scaling",
            "d": r"a term in $x_2$",
        },
        key=frozenset({"deeeddb69ceefd58", "71be81ba8d8d66fe"}),
        feedback={"3608cac41849f86e": "the wing rock's alpha_1 has a -lambda x1 term as well",
                  "a6ab7aa73da9b036":
                      "alpha_1 is a function of x1 and the estimate only (x2 enters at step 2)"},
        multi=True,
        missing="your set misses a term that is new: compare the two alpha_1 term by term "
                "(which powers of x1, which estimates)",
    ),
    "refused_by": Choice(
        name="refused_by",
        prompt=r"Which assumption of the paper does `ab.closed_loop` enforce when it refuses "
               r"both loops?",
        options={
            "a": r"Assumption 1: $\theta(t)$ stays in a compact set of known radius",
            "b": r"Assumption 2: the control direction $\mathrm{sgn}\,b$ is known, and the "
                 r"controller must be built with it",
            "c": r"Assumption 3: the control direction is unknown",
            "d": r"none: `closed_loop` simulates the loop and finds it unstable",
        },
        key=frozenset({"ad704e5c0c47e4e3"}),
        feedback={"c0dad6d6b0739b13":
                      "theta(t) is the paper's in both loops: read the error message again",
                  "ef59993145604262":
                      "Assumption 3 is the one Theorem 2 is built on; the refused controller is "
                       "Theorem 1's",
                  "3540184e4ffcb342":
                      "closed_loop does not simulate anything: it compares what the plant and "
                       "the controller declare"},
    ),
    "why_rho_hat": Choice(
        name="why_rho_hat",
        prompt=r"Why does $\hat\rho$ run away instead of correcting itself?",
        options={
            "a": r"the solver's tolerance is too loose, so $\hat\rho$ drifts numerically",
            "b": r"with the declared direction $+1$, adaptive4.2 (33) gives $\dot{\hat\rho}\ge0$: "
                 r"$\hat\rho$ only grows, and with $b<0<\hat\rho$ the term $b\hat\rho\bar u$ is "
                 r"positive feedback that grows with $\hat\rho$",
            "c": r"$\gamma_\rho$ is too small for $\hat\rho$ to cross zero in time",
            "d": r"$\hat\rho$ crosses zero and the control direction flips back and forth",
        },
        key=frozenset({"aa9b9a2072a01b93"}),
        feedback={"f5e525ea1b88e002":
                      "the runaway is not numerical: look at the sign of the adaptation law "
                       "adaptive4.2 (33) with the declared direction",
                  "24ce229cead32d76":
                      "a larger gamma_rho only changes how fast rho_hat moves, not the sign of "
                       "its derivative",
                  "7cc9dd90396d373c": "look at your plot of rho_hat: does it ever change sign?"},
    ),
    "failing_condition": Choice(
        name="failing_condition",
        prompt=r"Which condition of Definition 1 fails for $\xi^2\cos\xi$?",
        options={
            "a": r"smoothness: $\mathcal N$ is not $\mathcal C^\infty$",
            "b": r"the averages: $\frac1\xi\int_0^\xi\mathcal N^\pm$ stay bounded",
            "c": r"the two $\limsup$ conditions: the ratios $\int_0^\xi\mathcal N^+/\int_0^\xi"
                 r"\mathcal N^-$ and its inverse stay bounded",
            "d": r"none: $\xi^2\cos\xi$ is enhanced",
        },
        key=frozenset({"94cb8401515fec17"}),
        feedback={"84982933c439ec5e": "xi^2 cos xi is a product of smooth functions",
                  "c30dd78308185958":
                      "the lobes grow like xi^2, so both averages grow without bound",
                  "0af994fcdfb5a25a":
                      "ab.nussbaum.SquareCos().enhanced says otherwise: look at your ratios"},
    ),
    "budget_stops": Choice(
        name="budget_stops",
        prompt=r"For which function does the adversarial budget *force* $\xi$ to stop?",
        options={"a": r"$\xi^2\cos\xi$", "b": r"$\sin\xi\,e^{\xi^2}$", "c": "both",
                 "d": "neither"},
        key=frozenset({"fc2e30310504a7c8"}),
        feedback={"2f67bb67755019b0":
                      "look at the minimum of the xi^2 cos xi budget over successive periods: "
                       "does it go below every -V(0)?",
                  "19532a877870838b":
                      "one of the two budgets never goes below -V(0) for good: compare the "
                       "per-period minima",
                  "04e05e28c99571d1":
                      "one of the budgets dives far below zero on its first negative lobe"},
    ),
    "lobe_b_neg": Choice(
        name="lobe_b_neg",
        prompt=r"With $b<0$ the controller needs $\mathcal N(\xi)>0$. For which function does "
               r"$\xi$ have to sweep through a lobe where $\mathcal N<0$?",
        options={"a": r"$\xi^2\cos\xi$", "b": r"$\sin\xi\,e^{\xi^2}$", "c": "both",
                 "d": "neither"},
        key=frozenset({"0f8e2cb0bd47f5c5"}),
        feedback={"0129a22e53649eea": "compare xi(10) of that run with the first zero of sin xi",
                  "0d9f09dd3bd33725":
                      "one of the two runs stops before its first zero of N: compare xi(10) "
                       "with the zeros",
                  "ca48d2a51f035dd7": "compare xi(10) of each b<0 run with the zeros of its N"},
    ),
    "lambda_is": Choice(
        name="lambda_is",
        prompt=r"What does $\lambda$ control?",
        options={
            "a": r"the decay rate of $|x(t)|$ itself",
            "b": r"a guaranteed lower bound on the decay rate; the actual speed is set by the "
                 r"gains $k_i+\zeta_i$, which contain $\lambda$",
            "c": r"an upper bound on the decay rate",
            "d": r"nothing measurable: the rate does not change with $\lambda$",
        },
        key=frozenset({"526714cb42bffcc9"}),
        feedback={"fc17a7e785e0040f": "compare your fitted rates with lambda: are they equal?",
                  "2a916b53251da650": "is any of your fitted rates below its lambda?",
                  "27a3a5bad09563a1": "do your three fitted rates differ?"},
    ),
}

ANSWERS: dict[int, tuple[tuple[str, str], ...]] = {
    1: (("1.1", "W1"), ("1.2", "zeta1"), ("1.2", "alpha1"), ("1.3", "w2"), ("1.4", "new_terms")),
    2: (("2.1", "refused_by"), ("2.2", "t_escape"), ("2.2", "growth"), ("2.3", "why_rho_hat")),
    3: (("3.1", "ratios"), ("3.1", "ratios_se"), ("3.1", "failing_condition"),
        ("3.2", "period_min_sc"), ("3.2", "xi_stop_se"), ("3.2", "budget_stops"),
        ("3.3", "any_run_fails"), ("3.3", "lobe_b_neg"), ("3.3", "xmax_ratio")),
    4: (("4.1", "rates"), ("4.2", "lambda_is")),
}
"""Exercise -> (part, answer name) in the order of the tasks."""


def _letters(value) -> set[str] | None:
    if isinstance(value, str):
        text = value.lower().replace("(", " ").replace(")", " ").replace(",", " ")
        parts = text.split()
        if len(parts) == 1 and len(parts[0]) > 1 and parts[0].isalpha():
            parts = list(parts[0])
        return {p.strip(".") for p in parts}
    if isinstance(value, (set, frozenset, list, tuple)):
        out = set()
        for v in value:
            sub = _letters(v)
            if sub is None:
                return None
            out |= sub
        return out
    return None


def _choice(ex, name, value) -> Answer:
    q = QUESTIONS[name]
    if value is None:
        return _blank(ex, name)
    picked = _letters(value)
    valid = ", ".join(f'"{k}"' for k in q.options)
    if not picked or not picked <= set(q.options):
        return _wrong(ex, name, f"answer with one of the letters {valid}"
                      + (" (a set of letters, e.g. {\"a\", \"c\"})" if q.multi else ""))
    if not q.multi and len(picked) > 1:
        return _wrong(ex, name, f"pick one letter of {valid}")
    if q.accepts(picked):
        return _ok(ex, name)
    right = q._right(picked)
    reasons = [f"({k}) {q.why_wrong(k)}" for k in sorted(picked - right) if q.why_wrong(k)]
    if q.multi and len(right) < len(q.key):
        reasons.append(q.missing)
    return _wrong(ex, name, "; ".join(reasons))


# --------------------------------------------------------------------------- comparisons


def _as_float(value):
    try:
        v = float(value)
    except (TypeError, ValueError):
        return None
    return v


#: significant digits a numeric answer needs (the tasks say so): a value rounded to these
#: digits is accepted whatever the checker's own tolerance
DIGITS = 2


def _digits_tolerance(ref: float, digits: int | None) -> float:
    """Half a unit in the last of ``digits`` significant digits of ``ref`` (0 without digits).

    Examples
    --------
    >>> from adaptivebook.apps.exercises import _digits_tolerance
    >>> _digits_tolerance(3.0213, 2), _digits_tolerance(0.0452, 2)
    (0.05, 0.0005)
    """
    if not digits or ref == 0 or not math.isfinite(ref):
        return 0.0
    exponent = math.floor(math.log10(abs(ref)))
    return round(0.5 * 10.0 ** (exponent - digits + 1), 12 - exponent + digits)


# --------------------------------------------------------------------------- fingerprints

#: Salt of every fingerprint (a new version of the keys changes it).
SALT = "adaptivebook-exercises/v2"


def _h(text: str) -> str:
    """A 16-hex-digit salted SHA-256 digest: what the package stores instead of an answer."""
    return hashlib.sha256(f"{SALT}/{text}".encode()).hexdigest()[:16]


def _log_index(v: float, w: float) -> int:
    return math.floor(math.log(abs(v)) / w)


def _rel_cells(tag: str, ref: float, rtol: float) -> dict:
    """The log-spaced cells (width ``log1p(rtol/8)``) that lie wholly within ``rtol`` of ``ref``."""
    w = math.log1p(rtol / 8)
    lo, hi = abs(ref) * (1 - rtol), abs(ref) * (1 + rtol)
    sgn = 1 if ref > 0 else -1
    i0 = _log_index(lo, w) if lo > 0 else _log_index(abs(ref), w) - 10**6
    cells = [_h(f"{tag}/rel/{sgn}/{i}") for i in range(i0, _log_index(hi, w) + 1)
             if math.exp(i * w) >= lo and math.exp((i + 1) * w) <= hi]
    return {"w": w, "cells": frozenset(cells)}


def _in_rel(tag: str, v: float, cells: dict | None) -> bool:
    if not cells or v == 0 or not math.isfinite(v):
        return False
    return _h(f"{tag}/rel/{1 if v > 0 else -1}/{_log_index(v, cells['w'])}") in cells["cells"]


def number_key(tag: str, ref: float, rtol: float, atol: float = 0.0,
               digits: int | None = DIGITS) -> dict:
    """The fingerprint of a numeric answer: what the checker needs, not the value.

    Salted digests of the cells within the tolerance of ``ref`` (``rtol``:
    log-spaced cells of width ``rtol/8``, wholly inside; ``atol``: linear cells of
    width ``atol/8``), of ``ref`` rounded to ``digits`` significant digits, of its
    sign, of the cells within a factor 10 (for the "order of magnitude" hint) and
    of the cells near ``1/ref`` (the "upside down ratio" hint). A value within
    ``rtol`` of ``ref`` but in a cell that straddles the edge of the tolerance
    (the last eighth) is refused: the fingerprint never accepts more than the
    tolerance.

    Examples
    --------
    >>> from adaptivebook.apps.exercises import number_key, _number_problem
    >>> key = number_key("demo", 3.0213, 1e-3)
    >>> _number_problem(3.0215, key, "h") is None, _number_problem(3.0, key, "h") is None
    (True, True)
    >>> "3.0213" in repr(key)
    False
    """
    if not math.isfinite(ref) or ref == 0:
        raise ValueError(f"number_key({tag!r}): the reference must be finite and nonzero")
    key = {"tag": tag, "rel": _rel_cells(tag, ref, rtol) if rtol > 0 else None, "abs": None,
           "digits": _h(f"{tag}/digits/{ref:.{digits}g}") if digits else None,
           "sign": _h(f"{tag}/sign/{1 if ref > 0 else -1}"),
           "inverse": None if 0.5 < abs(ref) < 2 else _rel_cells(f"{tag}/inv", 1 / ref,
                                                                 max(0.02, 2 * rtol)),
           "n_digits": digits}
    key["near"] = {"w": math.log(10.0) / 8, "cells": frozenset(
        _h(f"{tag}/near/rel/{1 if ref > 0 else -1}/{i}")
        for i in range(_log_index(ref, math.log(10.0) / 8) - 8,
                       _log_index(ref, math.log(10.0) / 8) + 9))}
    if atol > 0:
        w = atol / 8
        key["abs"] = {"w": w, "cells": frozenset(
            _h(f"{tag}/abs/{i}") for i in range(math.floor((ref - atol) / w),
                                                 math.floor((ref + atol) / w) + 1)
            if i * w >= ref - atol and (i + 1) * w <= ref + atol)}
    return key


def _matches(v: float, key: dict) -> bool:
    tag = key["tag"]
    if _in_rel(tag, v, key["rel"]):
        return True
    if key["abs"] and _h(f"{tag}/abs/{math.floor(v / key['abs']['w'])}") in key["abs"]["cells"]:
        return True
    n = key.get("n_digits")
    # an answer rounded to the digits the task asks for is right when it is the rounded value
    return bool(n and v != 0 and float(f"{v:.{n}g}") == v
                and _h(f"{tag}/digits/{v:.{n}g}") == key["digits"])


def _number_problem(value, key: dict, hint: str) -> str | None:
    """None when ``value`` matches the fingerprint ``key``; otherwise what is wrong, qualitatively.

    Examples
    --------
    >>> from adaptivebook.apps.exercises import _number_problem, number_key
    >>> key = number_key("demo", 3.0213, 1e-3)
    >>> print(_number_problem(0.331, key, "h"))  # doctest: +NORMALIZE_WHITESPACE
    is about the inverse of the right value: is your ratio upside down (divided the wrong way
    round)?
    >>> print(_number_problem(-3.0, key, "h")), print(_number_problem(40.0, key, "h"))
    has the wrong sign: h
    is off by an order of magnitude or more: h
    (None, None)
    """
    v = _as_float(value)
    if v is None:
        return f"is not a number (got {type(value).__name__})"
    if math.isnan(v):
        return "is NaN"
    if math.isinf(v):
        return f"is infinite, but the simulation gives a finite value: {hint}"
    if _matches(v, key):
        return None
    tag = key["tag"]
    if v != 0 and _h(f"{tag}/sign/{1 if v > 0 else -1}") != key["sign"]:
        return f"has the wrong sign: {hint}"
    if key["inverse"] and _in_rel(f"{tag}/inv", v, key["inverse"]):
        return ("is about the inverse of the right value: is your ratio upside down "
                "(divided the wrong way round)?")
    if v == 0:
        return f"is too far from the value the computation gives: {hint}"
    if not _in_rel(f"{tag}/near", v, key["near"]):
        return f"is off by an order of magnitude or more: {hint}"
    return f"has the right order of magnitude but is not within the tolerance: {hint}"


def _number(ex, name, value, key, hint) -> Answer:
    if value is None:
        return _blank(ex, name)
    problem = _number_problem(value, key, hint)
    return _ok(ex, name) if problem is None else _wrong(ex, name, f"{name} {problem}")


def _number_dict(ex, name, value, keys: dict, hint, key_label="") -> Answer:
    if value is None:
        return _blank(ex, name)
    labels = ", ".join(f"{key_label}{k}" for k in keys)
    if not isinstance(value, Mapping):
        return _wrong(ex, name, f"{name} must be a dict with one entry per {key_label.rstrip('=')}"
                                f" ({labels}), got {type(value).__name__}")
    found = {}
    for k in value:
        fk = _as_float(k)
        for rk in keys:
            if fk is not None and abs(fk - rk) <= 1e-9 * max(1.0, abs(rk)):
                found[rk] = value[k]
    missing = [k for k in keys if k not in found]
    if missing:
        return _wrong(ex, name, f"{name} lacks the entries for "
                                + ", ".join(f"{key_label}{k}" for k in missing)
                                + f" (it needs {labels})")
    problems = []
    for rk, key in keys.items():
        if found[rk] is None:
            problems.append(f"the entry for {key_label}{rk} is None")
            continue
        p = _number_problem(found[rk], key, hint)
        if p:
            problems.append(f"the entry for {key_label}{rk} {p.split(': ')[0]}")
    if not problems:
        return _ok(ex, name)
    return _wrong(ex, name, "; ".join(problems) + f" ({hint})")


def _number_list(ex, name, value, keys: list, hint) -> Answer:
    if value is None:
        return _blank(ex, name)
    if isinstance(value, (str, Mapping)) or not isinstance(value, (Sequence, np.ndarray)):
        return _wrong(ex, name, f"{name} must be a list of {len(keys)} numbers")
    if len(value) != len(keys):
        return _wrong(ex, name, f"{name} must have {len(keys)} entries (one per period), "
                                f"it has {len(value)}")
    problems = []
    for i, (v, key) in enumerate(zip(value, keys), start=1):
        p = _number_problem(v, key, hint)
        if p:
            problems.append(f"period {i} {p.split(': ')[0]}")
    if not problems:
        return _ok(ex, name)
    return _wrong(ex, name, "; ".join(problems[:3]) + ("; ..." if len(problems) > 3 else "")
                  + f" ({hint})")


def bool_key(tag: str, ref: bool) -> str:
    """The fingerprint of a True/False answer (two values: a hint-level secret, no more).

    Examples
    --------
    >>> from adaptivebook.apps.exercises import bool_key
    >>> bool_key("demo", True) != bool_key("demo", False)
    True
    """
    return _h(f"{tag}/bool/{bool(ref)}")


def _bool(ex, name, value, key, hint) -> Answer:
    if value is None:
        return _blank(ex, name)
    if not isinstance(value, (bool, np.bool_)):
        return _wrong(ex, name, f"answer True or False, got {type(value).__name__}")
    return _ok(ex, name) if bool_key(name, bool(value)) == key else _wrong(ex, name, hint)


#: The symbols Exercise 1 allows, by name (a student's own sp.symbols match by name).
EX1_SYMBOLS = ("x1", "x2", "theta_hat1", "k1", "k2", "lam", "delta", "eps_psi")

#: Where an Exercise 1 expression is evaluated (exact rationals): its fingerprint is the digests
#: of the values there, to 10 significant digits.
SAMPLE_POINTS = (
    dict(x1=(731, 1000), x2=(-13, 10), theta_hat1=(37, 100), k1=(9, 7), k2=(11, 5),
         lam=(3, 5), delta=(23, 40), eps_psi=(5, 4)),
    dict(x1=(-17, 9), x2=(7, 3), theta_hat1=(-29, 11), k1=(1, 3), k2=(3, 4),
         lam=(13, 8), delta=(2, 7), eps_psi=(7, 19)),
    dict(x1=(41, 13), x2=(1, 6), theta_hat1=(5, 2), k1=(47, 10), k2=(1, 9),
         lam=(1, 12), delta=(19, 6), eps_psi=(29, 3)),
)


def _values(expr) -> list[str] | None:
    """``expr`` at the sample points, as 10-digit strings (None where it is not finite)."""
    out = []
    for point in SAMPLE_POINTS:
        subs = {s: sp.Rational(*point[str(s)]) for s in expr.free_symbols}
        try:
            v = complex(sp.N(expr.xreplace(subs), 30))
        except (TypeError, ValueError, ZeroDivisionError):
            return None
        if v.imag != 0 or not math.isfinite(v.real):
            return None
        out.append(f"{v.real:.10e}")
    return out


def _by_name(expr):
    """``expr`` with every symbol replaced by a plain symbol of its name (``delta`` with and
    without assumptions are one symbol here, as the task says: symbols match by name)."""
    return expr.xreplace({s: sp.Symbol(str(s)) for s in expr.free_symbols})


def _partial_digests(tag: str, expr, name: str) -> tuple:
    """Digests of the derivative of ``expr`` by the symbol called ``name`` at the sample points."""
    vals = _values(sp.diff(_by_name(expr), sp.Symbol(name))) or ["nan"] * len(SAMPLE_POINTS)
    return tuple(_h(f"{tag}/d{name}/{i}/{v}") for i, v in enumerate(vals))


def expr_key(tag: str, expr) -> dict:
    """The fingerprint of a symbolic answer: digests of its values at :data:`SAMPLE_POINTS`.

    Also the digests of the values of ``-expr`` (the "wrong sign" hint), of the
    names it depends on (the "does not depend on" hint) and of its derivative by
    each symbol (the "differs in the terms containing" hint: a term that differs
    changes the derivatives by its symbols).

    Examples
    --------
    >>> import sympy as sp
    >>> from adaptivebook.apps.exercises import expr_key
    >>> x1 = sp.Symbol("x1")
    >>> key = expr_key("demo", x1**2 / 2)
    >>> sorted(key), "x1**2" in repr(key)
    (['deps', 'negative', 'partials', 'tag', 'values'], False)
    """
    expr = _by_name(sp.sympify(expr))
    vals, neg = _values(expr), _values(-expr)
    if vals is None:
        raise ValueError(f"expr_key({tag!r}): not finite at a sample point")
    return {"tag": tag, "values": tuple(_h(f"{tag}/value/{i}/{v}") for i, v in enumerate(vals)),
            "partials": {n: _partial_digests(tag, expr, n) for n in EX1_SYMBOLS},
            "negative": tuple(_h(f"{tag}/value/{i}/{v}") for i, v in enumerate(neg)),
            "deps": frozenset(_h(f"{tag}/dep/{s}")
                              for s in map(str, sp.sympify(expr).free_symbols))}


def _symbolic(ex, name, value, key: dict, hint: str) -> Answer:
    if value is None:
        return _blank(ex, name)
    from ..core.expressions import to_expr
    from ..core.validation import InputError

    allowed = {n: sp.Symbol(n) for n in EX1_SYMBOLS}
    try:  # text is parsed, never evaluated (sympify runs eval)
        expr = to_expr(value, allowed, what=name, unknown="symbol")
    except (InputError, sp.SympifyError, TypeError, SyntaxError) as err:
        return _wrong(ex, name, f"{name} is not a sympy expression ({err})")
    if isinstance(expr, (list, tuple)):
        expr = sp.Matrix(expr)
    if isinstance(expr, sp.MatrixBase):
        if expr.shape != (1, 1):
            return _wrong(ex, name, f"{name} must be a scalar (or a 1x1 matrix), got shape "
                                    f"{expr.shape}")
        expr = expr[0, 0]
    if not isinstance(expr, sp.Expr):
        return _wrong(ex, name, f"{name} is not a sympy expression")
    unknown = sorted(str(s) for s in expr.free_symbols if str(s) not in allowed)
    if unknown:
        return _wrong(ex, name, f"{name} uses symbols the task does not define: "
                                f"{', '.join(unknown)}; use {', '.join(EX1_SYMBOLS)}")
    expr = _by_name(expr)
    vals = _values(expr)
    if vals is None:
        return _wrong(ex, name, f"{name} is not finite where the checker evaluates it: {hint}")
    tag = key["tag"]
    digests = tuple(_h(f"{tag}/value/{i}/{v}") for i, v in enumerate(vals))
    if digests == key["values"]:
        return _ok(ex, name)
    if digests == key["negative"]:
        return _wrong(ex, name, f"{name} has the wrong sign: {hint}")
    have = {str(s) for s in expr.free_symbols}
    lacking = [n for n in EX1_SYMBOLS if n not in have and _h(f"{tag}/dep/{n}") in key["deps"]]
    if lacking:
        return _wrong(ex, name, f"{name} does not depend on {', '.join(lacking)}, but the correct "
                                f"expression does: {hint}")
    differ = [n for n in EX1_SYMBOLS if _partial_digests(tag, expr, n) != key["partials"][n]]
    return _wrong(ex, name, f"{name} differs from the correct expression in the terms containing "
                            f"{', '.join(differ) or 'no symbol (a constant)'}: {hint}")


# --------------------------------------------------------------------------- answer keys

#: The lambdas of Exercise 4.
LAMBDAS = (0.3, 0.6, 1.2)


@functools.cache
def _keys() -> dict:
    """The fingerprints of every answer (:mod:`adaptivebook.apps.answer_keys`)."""
    from . import answer_keys

    return answer_keys.KEYS


# --------------------------------------------------------------------------- checkers


def _passed(names_values: dict) -> dict:
    return {k: v for k, v in names_values.items() if v is not _UNSET}


def check_ex1(*, W1=_UNSET, zeta1=_UNSET, alpha1=_UNSET, w2=_UNSET, new_terms=_UNSET) -> Report:
    r"""Exercise 1: the first backstepping step for $\dot x_1=\theta x_1^2+x_2$, $\dot x_2=bu$.

    Parameters
    ----------
    W1, zeta1, alpha1, w2 : sympy expression or None
        $W_1$ of (23) (a scalar or a 1x1 matrix), $\zeta_1$, $\alpha_1$ of (u4.1) and the new
        regressor $w_2$, in the symbols ``x1, theta_hat1, k1, lam, delta, eps_psi`` (matched
        by name). Compared with :func:`adaptivebook.derive` on the same plant.
    new_terms : set of str or None
        Letters of ``QUESTIONS["new_terms"]``.

    Returns
    -------
    Report
        One :class:`Answer` per name passed (``None``: "not answered"); names not passed
        are left out.

    Examples
    --------
    >>> import sympy as sp
    >>> from adaptivebook import exercises as ex
    >>> x1 = sp.Symbol("x1")
    >>> report = ex.check_ex1(W1=x1, alpha1=None, new_terms={"a", "c"})
    >>> [a.status for a in report.answers]
    ['correct', 'not answered', 'wrong']
    >>> report["new_terms"].message.split("; ")[0]
    "(c) the wing rock's alpha_1 has a -lambda x1 term as well"
    """
    given = _passed({"W1": W1, "zeta1": zeta1, "alpha1": alpha1, "w2": w2,
                     "new_terms": new_terms})
    hints = {
        "W1": "factor w_1 = phi_1 as W_1^T z_1 (23), with the error variable z_1 of step 1",
        "zeta1": "zeta_1 collects lambda, the (n+1-i) delta/2 term, 1/(2 eps_psi) and the "
                 "nonlinear damping delta |W_1|^2 / 2",
        "alpha1": "alpha_1 = -(k_1 + zeta_1) z_1 - w_1^T theta_hat (u4.1)",
        "w2": "w_2 = phi_2 - (d alpha_1 / d x1) phi_1 (new regressor vectors)",
    }
    out = []
    for part, name in ANSWERS[1]:
        if name not in given:
            continue
        value = given[name]
        if name == "new_terms":
            out.append(_choice(part, name, value))
        elif value is None:
            out.append(_blank(part, name))
        else:
            out.append(_symbolic(part, name, value, _keys()[name], hints[name]))
    return Report(out)


def check_ex2(*, refused_by=_UNSET, t_escape=_UNSET, growth=_UNSET,
              why_rho_hat=_UNSET) -> Report:
    r"""Exercise 2: Theorem 1 with the wrong control direction (Assumption 2 broken).

    Parameters
    ----------
    refused_by, why_rho_hat : str or None
        Letters of ``QUESTIONS["refused_by"]`` and ``QUESTIONS["why_rho_hat"]``.
    t_escape : float or None
        The time (s) at which the forced wrong-sign loop ($\hat\rho(0)=+0.3$, Section V plant,
        ``check_assumptions=False``) stops with ``ab.SimulationError`` (``err.t``); the
        checker compares with the fingerprint of that time (relative tolerance 1e-3).
    growth : float or None
        $|x(T)|/|x(0)|$ at $T=(1-10^{-4})\,t_{\rm escape}$ (relative tolerance 5 %).

    Examples
    --------
    >>> from adaptivebook import exercises as ex
    >>> report = ex.check_ex2(refused_by="a", why_rho_hat=None)
    >>> print(report["refused_by"].message)
    (a) theta(t) is the paper's in both loops: read the error message again
    >>> report["why_rho_hat"].status
    'not answered'
    """
    given = _passed({"refused_by": refused_by, "t_escape": t_escape, "growth": growth,
                     "why_rho_hat": why_rho_hat})
    hints = {"t_escape": "simulate the forced wrong-sign loop over 10 s, catch ab.SimulationError "
                         "and store err.t",
             "growth": "simulate the same loop up to T_END = (1 - 1e-4) t_escape and divide the "
                       "last |x| by the first (ab.analysis.state_norm)"}
    out = []
    for part, name in ANSWERS[2]:
        if name not in given:
            continue
        value = given[name]
        if name in QUESTIONS:
            out.append(_choice(part, name, value))
        elif value is None:
            out.append(_blank(part, name))
        else:
            out.append(_number(part, name, value, _keys()[name], hints[name]))
    return Report(out)


def check_ex3(*, ratios=_UNSET, ratios_se=_UNSET, failing_condition=_UNSET,
              period_min_sc=_UNSET, xi_stop_se=_UNSET, budget_stops=_UNSET,
              any_run_fails=_UNSET, lobe_b_neg=_UNSET, xmax_ratio=_UNSET) -> Report:
    r"""Exercise 3: $\xi^2\cos\xi$, a Nussbaum function that is not enhanced.

    Parameters
    ----------
    ratios : dict or None
        ``ratios[m]`` $=\int_0^{\xi_m}\mathcal N^+/\int_0^{\xi_m}\mathcal N^-$ for
        $\mathcal N=\xi^2\cos\xi$, $\xi_m=(2m+1)\pi$, $m=1..6$ (``truncated_integrals``
        with ``n=20001``; relative tolerance 1e-4).
    ratios_se : dict or None
        The same for $\sin\xi\,e^{\xi^2}$ at $k\pi+\pi/2$, $k=1..4$ (relative tolerance 1e-3).
    period_min_sc : list or None
        Minimum of the adversarial budget of $\xi^2\cos\xi$ over $(2\pi(m-1),2\pi m]$,
        $m=1..9$ (grid ``linspace(0, 60, 30001)``; tolerance 1 % or 0.5).
    xi_stop_se : float or None
        First $\xi$ of ``linspace(0, 4, 40001)`` where the $\sin\xi\,e^{\xi^2}$ budget is below
        $-1$ (tolerance 0.01).
    any_run_fails : bool or None
        Does any of the four Theorem 2 runs (both functions, $b<0$ and $b>0$) fail?
    xmax_ratio : float or None
        $\max|x|$ with $\xi^2\cos\xi$ over $\max|x|$ with $\sin\xi\,e^{\xi^2}$, $b<0$
        (relative tolerance 2 %).
    failing_condition, budget_stops, lobe_b_neg : str or None
        Letters of the corresponding :data:`QUESTIONS`.

    Examples
    --------
    >>> from adaptivebook import exercises as ex
    >>> ex.check_ex3(ratios={1: 0.8}, any_run_fails=None).answers[0].message
    'ratios lacks the entries for m=2, m=3, m=4, m=5, m=6 (it needs m=1, m=2, m=3, m=4, m=5, m=6)'
    """
    given = _passed({"ratios": ratios, "ratios_se": ratios_se,
                     "failing_condition": failing_condition, "period_min_sc": period_min_sc,
                     "xi_stop_se": xi_stop_se, "budget_stops": budget_stops,
                     "any_run_fails": any_run_fails, "lobe_b_neg": lobe_b_neg,
                     "xmax_ratio": xmax_ratio})
    out = []
    for part, name in ANSWERS[3]:
        if name not in given:
            continue
        value = given[name]
        if name in QUESTIONS:
            out.append(_choice(part, name, value))
        elif value is None:
            out.append(_blank(part, name))
        elif name in ("ratios", "ratios_se"):
            first = name == "ratios"
            out.append(_number_dict(part, name, value, _keys()[name],
                                    "use N.truncated_integrals(xi, n=20001) at the xi the task "
                                    "gives and divide the positive by the negative integral",
                                    key_label="m=" if first else "k="))
        elif name == "period_min_sc":
            out.append(_number_list(part, name, value, _keys()[name],
                                    "b = 3 where N > 0, b = 1 where N < 0, trapezoidal rule on "
                                    "the task's grid, minimum over each period"))
        elif name == "xi_stop_se":
            out.append(_number(part, name, value, _keys()[name],
                               "first grid point where the budget of sin xi e^(xi^2) is below -1"))
        elif name == "any_run_fails":
            out.append(_bool(part, name, value, _keys()[name],
                             "look at each of your four runs: did any raise SimulationError or "
                             "end away from zero?"))
        elif name == "xmax_ratio":
            out.append(_number(part, name, value, _keys()[name],
                               "divide max|x| of the xi^2 cos xi run by that of the "
                               "sin xi e^(xi^2) run, both with the paper's b < 0"))
    return Report(out)


def check_ex4(*, rates=_UNSET, lambda_is=_UNSET) -> Report:
    r"""Exercise 4: is $\lambda$ the decay rate?

    Parameters
    ----------
    rates : dict or None
        ``rates[lam]`` = ``ab.analysis.decay_rate`` of the Section V Theorem 1 loop
        (``ab.paper.section5_loops(lam=lam)``) for ``lam`` in 0.3, 0.6, 1.2 (relative
        tolerance 1e-3).
    lambda_is : str or None
        A letter of ``QUESTIONS["lambda_is"]``.

    Examples
    --------
    >>> from adaptivebook import exercises as ex
    >>> print(ex.check_ex4(rates={0.3: 0.3, 0.6: None, 1.2: 1.2}))
    FIX Ex. 4.1  rates             wrong: the entry for lam=0.6 is None
    0 correct, 1 wrong, 0 not answered yet (of 1)
    """
    given = _passed({"rates": rates, "lambda_is": lambda_is})
    hint = ("recheck how you fitted the rate: ab.analysis.decay_rate on the simulated Theorem 1 "
            "loop with that lambda")
    out = []
    if "rates" in given:
        value = given["rates"]
        if value is None:
            out.append(_blank("4.1", "rates"))
        elif isinstance(value, Mapping) and any(v is None for v in value.values()):
            none = [k for k, v in value.items() if v is None]
            out.append(_wrong("4.1", "rates", ", ".join(f"the entry for lam={k} is None"
                                                         for k in none)))
        else:
            out.append(_number_dict("4.1", "rates", value, _keys()["rates"], hint,
                                    key_label="lam="))
    if "lambda_is" in given:
        out.append(_choice("4.2", "lambda_is", given["lambda_is"]))
    return Report(out)


_CHECKERS = {1: check_ex1, 2: check_ex2, 3: check_ex3, 4: check_ex4}


def check_all(**answers) -> Report:
    """Every answer passed, checked by its exercise's checker; for the final cell.

    Raises
    ------
    TypeError
        For a name that no task asks for.

    Examples
    --------
    >>> from adaptivebook import exercises as ex
    >>> report = ex.check_all(lambda_is="b", W1=None)
    >>> [(a.exercise, a.name, a.status) for a in report.answers]
    [('1.1', 'W1', 'not answered'), ('4.2', 'lambda_is', 'correct')]
    """
    known = {name: n for n, parts in ANSWERS.items() for _, name in parts}
    unknown = sorted(set(answers) - set(known))
    if unknown:
        raise TypeError(f"no exercise asks for {', '.join(unknown)}; the answers are "
                        f"{', '.join(known)}")
    report = Report()
    for n, checker in _CHECKERS.items():
        mine = {k: v for k, v in answers.items() if known[k] == n}
        if mine:
            report = report + checker(**mine)
    return report


# --------------------------------------------------------------------------- student copy


def _nbformat():
    try:
        import nbformat
    except ImportError as err:  # pragma: no cover - nbformat comes with the dev extras
        raise ImportError("the student copy needs nbformat: pip install 'adaptivebook[dev]'") \
            from err
    return nbformat


def default_notebook() -> Path:
    """The teacher notebook: ``teacher/09_exercises.ipynb`` of the repository (or of the cwd).

    The teacher copy is kept outside ``notebooks/`` (what students get) and
    outside the default site build; ``notebooks/09_exercises.ipynb`` is still
    found for a checkout made before the move.

    Examples
    --------
    >>> from adaptivebook.apps.exercises import default_notebook
    >>> default_notebook().name
    '09_exercises.ipynb'
    """
    for root in (Path(__file__).resolve().parents[2], Path.cwd()):
        for folder in ("teacher", "notebooks"):
            path = root / folder / NOTEBOOK
            if path.is_file():
                return path
    raise FileNotFoundError(f"teacher/{NOTEBOOK} not found next to the package or in the "
                            "current directory; pass the teacher notebook explicitly")


def _stub(names, cell_id=None) -> str:
    lines = ["# your answer: replace each None (the task above says what to compute)"]
    lines += [f"{name} = None  # your answer" for name in names]
    return "\n".join(lines)


def student_copy(nb):
    """The student copy of a teacher notebook: solutions stripped, outputs cleared.

    A cell tagged ``solution`` is removed, unless it is a code cell whose metadata
    ``adaptivebook.answers`` lists the names the task asks for: then its source becomes
    a stub ``name = None  # your answer`` per name, so the copy still runs top to bottom,
    with nbgrader's metadata of an autograded answer cell (``grade_id``, one point per name).
    Every code cell loses its outputs and execution count; the timing metadata of the run
    and figure alt texts (no figures without outputs) go too. The teacher notebook is not
    modified.

    Parameters
    ----------
    nb : nbformat.NotebookNode, str or Path
        The teacher notebook, or its path.

    Returns
    -------
    nbformat.NotebookNode

    Raises
    ------
    ValueError
        If a stubbed cell's answer names are not identifiers, or the notebook has no
        solution cell at all (nothing would be stripped: wrong notebook?).

    Examples
    --------
    >>> import nbformat
    >>> from adaptivebook.apps.exercises import student_copy
    >>> v4 = nbformat.v4
    >>> sol = v4.new_code_cell("x = 42", metadata={"tags": ["solution"],
    ...                                             "adaptivebook": {"answers": ["x"]}})
    >>> note = v4.new_markdown_cell("*Solution notes.* 42", metadata={"tags": ["solution"]})
    >>> nb = v4.new_notebook(cells=[v4.new_markdown_cell("Compute x."), sol, note,
    ...                             v4.new_code_cell("print(x)")])
    >>> [c.source.splitlines()[-1] for c in student_copy(nb).cells]
    ['Compute x.', 'x = None  # your answer', 'print(x)']
    """
    nbformat = _nbformat()
    if isinstance(nb, (str, Path)):
        nb = nbformat.read(str(nb), as_version=4)
    nb = copy.deepcopy(nb)
    cells, n_solution = [], 0
    for cell in nb.cells:
        tags = list(cell.get("metadata", {}).get("tags", []))
        meta = cell.get("metadata", {})
        if SOLUTION_TAG in tags:
            n_solution += 1
            names = list(meta.get("adaptivebook", {}).get("answers", []))
            if cell.cell_type != "code" or not names:
                continue
            bad = [n for n in names if not str(n).isidentifier()]
            if bad:
                raise ValueError(f"cell {cell.get('id')}: adaptivebook.answers {bad} are not "
                                 "Python names")
            cell.source = _stub(names)
            tags.remove(SOLUTION_TAG)
            meta["tags"] = tags
            meta.setdefault("adaptivebook", {}).pop("alt", None)
            meta["adaptivebook"] = {"answers": names}
            # nbgrader's cell conventions: an autograded answer cell, one point per answer
            meta["nbgrader"] = {"grade": True, "solution": True, "locked": False,
                                "task": False, "points": len(names), "schema_version": 3,
                                "grade_id": "answers-" + "-".join(names)}
        if cell.cell_type == "code":
            cell.outputs = []
            cell.execution_count = None
            meta.pop("execution", None)
            ab_meta = meta.get("adaptivebook", {})
            ab_meta.pop("alt", None)
            if not ab_meta:
                meta.pop("adaptivebook", None)
        if not meta.get("tags"):
            meta.pop("tags", None)
        cells.append(cell)
    if not n_solution:
        raise ValueError(f"no cell is tagged {SOLUTION_TAG!r}: nothing to strip (is this the "
                         "teacher notebook?)")
    nb.cells = cells
    for key in ("papermill", "widgets"):
        nb.metadata.pop(key, None)
    nb.metadata["adaptivebook"] = {
        "student_copy": True,
        "generated_by": "adaptivebook exercises --student DIR",
    }
    return nb


def write_student_copy(out_dir, notebook=None, name: str | None = None) -> Path:
    """Write the student copy of ``notebook`` (default :func:`default_notebook`) into ``out_dir``.

    The file is ``<stem>_student.ipynb`` unless ``name`` is given; the directory is created.
    Returns the path written.

    Examples
    --------
    >>> import tempfile
    >>> from adaptivebook.apps.exercises import write_student_copy
    >>> write_student_copy(tempfile.mkdtemp()).name
    '09_exercises_student.ipynb'
    """
    nbformat = _nbformat()
    src = Path(notebook) if notebook is not None else default_notebook()
    name = _copy_name(name, src)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    target = out_dir / name
    if target.resolve() == src.resolve():
        raise ValueError(f"the student copy would overwrite the teacher notebook {src}")
    nb = student_copy(src)
    nbformat.validate(nb)
    target.write_text(nbformat.writes(nb) + "\n", encoding="utf-8")
    return target


def _copy_name(name, src: Path) -> str:
    """The student copy's file name: a plain name inside the folder (no path), not empty."""
    if name is None:
        return f"{src.stem}_student.ipynb"
    if not isinstance(name, str) or not name.strip():
        raise ValueError(f"--name {name!r} must be a file name such as copy.ipynb")
    if name in (".", "..") or Path(name).name != name or "/" in name or "\\" in name:
        raise ValueError(f"--name {name!r} must be a plain file name: the copy is written "
                         "inside --student DIR, never elsewhere")
    return name


def student_copy_text(notebook=None) -> str:
    """What :func:`write_student_copy` writes, as text (for up-to-date checks)."""
    nbformat = _nbformat()
    src = Path(notebook) if notebook is not None else default_notebook()
    return nbformat.writes(student_copy(src)) + "\n"


# --------------------------------------------------------------------------- command line


def add_parser(subparsers) -> None:
    """Register ``adaptivebook exercises`` on an ``argparse`` subparsers object."""
    p = subparsers.add_parser(
        "exercises", help="write the student copy of the exercises notebook (solutions stripped)",
        description="Write the student copy of notebook 09: the cells tagged 'solution' are "
                    "stubbed (answer names set to None) or removed, outputs are cleared.")
    p.add_argument("--student", metavar="DIR", required=True,
                   help="directory to write <stem>_student.ipynb into")
    p.add_argument("--notebook", default=None,
                   help=f"the teacher notebook (default: notebooks/{NOTEBOOK})")
    p.add_argument("--name", default=None, help="file name of the copy")
    p.add_argument("--check", action="store_true",
                   help="write nothing; exit 1 if the copy in DIR is missing or out of date")


def run(args) -> int:
    """Carry out ``adaptivebook exercises`` for parsed ``args``; returns the exit code."""
    src = Path(args.notebook) if args.notebook else default_notebook()
    try:
        name = _copy_name(args.name, src)
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    if args.check:
        target = Path(args.student) / name
        if not target.is_file() or target.read_text(encoding="utf-8") != student_copy_text(src):
            print(f"{target} is missing or out of date: run adaptivebook exercises --student "
                  f"{args.student}", file=sys.stderr)
            return 1
        print(f"{target} is up to date")
        return 0
    target = write_student_copy(args.student, src, name=args.name)
    print(f"wrote {target} (solutions stripped, outputs cleared)")
    return 0
