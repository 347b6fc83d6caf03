"""One validation layer: the checks every path of adaptivebook goes through.

Constructors, ``simulate``, the signals evaluated during a run and the
command line call these plain functions, so that a bad input gets one clear
message -- naming the parameter and the paper's assumption it breaks --
wherever it enters. Everything here raises :class:`InputError` (a
``ValueError``) or :class:`InputTypeError` (a ``TypeError`` as well), or
warns with :class:`HorizonWarning`.

The numerical limits are stated here too, not stumbled into:

* :func:`overflow_horizon` -- :math:`\\mu^2 = e^{2 \\lambda t}` leaves the float64
  range at :math:`t = \\ln(\\mathrm{DBL\\_MAX}) / (2 \\lambda) = 354.9 / \\lambda`;
* :func:`usable_horizon` -- that limit with a margin of :math:`e^{10}` (the v0.1
  engine broke long before it, from round-off amplified by ``mu``;
  :data:`ROUND_OFF_V01` has the measurements);
* :func:`check_segments` -- a switching signal restarts the solver at every
  jump; past :data:`MAX_SEGMENTS` a run is refused up front;
* :func:`explain_failure` -- which quantity overflowed (:math:`\\mu`, :math:`\\mu^2`,
  :math:`\\kappa`, :math:`N(\\xi)`) and why, never the user's :math:`\\xi(0)`.

Examples
--------
>>> from adaptivebook import validation as v
>>> round(v.overflow_horizon(0.6), 1)
591.5
>>> v.check_method("lsoda")
Traceback (most recent call last):
...
adaptivebook.core.validation.InputError: method='lsoda': unknown method; choose from LSODA, RK45, \
RK23, DOP853, Radau, BDF (case matters: did you mean 'LSODA'?)
"""

from __future__ import annotations

import difflib
import math
import numbers
import os
import sys
import warnings
from collections.abc import Iterable

import numpy as np

__all__ = [
    "InputError", "InputTypeError", "HorizonError", "check_number", "SegmentBudgetError",
    "HorizonWarning",
    "SegmentWarning", "check_real", "check_positive", "check_nonnegative", "check_int",
    "check_vector", "check_spd",
    "check_flag", "check_real_array", "check_method", "check_solver_options",
    "check_name", "check_prefix",
    "SOLVER_METHODS", "check_params", "adaptivebook_prefixes", "check_unique_prefixes",
    "check_regressor", "check_regressors", "overflow_horizon", "usable_horizon",
    "check_horizon", "count_segments", "check_segments", "explain_failure",
    "check_closed_loop",
    "check_assumptions_over", "format_duration", "LOG_DBL_MAX", "ROUND_OFF_V01",
    "OVERFLOW_MARGIN",
    "MAX_SEGMENTS", "WARN_SEGMENTS", "WorkWarning", "FitError", "NoiseFloorWarning",
    "check_work",
]


# ----------------------------------------------------------------------------- exceptions
class InputError(ValueError):
    """A bad input; the message names the parameter (and the assumption it breaks)."""


class InputTypeError(InputError, TypeError):
    """An input of the wrong type (caught by ``except TypeError`` and ``except ValueError``)."""


class HorizonError(InputError):
    """The horizon ``tf`` is beyond what float64 and the solver tolerances can carry."""


class SegmentBudgetError(InputError):
    """A switching signal would restart the solver more often than the segment budget allows."""


class HorizonWarning(UserWarning):
    """The horizon is close to the usable one: the last seconds may carry round-off."""


class SegmentWarning(UserWarning):
    """Many solver restarts: the run will be slow and large."""


class WorkWarning(UserWarning):
    """The options force more solver steps or samples than a run can do in a few minutes."""


class FitError(InputError):
    """The samples of a run do not allow the fit asked for (too few above the noise floor)."""


class NoiseFloorWarning(UserWarning):
    """A fit window reaches the noise floor of the states (round-off, not the dynamics)."""


#: solver steps that ``max_step`` forces, above which a run is announced as slow
MAX_FORCED_STEPS = 1_000_000
#: bytes of samples (uniform grid alone) above which a run is announced as large
MAX_SAMPLE_BYTES = 1_000_000_000
#: a loop rate (1/s) above which a run is announced as stiff: the same 1e12 past which the
#: laws call a final gain kappa numerically meaningless (regulation.KAPPA_WARN is this)
STIFF_RATE = 1e12
#: measured cost of one right-hand-side call of a stiff segment, s (wing rock, Theorem 1,
#: k = 1e6: 510 000 calls of RK45 then Radau in 23 s, of Radau alone in 54 s; LSODA and
#: BDF at k = 1e7: 34 s and 68 s): the cost of a small law's graph
RHS_COST = 1e-4
#: and per instruction of the law's graphs, s (an n = 6 integrator chain, 26 102
#: instructions: 5100 calls of LSODA then Radau in 2.45 s, 0.48 ms per call)
RHS_COST_PER_INSTRUCTION = 1.8e-8
#: a rate (1/s) above which a loop whose worst segment takes minutes is announced
SLOW_RATE = 1e6
#: the worst time of one segment (s) that is announced for a loop faster than SLOW_RATE
SLOW_SEGMENT = 120.0
#: how far an explicit method's step reaches along the negative real axis (h |lambda| below
#: it is stable): RK23 2.5, RK45 3.3, DOP853 6
EXPLICIT_STABILITY = {"RK23": 2.5, "RK45": 3.3, "DOP853": 6.0}
#: right-hand-side calls per step of the explicit methods
EXPLICIT_STAGES = {"RK23": 3, "RK45": 6, "DOP853": 12}
#: the fallback method gets this many times max_rhs_per_segment (simulate's rule)
FALLBACK_FACTOR = 50


_PACKAGE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def user_stacklevel() -> int:
    """``warnings.warn``'s ``stacklevel`` of the first caller outside adaptivebook.

    A warning then names the user's line (a notebook cell, a script), not a line
    of the library, whichever entry point (``simulate``, ``simulate_tracking`` ...)
    led to it.
    """
    frame, level = sys._getframe(1), 1
    while frame is not None and frame.f_code.co_filename.startswith(_PACKAGE):
        frame, level = frame.f_back, level + 1
    return level


def check_work(tf: float, t0: float, max_step: float, n_points: int, nx: int,
               ny: int, *, rate: float | None = None, rate_why: str = "",
               method: str = "LSODA", fallback: str = "Radau", segments: int = 1,
               max_rhs_per_segment: int = 10_000, instructions: int = 0) -> dict:
    """Warn, before the run, when it will take minutes or GBs: ``max_step``, ``n_points`` or
    the stiffness that the gains bring.

    ``rate`` is an estimate of the loop's fastest rate (1/s), e.g. the final gain
    ``kappa`` of a backstepping law at the origin; ``rate_why`` says where it comes
    from (the constants that make it). An explicit ``method`` needs at least
    ``rate * (tf - t0) / EXPLICIT_STABILITY`` steps; past :data:`STIFF_RATE` any
    method may spend the whole budget of every segment, ``(1 + FALLBACK_FACTOR) *
    max_rhs_per_segment`` right-hand-side calls, before it fails: that worst case is
    said with its time (:data:`RHS_COST` per call, plus
    :data:`RHS_COST_PER_INSTRUCTION` per instruction of the law's graphs,
    ``instructions``); a loop faster than :data:`SLOW_RATE` whose worst segment
    takes more than :data:`SLOW_SEGMENT` s is announced too (an n = 6 chain: 4 min
    per segment). Returns the estimates.

    Examples
    --------
    >>> from adaptivebook.core.validation import check_work
    >>> import warnings
    >>> with warnings.catch_warnings(record=True) as w:
    ...     warnings.simplefilter("always")
    ...     _ = check_work(10.0, 0.0, 1e-6, 2001, 5, 12)
    >>> "max_step=1e-06 forces at least 1e+07 solver steps" in str(w[0].message)
    True
    """
    span = tf - t0
    out = {"forced_steps": 0.0, "worst_seconds": 0.0}
    if math.isfinite(max_step) and max_step > 0 and span / max_step > MAX_FORCED_STEPS:
        out["forced_steps"] = span / max_step
        warnings.warn(
            f"max_step={max_step:g} forces at least {span / max_step:.3g} solver steps over "
            f"[{t0:g}, {tf:g}] s (each one or more right-hand-side calls, and samples): "
            "expect many minutes and a large result; raise max_step (the error control "
            "does not need it) or shorten tf", WorkWarning, stacklevel=user_stacklevel())
    size = float(n_points) * (nx + ny) * 8
    if size > MAX_SAMPLE_BYTES:
        warnings.warn(
            f"n_points={n_points} keeps {size / 1e9:.3g} GB of uniform samples ({nx} states, "
            f"{ny} outputs) besides the solver steps: the run and its analysis will be slow; "
            "the true peaks are in the solver steps, not the grid (lower n_points)",
            WorkWarning, stacklevel=user_stacklevel())
    if rate is None or not rate > 0:
        return out
    rate = float(rate) if math.isfinite(rate) else math.inf
    budget = int(max_rhs_per_segment)
    worst_calls = segments * (1 + FALLBACK_FACTOR) * budget
    per_call = RHS_COST + RHS_COST_PER_INSTRUCTION * max(int(instructions), 0)
    worst = worst_calls * per_call
    per_segment = (1 + FALLBACK_FACTOR) * budget * per_call
    src = f" ({rate_why})" if rate_why else ""
    parts = []
    if method in EXPLICIT_STABILITY:
        steps = rate * span / EXPLICIT_STABILITY[method]
        calls = steps * EXPLICIT_STAGES[method]
        if calls > budget:
            out["forced_steps"] = max(out["forced_steps"], steps)
            parts.append(
                f"the explicit {method} is stable only for steps below "
                f"{EXPLICIT_STABILITY[method]:g}/rate = {EXPLICIT_STABILITY[method] / rate:.3g} s:"
                f" at least {steps:.3g} steps ({calls:.3g} right-hand-side calls) over "
                f"[{t0:g}, {tf:g}] s, past the budget of {budget} calls per segment, so every "
                f"segment will be redone with {fallback}")
    budget_s = (f"{(1 + FALLBACK_FACTOR) * budget} right-hand-side calls per segment "
                f"({budget} with {method}, {FALLBACK_FACTOR * budget} with {fallback}) x "
                f"{segments} segment(s) = {worst_calls:.3g} calls, about "
                f"{format_duration(worst)} at "
                f"{per_call * 1e6:.3g} us per call"
                + (f" (a law of {int(instructions)} graph instructions)" if instructions else ""))
    if rate > STIFF_RATE:
        parts.append(
            f"a rate beyond {STIFF_RATE:.0e} 1/s is stiffness past what double precision and "
            "the solver tolerances resolve: the solver may spend the whole budget of every "
            f"segment before it fails, {budget_s}")
    elif rate > SLOW_RATE and per_segment > SLOW_SEGMENT:
        parts.append(
            f"with a rate beyond {SLOW_RATE:.0e} 1/s the solver may need small steps, and "
            f"each call of this loop is costly: if it struggles, a segment can take its whole "
            f"budget before it fails, {budget_s}")
    if parts:
        out["worst_seconds"] = worst
        warnings.warn(
            f"the loop's fastest rate is about {rate:.3g} 1/s{src}: " + "; ".join(parts)
            + ". Smaller gains k (or delta, a larger eps_psi) make it less stiff; an implicit "
            "method (the default: CVODES' BDF, or LSODA, or Radau) does not need steps below "
            "1/rate; a smaller max_rhs_per_segment makes a hopeless run fail sooner",
            WorkWarning, stacklevel=user_stacklevel())
    return out


# ----------------------------------------------------------------------------- scalars
def check_real(value, name: str, why: str | None = None) -> float:
    """A finite real number (bools and complex numbers are refused).

    Examples
    --------
    >>> from adaptivebook.core.validation import check_real
    >>> check_real("2.5", "lam")
    Traceback (most recent call last):
    ...
    adaptivebook.core.validation.InputTypeError: lam must be a real number, got '2.5' ('2.5' is a \
string; write the number)
    """
    check_no_coercion(value, name)  # bools, strings, complex: said which
    if value is None:
        raise InputTypeError(f"{name} must be a real number, got {value!r}")
    if isinstance(value, complex) or np.iscomplexobj(value):
        raise InputTypeError(f"{name} must be a real number, got the complex {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputTypeError(f"{name} must be a real number, got {value!r}") from None
    if not math.isfinite(v):
        raise InputError(f"{name}={value} must be finite" + (f" ({why})" if why else ""))
    return v


def _coerced(value):
    """The first entry of ``value`` (nested lists too) Python would coerce silently, or None."""
    if isinstance(value, (bool, np.bool_, str, bytes, complex, np.complexfloating)):
        return value
    if isinstance(value, np.ndarray):
        if value.dtype.kind in "bcUSV" or value.dtype == object and value.size:
            return value.ravel()[0] if value.dtype != object else next(
                (c for c in map(_coerced, value.ravel()) if c is not None), None)
        return None
    if isinstance(value, (list, tuple)):
        for v in value:
            c = _coerced(v)
            if c is not None:
                return c
    return None


def check_no_coercion(value, name: str, what: str = "a real number") -> None:
    """Refuse booleans, strings and complex numbers (also inside lists) for a number.

    ``float(True)`` is 1.0, ``float("0.6")`` is 0.6, ``np.asarray([1, True], float)``
    is ``[1., 1.]`` and ``np.asarray(1+1j).real`` drops a part: none of them is what
    a user who wrote it asked for.

    Examples
    --------
    >>> from adaptivebook.core.validation import check_no_coercion
    >>> check_no_coercion([1.0, 2.0], "k")
    >>> check_no_coercion([1, True], "k")
    Traceback (most recent call last):
    ...
    adaptivebook.core.validation.InputTypeError: k must be a real number, got [1, True] (True is \
a bool; write the number)
    """
    c = _coerced(value)
    if c is None:
        return
    kind = ("a bool" if isinstance(c, (bool, np.bool_)) else "a string"
            if isinstance(c, (str, bytes)) else "complex")
    raise InputTypeError(f"{name} must be {what}, got {value!r} ({c!r} is {kind}; write the "
                         "number)")


def check_vector(value, size: int, name: str) -> np.ndarray:
    """``size`` finite reals (a single number is repeated ``size`` times).

    Examples
    --------
    >>> from adaptivebook.core.validation import check_vector
    >>> check_vector(0.5, 3, "theta_hat0").tolist()
    [0.5, 0.5, 0.5]
    >>> check_vector([1.0, 2.0], 3, "theta_hat0")
    Traceback (most recent call last):
    ...
    adaptivebook.core.validation.InputError: theta_hat0 must have 3 entries, got 2
    """
    check_no_coercion(value, name, f"a number or {size} numbers")
    try:
        arr = np.atleast_1d(np.asarray(value, dtype=float))
    except (TypeError, ValueError):
        raise InputTypeError(f"{name} must be a number or {size} numbers, got {value!r}") from None
    if arr.ndim > 1:
        raise InputError(f"{name} must be a number or a flat list of {size}, got shape "
                         f"{arr.shape}")
    if arr.size == 1 and size > 1:
        arr = np.full(size, arr[0])
    if arr.size != size:
        raise InputError(f"{name} must have {size} entries, got {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name} must be finite, got {arr.tolist()}")
    return arr


def check_spd(value, size: int, name: str, why: str) -> np.ndarray:
    r"""A symmetric positive definite ``size x size`` matrix (a scalar or a diagonal accepted).

    A matrix symmetric to round-off (:math:`|G - G^\top| \le 10^{-12} \max|G|`) is stored as
    :math:`(G + G^\top)/2`, exactly symmetric; one with an eigenvalue below the smallest
    normal float (``2.2e-308``) is refused, since its inverse overflows. ``why``
    says what the matrix is for.

    Examples
    --------
    >>> from adaptivebook.core.validation import check_spd
    >>> check_spd(2.0, 2, "Q", "V' = -e' Q e < 0").tolist()
    [[2.0, 0.0], [0.0, 2.0]]
    >>> check_spd([[1.0, 2.0], [2.0, 1.0]], 2, "Q", "V' = -e' Q e < 0")
    Traceback (most recent call last):
    ...
    adaptivebook.core.validation.InputError: Q must be positive definite (V' = -e' Q e < 0)
    """
    check_no_coercion(value, name, "real (a number, a vector or a matrix)")
    try:
        G = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InputTypeError(f"{name} must be a number, a vector or a {size}x{size} matrix, "
                             f"got {value!r}") from None
    if not np.all(np.isfinite(G)):
        raise InputError(f"{name} must be finite")
    if G.ndim == 0:
        G = G * np.eye(size)
    elif G.ndim == 1:
        if G.size != size:
            raise InputError(f"{name} as a vector must have {size} entries (the diagonal)")
        G = np.diag(G)
    if G.shape != (size, size):
        raise InputError(f"{name} must be a scalar, {size} diagonal entries or a {size}x{size} "
                         f"matrix, got shape {G.shape}")
    if not np.allclose(G, G.T, rtol=0, atol=1e-12 * np.abs(G).max()):
        raise InputError(f"{name} must be symmetric ({why})")
    G = (G + G.T) / 2  # symmetric to round-off: exactly symmetric
    eig = np.linalg.eigvalsh(G).min()
    if eig <= 0:
        raise InputError(f"{name} must be positive definite ({why})")
    if eig < np.finfo(float).tiny:
        raise InputError(
            f"{name} has an eigenvalue {eig:.3g} below the smallest normal float "
            f"{np.finfo(float).tiny:.3g}: its inverse overflows (in V: nan); use a larger gain")
    return G


def check_number(value, name: str) -> float:
    """A real number, possibly ``nan`` or ``inf`` (the caller says what range it needs)."""
    if (isinstance(value, (bool, np.bool_, str, bytes, complex)) or value is None
            or np.iscomplexobj(value)):
        raise InputTypeError(f"{name} must be a real number, got {value!r}")
    try:
        return float(value)
    except (TypeError, ValueError):
        raise InputTypeError(f"{name} must be a real number, got {value!r}") from None


def check_positive(value, name: str, why: str = "") -> float:
    """A finite real ``> 0``."""
    v = check_real(value, name, why or None)
    if not v > 0:
        raise InputError(f"{name}={value} must be > 0" + (f" ({why})" if why else ""))
    return v


def check_nonnegative(value, name: str, why: str = "") -> float:
    """A finite real ``>= 0``."""
    v = check_real(value, name, why or None)
    if v < 0:
        raise InputError(f"{name}={value} must be >= 0" + (f" ({why})" if why else ""))
    return v


def check_int(value, name: str, minimum: int | None = None, maximum: int | None = None,
              why: str = "") -> int:
    """An integer (``3.0`` is accepted, ``2.5``, ``True`` and ``nan`` are not), in range."""
    if isinstance(value, (bool, np.bool_)) or value is None or isinstance(value, (str, bytes)):
        raise InputTypeError(f"{name} must be an integer, got {value!r}")
    if isinstance(value, numbers.Integral):
        v = int(value)
    else:
        f = check_real(value, name)
        if f != int(f):
            raise InputTypeError(f"{name} must be an integer, got {value!r}")
        v = int(f)
    tail = f" ({why})" if why else ""
    if minimum is not None and v < minimum:
        raise InputError(f"{name}={v} must be >= {minimum}{tail}")
    if maximum is not None and v > maximum:
        raise InputError(f"{name}={v} must be <= {maximum}{tail}")
    return v


def check_name(value, name: str = "name", what: str = "the system's name") -> str:
    """A system's name: a non-empty string without ``.`` or surrounding spaces.

    python-control addresses a subsystem's signals as ``name.signal``: an
    empty name, one with a dot or only spaces cannot be told apart in a loop.

    Examples
    --------
    >>> from adaptivebook.core.validation import check_name
    >>> check_name("ref")
    'ref'
    >>> check_name("")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    adaptivebook.core.validation.InputError: name='' must be a non-empty string ...
    """
    if not isinstance(value, str):
        raise InputTypeError(f"{name} must be a string ({what}), got {value!r}")
    if not value.strip() or value != value.strip() or "." in value:
        raise InputError(f"{name}={value!r} must be a non-empty string without '.' or "
                         f"surrounding spaces ({what}; python-control names a subsystem's "
                         "signals name.signal)")
    return value


def check_prefix(value, name: str = "prefix") -> str:
    """A params prefix: a string that starts a Python identifier (``"ctrl_"``, ``"c2_"``).

    Examples
    --------
    >>> from adaptivebook.core.validation import check_prefix
    >>> check_prefix(None)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    adaptivebook.core.validation.InputTypeError: prefix must be a string ...
    """
    if not isinstance(value, str):
        raise InputTypeError(f"{name} must be a string such as 'ctrl_' (it starts the names of "
                             f"the controller's params, e.g. ctrl_Gamma), got {value!r}")
    if not value or not (value + "x").isidentifier():
        raise InputError(f"{name}={value!r} must be a non-empty start of an identifier, such "
                         "as 'ctrl_' (it starts the names of the controller's params)")
    return value


def check_flag(value, name: str) -> bool:
    """A yes/no switch: ``True``/``False`` (or 1/0, as a param stores it), nothing else.

    ``damping="no"`` is truthy in Python and would turn damping *on*: refused.

    Examples
    --------
    >>> from adaptivebook.core.validation import check_flag
    >>> check_flag(0.0, "ctrl_damping")
    False
    >>> check_flag("no", "damping")
    Traceback (most recent call last):
    ...
    adaptivebook.core.validation.InputTypeError: damping must be True or False (or 1/0), got 'no'
    """
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, numbers.Real) and not isinstance(value, complex):
        if value == 1:
            return True
        if value == 0:
            return False
    raise InputTypeError(f"{name} must be True or False (or 1/0), got {value!r}")


def check_real_array(value, name: str, shape: tuple | None = None) -> np.ndarray:
    """A finite real float array (complex entries are refused, never silently truncated).

    Examples
    --------
    >>> from adaptivebook.core.validation import check_real_array
    >>> check_real_array([1, 2j], "Gamma")
    Traceback (most recent call last):
    ...
    adaptivebook.core.validation.InputTypeError: Gamma must be real, got complex entries [1, 2j] \
(the imaginary part would be dropped)
    """
    try:
        raw = np.asarray(value)
    except Exception as err:  # ragged lists and the like
        raise InputTypeError(f"{name} must be a real array, got {value!r} ({err})") from None
    if np.iscomplexobj(raw):
        raise InputTypeError(f"{name} must be real, got complex entries "
                             f"{np.atleast_1d(raw).ravel().tolist()[:4]} (the imaginary part "
                             "would be dropped)".replace("(1+0j)", "1"))
    if raw.dtype == object or raw.dtype.kind in "USV":
        raise InputTypeError(f"{name} must be a real array, got {value!r}")
    c = _coerced(value)
    if raw.dtype.kind == "b" or isinstance(c, (bool, np.bool_)):
        shown = c if isinstance(c, (bool, np.bool_)) else np.atleast_1d(raw).ravel()[0]
        raise InputTypeError(f"{name} must be a real array, got {value!r} ({shown!r} is a "
                             "bool; write the number)")
    try:
        arr = raw.astype(float)
    except (TypeError, ValueError):
        raise InputTypeError(f"{name} must be a real array, got {value!r}") from None
    if shape is not None and arr.shape != tuple(shape):
        raise InputError(f"{name} has shape {arr.shape}, expected {tuple(shape)}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name} must be finite, got {arr.ravel().tolist()[:6]}")
    return arr


# ----------------------------------------------------------------------------- solver options
#: the methods of ``scipy.integrate.solve_ivp`` (case matters there)
SOLVER_METHODS = ("LSODA", "RK45", "RK23", "DOP853", "Radau", "BDF")
#: the smallest relative tolerance a solver can verify: each step's error estimate is a
#: difference of states of size ``|x|``, each carrying a round-off of ``eps |x|``, taken over
#: the method's stages and Newton iterations, so the estimate itself is uncertain by tens of
#: ``eps |x|``; below ``100 eps`` (2.2e-14) the step controller chases round-off (scipy raises
#: such an rtol to this floor with a warning; CVODES shrinks its step until it gives up)
RTOL_MIN = 100 * np.finfo(float).eps
#: the smallest absolute tolerance, per unit of the states' scale ``S`` (time in s): a state
#: at 0 (an MRAC loop from x0 = 0, the dissipation quadratures, a regulation loop's decayed
#: states) has its error controlled by atol alone, and a solver starting at order 1 takes
#: steps ``h = sqrt(2 atol / |x''|)``, about ``sqrt(2 atol / S)`` s; below ``2 eps^2 S`` that
#: step is under ``2 eps`` s, what float64 resolves of t near 1 s, and the run stalls
#: (measured: an MRAC loop from x0 = 0 runs at atol 1e-28 in 2000 right-hand-side calls,
#: 1e-31 in 30,600, and fails at 1e-34, on either back end). Far below it float64 overflows
#: too: the solvers square ``error / (atol + rtol |x|)``, infinite once
#: ``S / atol > sqrt(DBL_MAX)`` (Section V on scipy fails below 1e-159 S)
ATOL_MIN = 2.0 * np.finfo(float).eps ** 2
#: above this a step may be 1 % wrong: the dissipation check and the decay fit lose meaning
RTOL_MAX = 1e-2
#: the states decay to 0: an absolute tolerance above this lets the solver ignore them
ATOL_MAX = 1e-4


def check_method(method, name: str = "method") -> str:
    """A ``solve_ivp`` method name (or an ``OdeSolver`` subclass)."""
    from scipy.integrate import OdeSolver

    if isinstance(method, type) and issubclass(method, OdeSolver):
        return method
    if isinstance(method, str) and method in SOLVER_METHODS:
        return method
    hint = ""
    if isinstance(method, str):
        close = [m for m in SOLVER_METHODS if m.lower() == method.lower()]
        close = close or difflib.get_close_matches(method, SOLVER_METHODS, n=1)
        if close:
            hint = f" (case matters: did you mean {close[0]!r}?)"
        if method.lower() in ("euler", "rk4", "odeint"):
            hint = " (fixed-step methods are not offered: their error is not controlled)"
    raise InputError(f"{name}={method!r}: unknown method; choose from "
                     f"{', '.join(SOLVER_METHODS)}{hint}")


def _tolerance(value, name, lo, hi, why_hi, why_lo):
    arr = check_real_array(value, name)
    if arr.ndim > 1:
        raise InputError(f"{name} must be a number or a 1-D array, got shape {arr.shape}")
    if arr.ndim == 1:  # even of one entry: scipy's LSODA refuses a shape (1,) atol
        raise InputError(
            f"{name} has {arr.size} entr{'y' if arr.size == 1 else 'ies'}: give one number. "
            "Per-state tolerances are not accepted, for every back end alike: the simulator "
            "integrates states the loop does not list (the two dissipation quadratures of a "
            "fused loop, appended to loop.nstates), so no length you can count is right, and "
            "the SUNDIALS back end (CVODES) takes one scalar. Scale the states instead, or give "
            f"the smallest of your values ({name}={float(np.min(arr)) if arr.size else 1e-14:g})")
    for v in np.atleast_1d(arr):
        if not v > 0:
            raise InputError(
                f"{name}={v:g} must be > 0 (a zero tolerance gives the solver nothing to "
                "control: the states decay to 0, where only atol bounds the error)")
        if v < lo:
            raise InputError(f"{name}={v:g} must be >= {lo:.3g}: {why_lo}")
        if v > hi:
            raise InputError(f"{name}={v:g} must be <= {hi:g} ({why_hi})")
    return float(arr) if arr.ndim == 0 else arr


RTOL_WHY = ("a relative tolerance below 100 eps (float64's eps = 2.2e-16) cannot be met: the "
            "solver's error estimate is itself uncertain by tens of eps |x| of round-off")


def atol_why(scale: float) -> str:
    """Why an ``atol`` below ``scale * ATOL_MIN`` cannot work (the float64 reason)."""
    return (f"a state at 0 has its error controlled by atol alone, and the solver's first "
            f"steps are about sqrt(2 atol / S) s for states of scale S = {scale:.3g}; below "
            "2 eps^2 S (float64's eps = 2.2e-16) that step is shorter than float64 resolves of "
            "t near 1 s and the run stalls (further below, the squared error over atol "
            "overflows)")


def check_atol_scale(atol, X0) -> None:
    """Refuse an ``atol`` below the float64 floor for states of the scale of ``X0``.

    The floor is :math:`2 \\varepsilon^2 \\max(1, \\|X_0\\|_\\infty)` (see
    :data:`ATOL_MIN`); ``atol=None`` (the back end's own) passes.

    Examples
    --------
    >>> from adaptivebook.core.validation import check_atol_scale
    >>> check_atol_scale(1e-20, [1e3, 0.0])
    >>> check_atol_scale(1e-30, [1e6, 0.0])
    Traceback (most recent call last):
    ...
    adaptivebook.core.validation.InputError: atol=1e-30 must be >= 9.86e-26 for states of the \
scale of x0 (1e+06): a state at 0 has its error controlled by atol alone, and the solver's \
first steps are about sqrt(2 atol / S) s for states of scale S = 1e+06; below 2 eps^2 S \
(float64's eps = 2.2e-16) that step is shorter than float64 resolves of t near 1 s and the \
run stalls (further below, the squared error over atol overflows)
    """
    if atol is None:
        return
    X0 = np.asarray(X0, float)
    scale = max(1.0, float(np.max(np.abs(X0)))) if X0.size else 1.0
    if math.isfinite(scale) and float(atol) < scale * ATOL_MIN:
        raise InputError(f"atol={float(atol):g} must be >= {scale * ATOL_MIN:.3g} for states of "
                         f"the scale of x0 ({scale:.3g}): {atol_why(scale)}")


SOLVER_DEFAULTS = {
    "method": None, "rtol": None, "atol": None, "n_points": 2001, "dense_per_step": None,
    "max_rhs_per_segment": 10_000, "fallback": "Radau", "progress": False, "t0": 0.0,
    "fast": True, "max_step": math.inf, "quadratures": True, "backend": "auto",
}
"""The one defaults table of the simulator's options, for every loop kind (tested).

``rtol=None``, ``atol=None``: the tolerances of the back end that runs
(``integration.sundials.DEFAULT_TOLERANCES``); ``method=None``: LSODA on scipy
(a method given makes ``backend="auto"`` run scipy)."""


def check_solver_options(method=None, rtol=None, atol=None, n_points=2001,
                         dense_per_step=None, max_rhs_per_segment=10_000, fallback="Radau",
                         max_step=np.inf, **flags) -> dict:
    """The options of :func:`~adaptivebook.sim.simulator.simulate`, checked before any work.

    ``flags`` (``progress``, ``fast``, ``quadratures``) must be booleans;
    ``rtol``/``atol`` may be ``None`` (the back end's own default).

    Examples
    --------
    >>> from adaptivebook.core.validation import check_solver_options
    >>> check_solver_options(rtol=1.0)
    Traceback (most recent call last):
    ...
    adaptivebook.core.validation.InputError: rtol=1 must be <= 0.01 (a relative error above 1 % \
per step makes the dissipation check and the decay-rate fit meaningless)
    """
    out = {"method": None if method is None else check_method(method, "method"),
           "fallback": check_method(fallback, "fallback"),
           "rtol": None if rtol is None else _tolerance(
               rtol, "rtol", RTOL_MIN, RTOL_MAX, "a relative error above 1 % per step makes "
               "the dissipation check and the decay-rate fit meaningless", RTOL_WHY),
           "atol": None if atol is None else _tolerance(
               atol, "atol", ATOL_MIN, ATOL_MAX, "the states decay to 0: an absolute tolerance "
               "this large lets the solver ignore them", atol_why(1.0)),
           "n_points": check_int(n_points, "n_points", 2, 10_000_000,
                                 "uniform samples over [t0, tf], both ends included"),
           "dense_per_step": None if dense_per_step is None else check_int(
               dense_per_step, "dense_per_step", 0, 1000,
               "dense-output samples inside each solver step"),
           "max_rhs_per_segment": check_int(max_rhs_per_segment, "max_rhs_per_segment", 1,
                                            None, "budget of right-hand-side calls per "
                                            "segment before the fallback method")}
    ms = check_number(max_step, "max_step")  # bools, strings, complex refused
    if math.isnan(ms) or not ms > 0:
        raise InputError(f"max_step={max_step} must be > 0 (np.inf: no limit)")
    out["max_step"] = ms
    for key, val in flags.items():
        out[key] = check_flag(val, key)
    return out


# ----------------------------------------------------------------------------- params
def _subsystems(sys) -> list:
    """The leaves of an interconnection (the system itself when it is not one)."""
    subs = getattr(sys, "syslist", None)
    if not subs:
        return [sys]
    out = []
    for s in subs:
        out.extend(_subsystems(s))
    return out


def _ab_info(sys) -> dict:
    return getattr(sys, "_adaptivebook", None) or {}


def _is_law(info: dict) -> bool:
    """A controller of any kind: its metadata carries the law object (``core`` or ``law``)."""
    return info.get("core") is not None or info.get("law") is not None


def _prefix_of(sys) -> str | None:
    """The params prefix adaptivebook created for ``sys`` (controller or plant), if any."""
    info = _ab_info(sys)
    if _is_law(info):
        core = info.get("core", info.get("law"))
        return getattr(core, "prefix", None) or info.get("prefix")
    if "theta" in info and "b" in info:  # a plant from StrictFeedback.plant
        return f"{sys.name}_"
    return None


def adaptivebook_prefixes(systems: Iterable) -> dict:
    """``{prefix: [system names]}`` of the adaptivebook subsystems among ``systems``."""
    out: dict = {}
    for s in systems:
        for leaf in _subsystems(s):
            p = _prefix_of(leaf)
            if p:
                out.setdefault(p, []).append(leaf.name)
    return out


def check_unique_prefixes(systems: Iterable) -> None:
    """Two adaptivebook controllers with the same prefix would share every param: refused.

    python-control merges all subsystems' params into one dict, so
    ``ctrl_Gamma`` of the second controller silently overrides the first's.
    """
    leaves = [leaf for s in systems for leaf in _subsystems(s)]
    seen: dict = {}
    for leaf in leaves:
        info = _ab_info(leaf)
        if not _is_law(info):
            continue
        p = _prefix_of(leaf)
        if p in seen:
            raise InputError(
                f"controllers {seen[p]!r} and {leaf.name!r} both use the params prefix {p!r}: "
                "python-control merges all params into one dict, so they would share "
                f"{p}Gamma and the rest; build one of them with prefix='{p.rstrip('_')}2_'")
        seen[p] = leaf.name


def check_params(params, systems, strict: bool | None = None, extra=()) -> dict:
    """Param overrides for a loop: every key must be one a subsystem has.

    python-control passes ``params`` through to every subsystem and ignores
    keys nobody reads, so a typo (``ctrl_Gama``) would leave the run
    bit-identical to the default. Keys that carry a prefix adaptivebook
    created (``ctrl_``, ``plant_``) and are unknown are errors; with
    ``strict`` (the default when every subsystem is adaptivebook's, as in
    :func:`~adaptivebook.sim.simulator.closed_loop`) every unknown key is. ``extra``
    names keys the simulator itself reads (``ref_x0`` of a tracking loop).

    Examples
    --------
    >>> from adaptivebook.core.validation import check_params
    >>> import adaptivebook as ab
    >>> ctrl = ab.example_a_controller(lam=1.0)
    >>> check_params({"ctrl_Gama": 0.5}, [ctrl])  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    adaptivebook.core.validation.InputError: unknown parameter 'ctrl_Gama' ...
    """
    if params is None:
        return {}
    if not isinstance(params, dict):
        raise InputTypeError(f"params must be a dict of parameter names to values, got "
                             f"{type(params).__name__}")
    leaves = [leaf for s in systems for leaf in _subsystems(s)]
    valid = {key: "the simulator" for key in extra}  # keys the simulator itself reads
    for leaf in leaves:
        for key in (getattr(leaf, "params", None) or {}):
            valid.setdefault(key, leaf.name)
    prefixes = {}
    for leaf in leaves:
        p = _prefix_of(leaf)
        if p:
            prefixes[p] = leaf
    if strict is None:  # every subsystem adaptivebook's (laws, plants, blocks, references)
        strict = bool(leaves) and all(_ab_info(leaf) for leaf in leaves)
    for key in params:
        if not isinstance(key, str):
            raise InputTypeError(f"params keys must be strings, got {key!r}")
        if key in valid:
            continue
        owner = next((leaf for p, leaf in prefixes.items() if key.startswith(p)), None)
        if owner is None and not strict:
            continue
        if owner is not None:
            own = sorted(k for k in (owner.params or {}))
            role = "controller" if _is_law(_ab_info(owner)) else "plant"
            where = f"for {role} {owner.name!r}"
            hint = _param_hint(key, owner, own)
            if not own:
                where += " (it has no params; the loop's keys follow)"
                own = sorted(valid)
        else:
            own = sorted(valid)
            where = "(no subsystem has it)"
            hint = ""
        close = difflib.get_close_matches(key, list(valid), n=1)
        if close:
            hint = f"; did you mean {close[0]!r}?" + hint
        raise InputError(
            f"unknown parameter {key!r} {where}: valid keys are "
            f"{', '.join(own) if own else 'none (it has no params)'}{hint}")
    return dict(params)


def _param_hint(key, owner, own) -> str:
    info = _ab_info(owner)
    if not _is_law(info):
        return ("; theta(t) and b(t) are the plant's signals, fixed when the plant is built: "
                "pass them to StrictFeedback.plant(theta=..., b=...)")
    p = _prefix_of(owner)
    bare = key[len(p):] if p and key.startswith(p) else key
    hint = getattr(info.get("core", info.get("law")), "param_hint", None)  # the law knows
    return hint(bare) if hint is not None else ""


# ----------------------------------------------------------------------------- regressors
def _nonsmooth_classes():
    import sympy as sp

    names = ["Abs", "sign", "Piecewise", "floor", "ceiling", "frac", "Heaviside", "DiracDelta",
             "Max", "Min", "Mod", "re", "im", "arg", "conjugate", "Interval"]
    return tuple(getattr(sp, n) for n in names if hasattr(sp, n))


def check_regressor(expr, states, name: str = "phi"):
    """One regressor entry: real and smooth (C-infinity) in the states on all of R^n.

    The design differentiates ``phi_i`` up to ``n`` times and evaluates it at
    every real state: ``sqrt(x1)`` and ``log(x1)`` are neither real nor smooth
    at ``x1 <= 0``, ``Abs``, ``sign``, ``Piecewise``, ``floor`` ... are not
    differentiable, ``I*x1`` is not real.

    Examples
    --------
    >>> from adaptivebook.core.validation import check_regressor
    >>> import sympy as sp
    >>> x1 = sp.Symbol("x1")
    >>> check_regressor(sp.sin(x1) * x1, [x1], "phi_1")
    >>> check_regressor(sp.sqrt(x1), [x1], "phi_1")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    adaptivebook.core.validation.InputError: regressor phi_1 = sqrt(x1) is not smooth ...
    """
    import sympy as sp

    e = sp.sympify(expr, strict=True)  # strict: text is never evaluated
    if e.has(sp.I) or e.has(sp.zoo) or e.has(sp.nan) or e.has(sp.oo):
        raise InputError(f"regressor {name} = {e} is not real: the plant (1) has real "
                         "regressors phi_i(x) (remove I, zoo, oo, nan)")
    bad = [f for f in e.atoms(sp.Function, sp.Piecewise) if isinstance(f, _nonsmooth_classes())]
    if bad:
        raise InputError(
            f"regressor {name} = {e} is not smooth: {type(bad[0]).__name__} is not "
            "differentiable everywhere, and the backstepping design differentiates phi_i "
            "(use a smooth function, e.g. x*tanh(x) for |x|*x)")
    real = {s: sp.Symbol(str(s), real=True) for s in states}
    er = e.xreplace(real)
    if er.is_real is False:
        raise InputError(f"regressor {name} = {e} is not real for real states")
    for sub in sp.preorder_traversal(er):
        if isinstance(sub, sp.Pow):
            base, ex = sub.as_base_exp()
            if not base.free_symbols:
                continue
            if ex.is_Integer and ex >= 0:
                continue
            if base.is_positive:
                continue
            raise InputError(
                f"regressor {name} = {e} is not smooth or not real on all of R^n: "
                f"{sp.sstr(sub.xreplace({v: k for k, v in real.items()}))} needs "
                f"{sp.sstr(base.xreplace({v: k for k, v in real.items()}))} > 0 (or an "
                "integer power >= 0), and the design evaluates phi_i at every real state")
        elif isinstance(sub, sp.log) or type(sub).__name__ in ("asin", "acos", "acosh",
                                                                 "atanh", "acot", "tan",
                                                                 "cot", "sec", "csc",
                                                                 "LambertW"):
            arg = sub.args[0]
            if isinstance(sub, sp.log) and arg.is_positive:
                continue
            raise InputError(
                f"regressor {name} = {e} is not smooth or not real on all of R^n: "
                f"{type(sub).__name__}({sp.sstr(arg.xreplace({v: k for k, v in real.items()}))})"
                " has a singular point or leaves the reals for some real state")
    # a numeric probe for what the rules above cannot see (complex arithmetic shows where
    # an expression leaves the reals)
    syms = [s for s in states if s in e.free_symbols]
    if syms:
        pts = np.vstack([np.zeros(len(syms)),
                         np.random.default_rng(0).uniform(-5, 5, (16, len(syms)))])
        fn = sp.lambdify(syms, e, ["scipy", "numpy"])  # scipy: erf of complex arguments
        with np.errstate(all="ignore"):
            vals = np.broadcast_to(np.asarray(fn(*pts.astype(complex).T), complex), (len(pts),))
        bad_pt = ~np.isfinite(vals) | (np.abs(vals.imag) > 0)
        if bad_pt.any():
            j = int(np.flatnonzero(bad_pt)[0])
            raise InputError(
                f"regressor {name} = {e} is not real and finite at "
                f"{dict(zip(map(str, syms), np.round(pts[j], 3).tolist()))} (value "
                f"{complex(vals[j]):.4g}): the plant (1) has real, smooth regressors")
    return None


def check_regressors(phi, states) -> None:
    """Every entry of the ``n x q`` regressor matrix (see :func:`check_regressor`)."""
    rows = phi.tolist() if hasattr(phi, "tolist") else list(phi)
    for i, row in enumerate(rows):
        for j, e in enumerate(row):
            check_regressor(e, states, f"phi_{i + 1}[{j}]" if len(row) > 1 else f"phi_{i + 1}")


# ----------------------------------------------------------------------------- horizon
#: ln of the largest float64: e^x overflows for x > 709.78
LOG_DBL_MAX = math.log(np.finfo(float).max)

#: headroom kept below the float64 limit of ``mu^2 = e^(2 lambda t)``, in ``ln``: the loop
#: multiplies ``mu^2`` by gains and squared states, so the usable horizon stops a factor
#: ``e^10`` (2.2e4) short of it
OVERFLOW_MARGIN = 10.0

#: What the round-off does, measured on Section V (Theorems 1 and 2; lambda 0.15..2.4;
#: atol 1e-8..1e-17; rtol 1e-12..1e-4; x0 scaled by 0.01..10; 36 runs each engine):
#: with the CasADi engine (exact Jacobian, law defined on trial points) no run broke before
#: mu^2 overflows: lambda = 0.6 runs to 590 s with a dissipation margin of 5e-13 V(0) and
#: xi drifting by 2e-8, and fails at 591.67 s, where e^(2 lambda t) leaves float64. The
#: v0.1 engine broke much earlier, at lambda t = 54..91, bounded below by
#: ``2.2 ln(scale/atol) + 13.5`` (capped at 70): 144.8 s for Theorem 2 at lambda = 0.6.
#: The tolerances are therefore not a term of :func:`usable_horizon` today.
ROUND_OFF_V01 = {"slope": 2.2, "offset": 13.5, "cap": 70.0}


def overflow_horizon(lam: float) -> float:
    r"""``t`` where :math:`\mu^2 = e^{2 \lambda t}` leaves float64:
    :math:`\ln(\mathrm{DBL\_MAX})/(2 \lambda)`.

    :math:`354.9 / \lambda` s; infinite for :math:`\lambda = 0`.

    Examples
    --------
    >>> from adaptivebook.core.validation import overflow_horizon
    >>> round(overflow_horizon(1.0), 2)
    354.89
    """
    lam = check_nonnegative(lam, "lam")
    return math.inf if lam == 0 else LOG_DBL_MAX / (2.0 * lam)


def usable_horizon(lam: float, rtol: float = 1e-9, atol: float = 1e-14,
                   scale: float = 1.0) -> float:
    r"""The horizon a run with decay rate ``lambda`` can use:
    :math:`(\ln \mathrm{DBL\_MAX} - 10)/(2 \lambda)`.

    The controllers multiply the states by :math:`\mu = e^{\lambda t}` and the
    adaptation laws by :math:`\mu^2`. Two limits were measured on Section V
    (see :data:`ROUND_OFF_V01`):

    * float range: :math:`\mu^2` overflows at
      :math:`t = \ln(\mathrm{DBL\_MAX})/(2 \lambda) = 354.9/\lambda`
      (:func:`overflow_horizon`); the usable horizon keeps a factor :math:`e^{10}`
      below it, :math:`349.9/\lambda`: 583.2 s for :math:`\lambda = 0.6`;
    * round-off amplified by ``mu``: it broke the v0.1 engine at ``lambda t``
      no earlier than :math:`\min(2.2 \ln(\mathrm{scale}/\mathrm{atol}) + 13.5, 70)` (144.8 s for
      Theorem 2 at :math:`\lambda = 0.6`); the current engine showed no break before
      the float limit for any of the tolerances tried (atol 1e-8..1e-17, rtol
      1e-12..1e-4), so ``rtol``, ``atol`` and ``scale`` are checked but do not
      shorten the horizon.

    Parameters
    ----------
    lam : float
        :math:`\lambda \ge 0`; ``0`` has no limit.
    rtol, atol : float
        The solver tolerances (validated).
    scale : float
        The states' scale, e.g. :math:`\max |x_0|` (validated).

    Examples
    --------
    >>> from adaptivebook.core.validation import usable_horizon
    >>> round(usable_horizon(0.6), 1)
    583.2
    >>> usable_horizon(0.0)
    inf
    """
    lam = check_nonnegative(lam, "lam")
    check_solver_options(rtol=rtol, atol=atol)
    check_nonnegative(scale, "scale")
    if lam == 0:
        return math.inf
    return (LOG_DBL_MAX - OVERFLOW_MARGIN) / (2.0 * lam)


def check_horizon(lam: float, tf: float, t0: float = 0.0, rtol: float = 1e-9,
                  atol: float = 1e-14, scale: float = 1.0, action: str = "error",
                  what: str = "tf") -> float:
    r"""Refuse (``action="error"``) or warn (``"warn"``) about ``tf`` beyond :func:`usable_horizon`.

    Returns the usable horizon. ``simulate`` warns (a run past the float
    range then stops with a :class:`~adaptivebook.sim.simulator.SimulationError`
    that names :math:`\mu^2`); ``adaptivebook reproduce`` refuses.

    Examples
    --------
    >>> from adaptivebook.core.validation import check_horizon
    >>> check_horizon(0.6, 600.0)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    adaptivebook.core.validation.HorizonError: tf=600 is beyond the usable horizon of 583.2 s ...
    """
    T = usable_horizon(lam, rtol, atol, scale)
    if tf <= T * (1 + 1e-12):  # mu = e^(lambda t) depends on t itself, not on tf - t0
        return T
    lam = float(lam)
    mu = math.exp(min(lam * tf, LOG_DBL_MAX))
    mu_s = f"{mu:.2g}" if lam * tf < LOG_DBL_MAX else f"e^{lam * tf:.4g} (beyond float64)"
    over = 2 * lam * tf - LOG_DBL_MAX
    where = (f"e^(2 lambda t) = e^{2 * lam * tf:.4g} is beyond float64 (e^709.78)" if over > 0
             else f"e^(2 lambda t) = {math.exp(2 * lam * tf):.3g} is within a factor "
                  f"e^{-over:.3g} of the float64 limit")
    msg = (f"{what}={tf:g} is beyond the usable horizon of {T:.4g} s for lambda = {lam:g}: at "
           f"t = {tf:g} s, e^(lambda t) = {mu_s} and {where}; the adaptation laws multiply "
           f"mu^2 by gains and squared states, and mu^2 overflows at t = "
           f"{overflow_horizon(lam):.4g} s = ln(DBL_MAX)/(2 lambda). Shorten {what}")
    if action == "warn":
        warnings.warn(msg + (" (the run will stop there with a SimulationError naming it)"
                             if tf > overflow_horizon(lam) else ""), HorizonWarning,
                      stacklevel=user_stacklevel())
        return T
    raise HorizonError(msg)


# ----------------------------------------------------------------------------- segments
#: refuse a run with more solver segments than this. One segment (a solver restart and its
#: dense samples) costs about 8 ms and 15 KB (measured: Theorem 2, Switching(omega=1e4),
#: tf = 1, 3184 segments, 8.6 ms and 14 KB each; omega=1e3: 11 ms, 18 KB), so 50 000
#: segments are about 7 min and 0.75 GB
MAX_SEGMENTS = 50_000
#: warn above this many segments (about 40 s)
WARN_SEGMENTS = 5_000
#: measured cost of one segment, s and bytes
SEGMENT_COST = (8e-3, 15e3)


def count_segments(signals, t0: float, tf: float) -> int:
    """Solver segments of a run: 1 + the jumps of all signals in ``(t0, tf)``, counted
    without listing them when the signal knows its rate (``n_breakpoints``)."""
    total = 0
    for s in signals:
        nb = getattr(s, "n_breakpoints", None)
        total += int(nb(t0, tf)) if nb is not None else len(s.breakpoints(t0, tf))
    return total + 1


def check_segments(signals, t0: float, tf: float, max_segments: int = MAX_SEGMENTS,
                   warn_segments: int = WARN_SEGMENTS) -> int:
    """Refuse a run past ``max_segments`` solver restarts, warn past ``warn_segments``.

    Examples
    --------
    >>> from adaptivebook.core.validation import check_segments
    >>> from adaptivebook.model.signals import Switching
    >>> check_segments([Switching([1.0], omega=1e6)], 0.0, 10.0)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    adaptivebook.core.validation.SegmentBudgetError: 3183099 solver segments ...
    """
    n = count_segments(signals, t0, tf)
    if n <= warn_segments:
        return n
    sec, byt = SEGMENT_COST[0] * n, SEGMENT_COST[1] * n
    rates = [f"{getattr(s, 'label', None) or type(s).__name__.lstrip('_')}(omega={s.omega:g})"
             for s in signals if getattr(s, "omega", 0)]
    msg = (f"{n} solver segments over [{t0:g}, {tf:g}] s (the solver restarts at every jump "
           f"of {', '.join(rates) or 'theta(t), b(t)'}): about {format_duration(sec)} and "
           f"{byt / 1e9:.3g} GB of samples at {SEGMENT_COST[0] * 1e3:g} ms and "
           f"{SEGMENT_COST[1] / 1e3:g} KB per segment")
    if n > max_segments:
        raise SegmentBudgetError(msg + f"; refused above {max_segments} segments: shorten tf "
                                 "or lower omega (max_segments raises the limit)")
    warnings.warn(msg, SegmentWarning, stacklevel=user_stacklevel())
    return n


def format_duration(sec: float) -> str:
    """``sec`` in the unit a reader takes in: s below 2 min, min below 2 h, else h.

    Examples
    --------
    >>> from adaptivebook.core.validation import format_duration
    >>> format_duration(30), format_duration(840), format_duration(9000)
    ('30 s', '14 min', '2.5 h')
    """
    if sec < 120:
        return f"{sec:.0f} s"
    if sec < 7200:
        return f"{sec / 60:.0f} min"
    return f"{sec / 3600:.1f} h"


# ----------------------------------------------------------------------------- failures
def explain_failure(t: float, lam: float = 0.0, message: str = "", rtol: float = 1e-9,
                    atol: float = 1e-14, scale: float = 1.0, xi: float | None = None,
                    xi_max: float | None = None, k=None, eps_psi: float | None = None) -> str:
    r"""Why a run broke at ``t``: which quantity overflowed or which round-off grew, and why.

    Returns a sentence to append to the solver's message. It names :math:`\mu = e^{\lambda t}` and
    :math:`\mu^2` (float range), the gains :math:`\kappa` (huge ``k`` or
    ``lambda``, tiny ``eps_psi``), :math:`N(\xi)` (its largest argument) and the
    round-off horizon; it never blames :math:`\xi(0)`.

    Examples
    --------
    >>> from adaptivebook.core.validation import explain_failure
    >>> print(explain_failure(144.8, lam=0.6, message="xi=-1375245 < 0"))  # doctest: +ELLIPSIS
    e^(lambda t) = 5.4e+37 at t = 144.8 s amplifies the solver's round-off ...
    """
    lam = float(lam) if lam is not None and math.isfinite(float(lam)) else 0.0
    lt = lam * t
    parts = []
    if lt > LOG_DBL_MAX:
        parts.append(f"mu = e^(lambda t) = e^{lt:.4g} overflows float64 (largest e^709.78) at "
                     f"t = {t:.6g} s: lambda = {lam:g} allows at most t = "
                     f"{LOG_DBL_MAX / lam:.4g} s for mu and {overflow_horizon(lam):.4g} s for "
                     "mu^2 = e^(2 lambda t)")
    elif 2 * lt > LOG_DBL_MAX:
        parts.append(f"mu^2 = e^(2 lambda t) = e^{2 * lt:.4g} overflows float64 at t = {t:.6g} s"
                     f" (lambda = {lam:g}: the limit is t = {overflow_horizon(lam):.4g} s)")
    elif lam > 0 and lt > 20.0:
        T = usable_horizon(lam, rtol, atol, scale)
        parts.append(
            f"e^(lambda t) = {math.exp(lt):.2g} at t = {t:.6g} s amplifies the solver's "
            f"round-off (rtol={float(np.max(rtol)):g}, atol={float(np.min(atol)):g}) in "
            "s = mu z and the adaptation laws (mu^2): the trouble is numerical, not the "
            f"initial state; for lambda = {lam:g} the usable horizon is {T:.4g} s "
            "(usable_horizon), tighter tolerances or a smaller lambda delay the break")
    if xi_max is not None and xi is not None and math.isfinite(xi) and xi > xi_max:
        parts.append(f"N(xi) overflows float64 at xi = {xi:.6g} > {xi_max:.4g}, the largest "
                     "argument of this Nussbaum function; xi grows with int kappa s_n^2, which "
                     "huge gains or round-off amplified by mu drive up")
    kk = np.atleast_1d(np.asarray(k, float)) if k is not None else np.zeros(0)
    if (kk.size and np.max(np.abs(kk)) > 1e100) or (lam > 1e100) or (
            eps_psi is not None and 0 < eps_psi < 1e-100):
        given = [f"lambda = {lam:g}"] + ([f"k = {kk.tolist()}"] if kk.size else []) + (
            [f"eps_psi = {eps_psi:g}"] if eps_psi is not None else [])
        parts.append(f"kappa overflows: it grows with k_i, lambda and 1/eps_psi "
                     f"({', '.join(given)}), and products of these exceed float64")
    if not parts and ("Numerical result out of range" in message or "overflow" in message):
        parts.append(f"a quantity overflowed float64 at t = {t:.6g} s (mu = e^(lambda t) = "
                     f"e^{lt:.4g}, kappa or N(xi))")
    return "; ".join(parts)


# ----------------------------------------------------------------------------- loops
def check_closed_loop(loop) -> dict:
    """``simulate`` needs a loop without external inputs; an open plant gets a clear error."""
    info = getattr(loop, "_adaptivebook", None) or {}
    role = info.get("role")
    if role == "controller":
        raise InputError(f"{loop.name!r} is a controller: simulate needs a closed loop "
                         "(closed_loop(plant, controller))")
    if info and role != "loop":
        raise InputError(f"{loop.name!r} is an open plant: simulate needs a closed loop "
                         "(closed_loop(plant, controller))")
    if not hasattr(loop, "nstates") or not hasattr(loop, "ninputs"):
        raise InputTypeError(f"simulate needs a closed loop (closed_loop(plant, controller)), "
                             f"got {type(loop).__name__}")
    if loop.ninputs:
        raise InputError(f"{loop.name!r} has {loop.ninputs} external input(s) "
                         f"{list(loop.input_labels)}: simulate needs a closed loop "
                         "(closed_loop(plant, controller))")
    return info


def check_signal_names(plant, controller) -> None:
    """A plant's states and outputs must not be named like the controller's own signals.

    The loop's outputs are looked up by name (``analysis.signal(res, "u")``,
    ``xi``, ``theta_hat1`` ...): a plant state named ``u`` or ``xi`` would be
    read as the controller's.

    Examples
    --------
    >>> import adaptivebook as ab, sympy as sp
    >>> u, x2 = sp.symbols("u x2")
    >>> sysm = ab.StrictFeedback([u, x2], [[0], [u]])
    >>> ctrl = ab.theorem1_controller(sysm, lam=0.5, delta=0, k=1, Gamma=1, rho_hat0=1)
    >>> ab.closed_loop(sysm.plant(theta=[1.0], b=1.0), ctrl)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    adaptivebook.core.validation.InputError: plant state or output names ['u'] are also ...
    """
    own = set(controller.output_labels) | set(controller.state_labels) | {"u"}
    theirs = list(dict.fromkeys([*plant.state_labels, *plant.output_labels]))
    clash = [s for s in theirs if s in own]
    if clash:
        raise InputError(
            f"plant state or output names {clash} are also signals of controller "
            f"'{controller.name}' ({sorted(own)}): the loop's signals are read by name, so "
            "the plant's would be taken for the controller's; rename the states (e.g. x1, x2)")


def check_assumptions_over(theta, b, delta, direction: int, t0: float, tf: float, *,
                           who: str = "the law", constant_b: bool = False,
                           where: str = "the simulated", stacklevel: int = 3) -> None:
    r"""Assumptions 1-3 over the simulated horizon ``[t0, tf]`` (not a fixed window).

    :math:`b(t)` must keep one sign (and the sign ``direction`` when it is not 0: a
    law that assumes the control direction): an error. :math:`\theta(t)` must stay
    within ``delta`` of its nominal value, and :math:`b(t)` stay constant when
    ``constant_b``: a warning (the Lyapunov argument no longer holds, the run
    may still be instructive). ``who`` names the law in the messages.

    Examples
    --------
    >>> from adaptivebook.core.validation import check_assumptions_over
    >>> from adaptivebook.model.signals import Constant
    >>> check_assumptions_over(None, Constant(2.0), None, -1, 0.0, 1.0, who="MRAC")
    ... # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    adaptivebook.core.validation.InputError: controller direction -1 but sgn b(t) = 1: MRAC ...
    """
    if b is not None:
        sgn_b = b.sign(t0, tf)
        if sgn_b == 0:
            grid = b.sample_grid(t0, tf)
            vals = b.values(grid)[0]
            i = int(np.flatnonzero(np.sign(vals) != np.sign(vals[0]))[0]) if vals[0] != 0 else 0
            raise InputError(
                f"b(t) changes sign or vanishes at t = {grid[i]:.4g} s (within {where} "
                f"[{t0:g}, {tf:g}] s): Assumptions 2 and 3 need b(t) bounded away from zero "
                "with a fixed sign")
        if direction and sgn_b != direction:
            raise InputError(
                f"controller direction {direction} but sgn b(t) = {sgn_b}: {who} needs the "
                "true control direction (Assumption 2); a Nussbaum design (theorem2_controller, "
                "nussbaum_tracking_controller) does not")
        if constant_b and b.radius(t0=t0, tf=tf) > 0:
            warnings.warn(
                f"b(t) varies by {b.radius(t0=t0, tf=tf):.4g} over [{t0:g}, {tf:g}] s but {who} "
                "assumes a constant b: its Lyapunov argument does not hold (a practical or "
                "congelation design covers a time-varying b)", stacklevel=stacklevel)
    if theta is not None and delta is not None:
        r = theta.radius(t0=t0, tf=tf)
        if r > delta * (1 + 1e-12):
            grid = theta.sample_grid(t0, tf)
            dev = np.linalg.norm(theta.values(grid) - theta.nominal[:, None], axis=0)
            over = np.flatnonzero(dev > delta * (1 + 1e-12))
            t_out = float(grid[int(over[0])]) if over.size else t0
            if constant_b and delta == 0:  # a law without congelation: theta constant
                warnings.warn(
                    f"theta(t) varies by {r:.4g} around its nominal value (first at t = "
                    f"{t_out:.4g} s of [{t0:g}, {tf:g}] s) but {who} assumes a constant theta: "
                    "its Lyapunov argument does not hold (a practical or congelation design "
                    "covers a time-varying theta)", stacklevel=stacklevel)
                return
            warnings.warn(
                f"theta(t) varies by {r:.4g} around its nominal value, more than "
                f"delta={delta:g} (first at t = {t_out:.4g} s of [{t0:g}, {tf:g}] s): "
                "Assumption 1 (known radius) is broken and the Lyapunov argument no longer "
                "holds", stacklevel=stacklevel)
