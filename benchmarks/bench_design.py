"""Benchmark (b): the design engine for n = 1..7, three regressor families, q = 2.

  linear     phi_i = [x_i, x_1]
  quadratic  phi_i = [x_i^2, x_1 x_i]
  sin        phi_i = [sin x_i, x_1 x_i]

For each (family, n), in its own process with a time limit: the time to build the
design graph (structural factorization, every constant an input), its size
(instructions), one evaluation through buffers (interpreted) and, where a C
compiler exists and n <= --compile-max, compiled; and kappa at a reference point
(x = 0.1 (1, ..., 1), theta_hat = 0, mu = 1, unit gains, lambda = 0.5, Gamma = I)
for delta = 0.4 and 0.04: the paper's nonlinear damping compounds with n. Prints,
asserts nothing.

    python benchmarks/bench_design.py [--nmax 7] [--limit 120] [--compile-max 5]

``--tracking``: the tracking laws' graphs instead (the same recursion with the reference
y_r, y_r', ..., a frozen mu and the laws' damping), linear family, n = 2..nmax (default 5):
for each kind the build time of its two graphs (step and outputs; best of 3, each on a
fresh system) and their sizes (instructions).

    python benchmarks/bench_design.py --tracking [--nmax 5]
"""

import argparse
import json
import subprocess
import sys

CHILD = r"""
import json, os, sys, tempfile, time
import numpy as np
import sympy as sp
import adaptivebook as ab
from adaptivebook import engine
from adaptivebook.synthesis.design import design_graph
family, n, compile_max = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
xs = sp.symbols(f"x1:{n + 1}")
phi = {"linear": lambda: [[xs[i], xs[0]] for i in range(n)],
       "quadratic": lambda: [[xs[i] ** 2, xs[i] * xs[0]] for i in range(n)],
       "sin": lambda: [[sp.sin(xs[i]), xs[i] * xs[0]] for i in range(n)]}[family]()
system = ab.StrictFeedback(xs, phi)
t0 = time.perf_counter()
g = design_graph(system)
build = time.perf_counter() - t0
f = g.function
v = np.concatenate([np.full(n, 0.1), [0.0, 0.0], [1.0], np.ones(n), [0.5, 0.4, 1.0],
                    np.eye(2).ravel()])
def per_call(fn, reps=None):
    reps = reps or max(20, min(20000, 2_000_000 // max(fn.size(), 1)))
    fn.inbuf[:] = v
    fn.trigger()
    t = time.perf_counter()
    for _ in range(reps):
        fn.trigger()
    return (time.perf_counter() - t) / reps * 1e6
interp = per_call(f)
kappas = {}
for delta in (0.4, 0.04):
    v[2 * n + 4] = delta
    kappas[str(delta)] = float(f(v)[n])
v[2 * n + 4] = 0.4
compiled = None
if engine.compiler() is not None and n <= compile_max:
    os.environ["ADAPTIVEBOOK_CACHE"] = tempfile.mkdtemp()
    t = time.perf_counter()
    c = engine.Function._from_casadi(f.graph, compiled=True)
    ctime = time.perf_counter() - t
    if c.compiled:
        compiled = (per_call(c), ctime)
print(json.dumps(dict(build=build, size=f.size(), interp=interp, compiled=compiled,
                      kappa=kappas)))
"""

CHILD_TRACKING = r"""
import json, sys, time
import sympy as sp
import adaptivebook as ab
from adaptivebook.laws import tracking as tr
kind, n = sys.argv[1], int(sys.argv[2])
xs = sp.symbols(f"x1:{n + 1}")
phi = [[xs[i], xs[0]] for i in range(n)]
make = {"exact": lambda s: tr.exact_tracking_controller(s, lam=0.5, k=1, Gamma=0.1,
                                                        rho_hat0=1.0),
        "nussbaum": lambda s: tr.nussbaum_tracking_controller(s, lam=0.5, k=1, Gamma=0.1),
        "practical": lambda s: tr.practical_tracking_controller(
            s, lam=0.5, delta=0.6, k=1, Gamma=0.1, rho_hat0=1.0, mu_max=10.0),
        "practical_nussbaum": lambda s: tr.practical_nussbaum_tracking_controller(
            s, lam=0.5, delta=0.6, k=1, Gamma=0.1, mu_max=10.0)}[kind]
best = None
for _ in range(3):
    core = make(ab.StrictFeedback(xs, phi))._adaptivebook["core"]
    t0 = time.perf_counter()
    step, out = core.graphs
    dt = time.perf_counter() - t0
    best = dt if best is None else min(best, dt)
print(json.dumps(dict(build=best, step=step.size(), out=out.size())))
"""
TRACKING_KINDS = ("exact", "nussbaum", "practical", "practical_nussbaum")


def tracking(args):
    print(f"{'kind':18s} {'n':>2s} {'build (s)':>10s} {'step instr.':>12s} {'out instr.':>11s}")
    for kind in TRACKING_KINDS:
        for n in range(2, args.nmax + 1):
            try:
                proc = subprocess.run([sys.executable, "-c", CHILD_TRACKING, kind, str(n)],
                                      capture_output=True, text=True, timeout=args.limit)
                r = json.loads(proc.stdout.strip().splitlines()[-1])
            except subprocess.TimeoutExpired:
                print(f"{kind:18s} {n:2d} > {args.limit:.0f} s (time limit)", flush=True)
                continue
            print(f"{kind:18s} {n:2d} {r['build']:10.3f} {r['step']:12d} {r['out']:11d}",
                  flush=True)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--limit", type=float, default=120.0, help="seconds per case")
    ap.add_argument("--nmax", type=int, default=None, help="largest n (7; --tracking: 5)")
    ap.add_argument("--compile-max", type=int, default=5)
    ap.add_argument("--tracking", action="store_true", help="the tracking laws' graphs")
    args = ap.parse_args()
    if args.tracking:
        args.nmax = args.nmax or 5
        return tracking(args)
    args.nmax = args.nmax or 7
    print(f"{'family':10s} {'n':>2s} {'build (s)':>10s} {'instructions':>13s} "
          f"{'eval (us)':>10s} {'compiled (us)':>14s} {'gcc (s)':>8s} "
          f"{'kappa d=0.4':>12s} {'kappa d=0.04':>13s}")
    for family in ("linear", "quadratic", "sin"):
        for n in range(1, args.nmax + 1):
            try:
                proc = subprocess.run([sys.executable, "-c", CHILD, family, str(n),
                                       str(args.compile_max)],
                                      capture_output=True, text=True, timeout=args.limit)
                r = json.loads(proc.stdout.strip().splitlines()[-1])
            except subprocess.TimeoutExpired:
                print(f"{family:10s} {n:2d} > {args.limit:.0f} s (time limit)", flush=True)
                continue
            comp = r["compiled"]
            cs = f"{comp[0]:14.2f} {comp[1]:8.1f}" if comp else f"{'-':>14s} {'-':>8s}"
            print(f"{family:10s} {n:2d} {r['build']:10.3f} {r['size']:13d} {r['interp']:10.2f} "
                  f"{cs} {r['kappa']['0.4']:12.3g} {r['kappa']['0.04']:13.3g}", flush=True)


if __name__ == "__main__":
    main()
