"""Benchmark (b): symbolic design + code generation time for n = 1..5.

Two families of polynomial regressors, q = 2:
  linear     phi_i = [x_i, x_1]
  quadratic  phi_i = [x_i^2, x_1 x_i]
Each (family, n) runs in its own process with a time limit, so a blow-up is
reported rather than waited for. Prints times; asserts nothing.

    python benchmarks/bench_design.py [--limit 120]
"""

import argparse
import json
import subprocess
import sys

CHILD = r"""
import json, sys, time
import sympy as sp
import adaptivebook as ab
family, n = sys.argv[1], int(sys.argv[2])
xs = sp.symbols(f"x1:{n + 1}")
if family == "linear":
    phi = [[xs[i], xs[0]] for i in range(n)]
else:
    phi = [[xs[i] ** 2, xs[i] * xs[0]] for i in range(n)]
system = ab.StrictFeedback(xs, phi)
t0 = time.perf_counter()
d = ab.derive(system, k=[1.0] * n, lam=0.5, delta=0.5, eps_psi=1.0)
t1 = time.perf_counter()
nd = d.numeric()
t2 = time.perf_counter()
import numpy as np
x = np.full(n, 0.1); th = [0.1, 0.2]; G = [1e-3, 0.0, 1e-3]
nd.evaluate(x, th, 2.0, G)
t3 = time.perf_counter()
for _ in range(200):
    nd.evaluate(x, th, 2.0, G)
per_call = (time.perf_counter() - t3) / 200
print(json.dumps(dict(derive=t1 - t0, codegen=t2 - t1, terms=d.size(), backend=nd.backend,
                      per_call_us=per_call * 1e6)))
"""


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--limit", type=float, default=120.0, help="seconds per case")
    ap.add_argument("--nmax", type=int, default=5)
    args = ap.parse_args()
    print(f"{'family':10s} {'n':>2s} {'derive (s)':>11s} {'codegen (s)':>12s} {'total (s)':>10s} "
          f"{'terms':>8s} {'backend':>8s} {'eval (us)':>10s}")
    for family in ("linear", "quadratic"):
        blown = False
        for n in range(1, args.nmax + 1):
            if blown:
                print(f"{family:10s} {n:2d} {'skipped (smaller n exceeded the limit)':>50s}")
                continue
            try:
                proc = subprocess.run([sys.executable, "-c", CHILD, family, str(n)],
                                      capture_output=True, text=True, timeout=args.limit)
                r = json.loads(proc.stdout.strip().splitlines()[-1])
                print(f"{family:10s} {n:2d} {r['derive']:11.3f} {r['codegen']:12.3f} "
                      f"{r['derive'] + r['codegen']:10.3f} {r['terms']:8d} {r['backend']:>8s} "
                      f"{r['per_call_us']:10.1f}", flush=True)
            except subprocess.TimeoutExpired:
                print(f"{family:10s} {n:2d} {f'> {args.limit:.0f} s (time limit)':>24s}",
                      flush=True)
                blown = True


if __name__ == "__main__":
    main()
