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
    "Expression",
    "TraceError",
    "trace_signal",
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

    **The compiled back end's hook.** The default back end (CVODES on the loop's
    one expression graph) integrates a signal without calling Python when the
    signal gives its expression of ``t`` on each segment between its jumps:

    * ``segment_numbers(ta, tb)``: the numbers that fix the signal on
      ``(ta, tb)`` (a 1-D array, of the same size on every segment);
    * ``segment_sx(t, z)``: the ``dim`` values as CasADi expressions of the
      symbol ``t`` and the numbers ``z`` (only of them: everything that differs
      between two instances of the class goes into the numbers, since one compiled
      integrator serves every instance of a class with numbers of the same size);
    * optionally ``segment_key()``: a string naming the expression's structure when
      it differs between instances of one class.

    A signal without them (``segment_numbers`` returning ``None``) runs on scipy.
    A plain function, a :class:`Custom` signal or an :class:`Expression` is traced
    into such an expression for you (:func:`trace_signal`); the hook is for what a
    trace cannot see (a Python branch between jumps declared by ``breakpoints``).

    Examples
    --------
    >>> from adaptivebook.model.signals import Constant
    >>> theta = Constant([1.0, -2.0])
    >>> theta(3.0).tolist()
    [1.0, -2.0]

    A signal of your own on the compiled back end: a sinusoid plus a jump at
    ``t_jump``, whose level on a segment is one of its numbers.

    >>> import casadi as ca
    >>> import numpy as np
    >>> from adaptivebook.model.signals import Signal
    >>> class SineAndJump(Signal):
    ...     def __init__(self, base, amp, omega, jump, t_jump):
    ...         self.nominal = np.array([base])
    ...         self.amp, self.omega, self.jump, self.t_jump = amp, omega, jump, t_jump
    ...     def __call__(self, t):
    ...         level = self.jump if t >= self.t_jump else 0.0
    ...         return np.array([self.nominal[0] + level + self.amp * np.sin(self.omega * t)])
    ...     def breakpoints(self, t0, tf):
    ...         return [self.t_jump] if t0 < self.t_jump < tf else []
    ...     def segment_numbers(self, ta, tb):  # the level is constant between the jumps
    ...         level = self.jump if 0.5 * (ta + tb) >= self.t_jump else 0.0
    ...         return np.array([self.nominal[0] + level, self.amp, self.omega])
    ...     def segment_sx(self, t, z):
    ...         return [z[0] + z[1] * ca.sin(z[2] * t)]
    >>> th = SineAndJump(1.0, 0.2, 2.0, 0.5, 5.0)
    >>> t = ca.SX.sym("t")
    >>> f = ca.Function("f", [t], th.segment_sx(t, th.segment_numbers(5.0, 10.0)))
    >>> bool(abs(float(f(6.0)) - th(6.0)[0]) < 1e-15)
    True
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

    def __getstate__(self):  # the kept samples and a trace are rebuilt, not pickled
        return {k: v for k, v in self.__dict__.items()
                if k not in ("_window_values", "_trace_memo")}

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

    def segment_numbers_many(self, cuts) -> np.ndarray:
        """:meth:`segment_numbers` of every segment between ``cuts``, one row each."""
        return np.repeat(self.nominal[None, :], np.size(cuts) - 1, axis=0)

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

    def segment_numbers_many(self, cuts) -> np.ndarray:
        """:meth:`segment_numbers` of every segment between ``cuts``, one row each (the
        levels themselves, picked by the sign at each midpoint).

        Examples
        --------
        >>> from adaptivebook.model.signals import Switching
        >>> Switching([2.0], relative=0.5, omega=1.0).segment_numbers_many([0, 3, 6]).tolist()
        [[3.0], [1.0]]
        """
        c = np.asarray(cuts, float)
        sq = np.sign(np.sin(self.omega * (0.5 * (c[:-1] + c[1:])) + self.phase))
        return np.stack([self._levels[float(v)] for v in sq]) if sq.size else np.zeros(
            (0, self.dim))

    def segment_sx(self, t, z) -> list:
        """The signal on a segment: its numbers ``z`` (the level)."""
        return [z[i] for i in range(self.dim)]

    def radius(self, center=None, t0: float = 0.0, tf: float = 20.0) -> float:
        """The larger distance of the two levels from ``center`` (the nominal value by default)."""
        c = self.nominal if center is None else _finite_vector(center, "center")
        up = self.nominal * (1 + self.relative)
        down = self.nominal * (1 - self.relative)
        return float(max(np.linalg.norm(up - c), np.linalg.norm(down - c)))


# ----------------------------------------------------------------------------- tracing
class TraceError(Exception):
    """A function of ``t`` that cannot be written as a CasADi expression (the message says why)."""


#: the sample times at which a traced expression is compared with the function
_TRACE_TIMES = (0.0, 0.0731, 0.3719, 1.1417, 2.5183, 4.3307, 6.6871, 9.1153, 13.2917, 19.7043)
#: largest relative difference accepted between the traced expression and the function
_TRACE_RTOL = 1e-12
#: the operations of CasADi that jump (a signal using one jumps where it declares or not)
_JUMP_OPS = None


def _jump_ops():
    global _JUMP_OPS
    if _JUMP_OPS is None:
        import casadi as ca

        _JUMP_OPS = {getattr(ca, n) for n in ("OP_SIGN", "OP_FLOOR", "OP_CEIL", "OP_FMOD",
                                               "OP_REMAINDER", "OP_LT", "OP_LE", "OP_EQ",
                                               "OP_NE", "OP_NOT", "OP_AND", "OP_OR",
                                               "OP_IF_ELSE_ZERO", "OP_COPYSIGN")
                     if hasattr(ca, n)}
    return _JUMP_OPS


import threading as _threading  # noqa: E402

_FLOAT_LOCK = _threading.RLock()
#: the traced expressions mapped over many times, by (structure, number of times)
_TRACE_MAPS: dict = {}


class NoFloat:
    """While tracing: ``float(t)`` (``math.sin(t)`` ...) raises instead of giving NaN.

    CasADi turns a symbolic expression into ``nan`` when Python asks for a float;
    a traced function that does so would be a constant NaN. Only expressions that
    are not constant are refused (``float(SX(2.0))`` stays 2.0), so another thread
    that meets the patch meanwhile gets an error where it would have got a NaN.
    """

    def __enter__(self):
        import casadi as ca

        _FLOAT_LOCK.acquire()
        self._orig = ca.SX.__float__

        def no_float(x, _orig=self._orig):
            if not x.is_constant():
                raise TypeError(f"{x} is symbolic here: t was turned into a Python float "
                                "(math.sin(t), float(t), ...); write numpy's functions "
                                "(np.sin(t), np.exp(t), ...), which work on a symbolic t")
            return _orig(x)

        ca.SX.__float__ = no_float
        return self

    def __exit__(self, *exc):
        import casadi as ca

        ca.SX.__float__ = self._orig
        _FLOAT_LOCK.release()
        return False


def user_line(err, func) -> str:
    """``file:line: code`` of the last frame of the traceback in the caller's own code."""
    import linecache
    import os

    here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    skip = [here]
    for mod in ("casadi", "numpy", "sympy"):
        m = __import__("sys").modules.get(mod)
        if m is not None and getattr(m, "__file__", None):
            skip.append(os.path.dirname(os.path.abspath(m.__file__)))
    code = getattr(func, "__code__", None)
    own = os.path.abspath(code.co_filename) if code is not None else None
    found = None
    tb = err.__traceback__
    while tb is not None:
        fn = os.path.abspath(tb.tb_frame.f_code.co_filename)
        if fn == own or not any(fn.startswith(d) for d in skip):
            found = (fn, tb.tb_lineno)
        tb = tb.tb_next
    if found is None:
        return ""
    text = linecache.getline(found[0], found[1]).strip()
    return f"{os.path.basename(found[0])}:{found[1]}" + (f": {text}" if text else "")


def short_error(err) -> str:
    text = str(err).strip()
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    msg = lines[-1] if lines else repr(err)
    if ".cpp:" in msg:  # CasADi's own location prefix
        msg = msg.split(": ", 1)[-1]
    if "truth value" in msg and "symbolic" in msg:
        msg = ("a Python branch (if, while, and/or, min/max) on the value of a symbol; write "
               "it as an expression: (t >= 5.0) * a, np.where(t < 5.0, a, b)")
    return f"{type(err).__name__}: {msg}"[:300]


def sx_entries(raw, dim: int, name: str) -> list:
    import casadi as ca

    if isinstance(raw, ca.SX):
        items = [raw[i] for i in range(raw.numel())] if raw.numel() != 1 else [raw]
    elif isinstance(raw, (ca.MX, ca.DM)):
        raise TraceError(f"{name}(t) returned a CasADi {type(raw).__name__}, not an SX "
                         "expression of t")
    else:
        try:
            arr = np.asarray(raw, dtype=object).ravel()
        except ValueError as err:
            raise TraceError(f"{name}(t) returned {raw!r}: {err}") from None
        items = []
        for e in arr:
            if isinstance(e, ca.SX):
                if e.numel() != 1:
                    raise TraceError(f"{name}(t) returned a nested {e.shape} expression")
                items.append(e)
            elif isinstance(e, (bool, np.bool_, int, float, np.integer, np.floating)):
                items.append(ca.SX(float(e)))
            else:
                raise TraceError(f"{name}(t) returned {type(e).__name__} {e!r} on a symbolic t "
                                 "(not a number or an expression of t)")
    if len(items) != dim:
        raise TraceError(f"{name}(t) returned {len(items)} entries on a symbolic t, expected "
                         f"{dim}")
    return items


def _lift_constants(t, entries):
    """The expression with its numbers as inputs: ``(Function(t, z), z values, has jumps)``.

    Two functions that differ only in their numbers (a study's family) then share one
    expression, hence one compiled integrator. Exponents of constant powers stay.
    """
    import casadi as ca

    f = ca.Function("traced", [t], [ca.vertcat(*entries)])
    tn = ca.SX.sym("t")
    work, outs, vals, zs = {}, [ca.SX(0)] * len(entries), [], []
    jumps = False

    def value(w):
        v = work[w]
        if isinstance(v, list):  # a constant: lifted on first use
            if v[1] is None:
                v[1] = ca.SX.sym(f"c{len(zs)}")
                zs.append(v[1])
                vals.append(v[0])
            return v[1]
        return v

    for k in range(f.n_instructions()):
        op = f.instruction_id(k)
        i, o = f.instruction_input(k), f.instruction_output(k)
        if op == ca.OP_CONST:
            work[o[0]] = [float(f.instruction_constant(k)), None]
        elif op == ca.OP_INPUT:
            work[o[0]] = tn
        elif op == ca.OP_OUTPUT:
            outs[o[1]] = value(i[0])
        else:
            jumps = jumps or op in _jump_ops()
            if len(i) == 1:
                work[o[0]] = ca.SX.unary(op, value(i[0]))
            elif op == ca.OP_CONSTPOW and isinstance(work[i[1]], list):
                work[o[0]] = ca.SX.binary(op, value(i[0]), ca.SX(work[i[1]][0]))
            else:
                work[o[0]] = ca.SX.binary(op, value(i[0]), value(i[1]))
    z = ca.vertcat(*zs) if zs else ca.SX(0, 1)
    return ca.Function("traced_lifted", [tn, z], [ca.vertcat(*outs)]), np.array(vals), jumps


def trace_signal(func: Callable, dim: int, name: str = "signal", times=None):
    r"""``func(t)`` as a CasADi expression of ``t``, checked against ``func`` itself.

    ``func`` is called once with a CasADi ``SX`` symbol ``t``: arithmetic, powers
    and numpy's functions (``np.sin``, ``np.cos``, ``np.exp``, ``np.tanh``,
    ``np.sqrt``, ``np.abs``, ``np.sign``, ``np.arctan``, ``np.minimum``, ``np.where``
    ...) work on it; a Python branch on the value of ``t`` (an ``if`` on it) or
    :mod:`math` (``math.sin(t)``) do not. The expression's numbers are lifted out
    as inputs, so functions that differ only in their numbers share one expression
    (and one compiled integrator; numbers that coincide within one function count
    as one, and CasADi writes some, such as :math:`2t`, as operations).
    The expression must equal ``func`` to :math:`10^{-12}` (relative) at ten sample
    times in :math:`[0, 20]` s, else it is not trusted.

    Returns
    -------
    (casadi.Function, numpy.ndarray, bool)
        ``fn(t, z)`` giving the ``dim`` values, the numbers ``z`` and whether the
        expression has an operation that jumps (a sign, a comparison, a floor ...).

    Raises
    ------
    TraceError
        Why ``func`` cannot be traced, with the line of ``func`` that stopped it.

    Examples
    --------
    >>> import numpy as np
    >>> from adaptivebook.model.signals import trace_signal
    >>> fn, z, jumps = trace_signal(lambda t: 1.0 + 0.2 * np.sin(3.0 * t), 1)
    >>> sorted(z.tolist()), jumps, bool(abs(float(fn(0.5, z)) - 1 - 0.2 * np.sin(1.5)) < 1e-15)
    ([0.2, 1.0, 3.0], False, True)
    >>> import math
    >>> trace_signal(lambda t: math.sin(t), 1)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    adaptivebook.model.signals.TraceError: signal(t) cannot be traced: TypeError: ...
    """
    import warnings

    import casadi as ca

    t = ca.SX.sym("t")
    try:
        with warnings.catch_warnings(), NoFloat():
            warnings.simplefilter("ignore")
            raw = func(t)
    except TraceError:
        raise
    except Exception as err:  # noqa: BLE001 - any failure of the caller's code on a symbol
        where = user_line(err, func)
        raise TraceError(f"{name}(t) cannot be traced: {short_error(err)}"
                         + (f" (at {where})" if where else "")) from None
    entries = sx_entries(raw, dim, name)
    for e in entries:
        free = ca.symvar(e)
        if any(not ca.is_equal(v, t) for v in free):
            raise TraceError(f"{name}(t) returned an expression of other symbols than t")
    fn, z, jumps = _lift_constants(t, entries)
    ts = np.asarray(_TRACE_TIMES if times is None else times, float)
    want = np.column_stack([checked_value(func(float(s)), float(s), name, dim) for s in ts])
    got = np.column_stack([np.asarray(fn(float(s), z), float).ravel() for s in ts])
    scale = max(float(np.max(np.abs(want))), 1e-300)
    with np.errstate(invalid="ignore"):
        bad = ~(np.abs(got - want) <= _TRACE_RTOL * np.maximum(np.abs(want), 1e-6 * scale))
    if bad.any():
        j, m = np.argwhere(bad)[0][::-1]
        raise TraceError(
            f"{name}(t) traced on a symbolic t gives {got[m, j]:.17g} at t = {ts[j]:g}, the "
            f"function {want[m, j]:.17g}: the function does not compute the same thing on a "
            "symbol (a branch on t's value, random numbers or a state of its own?); its "
            "trace is not trusted")
    return fn, z, jumps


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
    trace : bool
        Try to write ``func`` as an expression of ``t`` (:func:`trace_signal`), so
        that the compiled back end integrates it without calling Python (default).
        A function that cannot be traced (a branch on the value of ``t``,
        :mod:`math` functions) runs on scipy; ``res.backend_reason`` says which
        line stopped the trace. The trace is used only where it equals the
        function at ten sample times (to :math:`10^{-12}`, relative).

    Examples
    --------
    >>> from adaptivebook.model.signals import Custom
    >>> import math
    >>> b = Custom(lambda t: 1.0 + 0.1 * math.cos(t), nominal=1.0)
    >>> round(float(b(0.0)[0]), 3)
    1.1
    >>> print(b.segment_why())  # doctest: +ELLIPSIS
    func(t) cannot be traced: TypeError: ... t was turned into a Python float ... (at <doctest ...
    >>> import numpy as np
    >>> Custom(lambda t: 1.0 + 0.1 * np.cos(t), nominal=1.0).segment_why()
    ''
    """

    @property
    def _keep_samples(self) -> bool:
        """Your function is called afresh every time; its trace, an expression, is pure."""
        return not isinstance(self._traced(), str)

    def __init__(self, func: Callable, nominal, breakpoints: Callable | None = None,
                 label: str | None = None, trace: bool = True):
        if not callable(func):
            raise InputTypeError(f"func must be a callable f(t), got {func!r}")
        if breakpoints is not None and not callable(breakpoints):
            raise InputTypeError(
                f"breakpoints must be a callable breakpoints(t0, tf), got {breakpoints!r}")
        self.func = func
        self.nominal = _finite_vector(nominal, "nominal")
        self._breakpoints = breakpoints
        self.label = label
        self.trace = _validation.check_flag(trace, "trace")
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

    # the compiled back end: the function traced into an expression of t ------------------
    def _traced(self):
        """``(fn, numbers, jumps, key)`` of the trace, or the reason there is none (a str)."""
        memo = self.__dict__.get("_trace_memo")
        if memo is None:
            if not self.trace:
                memo = f"{self._name}(t) is a Custom signal with trace=False"
            else:
                try:
                    fn, z, jumps = trace_signal(self.func, self.dim, self._name)
                    from ..core.engine import content_hash

                    memo = (fn, z, jumps, "traced:" + content_hash(fn))
                except TraceError as err:
                    memo = str(err)
                except InputError as err:  # the function refused a sample time
                    memo = f"{self._name}(t) cannot be traced: {err}"
            object.__setattr__(self, "_trace_memo", memo)
        return memo

    def segment_why(self) -> str:
        """Why the compiled back end cannot integrate this signal (``""``: it can)."""
        tr = self._traced()
        if isinstance(tr, str):
            return tr
        if tr[2] and self._gain_sign is not None and self._breakpoints is None:
            return (f"{self._name}(t) plays the plant's b(t) and jumps (a sign, comparison or "
                    "floor in its expression) without declared breakpoints: its sign is "
                    "checked at every solver step on scipy; declare its jumps with "
                    "breakpoints= to run it compiled")
        return ""

    def segment_numbers(self, ta: float, tb: float) -> np.ndarray | None:
        """The numbers of the traced expression (``None``: see :meth:`segment_why`); for an
        expression that jumps, the segment's ends ``ta, tb`` too."""
        if self.segment_why():
            return None
        fn, z, jumps, _ = self._traced()
        return np.concatenate([z, [ta, tb]]) if jumps else z.copy()

    def segment_sx(self, t, z) -> list | None:
        r"""The traced expression of ``t`` with the numbers ``z``.

        An expression that jumps (a sign, a comparison) is read at ``t`` kept
        :math:`10^{-12} \max(1, |t_b|)` inside the segment ``(ta, tb)``: at the
        segment's ends, where the solver evaluates it too, it gives the level of the
        segment and not the one across the jump (``sin`` of a rounded :math:`k\pi` has
        either sign).
        """
        if self.segment_why():
            return None
        import casadi as ca

        fn, _, jumps, _ = self._traced()
        if jumps:
            n = z.numel() - 2
            ta, tb = z[n], z[n + 1]
            eps = 1e-12 * ca.fmax(1.0, ca.fabs(tb))
            t = ca.fmin(ca.fmax(t, ta + eps), tb - eps)
            z = z[:n] if n else ca.SX(0, 1)
        return ca.vertsplit(fn(t, z))

    def segment_key(self) -> str:
        """What the expression depends on besides its numbers (its structure)."""
        tr = self._traced()
        return tr[3] if not isinstance(tr, str) else type(self).__name__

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

    def _traced_values(self, T) -> np.ndarray | None:
        """The traced expression at the times ``T`` in one mapped call (``None``: no trace,
        or a value that is not finite, which the function itself then reports)."""
        tr = self._traced()
        if isinstance(tr, str) or T.size < 16:
            return None
        key = (tr[3], T.size)  # one mapped Function per structure and size, for every signal
        F = _TRACE_MAPS.get(key)
        if F is None:
            if len(_TRACE_MAPS) >= 64:
                _TRACE_MAPS.pop(next(iter(_TRACE_MAPS)))
            F = _TRACE_MAPS[key] = tr[0].map(T.size)
        vals = np.asarray(F(T[None, :], tr[1]), float).reshape(self.dim, T.size)
        return vals if np.all(np.isfinite(vals)) else None

    def values(self, times) -> np.ndarray:
        """Values at many times; on a sample grid, a jump not declared is warned about.

        A traced function is sampled through its expression (equal to it to
        :math:`10^{-12}` where it was checked; one compiled call for all times).
        """
        T = np.atleast_1d(np.asarray(times, float))
        vals = self._traced_values(T)
        if vals is None:
            vals = super().values(T)
        if self._breakpoints is None and not self._jumps_warned and T.size >= 100 and not (
                self.trace and not isinstance(self._traced(), str) and not self._traced()[2]):
            # (a trace without a sign, comparison or floor proves the function continuous)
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


def _expr_of_t(expr, name: str):
    """A sympy expression (or a list of them) in ``t`` from text, sympy or a list."""
    import sympy as sp

    from ..core.expressions import parse

    t = sp.Symbol("t")
    items = expr if isinstance(expr, (list, tuple)) else [expr]
    out = []
    for e in items:
        if isinstance(e, str):
            e = parse(e, {"t": t}, what=f"{name}(t)")
        e = sp.sympify(e) if isinstance(e, (int, float)) else e
        if not isinstance(e, sp.Basic):
            raise InputTypeError(f"{name}(t) must be an expression of t (text or sympy), got "
                                 f"{type(e).__name__}")
        free = {str(v) for v in e.free_symbols} - {"t"}
        if free:
            raise InputError(f"{name}(t) = {e} has symbols {sorted(free)} besides t: give "
                             "their values")
        out.append(e)
    return out


class _Lambdified:
    """``expr(t)`` through numpy (picklable: rebuilt from the expression)."""

    def __init__(self, exprs):
        self.exprs = exprs
        self._build()

    def _build(self):
        import sympy as sp

        self._f = sp.lambdify(sp.Symbol("t"), self.exprs, modules="numpy")

    def __call__(self, t):
        v = self._f(t)
        return v[0] if len(self.exprs) == 1 else v

    def __getstate__(self):
        return {"exprs": self.exprs}

    def __setstate__(self, state):
        self.exprs = state["exprs"]
        self._build()


class Expression(Custom):
    r"""A signal given as an expression of ``t``: text (read by the safe parser) or sympy.

    It runs on the compiled back end (its numpy form is traced,
    :func:`trace_signal`). ``nominal`` defaults to the value at :math:`t = 0`.
    Declare its jumps (a ``sign(...)`` in it) with ``breakpoints``.

    Examples
    --------
    >>> from adaptivebook.model.signals import Expression
    >>> th = Expression("0.5 + 0.1*sin(2*t)", label="theta")
    >>> round(float(th(1.0)[0]), 6), th.nominal.tolist(), th.segment_why()
    (0.59093, [0.5], '')
    >>> Expression("t + a")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    adaptivebook.core.validation.InputError: signal(t) = 't + a' is not ...: 'a' is not one of ...
    """

    def __init__(self, expr, nominal=None, breakpoints: Callable | None = None,
                 label: str | None = None):
        exprs = _expr_of_t(expr, label or "signal")
        self.expr = exprs[0] if len(exprs) == 1 else exprs
        func = _Lambdified(exprs)
        if nominal is None:
            nominal = checked_value(func(0.0), 0.0, label or "signal", len(exprs))
        super().__init__(func, nominal, breakpoints=breakpoints, label=label)

    def __repr__(self) -> str:
        return f"Expression({self.expr}, nominal={self.nominal.tolist()})"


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

    def segment_numbers_many(self, cuts) -> np.ndarray:
        """:meth:`segment_numbers` of every segment between ``cuts``, one row each."""
        c = np.asarray(cuts, float)
        sq = np.sign(np.sin(self.omega * 0.5 * (c[:-1] + c[1:])))
        return np.column_stack([np.full(sq.size, self._offset), self.amplitude * sq,
                                np.full(sq.size, self.nu)])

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
    if isinstance(value, str) or type(value).__module__.startswith("sympy") or (
            isinstance(value, (list, tuple)) and value
            and all(isinstance(v, str) or type(v).__module__.startswith("sympy")
                    for v in value)):
        sig = Expression(value, label=name)
        if dim is not None and sig.dim != dim:
            raise InputError(f"{name} has {sig.dim} entries, expected {dim}")
        return sig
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
