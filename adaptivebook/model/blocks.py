r"""Blocks between plant and controller: actuator saturation, input disturbance, sensor noise.

The paper's loop is a plant and a controller, connected directly. A real loop
has more: an actuator that saturates, a disturbance added to the input, a
sensor that adds noise. Each block here is a ``control.NonlinearIOSystem``
without states (so it can be interconnected with anything) that also carries
its map as a CasADi expression, so that :func:`~adaptivebook.sim.simulator.closed_loop`
and :func:`~adaptivebook.sim.simulator.simulate` keep the whole loop one expression
graph (the fast path) when they hold such blocks:

=========================  ================  ============================================
factory                    signals           map
=========================  ================  ============================================
:func:`saturation`         ``v -> u``        ``u = min(max(v, -limit), limit)``
:func:`input_disturbance`  ``v -> u``        :math:`u = v + d(t)`
:func:`sensor_noise`       ``x_i -> x_i``    :math:`x_i^{\mathrm{meas}} = x_i + n_i(t)`
=========================  ================  ============================================

Actuator blocks (input ``v``, output ``u``) go between the controller's
output ``u`` and the plant's input, in the order given; sensor blocks between
the plant's outputs and the controller's inputs of the same names.
:class:`SineNoise` is a bounded, smooth measurement noise (a sum of sines with
random frequencies and phases, :math:`|n(t)| \le \mathrm{amplitude}` exactly) whose
expression is fused too; any :mod:`adaptivebook.model.signals` signal (``Constant``,
``Switching``, ``Custom``) works as a disturbance or noise as well, evaluated
by the simulator (and its jumps restart the solver).

Examples
--------
>>> from adaptivebook.model.blocks import SineNoise, saturation, sensor_noise
>>> import adaptivebook as ab
>>> sys = ab.scalar_system()
>>> loop = ab.closed_loop(sys.plant(theta=1.0, b=1.0), ab.example_a_controller(lam=1.0),
...                       actuator=[saturation(2.0)], sensor=[sensor_noise(
...                           SineNoise(1e-3, seed=1), ["x"])])
>>> loop.output_labels
['x', 'u', 's', 'mu', 'sat_u', 'sensor_x']
"""

from __future__ import annotations

import math

import casadi as ca
import control as ct
import numpy as np

from ..core.validation import InputError, InputTypeError, check_int
from .signals import Constant, Signal, Switching, as_signal

#: Most sines a SineNoise may have in all (channels x tones): each is a term of the
#: loop's graph and of every sample.
MAX_NOISE_TONES = 10_000

__all__ = ["SineNoise", "saturation", "input_disturbance", "sensor_noise", "block_spec"]


class SineNoise(Signal):
    r"""A bounded, smooth noise: :math:`n(t) = \sum_j a_j \sin(\omega_j t + \phi_j)` per channel.

    Frequencies are drawn log-uniformly in ``band`` (rad/s), phases uniformly,
    weights uniformly and normalized so that :math:`\sum_j |a_j| = \mathrm{amplitude}`: so
    :math:`|n(t)| \le \mathrm{amplitude}` for all ``t`` (the bound is attained only in the
    limit). Deterministic for a given ``seed``. A measurement noise of this kind
    is what the docs page "Limitations and remedies" uses.

    Parameters
    ----------
    amplitude : float
        Bound on :math:`|n_i(t)|` (>= 0).
    dim : int
        Number of channels.
    n_tones : int
        Sines per channel.
    band : (float, float)
        Lowest and highest frequency, rad/s.
    seed : int
        Seed of the draw.

    Examples
    --------
    >>> import numpy as np
    >>> from adaptivebook.model.blocks import SineNoise
    >>> n = SineNoise(1e-3, n_tones=8, seed=0)
    >>> v = n.values(np.linspace(0, 100, 20001))
    >>> bool(np.max(np.abs(v)) <= 1e-3), bool(np.max(np.abs(v)) > 3e-4)
    (True, True)
    """

    def __init__(self, amplitude: float, dim: int = 1, n_tones: int = 8,
                 band=(1.0, 50.0), seed: int = 0):
        amp = _number(amplitude, "amplitude")
        if amp < 0:
            raise InputError(f"amplitude={amplitude} must be >= 0 (a bound on |n(t)|)")
        for nm, v in (("dim", dim), ("n_tones", n_tones)):
            check_int(v, nm, minimum=1)
        if int(dim) * int(n_tones) > MAX_NOISE_TONES:
            raise InputError(
                f"dim={dim} x n_tones={n_tones} = {int(dim) * int(n_tones)} sines, more than "
                f"MAX_NOISE_TONES = {MAX_NOISE_TONES}: each is a term of the loop's graph and "
                "of every sample (use fewer channels or tones)")
        lo, hi = (_number(b, "band") for b in band)
        if not 0 < lo <= hi:
            raise InputError(f"band={tuple(band)} must satisfy 0 < low <= high (rad/s)")
        rng = np.random.default_rng(seed)
        shape = (int(dim), int(n_tones))
        self.omega = np.exp(rng.uniform(math.log(lo), math.log(hi), shape))
        self.phase = rng.uniform(0.0, 2 * math.pi, shape)
        w = rng.uniform(0.5, 1.0, shape)
        self.a = amp * w / w.sum(axis=1, keepdims=True)
        self.amplitude, self.seed, self.band = amp, seed, (lo, hi)
        self.nominal = np.zeros(int(dim))
        self.label = "noise"

    def __call__(self, t: float) -> np.ndarray:
        return (self.a * np.sin(self.omega * t + self.phase)).sum(axis=1)

    def values(self, times) -> np.ndarray:
        """The channels at many times, one column per time."""
        T = np.atleast_1d(np.asarray(times, float))
        arg = self.omega[:, :, None] * T[None, None, :] + self.phase[:, :, None]
        return (self.a[:, :, None] * np.sin(arg)).sum(axis=1)

    def sx(self, t) -> list:
        """The channels as CasADi expressions of ``t`` (fused into the loop graph)."""
        return [sum((float(a) * ca.sin(float(om) * t + float(ph))
                     for a, om, ph in zip(self.a[i], self.omega[i], self.phase[i])), ca.SX(0))
                for i in range(self.dim)]

    def segment_numbers(self, ta: float, tb: float) -> np.ndarray:
        """No numbers: the noise is one expression of ``t`` (:meth:`sx`) on every segment."""
        return np.zeros(0)

    def segment_sx(self, t, z) -> list:
        """The channels as expressions of ``t`` (the same on every segment, ``z`` is empty).

        Examples
        --------
        >>> import casadi as ca
        >>> from adaptivebook.model.blocks import SineNoise
        >>> n = SineNoise(1e-3, seed=0)
        >>> t = ca.SX.sym("t")
        >>> f = ca.Function("n", [t], n.segment_sx(t, n.segment_numbers(0.0, 1.0)))
        >>> bool(abs(float(f(0.3)) - float(n(0.3)[0])) < 1e-15)
        True
        """
        return self.sx(t)

    def key(self) -> tuple:
        """What identifies this noise in a graph cache: its amplitudes, frequencies and phases."""
        return ("sines", self.a.tobytes(), self.omega.tobytes(), self.phase.tobytes())

    def __repr__(self) -> str:
        return (f"SineNoise(amplitude={self.amplitude:g}, dim={self.dim}, "
                f"n_tones={self.a.shape[1]}, band={self.band}, seed={self.seed})")


def _number(value, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InputTypeError(f"{name} must be a real number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise InputError(f"{name}={value} must be finite")
    return v


class _Spec:
    """What a block does, in both forms: CasADi (fused loop) and numpy (samples).

    ``where`` is ``"actuator"`` or ``"sensor"``; ``labels`` the channels
    (``["u"]`` for actuators). ``n_w`` values of a signal the simulator
    supplies (0 when the map is a closed expression of ``t``).
    """

    def __init__(self, kind, where, labels, limit=None, signal=None):
        self.kind, self.where, self.labels = kind, where, list(labels)
        self.saturates = limit is not None  # a saturation's limit; else an additive offset
        self.limit, self.signal = limit, signal
        fused_signal = isinstance(signal, SineNoise)
        self.n_w = 0 if signal is None or fused_signal else signal.dim
        self.const_on_segments = isinstance(signal, (Constant, Switching))

    def key(self) -> tuple:
        sig = self.signal
        skey = sig.key() if isinstance(sig, SineNoise) else (None if sig is None else sig.dim)
        return (self.kind, self.where, tuple(self.labels), self.limit, skey)

    def _offset(self, t, w):
        if isinstance(self.signal, SineNoise):
            vals = self.signal.sx(t)
        else:
            vals = list(w)
        if len(vals) == 1 and len(self.labels) > 1:
            vals = vals * len(self.labels)
        return vals

    def sx(self, t, v: list, w: list) -> list:
        """The block's outputs as expressions of ``t``, its inputs ``v`` and slots ``w``."""
        if self.saturates:
            return [ca.fmin(ca.fmax(v[0], -self.limit), self.limit)]
        return [vi + oi for vi, oi in zip(v, self._offset(t, w))]

    def w(self, t: float) -> np.ndarray:
        """The slot values at ``t`` (a signal the simulator evaluates)."""
        return np.asarray(self.signal(t), float).ravel()

    def apply(self, T, V) -> np.ndarray:
        """The map on samples: ``V`` of shape ``(len(labels), len(T))``."""
        V = np.asarray(V, float)
        if self.saturates:
            return np.clip(V, -self.limit, self.limit)
        off = self.signal.values(np.asarray(T, float))
        return V + off  # a one-channel signal broadcasts over the labels


class _BlockOutput:
    """The block's ``outfcn`` (a class, so that the system pickles)."""

    def __init__(self, spec: _Spec):
        self.spec = spec

    def __call__(self, t, x, u, params):
        return self.spec.apply(np.array([t]), np.asarray(u, float).reshape(-1, 1))[:, 0]


def _system(spec: _Spec, name: str, inputs: list[str]) -> ct.NonlinearIOSystem:
    if not isinstance(name, str) or not name.isidentifier():
        raise InputError(f"name={name!r} must be an identifier (it prefixes the block's "
                         "outputs in the loop)")
    sys = ct.nlsys(None, _BlockOutput(spec), inputs=inputs, outputs=list(spec.labels),
                   name=name)
    sys.__class__ = Block  # same object, plus a pickle that rebuilds it
    sys._adaptivebook = {"role": "block", "spec": spec, "inputs": list(inputs)}
    return sys


class Block(ct.NonlinearIOSystem):
    """The ``control.NonlinearIOSystem`` of a block; it pickles by its description."""

    def __reduce__(self):
        info = self._adaptivebook
        return (_system, (info["spec"], self.name, info["inputs"]))


def saturation(limit: float, name: str = "sat") -> ct.NonlinearIOSystem:
    """Actuator saturation ``u = min(max(v, -limit), limit)`` (input ``v``, output ``u``).

    The paper's designs assume the plant receives the computed ``u``; a
    saturated input breaks the Lyapunov argument (the docs page "Limitations
    and remedies" measures where the design survives it).

    Examples
    --------
    >>> from adaptivebook.model.blocks import saturation
    >>> sat = saturation(10.0)
    >>> sat.input_labels, sat.output_labels, float(sat.output(0.0, [], [25.0])[0])
    (['v'], ['u'], 10.0)
    """
    lim = _number(limit, "limit")
    if not lim > 0:
        raise InputError(f"limit={limit} must be > 0 (the largest |u| the actuator gives)")
    return _system(_Spec("saturation", "actuator", ["u"], limit=lim), name, ["v"])


def input_disturbance(disturbance, name: str = "dist") -> ct.NonlinearIOSystem:
    r"""An additive input disturbance :math:`u = v + d(t)` (input ``v``, output ``u``).

    ``disturbance`` is a :class:`SineNoise`, an :mod:`adaptivebook.model.signals`
    signal, a constant or a callable of ``t``.

    Examples
    --------
    >>> from adaptivebook.model.blocks import input_disturbance
    >>> d = input_disturbance(0.5)
    >>> float(d.output(1.0, [], [2.0])[0])
    2.5
    """
    sig = _as_signal(disturbance, "disturbance", 1)
    return _system(_Spec("disturbance", "actuator", ["u"], signal=sig), name, ["v"])


def sensor_noise(noise, labels, name: str = "sensor") -> ct.NonlinearIOSystem:
    r"""Measurement noise :math:`x_i^{\mathrm{meas}} = x_i + n_i(t)` on the signals ``labels``.

    Parameters
    ----------
    noise : SineNoise, Signal, float or callable
        One channel (added to every label) or one per label.
    labels : list of str, or a StrictFeedback
        The measured signals (plant outputs that the controller reads);
        a :class:`~adaptivebook.model.systems.StrictFeedback` means all its states.

    Examples
    --------
    >>> from adaptivebook.model.blocks import SineNoise, sensor_noise
    >>> s = sensor_noise(SineNoise(1e-3, dim=2), ["x1", "x2"])
    >>> s.input_labels == s.output_labels == ["x1", "x2"]
    True
    """
    if hasattr(labels, "state_names"):
        labels = labels.state_names
    if isinstance(labels, str) or not all(isinstance(s, str) for s in labels) or not labels:
        raise InputTypeError(f"labels must be a non-empty list of signal names, got {labels!r}")
    labels = list(labels)
    sig = _as_signal(noise, "noise", None)
    if sig.dim not in (1, len(labels)):
        raise InputError(f"noise has {sig.dim} channels: give 1 (added to every label) or "
                         f"{len(labels)} (one per label {labels})")
    return _system(_Spec("noise", "sensor", labels, signal=sig), name, labels)


def _as_signal(value, name, dim):
    if isinstance(value, SineNoise):
        if dim is not None and value.dim != dim:
            raise InputError(f"{name} has {value.dim} channels, expected {dim}")
        return value
    return as_signal(value, name, dim)


def block_spec(sys):
    """The :class:`_Spec` of an adaptivebook block, or ``None`` for any other system."""
    info = getattr(sys, "_adaptivebook", None) or {}
    return info.get("spec") if info.get("role") == "block" else None


# ----------------------------------------------------------------------------- wiring
def check_chains(actuator, sensor, inputs: list[str]) -> tuple[list, list]:
    """Validate the actuator and sensor chains of a loop whose controller reads ``inputs``."""
    actuator, sensor = list(actuator or []), list(sensor or [])
    for blk in actuator:
        if not isinstance(blk, ct.InputOutputSystem) or list(blk.input_labels) != ["v"] \
                or list(blk.output_labels) != ["u"]:
            raise InputTypeError(
                f"actuator block {getattr(blk, 'name', blk)!r} must be a system with the input "
                "'v' and the output 'u' (e.g. adaptivebook.model.blocks.saturation)")
    for blk in sensor:
        if not isinstance(blk, ct.InputOutputSystem) or list(blk.input_labels) != list(
                blk.output_labels) or not set(blk.input_labels) <= set(inputs):
            raise InputTypeError(
                f"sensor block {getattr(blk, 'name', blk)!r} must have inputs equal to its "
                f"outputs, all read by the controller ({inputs}) (e.g. "
                "adaptivebook.model.blocks.sensor_noise)")
    return actuator, sensor


def chain_connections(plant, controller, inputs, actuator, sensor) -> list[list[str]]:
    """Connections of ``control.interconnect``: plant, sensors, controller, actuators, plant."""
    conns = []
    for s in inputs:
        src = f"{plant.name}.{s}"
        for blk in sensor:
            if s in blk.input_labels:
                conns.append([f"{blk.name}.{s}", src])
                src = f"{blk.name}.{s}"
        conns.append([f"{controller.name}.{s}", src])
    src = f"{controller.name}.u"
    for blk in actuator:
        conns.append([f"{blk.name}.v", src])
        src = f"{blk.name}.u"
    conns.append([f"{plant.name}.u", src])
    return conns


class Chains:
    """The blocks of a loop as one object for the fused simulator.

    ``sx`` composes the maps into expressions; ``slots``/``fill`` give the
    values of the signals the simulator evaluates; ``measured``/``applied``
    apply the maps on samples; ``outputs`` gives the blocks' loop outputs.
    """

    def __init__(self, actuator, sensor):
        self.actuator = [block_spec(b) for b in actuator]
        self.sensor = [block_spec(b) for b in sensor]
        self.names = [b.name for b in actuator] + [b.name for b in sensor]
        self.specs = self.actuator + self.sensor
        self.fusable = all(s is not None for s in self.specs)
        self.n_w = sum(s.n_w for s in self.specs) if self.fusable else 0
        self.key = tuple(s.key() for s in self.specs) if self.fusable else None

    def __bool__(self):
        return bool(self.specs)

    def signals(self) -> list:
        return [s.signal for s in self.specs if s is not None and s.signal is not None]

    def sx(self, t, y: dict, u_of, w):
        """Compose the maps: ``(measured y, applied u, rest)`` with ``(u, rest) = u_of(y)``.

        ``y`` maps labels to expressions; ``w`` holds the slots (sensors first,
        then actuators, each block's ``n_w`` in order).
        """
        j = 0
        y = dict(y)
        for spec in self.sensor:
            out = spec.sx(t, [y[s] for s in spec.labels], [w[j + m] for m in range(spec.n_w)])
            j += spec.n_w
            y.update(zip(spec.labels, out))
        u, rest = u_of(y)
        for spec in self.actuator:
            u = spec.sx(t, [u], [w[j + m] for m in range(spec.n_w)])[0]
            j += spec.n_w
        return y, u, rest

    def w_order(self) -> list:
        """The slot layout: sensors first, then actuators."""
        return self.sensor + self.actuator

    def slots(self, start: int) -> list:
        """``(index, signal)`` of the slots from ``start`` on (sensors first, then actuators)."""
        out, j = [], start
        for spec in self.w_order():
            if spec.n_w:
                out.append((j, spec.signal))
                j += spec.n_w
        return out

    def fill(self, buf, start: int, t: float, which: str = "all") -> None:
        """Write the slot values at ``t`` into ``buf[start:]`` (``which``: const/varying/all)."""
        j = start
        for spec in self.w_order():
            if spec.n_w:
                if which == "all" or (which == "const") == spec.const_on_segments:
                    buf[j:j + spec.n_w] = spec.w(t)
                j += spec.n_w

    def measured(self, T, Y: dict) -> dict:
        Y = dict(Y)
        for spec in self.sensor:
            out = spec.apply(T, np.vstack([Y[s] for s in spec.labels]))
            Y.update(zip(spec.labels, out))
        return Y

    def outputs(self, T, u_cmd, Y: dict) -> list:
        """Loop outputs of the blocks (actuators then sensors, in order), one row each."""
        rows = []
        u = np.asarray(u_cmd, float)[None, :]
        for spec in self.actuator:
            u = spec.apply(T, u)
            rows.append(u[0])
        Y = dict(Y)
        for spec in self.sensor:
            out = spec.apply(T, np.vstack([Y[s] for s in spec.labels]))
            Y.update(zip(spec.labels, out))
            rows.extend(out)
        return rows
