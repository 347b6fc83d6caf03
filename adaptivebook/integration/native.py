r"""The native back end: a whole run, or a whole batch of runs, integrated in compiled C.

The fused loop graph (plant, law, references, the dissipation integrands and the
total-variation integrands of :math:`u` and the states, as in
:mod:`~adaptivebook.integration.sundials`) is generated as C by CasADi and
compiled, once per loop design, together with ``dopri5.c``: an explicit
Dormand–Prince 5(4) pair whose steps land exactly on every output time and
restart at every jump of :math:`\theta(t)`, :math:`b(t)` or a command. One call
integrates every segment of a run (:func:`integrate`) or every run of a batch
(:func:`integrate_batch`): no Python and no plugin between steps.

* Needs a C compiler at run time (``$CC``, ``gcc``, ``cc``, ``clang``); without one
  ``backend="auto"`` takes CVODES and says so in ``res.backend_reason``.
  ``$ADAPTIVEBOOK_NATIVE=0`` turns the back end off.
* The library is built from the generated source and the flags, verified (loaded
  and evaluated against the graph) and cached on disk as every compiled function
  is (:func:`adaptivebook.core.engine.build_cached`).
* Explicit steps suit the non-stiff runs; a run that turns stiff (the step-size
  test of Hairer and Wanner: :math:`h|\lambda| > 3.25` on 15 accepted steps), spends
  its step budget or meets a non-finite value raises :class:`Unavailable`, and
  the dispatcher integrates it with CVODES instead, saying why.
* True peaks as on CVODES: total-variation bounds on each sample interval, and
  the intervals that could hide a larger :math:`|u|` or :math:`|x_i|` integrated again
  on a finer grid (``sundials._refine_peaks`` with this back end's pieces).
"""

from __future__ import annotations

import ctypes
import math
import sys
from pathlib import Path

import casadi as ca
import numpy as np

from ..core import engine
from . import sundials as _sundials
from .sundials import PEAK_RTOL, LoopExpressions, Unavailable, _refine_peaks

__all__ = ["DEFAULT_TOLERANCES", "MAX_STEPS", "available", "integrate", "integrate_batch",
           "design"]

#: ``(rtol, atol)`` of the native back end when ``simulate`` is given none (the error of
#: every step, in the largest component, below ``atol + rtol |y|``; the numbers and why
#: they are these: ``sundials.DEFAULT_TOLERANCES``)
DEFAULT_TOLERANCES = _sundials.DEFAULT_TOLERANCES["native"]
#: accepted plus rejected steps per segment before the run is handed to CVODES
MAX_STEPS = 200_000
#: compiler flags (-O2: the integrator's loops; the graph's straight-line code is the same)
FLAGS = ("-O2",)

_WHY = {1: "spent its step budget ({steps} steps) on {where}",
        2: "met a non-finite derivative at t = {t:.6g} s",
        3: "needed a step below the resolution of t at t = {t:.6g} s",
        4: "could not evaluate the generated right-hand side at t = {t:.6g} s",
        5: "turned stiff at t = {t:.6g} s (h|lambda| beyond the explicit method's "
           "stability edge for 15 steps)"}
_D = ctypes.POINTER(ctypes.c_double)
_I = ctypes.POINTER(ctypes.c_int)
_L = ctypes.POINTER(ctypes.c_long)


def available() -> str | None:
    """Why the native back end cannot run here (``None``: it can).

    Examples
    --------
    >>> from adaptivebook.integration.native import available
    >>> available() is None or isinstance(available(), str)
    True
    """
    if not engine.env_flag("ADAPTIVEBOOK_NATIVE", default=True):
        return "$ADAPTIVEBOOK_NATIVE turns the native back end off"
    if engine.compiler() is None:
        return "no C compiler was found ($CC, gcc, cc, clang) for the native back end"
    return None


def _ptr(a, kind=_D):
    return a.ctypes.data_as(kind)


class _Library:
    """The loaded C library of one design, with typed entry points."""

    def __init__(self, cdll):
        self.cdll = cdll
        self.run = cdll.ab_run
        self.run.restype = ctypes.c_int
        self.run.argtypes = [ctypes.c_int, _D, _D, _I, _D, _D, ctypes.c_double,
                             ctypes.c_double, ctypes.c_long, _D, _D, _L, _D]
        self.batch = cdll.ab_batch
        self.batch.restype = None
        self.batch.argtypes = [ctypes.c_int, _I, _L, _D, _L, _D, _L, _I, _L, _D, _D,
                               ctypes.c_double, ctypes.c_double, ctypes.c_long, _D, _D, _L,
                               _D, _I]
        self.probe = cdll.ab_probe
        self.probe.restype = ctypes.c_int
        self.probe.argtypes = [ctypes.c_double, _D, _D, _D, _D]


def _checked(f: ca.Function, ny: int):
    """``check(bytes)`` for :func:`engine.build_cached`: load, evaluate, compare with ``f``."""

    def check(data):
        try:
            lib = engine.private_copy("ab_native", data, lambda path: _Library(ctypes.CDLL(path)))
        except (OSError, AttributeError) as err:
            return None, f"it does not load ({str(err)[:120]})"
        args = [np.asarray(a, float).ravel() for a in engine._probe_inputs(f)]
        want = [np.asarray(v, float).ravel() for v in f.call([ca.DM(a) for a in args])]
        dy, u = np.zeros(ny), np.zeros(1)
        rc = lib.probe(float(args[0][0]), _ptr(args[1]), _ptr(args[2]), _ptr(dy), _ptr(u))
        if rc != 0 or not (np.allclose(dy, want[0], rtol=1e-9, atol=1e-12)
                           and np.allclose(u, want[1], rtol=1e-9, atol=1e-12)):
            return None, "its right-hand side differs from the graph's at a test point"
        return lib, ""

    return check


class Design(LoopExpressions):
    """One loop design compiled for the native integrator (cached on the plant's system)."""

    def __init__(self, fused, ta, tb, quad: bool):
        super().__init__(fused, ta, tb, quad)
        # a step whose |du| has a kink inside (the sign change at a peak) integrates it to
        # no less than 0.868 of its value with the 5th-order weights (the worst kink
        # position of |tau - s| on [0, 1]); 1/0.868 keeps the peak bound an upper bound
        self.tv_safety = 1.16
        q = ca.SX.sym("q", self.nq)
        dy = ca.vertcat(self.ode, self.dq, self.tv) if quad else ca.vertcat(self.ode, self.tv)
        self.ny = int(dy.numel())  # integrated: states, dissipation integrands, then TV rows
        self.ntv = self.ny - self.nxa
        # common subexpressions merged (the same operations: the same numbers, fewer of them)
        outs = ca.cse([dy, self.u]) if hasattr(ca, "cse") else [dy, self.u]
        f = ca.Function("ab_rhs", [self.t, ca.vertcat(self.x, q), self.p], outs)
        gen = ca.CodeGenerator("ab_rhs.c", {"with_header": False})
        gen.add(f)
        driver = (Path(__file__).with_name("dopri5.c")).read_text()
        source = (gen.dump() + f"\n#define AB_NY {self.ny}\n#define AB_NERR {self.nxa}\n"
                  f"#define AB_NP {max(self.np, 1)}\n" + driver)
        self.lib = engine.build_cached("ab_native", source, _checked(f, self.ny), FLAGS)
        if self.lib is None:
            raise Unavailable("the native back end's C library could not be built")

    def call(self, X0, cuts, P, nout, tout, rtol, atol, max_steps):
        """One run through ``ab_run``: ``(Y, U, stats)``; raises :class:`Unavailable`."""
        nseg = len(cuts) - 1
        cuts = np.ascontiguousarray(cuts, float)
        P = np.ascontiguousarray(P, float).reshape(nseg, -1)
        if P.shape[1] == 0:
            P = np.zeros((nseg, 1))
        nout = np.ascontiguousarray(nout, np.intc)
        tout = np.ascontiguousarray(tout, float)
        y0 = np.ascontiguousarray(np.asarray(X0, float)[:self.nxa])
        Y = np.empty((tout.size, self.ny))
        U = np.empty(tout.size)
        stats = np.zeros((nseg, 3), np.int_)
        where = np.zeros(3)
        rc = self.lib.run(nseg, _ptr(cuts), _ptr(P), _ptr(nout, _I), _ptr(tout), _ptr(y0),
                          float(rtol), float(atol), int(max_steps), _ptr(Y), _ptr(U),
                          _ptr(stats, _L), _ptr(where))
        if rc != 0:
            k = int(where[2])
            raise Unavailable(self.why(rc, where, cuts[k], cuts[k + 1], int(stats[k, 1])))
        return Y, U, stats

    @staticmethod
    def why(rc, where, ta, tb, steps) -> str:
        seg = f"[{ta:.6g}, {tb:.6g}] s"
        return "the explicit integrator " + _WHY.get(rc, "failed ({rc})").format(
            t=where[0], where=seg, steps=steps, rc=rc)

    def piece(self, M, opts_key, opts):
        """A refinement's integrator over ``M`` equal sample intervals (as CVODES' pieces)."""
        rtol, atol, max_steps = opts

        def run(xa, p, where):
            a, h = float(p[0]), float(p[1])
            ts = a + h * np.arange(1, M + 1) / M
            ts[-1] = a + h
            Y, _, stats = self.call(xa, [a, a + h], p[2:], [M], ts, rtol, atol, max_steps)
            return (Y[:, :self.nxa].T, Y[:, self.nxa:].T, int(stats[0, 0]), int(stats[0, 1]))

        return run


def design(fused, ta, tb, quad) -> Design:
    """The fused loop's native design, built once per loop structure and cached."""
    key = ("native", id(fused.fn.graph), quad,
           tuple((type(s).__name__, np.size(s.segment_numbers(ta, tb)))
                 for _, s in fused.signal_slots()))
    cache = fused.system._cache
    hit = cache.get(key)
    if hit is None or hit[0] is not fused.fn.graph:
        hit = cache[key] = (fused.fn.graph, Design(fused, ta, tb, quad))
    return hit[1]


def _outputs(cuts, n_points):
    """Sample times of each segment: its start, the uniform grid strictly inside, its end."""
    grid = np.linspace(cuts[0], cuts[-1], n_points)
    dt = (cuts[-1] - cuts[0]) / (n_points - 1)
    per = []
    for ta, tb in zip(cuts[:-1], cuts[1:]):
        inner = grid[(grid > ta + 1e-12 * dt) & (grid < tb - 1e-12 * dt)]
        per.append(np.concatenate([[ta], inner, [tb]]))
    return per


def _assemble(d, cuts, per, Y, U, stats):
    """The run in the CVODES back end's layout: samples, states, TV per sample interval, u."""
    times, states, tvs, us, segs = [], [], [], [], []
    row = 0
    for k, (ta, tb) in enumerate(zip(cuts[:-1], cuts[1:])):
        n = per[k].size
        Yk = Y[row:row + n]
        times.append(per[k])
        states.append(Yk[:, :d.nxa].T)
        tvs.append(np.diff(Yk[:, d.nxa:].T, axis=1))  # the TV rows start at 0 on a segment
        us.append(U[row:row + n])
        row += n
        segs.append({"t0": ta, "t1": tb, "method": "DOPRI5 (C)", "nfev": int(stats[k, 0]),
                     "steps": int(stats[k, 1]), "rejected": int(stats[k, 2]),
                     "compiled": True})
    return times, states, tvs, us, segs


def _finish(d, run, pars, opts, peak_rtol):
    """Peaks refined, then ``(T, XS, segment_of, segments, nfev)``."""
    times, states, tvs, us, segs = run
    extra, n_ref = _refine_peaks(d, times, states, tvs, pars, None, opts, peak_rtol, us)
    for k, n in n_ref.items():
        segs[k]["nfev"] += n
    T = np.concatenate(times)
    XS = np.concatenate(states, axis=1)
    SO = np.concatenate([np.full(ts.size, k) for k, ts in enumerate(times)])
    if extra:
        te = np.concatenate([e[0] for e in extra])
        xe = np.concatenate([e[1] for e in extra], axis=1)
        ke = np.concatenate([np.full(e[0].size, e[2]) for e in extra])
        order = np.lexsort((np.concatenate([T, te]), np.concatenate([SO, ke])))
        T, XS, SO = (np.concatenate([T, te])[order], np.concatenate([XS, xe], axis=1)[:, order],
                     np.concatenate([SO, ke])[order])
    return T, XS, SO, segs, sum(s["nfev"] for s in segs)


def integrate(fused, X0, cuts, *, rtol=DEFAULT_TOLERANCES[0], atol=DEFAULT_TOLERANCES[1],
              n_points=2001, max_step=math.inf, max_steps=MAX_STEPS, peak_rtol=PEAK_RTOL,
              progress=False):
    """Integrate a fused loop over the segments between ``cuts`` in one compiled call.

    The contract of :func:`adaptivebook.integration.sundials.integrate`:
    ``(T, XS, segment_of, segments, nfev)``, the dissipation integrals as the
    last two rows of ``XS`` when the loop has them.

    Raises
    ------
    Unavailable
        No compiler, a stiff run, a spent step budget or a non-finite value (the
        dispatcher then runs CVODES and says why).

    Examples
    --------
    >>> import adaptivebook as ab
    >>> loop = ab.paper.section5_loops(which=("Theorem2",))["Theorem2"]
    >>> res = ab.simulate(loop, tf=2.0, x0=ab.paper.X0, backend="native")
    >>> res.backend, bool(ab.analysis.state_norm(res)[-1] < 1e-2)
    ('native', True)
    """
    why = available()
    if why:
        raise Unavailable(why)
    if math.isfinite(max_step):
        raise Unavailable(f"max_step={max_step:g} is not offered by the native back end")
    cuts = [float(c) for c in cuts]
    quad = fused.nout > fused.nx
    d = design(fused, cuts[0], cuts[1], quad)
    per = _outputs(cuts, n_points)
    pars = [d.numbers(fused, ta, tb) for ta, tb in zip(cuts[:-1], cuts[1:])]
    Y, U, stats = d.call(X0, cuts, np.vstack(pars), [p.size for p in per],
                         np.concatenate(per), rtol, atol, max_steps)
    if progress:  # one compiled call: said once it is done
        print(f"  native: {len(cuts) - 1} segments to t = {cuts[-1]:.6g} s, rhs calls = "
              f"{int(stats[:, 0].sum())}", file=sys.stderr, flush=True)
    return _finish(d, _assemble(d, cuts, per, Y, U, stats), pars, (rtol, atol, max_steps),
                   peak_rtol)


def integrate_batch(runs, *, rtol=DEFAULT_TOLERANCES[0], atol=DEFAULT_TOLERANCES[1],
                    n_points=2001, max_steps=MAX_STEPS, peak_rtol=PEAK_RTOL):
    """Integrate many runs of one loop design in one compiled call.

    ``runs`` is a list of ``(fused, X0, cuts)``, every ``fused`` of the same
    design (the same loop structure; params, signals, initial states and jump
    times differ). Returns one entry per run: the tuple of :func:`integrate`, or
    the :class:`Unavailable` that run raised (the others are unaffected).

    Examples
    --------
    >>> import adaptivebook as ab
    >>> from adaptivebook.integration import native
    >>> from adaptivebook.sim.fused import FusedLoop
    >>> loop = ab.paper.section5_loops(which=("Theorem1",))["Theorem1"]
    >>> f = FusedLoop(loop, {})
    >>> out = native.integrate_batch([(f, [0.2 * k, 0.0, 0.0, 0.0], [0.0, 1.0])
    ...                               for k in (1, 2)])
    >>> [o[1].shape[0] for o in out]
    [6, 6]
    """
    why = available()
    if why:
        raise Unavailable(why)
    if not runs:
        return []
    f0 = runs[0][0]
    cuts0 = [float(c) for c in runs[0][2]]
    d = design(f0, cuts0[0], cuts0[1], f0.nout > f0.nx)
    per_all, pars_all, cut_all, y0s = [], [], [], []
    for fused, X0, cuts in runs:
        cuts = [float(c) for c in cuts]
        if design(fused, cuts[0], cuts[1], fused.nout > fused.nx) is not d:
            raise ValueError("integrate_batch: every run must be of the same loop design")
        per_all.append(_outputs(cuts, n_points))
        pars_all.append([d.numbers(fused, ta, tb) for ta, tb in zip(cuts[:-1], cuts[1:])])
        cut_all.append(np.asarray(cuts))
        y0s.append(np.asarray(X0, float)[:d.nxa])
    nseg = np.array([c.size - 1 for c in cut_all], np.intc)
    off_cut = np.concatenate([[0], np.cumsum([c.size for c in cut_all])[:-1]]).astype(np.int_)
    off_seg = np.concatenate([[0], np.cumsum(nseg)[:-1]]).astype(np.int_)
    npar = max(d.np, 1)
    off_p = (off_seg * npar).astype(np.int_)
    nout = np.array([p.size for per in per_all for p in per], np.intc)
    n_run_out = [sum(p.size for p in per) for per in per_all]
    off_out = np.concatenate([[0], np.cumsum(n_run_out)[:-1]]).astype(np.int_)
    cuts_flat = np.concatenate(cut_all)
    P = np.vstack([np.vstack(ps) if d.np else np.zeros((len(ps), 1)) for ps in pars_all])
    P = np.ascontiguousarray(P, float)
    tout = np.concatenate([np.concatenate(per) for per in per_all])
    Y0 = np.ascontiguousarray(np.vstack(y0s))
    Y = np.empty((tout.size, d.ny))
    U = np.empty(tout.size)
    stats = np.zeros((int(nseg.sum()), 3), np.int_)
    where = np.zeros((len(runs), 3))
    codes = np.zeros(len(runs), np.intc)
    d.lib.batch(len(runs), _ptr(nseg, _I), _ptr(off_cut, _L), _ptr(cuts_flat),
                _ptr(off_p, _L), _ptr(P), _ptr(off_seg, _L), _ptr(nout, _I), _ptr(off_out, _L),
                _ptr(tout), _ptr(Y0), float(rtol), float(atol), int(max_steps), _ptr(Y),
                _ptr(U), _ptr(stats, _L), _ptr(where), _ptr(codes, _I))
    out = []
    for r, (fused, X0, cuts) in enumerate(runs):
        cuts = [float(c) for c in cuts]
        st = stats[off_seg[r]:off_seg[r] + nseg[r]]
        if codes[r] != 0:
            k = int(where[r, 2])
            out.append(Unavailable(d.why(int(codes[r]), where[r], cuts[k], cuts[k + 1],
                                         int(st[k, 1]))))
            continue
        rows = slice(off_out[r], off_out[r] + n_run_out[r])
        try:
            out.append(_finish(d, _assemble(d, cuts, per_all[r], Y[rows], U[rows], st),
                               pars_all[r], (rtol, atol, max_steps), peak_rtol))
        except Unavailable as err:
            out.append(err)
    return out
