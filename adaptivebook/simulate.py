"""Closed loops and their simulation: segments, a stiff-capable solver, true peaks.

:func:`closed_loop` builds the ``control.interconnect`` of a plant and a
controller, connected by signal name. :func:`simulate` integrates that
interconnected system's own dynamics with scipy and returns a
``control.TimeResponseData``:

* it stops and restarts the solver at every discontinuity of ``theta(t)``
  and ``b(t)`` (``sgn(sin 3t)`` jumps every ``pi/3`` s);
* its default method is LSODA, which switches to a stiff method on its own
  (RK45 needs more than 10^7 right-hand-side calls on Theorem 2 when the
  Nussbaum gain must change sign); a segment that exceeds its budget of
  right-hand-side calls is redone with Radau;
* the returned samples are a uniform grid **plus** every solver step and
  dense-output points inside each step, so that microsecond peaks of ``u``
  are in the data (``TimeResponseData`` accepts non-uniform time); each jump
  instant appears twice, closing one segment and opening the next
  (``res.segment_of`` gives every sample's segment);
* for adaptivebook controllers two extra solver states integrate the right-hand
  side of the dissipation inequality (``res.quadratures``), so that
  :func:`~adaptivebook.analysis.dissipation` needs no quadrature of sampled
  data across microsecond peaks;
* a non-finite value raises :class:`SimulationError` naming the time and
  the signal.
"""

from __future__ import annotations

import math
import sys as _sys
import time as _time
import warnings

import casadi as ca
import control as ct
import numpy as np
from scipy.integrate import solve_ivp

from . import _samples, engine
from . import blocks as _blocks
from . import validation as _validation
from .controllers import XI_ROUND_OFF, controller_info, initial_state
from .nussbaum import NussbaumOverflowError
from .signals import Constant, Switching, merged_breakpoints
from .systems import plant_signals

__all__ = ["closed_loop", "ClosedLoop", "simulate", "SimulationError", "loop_parts",
           "loop_blocks"]


class SimulationError(RuntimeError):
    """The simulation failed; the message says when and in which signal."""

    def __init__(self, message, t=None, signal=None):
        super().__init__(message)
        self.t, self.signal = t, signal


class _Budget(Exception):
    pass


def closed_loop(plant, controller, name: str = "loop", check_assumptions: bool = True, *,
                actuator=(), sensor=(), reference=None, command=None):
    """Interconnect ``plant`` and ``controller`` by signal name (``control.interconnect``).

    The controller's inputs (``x1..xn``) are connected to the plant outputs
    of the same names and the plant's input ``u`` to the controller output
    ``u``. The loop's outputs are the plant outputs followed by the
    controller outputs; it has no external input.

    With ``check_assumptions`` the parameters carried by a plant built with
    :meth:`~adaptivebook.systems.StrictFeedback.plant` are checked against
    the controller: ``theta(t)`` within ``delta`` of its nominal value
    (Assumption 1, a warning), ``b(t)`` of one sign (Assumptions 2-3) and,
    for Theorem 1, of the declared direction (Assumption 2).

    Parameters
    ----------
    actuator : list of systems, optional
        Blocks between the controller's ``u`` and the plant's ``u``, in order
        (input ``v``, output ``u``: :func:`~adaptivebook.blocks.saturation`,
        :func:`~adaptivebook.blocks.input_disturbance`).
    sensor : list of systems, optional
        Blocks between the plant's outputs and the controller's inputs of the
        same names (:func:`~adaptivebook.blocks.sensor_noise`). Their outputs
        (and the actuators') are loop outputs named ``<block>_<signal>``. With
        adaptivebook blocks the loop stays on :func:`simulate`'s fast path.
    reference, command : optional
        For a tracking controller of :mod:`adaptivebook.tracking`: the
        reference generator (outputs ``yr, yr_d1, ...``) and its command
        ``r`` (see :func:`~adaptivebook.tracking.tracking_loop`, which this
        then returns).

    Examples
    --------
    >>> import adaptivebook as ab
    >>> wing = ab.wingrock_system()
    >>> plant = wing.plant(theta=ab.paper.THETA, b=ab.paper.B, name="plant")
    >>> ctrl = ab.theorem2_controller(wing, lam=0.6, delta=0.6, k=1, Gamma=1e-3)
    >>> loop = closed_loop(plant, ctrl)
    >>> loop.output_labels[:3]
    ['x1', 'x2', 'u']
    """
    role = (getattr(controller, "_adaptivebook", None) or {}).get("role")
    if getattr(controller, "_adaptivebook", None):
        _validation.check_signal_names(plant, controller)
    if role == "tracking_controller":
        from .tracking import tracking_loop

        if reference is None:
            raise ValueError(f"controller '{controller.name}' tracks a reference: give "
                             "reference= (e.g. adaptivebook.tracking.reference_model)")
        return tracking_loop(plant, controller, reference, command=command, name=name,
                             actuator=actuator, sensor=sensor)
    if reference is not None or command is not None:
        raise ValueError(f"controller '{controller.name}' regulates to zero: reference= and "
                         "command= need a tracking controller of adaptivebook.tracking")
    missing = [s for s in controller.input_labels if s not in plant.output_labels]
    if missing:
        raise ValueError(
            f"controller inputs {missing} are not outputs of plant '{plant.name}' "
            f"(its outputs are {plant.output_labels})"
        )
    if plant.input_labels != ["u"] or "u" not in controller.output_labels:
        raise ValueError(
            "the plant must have the single input 'u' and the controller an output 'u'")
    actuator, sensor = _blocks.check_chains(actuator, sensor, list(controller.input_labels))
    info = controller_info(controller)
    sig = plant_signals(plant)
    systems = [plant, controller, *actuator, *sensor]
    _validation.check_unique_prefixes(systems)
    names = [s.name for s in systems]
    if len(set(names)) != len(names):
        raise ValueError(f"the loop's systems need distinct names, got {names}")
    if check_assumptions and info and sig:
        _check_against_plant(info, sig, controller)
    conns = _blocks.chain_connections(plant, controller, controller.input_labels,
                                      actuator, sensor)
    outlist = [f"{plant.name}.{s}" for s in plant.output_labels] + [
        f"{controller.name}.{s}" for s in controller.output_labels]
    outputs = list(plant.output_labels) + [
        s if s not in plant.output_labels else f"{controller.name}_{s}"
        for s in controller.output_labels]
    for blk in [*actuator, *sensor]:
        outlist += [f"{blk.name}.{s}" for s in blk.output_labels]
        outputs += [f"{blk.name}_{s}" for s in blk.output_labels]
    loop = ct.interconnect(systems, connections=conns, outlist=outlist,
                           outputs=outputs, inplist=[], inputs=[], name=name)
    loop.__class__ = ClosedLoop  # same object, plus a pickle that rebuilds it
    loop._adaptivebook = {"role": "loop", "plant": plant, "controller": controller,
                          "check_assumptions": bool(check_assumptions),
                          "actuator": actuator, "sensor": sensor}
    return loop


class ClosedLoop(ct.InterconnectedSystem):
    """The ``control.InterconnectedSystem`` that :func:`closed_loop` returns.

    Identical to python-control's, except that it pickles: python-control's
    interconnection holds local functions, so a pickle stores the plant, the
    controller, the name and the params, and rebuilds the loop on loading.
    """

    def __reduce__(self):
        info = self._adaptivebook
        return (_rebuild_loop, (info["plant"], info["controller"], self.name,
                                dict(self.params or {}), info.get("check_assumptions", True),
                                info.get("actuator", []), info.get("sensor", [])))


def _rebuild_loop(plant, controller, name, params, check_assumptions=True, actuator=(),
                  sensor=()):
    # the construction-time checks ran when the loop was first built; the flag is kept
    # so that simulate's checks over [t0, tf] still run on the rebuilt loop
    loop = closed_loop(plant, controller, name=name, check_assumptions=False,
                       actuator=actuator, sensor=sensor)
    loop._adaptivebook["check_assumptions"] = bool(check_assumptions)
    loop.params = params
    return loop


def _check_against_plant(info, sig, controller):
    b = sig.get("b")
    theta = sig.get("theta")
    kind = info.get("kind")
    if b is not None:
        direction = b.sign()
        if direction == 0:
            raise ValueError(
                "b(t) changes sign or vanishes: Assumptions 2 and 3 need b(t) bounded away "
                "from zero with a fixed sign")
        if kind == "theorem1" and direction != info["core"].direction:
            raise ValueError(
                f"controller direction {info['core'].direction} but sgn b(t) = {direction}: "
                "Theorem 1 needs the true control direction (Assumption 2); use "
                "theorem2_controller when it is unknown")
    _validation.check_section3_plant(kind, b)
    delta = info["core"].constants(controller.params)["delta"]
    if theta is not None and delta is not None:
        r = theta.radius()
        if r > delta * (1 + 1e-12):
            warnings.warn(
                f"theta(t) varies by {r:.4g} around its nominal value, more than delta={delta:g}: "
                "Assumption 1 (known radius) is broken and the Lyapunov argument no longer "
                "holds", stacklevel=3)


def loop_parts(loop):
    """``(plant, controller)`` of a loop built by :func:`closed_loop`."""
    info = getattr(loop, "_adaptivebook", None)
    if not info:
        raise ValueError("this system was not built by adaptivebook.closed_loop")
    return info["plant"], info["controller"]


def loop_blocks(loop) -> dict:
    """``{"actuator": [...], "sensor": [...]}``: the blocks of a loop from :func:`closed_loop`."""
    info = getattr(loop, "_adaptivebook", None) or getattr(loop, "_adaptivebook_tracking", None)
    if not info:
        raise ValueError("this system was not built by adaptivebook.closed_loop")
    return {"actuator": list(info.get("actuator", [])), "sensor": list(info.get("sensor", []))}


def _merged_params(loop, sub, params):
    """The params python-control hands a subsystem: its own, the loop's, then the overrides."""
    merged = dict(sub.params)
    merged.update(getattr(loop, "params", None) or {})
    merged.update(params or {})
    return merged


class _FusedGraph:
    """A whole loop as one graph: its right-hand side and exact Jacobian (LSODA, BDF, Radau).

    Needs ``fn`` (the loop Function, states at inputs ``1..nx``, outputs
    ``[x', two quadratures, checksum]``), ``nx``, ``nout``, ``system`` (its
    cache), ``_varying(buf, t)`` (writes the time-varying inputs) and
    ``fail(t, X)`` (raises, naming what is not finite).
    """

    _jac = None

    def rhs(self, t, X):
        buf = self.fn.inbuf
        buf[0] = t
        buf[1:1 + self.nx] = X[:self.nx]
        self._varying(buf, t)
        self.fn.trigger()
        out = self.fn.outbuf
        if not math.isfinite(out[-1]):
            self.fail(t, X)
        return out[:self.nout].copy()

    def jac(self, t, X):
        if self._jac is None:
            key = ("fused_jac", id(self.fn.graph))
            cache = self.system._cache
            if key not in cache:
                cache[key] = (self.fn.graph, _fused_jacobian(self.fn, self.nx))
            self._jac = cache[key][1].fresh()
        J = self._jac
        J.inbuf[:] = self.fn.inbuf
        J.inbuf[0] = t
        J.inbuf[1:1 + self.nx] = X[:self.nx]
        self._varying(J.inbuf, t)
        J.trigger()
        full = J.outbuf.reshape(self.nx + 2, self.nx)
        out = np.zeros((self.nout, self.nout))
        out[:, :self.nx] = full[:self.nout]
        return out


class _FusedLoop(_FusedGraph):
    """The whole loop of an adaptivebook plant and controller as ONE expression graph.

    ``control.interconnect`` routes signals in Python at every call (about 14x
    slower than hand-written code). Here the plant's (1), the controller's law
    and the two integrands of the dissipation inequality are composed into a
    single graph, called through buffers: ``[t, x_plant, x_ctrl, theta, b,
    constants] -> [x', sum k_i s_i^2, (b N + 1) xi', checksum]``. Its exact
    Jacobian serves the implicit solvers. ``theta(t)`` and ``b(t)`` stay Python
    signals, evaluated once per segment where they are constant on it.
    """

    def __init__(self, loop, params, quadratures: bool = True):
        self.plant, self.ctrl = loop_parts(loop)
        sig = plant_signals(self.plant)
        self.system, self.theta, self.b = sig["system"], sig["theta"], sig["b"]
        self.core = controller_info(self.ctrl)["core"]
        self.np_, self.nc = self.plant.nstates, self.ctrl.nstates
        self.nx = self.np_ + self.nc
        self.quad = bool(quadratures)
        self.idx = tuple(self.plant.output_labels.index(s) for s in self.ctrl.input_labels)
        self.cparams = _merged_params(loop, self.ctrl, params)
        self.pvec = self.core.pvector(self.cparams)
        blk = loop_blocks(loop)
        self.chains = _blocks.Chains(blk["actuator"], blk["sensor"])
        key = ("fused", self.core.system, self.core.kind, self.core.direction,
               getattr(self.core.nussbaum, "name", None), self.core.factorization,
               self.core.printed_psi, self.idx, self.chains.key)
        cache = self.system._cache
        if key not in cache:
            cache[key] = _fused_graph(self.system, self.core, self.idx, self.ctrl.input_labels,
                                      self.chains)
        self.fn = cache[key].fresh()  # own buffers: simultaneous simulations never mix
        self.out_fn = self.core.graphs[1].fresh()
        self._jac = None
        q = self.system.q
        self.i_theta = 1 + self.nx
        self.i_b = self.i_theta + q
        self.i_w = self.i_b + 1
        self.theta_const = isinstance(self.theta, (Constant, Switching))
        self.b_const = isinstance(self.b, (Constant, Switching))
        self.w_varying = any(s.n_w and not s.const_on_segments for s in self.chains.specs)
        buf = self.fn.inbuf
        buf[self.i_w + self.chains.n_w:] = self.pvec
        self.nout = self.nx + (2 if self.quad else 0)
        self.labels = list(loop.state_labels)

    def start_segment(self, ta, tb):
        """Fix the signals that are constant on ``(ta, tb)`` (their value at its midpoint)."""
        tm = 0.5 * (ta + tb)
        buf = self.fn.inbuf
        if self.theta_const:
            buf[self.i_theta:self.i_b] = self.theta(tm)
        if self.b_const:
            buf[self.i_b] = self.b.value(tm)
        self.chains.fill(buf, self.i_w, tm, "const")

    def _varying(self, buf, t):
        if not self.theta_const:
            buf[self.i_theta:self.i_b] = self.theta(t)
        if not self.b_const:
            buf[self.i_b] = self.b.value(t)
        if self.w_varying:
            self.chains.fill(buf, self.i_w, t, "varying")


    def fail(self, t, X):
        xp, xc = X[:self.np_], X[self.np_:self.nx]
        cause = self.core.diagnose(t, xc, [xp[i] for i in self.idx], self.cparams)
        out = self.fn.outbuf[:self.nx]
        bad = [i for i in range(self.nx) if not math.isfinite(out[i])]
        name = self.labels[bad[0]] if bad else "a dissipation quadrature"
        value = out[bad[0]] if bad else float("nan")
        raise SimulationError(
            f"the derivative of {name} is {value} at t={t:.9g} s"
            + (f": {cause}" if cause else ""), t=t, signal=name)

    def outputs_many(self, T, XS):
        """Loop outputs (plant states, the controller's, the blocks') at many samples."""
        xp, xc = XS[:self.np_], XS[self.np_:self.nx]
        labels = self.ctrl.input_labels
        if not self.chains:
            return np.vstack([xp, self.core.outputs_many(T, xc, xp[list(self.idx)],
                                                         self.cparams, fn=self.out_fn)])
        Y = self.chains.measured(T, {s: xp[i] for s, i in zip(labels, self.idx)})
        yc = self.core.outputs_many(T, xc, np.vstack([Y[s] for s in labels]), self.cparams,
                                    fn=self.out_fn)
        rows = self.chains.outputs(T, yc[0], {s: xp[i] for s, i in zip(labels, self.idx)})
        return np.vstack([xp, yc, *(np.atleast_2d(r) for r in rows)])

    def outputs(self, t, X):
        return self.outputs_many(np.array([t]), X[:, None])[:, 0]


def _fused_graph(system, core, idx, labels=None, chains=None):
    n_pl, q = system.n, system.q
    nc, n_p = core.nstates, core.n_p
    t = ca.SX.sym("t")
    xp = engine.symbols("x", n_pl)
    xc = engine.symbols("xc", nc)
    th = engine.symbols("theta", q)
    b = ca.SX.sym("b")
    n_w = chains.n_w if chains else 0
    w = engine.symbols("w", n_w)
    p = ca.SX.sym("p", n_p)
    labels = list(labels) if labels is not None else [f"y{i}" for i in range(len(idx))]

    def law(y):
        step, _ = core.sx(t, [y[s] for s in labels], xc, p)
        return step[0], step

    y = {s: xp[i] for s, i in zip(labels, idx)}
    if chains:
        _, u, step = chains.sx(t, y, law, w)
    else:
        u, step = law(y)
    dxp = system.sx_dynamics(xp, th, b, u)
    dxc = [step[1 + j] for j in range(nc)]
    ks2, xi_dot, N = step[1 + nc], step[2 + nc], step[3 + nc]
    outs = [*dxp, *dxc, ks2, (b * N + 1) * xi_dot]
    check = sum(outs[1:], outs[0])
    return engine.Function("loop", [t, *xp, *xc, *th, b, *w, p], [*outs, check])


def _fused_jacobian(fn, nx):
    """d(outputs without the checksum)/d(state) of the fused loop graph (dense, row-major)."""
    z = fn.graph.sx_in(0)
    y = fn.graph.call([z])[0]
    J = ca.densify(ca.jacobian(y[:nx + 2], z[1:1 + nx]))
    return engine.Function._from_casadi(ca.Function("loop_jac", [z], [ca.vec(J.T)]))


class _RoutedLoop:
    """A user's plant with an adaptivebook controller: the known routing, public functions.

    The plant's own ``updfcn``/``outfcn`` (public attributes of any
    ``NonlinearIOSystem``) are called with its params; the controller's law
    runs through its graphs. Same equations as the interconnect, without its
    per-call routing.
    """

    def __init__(self, loop, params, quadratures: bool = True):
        self.plant, self.ctrl = loop_parts(loop)
        self.core = controller_info(self.ctrl)["core"]
        self.np_, self.nx = self.plant.nstates, loop.nstates
        self.pparams = _merged_params(loop, self.plant, params)
        self.cparams = _merged_params(loop, self.ctrl, params)
        self.idx = [self.plant.output_labels.index(s) for s in self.ctrl.input_labels]
        self.b = plant_signals(self.plant).get("b")
        self.quad = bool(quadratures and self.b is not None)
        self.nout = self.nx + (2 if self.quad else 0)
        self.jac = None
        self.zero_u = np.zeros(1)
        self.labels = list(loop.state_labels)

    def start_segment(self, ta, tb):
        pass

    def _y(self, t, xp):
        if self.plant.outfcn is None:
            return np.asarray(xp, float)
        return np.asarray(self.plant.outfcn(t, xp, self.zero_u, self.pparams), float)

    def rhs(self, t, X):
        xp, xc = X[:self.np_], X[self.np_:self.nx]
        yin = self._y(t, xp)[self.idx]
        step = self.core.graphs[0]
        self.core._flat(t, xc, yin, self.cparams)
        step.trigger()
        out = step.outbuf
        u = out[0]
        dxp = np.asarray(self.plant.updfcn(t, xp, np.array([u]), self.pparams), float)
        nc = self.nx - self.np_
        parts = [dxp, out[1:1 + nc]]
        if self.quad:
            ks2, xi_dot, N = out[1 + nc], out[2 + nc], out[3 + nc]
            parts.append([ks2, (self.b.value(t) * N + 1.0) * xi_dot])
        dX = np.concatenate(parts)
        if not np.all(np.isfinite(dX)):
            bad = int(np.flatnonzero(~np.isfinite(dX))[0])
            name = self.labels[bad] if bad < self.nx else "a dissipation quadrature"
            cause = self.core.diagnose(t, xc, yin, self.cparams)
            raise SimulationError(f"the derivative of {name} is {dX[bad]} at t={t:.9g} s"
                                  + (f": {cause}" if cause else ""), t=t, signal=name)
        return dX

    def outputs(self, t, X):
        xp, xc = X[:self.np_], X[self.np_:self.nx]
        yp = self._y(t, xp)
        return np.concatenate([yp, self.core.outfcn(t, xc, yp[self.idx], self.cparams)])

    def outputs_many(self, T, XS):
        if self.plant.outfcn is not None:
            return None
        xp, xc = XS[:self.np_], XS[self.np_:self.nx]
        return np.vstack([xp, self.core.outputs_many(T, xc, xp[self.idx], self.cparams)])


class _GenericLoop:
    """Any closed loop through python-control's public ``dynamics``/``output`` (slower)."""

    def __init__(self, loop, params):
        self.loop = loop
        self.params = dict(params or {})
        self.u = np.zeros(0)
        self.nout = loop.nstates
        self.jac = None

    def start_segment(self, ta, tb):
        pass

    def rhs(self, t, X):
        return np.asarray(self.loop.dynamics(t, X, self.u, self.params), dtype=float)

    def outputs(self, t, X):
        return np.asarray(self.loop.output(t, X, self.u, self.params), dtype=float)

    def outputs_many(self, T, XS):
        return None


def _dense(sol, steps, t):
    """The solver's dense output at times ``t`` strictly inside its steps.

    LSODA's interpolant on a step is the Nordsieck polynomial ``yh @ ((t - t_n)/h)^p``;
    evaluating all steps' polynomials in one numpy pass replaces scipy's per-step loop
    (the same numbers). Other methods use scipy's ``OdeSolution``.
    """
    ints = sol.sol.interpolants
    if not ints or type(ints[0]).__name__ != "LsodaDenseOutput":
        return sol.sol(t)
    idx = np.clip(np.searchsorted(steps, t) - 1, 0, len(ints) - 1)
    used = np.unique(idx)
    pmax = max(ints[i].yh.shape[1] for i in used)
    nx = ints[0].yh.shape[0]
    YH = np.zeros((len(ints), nx, pmax))
    for i in used:
        YH[i, :, :ints[i].yh.shape[1]] = ints[i].yh
    tn = np.array([ints[i].t for i in range(len(ints))])
    h = np.array([ints[i].h for i in range(len(ints))])
    X = ((t - tn[idx]) / h[idx])[:, None] ** np.arange(pmax)[None, :]
    return np.einsum("snp,sp->ns", YH[idx], X)


def _peak_of_u(loop, rhs_obj, n_loop):
    """``u`` of the loop at samples ``(T, XS)`` (for :func:`integrate`'s ``peak``), or None."""
    if "u" not in loop.output_labels:
        return None
    iu = loop.output_labels.index("u")

    def u(T, XS):
        XS = XS[:n_loop]
        Y = rhs_obj.outputs_many(T, XS)
        if Y is not None:
            return Y[iu]
        return np.array([rhs_obj.outputs(t, x)[iu] for t, x in zip(T, XS.T)])
    return u


def _with_peak(sol, steps, ts, Xs, peak):
    """``ts``, ``Xs`` with the true maximum of ``|peak|`` of the segment added (if new)."""
    found = _samples.refine_peak(sol, steps, ts, Xs, peak)
    if found is None:
        return ts, Xs
    t, x = found
    i = int(np.searchsorted(ts, t))
    k = int(np.clip(np.searchsorted(steps, t) - 1, 0, steps.size - 2))
    h = steps[k + 1] - steps[k]
    if min(abs(t - ts[max(i - 1, 0)]), abs(ts[min(i, ts.size - 1)] - t)) <= _samples.NEAR * h:
        return ts, Xs
    return np.insert(ts, i, t), np.insert(Xs, i, x, axis=1)


def _check_xi(loop, T, XS):
    """xi' >= 0 analytically: an accepted trajectory with xi < 0 is the solver's error."""
    i = loop.state_labels.index(next(s for s in loop.state_labels if s.endswith("xi")))
    j = int(np.argmin(XS[i]))
    if XS[i, j] < -XI_ROUND_OFF:
        raise SimulationError(
            f"xi fell to {XS[i, j]:.3g} at t={T[j]:.9g} s although xi' = mu s_n ubar >= 0 "
            "exactly: the solver's error, not the design (tighten atol/rtol, or the horizon "
            "is past the usable limit where mu = e^(lambda t) amplifies round-off)",
            t=float(T[j]), signal="xi")


def _state_name(loop, i):
    try:
        return loop.state_labels[i]
    except (IndexError, AttributeError):  # pragma: no cover
        return f"state {i}"


_IMPLICIT = ("LSODA", "BDF", "Radau")


def _solve(rhs, ta, tb, X, method, rtol, atol, max_step, jac=None):
    """One segment; scipy's own errors become a SimulationError with the interval."""
    opts = {"jac": jac} if jac is not None and method in _IMPLICIT else {}
    try:
        return solve_ivp(rhs, (ta, tb), X, method=method, rtol=rtol, atol=atol,
                         dense_output=True, max_step=max_step, **opts)
    except (ValueError, np.linalg.LinAlgError) as err:  # raised by scipy itself
        raise SimulationError(
            f"{method} failed between t={ta:.6g} and t={tb:.6g} s: {err} (derivatives too "
            "large for the solver, e.g. a Nussbaum gain near overflow)", t=ta) from err


def integrate(loop, rhs_obj, X0, cuts, *, method="LSODA", rtol=1e-9, atol=1e-14,
              n_points=2001, dense_per_step=3, max_rhs_per_segment=10_000, fallback="Radau",
              progress=False, max_step=np.inf, why=lambda t: "", peak=None):
    """Integrate a loop's right-hand side over the segments between ``cuts``.

    ``rhs_obj`` has ``start_segment(ta, tb)``, ``rhs(t, X)`` and optionally
    ``jac(t, X)``; the solver restarts at every cut, a segment past its budget
    of right-hand-side calls is redone with ``fallback``, and the samples are
    the solver steps, ``dense_per_step`` dense points inside each step and a
    uniform grid (see :func:`simulate`). ``why(t)`` adds the cause to failure
    messages. ``peak(T, XS)``, if given, is a signal (e.g. ``u``) whose largest
    ``|value|`` in each segment is located on the dense output and added as a
    sample. Returns ``(T, XS, segment_of, segments, nfev)``.
    """
    base_rhs = rhs_obj.rhs
    jac = getattr(rhs_obj, "jac", None) if method in _IMPLICIT else None
    counter = {"n": 0, "total": 0, "limit": max_rhs_per_segment}
    calls = [0]  # right-hand-side calls in the current segment (a cell: cheap to update)

    def rhs(t, X):
        calls[0] += 1
        if calls[0] > counter["limit"]:
            raise _Budget
        try:
            dX = base_rhs(t, X)
        except SimulationError as err:  # named by the loop; say why when mu is the cause
            raise SimulationError(f"{err}{why(t)}", t=err.t, signal=err.signal) from err
        except NussbaumOverflowError as err:
            raise SimulationError(f"at t={t:.9g} s: {err}{why(t)}", t=t, signal="N") from err
        except (FloatingPointError, OverflowError, ZeroDivisionError) as err:
            raise SimulationError(f"at t={t:.9g} s: {err}{why(t)}", t=t) from err
        except RuntimeError as err:  # interconnect: a NaN signal reads as an algebraic loop
            if isinstance(err, SimulationError) or "algebraic loop" not in str(err):
                raise
            raise SimulationError(f"a signal of the loop is not finite at t={t:.9g} s "
                                  f"(python-control: {err})", t=t) from err
        if type(rhs_obj) is _GenericLoop and not np.all(np.isfinite(dX)):
            bad = int(np.flatnonzero(~np.isfinite(dX))[0])
            name = _state_name(loop, bad)
            raise SimulationError(
                f"the derivative of {name} is {dX[bad]} at t={t:.9g} s", t=t, signal=name)
        return dX

    t_grid = np.linspace(cuts[0], cuts[-1], n_points)
    times, states, segs, seg_of = [], [], [], []
    X = X0.copy()
    for k, (ta, tb) in enumerate(zip(cuts[:-1], cuts[1:])):
        used = method
        calls[0] = 0
        rhs_obj.start_segment(ta, tb)
        try:
            sol = _solve(rhs, ta, tb, X, method, rtol, atol, max_step, jac)
        except _Budget:
            used = fallback
            counter["total"] += calls[0]
            calls[0] = 0
            counter["limit"] = 50 * max_rhs_per_segment
            try:
                sol = _solve(rhs, ta, tb, X, fallback, rtol, atol, max_step,
                             getattr(rhs_obj, "jac", None))
            except _Budget:
                raise SimulationError(
                    f"segment [{ta:.6g}, {tb:.6g}] s needed more than "
                    f"{counter['limit']} right-hand-side calls with {method} and {fallback}"
                    + why(ta), t=ta) from None
            finally:
                counter["limit"] = max_rhs_per_segment
        counter["total"] += calls[0]
        if not sol.success:
            raise SimulationError(
                f"{used} failed on [{ta:.6g}, {tb:.6g}] s at t={sol.t[-1]:.9g}: {sol.message}"
                + why(float(sol.t[-1])), t=float(sol.t[-1]))
        steps = sol.t
        frac = np.arange(1, dense_per_step + 1) / (dense_per_step + 1)
        inner = (steps[:-1, None] + np.diff(steps)[:, None] * frac[None, :]).ravel()
        # every solver step is a sample (a microsecond peak sits on steps 1e-9 s apart);
        # a dense or grid point is dropped only next to another sample (see _samples).
        # Every segment keeps both of its ends: a jump instant appears twice, once
        # closing the segment before it and once opening the one after it.
        # Solver steps come from sol.y, the points between them from dense output.
        ts = _samples.sample_times(
            steps, np.concatenate([inner, t_grid[(t_grid > ta) & (t_grid < tb)]]))
        at_step = np.isin(ts, steps)
        Xs = np.empty((X.size, ts.size))
        Xs[:, at_step] = sol.y[:, np.searchsorted(steps, ts[at_step])]
        if (~at_step).any():
            Xs[:, ~at_step] = _dense(sol, steps, ts[~at_step])
        if peak is not None:  # the true maximum of |peak| near the largest sample
            ts, Xs = _with_peak(sol, steps, ts, Xs, peak)
        seg_of.append(np.full(ts.size, k))
        times.append(ts)
        states.append(Xs)
        segs.append({"t0": ta, "t1": tb, "method": used, "nfev": int(sol.nfev),
                     "steps": int(len(steps) - 1)})
        X = sol.y[:, -1]
        if progress:
            print(f"\r  segment {k + 1}/{len(cuts) - 1}  t = {tb:7.3f} s  "
                  f"rhs calls = {counter['total']}", end="", file=_sys.stderr, flush=True)
    if progress:
        print(file=_sys.stderr)
    return (np.concatenate(times), np.concatenate(states, axis=1), np.concatenate(seg_of),
            segs, counter["total"])


def simulate(loop, tf: float, x0, params: dict | None = None, method: str = "LSODA",
             rtol: float = 1e-9, atol: float = 1e-14, n_points: int = 2001,
             dense_per_step: int = 3, max_rhs_per_segment: int = 10_000,
             fallback: str = "Radau", progress: bool = False, t0: float = 0.0,
             fast: bool = True, max_step: float = np.inf,
             quadratures: bool = True) -> ct.TimeResponseData:
    """Simulate a closed loop from :func:`closed_loop` (or any closed ``InterconnectedSystem``).

    Parameters
    ----------
    loop : control.InterconnectedSystem
        A loop without external inputs.
    tf : float
        Final time, s.
    x0 : array_like
        The plant's initial state; the controller's initial state comes from
        its params (``ctrl_theta_hat0`` ...). A full loop state is accepted too.
    params : dict, optional
        python-control parameter overrides (e.g. ``{"ctrl_Gamma": 0.01}``).
    method : str
        scipy ``solve_ivp`` method; LSODA copes with the stiff Nussbaum case.
    rtol, atol : float
        Solver tolerances. The states fall to 1e-13 by 10 s in Section V, so
        the default ``atol`` is tiny: the error control is relative in effect.
    n_points : int
        Uniform samples over ``[t0, tf]``; solver steps are added to them.
    dense_per_step : int
        Dense-output samples inside each solver step (for true peaks).
    max_rhs_per_segment : int
        Budget of right-hand-side calls per segment before ``fallback``.
    fallback : str
        Implicit method used when a segment exceeds its budget.
    progress : bool
        Print progress (segment and time) to stderr.
    max_step : float
        Largest solver step, s.
    quadratures : bool
        Integrate the dissipation inequality's right-hand side with the loop
        (two extra solver states; used by :func:`~adaptivebook.analysis.dissipation`).
    fast : bool
        Use the direct plant/controller routing (same equations as the
        interconnect; ``False`` calls the interconnect's own right-hand side).

    Returns
    -------
    control.TimeResponseData
        Outputs and states of the loop; ``res.nfev`` (right-hand-side calls),
        ``res.segments`` (one dict per segment), ``res.segment_of`` (segment of
        each sample) and ``res.wall_time`` are attached.

    Raises
    ------
    SimulationError
        When the solver fails or a signal becomes non-finite, with the time.

    Examples
    --------
    >>> import adaptivebook as ab
    >>> plant = ab.scalar_system().plant(theta=1.0, b=1.0)
    >>> ctrl = ab.example_a_controller(lam=1.0)
    >>> res = simulate(ab.closed_loop(plant, ctrl), tf=2.0, x0=[1.0])
    >>> bool(abs(res.outputs[0, -1]) < 1.0 * 2.72**-2)
    True
    """
    _validation.check_solver_options(method, rtol, atol, n_points, dense_per_step,
                                     max_rhs_per_segment, fallback, max_step,
                                     progress=progress, fast=fast, quadratures=quadratures)
    if getattr(loop, "_adaptivebook_tracking", None):
        from .tracking import simulate_tracking

        if t0 != 0.0:
            raise ValueError("a tracking loop is simulated from t0 = 0")
        return simulate_tracking(loop, tf, x0, params=params, method=method, rtol=rtol,
                                 atol=atol, n_points=n_points, max_step=max_step, fast=fast)
    tf, t0 = _validation.check_number(tf, "tf"), _validation.check_number(t0, "t0")
    if not np.isfinite(t0):
        raise ValueError(f"t0={t0} must be finite")
    if not np.isfinite(tf) or tf <= t0:
        raise ValueError(f"tf={tf} must be finite and > t0={t0}")
    _validation.check_work(tf, t0, max_step, n_points, loop.nstates, loop.noutputs)
    wall0 = _time.perf_counter()
    t_freeze = math.inf  # the time mu stops growing (a controller with mu_max)
    info = _validation.check_closed_loop(loop)
    params = _validation.check_params(params, [loop])
    _validation.check_unique_prefixes([loop])
    x0 = np.atleast_1d(_validation.check_real_array(x0, "x0")).ravel()
    if info:
        plant, ctrl = info["plant"], info["controller"]
        cinfo = controller_info(ctrl)
        if x0.size == plant.nstates:
            X0 = np.concatenate([x0, initial_state(ctrl, _merged_params(loop, ctrl, params))])
        elif x0.size == loop.nstates:
            X0 = x0
            if cinfo:  # the checks rho_hat0 / xi0 get
                _validation.check_full_state(cinfo["kind"], x0[plant.nstates:],
                                             getattr(cinfo["core"], "direction", 0))
        else:
            raise ValueError(
                f"x0 has {x0.size} entries: give the plant's {plant.nstates} states "
                f"{plant.state_labels} (or all {loop.nstates} loop states)")
        chains = _blocks.Chains(info.get("actuator", []), info.get("sensor", []))
        signals = [s for s in plant_signals(plant).values() if hasattr(s, "breakpoints")]
        signals += [s for s in chains.signals() if hasattr(s, "breakpoints")]
        if cinfo:  # bad params fail here, naming the parameter, not mid-run
            merged = _merged_params(loop, ctrl, params)
            cinfo["core"].pvector(merged)
            if hasattr(cinfo["core"], "breakpoints"):  # e.g. the instant mu is frozen
                signals.append(_Instants(cinfo["core"].breakpoints(merged, t0, tf)))
            _validation.check_section3_params(cinfo["kind"], cinfo["core"].prefix, merged)
            consts = cinfo["core"].constants(merged)
            sig = plant_signals(plant)
            overrides = any(str(key).startswith(cinfo["core"].prefix) for key in params)
            if info.get("check_assumptions", True) and sig and (
                    overrides or not (t0 >= 0 and tf <= 20.0)):
                # closed_loop checked [0, 20] s with the controller's own constants; the
                # run goes beyond it, or params override them (e.g. ctrl_delta)
                _validation.check_assumptions_over(
                    cinfo["kind"], sig.get("theta"), sig.get("b"), consts["delta"],
                    getattr(cinfo["core"], "direction", 0), t0, tf)
            _validation.check_segments(signals, t0, tf)
            horizon = dict(lam=consts["lam"], rtol=rtol, atol=atol,
                           scale=float(np.max(np.abs(x0[:plant.nstates]))))
            # with mu frozen at mu_max (a remedy) mu stops growing at T = ln(mu_max)/lambda
            t_freeze = (cinfo["core"].freeze_time(merged)
                        if hasattr(cinfo["core"], "freeze_time") else math.inf)
            _validation.check_horizon(horizon["lam"], min(tf, t_freeze), t0, rtol, atol,
                                      horizon["scale"], action="warn")
        fused = bool(fast and cinfo and plant_signals(plant).get("system") is not None
                     and plant.outfcn is None and chains.fusable)
        if fused:
            rhs_obj, path = _FusedLoop(loop, params, quadratures=quadratures), "fused"
        elif fast and cinfo and not chains:
            rhs_obj, path = _RoutedLoop(loop, params, quadratures=quadratures), "routed"
        else:
            rhs_obj, path = _GenericLoop(loop, params), "generic"
    else:
        if x0.size != loop.nstates:
            raise ValueError(f"x0 must have {loop.nstates} entries, got {x0.size}")
        X0, signals, rhs_obj, path = x0, [], _GenericLoop(loop, params), "generic"
    if loop.ninputs:
        raise ValueError("simulate needs a closed loop without external inputs")
    n_loop = X0.size
    quad = getattr(rhs_obj, "quad", False)
    if quad:
        X0 = np.concatenate([X0, [0.0, 0.0]])
    out_fn = rhs_obj.outputs
    horizon = horizon if info and cinfo else None

    def why(t):
        """Why a run broke at ``t`` when mu = e^(lambda t) is the cause (else "")."""
        if horizon is None or t is None:
            return ""
        msg = _validation.explain_failure(min(t, t_freeze), **horizon)
        return f"; {msg}" if msg else ""

    cuts = [t0] + merged_breakpoints(signals, t0, tf) + [tf]
    T, XS, seg_of, segs, nfev = integrate(
        loop, rhs_obj, X0, cuts, method=method, rtol=rtol, atol=atol, n_points=n_points,
        dense_per_step=dense_per_step, max_rhs_per_segment=max_rhs_per_segment,
        fallback=fallback, progress=progress, max_step=max_step, why=why,
        peak=_peak_of_u(loop, rhs_obj, n_loop) if info and cinfo else None)
    quad = XS[n_loop:]
    XS = XS[:n_loop]
    if info and controller_info(info["controller"]).get("nussbaum") is not None:
        try:
            _check_xi(loop, T, XS)
        except SimulationError as err:
            raise SimulationError(f"{err}{why(err.t)}", t=err.t, signal=err.signal) from None
    Y = rhs_obj.outputs_many(T, XS)
    if Y is None:
        Y = np.empty((loop.noutputs, T.size))
        for j, (t, Xj) in enumerate(zip(T, XS.T)):
            try:
                Y[:, j] = out_fn(t, Xj)
            except NussbaumOverflowError as err:
                raise SimulationError(f"at t={t:.9g} s: {err}", t=t, signal="N") from err
    if not np.all(np.isfinite(Y)):
        i, j = np.argwhere(~np.isfinite(Y))[0]
        raise SimulationError(
            f"output {loop.output_labels[i]} is {Y[i, j]} at t={T[j]:.9g} s", t=float(T[j]),
            signal=loop.output_labels[i])
    res = ct.TimeResponseData(
        T, Y, XS, np.zeros((0, T.size)), output_labels=loop.output_labels,
        state_labels=loop.state_labels, input_labels=[], sysname=loop.name,
        params=params, title=f"Simulation of {loop.name}", plot_inputs=False, issiso=False,
    )
    res.nfev = nfev
    res.segment_of = seg_of
    res.quadratures = ({"int_k_s2": quad[0], "int_bN1_xi_dot": quad[1]} if quad.shape[0]
                       else None)
    res.segments = segs
    res.wall_time = _time.perf_counter() - wall0
    res.rtol, res.atol, res.method = rtol, atol, method
    res.loop = loop
    res.sim_params = dict(params or {})
    res.path = path
    return res


class _Instants:
    """Fixed instants as a signal-like object for :func:`merged_breakpoints`."""

    def __init__(self, times):
        self.times = sorted(float(t) for t in times)

    def breakpoints(self, t0, tf):
        return [t for t in self.times if t0 < t < tf]
