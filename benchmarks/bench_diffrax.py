"""Benchmark: JAX + diffrax (CPU, jit, x64) on the Section V loop of bench_simulate.py.

The candidate of the compiled-integration issue that is not a project dependency:
the hand-written closed loop of ``bench_simulate.hand_rhs`` (wing rock + Theorem 2,
Section V, 10 s) written with ``jax.numpy`` and integrated by diffrax, in two ways:

* ``segments``: one ``diffeqsolve`` per segment between the jumps of
  sgn(sin 3t) (``merged_breakpoints([P.THETA, P.B], 0, tf)``, the cuts of
  ``hand_simulate``), a ``lax.scan`` over the segments inside one jit'd call; the
  sign of each open segment is passed in (the value at its midpoint);
* ``jump_ts``: one ``diffeqsolve`` over [0, tf] whose step controller
  (``ClipStepSizeController``) steps to the same times as known jumps; the
  sign is sgn(sin 3t) from t, as in ``hand_rhs``.

Tsit5 and Dopri5 with ``PIDController`` at 1e-10/1e-18 and 1e-8/1e-16. "error" is
the relative error of x(10) (largest of the two components) and of xi(10) against
``hand_simulate(tf, 1e-12, 1e-20, "LSODA")``, the yardstick of the benchmark table.
The controller's error norm is diffrax's RMS norm with NaN read as inf (``finite_rms``):
with the stock norm a trial step that overflows exp(xi^2) leaves a NaN step size and
some random runs of the batch never finish.
Times: ``lower().compile()`` once per variant (printed), then interleaved rounds
(best and median) of every variant, the baseline ``hand_simulate(tf, 1e-8, 1e-16,
"LSODA", dense=False)`` and the library's default ``ab.simulate(loop, tf=10,
x0=P.X0)`` in the same process.

Batch: ``jax.vmap`` of the segment solve over ``--runs`` runs with random
x(0) in [-1.5, 1.5] x [-3, 3] and theta's jump scaled, theta_i (1 + 0.02 a sgn(sin 3t)),
a in [0.5, 1.5] (seed 0), one jit'd call; runs/s/core. Runs whose jump times differ
(theta switching at its own random frequency) are vmapped through the ``jump_ts``
form with each run's jump times as a padded traced array (the segment form would need
a different number of segments per run). The Nussbaum flip (b > 0) is stiff:
``--stiff`` tries Kvaerno5 on it against Tsit5 and the library.

One core: ``XLA_FLAGS=--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1``
is set before JAX is imported and the process is pinned to one CPU; the CPU time of
the batch call is printed beside its wall time. JAX and diffrax are not dependencies
of the project: install them apart, e.g. ``pip install --target DIR jax diffrax`` and
run with ``PYTHONPATH=DIR`` (the script exits with a message when they are missing).

    python benchmarks/bench_diffrax.py [--rounds 11] [--runs 200] [--stiff]

Prints the load average before and after; asserts nothing about time.
"""

import argparse
import os
import statistics
import sys
import time
import warnings

os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + " --xla_cpu_multi_thread_eigen=false"
                           " intra_op_parallelism_threads=1").strip()
try:
    import diffrax
    import jax
    import jax.numpy as jnp
    import optimistix  # a dependency of diffrax: its error norm
except ImportError as exc:  # not a project dependency
    sys.exit(f"bench_diffrax: needs jax and diffrax ({exc}); install them apart, e.g. "
             "`pip install --target DIR jax diffrax`, and run with PYTHONPATH=DIR")

import numpy as np  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import bench_simulate as B  # noqa: E402
from bench_simulate import DELTA, EPS, K2, LAM, C, G, P, interleaved, rel_errors  # noqa: E402

import adaptivebook as ab  # noqa: E402
from adaptivebook.model.signals import merged_breakpoints  # noqa: E402

jax.config.update("jax_enable_x64", True)

TH1, TH2 = (float(v) for v in P.THETA_NOMINAL)
MAX_STEPS = 200_000


def vector_field(b0, sign_of_t, omega=3.0):
    """``hand_rhs`` in jnp; args = (a, sq): theta's jump scale, the segment's sign.

    With ``sign_of_t`` the sign is sgn(sin(omega t)) for theta and sgn(sin 3t) for b
    (args = (a, omega)); else ``sq`` is the segment's, for theta and b alike.
    """
    def f(t, X, args):
        x1, x2, th1, th2, xi = X[0], X[1], X[2], X[3], X[4]
        if sign_of_t:
            a, w = args
            sq_th, sq_b = jnp.sign(jnp.sin(w * t)), jnp.sign(jnp.sin(omega * t))
        else:
            a, sq_th = args
            sq_b = sq_th
        theta1 = TH1 * (1 + 0.02 * a * sq_th)
        theta2 = TH2 * (1 + 0.02 * a * sq_th)
        b = b0 + 0.2 * sq_b * jnp.cos(t)
        mu = jnp.exp(LAM * t)
        z2 = x2 - C * x1
        pb1 = 1 + th1 + C * (th2 - C)
        pb2 = th2 - C
        kappa = K2 + LAM + 0.5 * (DELTA * (2 + C * C + 1) + 1 / EPS
                                  + EPS * (pb1 * pb1 + pb2 * pb2))
        ubar = kappa * z2
        u = jnp.sin(xi) * jnp.exp(xi * xi) * ubar
        m2 = mu * mu * z2
        return jnp.stack([x2, theta1 * x1 + theta2 * x2 + b * u, G * m2 * x1, G * m2 * x2,
                          m2 * ubar])
    return f


def finite_rms(y):
    """diffrax's RMS error norm with NaN taken as inf: the overflowing trial step is rejected.

    A too-long trial step overflows exp(xi^2) (y1 = inf, error inf - inf = NaN); the
    PIDController would turn a NaN error into a NaN step size and never step again
    (max_steps reached). An infinite error makes it shrink the step by factormin instead.
    """
    n = optimistix.rms_norm(y)
    return jnp.where(jnp.isnan(n), jnp.inf, n)


def pid(rtol, atol):
    return diffrax.PIDController(rtol=rtol, atol=atol, norm=finite_rms)


def _solve(f, solver, controller, t0, t1, X, args):
    sol = diffrax.diffeqsolve(diffrax.ODETerm(f), solver, t0, t1, None, X, args,
                              saveat=diffrax.SaveAt(t1=True), stepsize_controller=controller,
                              adjoint=diffrax.ForwardMode(), max_steps=MAX_STEPS, throw=False)
    ok = sol.result == diffrax.RESULTS.successful
    return sol.ys[-1], sol.stats["num_steps"], sol.stats["num_rejected_steps"], ok


def segment_run(solver, rtol, atol, tf, b0=-2.0):
    """fn(x0, a) -> (X(tf), steps, rejected, ok): one diffeqsolve per segment, scanned."""
    cuts = np.array([0.0] + merged_breakpoints([P.THETA, P.B], 0.0, tf) + [tf])
    sq = np.sign(np.sin(3 * (cuts[:-1] + cuts[1:]) / 2))
    segs = (jnp.asarray(cuts[:-1]), jnp.asarray(cuts[1:]), jnp.asarray(sq))
    f, ctrl = vector_field(b0, False), pid(rtol, atol)

    def run(x0, a):
        def seg(carry, s):
            X, n, nr, ok = carry
            Xn, k, kr, okk = _solve(f, solver, ctrl, s[0], s[1], X, (a, s[2]))
            return (Xn, n + k, nr + kr, ok & okk), None
        X = jnp.concatenate([x0, jnp.zeros(3)])
        zero = jnp.asarray(0, dtype=jnp.int64)
        (X, n, nr, ok), _ = jax.lax.scan(seg, (X, zero, zero, jnp.asarray(True)), segs)
        return X, n, nr, ok
    return run


def jump_run(solver, rtol, atol, tf, b0=-2.0, n_jumps=None):
    """fn(x0, a, omega, jumps) -> (X(tf), steps, rejected, ok): one solve, jump_ts.

    ``jumps`` is a fixed-length array of jump times (padded beyond tf), so runs with
    different jump times can share one compiled (and vmapped) call.
    """
    f = vector_field(b0, True)

    def run(x0, a, omega, jumps):
        ctrl = diffrax.ClipStepSizeController(pid(rtol, atol),
                                              jump_ts=jumps)
        X = jnp.concatenate([x0, jnp.zeros(3)])
        return _solve(f, solver, ctrl, 0.0, tf, X, (a, omega))
    return run


def padded_jumps(omega, tf, n):
    """The merged jumps of theta (sgn sin(omega t)) and b (sgn sin 3t), padded to n."""
    th = ab.Switching(P.THETA_NOMINAL, relative=0.02, omega=float(omega))
    js = merged_breakpoints([th, P.B], 0.0, tf)
    if len(js) > n:
        raise ValueError(f"n={n} is less than the {len(js)} jumps for omega={omega}")
    return np.array(js + [2 * tf + 1.0 + i for i in range(n - len(js))])


def compiled(fn, *args):
    t0 = time.perf_counter()
    c = jax.jit(fn).lower(*args).compile()
    return c, time.perf_counter() - t0




def single(args, tf, ref_x, loop):
    x0, a1 = jnp.asarray(P.X0, dtype=jnp.float64), jnp.asarray(1.0)
    jumps = jnp.asarray(merged_breakpoints([P.THETA, P.B], 0.0, tf))
    three = jnp.asarray(3.0)
    variants, compile_s = {}, {}
    for sname, solver in (("Tsit5", diffrax.Tsit5()), ("Dopri5", diffrax.Dopri5())):
        for rtol, atol in ((1e-10, 1e-18), (1e-8, 1e-16)):
            tol = f"{rtol:.0e}/{atol:.0e}".replace("e-0", "e-")
            lab = f"diffrax {sname} {tol}, segments"
            c, compile_s[lab] = compiled(segment_run(solver, rtol, atol, tf), x0, a1)
            variants[lab] = lambda c=c: c(x0, a1)
            lab = f"diffrax {sname} {tol}, jump_ts"
            c, compile_s[lab] = compiled(jump_run(solver, rtol, atol, tf), x0, a1, three, jumps)
            variants[lab] = lambda c=c: c(x0, a1, three, jumps)
    base, libd = B.BASELINE, B.LIBRARY
    fns = B.baseline_and_library(tf, loop)
    fns.update(variants)
    out, best, med = interleaved(
        fns, args.rounds, ready=lambda k, r: jax.block_until_ready(r) if k in variants else r)
    print(f"\nSection V, Theorem 2, tf = {tf:g} s; {args.rounds} interleaved rounds; error "
          "against hand_simulate LSODA 1e-12/1e-20")
    print(f"{'variant':52s} {'best ms':>8s} {'med ms':>8s} {'/base':>6s} {'/lib':>6s} "
          f"{'steps':>11s} {'err x':>8s} {'err xi':>8s} {'jit s':>6s}")
    for k in fns:
        r = out[k]
        if k == base:
            x, steps = r[0], f"{r[1]} f"
        elif k == libd:
            x, steps = r.states[:, -1], f"{r.nfev} f"
        else:
            x, n, nr, ok = (np.asarray(v) for v in r)
            if not ok:
                raise RuntimeError(f"{k}: diffeqsolve did not succeed")
            steps = f"{int(n)}/{int(nr)}r"
        ex, exi = rel_errors(x, ref_x)
        cs = f"{compile_s[k]:6.2f}" if k in compile_s else ""
        print(f"{k:52s} {best[k] * 1e3:8.2f} {med[k] * 1e3:8.2f} {med[k] / med[base]:6.2f} "
              f"{med[k] / med[libd]:6.2f} {steps:>11s} {ex:8.1e} {exi:8.1e} {cs:>6s}")
    print("ratios are of medians; steps: RHS calls (f) for scipy and the library, "
          "steps/rejected (r) for diffrax (Tsit5/Dopri5: 6 RHS calls a step, FSAL); "
          "jit s: lower().compile()")
    return med, base, libd


def lib_ref(x0, a, omega, tf, b=None):
    theta = ab.Switching(P.THETA_NOMINAL, relative=0.02 * float(a), omega=float(omega))
    with warnings.catch_warnings():  # a > 1.12 breaks Assumption 1 (said in the header)
        warnings.simplefilter("ignore", UserWarning)
        loop = P.section5_loops(theta=theta, b=b, which=("Theorem2",))["Theorem2"]
    return ab.simulate(loop, tf=tf, x0=[float(v) for v in x0], rtol=1e-12,
                       atol=1e-20).states[:, -1]


def batch(args, tf, ref_x, med, base, libd):
    rng = np.random.default_rng(0)
    n = args.runs
    x0 = np.column_stack([rng.uniform(-1.5, 1.5, n), rng.uniform(-3.0, 3.0, n)])
    a = rng.uniform(0.5, 1.5, n)
    x0[0], a[0] = P.X0, 1.0  # run 0 is the paper's: checked against the yardstick
    X0, A = jnp.asarray(x0), jnp.asarray(a)
    print(f"\nbatch: jax.vmap over {n} runs, x0 in [-1.5,1.5]x[-3,3], theta jump scale a in "
          "[0.5,1.5] (seed 0; a > 1.12 puts theta's jump beyond delta, Assumption 1), one "
          "jit'd call, one core")
    rows = []
    for rtol, atol in ((1e-10, 1e-18), (1e-8, 1e-16)):
        one = segment_run(diffrax.Tsit5(), rtol, atol, tf)
        c, cs = compiled(jax.vmap(one), X0, A)
        c1, _ = compiled(one, X0[0], A[0])
        r = jax.block_until_ready(c(X0, A))
        wall, cpu = [], []
        for _ in range(args.batch_repeat):
            t0, p0 = time.perf_counter(), time.process_time()
            r = jax.block_until_ready(c(X0, A))
            wall.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - p0)
        X, steps, _, ok = (np.asarray(v) for v in r)
        assert ok.all(), "a batched diffeqsolve did not succeed"
        lane = max(abs(np.asarray(c1(X0[i], A[i])[0]) - X[i]).max() / abs(X[i]).max()
                   for i in (1, 2, n - 1))
        ex, exi = rel_errors(X[0], ref_x)
        w = statistics.median(wall)
        rows.append((f"Tsit5 {rtol:.0e}/{atol:.0e}, segments", w, min(wall), cpu, cs,
                     steps, ex, exi, lane))
    for lab, w, wb, cpu, cs, steps, ex, exi, lane in rows:
        print(f"  {lab}: {w:.3f} s median ({wb:.3f} best) of {args.batch_repeat} "
              f"({statistics.median(cpu):.3f} s CPU), {n / w:.0f} runs/s/core, "
              f"{w / n * 1e3:.2f} ms a run; jit {cs:.1f} s; steps a run {steps.mean():.0f} "
              f"mean, {steps.max()} max; run 0 err x {ex:.1e} xi {exi:.1e}; "
              f"vmap vs unbatched {lane:.0e}")
    print(f"  one run at a time: baseline {1 / med[base]:.1f} runs/s/core, library "
          f"default {1 / med[libd]:.1f} runs/s/core")
    # runs whose jumps differ: theta switches at its own frequency, jump_ts per run
    omega = rng.uniform(2.0, 4.0, n)
    m = max(len(merged_breakpoints([ab.Switching(P.THETA_NOMINAL, omega=float(w)), P.B],
                                   0.0, tf)) for w in omega)
    J = jnp.asarray(np.stack([padded_jumps(w, tf, m) for w in omega]))
    W = jnp.asarray(omega)
    one = jump_run(diffrax.Tsit5(), 1e-10, 1e-18, tf)
    c, cs = compiled(jax.vmap(one), X0, A, W, J)
    jax.block_until_ready(c(X0, A, W, J))
    wall = []
    for _ in range(args.batch_repeat):
        t0 = time.perf_counter()
        r = jax.block_until_ready(c(X0, A, W, J))
        wall.append(time.perf_counter() - t0)
    X, steps, _, ok = (np.asarray(v) for v in r)
    assert ok.all(), "a batched diffeqsolve did not succeed"
    errs = [rel_errors(X[i], lib_ref(x0[i], a[i], omega[i], tf)) for i in (1, 2, 3)]
    w = statistics.median(wall)
    print(f"  different jumps (theta omega in [2, 4], up to {m} jumps, padded jump_ts), Tsit5 "
          f"1e-10/1e-18: {w:.3f} s median, {n / w:.0f} runs/s/core; jit {cs:.1f} s; steps "
          f"{steps.mean():.0f} mean, {steps.max()} max; err against the library at "
          f"1e-12/1e-20 (runs 1-3): x {max(e[0] for e in errs):.1e}, "
          f"xi {max(e[1] for e in errs):.1e}")


def stiff(args, tf):
    """The Nussbaum flip (b > 0): Kvaerno5 against Tsit5 and the library default."""
    bflip = ab.wingrock_b(offset=2.0)
    loop = P.section5_loops(b=bflip, which=("Theorem2",))["Theorem2"]
    ab.simulate(loop, tf=tf, x0=P.X0)
    t_lib = []
    for _ in range(3):
        t0 = time.perf_counter()
        lib = ab.simulate(loop, tf=tf, x0=P.X0)
        t_lib.append(time.perf_counter() - t0)
    # no hand-written flip in bench_simulate: the library's LSODA at 1e-12 is the yardstick
    ref = ab.simulate(loop, tf=tf, x0=P.X0, backend="scipy", rtol=1e-12,
                      atol=1e-20).states[:, -1]
    x0, a1 = jnp.asarray(P.X0, dtype=jnp.float64), jnp.asarray(1.0)
    e_lib = rel_errors(lib.states[:, -1], ref)
    print(f"\nNussbaum flip, b = +2 + 0.2 sgn(sin 3t) cos t, tf = {tf:g} s; error against "
          f"the library's scipy back end (LSODA) at 1e-12/1e-20; library default "
          f"({lib.backend}) {min(t_lib) * 1e3:.1f} ms best of 3, "
          f"err x {e_lib[0]:.1e} xi {e_lib[1]:.1e}")
    for sname, solver, rtol, atol in (("Tsit5", diffrax.Tsit5(), 1e-10, 1e-18),
                                      ("Kvaerno5", diffrax.Kvaerno5(), 1e-10, 1e-18),
                                      ("Kvaerno5", diffrax.Kvaerno5(), 1e-8, 1e-16)):
        c, cs = compiled(segment_run(solver, rtol, atol, tf, b0=2.0), x0, a1)
        t0 = time.perf_counter()
        r = jax.block_until_ready(c(x0, a1))
        ts = [time.perf_counter() - t0]
        X, n, nr, ok = (np.asarray(v) for v in r)
        for _ in range(2 if ok else 0):  # a failed solve is timed once
            t0 = time.perf_counter()
            r = jax.block_until_ready(c(x0, a1))
            ts.append(time.perf_counter() - t0)
        ex, exi = rel_errors(X, ref)
        state = "" if ok else f", FAILED (max_steps {MAX_STEPS} reached in a segment)"
        print(f"  {sname} {rtol:.0e}/{atol:.0e}, segments: {min(ts) * 1e3:.1f} ms best of "
              f"{len(ts)}, jit {cs:.1f} s, {int(n)} steps ({int(nr)} rejected){state}, "
              f"err x {ex:.1e} xi {exi:.1e}")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--rounds", type=int, default=11)
    ap.add_argument("--runs", type=int, default=200)
    ap.add_argument("--batch-repeat", type=int, default=3)
    ap.add_argument("--no-batch", action="store_true")
    ap.add_argument("--stiff", action="store_true", help="also Kvaerno5 on the Nussbaum flip")
    args = ap.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    print(f"load average before: {os.getloadavg()}")
    print(f"jax {jax.__version__}, diffrax {diffrax.__version__}, {jax.devices()}, "
          f"x64 {jax.config.jax_enable_x64}; XLA_FLAGS={os.environ['XLA_FLAGS']}; "
          f"CPUs {sorted(os.sched_getaffinity(0)) if hasattr(os, 'sched_getaffinity') else '?'}")
    tf = P.TF
    loop = P.section5_loops(which=("Theorem2",))["Theorem2"]
    ref_x, _ = B.hand_simulate(tf, 1e-12, 1e-20, "LSODA")  # the yardstick, not timed
    med, base, libd = single(args, tf, ref_x, loop)
    if not args.no_batch:
        batch(args, tf, ref_x, med, base, libd)
    if args.stiff:
        stiff(args, tf)
    print(f"load average after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
