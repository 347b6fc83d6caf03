r"""The right-hand-side back ends every loop kind shares, and the segment integrator.

:func:`~adaptivebook.sim.simulator.simulate` plans the segments (restarts at every jump
of :math:`\theta(t)`, :math:`b(t)`, commands and the freezing time) and picks a back end;
this module integrates them:

* ``FusedGraph``: a whole loop as one expression graph with its exact Jacobian
  (the regulation loop of :mod:`adaptivebook.sim.simulator` and the tracking loop of
  :mod:`adaptivebook.laws.tracking` are its two kinds; :mod:`adaptivebook.integration.sundials`
  integrates the same graph in compiled code);
* ``GenericLoop``: any closed loop through python-control's public ``dynamics``;
* :func:`integrate`: scipy's ``solve_ivp`` over the segments, with a budget of
  right-hand-side calls and an implicit fallback, every solver step kept as a
  sample, dense points between them, and the failure said with its time.

Errors raised by the loop's own code (a user's signal or plant) reach the caller
as they were raised, with a note of the time (see :mod:`adaptivebook.core.errors`).

Examples
--------
>>> import adaptivebook as ab
>>> loop = ab.paper.section5_loops()["Theorem2"]
>>> res = ab.simulate(loop, tf=1.0, x0=ab.paper.X0, backend="scipy")
>>> res.path, res.segments[0]["method"], res.backend
('fused', 'LSODA', 'scipy')
"""

from __future__ import annotations

import math
import sys as _sys
import time as _time

import casadi as ca
import numpy as np
from scipy.integrate import solve_ivp

from ..core import engine
from ..core import validation as _validation
from ..core.errors import SimulationError
from ..core.params import run_params
from ..core.results import SimulationResult
from ..model.nussbaum import NussbaumOverflowError
from . import samples as _samples
from . import sundials as _sundials

__all__ = ["FusedGraph", "GenericLoop", "integrate", "check_run", "checked_options",
           "peak_of", "response"]


def check_run(loop, tf, x0, options: dict, *, with_estimate: bool = False):
    """A run's span, initial state and options, checked alike for every loop kind.

    ``options`` holds every option of :func:`~adaptivebook.sim.simulator.simulate`
    (``validation.SOLVER_DEFAULTS`` names them, with their defaults). Returns
    ``(tf, t0, x0, backend)`` checked; raises an ``InputError`` naming the option.
    ``with_estimate=True`` appends the :func:`stiffness_estimate` the work check used
    (the simulator's route reads it: one estimate a run).

    Examples
    --------
    >>> import adaptivebook as ab
    >>> from adaptivebook.integration.backends import check_run
    >>> from adaptivebook.core.validation import SOLVER_DEFAULTS
    >>> check_run(ab.paper.section5_loops()["Theorem2"], 1, [-1, 2.5], dict(SOLVER_DEFAULTS))[0]
    1.0
    """
    o = options
    _validation.check_solver_options(o["method"], o["rtol"], o["atol"], o["n_points"],
                                     o["dense_per_step"], o["max_rhs_per_segment"],
                                     o["fallback"], o["max_step"], progress=o["progress"],
                                     fast=o["fast"], quadratures=o["quadratures"])
    tf, t0 = _validation.check_number(tf, "tf"), _validation.check_number(o["t0"], "t0")
    if not math.isfinite(t0):
        raise _validation.InputError(f"t0={t0} must be finite (the initial time)")
    if not (math.isfinite(tf) and tf > t0):
        raise _validation.InputError(f"tf={tf} must be finite and > t0={t0} (the final time)")
    if tf - t0 <= 1e-12 * max(1.0, abs(t0), abs(tf)):  # the segments' resolution of t
        raise _validation.InputError(
            f"tf={tf:g} is within the resolution of t of t0={t0:g} (tf - t0 must exceed "
            f"1e-12 max(1, |t|) = {1e-12 * max(1.0, abs(t0), abs(tf)):.3g} s: no segment fits)")
    x0 = np.atleast_1d(_validation.check_real_array(x0, "x0")).ravel()
    estimate = _NO_ESTIMATE
    if hasattr(loop, "nstates") and hasattr(loop, "noutputs"):  # else: refused by the caller
        estimate = stiffness_estimate(loop, t0, tf, x0)
        rate, why, segments, instructions = estimate
        _validation.check_work(tf, t0, o["max_step"], o["n_points"], loop.nstates,
                               loop.noutputs, rate=rate, rate_why=why,
                               method=o["method"] or "LSODA",
                               fallback=o["fallback"], segments=segments,
                               max_rhs_per_segment=o["max_rhs_per_segment"],
                               instructions=instructions)
    backend = _sundials.check_backend(o["backend"])
    return (tf, t0, x0, backend, estimate) if with_estimate else (tf, t0, x0, backend)


def checked_options(loop, tf, x0, options: dict, caller: str):
    """``(tf, x0, options)`` for a kind's own entry point (``simulate_tracking``, ...):
    unknown option names refused, the defaults of ``validation.SOLVER_DEFAULTS`` filled in,
    then :func:`check_run`.

    Examples
    --------
    >>> import adaptivebook as ab
    >>> from adaptivebook.integration.backends import checked_options
    >>> loop = ab.paper.section5_loops()["Theorem2"]
    >>> checked_options(loop, 1, [-1, 2.5], {"rtol": 1e-8}, "f")[2]["rtol"]
    1e-08
    """
    unknown = sorted(set(options) - set(_validation.SOLVER_DEFAULTS))
    if unknown:
        raise TypeError(f"{caller}() got unexpected options {unknown}; the options are "
                        f"{sorted(_validation.SOLVER_DEFAULTS)}")
    opts = {**_validation.SOLVER_DEFAULTS, **options}
    tf, t0, x0, backend = check_run(loop, tf, x0, opts)
    opts.update(t0=t0, backend=backend)
    return tf, x0, opts


def response(loop, T, Y, XS, *, title: str, run, params, quadratures, path: str,
             path_why: str, backend: tuple, wall0: float, tolerances: tuple, **extra):
    """The ``control.TimeResponseData`` every simulator returns, with the run's record.

    ``run`` is :func:`integrate`'s ``(segment_of, segments, nfev)``, ``backend`` the
    ``(back end that ran, why)``, ``tolerances`` ``(rtol, atol, method)``; ``extra``
    attributes of one loop kind (``breakpoints``, ``ell`` ...) are attached as given.
    """
    res = SimulationResult(T, Y, XS, np.zeros((0, T.size)), output_labels=loop.output_labels,
                              state_labels=loop.state_labels, input_labels=[],
                              sysname=loop.name, params=params, title=f"{title} of {loop.name}",
                              plot_inputs=False, issiso=False)
    res.segment_of, res.segments, res.nfev = run
    res.quadratures = quadratures
    res.rtol, res.atol, res.method = tolerances
    res.loop = loop
    res.sim_params = dict(params or {})
    res.params = run_params(loop, params)
    res.path, res.path_why = path, path_why
    res.backend, res.backend_reason = backend
    for name, value in extra.items():
        if name not in ("fused", "fast"):  # declared: path == "fused"
            setattr(res, name, value)
    res.wall_time = _time.perf_counter() - wall0
    return res


def peak_of(loop, rhs_obj, n_loop: int, name: str = "u"):
    """The loop output ``name`` at samples ``(T, XS)``, for :func:`integrate`'s ``peak``
    (``None`` when the loop has no such output)."""
    if name not in loop.output_labels:
        return None
    i = loop.output_labels.index(name)

    def value(T, XS):
        XS = XS[:n_loop]
        Y = rhs_obj.outputs_many(T, XS)
        if Y is not None:
            return Y[i]
        return np.array([rhs_obj.outputs(t, x)[i] for t, x in zip(T, XS.T)])
    return value


#: :func:`stiffness_estimate` of a loop whose law gives none: no rate, one segment, no graph
_NO_ESTIMATE = (None, "", 1, 0)


def stiffness_estimate(loop, t0, tf, x0=None):
    """``(rate, why, segments, instructions)``: the loop's fastest rate, as its law estimates it.

    The law says (its ``stiffness(params, x0)``, e.g. the final gain ``kappa`` of a
    backstepping law at the origin and at ``x0``, whichever is larger); ``segments``
    counts the solver restarts of the plant's theta(t) and b(t); ``instructions`` those
    of the law's graphs (the cost of a call). ``(None, "", 1, 0)`` for other loops.
    """
    ctrl = getattr(loop, "controller", None)  # a Loop's (adaptivebook.loop.connect)
    core = (getattr(ctrl, "_adaptivebook", None) or {}).get("core")
    estimate = getattr(core, "stiffness", None)
    if estimate is None:
        return _NO_ESTIMATE
    try:
        with np.errstate(all="ignore"):
            rate, why = estimate(dict(ctrl.params), x0)
    except Exception:  # noqa: BLE001 - an estimate only: the run itself reports the error
        return _NO_ESTIMATE
    if rate is None or math.isnan(rate):
        return _NO_ESTIMATE
    try:
        instructions = sum(int(g.graph.n_instructions()) for g in core.graphs)
    except Exception:  # noqa: BLE001 - the cost model's term only
        instructions = 0
    segments = 1
    plant = getattr(loop, "plant", None)
    sig = getattr(plant, "_adaptivebook", None) or {}
    if isinstance(sig, dict):
        signals = [s for s in (sig.get("theta"), sig.get("b")) if hasattr(s, "breakpoints")]
        try:
            segments = _validation.count_segments(signals, t0, tf)
        except _validation.InputError:
            segments = 1  # refused later, by the run's own segment check
    return rate, why, segments, instructions


class _Budget(Exception):
    pass


class _Raised(Exception):
    """Carries an exception the loop's own code raised in the right-hand side past the solver.

    scipy turns a ``ValueError`` from inside ``solve_ivp`` into its own failure,
    which the simulator would then report as the solver's. The carrier is
    neither, so the original exception reaches the caller as it was raised
    (a user's ``Custom`` signal, plant or block), with a note saying when.
    """

    def __init__(self, err, t):
        super().__init__(err)
        self.err, self.t = err, t


class FusedGraph:
    r"""A whole loop as one graph: its right-hand side and exact Jacobian (LSODA, BDF, Radau).

    Needs ``fn`` (the loop Function, states at inputs ``1..nx``; its outputs are
    :math:`\dot x`, the two quadratures' integrands, possibly more (the MRAC graph's
    :math:`u`) and, last, a checksum), ``nx``, ``nout``, ``system`` (its cache),
    ``_varying(buf, t)`` (writes the time-varying inputs) and ``fail(t, X)`` (raises,
    naming what is not finite).
    """

    _jac = None

    def rhs(self, t, X):
        """The right-hand side at ``(t, X)``: the states' derivatives and the quadratures'
        integrands.
        """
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
        """The exact Jacobian of :meth:`rhs` in the states (its graph built once per loop graph)."""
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


def _fused_jacobian(fn, nx):
    """d(outputs without the checksum)/d(state) of the fused loop graph (dense, row-major)."""
    z = fn.graph.sx_in(0)
    y = fn.graph.call([z])[0]
    J = ca.densify(ca.jacobian(y[:nx + 2], z[1:1 + nx]))
    return engine.Function._from_casadi(ca.Function("loop_jac", [z], [ca.vec(J.T)]))


class GenericLoop:
    """Any closed loop through python-control's public ``dynamics``/``output`` (slower).

    ``quadratures`` is an optional ``q(t, X)`` whose values the solver integrates along
    with the states (a law's dissipation integrands on this route).
    """

    def __init__(self, loop, params, quadratures=None):
        self.loop = loop
        self.params = dict(params or {})
        self.u = np.zeros(0)
        self.quad = quadratures
        self.nx = loop.nstates
        self.nout = loop.nstates + (2 if quadratures is not None else 0)
        self.jac = None

    def start_segment(self, ta, tb):
        """Nothing to prepare: python-control evaluates the signals itself."""
        pass

    def rhs(self, t, X):
        """The right-hand side at ``(t, X)`` from the loop's ``dynamics`` (and the quadratures)."""
        dX = np.asarray(self.loop.dynamics(t, X[:self.nx], self.u, self.params), dtype=float)
        if self.quad is None:
            return dX
        if not np.all(np.isfinite(dX)):  # named by the integrator's own finite check
            return np.concatenate([dX, [np.nan, np.nan]])
        return np.concatenate([dX, self.quad(t, X[:self.nx])])

    def outputs(self, t, X):
        """The loop's outputs at one sample from its ``output``."""
        return np.asarray(self.loop.output(t, X[:self.nx], self.u, self.params), dtype=float)

    def outputs_many(self, T, XS):
        """``None``: this route has no evaluation on many samples at once."""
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
    except _Raised as carried:  # the loop's own code raised it: the caller's error, unchanged
        err = carried.err
        if hasattr(err, "add_note"):  # Python >= 3.11
            err.add_note(f"(raised at t={carried.t:.9g} s inside the loop's right-hand side, "
                         "by the plant, a signal or a block of the loop, not by the solver)")
        raise err from None
    except (ValueError, np.linalg.LinAlgError) as err:  # raised by scipy itself
        why = ("derivatives too large for the solver, e.g. a Nussbaum gain near overflow")
        if "strictly increasing" in str(err):  # two solver steps at the same t
            why = (f"the solver's step fell below the resolution of t (about "
                   f"{np.spacing(max(abs(ta), abs(tb))):.1g} s here): rtol={rtol:g}, "
                   f"atol={atol:g} ask for more than float64 resolves on this loop; loosen "
                   "them, or use the compiled back end (backend='sundials')")
        raise SimulationError(
            f"{method} failed between t={ta:.6g} and t={tb:.6g} s: {err} ({why})",
            t=ta) from err


def integrate(loop, rhs_obj, X0, cuts, *, method=None, rtol=1e-9, atol=1e-14,
              n_points=2001, dense_per_step=None, max_rhs_per_segment=10_000, fallback="Radau",
              progress=False, max_step=np.inf, why=lambda t: "", peak=None):
    """Integrate a loop's right-hand side over the segments between ``cuts``.

    ``rhs_obj`` has ``start_segment(ta, tb)``, ``rhs(t, X)`` and optionally
    ``jac(t, X)``; the solver restarts at every cut, a segment past its budget
    of right-hand-side calls is redone with ``fallback``, and the samples are
    the solver steps, ``dense_per_step`` dense points inside each step and a
    uniform grid (see :func:`simulate`). ``why(t)`` adds the cause to failure
    messages. ``peak(T, XS)``, if given, is a signal (e.g. ``u``) whose largest
    magnitude in each segment is located on the dense output and added as a
    sample. Returns ``(T, XS, segment_of, segments, nfev)``.
    """
    method = method or "LSODA"  # None: the scipy back end's defaults
    dense_per_step = 3 if dense_per_step is None else dense_per_step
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
            cause = why(t)
            if not cause:
                raise
            raise SimulationError(f"{err}{cause}", t=err.t, signal=err.signal) from err
        except NussbaumOverflowError as err:
            raise SimulationError(f"at t={t:.9g} s: {err}{why(t)}", t=t, signal="N") from err
        except (FloatingPointError, OverflowError, ZeroDivisionError) as err:
            raise SimulationError(f"at t={t:.9g} s: {err}{why(t)}", t=t) from err
        except RuntimeError as err:  # interconnect: a NaN signal reads as an algebraic loop
            if isinstance(err, SimulationError) or "algebraic loop" not in str(err):
                raise
            raise SimulationError(f"a signal of the loop is not finite at t={t:.9g} s "
                                  f"(python-control: {err})", t=t) from err
        except (_Budget, KeyboardInterrupt):
            raise
        except Exception as err:  # the loop's own code (a user callable): reported as theirs
            raise _Raised(err, t) from err
        if type(rhs_obj) is GenericLoop and not np.all(np.isfinite(dX)):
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
                    + why(tb), t=ta) from None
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
