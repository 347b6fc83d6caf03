"""Benchmark (a): Section V, Theorem 2, 10 s -- the library against hand-written scipy.

The candidates of the compiled-integration issue that install here: the
hand-written loop on ``solve_ivp`` (LSODA) and ``odeint``, bare CasADi CVODES,
the three back ends, and the native back end's compiled call alone (its floor).

Both integrate the same closed loop (wing rock + Theorem 2, the paper's
settings) with the same segments (a restart at every jump of sgn(sin 3t)).
The hand-written version codes the n = 2 design by hand (see
tests/test_design.py for its derivation) and only integrates (LSODA), with
and without ``dense_output``. The library runs on both back ends: scipy
(LSODA, Python right-hand side) and sundials (CVODES on the fused graph,
compiled). Interleaved repeats, best of each; "error" is the relative error of
x(10) (largest of the two components) and of xi(10) against a hand-written run
at rtol 1e-12, atol 1e-20. Prints the load average; asserts nothing about time.

    python benchmarks/bench_simulate.py [--repeat 7] [--designs]

``--designs`` adds the higher-order checks of the design: n = 3 with a sin
regressor (Theorem 2, switching theta, 4 s) and n = 4 (Theorem 1 with mu_max,
8 s, tests/test_remedies.py), both back ends interleaved.
"""

import argparse
import math
import os
import time

# one BLAS thread: LSODA's LAPACK calls otherwise leave a spinning OpenBLAS thread on the
# other core, which doubled the hand-written baseline's time here (31 ms against 18 ms)
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
from scipy.integrate import solve_ivp  # noqa: E402

import adaptivebook as ab  # noqa: E402
from adaptivebook.model.signals import merged_breakpoints  # noqa: E402

P = ab.paper
K1 = K2 = 1.0
LAM, DELTA, EPS, G = P.LAM, P.DELTA, P.EPS_PSI, P.GAMMA
C = -(K1 + LAM + DELTA + 1 / (2 * EPS))


def hand_rhs(t, X):
    """Wing rock (x1, x2) + Theorem 2 (theta_hat1, theta_hat2, xi), written out."""
    x1, x2, th1, th2, xi = X
    sq = math.copysign(1.0, math.sin(3 * t)) if math.sin(3 * t) != 0 else 0.0
    theta1, theta2 = P.THETA_NOMINAL[0] * (1 + 0.02 * sq), P.THETA_NOMINAL[1] * (1 + 0.02 * sq)
    b = -2.0 + 0.2 * sq * math.cos(t)
    mu = math.exp(LAM * t)
    z2 = x2 - C * x1
    pb1 = 1 + th1 + C * (th2 - C)
    pb2 = th2 - C
    kappa = K2 + LAM + 0.5 * (DELTA * (2 + C * C + 1) + 1 / EPS + EPS * (pb1 * pb1 + pb2 * pb2))
    ubar = kappa * z2
    u = math.sin(xi) * math.exp(xi * xi) * ubar
    m2 = mu * mu * z2
    return [x2, theta1 * x1 + theta2 * x2 + b * u, G * m2 * x1, G * m2 * x2, m2 * ubar]


def hand_simulate(tf, rtol, atol, method, dense=True):
    cuts = [0.0] + merged_breakpoints([P.THETA, P.B], 0.0, tf) + [tf]
    X = np.array([*P.X0, 0.0, 0.0, 0.0])
    nfev = 0
    for ta, tb in zip(cuts[:-1], cuts[1:]):
        sol = solve_ivp(hand_rhs, (ta, tb), X, method=method, rtol=rtol, atol=atol,
                        dense_output=dense)
        nfev += sol.nfev
        X = sol.y[:, -1]
    return X, nfev


#: the two rows every candidate script times itself against
BASELINE = "hand-written solve_ivp LSODA 1e-8/1e-16 (baseline)"
LIBRARY = "ab.simulate(loop, tf=10, x0=P.X0), library default"


def baseline_and_library(tf, loop):
    """``{BASELINE: ..., LIBRARY: ...}``: the hand-written baseline and ``simulate``'s default
    on ``loop``, as functions to time beside a candidate."""
    return {BASELINE: lambda: hand_simulate(tf, 1e-8, 1e-16, "LSODA", dense=False),
            LIBRARY: lambda: ab.simulate(loop, tf=tf, x0=P.X0)}


def rel_errors(x, ref):
    """Relative errors of x(tf) (the larger of its two entries) and of xi(tf) (entry 4)."""
    x, ref = np.asarray(x), np.asarray(ref)
    return (float(np.max(np.abs(x[:2] - ref[:2]) / np.abs(ref[:2]))),
            float(abs(x[4] - ref[4]) / abs(ref[4])))


def yardsticks(tf):
    """``(loop, ref_x, fine_x, rows)`` of a candidate script: the Section V Theorem 2 loop,
    the yardstick (hand-written LSODA 1e-12/1e-20, not timed), its own error's reference
    (1e-13/1e-22) and :func:`baseline_and_library`'s rows."""
    loop = P.section5_loops(which=("Theorem2",))["Theorem2"]
    ref_x, _ = hand_simulate(tf, 1e-12, 1e-20, "LSODA")
    fine_x, _ = hand_simulate(tf, 1e-13, 1e-22, "LSODA")
    return loop, ref_x, fine_x, baseline_and_library(tf, loop)


def print_yardstick(ref_x, fine_x, backend) -> None:
    """The closing lines of a candidate script: how far the yardstick is from LSODA at
    1e-13/1e-22, the library's default back end, the load."""
    ey, eyi = rel_errors(ref_x, fine_x)
    print(f"x*, xi*: errors against hand_simulate LSODA 1e-13/1e-22, which differs from the "
          f"yardstick by {ey:.1e} (x) and {eyi:.1e} (xi): errors below these are the "
          "yardstick's")
    print(f"library default back end: {backend}")
    print(f"load average after: {os.getloadavg()}")


def interleaved(fns, rounds, ready=None):
    """Every function of ``fns`` once a round, ``rounds`` rounds after one warm call each:
    ``(outputs, best s, median s)`` by name. ``ready(name, out)`` waits for a result that
    is computed asynchronously (a JAX array) inside the timing."""
    import statistics

    out = {k: fn() for k, fn in fns.items()}
    times = {k: [] for k in fns}
    for _ in range(rounds):
        for k, fn in fns.items():
            t0 = time.perf_counter()
            r = fn()
            out[k] = r if ready is None else ready(k, r)
            times[k].append(time.perf_counter() - t0)
    return (out, {k: min(v) for k, v in times.items()},
            {k: statistics.median(v) for k, v in times.items()})


FLOOR = "floor: bare CVODES, 1 call per segment, no samples (1e-8/1e-16)"
NATIVE_FLOOR = "floor: native C, one call, segment ends only (1e-10/1e-18)"
#: the issue's "plain C Dormand-Prince 5(4), 1e-9/1e-18" on the generated graph: loop states
#: and the total-variation rows only (no dissipation integrals), segment ends only
NATIVE_BARE = "floor: native C, no dissipation integrals, segment ends (1e-9/1e-18)"


def hand_odeint(tf, rtol, atol):
    """The hand-written loop on scipy's odeint (LSODA in Fortran), segment by segment."""
    from scipy.integrate import odeint

    cuts = [0.0] + merged_breakpoints([P.THETA, P.B], 0.0, tf) + [tf]
    X = np.array([*P.X0, 0.0, 0.0, 0.0])
    nfev = 0
    for ta, tb in zip(cuts[:-1], cuts[1:]):
        ys, info = odeint(hand_rhs, X, [ta, tb], rtol=rtol, atol=atol, tfirst=True,
                          full_output=True, mxstep=100_000)
        nfev += int(info["nfe"][-1])
        X = ys[-1]
    return X, nfev


def native_floor(loop, tf, rtol, atol, quad=True):
    """The native back end's compiled call alone: every segment in one call, no samples.

    The same generated C and Dormand-Prince driver ``simulate`` uses, with only the
    segment ends as outputs (no uniform grid, no peak refinement, no outputs, no checks).
    """
    from adaptivebook.integration import native
    from adaptivebook.sim.fused import FusedLoop

    fused = FusedLoop(loop, {})
    cuts = [0.0] + merged_breakpoints([P.THETA, P.B], 0.0, tf) + [tf]
    if not quad:
        fused = FusedLoop(loop, {}, quadratures=False)
    d = native.design(fused, cuts[0], cuts[1], quad)
    X0 = np.concatenate([ab.simulate(loop, tf=0.1, x0=P.X0).states[:, 0], [0.0, 0.0][:d.nq]])
    pars = d.numbers(fused, cuts)
    ends = (np.asarray(cuts[1:], float), np.ones(len(cuts) - 1, np.intc))  # one a segment

    def run():
        Y, _, st = d.call([(X0, cuts, pars, ends)], rtol, atol, native.MAX_STEPS)[0]
        return Y[-1, :d.nx], int(st[:, 0].sum())
    return run


def bare_cvodes(loop, tf, rtol, atol):
    """The integration alone on CVODES: one integrator call per segment, its end state only.

    The same fused graph and CasADi integrator the sundials back end uses, without
    the uniform samples (so no extra restarts), the dissipation states, the peak
    refinement, the outputs and simulate's checks: what the compiled path cannot go
    below with CasADi's CVODES.
    """
    from adaptivebook.integration import sundials as S

    seen, integrate = [], S.integrate

    def spy(fused, *a, **k):  # the fused loop graph the back end integrates
        seen.append(fused)
        return integrate(fused, *a, **k)
    S.integrate = spy
    try:
        res = ab.simulate(loop, tf=tf, x0=P.X0, backend="sundials", quadratures=False)
    finally:
        S.integrate = integrate
    fused = seen[0]
    cuts = [0.0] + merged_breakpoints([P.THETA, P.B], 0.0, tf) + [tf]
    d = S._design(fused, cuts[0], cuts[1], False)
    okey, opts = S._options(rtol, atol, np.inf, 10_000)
    F = d.piece(1, okey, opts)
    X0 = res.states[:, 0].copy()
    nums = d.numbers(fused, cuts)

    def run():
        X, nfev = X0.copy(), 0
        for (a, b), p in zip(zip(cuts[:-1], cuts[1:]), nums):
            xf, _, n, _ = F(X, np.concatenate([[a, b - a], p]), "floor")
            X, nfev = xf[:, -1], nfev + n
        return np.concatenate([X, [0.0]]), nfev  # (x, theta_hat, xi) then a pad
    return run


def step_floor(steps=3000):
    """CasADi's CVODES cost per step on a 7-state linear ODE (nothing to evaluate)."""
    import casadi as ca

    x, t = ca.SX.sym("x", 7), ca.SX.sym("t")
    A = -np.eye(7) + 0.1 * np.random.default_rng(0).standard_normal((7, 7))
    ode = ca.mtimes(ca.DM(A), x) + ca.vertcat(*[ca.sin(20 * t + i) for i in range(7)])
    F = ca.integrator("F", "cvodes", {"x": x, "t": t, "ode": ode}, 0.0, [10.0],
                      {"reltol": 1e-8, "abstol": 1e-12, "max_num_steps": 100_000})
    F(x0=np.ones(7))
    best = math.inf
    for _ in range(5):
        t0 = time.perf_counter()
        F(x0=np.ones(7))
        best = min(best, time.perf_counter() - t0)
    return best / F.stats()["nsteps"], F.stats()["nsteps"]


def designs(repeat):
    """n = 3 with sin(x3), n = 4: both back ends, interleaved, best of ``repeat``."""
    import sympy as sp

    x1, x2, x3, x4 = sp.symbols("x1:5")
    s3 = ab.StrictFeedback([x1, x2, x3], [[0], [0], [sp.sin(x3)]])
    th = ab.Switching([0.8], relative=0.2, omega=3.0)
    c3 = ab.theorem2_controller(s3, lam=0.5, delta=th.radius() * 1.05, k=1.0, Gamma=0.5)
    l3 = ab.closed_loop(s3.plant(theta=th, b=ab.wingrock_b(offset=-1.5, amplitude=0.3),
                                 name="plant"), c3)
    s4 = ab.StrictFeedback([x1, x2, x3, x4], [[x1**2], [0], [0], [0]])
    c4 = ab.theorem1_controller(s4, lam=0.5, delta=0.0, k=1, Gamma=0.5, rho_hat0=0.5,
                                mu_max=1.5)
    l4 = ab.closed_loop(s4.plant(theta=[0.5], b=1.5), c4)
    cases = {"n = 3, sin(x3), Theorem 2, 4 s": (l3, 4.0, [0.3, -0.2, 0.1]),
             "n = 4, x1^2, Theorem 1 with mu_max, 8 s": (l4, 8.0, [0.5, 0.0, 0.0, 0.0])}
    print(f"\nhigher orders, best of {repeat} interleaved (load {os.getloadavg()[0]:.1f}):")
    print(f"{'case':44s} {'scipy (s)':>10s} {'sundials (s)':>13s} {'ratio':>7s} "
          f"{'|x(tf)| rel. diff':>18s}")
    for label, (loop, tf, x0) in cases.items():
        best, out = {}, {}
        for backend in ("scipy", "sundials"):  # warm: designs and integrators built
            ab.simulate(loop, tf=tf, x0=x0, backend=backend)
        for _ in range(repeat):
            for backend in ("scipy", "sundials"):
                t0 = time.perf_counter()
                out[backend] = ab.simulate(loop, tf=tf, x0=x0, backend=backend)
                best[backend] = min(best.get(backend, math.inf), time.perf_counter() - t0)
        xa, xb = (ab.analysis.state_norm(out[b])[-1] for b in ("scipy", "sundials"))
        print(f"{label:44s} {best['scipy']:10.4f} {best['sundials']:13.4f} "
              f"{best['sundials'] / best['scipy']:7.2f} {abs(xb - xa) / xa:18.1e}")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--designs", action="store_true", help="also n = 3 (sin) and n = 4")
    args = ap.parse_args()
    print(f"load average before: {os.getloadavg()}")
    tf, method = P.TF, "LSODA"
    t0 = time.perf_counter()
    loop = P.section5_loops(which=("Theorem2",))["Theorem2"]
    setup = time.perf_counter() - t0
    t0 = time.perf_counter()
    ab.simulate(loop, tf=tf, x0=P.X0, backend="sundials")
    build = time.perf_counter() - t0
    ref_x, _ = hand_simulate(tf, 1e-12, 1e-20, method)  # accuracy reference, not timed
    lib = {
        "simulate() as shipped (auto: native, the law's rtol 3e-10, atol 1e-18)": dict(),
        "sundials back end, its defaults (rtol 1e-11, atol 1e-18)": dict(backend="sundials"),
        "scipy back end, its defaults (rtol 1e-9, atol 1e-14)": dict(backend="scipy"),
        "scipy back end, rtol 1e-8, atol 1e-16": dict(backend="scipy", rtol=1e-8, atol=1e-16),
        "sundials back end, rtol 1e-8, atol 1e-16": dict(backend="sundials", rtol=1e-8,
                                                         atol=1e-16),
        "sundials back end, rtol 1e-10, atol 1e-18": dict(backend="sundials", rtol=1e-10,
                                                          atol=1e-18),
        "sundials, 1e-8/1e-16, no quadratures, 11 samples": dict(
            backend="sundials", rtol=1e-8, atol=1e-16, quadratures=False, n_points=11),
    }
    ref_label = "hand-written scipy (rtol 1e-8, atol 1e-16), no dense output"
    fns = {ref_label: lambda: hand_simulate(tf, 1e-8, 1e-16, method, dense=False),
           "hand-written scipy (rtol 1e-8, atol 1e-16), dense output":
               lambda: hand_simulate(tf, 1e-8, 1e-16, method, dense=True),
           # the hand-written run at the accuracy of the shipped default (x(10) ~5e-6)
           "hand-written scipy (rtol 1e-10, atol 1e-18), no dense output":
               lambda: hand_simulate(tf, 1e-10, 1e-18, method, dense=False),
           "hand-written scipy (rtol 1e-11, atol 1e-18), no dense output":
               lambda: hand_simulate(tf, 1e-11, 1e-18, method, dense=False),
           "hand-written scipy odeint (rtol 1e-11, atol 1e-18)":
               lambda: hand_odeint(tf, 1e-11, 1e-18)}
    for label, kw in lib.items():
        fns[label] = lambda kw=kw: ab.simulate(loop, tf=tf, x0=P.X0, **kw)
    fns[FLOOR] = bare_cvodes(loop, tf, 1e-8, 1e-16)
    fns[NATIVE_FLOOR] = native_floor(loop, tf, 1e-10, 1e-18)
    fns[NATIVE_BARE] = native_floor(loop, tf, 1e-9, 1e-18, quad=False)
    # interleaved repeats, best of each: a busy machine slows all variants alike
    best = {k: float("inf") for k in fns}
    out = {}
    for _ in range(args.repeat):
        for label, fn in fns.items():
            t0 = time.perf_counter()
            out[label] = fn()
            best[label] = min(best[label], time.perf_counter() - t0)
    t_hand = best[ref_label]

    def err(x):
        return (float(np.max(np.abs(x[:2] - ref_x[:2]) / np.abs(ref_x[:2]))),
                float(abs(x[4] - ref_x[4]) / abs(ref_x[4])))

    print(f"load average after: {os.getloadavg()}")
    print(f"Section V, Theorem 2, tf = {tf:g} s, a restart at every jump")
    print(f"design graph + loop construction: {setup:.3f} s (once); first sundials run "
          f"(builds the 10 segment integrators): {build:.3f} s")
    print(f"default back end: {ab.simulate(loop, tf=1.0, x0=P.X0).backend}")
    print("error: relative error of x(tf) and xi(tf) against a hand-written run at rtol 1e-12")
    print(f"{'variant':62s} {'time (s)':>9s} {'RHS calls':>10s} {'ratio':>7s} "
          f"{'err x':>9s} {'err xi':>9s}")
    for label in fns:
        r = out[label]
        if isinstance(r, tuple):
            x, nfev = r
        else:
            x, nfev = r.states[:, -1], r.nfev
        ex, exi = err(x)
        print(f"{label:62s} {best[label]:9.4f} {nfev:10d} {best[label] / t_hand:7.2f} "
              f"{ex:9.1e} {exi:9.1e}")
    per_step, nsteps = step_floor()
    print(f"CasADi's CVODES per step on a 7-state linear ODE: {per_step * 1e6:.2f} us "
          f"({nsteps} steps); the floor above took {out[FLOOR][1]} calls")
    back_to_back(loop, tf, args.repeat)
    if args.designs:
        designs(args.repeat)


def back_to_back(loop, tf, repeat, calls=5):
    """The default and the baseline called ``calls`` times in a row (as a sweep or a study
    calls them), best mean of ``repeat`` rounds, interleaved: the table above runs every
    variant once per round, after the others, with cold caches."""
    fns = {"hand-written baseline (LSODA 1e-8/1e-16)":
               lambda: hand_simulate(tf, 1e-8, 1e-16, "LSODA", dense=False),
           "simulate() as shipped": lambda: ab.simulate(loop, tf=tf, x0=P.X0)}
    best = {k: math.inf for k in fns}
    for _ in range(repeat):
        for label, fn in fns.items():
            t0 = time.perf_counter()
            for _ in range(calls):
                fn()
            best[label] = min(best[label], (time.perf_counter() - t0) / calls)
    base = best["hand-written baseline (LSODA 1e-8/1e-16)"]
    print(f"\n{calls} calls in a row, best mean of {repeat} (load {os.getloadavg()[0]:.2f}):")
    for label, t in best.items():
        print(f"{label:62s} {t * 1e3:7.2f} ms {t / base:7.2f}")


if __name__ == "__main__":
    main()
