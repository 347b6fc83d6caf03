r"""Closed loops and their simulation: segments, a stiff-capable solver, true peaks.

:func:`closed_loop` builds the ``control.interconnect`` of a plant and a
controller, connected by signal name. :func:`simulate` integrates that
interconnected system's own dynamics with scipy and returns a
``control.TimeResponseData``:

* it stops and restarts the solver at every discontinuity of :math:`\theta(t)`
  and :math:`b(t)` (:math:`\operatorname{sgn}(\sin 3t)` jumps every :math:`\pi/3` s);
* its default method is LSODA, which switches to a stiff method on its own
  (RK45 needs more than :math:`10^7` right-hand-side calls on Theorem 2 when the
  Nussbaum gain must change sign); a segment that exceeds its budget of
  right-hand-side calls is redone with Radau;
* the returned samples are a uniform grid **plus** every solver step and
  dense-output points inside each step, so that microsecond peaks of ``u``
  are in the data (``TimeResponseData`` accepts non-uniform time); each jump
  instant appears twice, closing one segment and opening the next
  (``res.segment_of`` gives every sample's segment);
* for adaptivebook controllers two extra solver states integrate the right-hand
  side of the dissipation inequality (``res.quadratures``), so that
  :func:`~adaptivebook.evaluation.analysis.dissipation` needs no quadrature of sampled
  data across microsecond peaks;
* a non-finite value raises :class:`SimulationError` naming the time and
  the signal.
"""

from __future__ import annotations

import math
import time as _time

import casadi as ca
import control as ct
import numpy as np

from ..core import engine
from ..core import validation as _validation
from ..core.errors import SimulationError
from ..core.params import merged_params
from ..integration import sundials as _sundials
from ..integration.backends import (
    FusedGraph,
    GenericLoop,
    check_run,
    integrate,
    peak_of,
    response,
)
from ..laws.base import law_of
from ..laws.regulation import controller_info
from ..loop.connect import Loop, connect, loop_of
from ..model import blocks as _blocks
from ..model.nussbaum import NussbaumOverflowError
from ..model.signals import Constant, Switching, merged_breakpoints
from ..model.systems import plant_signals

__all__ = ["closed_loop", "ClosedLoop", "simulate", "SimulationError", "loop_parts",
           "loop_blocks"]


def closed_loop(plant, controller, name: str = "loop", check_assumptions: bool = True, *,
                actuator=(), sensor=(), reference=None, command=None):
    r"""Interconnect ``plant`` and ``controller`` by signal name (``control.interconnect``).

    The controller's inputs (``x1..xn``) are connected to the plant outputs
    of the same names and the plant's input ``u`` to the controller output
    ``u``. The loop's outputs are the plant outputs followed by the
    controller outputs; it has no external input.

    With ``check_assumptions`` the parameters carried by a plant built with
    :meth:`~adaptivebook.model.systems.StrictFeedback.plant` are checked against
    the controller: :math:`\theta(t)` within ``delta`` of its nominal value
    (Assumption 1, a warning), :math:`b(t)` of one sign (Assumptions 2-3) and,
    for Theorem 1, of the declared direction (Assumption 2).

    Parameters
    ----------
    actuator : list of systems, optional
        Blocks between the controller's ``u`` and the plant's ``u``, in order
        (input ``v``, output ``u``: :func:`~adaptivebook.model.blocks.saturation`,
        :func:`~adaptivebook.model.blocks.input_disturbance`).
    sensor : list of systems, optional
        Blocks between the plant's outputs and the controller's inputs of the
        same names (:func:`~adaptivebook.model.blocks.sensor_noise`). Their outputs
        (and the actuators') are loop outputs named ``<block>_<signal>``. With
        adaptivebook blocks the loop stays on :func:`simulate`'s fast path.
    reference, command : optional
        For a tracking controller of :mod:`adaptivebook.laws.tracking`: the
        reference generator (outputs ``yr, yr_d1, ...``) and its command
        ``r`` (see :func:`~adaptivebook.laws.tracking.tracking_loop`, which this
        then returns).

    Examples
    --------
    >>> from adaptivebook.sim.simulator import closed_loop
    >>> import adaptivebook as ab
    >>> wing = ab.wingrock_system()
    >>> plant = wing.plant(theta=ab.paper.THETA, b=ab.paper.B, name="plant")
    >>> ctrl = ab.theorem2_controller(wing, lam=0.6, delta=0.6, k=1, Gamma=1e-3)
    >>> loop = closed_loop(plant, ctrl)
    >>> loop.output_labels[:3]
    ['x1', 'x2', 'u']
    """
    if getattr(controller, "_adaptivebook", None):
        _validation.check_signal_names(plant, controller)
    builder = getattr(law_of(controller), "build_loop", None)  # a law with its own loop
    if builder is not None:
        if reference is None:
            raise ValueError(f"controller '{controller.name}' tracks a reference: give "
                             "reference= (e.g. adaptivebook.model.references.reference_model)")
        return builder(plant, controller, reference, command=command, name=name,
                       actuator=actuator, sensor=sensor, check_assumptions=check_assumptions)
    if reference is not None or command is not None:
        raise ValueError(f"controller '{controller.name}' regulates to zero: reference= and "
                         "command= need a tracking controller of adaptivebook.laws.tracking")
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
    if check_assumptions and info and sig:
        _check_against_plant(info, sig, controller)
    conns = _blocks.chain_connections(plant, controller, controller.input_labels,
                                      actuator, sensor)
    return connect("regulation", systems, conns, name=name, plant=plant, controller=controller,
                   actuator=actuator, sensor=sensor, check_assumptions=check_assumptions,
                   rebuild=(closed_loop, {"plant": plant, "controller": controller,
                                          "check_assumptions": False,
                                          "actuator": list(actuator), "sensor": list(sensor)}))


#: 0.2's names of the one loop class (tracking and MRAC loops are the same class)
ClosedLoop = Loop


def _check_against_plant(info, sig, controller):
    """The law's assumptions on the plant's signals over the first 20 s (``closed_loop``)."""
    core = info["core"]
    core.check_signals(sig.get("theta"), sig.get("b"), core.constants(controller.params),
                       where="the first", stacklevel=5)
    core.check_plant(sig.get("b"))


def loop_parts(loop):
    """``(plant, controller)`` of a loop built by :func:`closed_loop` (any kind).

    Regulation, tracking (``closed_loop(..., reference=...)``) and MRAC loops alike;
    the other parts are attributes of the loop (:class:`~adaptivebook.loop.connect.Loop`).
    """
    loop = loop_of(loop)
    return loop.plant, loop.controller


def loop_blocks(loop) -> dict:
    """``{"actuator": [...], "sensor": [...]}``: the blocks of a loop from :func:`closed_loop`."""
    loop = loop_of(loop)
    return {"actuator": list(loop.actuator), "sensor": list(loop.sensor)}


class _FusedLoop(FusedGraph):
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
        self.cparams = merged_params(loop, self.ctrl, params)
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

    def signal_slots(self) -> list:
        """``(input index, signal)`` of the time-varying inputs of the graph."""
        return [(self.i_theta, self.theta), (self.i_b, self.b), *self.chains.slots(self.i_w)]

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
    # the controller's u after the quadratures: the compiled back end bounds its peaks
    return engine.Function("loop", [t, *xp, *xc, *th, b, *w, p], [*outs, step[0], check])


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
        self.pparams = merged_params(loop, self.plant, params)
        self.cparams = merged_params(loop, self.ctrl, params)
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
        self.core._fill(t, xc, yin, self.cparams)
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


def simulate(loop, tf: float, x0, params: dict | None = None, method: str | None = None,
             rtol: float | None = None, atol: float | None = None, n_points: int = 2001,
             dense_per_step: int | None = None, max_rhs_per_segment: int = 10_000,
             fallback: str = "Radau", progress: bool = False, t0: float = 0.0,
             fast: bool = True, max_step: float = np.inf,
             quadratures: bool = True, backend: str = "auto") -> ct.TimeResponseData:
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
    method : str, optional
        scipy ``solve_ivp`` method (``None``: LSODA, which copes with the stiff
        Nussbaum case); given, ``backend="auto"`` runs scipy.
    rtol, atol : float, optional
        Solver tolerances; ``None``: the back end's own (scipy 1e-9, 1e-14;
        sundials 1e-11, 1e-18, ``integration.sundials.DEFAULT_TOLERANCES``; equal
        numbers are not equal accuracy on the two).
        The states fall to 1e-13 by 10 s in Section V, so the default ``atol``
        is tiny: the error control is relative in effect. ``res.rtol`` and
        ``res.atol`` hold the ones used.
    n_points : int
        Uniform samples over ``[t0, tf]``; solver steps are added to them.
    dense_per_step : int, optional
        scipy's dense-output samples inside each solver step (for true peaks;
        ``None``: 3). Given, ``backend="auto"`` runs scipy; CVODES finds peaks
        from total-variation bounds instead.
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
        (two extra solver states; used by :func:`~adaptivebook.evaluation.analysis.dissipation`).
    fast : bool
        Use the direct plant/controller routing (same equations as the
        interconnect; ``False`` calls the interconnect's own right-hand side).
    backend : {"auto", "scipy", "sundials"}
        ``"sundials"``: a fused loop integrated by CVODES in compiled code
        (:mod:`adaptivebook.integration.sundials`); it falls back to scipy, saying why in
        ``res.backend_reason``, when the loop has a Python signal or CVODES fails.
        ``"auto"`` (default): CVODES when it applies, unless ``method``,
        ``dense_per_step`` or ``max_step`` is given or the law expects a Nussbaum flip
        (decided from the inputs alone, ``integration.sundials.plan``); ``"scipy"``:
        LSODA (or ``method``) with a Python right-hand side. ``res.backend`` and
        ``res.backend_reason`` say which ran and why.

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
    >>> from adaptivebook.sim.simulator import simulate
    >>> import adaptivebook as ab
    >>> plant = ab.scalar_system().plant(theta=1.0, b=1.0)
    >>> ctrl = ab.example_a_controller(lam=1.0)
    >>> res = simulate(ab.closed_loop(plant, ctrl), tf=2.0, x0=[1.0])
    >>> bool(abs(res.outputs[0, -1]) < 1.0 * 2.72**-2)
    True
    """
    options = dict(method=method, rtol=rtol, atol=atol, n_points=n_points,
                   dense_per_step=dense_per_step, max_rhs_per_segment=max_rhs_per_segment,
                   fallback=fallback, progress=progress, t0=t0, fast=fast, max_step=max_step,
                   quadratures=quadratures, backend=backend)
    tf, t0, x0, backend = check_run(loop, tf, x0, options)
    options.update(t0=t0, backend=backend)
    ours = isinstance(loop, Loop)
    if ours:
        loop.check_params_unchanged()
    run = getattr(law_of(loop.controller), "run", None) if ours else None
    if run is not None:  # a law that runs its own loops (tracking, MRAC), same checked options
        return run(loop, tf, x0, params, **options)
    wall0 = _time.perf_counter()
    t_freeze = math.inf  # the time mu stops growing (a controller with mu_max)
    _validation.check_closed_loop(loop)
    info = loop.parts() if ours else {}
    params = _validation.check_params(params, [loop])
    _validation.check_unique_prefixes([loop])
    if info:
        plant, ctrl = info["plant"], info["controller"]
        cinfo = controller_info(ctrl)
        if x0.size == plant.nstates:
            X0 = np.concatenate([x0, cinfo["core"].initial_state(merged_params(loop, ctrl,
                                                                              params))])
        elif x0.size == loop.nstates:
            X0 = x0
            if cinfo:  # the checks rho_hat0 / xi0 get, by the law itself
                cinfo["core"].check_state(x0[plant.nstates:])
        else:
            raise ValueError(
                f"x0 has {x0.size} entries: give the plant's {plant.nstates} states "
                f"{plant.state_labels} (or all {loop.nstates} loop states)")
        chains = _blocks.Chains(info.get("actuator", []), info.get("sensor", []))
        signals = [s for s in plant_signals(plant).values() if hasattr(s, "breakpoints")]
        signals += [s for s in chains.signals() if hasattr(s, "breakpoints")]
        if cinfo:  # bad params fail here, naming the parameter, not mid-run
            merged = merged_params(loop, ctrl, params)
            cinfo["core"].pvector(merged)
            if hasattr(cinfo["core"], "breakpoints"):  # e.g. the instant mu is frozen
                signals.append(_Instants(cinfo["core"].breakpoints(merged, t0, tf)))
            consts = cinfo["core"].constants(merged)
            sig = plant_signals(plant)
            overrides = any(str(key).startswith(cinfo["core"].prefix) for key in params)
            if loop.check_assumptions and sig and (
                    overrides or not (t0 >= 0 and tf <= 20.0)):
                # closed_loop checked [0, 20] s with the controller's own constants; the
                # run goes beyond it, or params override them (e.g. ctrl_delta)
                cinfo["core"].check_signals(sig.get("theta"), sig.get("b"), consts, t0, tf)
            _validation.check_segments(signals, t0, tf)
            horizon = dict(lam=consts["lam"], scale=float(np.max(np.abs(x0[:plant.nstates]))))
            # with mu frozen at mu_max (a remedy) mu stops growing at T = ln(mu_max)/lambda
            t_freeze = (cinfo["core"].freeze_time(merged)
                        if hasattr(cinfo["core"], "freeze_time") else math.inf)
        why_not = [why for bad, why in [
            (not fast, "fast=False"),
            (not cinfo, "the controller is not one of adaptivebook's laws"),
            (plant_signals(plant).get("system") is None,
             "the plant is not an adaptivebook StrictFeedback plant"),
            (plant.outfcn is not None, "the plant has its own output function"),
            (not chains.fusable, "a block of the loop has no expression graph")] if bad]
        if not why_not:
            rhs_obj, path = _FusedLoop(loop, params, quadratures=quadratures), "fused"
        elif fast and cinfo and not chains:
            rhs_obj, path = _RoutedLoop(loop, params, quadratures=quadratures), "routed"
        else:
            rhs_obj, path = GenericLoop(loop, params), "generic"
        path_why = "; ".join(why_not)
    else:
        if x0.size != loop.nstates:
            raise ValueError(f"x0 must have {loop.nstates} entries, got {x0.size}")
        X0, signals, rhs_obj, path = x0, [], GenericLoop(loop, params), "generic"
        path_why = "the loop was not built by adaptivebook.closed_loop"
    if loop.ninputs:
        raise ValueError("simulate needs a closed loop without external inputs")
    n_loop = X0.size
    quad = getattr(rhs_obj, "quad", False)
    if quad:
        X0 = np.concatenate([X0, [0.0, 0.0]])
    out_fn = rhs_obj.outputs
    horizon = horizon if info and cinfo else None
    law_why = (cinfo["core"].flip_expected(merged, plant_signals(plant).get("b"), t0)
               if info and cinfo else "")
    if horizon is not None:  # the tolerances of the back end that runs first
        horizon["rtol"], horizon["atol"] = _sundials.tolerances(
            _sundials.plan(backend, rhs_obj if path == "fused" else None, method,
                           dense_per_step, max_step, law_why)[0], rtol, atol)
        _validation.check_horizon(horizon["lam"], min(tf, t_freeze), t0, horizon["rtol"],
                                  horizon["atol"], horizon["scale"], action="warn")

    def why(t):
        """Why a run broke at ``t`` when mu = e^(lambda t) is the cause (else "")."""
        if horizon is None or t is None:
            return ""
        msg = _validation.explain_failure(min(t, t_freeze), **horizon)
        return f"; {msg}" if msg else ""

    cuts = [t0] + merged_breakpoints(signals, t0, tf) + [tf]
    (T, XS, seg_of, segs, nfev), ran, reason, (rtol, atol, ran_method) = _sundials.dispatch(
        backend, rhs_obj if path == "fused" else None, X0, cuts, lambda rtol, atol: integrate(
            loop, rhs_obj, X0, cuts, method=method, rtol=rtol, atol=atol, n_points=n_points,
            dense_per_step=dense_per_step, max_rhs_per_segment=max_rhs_per_segment,
            fallback=fallback, progress=progress, max_step=max_step, why=why,
            peak=peak_of(loop, rhs_obj, n_loop) if info and cinfo else None),
        method=method, rtol=rtol, atol=atol, n_points=n_points, max_step=max_step,
        max_steps=max_rhs_per_segment, progress=progress, dense_per_step=dense_per_step,
        law_why=law_why)
    quad = XS[n_loop:]
    XS = XS[:n_loop]
    if info and cinfo:
        try:
            cinfo["core"].check_trajectory(loop, T, XS)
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
    return response(
        loop, T, Y, XS, title="Simulation", run=(seg_of, segs, nfev), params=params,
        quadratures=({"int_k_s2": quad[0], "int_bN1_xi_dot": quad[1]} if quad.shape[0]
                     else None), path=path, path_why=path_why, backend=(ran, reason),
        wall0=wall0, tolerances=(rtol, atol, ran_method))


class _Instants:
    """Fixed instants as a signal-like object for :func:`merged_breakpoints`."""

    def __init__(self, times):
        self.times = sorted(float(t) for t in times)

    def breakpoints(self, t0, tf):
        return [t for t in self.times if t0 < t < tf]
