r"""The compiled back end of the simulator: a fused loop graph integrated by CVODES.

:func:`~adaptivebook.sim.simulator.simulate` has two back ends: scipy
(``backend="scipy"``: LSODA calls Python at every right-hand side) and this one.
With ``backend="auto"``, the default, whenever :func:`plan` allows it, or with
``backend="sundials"``, the loop's one expression graph (plant, law, blocks,
references and the dissipation quadratures, ``backends.FusedGraph``) is
integrated by SUNDIALS' CVODES through ``casadi.integrator``, in compiled code,
at its own default tolerances (:data:`DEFAULT_TOLERANCES`):

* BDF with the graph's exact Jacobian (CasADi differentiates the graph),
  restarted at every jump of :math:`\theta(t)`, :math:`b(t)`, commands and the freezing
  time :math:`T`; a segment :math:`[a, a + h]` is integrated in scaled time
  :math:`t = a + h \tau`, :math:`\tau \in [0, 1]`, in up to
  three pieces (its start to the first sample of the uniform grid, the grid, the
  last sample to its end; an end on the grid joins the grid's piece), each by an
  integrator that depends only on the number ``M`` of equal sample intervals of the
  piece;
* every signal of the loop enters as its expression of ``t`` on the segment
  (``Signal.segment_sx`` with the numbers ``Signal.segment_numbers``), so no
  Python runs during integration; a signal without one (a user's Python
  callable, :class:`~adaptivebook.model.signals.Custom`) keeps the scipy back end;
* a large loop graph (at least :data:`COMPILE_MIN` instructions, e.g. the n = 4
  designs) is integrated as compiled C when a C compiler exists, with the same
  results (``$ADAPTIVEBOOK_COMPILE``: 1 always, 0 never; ``res.segments[k]["compiled"]``);
* integrators are built once per loop design and ``M`` and cached on the
  plant's system (the piece's start and length, params, signal levels and the
  initial state are inputs), so a study reuses them run after run, whatever its
  jump times; caches are not pickled, a worker process builds its own;
* the dissipation integrands ride as two more states, error-controlled as in the
  scipy back end (as CVODES quadratures without error control they drifted by
  5e-5 relative on a tracking run);
* **true peaks**: quadratures of :math:`|\dot u|` and :math:`|\dot x_i|` give the total
  variation of :math:`u` and of every state between consecutive samples, hence
  on each sample interval :math:`[t_j, t_{j+1}]` the bound
  :math:`\max |s| \le (|s(t_j)| + |s(t_{j+1})| + \mathrm{TV}_j(s)) / 2`
  (:math:`s` any of these signals, :math:`\mathrm{TV}_j(s)` its total variation on
  the interval); every interval whose bound exceeds the sampled maximum is
  re-integrated on a finer grid (the piece integrator with ``M = 32``),
  until no interval can hide a value above ``(1 + peak_rtol)`` times the
  maximum found. The refined samples join ``res.time``.

Anything the back end cannot do (a Python signal, a CVODES failure) makes the
simulator fall back to scipy and say why (``res.backend``,
``res.backend_reason``); a failing run then fails in scipy, with the time and
the signal.
"""

from __future__ import annotations

import math
import os
import sys as _sys
from collections import OrderedDict

import casadi as ca
import numpy as np

from ..core import engine
from . import native
from .compiled import (
    PEAK_RTOL,
    LoopExpressions,
    Unavailable,
    refine_peaks,
    segment_samples,
    signal_name,
    with_refined,
)

__all__ = ["BACKENDS", "DEFAULT_TOLERANCES", "check_backend", "plan", "tolerances",
           "unsupported", "integrate", "dispatch", "Unavailable", "PEAK_RTOL"]

#: the back ends of :func:`~adaptivebook.sim.simulator.simulate`
BACKENDS = ("scipy", "sundials", "native", "auto")
DEFAULT_TOLERANCES = {"scipy": (1e-9, 1e-14), "sundials": (1e-11, 1e-18),
                      "native": native.DEFAULT_TOLERANCES}
"""``(rtol, atol)`` of each back end when ``simulate`` is given none. CVODES controls an RMS norm of
the error and LSODA its largest component, so equal numbers are not equal accuracy: measured on 13
loops (benchmarks/RESULTS.md), CVODES at 1e-11/1e-18 matches or beats LSODA at 1e-9/1e-14 on the
final states of 12 and the dissipation margin of 12 (at 1e-10 the identity of an exact tracking run
was 13x worse); atol 1e-18 because CVODES' error in the 1e-12 tail of Section V is set by atol
(x(10): 3-9e-4 relative at 1e-16, 4e-6 at 1e-18). The native back end's error control is per
step, in the largest component: at 1e-10/1e-18 it was at least as accurate as CVODES' defaults on
every loop of benchmarks/bench_backends.py (benchmarks/RESULTS.md (j)).
"""
#: segment integrators kept per loop design
_KEEP = 2048
#: DAE graphs of at least this many instructions run as compiled C when a compiler exists
#: (measured: the n = 4 design, 1,784 instructions, 2.1x faster; Section V, 184, and the
#: n = 3 design, 318, no faster; gcc 0.1-0.4 s once, cached on disk)
COMPILE_MIN = 1000


def check_backend(backend) -> str:
    """``backend`` checked: one of :data:`BACKENDS`.

    Examples
    --------
    >>> from adaptivebook.integration.sundials import check_backend
    >>> check_backend("sundials")
    'sundials'
    >>> check_backend("cvodes")
    Traceback (most recent call last):
    ...
    ValueError: backend='cvodes' must be one of 'scipy', 'sundials', 'native', 'auto'
    """
    if not isinstance(backend, str) or backend not in BACKENDS:
        raise ValueError(f"backend={backend!r} must be one of "
                         + ", ".join(repr(b) for b in BACKENDS))
    return backend


def unsupported(fused) -> str | None:
    """Why a fused loop cannot run compiled (``None``: it can).

    ``fused`` is a ``backends.FusedGraph`` (regulation or tracking loop).
    """
    if not hasattr(fused, "signal_slots"):
        return "the loop is not one fused graph"
    for _, sig in fused.signal_slots():
        seg = getattr(sig, "segment_numbers", None)
        own = getattr(sig, "segment_why", None)  # a Custom signal says why it has none
        if own is not None and own():
            return own()
        if seg is None or seg(0.0, 1.0) is None:
            return (f"{signal_name(sig)}(t) ({type(sig).__name__}) is a Python function without an "
                    "expression of t; give an adaptivebook signal (Constant, Switching, "
                    "wingrock_b, SineNoise, SquareWave) to integrate in compiled code")
    return None


class _Design(LoopExpressions):
    """The CasADi pieces of one loop design: the DAE in scaled time, its integrators (cached)."""

    def __init__(self, fused, ta, tb, quad: bool):
        super().__init__(fused, ta, tb, quad)
        qx = ca.SX.sym("q", self.nq)
        xa = ca.vertcat(self.x, qx)
        odea = ca.vertcat(self.ode, self.dq) if quad else self.ode
        # scaled time: t = a + h tau on tau in [0, 1], so that one integrator with the output
        # grid tau = 1/M, ..., 1 serves every piece [a, a + h] of M equal sample intervals
        tau, a, h = ca.SX.sym("tau"), ca.SX.sym("a"), ca.SX.sym("h")
        sub = ca.substitute([odea, self.tv], [self.t], [a + h * tau])
        self.dae = {"t": tau, "x": xa, "p": ca.vertcat(a, h, self.p), "ode": h * sub[0],
                    "quad": h * sub[1]}
        self.dae_fn = _compiled_dae(self.dae)
        self.segments: OrderedDict = OrderedDict()

    def pieces(self, M, opts_key, opts):
        """``[(xa, a, h, p, where)] -> [(xf, qf, nfev, steps)]``: :meth:`piece` on each."""
        F = self.piece(M, opts_key, opts)
        return lambda items: [F(xa, np.concatenate([[a, h], p]), where)
                              for xa, a, h, p, where in items]

    def piece(self, M, opts_key, opts):
        """The integrator over ``M`` equal sample intervals (built once, then reused)."""
        key = (M, opts_key)
        F = self.segments.get(key)
        if F is None:
            grid = np.arange(1, M + 1) / M
            dae = self.dae if self.dae_fn is None else self.dae_fn
            F = _Caller(ca.integrator("piece", "cvodes", dae, 0.0, grid, opts), self.nxa,
                        1 + self.nx, M, self.np + 2)
            self.segments[key] = F
            if len(self.segments) > _KEEP:
                self.segments.popitem(last=False)
        else:
            self.segments.move_to_end(key)
        return F


def _compiled_dae(dae: dict):
    """The DAE as compiled C with its Jacobian in x (``None``: integrate the graph itself).

    Compiled when ``$ADAPTIVEBOOK_COMPILE`` says so (1: always, 0: never) or, unset,
    when the graph has at least :data:`COMPILE_MIN` instructions and a C compiler
    exists. The Jacobian carries only its ``d ode / d x`` block, the one CVODES
    uses (the full Jacobian of the n = 4 design has 35,652 instructions and took
    gcc 7.7 s; this one 3,296 and 0.4 s). The compiled code evaluates the same
    operations: the results are identical (tested).
    """
    z, u = ca.SX.sym("z", 0), ca.SX.sym("u", 0)
    none = ca.SX(0, 1)
    name = "adaptivebook_dae"
    f = ca.Function(name, [dae["t"], dae["x"], z, dae["p"], u],
                    [dae["ode"], none, dae["quad"], none], ca.dyn_in(), ca.dyn_out())
    flag = os.environ.get("ADAPTIVEBOOK_COMPILE", "").strip()
    want = engine.env_flag("ADAPTIVEBOOK_COMPILE") if flag else (
        f.n_instructions() >= COMPILE_MIN and engine.compiler() is not None)
    if not want:
        return None
    ins = [f.sx_in(i) for i in range(f.n_in())]
    outs = f.call(ins)
    blocks = [ca.jacobian(outs[0], ins[1]) if (o, i) == ("ode", "x")
              else ca.SX(f.nnz_out(k), f.nnz_in(j))
              for k, o in enumerate(ca.dyn_out()) for j, i in enumerate(ca.dyn_in())]
    res = [ca.SX.sym(f"out_{o}", f.sparsity_out(k)) for k, o in enumerate(ca.dyn_out())]
    jac = ca.Function(f"jac_{name}", ins + res, blocks,
                      list(ca.dyn_in()) + [f"out_{o}" for o in ca.dyn_out()],
                      [f"jac_{o}_{i}" for o in ca.dyn_out() for i in ca.dyn_in()])
    return engine.compile_library(f, jac)


def _design(fused, ta, tb, quad):
    key = ("sundials", id(fused.fn.graph), quad, os.environ.get("ADAPTIVEBOOK_COMPILE", ""),
           tuple((s.segment_key() if hasattr(s, "segment_key") else type(s).__name__,
                  np.size(s.segment_numbers(ta, tb)))
                 for _, s in fused.signal_slots()))
    cache = fused.system._cache
    hit = cache.get(key)
    if hit is None or hit[0] is not fused.fn.graph:
        hit = cache[key] = (fused.fn.graph, _Design(fused, ta, tb, quad))
    return hit[1]


def _options(rtol, atol, max_step, max_steps):
    opts = {"reltol": float(rtol), "abstol": float(atol), "max_num_steps": int(max_steps),
            "disable_internal_warnings": True, "linear_multistep_method": "bdf",
            "quad_err_con": False, "show_eval_warnings": False}
    if math.isfinite(max_step):  # the integrators run in scaled time, shared by all lengths
        raise Unavailable(f"max_step={max_step:g} is not offered by the compiled back end")
    return tuple(sorted(opts.items())), opts


class _Caller:
    """One integrator called through CasADi buffers (no conversions per call)."""

    def __init__(self, F, nx, nq, nt, n_p):
        self.F = F
        self.x0, self.p = np.zeros(nx), np.zeros(n_p)
        self._xf, self._qf = np.zeros(nx * nt), np.zeros(nq * nt)
        self.buf, self.trig = F.buffer()
        self.buf.set_arg(F.index_in("x0"), memoryview(self.x0))
        self.buf.set_arg(F.index_in("p"), memoryview(self.p))
        self.buf.set_res(F.index_out("xf"), memoryview(self._xf))
        self.buf.set_res(F.index_out("qf"), memoryview(self._qf))
        self.shape_x, self.shape_q = (nt, nx), (nt, nq)

    def __call__(self, x0, p, where):
        """``(xf, qf, nfev, nsteps)`` from ``x0`` with numbers ``p``."""
        self.x0[:] = x0
        self.p[:] = p
        try:
            self.trig()
        except RuntimeError as err:
            text = str(err).strip()
            msg = text.splitlines()[-1] if text else repr(err)
            raise Unavailable(f"CVODES failed on {where}: {msg}") from None
        xf = self._xf.reshape(self.shape_x).T.copy()
        qf = self._qf.reshape(self.shape_q).T.copy()
        if not (np.all(np.isfinite(xf)) and np.all(np.isfinite(qf))):
            raise Unavailable(f"CVODES returned a non-finite state on {where}")
        st = self.buf.stats()
        return xf, qf, int(st.get("nfevals", 0)), int(st.get("nsteps", 0))


def _pieces(ta, tb, inner, dt):
    """A segment's pieces of equal sample intervals: ``[(a, b, M, sample times)]``.

    The samples are ``ta``, the grid points ``inner`` strictly inside and ``tb``: the
    grid is one piece, and so is each end's interval to it, unless that end lies one
    sample interval from the grid (on the grid itself), where it joins the grid's piece
    (one CVODES call, and one restart, fewer). A segment between two grid points is
    one piece.

    Examples
    --------
    >>> import numpy as np
    >>> from adaptivebook.integration.sundials import _pieces
    >>> [(a, b, M) for a, b, M, _ in _pieces(0.0, 1.0, np.array([0.25, 0.5, 0.75]), 0.25)]
    [(0.0, 1.0, 4)]
    >>> [(a, b, M) for a, b, M, _ in _pieces(0.1, 1.0, np.array([0.25, 0.5, 0.75]), 0.25)]
    [(0.1, 0.25, 1), (0.25, 1.0, 3)]
    """
    S = np.concatenate([[ta], inner, [tb]])
    if inner.size == 0:
        return [(float(ta), float(tb), 1, S[1:])]

    def spaced(u, v):  # one sample interval apart, to the resolution of t
        return abs((v - u) - dt) <= 1e-12 * max(1.0, abs(v))

    i = 0 if spaced(ta, inner[0]) else 1  # where the piece of equal intervals starts
    j = S.size - 1 if spaced(inner[-1], tb) else S.size - 2  # and ends
    out = [(float(ta), float(S[1]), 1, S[1:2])] if i == 1 else []
    if j > i:
        out.append((float(S[i]), float(S[j]), j - i, S[i + 1:j + 1]))
    if j == S.size - 2:
        out.append((float(S[j]), float(tb), 1, S[-1:]))
    return out


def integrate(fused, X0, cuts, *, rtol=1e-11, atol=1e-18, n_points=2001, max_step=np.inf,
              max_steps=10_000, peak_rtol=PEAK_RTOL, progress=False):
    """Integrate a fused loop over the segments between ``cuts`` with CVODES.

    The same contract as :func:`adaptivebook.sim.simulator.integrate`: returns
    ``(T, XS, segment_of, segments, nfev)`` with the dissipation quadratures
    as the last two rows of ``XS`` when ``fused.nout > fused.nx``. Samples:
    the uniform grid of ``n_points`` over ``[cuts[0], cuts[-1]]``, both ends
    of every segment, and the refinements around peaks (module docstring).

    Raises
    ------
    Unavailable
        When CVODES fails or returns non-finite values (the caller falls back
        to scipy, which names the time and the signal).

    Examples
    --------
    >>> import adaptivebook as ab
    >>> loop = ab.paper.section5_loops(which=("Theorem2",))["Theorem2"]
    >>> res = ab.simulate(loop, tf=2.0, x0=ab.paper.X0, backend="sundials")
    >>> res.backend, bool(ab.analysis.state_norm(res)[-1] < 1e-2)
    ('sundials', True)
    """
    nx = fused.nx
    quad = fused.nout > nx
    cuts = [float(c) for c in cuts]
    d = _design(fused, cuts[0], cuts[1], quad)
    okey, opts = _options(rtol, atol, max_step, max_steps)
    tout, nout = segment_samples(cuts, n_points)
    first = np.concatenate([[0], np.cumsum(nout)[:-1]])
    dt = (cuts[-1] - cuts[0]) / (n_points - 1)
    X = np.asarray(X0, float)[:d.nxa].copy()
    times, states, seg_of, segs, tvs = [], [], [], [], []
    pars = d.numbers(fused, cuts)
    nfev = 0
    for k, (ta, tb) in enumerate(zip(cuts[:-1], cuts[1:])):
        p = pars[k]
        inner = tout[first[k] + 1:first[k] + nout[k] - 1]  # the grid inside the segment
        ts, xs, tv, n, steps = [np.array([ta])], [X[:, None]], [], 0, 0
        for a, b, M, at in _pieces(ta, tb, inner, dt):
            xf, qf, ni, si = d.piece(M, okey, opts)(X, np.concatenate([[a, b - a], p]),
                                                   f"[{a:.6g}, {b:.6g}] s")
            ts.append(at)
            xs.append(xf)
            tv.append(np.diff(np.hstack([np.zeros((qf.shape[0], 1)), qf]), axis=1))
            n, steps = n + ni, steps + si
            X = xf[:, -1].copy()
        ts = np.concatenate(ts)
        times.append(ts)
        states.append(np.hstack(xs))
        seg_of.append(np.full(ts.size, k))
        tvs.append(np.hstack(tv))
        nfev += n
        segs.append({"t0": ta, "t1": tb, "method": "CVODES-BDF", "nfev": n, "steps": steps,
                     "compiled": d.dae_fn is not None})
        if progress:
            print(f"\r  segment {k + 1}/{len(cuts) - 1}  t = {tb:7.3f} s  "
                  f"rhs calls = {nfev}", end="", file=_sys.stderr, flush=True)
    if progress:
        print(file=_sys.stderr)
    extra, n_ref = refine_peaks(d, times, states, tvs, pars, okey, opts, peak_rtol)
    for k, n in n_ref.items():  # a refinement's calls count in its segment
        segs[k]["nfev"] += n
        nfev += n
    T = np.concatenate(times)
    XS = np.concatenate(states, axis=1)
    SO = np.concatenate(seg_of)
    T, XS, SO = with_refined(T, XS, SO, extra)
    return T, XS, SO, segs, nfev


def plan(backend, fused, method=None, dense_per_step=None, max_step=math.inf,
         law_why="", stiff=None):
    """``(back end to try first, why)`` from the inputs alone (never from timing).

    ``"auto"`` (the default of :func:`~adaptivebook.sim.simulator.simulate`)
    takes the native back end (:mod:`~adaptivebook.integration.native`: the
    whole run in compiled C) where a C compiler exists, else CVODES, for a fused
    loop whose signals all have expressions, unless an
    option names scipy's integration (``method``, ``dense_per_step`` or a
    finite ``max_step``) or the law says why scipy suits
    the run better (``law_why``, from ``Law.flip_expected``); it takes CVODES
    rather than the native back end when the law's estimate of the loop's
    fastest rate (``stiff``: rate, why, sample spacing) holds explicit steps
    below the sample spacing. Measured on 13
    loops at each back end's default tolerances, CVODES is as accurate or more
    (final states of 12, margins of 12) and faster on 10 of the 11 loops it is
    given (0.43-0.93x the time; III-A 1.08x; Section V, Theorem 2, 10 s: 0.81x;
    benchmarks/RESULTS.md). Anything
    else runs scipy. ``backend="sundials"`` takes CVODES whatever scipy options
    are given, and the reason names the ones it does not use.

    Examples
    --------
    >>> from adaptivebook.integration.sundials import plan
    >>> plan("scipy", None)
    ('scipy', "backend='scipy' was asked for")
    >>> plan("auto", None)[0]
    'scipy'
    """
    if backend == "scipy":
        return "scipy", "backend='scipy' was asked for"
    if fused is None:
        why = ("the loop is not one fused graph (a user plant, blocks that are not "
               "adaptivebook's, or fast=False)")
    elif backend == "auto" and method is not None:
        why = f"method={getattr(method, '__name__', method)!r} names a scipy method"
    elif backend == "auto" and dense_per_step is not None:
        why = f"dense_per_step={dense_per_step} asks for scipy's dense output"
    elif backend == "auto" and law_why:
        why = law_why
    elif math.isfinite(max_step):
        why = f"max_step={max_step:g} is not offered by the compiled back end"
    else:
        why = unsupported(fused)
    if why is None:
        unused = [name for name, value in (("method", method), ("dense_per_step", dense_per_step))
                  if value is not None]
        note = f" ({' and '.join(unused)}: scipy's, not used)" if unused else ""
        if backend in ("auto", "native"):
            no = native.available()
            # stiff = (rate, why, sample spacing): explicit steps stay below 3.3/rate, so a
            # rate past 3.3 per sample spacing costs more steps than samples: CVODES
            rate, rate_why, dt = stiff if stiff else (None, "", math.inf)
            if no is None and backend == "auto" and rate and 3.3 / rate < dt:
                return "sundials", (
                    f"CVODES (BDF, exact Jacobian) on the fused loop graph: the loop's fastest "
                    f"rate, about {rate:.3g} 1/s ({rate_why}), holds explicit steps below "
                    f"3.3/rate = {3.3 / rate:.2g} s, under the sample spacing {dt:.2g} s" + note)
            if no is None:
                return "native", ("native: Dormand-Prince 5(4) in C on the fused loop graph, "
                                  "CVODES if the run turns stiff" + note)
            if backend == "native":
                return "sundials", f"CVODES because {no}" + note
            return "sundials", f"CVODES (BDF, exact Jacobian) on the fused loop graph ({no})" + note
        return "sundials", "CVODES (BDF, exact Jacobian) on the fused loop graph" + note
    return "scipy", f"scipy because {why}"


def tolerances(backend, rtol=None, atol=None):
    """``(rtol, atol)`` a back end runs with: the given ones, else its own defaults.

    Examples
    --------
    >>> from adaptivebook.integration.sundials import tolerances
    >>> tolerances("sundials"), tolerances("scipy", rtol=1e-8)
    ((1e-11, 1e-18), (1e-08, 1e-14))
    """
    d_rtol, d_atol = DEFAULT_TOLERANCES[backend]
    return (d_rtol if rtol is None else rtol), (d_atol if atol is None else atol)


def dispatch(backend, fused, X0, cuts, scipy_integrate, *, method=None, rtol=None,
             atol=None, dense_per_step=None, law_why="", stiff=None, tol=None, **options):
    """Run the chosen back end: ``(out, ran, why, (rtol, atol, method))``.

    ``out`` is what the back end's integrator returned, ``ran`` the back end that ran
    (``"native"``, ``"sundials"`` or ``"scipy"``), ``why`` the reason, then the
    tolerances and the method that ran (``"DOPRI5"`` native, ``"CVODES-BDF"``).

    ``fused`` is the loop's ``FusedGraph`` (``None`` on the routed or generic
    paths); ``scipy_integrate(rtol, atol)`` runs the scipy back end. The first
    back end comes from :func:`plan`; a native failure (a stiff run, a spent
    budget) runs CVODES, a CVODES failure runs scipy, and the reason says why.
    ``rtol``/``atol`` ``None``: each back end's own default
    (:data:`DEFAULT_TOLERANCES`), or ``tol(name)`` for each back end tried when given
    (the law's own defaults, ``Law.default_tolerances``); ``dense_per_step`` is scipy's
    (the compiled back ends find peaks from total-variation bounds instead). The native step budget
    per segment is 20 ``max_steps`` (explicit steps are cheaper than CVODES' steps).
    """
    first, why = plan(backend, fused, method, dense_per_step, options.get("max_step", math.inf),
                      law_why, stiff)
    order = {"native": ("native", "sundials"), "sundials": ("sundials",)}.get(first, ())
    def tols(name):
        return tol(name) if tol is not None else tolerances(name, rtol, atol)

    for name in order:
        rt, at = tols(name)
        try:
            if name == "native":
                out = native.integrate(fused, X0, cuts, rtol=rt, atol=at,
                                       **{**options, "max_steps": 20 * options["max_steps"]})
            else:
                out = integrate(fused, X0, cuts, rtol=rt, atol=at, **options)
        except Unavailable as err:
            why = (f"CVODES because {err}" if name == "native" else f"scipy because {err}")
        else:
            return out, name, why, (rt, at, "DOPRI5" if name == "native" else "CVODES-BDF")
    rt, at = tols("scipy")
    return scipy_integrate(rt, at), "scipy", why, (rt, at, method or "LSODA")
