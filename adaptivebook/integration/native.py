r"""The native back end: a whole run, or a whole batch of runs, integrated in compiled C.

The fused loop graph (plant, law, references, the dissipation integrands and the
total-variation integrands of :math:`u` and the states, as in
:mod:`~adaptivebook.integration.sundials`) is generated as C by CasADi and
compiled, once per loop design, together with ``dopri5.c``: an explicit
Dormand–Prince 5(4) pair whose steps restart at every jump of :math:`\theta(t)`,
:math:`b(t)` or a command and run free between them (the output times between two
step ends are interpolated, below). One call
integrates every segment of a run (:func:`integrate`) or every run of a batch
(:func:`integrate_batch`): no Python and no plugin between steps.

* Needs a C compiler at run time (``$CC``, ``gcc``, ``cc``, ``clang``); without one
  ``backend="auto"`` takes CVODES and says so in ``res.backend_reason``.
  Setting the environment variable ``ADAPTIVEBOOK_NATIVE`` to 0 turns the back end off.
* The library is built from the generated source and the flags, verified (loaded
  and evaluated against the graph) and cached on disk as every compiled function
  is (:func:`adaptivebook.core.engine.build_cached`).
* Explicit steps suit the non-stiff runs; a run that turns stiff (the step-size
  test of Hairer and Wanner: :math:`h|\lambda| > 3.25` on 15 accepted steps) and
  costly (more than 4 steps per sample interval), spends
  its step budget or meets a non-finite value raises :class:`Unavailable`, and
  the dispatcher integrates it with CVODES instead, saying why.
* True peaks as on CVODES: total-variation bounds on each sample interval, and
  the intervals that could hide a larger :math:`|u|` or :math:`|x_i|` integrated again
  on a finer grid, in C (``ab_refine``, the rule of ``compiled.refine_peaks``).
* Steps run free inside a segment: the samples between their ends come from the
  method's continuous extension (order 4, Hairer, Nørsett and Wanner II.6), and a
  sample interval's total-variation bound is that of the whole steps covering it.
"""

from __future__ import annotations

import ctypes
import math
import sys
from pathlib import Path

import casadi as ca
import numpy as np

from ..core import engine
from .compiled import PEAK_RTOL, LoopExpressions, Unavailable, segment_samples, with_refined

__all__ = ["DEFAULT_TOLERANCES", "MAX_STEPS", "available", "integrate", "integrate_batch",
           "design", "design_key", "Unavailable"]

DEFAULT_TOLERANCES = (1e-10, 1e-18)
"""``(rtol, atol)`` of the native back end when ``simulate`` is given none: the error of every
step, in its largest component, below :math:`\\mathrm{atol} + \\mathrm{rtol}\\,|y|`; at least
as accurate as CVODES' defaults on the final states and the dissipation identity of every loop of
benchmarks/bench_backends.py (benchmarks/RESULTS.md (j))."""
MAX_STEPS = 200_000
"""Accepted plus rejected steps a segment may take before the run is handed to CVODES
(``simulate`` gives 20 ``max_rhs_per_segment``; a peak refinement, which lands a step on
each of its sub-samples, is allowed one a sub-sample on top)."""
#: compiler flags: -O2 with hidden symbols. Hidden, the generated functions and CasADi's
#: helpers (casadi_sq, ...) cannot be interposed by another library, so the compiler inlines
#: them into the steps instead of calling each through the PLT: Section V's Theorem 2 call
#: 22 % faster with the same numbers to the last bit (gcc, 150 interleaved calls; the four
#: entry points of dopri5.c are exported by AB_EXPORT). -O3 ran 7 % faster than -O2 but
#: compiled a design in 1.05 s against 0.60 s, and the test suite compiles about 100 designs
#: into an empty cache
FLAGS = ("-O2", "-fvisibility=hidden")

_WHY = {1: "spent its step budget ({steps} steps) on {where}",
        2: "met a non-finite derivative at t = {t:.6g} s",
        3: "needed a step below the resolution of t at t = {t:.6g} s",
        4: "could not evaluate the generated right-hand side at t = {t:.6g} s",
        5: "turned stiff at t = {t:.6g} s (h|lambda| beyond the explicit method's "
           "stability edge for 15 steps, more than 4 steps per sample spent)",
        6: "found more refined samples than its buffer holds near t = {t:.6g} s"}
_P = ctypes.c_void_p  # arrays go in as their data addresses (contiguous, the right dtype)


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
        return f"no C compiler was found ({engine.NO_COMPILER_HINT}) for the native back end"
    return None


#: builds that failed in this process, and why (keyed by source, flags, compiler, cache)
_FAILED: dict = {}


def _ptr(a):
    return a.ctypes.data


class _Library:
    """The loaded C library of one design, with typed entry points."""

    def __init__(self, cdll):
        self.cdll = cdll
        self.batch = cdll.ab_batch
        self.batch.restype = None
        self.batch.argtypes = [ctypes.c_int, *[_P] * 10, ctypes.c_double, ctypes.c_double,
                               ctypes.c_long, *[_P] * 5]
        self.probe = cdll.ab_probe
        self.probe.restype = ctypes.c_int
        self.probe.argtypes = [ctypes.c_double, _P, _P, _P, _P]
        self.outputs = cdll.ab_outputs
        self.outputs.restype = ctypes.c_int
        self.outputs.argtypes = [ctypes.c_long, _P, _P, _P, _P, _P]
        self.refine = cdll.ab_refine
        self.refine.restype = ctypes.c_int
        self.refine.argtypes = [ctypes.c_int, *[_P] * 5, ctypes.c_double, ctypes.c_double,
                                ctypes.c_long, ctypes.c_double, ctypes.c_double, ctypes.c_long,
                                *[_P] * 6]


def _checked(f: ca.Function, ny: int):
    """``check(bytes)`` for :func:`engine.build_cached`: load, evaluate, compare with ``f``."""

    def check(data):
        try:
            lib = engine.private_copy("ab_native", data, lambda path: _Library(ctypes.CDLL(path)))
        except (OSError, AttributeError) as err:
            return None, f"it does not load ({str(err)[:120]})"
        args = [np.asarray(a, float).ravel() for a in engine.probe_inputs(f)]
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
        # common subexpressions merged (the same operations: the same numbers, fewer of them)
        outs = ca.cse([dy, self.u]) if hasattr(ca, "cse") else [dy, self.u]
        f = ca.Function("ab_rhs", [self.t, ca.vertcat(self.x, q), self.p], outs)
        # the loop's outputs (its output_map) on the same inputs, evaluated at the samples
        y = fused.out_fn.graph(ca.vertcat(self.t, self.x, *self.entries))
        self.nout = int(y.numel())
        g = ca.Function("ab_out", [self.t, self.x, self.p], [ca.cse(y) if hasattr(ca, "cse")
                                                              else y])
        # u alone, at the samples the integrator interpolates
        fu = ca.Function("ab_u", [self.t, self.x, self.p], [self.u])
        gen = ca.CodeGenerator("ab_rhs.c", {"with_header": False})
        gen.add(f)
        gen.add(g)
        gen.add(fu)
        driver = (Path(__file__).with_name("dopri5.c")).read_text()
        # the generated functions (and CasADi's helpers) hidden: internal to the library,
        # so the compiler may inline them into the steps (see FLAGS)
        source = ("#define CASADI_SYMBOL_EXPORT\n" + gen.dump()
                  + f"\n#define AB_NY {self.ny}\n#define AB_NERR {self.nxa}\n"
                  f"#define AB_NP {max(self.np, 1)}\n#define AB_NX {self.nx}\n"
                  f"#define AB_NOUT {max(self.nout, 1)}\n" + driver)
        key = (source, FLAGS, engine.compiler(), str(engine.cache_dir()))
        why = _FAILED.get(key)
        if why is None:  # a build that failed is not tried again by this process
            self.lib, why = engine.build_cached(
                "ab_native", source, _checked(f, self.ny), FLAGS,
                size=int(f.n_instructions() + g.n_instructions()), explain=True)
            if self.lib is None:
                _FAILED[key] = why
        if why or self.lib is None:
            raise Unavailable(f"the native back end's C library could not be built ({why})")

    def call(self, runs, rtol, atol, max_steps):
        """Many runs in one ``ab_batch`` call: a list of ``(Y, U, stats)`` or :class:`Unavailable`.

        ``runs`` holds ``(y0, cuts, P, (tout, nout))`` for each run: its initial state,
        its segment ends, one row of numbers per segment and its sample times, end
        to end, with how many of them each segment has
        (:func:`~adaptivebook.integration.compiled.segment_samples`).
        """
        nseg = np.array([len(c) - 1 for _, c, _, _ in runs], np.intc)
        ncut = nseg + 1
        n_run_out = np.array([samples[0].size for *_, samples in runs], np.int_)
        off = {"cut": np.concatenate([[0], np.cumsum(ncut)[:-1]]).astype(np.int_),
               "seg": np.concatenate([[0], np.cumsum(nseg)[:-1]]).astype(np.int_),
               "out": np.concatenate([[0], np.cumsum(n_run_out)[:-1]]).astype(np.int_)}
        npar = max(self.np, 1)
        off_p = off["seg"] * npar
        cuts = np.ascontiguousarray(np.concatenate([np.asarray(c, float) for _, c, _, _ in runs]))
        P = np.zeros((int(nseg.sum()), npar))
        if self.np:
            P[:] = np.concatenate([np.asarray(p, float).reshape(len(c) - 1, -1)
                                   for _, c, p, _ in runs])
        nout = np.ascontiguousarray(np.concatenate([samples[1] for *_, samples in runs]),
                                    np.intc)
        tout = np.ascontiguousarray(np.concatenate([samples[0] for *_, samples in runs]))
        if any(np.size(y) < self.nxa for y, *_ in runs):
            raise ValueError(f"every initial state needs {self.nxa} entries (the loop's states "
                             "and its integrals)")
        Y0 = np.ascontiguousarray(np.vstack([np.asarray(y, float)[:self.nxa] for y, *_ in runs]))
        Y = np.empty((tout.size, self.ny))
        U = np.empty(tout.size)
        stats = np.zeros((int(nseg.sum()), 3), np.int_)
        where = np.zeros((len(runs), 3))
        codes = np.zeros(len(runs), np.intc)
        self.lib.batch(len(runs), _ptr(nseg), _ptr(off["cut"]), _ptr(cuts), _ptr(off_p),
                       _ptr(P), _ptr(off["seg"]), _ptr(nout), _ptr(off["out"]), _ptr(tout),
                       _ptr(Y0), float(rtol), float(atol), int(max_steps), _ptr(Y), _ptr(U),
                       _ptr(stats), _ptr(where), _ptr(codes))
        out = []
        for r, (_, c, _, _) in enumerate(runs):
            st = stats[off["seg"][r]:off["seg"][r] + nseg[r]]
            if codes[r]:
                k = int(where[r, 2])
                out.append(Unavailable(self.why(int(codes[r]), where[r], c[k], c[k + 1],
                                                int(st[k, 1]))))
                continue
            rows = slice(off["out"][r], off["out"][r] + n_run_out[r])
            out.append((Y[rows], U[rows], st))
        return out

    @staticmethod
    def why(rc, where, ta, tb, steps) -> str:
        seg = f"[{ta:.6g}, {tb:.6g}] s"
        return "the explicit integrator " + _WHY.get(rc, "failed ({rc})").format(
            t=where[0], where=seg, steps=steps, rc=rc)


def _outputs_of(d, T, XS, SO, pars):
    """The loop's outputs at the samples, evaluated by the compiled ``ab_out``."""
    n = T.size
    T = np.ascontiguousarray(T, float)
    X = np.ascontiguousarray(XS[:d.nx].T)
    seg = np.ascontiguousarray(SO, np.int_)
    P = np.zeros((len(pars), max(d.np, 1)))
    if d.np:
        P[:] = pars
    out = np.empty((n, max(d.nout, 1)))
    if d.lib.outputs(n, _ptr(T), _ptr(X), _ptr(seg), _ptr(P), _ptr(out)):
        return None
    return out[:, :d.nout].T


def design_key(fused, ta, tb, quad) -> tuple:
    """What makes two fused loops one native design: the graph and the signals' sizes."""
    return ("native", id(fused.fn.graph), quad,
            tuple((s.segment_key() if hasattr(s, "segment_key") else type(s).__name__,
                   np.size(s.segment_numbers(ta, tb)))
                  for _, s in fused.signal_slots()))


def design(fused, ta, tb, quad) -> Design:
    """The fused loop's native design, built once per loop structure and cached."""
    key = design_key(fused, ta, tb, quad)
    cache = fused.system._cache
    hit = cache.get(key)
    if hit is None or hit[0] is not fused.fn.graph:
        hit = cache[key] = (fused.fn.graph, Design(fused, ta, tb, quad))
    return hit[1]


def _segments(cuts, stats):
    """Each segment's record in the CVODES back end's layout (ends, method, work)."""
    return [{"t0": float(ta), "t1": float(tb), "method": "DOPRI5 (C)", "nfev": int(st[0]),
             "steps": int(st[1]), "rejected": int(st[2]), "compiled": True}
            for ta, tb, st in zip(cuts[:-1], cuts[1:], stats)]


#: the most samples a run's refinement can add (rounds x intervals a round x inner points)
_CAP = 8 * 64 * 31


def _refine(d, cuts, samples, Y, U, pars, opts, peak_rtol):
    """True peaks in C (``ab_refine``: the rule of :func:`compiled.refine_peaks`).

    Returns ``[(times, states, segment)]`` of the refined samples and the right-hand
    side calls each segment spent on them.
    """
    rtol, atol, max_steps = opts
    nseg = len(pars)
    P = np.zeros((nseg, max(d.np, 1)))
    if d.np:
        P[:] = pars
    tout, nout = np.ascontiguousarray(samples[0]), np.ascontiguousarray(samples[1], np.intc)
    Y, U = np.ascontiguousarray(Y), np.ascontiguousarray(U)
    Et, Ek, Ey = np.empty(_CAP), np.empty(_CAP, np.int_), np.empty((_CAP, d.nxa))
    ne, stats, where = ctypes.c_long(0), np.zeros((nseg, 3), np.int_), np.zeros(3)
    rc = d.lib.refine(nseg, _ptr(P), _ptr(nout), _ptr(tout), _ptr(Y), _ptr(U), float(rtol),
                      float(atol), int(max_steps), float(peak_rtol), d.tv_safety, _CAP,
                      _ptr(Et), _ptr(Ek), _ptr(Ey), ctypes.addressof(ne), _ptr(stats),
                      _ptr(where))
    if rc:
        k = int(where[2])
        raise Unavailable(d.why(rc, where, cuts[k], cuts[k + 1], int(stats[k, 1]))
                          + " refining a peak")
    n = ne.value
    return ([(Et[:n], Ey[:n].T, Ek[:n])] if n else []), stats[:, 0]


def _finish(d, fused, raw, pars, opts, peak_rtol):
    """Peaks refined, then ``(T, XS, segment_of, segments, nfev)``.

    ``raw`` is ``(cuts, (tout, nout), Y, U, stats)`` of the run's compiled call. The
    loop's outputs at ``T``, evaluated in C, are left with ``fused``
    (``fused.computed_outputs``) for ``outputs_many`` to return.
    """
    cuts, samples, Y, U, stats = raw
    segs = _segments(cuts, stats)
    extra, n_ref = _refine(d, cuts, samples, Y, U, pars, opts, peak_rtol)
    for k, n in enumerate(n_ref):
        segs[k]["nfev"] += int(n)
    T = samples[0]
    XS = np.ascontiguousarray(Y[:, :d.nxa].T)
    SO = np.repeat(np.arange(len(segs)), samples[1])
    T, XS, SO = with_refined(T, XS, SO, extra)
    # outputs that read a signal are left to the graph: at a jump instant it reads the
    # signal's own value there, where the segment's expression holds the segment's level
    reads = any(fused.out_reads)
    Y = None if reads else _outputs_of(d, T, XS, SO, pars)
    fused.computed_outputs = None if Y is None else (T, Y)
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
    samples = segment_samples(cuts, n_points)
    pars = d.numbers(fused, cuts)
    got = d.call([(X0, cuts, pars, samples)], rtol, atol, max_steps)[0]
    if isinstance(got, Unavailable):
        raise got
    Y, U, stats = got
    if progress:  # one compiled call: said once it is done
        print(f"  native: {len(cuts) - 1} segments to t = {cuts[-1]:.6g} s, rhs calls = "
              f"{int(stats[:, 0].sum())}", file=sys.stderr, flush=True)
    return _finish(d, fused, (cuts, samples, Y, U, stats), pars, (rtol, atol, max_steps),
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
    >>> import numpy as np
    >>> from adaptivebook.sim.fused import FusedLoop
    >>> loop = ab.paper.section5_loops(which=("Theorem1",))["Theorem1"]
    >>> f = FusedLoop(loop, {})
    >>> start = ab.simulate(loop, 0.1, [0.2, 0.0]).states[:, 0]  # plant, then the law's states
    >>> runs = [(f, np.concatenate([start * k, [0.0, 0.0]]), [0.0, 1.0]) for k in (1, 2)]
    >>> [o[1].shape[0] for o in native.integrate_batch(runs)]  # states and the two integrals
    [7, 7]
    """
    why = available()
    if why:
        raise Unavailable(why)
    if not runs:
        return []
    f0 = runs[0][0]
    cuts0 = [float(c) for c in runs[0][2]]
    d = design(f0, cuts0[0], cuts0[1], f0.nout > f0.nx)
    todo = []
    for fused, X0, cuts in runs:
        cuts = [float(c) for c in cuts]
        if design(fused, cuts[0], cuts[1], fused.nout > fused.nx) is not d:
            raise ValueError("integrate_batch: every run must be of the same loop design")
        pars = d.numbers(fused, cuts)
        todo.append((X0, cuts, pars, segment_samples(cuts, n_points)))
    out = []
    for (fused, _, _), (_, cuts, pars, samples), got in zip(runs, todo,
                                                            d.call(todo, rtol, atol,
                                                                   max_steps)):
        if isinstance(got, Unavailable):
            out.append(got)
            continue
        try:
            out.append(_finish(d, fused, (cuts, samples, *got), pars, (rtol, atol, max_steps),
                               peak_rtol))
        except Unavailable as err:
            out.append(err)
    return out
