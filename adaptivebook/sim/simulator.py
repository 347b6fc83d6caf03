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

import sys
import time as _time
from types import SimpleNamespace as _SimpleNamespace

import control as ct
import numpy as np

from ..core import validation as _validation
from ..core.errors import SimulationError
from ..core.params import merged_params
from ..core.validation import InputError
from ..integration import sundials as _sundials
from ..integration.backends import (
    GenericLoop,
    check_run,
    integrate,
    peak_of,
    response,
)
from ..laws import registry as _registry
from ..laws.base import law_of
from ..laws.regulation import controller_info
from ..loop.connect import Loop, connect, loop_of
from ..model import blocks as _blocks
from ..model.nussbaum import NussbaumOverflowError
from ..model.signals import merged_breakpoints
from ..model.systems import plant_signals
from .fused import FusedLoop, graph_parts

__all__ = ["closed_loop", "ClosedLoop", "simulate", "simulate_batch", "SimulationError",
           "loop_parts", "loop_blocks", "example_loop"]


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


ClosedLoop = Loop
"""0.2's names of the one loop class (tracking and MRAC loops are the same class)."""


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
             quadratures: bool = True, backend: str = "auto", xr0=None, theta_l=None,
             b_l=None, xm0=None) -> ct.TimeResponseData:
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
        sundials 1e-11, 1e-18; native 1e-10, 1e-18:
        ``integration.sundials.DEFAULT_TOLERANCES``; equal numbers are not equal accuracy on
        the back ends), or the law's own for the back end that
        runs (``Law.default_tolerances``: the exact Nussbaum tracking law, tighter; the
        backstepping laws on native, 3e-10, as accurate as CVODES' default there). Refused
        before the run: ``rtol`` below 100 eps and ``atol`` below
        :math:`2\\varepsilon^2 \\max(1, |x_0|)` (``validation.RTOL_MIN``, ``ATOL_MIN``: float64
        cannot meet them).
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
    backend : {"auto", "scipy", "sundials", "native"}
        ``"native"``: a fused loop integrated whole in compiled C by an explicit
        Dormand-Prince 5(4) pair (:mod:`adaptivebook.integration.native`; needs a C
        compiler at run time); a run that turns stiff goes to CVODES, saying why.
        ``"sundials"``: a fused loop integrated by CVODES in compiled code
        (:mod:`adaptivebook.integration.sundials`); it falls back to scipy, saying why in
        ``res.backend_reason``, when the loop has a Python signal or CVODES fails.
        ``"auto"`` (default): native where a C compiler exists, else CVODES, when they
        apply, unless ``method``,
        ``dense_per_step`` or ``max_step`` is given or the law expects a Nussbaum flip
        (decided from the inputs alone, ``integration.sundials.plan``); ``"scipy"``:
        LSODA (or ``method``) with a Python right-hand side. ``res.backend`` and
        ``res.backend_reason`` say which ran and why.
    xr0 : array_like, optional
        The reference's initial state (tracking and MRAC loops; default zero). ``xm0``
        is MRAC's 0.2 name of it, ``params={"ref_x0": ...}`` tracking's.
    theta_l, b_l : array_like and float, optional
        The congealed constants a law builds its run's claims on (MRAC's ``V`` and
        ``L``; default the nominal values of the plant's signals).

    Returns
    -------
    adaptivebook.core.results.SimulationResult
        Outputs and states of the loop; ``res.nfev`` (right-hand-side calls),
        ``res.segments`` (one dict per segment), ``res.segment_of`` (segment of
        each sample) and ``res.wall_time`` are attached.

    Raises
    ------
    SimulationError
        When the solver fails or a signal becomes non-finite, with the time.

    Notes
    -----
    Every run of a law that integrates its dissipation identity is checked against it
    before it is returned (``Law.certify``): a broken identity is redone on the next back
    end (native, then CVODES, then scipy) when ``backend="auto"`` chose it
    (``res.backend_reason`` says so); otherwise it raises.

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
    run = _prepare(loop, tf, x0, params, dict(
        method=method, rtol=rtol, atol=atol, n_points=n_points, dense_per_step=dense_per_step,
        max_rhs_per_segment=max_rhs_per_segment, fallback=fallback, progress=progress, t0=t0,
        fast=fast, max_step=max_step, quadratures=quadratures, backend=backend), xr0, theta_l,
        b_l, xm0)
    return _finish(run, _integrate(run))


def simulate_batch(jobs, progress: bool = False, record: bool = False) -> list:
    """Simulate many runs; those of one loop design go through one compiled call.

    ``jobs`` is a sequence of dicts of :func:`simulate`'s arguments (``loop``,
    ``tf``, ``x0`` and any option). Every job is prepared and checked as
    :func:`simulate` does; the runs the native back end takes (``backend="auto"``
    or ``"native"`` on a fused loop, a C compiler present) are grouped by loop
    design and integrated by :func:`adaptivebook.integration.native.integrate_batch`,
    the others one by one. Each result is the one :func:`simulate` returns for its
    job (the same numbers: the batch runs the same compiled code per run), or the
    exception :func:`simulate` raises for it (an
    :class:`~adaptivebook.core.validation.InputError`, a :class:`SimulationError`, ...),
    in the order of ``jobs``. ``record=True`` gives
    ``(result, warnings)`` pairs, each job's warnings caught instead of shown.
    A batched run's ``wall_time`` is its own preparation and checks plus an equal
    share of its batch's integration.

    Examples
    --------
    >>> import adaptivebook as ab
    >>> from adaptivebook.sim.simulator import simulate_batch
    >>> loop = ab.paper.section5_loops(which=("Theorem1",))["Theorem1"]
    >>> out = simulate_batch([dict(loop=loop, tf=1.0, x0=[0.1 * k, 0.0]) for k in (1, 2)])
    >>> one = ab.simulate(loop, 1.0, [0.1, 0.0])
    >>> [type(r).__name__ for r in out], bool((out[0].states == one.states).all())
    (['SimulationResult', 'SimulationResult'], True)
    """
    import warnings

    from ..integration import native

    if isinstance(jobs, (dict, str, bytes)) or not hasattr(jobs, "__len__"):
        raise TypeError(f"jobs must be a list of dicts of simulate's arguments, got "
                        f"{type(jobs).__name__}")
    bad = [i for i, job in enumerate(jobs) if not isinstance(job, dict)]
    if bad:
        raise TypeError(f"jobs[{bad[0]}] is a {type(jobs[bad[0]]).__name__}: every job is a "
                        "dict of simulate's arguments (loop, tf, x0 and options)")
    n = len(jobs)
    preps, caught, spent = [None] * n, [[] for _ in range(n)], [0.0] * n
    for i, job in enumerate(jobs):
        job = dict(job)
        t_start = _time.perf_counter()
        with warnings.catch_warnings(record=True) as got:
            warnings.simplefilter("always")
            try:
                loop, tf, x0 = job.pop("loop"), job.pop("tf"), job.pop("x0")
                xr0, theta_l, b_l, xm0 = (job.pop(k, None)
                                          for k in ("xr0", "theta_l", "b_l", "xm0"))
                params = job.pop("params", None)
                if set(job) - set(_DEFAULTS):
                    raise TypeError("simulate_batch: unknown options "
                                    f"{sorted(set(job) - set(_DEFAULTS))}")
                preps[i] = _prepare(loop, tf, x0, params, {**_DEFAULTS, **job}, xr0, theta_l,
                                    b_l, xm0)
            except Exception as err:  # noqa: BLE001 - the job's result: what simulate raises
                preps[i] = err
        caught[i] += got
        spent[i] += _time.perf_counter() - t_start
    outs: dict = {}
    groups: dict = {}
    for i, r in enumerate(preps):
        if not isinstance(r, Exception) and r.first == "native":
            o = r.opts
            key = (native.design_key(r.fused, r.cuts[0], r.cuts[1], r.fused.nout > r.fused.nx),
                   r.run_tol, o["n_points"], o["max_rhs_per_segment"])
            groups.setdefault(key, []).append(i)
    for idx in groups.values():
        rs = [preps[i] for i in idx]
        o = rs[0].opts
        rt, at = rs[0].run_tol
        t_start = _time.perf_counter()
        try:
            got = native.integrate_batch([(r.fused, r.X0, r.cuts) for r in rs], rtol=rt,
                                         atol=at, n_points=o["n_points"],
                                         max_steps=20 * o["max_rhs_per_segment"])
        except native.Unavailable:
            continue  # each run on its own, which says why
        share = (_time.perf_counter() - t_start) / len(idx)
        for i, g in zip(idx, got):
            if not isinstance(g, Exception):  # a run the batch could not take: on its own
                outs[i] = (g, "native", preps[i].why_first, (rt, at, "DOPRI5"))
                spent[i] += share
    results = []
    for i, r in enumerate(preps):
        t_start = _time.perf_counter()
        with warnings.catch_warnings(record=True) as got:
            warnings.simplefilter("always")
            if isinstance(r, Exception):
                res = r
            else:
                try:
                    res = _finish(r, outs[i] if i in outs else _integrate(r))
                except Exception as err:  # noqa: BLE001 - the job's result, as above
                    res = err
        caught[i] += got
        if not isinstance(res, Exception) and i in outs:
            res.wall_time = spent[i] + (_time.perf_counter() - t_start)
        results.append(res)
        if progress:
            print(f"\r  run {i + 1}/{n}", end="", file=sys.stderr, flush=True)
    if progress:
        print(file=sys.stderr)
    if record:
        return list(zip(results, caught))
    for got in caught:  # shown as simulate would have shown them
        for w in got:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    return results


#: simulate's options and their defaults (simulate_batch fills a job's options from them)
_DEFAULTS = dict(method=None, rtol=None, atol=None, n_points=2001, dense_per_step=None,
                 max_rhs_per_segment=10_000, fallback="Radau", progress=False, t0=0.0,
                 fast=True, max_step=np.inf, quadratures=True, backend="auto")


def _prepare(loop, tf, x0, params, options, xr0, theta_l, b_l, xm0):
    """Steps 1-5 of :func:`simulate`: everything a run needs before it is integrated."""
    o = options
    method, rtol, atol, dense_per_step, max_step = (o["method"], o["rtol"], o["atol"],
                                                    o["dense_per_step"], o["max_step"])
    t0, fast, quadratures = o["t0"], o["fast"], o["quadratures"]
    tf, t0, x0, backend, estimate = check_run(loop, tf, x0, dict(o), with_estimate=True)
    # checked: the numbers they mean (a float128, a Fraction or a 0-d array reached LSODA)
    rtol, atol = (None if tol is None else float(tol) for tol in (rtol, atol))
    wall0 = _time.perf_counter()
    asked = dict(rtol=rtol, atol=atol)  # the dispatch reports the tolerances that ran
    # 1. the loop, its law and the params in effect
    _validation.check_closed_loop(loop)
    params = dict(_validation.check_params(params, [loop], extra=("ref_x0",)))
    _validation.check_unique_prefixes([loop])
    ours = isinstance(loop, Loop)
    if ours:
        loop.check_params_unchanged()
    law = law_of(loop.controller) if ours else None
    if xm0 is not None:  # MRAC's 0.2 name of xr0
        if xr0 is not None:
            raise InputError("give xr0 or xm0 (its 0.2 name for an MRAC loop), not both")
        xr0 = xm0
    if "ref_x0" in params:  # 0.2's way to give the reference's initial state
        ref_x0 = params.pop("ref_x0")
        xr0 = ref_x0 if xr0 is None else xr0
    cparams = merged_params(loop, loop.controller, params) if law else {}
    if law:  # bad params fail here, naming the parameter, not mid-run
        law.pvector(cparams)
    claims = {"theta_l": theta_l, "b_l": b_l}
    if law is None and (theta_l is not None or b_l is not None):
        raise InputError("theta_l and b_l are the constants an adaptivebook law builds its V "
                         "on: this loop has none")
    # 2. the initial state
    X0 = _initial_state(loop, law, x0, cparams, xr0)
    # 3. the segments: every jump of theta(t), b(t), the command, the blocks' signals, the law
    sig = plant_signals(loop.plant) if ours else {}
    signals = [s for s in (sig.get("theta"), sig.get("b"), loop.signal if ours else None)
               if hasattr(s, "breakpoints")]
    if ours:
        chains = _blocks.Chains(loop.actuator, loop.sensor)
        signals += [s for s in chains.signals() if hasattr(s, "breakpoints")]
    if law:
        signals.append(_Instants(law.breakpoints(cparams, t0, tf)))
    _validation.check_segments(signals, t0, tf)
    cuts = [t0] + merged_breakpoints(signals, t0, tf) + [tf]
    cuts = [c for i, c in enumerate(cuts) if i == 0 or c - cuts[i - 1] > 1e-12 * max(1.0, c)]
    # 4. the law's assumptions over the horizon (the builder checked [0, 20] s)
    if law and sig and loop.check_assumptions and (
            any(str(key).startswith(law.prefix) for key in params) or not (t0 >= 0
                                                                           and tf <= 20.0)):
        law.check_signals(sig.get("theta"), sig.get("b"), law.constants(cparams), t0, tf)
    # 5. the route: one fused graph, the routed plant of your own, or python-control's
    rhs_obj, path, path_why = _route(loop, law, params, quadratures, claims, fast)
    fused = rhs_obj if path == "fused" else None
    law_why = law.flip_expected(cparams, sig.get("b"), t0) if law else ""
    why = _no_why
    rate, rate_why = estimate[:2] if law else (None, "")
    stiff = (rate, rate_why, (tf - t0) / max(o["n_points"] - 1, 1))
    first, why_first = _sundials.plan(backend, fused, method, dense_per_step, max_step, law_why,
                                      stiff)
    # the tolerances: the given ones, else the law's own default for the back end that runs
    # first (Law.default_tolerances), else that back end's; scipy's likewise for a fallback
    run_tol = _tolerances(law, first, rtol, atol)
    scipy_tol = _tolerances(law, "scipy", rtol, atol)
    _validation.check_atol_scale(run_tol[1], X0)
    if law:  # the law's horizon, at the tolerances of the back end that runs first
        why = law.horizon(cparams, t0, tf, x0, *run_tol, loop=loop, X0=X0)
    n_loop = X0.size
    nq = rhs_obj.nout - n_loop
    X0 = np.concatenate([X0, np.zeros(nq)])
    return _SimpleNamespace(**{k: v for k, v in locals().items() if k not in ("o", "options")},
                            opts=dict(o, t0=t0, backend=backend))


def _integrate(r):
    """Step 6 of :func:`simulate`: integrate on the back end the inputs choose."""
    o = r.opts
    loop, rhs_obj, X0, cuts = r.loop, r.rhs_obj, r.X0, r.cuts
    return _sundials.dispatch(
        o["backend"], r.fused, X0, cuts, lambda _rtol, _atol: integrate(
            loop, rhs_obj, X0, cuts, method=o["method"], rtol=r.scipy_tol[0],
            atol=r.scipy_tol[1],
            n_points=o["n_points"], dense_per_step=o["dense_per_step"],
            max_rhs_per_segment=o["max_rhs_per_segment"], fallback=o["fallback"],
            progress=o["progress"], max_step=o["max_step"], why=r.why,
            peak=peak_of(loop, rhs_obj, r.n_loop) if r.law else None),
        method=o["method"], rtol=r.rtol, atol=r.atol,
        tol=lambda name: _tolerances(r.law, name, r.rtol, r.atol), n_points=o["n_points"],
        max_step=o["max_step"], max_steps=o["max_rhs_per_segment"], progress=o["progress"],
        dense_per_step=o["dense_per_step"], law_why=r.law_why, stiff=r.stiff)


def _finish(r, integrated):
    """Steps 7-8 of :func:`simulate`: trajectory checks, outputs, the run's certificate."""
    (T, XS, seg_of, segs, nfev), ran, reason, (r_ran, a_ran, ran_method) = integrated
    rtol, atol = r.scipy_tol if ran == "scipy" else (r_ran, a_ran)
    loop, law, why, n_loop, nq, o = r.loop, r.law, r.why, r.n_loop, r.nq, r.opts
    backend, asked = o["backend"], r.asked
    if r.fused is None and r.path_why and ran == "scipy" and backend != "scipy":
        reason = f"{reason}: {r.path_why}"  # which part of the loop has no graph, and why
    quad, XS = XS[n_loop:], XS[:n_loop]
    # 7. what the law knows exactly of an accepted trajectory, then the outputs
    if law:
        try:
            law.check_trajectory(loop, T, XS)
        except SimulationError as err:
            raise type(err)(f"{err}{why(err.t)}", t=err.t, signal=err.signal) from None
    Y = _outputs(loop, r.rhs_obj, T, XS)
    res = response(
        loop, T, Y, XS, title=law.run_title if law else "Simulation", run=(seg_of, segs, nfev),
        params=r.params, quadratures=(dict(zip(law.quadratures, quad)) if nq else None),
        path=r.path, path_why=r.path_why, backend=(ran, reason), wall0=r.wall0,
        tolerances=(rtol, atol, ran_method), breakpoints=r.cuts[1:-1],
        **(law.result_extras(loop, r.cparams, r.claims) if law else {}))
    # 8. the run's own certificate: its claimed identity, integrated with it, must hold
    broken = law.certify(res) if law else ""
    if broken:
        nxt = {"native": "sundials", "sundials": "scipy"}.get(ran)
        if nxt and backend in ("auto", "native"):  # the next back end, said

            def rerun(on):
                return simulate(loop, r.tf, r.x0, params=r.params,
                                **{**o, **asked, "backend": on}, xr0=r.xr0,
                                theta_l=r.theta_l, b_l=r.b_l)
            try:
                again = rerun(nxt)
            except SimulationError as err:  # CVODES failed its certificate too: scipy
                if nxt != "sundials" or getattr(err, "signal", None) != "dissipation":
                    raise
                again = rerun("scipy")
            again.backend_reason = (f"the {ran} run failed its certificate ({broken}); rerun "
                                    f"on {again.backend}: {again.backend_reason}")
            return again
        raise law.simulation_error(
            f"{broken} on the {ran} back end (rtol={rtol:g}, atol={atol:g}){why(None)}: "
            "tighten rtol/atol, try the other back end, or start with a smaller gain at x0 "
            "(nearer the origin, smaller k or delta)", t=float(T[-1]), signal="dissipation")
    return res


def _no_why(t):
    return ""


def _tolerances(law, backend, rtol, atol):
    """``(rtol, atol)`` on ``backend``: the given ones, else the law's own default for that
    back end (``Law.default_tolerances``), else the back end's
    (``integration.sundials.DEFAULT_TOLERANCES``)."""
    own = law.default_tolerances(backend) if law is not None else None
    if own:
        return (own[0] if rtol is None else rtol), (own[1] if atol is None else atol)
    return _sundials.tolerances(backend, rtol, atol)


def _initial_state(loop, law, x0, cparams, xr0) -> np.ndarray:
    """The loop's initial state: the plant's ``x0``, the law's estimates, the reference's.

    A full loop state is accepted too (its controller part checked by the law).
    """
    if not isinstance(loop, Loop):
        if x0.size != loop.nstates:
            raise InputError(f"x0 has {x0.size} entries: give all {loop.nstates} states "
                             f"{loop.state_labels} of this loop")
        return x0
    plant = loop.plant
    offsets = {id(s): (o, o + s.nstates) for s, o in zip(loop.syslist, loop.state_offset)}
    if x0.size == loop.nstates and x0.size != plant.nstates:
        if law is not None:
            a, b = offsets[id(loop.controller)]
            law.check_state(x0[a:b])
        if xr0 is not None:
            raise InputError("xr0 (the reference's initial state) is part of the full loop "
                             "state x0 given: give one of them")
        return x0
    if x0.size != plant.nstates:
        raise InputError(
            f"x0 has {x0.size} entries: give the plant's {plant.nstates} states "
            f"{plant.state_labels} (or all {loop.nstates} loop states)")
    X0 = np.zeros(loop.nstates)
    a, b = offsets[id(plant)]
    X0[a:b] = x0
    if law is not None:
        a, b = offsets[id(loop.controller)]
        X0[a:b] = law.initial_state(cparams)
    ref = loop.reference
    if xr0 is not None:
        if ref is None or not ref.nstates:
            raise InputError(f"xr0={xr0!r}: this loop's reference has no state to start")
        a, b = offsets[id(ref)]
        X0[a:b] = _validation.check_vector(xr0, ref.nstates, "xr0")
    return X0


def _route(loop, law, params, quadratures, claims, fast):
    """``(rhs, path, why)``: the fused graph when every part has one, else the routed or
    generic right-hand side, and why not fused."""
    if not fast:
        why = "fast=False"
    elif law is None:
        why = ("the loop was not built by adaptivebook.closed_loop" if not isinstance(loop, Loop)
               else "the controller is not one of adaptivebook's laws")
    else:
        why = graph_parts(loop)[1]
        if not why:
            return (FusedLoop(loop, params, quadratures=quadratures, claim_options=claims),
                    "fused", "")
    if fast and law is not None and list(loop.syslist) == [loop.plant, loop.controller]:
        return _RoutedLoop(loop, params, quadratures=quadratures), "routed", why
    quad = (law.quadrature_fn(loop, merged_params(loop, loop.controller, params), claims)
            if law is not None and quadratures else None)
    return GenericLoop(loop, params, quadratures=quad), "generic", why


def _outputs(loop, rhs_obj, T, XS) -> np.ndarray:
    """The loop's outputs on the samples, checked finite."""
    Y = rhs_obj.outputs_many(T, XS)
    if Y is None:
        Y = np.empty((loop.noutputs, T.size))
        for j, (t, Xj) in enumerate(zip(T, XS.T)):
            try:
                Y[:, j] = rhs_obj.outputs(t, Xj)
            except NussbaumOverflowError as err:
                raise SimulationError(f"at t={t:.9g} s: {err}", t=t, signal="N") from err
    if not np.all(np.isfinite(Y)):
        i, j = np.argwhere(~np.isfinite(Y))[0]
        raise SimulationError(
            f"output {loop.output_labels[i]} is {Y[i, j]} at t={T[j]:.9g} s", t=float(T[j]),
            signal=loop.output_labels[i])
    return Y


def example_loop(label: str):
    """``(loop, x0, tf)``: the small demonstration loop of a registered law.

    Examples
    --------
    >>> from adaptivebook.sim.simulator import example_loop, simulate
    >>> loop, x0, tf = example_loop("Theorem2")
    >>> simulate(loop, tf=0.5, x0=x0).path
    'fused'
    """
    parts = dict(_registry.get(label).example())
    x0, tf = parts.pop("x0"), parts.pop("tf")
    return closed_loop(**parts, name=f"{label}_loop"), x0, tf


class _Instants:
    """Fixed instants as a signal-like object for :func:`merged_breakpoints`."""

    def __init__(self, times):
        self.times = sorted(float(t) for t in times)

    def breakpoints(self, t0, tf):
        return [t for t in self.times if t0 < t < tf]
