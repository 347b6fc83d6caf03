"""Benchmark (g): the three back ends at their own default tolerances, on 15 loops.

The evidence behind ``simulate``'s default (``backend="auto"``, see
``adaptivebook.integration.sundials.plan``): for each loop, scipy (LSODA,
rtol 1e-9, atol 1e-14), sundials (CVODES, rtol 1e-11, atol 1e-18) and native
(Dormand-Prince 5(4) in C, rtol 1e-10, atol 1e-18), each at its own defaults,
interleaved, best of ``--repeat`` (``res.backend`` is printed when a back end
handed the run on, e.g. native -> CVODES on a stiff run); the accuracy of the final
state (median and largest relative error over the loop's states) against a
scipy run at rtol 1e-13, atol 1e-20 (CVODES at the same tolerances when LSODA
cannot finish it), the dissipation identity or inequality of the run (its
relative margin; ``nan`` for a law with none), and the back end ``auto`` picks.
Prints a Markdown table and the load average; asserts nothing about time.

    python benchmarks/bench_backends.py [--repeat 3] [--only NAME]
"""

import argparse
import os
import sys
import time
import warnings

import numpy as np
import sympy as sp

import adaptivebook as ab
from adaptivebook import mrac, tracking
from adaptivebook.evaluation.analysis import dissipation

P = ab.paper


def cases():
    """``{name: (loop, tf, x0)}``: Section V, Section III, higher orders, MRAC, tracking."""
    out = {}
    for key, loop in P.section5_loops().items():
        out[f"Section V, {key}, 10 s"] = (loop, 10.0, P.X0)
    flip = P.section5_loops(b=ab.wingrock_b(offset=2.0), which=("Theorem2",))["Theorem2"]
    out["Section V, Theorem 2, b > 0 (flip), 10 s"] = (flip, 10.0, P.X0)
    sc = ab.scalar_system()
    out["III-A, 6 s"] = (ab.closed_loop(sc.plant(theta=1.0, b=1.0),
                                        ab.example_a_controller(lam=1.0)), 6.0, [2.0])
    a = ab.Switching([1.0], relative=0.5, omega=3.0)
    out["III-B, 6 s"] = (ab.closed_loop(sc.plant(theta=a, b=1.0), ab.example_b_controller(
        lam=1.0, delta=a.radius())), 6.0, [2.0])
    for sign in (1.0, -1.0):
        a = ab.Switching([1.0], relative=0.2, omega=3.0)
        plant = sc.plant(theta=a, b=ab.wingrock_b(offset=sign, amplitude=0.2))
        out[f"III-C, b {'> 0 (flip)' if sign > 0 else '< 0'}, 6 s"] = (
            ab.closed_loop(plant, ab.example_c_controller(lam=0.5, delta=a.radius())), 6.0,
            [1.0])
    x1, x2, x3, x4 = sp.symbols("x1:5")
    s3 = ab.StrictFeedback([x1, x2, x3], [[0], [0], [sp.sin(x3)]])
    th = ab.Switching([0.8], relative=0.2, omega=3.0)
    c3 = ab.theorem2_controller(s3, lam=0.5, delta=th.radius() * 1.05, k=1.0, Gamma=0.5)
    out["n = 3, sin(x3), Theorem 2, 4 s"] = (ab.closed_loop(
        s3.plant(theta=th, b=ab.wingrock_b(offset=-1.5, amplitude=0.3), name="plant"), c3),
        4.0, [0.3, -0.2, 0.1])
    s4 = ab.StrictFeedback([x1, x2, x3, x4], [[x1**2], [0], [0], [0]])
    c4 = ab.theorem1_controller(s4, lam=0.5, delta=0.0, k=1, Gamma=0.5, rho_hat0=0.5,
                                mu_max=1.5)
    out["n = 4, Theorem 1, mu_max, 8 s"] = (ab.closed_loop(s4.plant(theta=[0.5], b=1.5), c4),
                                            8.0, [0.5, 0.0, 0.0, 0.0])
    wing = ab.wingrock_system()
    nominal = P.THETA_NOMINAL
    Am, Bm = mrac.companion_model(2, 2.0)
    mc = mrac.mrac_controller(wing, direction=-1, gamma_x=100.0, gamma_r=100.0, gamma_w=100.0,
                              kx0=Am[-1] * -0.3, kr0=float(Bm[-1, 0] * -0.3),
                              w0=np.asarray(nominal) * -0.3)
    out["MRAC, switching theta and b, 20 s"] = (mrac.mrac_loop(
        wing.plant(theta=P.THETA, b=P.B), mc, mrac.mrac_reference_model(2, 2.0),
        tracking.SquareWave(0.2, 10.0)), 20.0, [0.0, 0.0])
    for lam in (0.5, 0.8):
        ex = tracking.exact_tracking_controller(wing, lam=lam, k=1.0, Gamma=0.01,
                                                rho_hat0=-0.3, mu_max=20.0,
                                                theta_hat0=list(nominal))
        out[f"exact tracking, lambda = {lam}, 30 s"] = (tracking.tracking_loop(
            wing.plant(theta=list(nominal), b=-2.0, name="plant"), ex,
            tracking.reference_model(2, 2.0), command=tracking.SquareWave(0.3, 8.0)), 30.0,
            [0.0, 0.0])
    return out


def margin(res) -> float:
    """The run's identity or inequality margin, relative to V(0) (``nan``: none)."""
    kind = getattr(res.loop, "kind", "")
    try:
        if kind == "tracking":
            return float(tracking.dissipation(res)["relative"])
        if kind == "mrac":
            return float(mrac.mrac_dissipation(res)["relative"])
        return float(dissipation(res).relative_margin)
    except Exception:  # a law without a certificate (e.g. the asymptotic controller)
        return float("nan")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--only", default="", help="run the cases whose name contains this")
    args = ap.parse_args()
    warnings.simplefilter("ignore")
    load0 = os.getloadavg()
    print(f"load average before: {load0[0]:.2f}, {load0[1]:.2f}, {load0[2]:.2f}\n")
    names = ("scipy", "sundials", "native")
    print("| loop | auto picks | " + " | ".join(
        f"{b} (ms) | calls | err median / max | margin" for b in names)
        + " | native / sundials |")
    print("|---|---|" + "---|---|---|---|" * len(names) + "---|", flush=True)
    for name, (loop, tf, x0) in cases().items():
        if args.only not in name:
            continue
        try:
            ref = ab.simulate(loop, tf=tf, x0=x0, backend="scipy", rtol=1e-13, atol=1e-20)
        except ab.SimulationError:
            ref = ab.simulate(loop, tf=tf, x0=x0, backend="sundials", rtol=1e-13, atol=1e-20)
        best, out = {}, {}
        for backend in names:  # warm: integrators built
            ab.simulate(loop, tf=tf, x0=x0, backend=backend)
        for _ in range(args.repeat):
            for backend in names:
                t0 = time.perf_counter()
                out[backend] = ab.simulate(loop, tf=tf, x0=x0, backend=backend)
                best[backend] = min(best.get(backend, np.inf), time.perf_counter() - t0)
        auto = ab.simulate(loop, tf=tf, x0=x0).backend
        cells = []
        for backend in names:
            r = out[backend]
            e = (np.abs(r.states[:, -1] - ref.states[:, -1])
                 / np.maximum(np.abs(ref.states[:, -1]), 1e-300))
            ran = "" if r.backend == backend else f" (ran {r.backend})"
            cells.append(f"{best[backend] * 1e3:.1f}{ran} | {r.nfev} | {np.median(e):.1e} / "
                         f"{e.max():.1e} | {margin(r):.1e}")
        print(f"| {name} | {auto} | {' | '.join(cells)} | "
              f"{best['native'] / best['sundials']:.2f} |", flush=True)
    load1 = os.getloadavg()
    print(f"\nload average after: {load1[0]:.2f}, {load1[1]:.2f}, {load1[2]:.2f}")


if __name__ == "__main__":
    sys.exit(main())
