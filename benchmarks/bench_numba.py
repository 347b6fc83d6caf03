"""Benchmark: numba on the Section V loop of bench_simulate.py, two ways.

A candidate of the compiled-integration issue that is not a project dependency:
``bench_simulate.hand_rhs`` (wing rock + Theorem 2, Section V, 10 s) compiled by numba,

* ``rhs_nb`` handed to scipy's ``solve_ivp`` (LSODA, DOP853), segment by segment as in
  ``hand_simulate`` (the cuts ``merged_breakpoints([P.THETA, P.B], 0, tf)``, the sign
  sgn(sin 3t) taken from t as in ``hand_rhs``): the path a researcher takes, only the
  right-hand side compiled;
* ``dp54_segments``: the whole run in one numba-compiled call, an explicit Dormand-Prince
  5(4) written for this script (FSAL, local extrapolation, error per component against
  ``atol + rtol max(|y|, |y_new|)`` in the RMS norm, step factor ``0.9 err^(-1/5)`` in
  [0.2, 5], no growth right after a rejection, a NaN or inf error rejects the step,
  the textbook starting step at every segment), the sign of each segment held over it
  (its value at the midpoint), at 1e-9/1e-18 and 1e-10/1e-18.

"error" is the relative error of x(10) (largest of the two components) and of xi(10)
against ``hand_simulate(tf, 1e-12, 1e-20, "LSODA")``, the yardstick of the benchmark
table; "x*, xi*" the same against ``hand_simulate(tf, 1e-13, 1e-22, "LSODA")``, with
the yardstick's own error printed (about 5e-8 in x(10), 1e-11 in xi(10) when written:
errors below it in the first columns are the yardstick's). Compile times (the first
call of each compiled function) are printed once. Times:
interleaved rounds (best and median) of every variant, the baseline ``hand_simulate(tf,
1e-8, 1e-16, "LSODA", dense=False)`` and the library's default ``ab.simulate(loop,
tf=10, x0=P.X0)`` in the same process, pinned to one CPU, ``NUMBA_NUM_THREADS=1``.

numba is not a dependency of the project: install it apart from wheels, e.g. ``pip
install --target DIR numba``, delete the numpy it pulls into DIR (the script says when
numpy comes from DIR), and run with ``PYTHONPATH=DIR`` (the script exits with a message
when numba is missing).

    python benchmarks/bench_numba.py [--rounds 11]

Prints the load average before and after; asserts nothing about time.
"""

import argparse
import math
import os
import sys
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "1")
try:
    import numba
    from numba import njit
except ImportError as exc:  # not a project dependency
    sys.exit(f"bench_numba: needs numba ({exc}); install it apart, e.g. "
             "`pip install --target DIR numba` (then delete DIR/numpy*), and run with "
             "PYTHONPATH=DIR")

import numpy as np  # noqa: E402
import scipy  # noqa: E402
from scipy.integrate import solve_ivp  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import bench_simulate as B  # noqa: E402
from bench_simulate import DELTA, EPS, K2, LAM, C, G, P, interleaved, rel_errors  # noqa: E402

from adaptivebook.model.signals import merged_breakpoints  # noqa: E402

TH1, TH2 = (float(v) for v in P.THETA_NOMINAL)
MAX_STEPS = 200_000


@njit(cache=False)
def _field(t, X, sq, F):
    """``hand_rhs`` with the sign ``sq`` given, into F."""
    x1, x2, th1, th2, xi = X[0], X[1], X[2], X[3], X[4]
    theta1, theta2 = TH1 * (1 + 0.02 * sq), TH2 * (1 + 0.02 * sq)
    b = -2.0 + 0.2 * sq * math.cos(t)
    mu = math.exp(LAM * t)
    z2 = x2 - C * x1
    pb1 = 1 + th1 + C * (th2 - C)
    pb2 = th2 - C
    kappa = K2 + LAM + 0.5 * (DELTA * (2 + C * C + 1) + 1 / EPS + EPS * (pb1 * pb1 + pb2 * pb2))
    ubar = kappa * z2
    u = math.sin(xi) * math.exp(xi * xi) * ubar
    m2 = mu * mu * z2
    F[0] = x2
    F[1] = theta1 * x1 + theta2 * x2 + b * u
    F[2] = G * m2 * x1
    F[3] = G * m2 * x2
    F[4] = m2 * ubar


@njit(cache=False)
def rhs_nb(t, X):
    """``hand_rhs`` compiled: the sign sgn(sin 3t) from t, a new array returned."""
    s = math.sin(3 * t)
    sq = math.copysign(1.0, s) if s != 0 else 0.0
    F = np.empty(5)
    _field(t, X, sq, F)
    return F


def ivp_segments(fun, tf, rtol, atol, method):
    """``hand_simulate`` with the right-hand side ``fun`` and no dense output."""
    cuts = [0.0] + merged_breakpoints([P.THETA, P.B], 0.0, tf) + [tf]
    X = np.array([*P.X0, 0.0, 0.0, 0.0])
    nfev = 0
    for ta, tb in zip(cuts[:-1], cuts[1:]):
        sol = solve_ivp(fun, (ta, tb), X, method=method, rtol=rtol, atol=atol)
        if sol.status != 0:
            raise RuntimeError(f"solve_ivp {method}: {sol.message}")
        nfev += sol.nfev
        X = sol.y[:, -1]
    return X, nfev


# Dormand-Prince 5(4): nodes, stages, the 5th-order weights (the last stage row) and
# the difference of the 5th- and 4th-order weights (the error estimate)
DP_C = (0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0, 1.0)
DP_A = ((),
        (1 / 5,),
        (3 / 40, 9 / 40),
        (44 / 45, -56 / 15, 32 / 9),
        (19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729),
        (9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656),
        (35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84))
DP_E = (71 / 57600, 0.0, -71 / 16695, 71 / 1920, -17253 / 339200, 22 / 525, -1 / 40)


def _tables():
    A = np.zeros((7, 7))
    for i, row in enumerate(DP_A):
        A[i, :len(row)] = row
    return np.array(DP_C), A, np.array(DP_E)


@njit(cache=False)
def _rms(v, y, z, rtol, atol):
    s = 0.0
    for i in range(v.size):
        w = v[i] / (atol + rtol * max(abs(y[i]), abs(z[i])))
        s += w * w
    return math.sqrt(s / v.size)


@njit(cache=False)
def _start_step(t, y, f, sq, rtol, atol, hmax, tmp, f1):
    """The textbook starting step of an explicit method of order 5 (one Euler trial)."""
    d0 = _rms(y, y, y, rtol, atol)
    d1 = _rms(f, y, y, rtol, atol)
    h0 = 1e-6 if d0 < 1e-5 or d1 < 1e-5 else 0.01 * d0 / d1
    h0 = min(h0, hmax)
    for i in range(y.size):
        tmp[i] = y[i] + h0 * f[i]
    _field(t + h0, tmp, sq, f1)
    for i in range(y.size):
        tmp[i] = f1[i] - f[i]
    d2 = _rms(tmp, y, y, rtol, atol) / h0
    dm = max(d1, d2)
    h1 = max(1e-6, h0 * 1e-3) if dm <= 1e-15 else (0.01 / dm) ** (1 / 5)
    return min(100 * h0, h1, hmax)


@njit(cache=False)
def dp54_segments(cuts, signs, X0, rtol, atol, cn, A, E, max_steps):
    """Every segment in one call: (X(tf), accepted steps, rejected steps, RHS calls, ok)."""
    n = X0.size
    y, ynew, tmp, err = X0.copy(), np.empty(n), np.empty(n), np.empty(n)
    K = np.empty((7, n))
    steps = rejected = nfev = 0
    for s in range(cuts.size - 1):
        t, tb, sq = cuts[s], cuts[s + 1], signs[s]
        _field(t, y, sq, K[0])
        nfev += 1
        h = _start_step(t, y, K[0], sq, rtol, atol, tb - t, tmp, K[1])
        nfev += 1
        after_reject = False
        while t < tb:
            if steps + rejected >= max_steps:
                return y, steps, rejected, nfev, False
            last = t + h >= tb - 1e-14 * abs(tb)
            if last:
                h = tb - t
            for i in range(1, 7):
                for j in range(n):
                    acc = 0.0
                    for m in range(i):
                        acc += A[i, m] * K[m, j]
                    tmp[j] = y[j] + h * acc
                _field(t + cn[i] * h, tmp, sq, K[i])
            nfev += 6
            for j in range(n):  # the 7th stage's argument is the 5th-order solution
                ynew[j] = tmp[j]
                acc = 0.0
                for m in range(7):
                    acc += E[m] * K[m, j]
                err[j] = h * acc
            e = _rms(err, y, ynew, rtol, atol)
            if not math.isfinite(e):  # the trial step overflowed: reject, shrink
                rejected += 1
                h *= 0.2
                after_reject = True
                continue
            fac = 0.9 * e ** (-0.2) if e > 0 else 5.0
            if e <= 1.0:
                steps += 1
                t = tb if last else t + h
                for j in range(n):
                    y[j] = ynew[j]
                    K[0, j] = K[6, j]  # first same as last
                h *= min(1.0 if after_reject else 5.0, max(0.2, fac))
                after_reject = False
            else:
                rejected += 1
                h *= max(0.2, fac)
                after_reject = True
    return y, steps, rejected, nfev, True


def dp54_run(tf, rtol, atol):
    """fn() -> (X(tf), steps, rejected, RHS calls): one compiled call, every segment."""
    cuts = np.array([0.0] + merged_breakpoints([P.THETA, P.B], 0.0, tf) + [tf])
    signs = np.sign(np.sin(3 * (cuts[:-1] + cuts[1:]) / 2))
    X0 = np.array([*P.X0, 0.0, 0.0, 0.0])
    cn, A, E = _tables()

    def fn():
        X, n, nr, nf, ok = dp54_segments(cuts, signs, X0, rtol, atol, cn, A, E, MAX_STEPS)
        if not ok:
            raise RuntimeError(f"dp54_segments: {MAX_STEPS} steps reached ({rtol:g}/{atol:g})")
        return X, n, nr, nf
    return fn


def check_tables():
    """The order conditions of the tableau (orders 5 and 4); rhs_nb = hand_rhs (exit if not)."""
    cn, A, E = _tables()
    b, bhat = A[6], A[6] - E
    if np.max(np.abs(A.sum(axis=1) - cn)) > 1e-15:
        sys.exit("bench_numba: Dormand-Prince rows do not sum to the nodes")
    c, Ac = cn, A @ cn
    trees = [  # the order conditions of the trees up to order 5: (order, weights, value)
        (1, np.ones(7), 1), (2, c, 1 / 2), (3, c**2, 1 / 3), (3, Ac, 1 / 6),
        (4, c**3, 1 / 4), (4, c * Ac, 1 / 8), (4, A @ c**2, 1 / 12), (4, A @ Ac, 1 / 24),
        (5, c**4, 1 / 5), (5, c**2 * Ac, 1 / 10), (5, c * (A @ c**2), 1 / 15),
        (5, c * (A @ Ac), 1 / 30), (5, Ac**2, 1 / 20), (5, A @ c**3, 1 / 20),
        (5, A @ (c * Ac), 1 / 40), (5, A @ A @ c**2, 1 / 60), (5, A @ A @ Ac, 1 / 120)]
    for order, w, v in trees:
        for name, weights, p in (("5th", b, 5), ("4th", bhat, 4)):
            if order <= p and abs(weights @ w - v) > 1e-14:
                sys.exit(f"bench_numba: the {name}-order Dormand-Prince weights fail an "
                         f"order-{order} condition ({weights @ w} != {v})")
    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(20):
        t = rng.uniform(0, 10)
        X = np.concatenate([rng.uniform(-2, 2, 2), rng.uniform(-40, 5, 2),
                            rng.uniform(-1.5, 1.5, 1)])
        F, Fh = rhs_nb(t, X), np.array(B.hand_rhs(t, X))
        worst = max(worst, float(np.max(np.abs(F - Fh)) / np.max(np.abs(Fh))))
    if worst > 1e-13:
        sys.exit(f"bench_numba: rhs_nb differs from hand_rhs ({worst:.1e})")
    return worst




def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--rounds", type=int, default=11)
    args = ap.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    print(f"load average before: {os.getloadavg()}")
    top = os.path.dirname(os.path.dirname(numba.__file__))
    print(f"numba {numba.__version__} ({top}), numpy {np.__version__} "
          f"({os.path.dirname(np.__file__)}), scipy {scipy.__version__}; "
          f"NUMBA_NUM_THREADS={os.environ['NUMBA_NUM_THREADS']}")
    if os.path.dirname(os.path.dirname(np.__file__)) == top != os.path.dirname(
            os.path.dirname(scipy.__file__)):
        print("  note: numpy comes from numba's folder, scipy does not: delete the numpy "
              "pip put beside numba so that scipy's own numpy is used")
    X0 = np.array([*P.X0, 0.0, 0.0, 0.0])
    t0 = time.perf_counter()
    rhs_nb(0.5, X0)
    compile_rhs = time.perf_counter() - t0
    t0 = time.perf_counter()
    dp54_run(1.0, 1e-6, 1e-12)()
    compile_dp = time.perf_counter() - t0  # _field is compiled already (for rhs_nb)
    worst = check_tables()
    print(f"compile (first call): rhs_nb {compile_rhs:.2f} s (with _field); dp54_segments "
          f"{compile_dp:.2f} s more; rhs_nb vs hand_rhs {worst:.1e} (relative)")
    tf = P.TF
    loop, ref_x, fine_x, fns = B.yardsticks(tf)
    base, libd = B.BASELINE, B.LIBRARY
    for method, rtol, atol in (("LSODA", 1e-8, 1e-16), ("LSODA", 1e-11, 1e-18),
                               ("DOP853", 1e-9, 1e-18), ("DOP853", 1e-10, 1e-18)):
        tol = f"{rtol:.0e}/{atol:.0e}".replace("e-0", "e-")
        fns[f"numba rhs + solve_ivp {method} {tol}"] = (
            lambda m=method, r=rtol, a=atol: ivp_segments(rhs_nb, tf, r, a, m))
    for rtol, atol in ((1e-9, 1e-18), (1e-10, 1e-18)):
        tol = f"{rtol:.0e}/{atol:.0e}".replace("e-0", "e-")
        fns[f"numba Dormand-Prince 5(4), one call, {tol}"] = dp54_run(tf, rtol, atol)
    out, best, med = interleaved(fns, args.rounds)  # warm first: the library builds its C
    print(f"\nSection V, Theorem 2, tf = {tf:g} s; {args.rounds} interleaved rounds, one CPU; "
          "error against hand_simulate LSODA 1e-12/1e-20")
    print(f"{'variant':52s} {'best ms':>8s} {'med ms':>8s} {'/base':>6s} {'/lib':>6s} "
          f"{'steps':>12s} {'RHS':>6s} {'err x':>8s} {'err xi':>8s} {'x*':>8s} {'xi*':>8s}")
    for k in fns:
        r = out[k]
        if k == libd:
            x, steps, nf = r.states[:, -1], "", r.nfev
        elif len(r) == 2:
            (x, nf), steps = r, ""
        else:
            x, n, nr, nf = r
            steps = f"{n}/{nr}r"
        ex, exi = rel_errors(x, ref_x)
        fx, fxi = rel_errors(x, fine_x)
        print(f"{k:52s} {best[k] * 1e3:8.3f} {med[k] * 1e3:8.3f} {med[k] / med[base]:6.3f} "
              f"{med[k] / med[libd]:6.3f} {steps:>12s} {nf:6d} {ex:8.1e} {exi:8.1e} "
              f"{fx:8.1e} {fxi:8.1e}")
    print("ratios are of medians; steps: accepted/rejected (r); RHS: right-hand-side calls")
    B.print_yardstick(ref_x, fine_x, out[libd].backend)


if __name__ == "__main__":
    main()
