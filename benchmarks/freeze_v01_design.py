"""Freeze the v0.1 design (sympy ring / Expr + Hadamard's integral) at random points.

Run once, on the v0.1 code, before the CasADi engine replaced it: it writes
tests/data/frozen_design_v01.json, which tests/test_engine.py compares the new
engine against (factorization="hadamard"). Kept for the record; it needs the
v0.1 ``adaptivebook.synthesis.design`` (git show fcd8427:adaptivebook/design.py).
"""
import json
import sys

import numpy as np
import sympy as sp

import adaptivebook as ab
from adaptivebook.synthesis.design import derive

X1, X2, X3 = sp.symbols("x1 x2 x3")
S = sp.sin
FAMILIES = {
    "wingrock": ([X1, X2], [[0, 0], [X1, X2]]),
    "n1-x2": ([X1], [[X1**2]]),
    "n1-x": ([X1], [[X1]]),
    "n1-sin": ([X1], [[S(X1)]]),
    "n1-q2": ([X1], [[X1, X1**2]]),
    "n2-diag": ([X1, X2], [[X1, 0], [0, X2]]),
    "n2-x2": ([X1, X2], [[X1**2], [X2]]),
    "n2-sin": ([X1, X2], [[S(X1)], [X1 * X2]]),
    "n2-q2": ([X1, X2], [[X1, 0], [0, X2**2]]),
    "n3-x1": ([X1, X2, X3], [[X1], [0], [0]]),
    "n3-poly": ([X1, X2, X3], [[X1**2], [0], [0]]),
    "n3-cross": ([X1, X2, X3], [[0], [X1 * X2], [0]]),
    "n3-x3sq": ([X1, X2, X3], [[0], [0], [X3**2]]),
    "n3-sin": ([X1, X2, X3], [[0], [0], [S(X3)]]),
    "n3-lin": ([X1, X2, X3], [[X1, X1], [X2, X1], [X3, X1]]),
}


def main(out="tests/data/frozen_design_v01.json"):
    rng = np.random.default_rng(20261216)
    data = {}
    for name, (xs, phi) in FAMILIES.items():
        system = ab.StrictFeedback(xs, phi)
        n, q = system.n, system.q
        k = rng.uniform(0.5, 2.0, size=n).round(3).tolist()
        lam, delta, eps = [float(v) for v in rng.uniform(0.2, 1.0, size=3).round(3)]
        d = derive(system, k=k, lam=lam, delta=delta, eps_psi=eps)
        nd = d.numeric()
        pts = []
        for _ in range(6):
            x = rng.uniform(-1, 1, size=n)
            th = rng.uniform(-1, 1, size=q)
            mu = float(np.exp(rng.uniform(0, 2)))
            A = rng.uniform(-1, 1, size=(q, q))
            G = A @ A.T + 0.2 * np.eye(q)
            g = [G[i, j] for i in range(q) for j in range(i, q)]
            z, kappa, tau = nd.evaluate(x, th, mu, g)
            pts.append(dict(x=x.tolist(), theta_hat=th.tolist(), mu=mu, Gamma=G.tolist(),
                            z=[float(v) for v in z], kappa=float(kappa),
                            tau=[float(v) for v in tau]))
        data[name] = dict(states=[str(s) for s in xs],
                          regressors=[[str(e) for e in row] for row in phi],
                          k=k, lam=lam, delta=delta, eps_psi=eps, points=pts)
        print(name, f"{d.derive_seconds:.2f} s", flush=True)
    with open(out, "w") as fh:
        json.dump(data, fh, indent=1)


if __name__ == "__main__":
    main(*sys.argv[1:])
