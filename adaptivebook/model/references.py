r"""Reference generators and commands for tracking and MRAC: ``y_r`` and its derivatives.

:func:`reference_model` (a stable linear filter of order ``n + 1`` driven by a command
:math:`r(t)`, outputs ``yr, yr_d1, ..., yr_d<n>``), :func:`sine_reference` (a sum of sines,
no input), :class:`SquareWave` (a command with its jump instants) and
:func:`command_system` (a command :math:`r(t)` as a system). The tracking laws
(:mod:`adaptivebook.laws.tracking`) read the references' descriptions to put them on
their fused graph; a reference of your own with the same outputs works on the generic path.
"""

from __future__ import annotations

import math

import control as ct
import numpy as np

from ..core.validation import (
    check_int,
    check_name,
    check_positive,
    check_real,
    check_real_array,
)
from .signals import as_signal, square_wave_breakpoints

__all__ = ["reference_names", "reference_model", "sine_reference", "SquareWave",
           "command_system", "lti_reference", "as_reference"]


def reference_names(n: int) -> list[str]:
    """``['yr', 'yr_d1', ..., 'yr_d<n>']``: y_r and its first ``n`` derivatives.

    Examples
    --------
    >>> from adaptivebook.model.references import reference_names
    >>> reference_names(2)
    ['yr', 'yr_d1', 'yr_d2']
    """
    return ["yr"] + [f"yr_d{k}" for k in range(1, n + 1)]



class SquareWave:
    r"""A square-wave command, the sign of a sine scaled and shifted.

    .. math::

        r(t) = \mathrm{offset} + \mathrm{amplitude}\,
               \operatorname{sgn}(\sin(2 \pi t / \mathrm{period} + \mathrm{phase}))

    A signal with its jump instants (``breakpoints``), for :func:`reference_model`.

    Examples
    --------
    >>> from adaptivebook.model.references import SquareWave
    >>> sq = SquareWave(amplitude=0.2, period=10.0)
    >>> float(sq(2.0)[0]), float(sq(7.0)[0]), [round(t, 3) for t in sq.breakpoints(0, 12)]
    (0.2, -0.2, [5.0, 10.0])
    """

    #: piecewise constant: a fused graph reads it once per segment
    constant_between_breakpoints = True

    dim = 1

    def __init__(self, amplitude: float, period: float, offset: float = 0.0,
                 phase: float = 0.0):
        self.amplitude = check_real(amplitude, "amplitude")
        self.period = check_positive(period, "period", "the period of the square wave")
        self.offset, self.phase = check_real(offset, "offset"), check_real(phase, "phase")
        self.omega = 2 * math.pi / self.period

    def __call__(self, t: float) -> np.ndarray:
        return np.array([self.value(t)])

    def value(self, t: float) -> float:
        """The command at ``t`` as a float."""
        v = math.sin(self.omega * t + self.phase)
        return self.offset + self.amplitude * (1.0 if v > 0 else -1.0 if v < 0 else 0.0)

    def breakpoints(self, t0: float, tf: float) -> list[float]:
        """The jump instants strictly inside ``(t0, tf)``."""
        return square_wave_breakpoints(self.omega, t0, tf, self.phase)

    def segment_numbers(self, ta: float, tb: float) -> np.ndarray:
        """The level on ``(ta, tb)`` between jumps (for the compiled back end)."""
        return np.array([self.value(0.5 * (ta + tb))])

    def segment_sx(self, t, z) -> list:
        """The command on a segment as an expression: its level ``z[0]``."""
        return [z[0]]

    def __repr__(self) -> str:
        return f"SquareWave(amplitude={self.amplitude}, period={self.period})"


def reference_model(n: int, bandwidth: float = 2.0, name: str = "ref"):
    r"""A stable linear reference model of order ``n + 1`` from a command ``r``.

    :math:`Y_r(s) = \omega^{n+1} / (s + \omega)^{n+1} R(s)` in companion form: its
    states are :math:`y_r, \dot y_r, \dots, y_r^{(n)}`, so the outputs ``yr, yr_d1, ...,
    yr_d<n>`` are exact derivatives (:math:`y_r^{(n+1)}` involves ``r``, which a
    tracking controller of order ``n`` never needs). A square-wave ``r``
    gives a reference with ``n`` continuous derivatives.

    Examples
    --------
    >>> from adaptivebook.model.references import reference_model
    >>> ref = reference_model(2, bandwidth=3.0)
    >>> ref.input_labels, ref.output_labels
    (['r'], ['yr', 'yr_d1', 'yr_d2'])
    >>> round(float(ref.dcgain()[0, 0]), 12)
    1.0
    """
    n = check_int(n, "n", minimum=1, why="the plant's order")
    name = check_name(name)
    w = check_positive(bandwidth, "bandwidth", "the model's poles are all at -bandwidth")
    m = n + 1
    coeffs = np.poly(np.full(m, -w))  # s^m + c1 s^(m-1) + ... + cm
    A = np.zeros((m, m))
    A[:-1, 1:] = np.eye(m - 1)
    A[-1, :] = -coeffs[1:][::-1]
    B = np.zeros((m, 1))
    B[-1, 0] = w**m
    names = reference_names(n)
    sys = ct.ss(A, B, np.eye(m), np.zeros((m, 1)), inputs=["r"], outputs=names,
                states=list(names), name=name)
    sys.__class__ = _DescribedSS  # pickles as its description
    sys._rebuild = (reference_model, (n, w, name))
    sys._adaptivebook = {"role": "reference", "kind": "model", "A": A, "B": B, "n": n}
    return sys


class _DescribedSS(ct.StateSpace):
    """A reference model of this module: pickles as ``reference_model(n, bandwidth, name)``."""

    def __reduce__(self):
        return self._rebuild


class _DescribedNL(ct.NonlinearIOSystem):
    """A sine reference or command of this module: pickles as the call that built it.

    python-control's system holds local functions, which do not pickle; the
    description does (params set after construction are kept).
    """

    def __reduce__(self):
        return (_rebuild_described, (self._rebuild, dict(self.params or {})))


def _rebuild_described(rebuild, params):
    func, args = rebuild
    sys = func(*args)
    sys.params = params
    return sys


def sine_reference(n: int, amplitudes, omegas, phases=0.0, offset: float = 0.0,
                   name: str = "ref"):
    r""":math:`y_r(t) = \mathrm{offset} + \sum_j a_j \sin(\omega_j t + \phi_j)`, ``n`` derivatives.

    A python-control system with no input and no state: outputs ``yr,
    yr_d1, ..., yr_d<n>`` computed analytically.

    Examples
    --------
    >>> from adaptivebook.model.references import sine_reference
    >>> ref = sine_reference(1, [1.0], [2.0])
    >>> [round(float(v), 6) for v in ref.output(0.0, [], [])]
    [0.0, 2.0]
    """
    n = check_int(n, "n", minimum=1, why="the plant's order")
    name = check_name(name)
    a = np.atleast_1d(check_real_array(amplitudes, "amplitudes")).ravel()
    om = np.atleast_1d(check_real_array(omegas, "omegas")).ravel()
    ph0 = np.atleast_1d(check_real_array(phases, "phases")).ravel()
    if a.shape != om.shape or ph0.size not in (1, a.size):
        raise ValueError(f"amplitudes, omegas and phases must be of one length (phases may be "
                         f"one number): got {a.size}, {om.size} and {ph0.size}")
    ph = np.broadcast_to(ph0, a.shape).copy()
    off = check_real(offset, "offset")
    ks = np.arange(n + 1)

    def out(t, x, u, params):
        arg = om[None, :] * t + ph[None, :] + ks[:, None] * (math.pi / 2)
        v = (a[None, :] * om[None, :] ** ks[:, None] * np.sin(arg)).sum(axis=1)
        v[0] += off
        return v

    sys = ct.nlsys(None, out, inputs=0, outputs=reference_names(n), name=name)
    sys.__class__ = _DescribedNL
    sys._rebuild = (sine_reference, (n, a, om, ph, off, name))
    sys._adaptivebook = {"role": "reference", "kind": "sines", "a": a, "omega": om,
                         "phase": ph, "offset": off, "n": n, "outputs_sx": sine_outputs_sx}
    return sys


def sine_outputs_sx(info: dict, t) -> list:
    r""":math:`y_r, \dot y_r, \ldots, y_r^{(n)}` of a :func:`sine_reference` as CasADi
    expressions of ``t`` (its graph form in a fused loop).

    Examples
    --------
    >>> import casadi as ca
    >>> from adaptivebook.model.references import sine_outputs_sx, sine_reference
    >>> ref = sine_reference(1, [1.0], [2.0])
    >>> t = ca.SX.sym("t")
    >>> f = ca.Function("y", [t], sine_outputs_sx(ref._adaptivebook, t))
    >>> [round(float(v), 6) for v in f(0.0)]
    [0.0, 2.0]
    """
    import casadi as ca

    y = []
    for k in range(info["n"] + 1):
        v = ca.SX(info["offset"] if k == 0 else 0.0)
        for a, om, ph in zip(info["a"], info["omega"], info["phase"]):
            v = v + float(a * om**k) * ca.sin(float(om) * t + float(ph + k * math.pi / 2))
        y.append(v)
    return y


def lti_reference(sys, n: int, name: str | None = None):
    r"""A linear system of yours (``control.ss`` or ``control.tf``) as a reference of order ``n``.

    The system, one output :math:`y_r` and one input ``r`` (the command) or none, is
    put in state-space form :math:`\dot x = A x + B r`, :math:`y_r = C x`; its outputs
    become ``yr, yr_d1, ..., yr_d<n>`` with :math:`y_r^{(k)} = C A^k x`, exact when
    :math:`C A^{k-1} B = 0` for :math:`k \le n` (a relative degree of at least
    ``n + 1``: a tracking controller of order ``n`` reads :math:`n` derivatives of
    :math:`y_r` and no derivative of ``r``). A fused loop integrates it as one
    graph, with the dissipation check of the law.

    Raises
    ------
    ValueError
        A system that is not SISO (or without input), has a feedthrough ``D``, or whose
        relative degree is below ``n + 1`` (:math:`y_r^{(k)}` would involve ``r``).

    Examples
    --------
    >>> import control as ct
    >>> from adaptivebook.model.references import lti_reference
    >>> ref = lti_reference(ct.tf([8.0], [1.0, 6.0, 12.0, 8.0]), 2)
    >>> ref.input_labels, ref.output_labels
    (['r'], ['yr', 'yr_d1', 'yr_d2'])
    >>> round(float(ref.dcgain()[0, 0]), 12)
    1.0
    >>> lti_reference(ct.tf([1.0], [1.0, 1.0]), 2)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ValueError: reference: relative degree 1 < n + 1 = 3: ...
    """
    n = check_int(n, "n", minimum=1, why="the plant's order")
    if isinstance(sys, ct.TransferFunction):
        ss = ct.tf2ss(sys)
    elif isinstance(sys, ct.StateSpace):
        ss = sys
    else:
        raise TypeError(f"reference must be a control.StateSpace or TransferFunction, got "
                        f"{type(sys).__name__}")
    name = check_name(name if name is not None else (sys.name if not sys.name.startswith(
        "sys[") else "ref"))
    A, B = np.asarray(ss.A, float), np.asarray(ss.B, float)
    C, D = np.asarray(ss.C, float), np.asarray(ss.D, float)
    if C.shape[0] != 1 or B.shape[1] > 1:
        raise ValueError(f"reference: a linear reference has one output y_r and one input r "
                         f"(or none), got {C.shape[0]} outputs and {B.shape[1]} inputs")
    if B.shape[1] and np.any(D):
        raise ValueError("reference: D != 0 makes y_r jump with r: a tracking controller of "
                         "order n needs y_r with n continuous derivatives")
    rows, rel = [C], None
    for k in range(1, n + 1):
        if B.shape[1] and rel is None:
            cb = float((rows[-1] @ B).ravel()[0])
            if abs(cb) > 1e-12 * max(1.0, float(np.abs(rows[-1]).max()) * float(
                    np.abs(B).max())):
                rel = k
        rows.append(rows[-1] @ A)
    if rel is not None:
        raise ValueError(
            f"reference: relative degree {rel} < n + 1 = {n + 1}: y_r^({rel}) involves r, "
            f"which the controller cannot read; give a filter with at least {n + 1} more "
            "poles than zeros (e.g. omega^(n+1)/(s + omega)^(n+1), reference_model)")
    names = reference_names(n)
    inputs = ["r"] if B.shape[1] else 0
    out = ct.ss(A, B, np.vstack(rows), np.zeros((n + 1, B.shape[1])), inputs=inputs,
                outputs=names, name=name)
    return out


def as_reference(reference, n: int):
    """``reference`` as a tracking loop reads it: a ``control.tf`` or a SISO ``control.ss``
    without the outputs ``yr, ...`` becomes :func:`lti_reference` (else it is returned).

    Examples
    --------
    >>> import control as ct
    >>> from adaptivebook.model.references import as_reference
    >>> as_reference(ct.tf([1.0], [1.0, 2.0, 1.0]), 1).output_labels
    ['yr', 'yr_d1']
    """
    if isinstance(reference, ct.TransferFunction) or (
            isinstance(reference, ct.StateSpace) and "yr" not in reference.output_labels
            and reference.noutputs == 1):
        return lti_reference(reference, n)
    return reference


def command_system(command, name="cmd"):
    """The command :math:`r(t)` as a python-control system with one output ``r``.

    ``command``: a signal (:class:`SquareWave`, any :mod:`adaptivebook.model.signals`
    signal), a function of ``t`` (traced into the compiled back end where it can be,
    :func:`~adaptivebook.model.signals.trace_signal`), or an expression of ``t``
    (sympy, or text such as ``"0.5*sin(t)"``).

    Examples
    --------
    >>> import numpy as np
    >>> from adaptivebook.model.references import command_system
    >>> cmd = command_system(lambda t: 0.5 * np.sin(t))
    >>> cmd._adaptivebook["signal"].segment_why()
    ''
    """
    name = check_name(name)
    sig = command
    if not hasattr(command, "breakpoints"):  # a function or an expression of t of yours
        sig = as_signal(command, "r", 1)

    def out(t, x, u, params):
        return np.array([float(np.asarray(sig(t)).ravel()[0])])

    sys = ct.nlsys(None, out, inputs=0, outputs=["r"], name=name)
    sys.__class__ = _DescribedNL
    sys._rebuild = (command_system, (command, name))
    sys._adaptivebook = {"role": "command", "signal": sig}
    return sys
