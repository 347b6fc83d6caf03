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

import control as ct
import numpy as np
from scipy.integrate import solve_ivp

from .controllers import controller_info, dissipation_rates, initial_state
from .nussbaum import NussbaumOverflowError
from .signals import merged_breakpoints
from .systems import plant_signals

__all__ = ["closed_loop", "simulate", "SimulationError", "loop_parts"]


class SimulationError(RuntimeError):
    """The simulation failed; the message says when and in which signal."""

    def __init__(self, message, t=None, signal=None):
        super().__init__(message)
        self.t, self.signal = t, signal


class _Budget(Exception):
    pass


def closed_loop(plant, controller, name: str = "loop", check_assumptions: bool = True):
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
    missing = [s for s in controller.input_labels if s not in plant.output_labels]
    if missing:
        raise ValueError(
            f"controller inputs {missing} are not outputs of plant '{plant.name}' "
            f"(its outputs are {plant.output_labels})"
        )
    if plant.input_labels != ["u"] or "u" not in controller.output_labels:
        raise ValueError(
            "the plant must have the single input 'u' and the controller an output 'u'")
    info = controller_info(controller)
    sig = plant_signals(plant)
    if check_assumptions and info and sig:
        _check_against_plant(info, sig, controller)
    conns = [[f"{controller.name}.{s}", f"{plant.name}.{s}"] for s in controller.input_labels]
    conns.append([f"{plant.name}.u", f"{controller.name}.u"])
    outlist = [f"{plant.name}.{s}" for s in plant.output_labels] + [
        f"{controller.name}.{s}" for s in controller.output_labels]
    outputs = list(plant.output_labels) + [
        s if s not in plant.output_labels else f"{controller.name}_{s}"
        for s in controller.output_labels]
    loop = ct.interconnect([plant, controller], connections=conns, outlist=outlist,
                           outputs=outputs, inplist=[], inputs=[], name=name)
    loop._adaptivebook = {"role": "loop", "plant": plant, "controller": controller}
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
    delta = None
    if kind in ("theorem1", "theorem2"):
        delta = info["core"].delta
    elif info.get("prefix", "") + "delta" in controller.params:
        delta = controller.params[info["prefix"] + "delta"]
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


class _FastLoop:
    """Right-hand side of a plant/controller loop without the generic routing.

    ``control.interconnect`` resolves the signal routing by matrix products and
    a fixed-point loop at every call (about 4.5x slower than hand-written
    code). For the two-system loops of :func:`closed_loop` the routing is
    known: plant outputs -> controller inputs -> ``u``. The subsystems' own
    update and output functions are called, with the parameters the
    interconnection merged for them.
    """

    def __init__(self, loop, quadratures: bool = True):
        self.plant, self.ctrl = loop_parts(loop)
        self.np_ = self.plant.nstates
        self.nx = self.plant.nstates + self.ctrl.nstates
        b = plant_signals(self.plant).get("b")
        # two extra states integrate the dissipation inequality's right-hand side
        # with the solver's own error control: Q1 = int sum k_i s_i^2, Q2 = int (bN+1) xi'
        self.quad = bool(quadratures and controller_info(self.ctrl) and b is not None)
        self.b = b
        # adaptivebook's own subsystems offer one-pass versions of their update
        # functions (same equations, no python-control wrapper per call)
        self.core = controller_info(self.ctrl).get("core")
        self.plant_fast = plant_signals(self.plant).get("fast_rhs")
        self.idx = np.array([self.plant.output_labels.index(s) for s in self.ctrl.input_labels])
        self.identity = list(self.idx) == list(range(self.plant.noutputs))
        self.iu = self.ctrl.output_labels.index("u")
        self.zero_u = np.zeros(1)
        self.plant_has_out = self.plant.outfcn is not None

    def plant_out(self, t, xp):
        return self.plant._out(t, xp, self.zero_u) if self.plant_has_out else xp

    def rhs(self, t, X):
        """The loop's derivative as a list (scipy makes it an array).

        Everything is on Python floats: numpy scalars would make each of the
        generated code's operations slower.
        """
        Xl = X.tolist()
        xp, xc = Xl[: self.np_], Xl[self.np_ : self.nx]
        yp = self.plant_out(t, X[: self.np_]).tolist() if self.plant_has_out else xp
        yc_in = yp if self.identity else [yp[i] for i in self.idx]
        if self.core is not None:
            u, dxc, ks2, xi_dot, N = self.core.step(t, xc, yc_in, self.ctrl._current_params)
        else:
            xc_a, yc_a = X[self.np_ : self.nx], np.asarray(yc_in)
            yc = self.ctrl._out(t, xc_a, yc_a)
            u = float(yc[self.iu])
            dxc = self.ctrl._rhs(t, xc_a, yc_a).tolist()
            if self.quad:
                ks2, xi_dot, N = dissipation_rates(self.ctrl, yc, self.ctrl._current_params)
        dxp = self.plant_fast(t, xp, u) if self.plant_fast else self.plant._rhs(
            t, X[: self.np_], [u]).tolist()
        if not self.quad:
            return dxp + dxc
        return dxp + dxc + [ks2, (self.b.value(t) * N + 1.0) * xi_dot]

    def outputs_many(self, T, XS):
        """Loop outputs at many samples in one vectorized pass (adaptivebook subsystems)."""
        if self.core is None or self.plant_has_out:
            return None
        xp, xc = XS[: self.np_], XS[self.np_ : self.nx]
        return np.vstack([xp, self.core.outputs_many(T, xc, xp[self.idx],
                                                     self.ctrl._current_params)])

    def outputs(self, t, X):
        xp, xc = X[: self.np_], X[self.np_ : self.nx]
        yp = self.plant_out(t, xp)
        return np.concatenate([yp, self.ctrl._out(t, xc, yp[self.idx])])


def _state_name(loop, i):
    try:
        return loop.state_labels[i]
    except (IndexError, AttributeError):  # pragma: no cover
        return f"state {i}"


def _solve(rhs, ta, tb, X, method, rtol, atol, max_step):
    """One segment; scipy's own errors become a SimulationError with the interval."""
    try:
        return solve_ivp(rhs, (ta, tb), X, method=method, rtol=rtol, atol=atol,
                         dense_output=True, max_step=max_step)
    except (ValueError, np.linalg.LinAlgError) as err:  # raised by scipy itself
        raise SimulationError(
            f"{method} failed between t={ta:.6g} and t={tb:.6g} s: {err} (derivatives too "
            "large for the solver, e.g. a Nussbaum gain near overflow)", t=ta) from err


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
    tf = float(tf)
    if not np.isfinite(tf) or tf <= t0:
        raise ValueError(f"tf={tf} must be finite and > t0={t0}")
    wall0 = _time.perf_counter()
    info = getattr(loop, "_adaptivebook", None)
    x0 = np.atleast_1d(np.asarray(x0, dtype=float)).ravel()
    if not np.all(np.isfinite(x0)):
        raise ValueError(f"x0 must be finite, got {x0.tolist()}")
    loop._update_params(params or {})
    if info:
        plant, ctrl = info["plant"], info["controller"]
        if x0.size == plant.nstates:
            merged = dict(ctrl.params)
            merged.update(loop.params)
            if params:
                merged.update(params)
            X0 = np.concatenate([x0, initial_state(ctrl, merged)])
        elif x0.size == loop.nstates:
            X0 = x0
        else:
            raise ValueError(
                f"x0 has {x0.size} entries: give the plant's {plant.nstates} states "
                f"{plant.state_labels} (or all {loop.nstates} loop states)")
        signals = [s for s in plant_signals(plant).values() if hasattr(s, "breakpoints")]
        fastloop = _FastLoop(loop, quadratures=quadratures) if fast else None
        core = controller_info(ctrl).get("core")
        if core is not None:  # bad params fail here, naming the parameter, not mid-run
            core.parse(ctrl._current_params)
    else:
        if x0.size != loop.nstates:
            raise ValueError(f"x0 must have {loop.nstates} entries, got {x0.size}")
        X0, signals, fastloop = x0, [], None
    if loop.ninputs:
        raise ValueError("simulate needs a closed loop without external inputs")
    zero_u = np.zeros(0)
    n_loop = X0.size
    if fastloop is not None and fastloop.quad:
        X0 = np.concatenate([X0, [0.0, 0.0]])
    if fastloop is not None:
        base_rhs, out_fn = fastloop.rhs, fastloop.outputs
    else:
        def base_rhs(t, X):
            return loop._rhs(t, X, zero_u)

        def out_fn(t, X):
            return loop._out(t, X, zero_u)

    counter = {"n": 0, "total": 0, "limit": max_rhs_per_segment}
    calls = [0]  # right-hand-side calls in the current segment (a cell: cheap to update)

    def rhs(t, X):
        calls[0] += 1
        if calls[0] > counter["limit"]:
            raise _Budget
        try:
            dX = base_rhs(t, X)
            # one cheap test: nan and inf propagate through the sum
            ok = math.isfinite(sum(dX)) if type(dX) is list else bool(np.isfinite(dX).all())
        except NussbaumOverflowError as err:
            raise SimulationError(f"at t={t:.9g} s: {err}", t=t, signal="N") from err
        except (FloatingPointError, OverflowError, ZeroDivisionError, ValueError) as err:
            raise SimulationError(f"at t={t:.9g} s: {err}", t=t) from err
        if not ok and not np.all(np.isfinite(dX)):
            dX = np.asarray(dX, dtype=float)
            bad = int(np.flatnonzero(~np.isfinite(dX))[0])
            name = _state_name(loop, bad)
            raise SimulationError(
                f"the derivative of {name} is {dX[bad]} at t={t:.9g} s", t=t, signal=name)
        return dX

    cuts = [t0] + merged_breakpoints(signals, t0, tf) + [tf]
    t_grid = np.linspace(t0, tf, n_points)
    times, states, segs, seg_of = [], [], [], []
    X = X0.copy()
    for k, (ta, tb) in enumerate(zip(cuts[:-1], cuts[1:])):
        used = method
        calls[0] = 0
        try:
            sol = _solve(rhs, ta, tb, X, method, rtol, atol, max_step)
        except _Budget:
            used = fallback
            counter["total"] += calls[0]
            calls[0] = 0
            counter["limit"] = 50 * max_rhs_per_segment
            try:
                sol = _solve(rhs, ta, tb, X, fallback, rtol, atol, max_step)
            except _Budget:
                raise SimulationError(
                    f"segment [{ta:.6g}, {tb:.6g}] s needed more than "
                    f"{counter['limit']} right-hand-side calls with {method} and {fallback}",
                    t=ta) from None
            finally:
                counter["limit"] = max_rhs_per_segment
        counter["total"] += calls[0]
        if not sol.success:
            raise SimulationError(
                f"{used} failed on [{ta:.6g}, {tb:.6g}] s at t={sol.t[-1]:.9g}: {sol.message}",
                t=float(sol.t[-1]))
        steps = sol.t
        frac = np.arange(1, dense_per_step + 1) / (dense_per_step + 1)
        inner = (steps[:-1, None] + np.diff(steps)[:, None] * frac[None, :]).ravel()
        ts = np.unique(np.concatenate([steps, inner, t_grid[(t_grid > ta) & (t_grid < tb)]]))
        # no two samples closer than 1e-9 of the segment (dense points next to a step)
        gap = 1e-9 * (tb - ta)
        keep = np.concatenate([[True], np.diff(ts) > gap])
        keep[-1] = True
        keep[-2] = keep[-2] and (ts[-1] - ts[-2] > gap) if ts.size > 1 else keep[-2]
        ts = ts[keep]
        # every segment keeps both of its ends: a jump instant appears twice, once
        # closing the segment before it and once opening the one after it.
        # Solver steps come from sol.y, the points between them from dense output.
        at_step = np.isin(ts, steps)
        Xs = np.empty((X.size, ts.size))
        Xs[:, at_step] = sol.y[:, np.searchsorted(steps, ts[at_step])]
        if (~at_step).any():
            Xs[:, ~at_step] = sol.sol(ts[~at_step])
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
    T = np.concatenate(times)
    XS = np.concatenate(states, axis=1)
    quad = XS[n_loop:]
    XS = XS[:n_loop]
    Y = None
    if fastloop is not None:
        try:
            Y = fastloop.outputs_many(T, XS)
        except NussbaumOverflowError:
            Y = None  # redo sample by sample to report the time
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
    res.nfev = counter["total"]
    res.segment_of = np.concatenate(seg_of)
    res.quadratures = ({"int_k_s2": quad[0], "int_bN1_xi_dot": quad[1]} if quad.shape[0]
                       else None)
    res.segments = segs
    res.wall_time = _time.perf_counter() - wall0
    res.rtol, res.atol, res.method = rtol, atol, method
    res.loop = loop
    res.sim_params = dict(params or {})
    return res
