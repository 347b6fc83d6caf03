"""Benchmark (e): loops with more blocks -- the fused graph against the interconnection.

Section V, Theorem 2 with a saturation |u| <= 20 and a sensor noise of
amplitude 1e-3 (SineNoise, 8 tones in 1-50 rad/s), and the practical tracking
design on a square-wave roll command with the same blocks. Each loop is
simulated on the fast path (one CasADi graph, blocks included) and through
python-control's own interconnection (``fast=False``); prints wall times, the
ratio and the largest difference of the states. Asserts nothing about time.

    python benchmarks/bench_blocks.py [--tf 3] [--repeat 3]
"""

import argparse
import time

import numpy as np

import adaptivebook as ab
from adaptivebook import blocks
from adaptivebook import tracking as tr


def loops():
    wing = ab.wingrock_system()
    plant = wing.plant(theta=ab.paper.THETA, b=ab.paper.B, name="plant")
    sens = blocks.sensor_noise(blocks.SineNoise(1e-3, dim=2, seed=1), wing)
    reg = ab.closed_loop(plant, ab.theorem2_controller(wing, lam=0.6, delta=0.6, k=1,
                                                       Gamma=1e-3),
                         actuator=[blocks.saturation(20.0)], sensor=[sens])
    ctrl = tr.practical_tracking_controller(wing, lam=0.5, delta=0.6, k=1, Gamma=0.01,
                                            rho_hat0=-0.3, mu_max=10.0, eps_w=50, eps_psi=50,
                                            sigma=2, sigma_rho=2)
    trk = ab.closed_loop(plant, ctrl, reference=tr.reference_model(2),
                         command=tr.SquareWave(0.2, 10.0), actuator=[blocks.saturation(20.0)],
                         sensor=[sens])
    return {"Theorem 2 + sat + noise": (reg, ab.paper.X0, {}),
            "practical tracking + sat + noise": (trk, [0.1, 0.0], {"rtol": 1e-8, "atol": 1e-10})}


def timed(loop, tf, x0, fast, repeat, opts):
    best, res = np.inf, None
    for _ in range(repeat):
        t = time.perf_counter()
        res = ab.simulate(loop, tf=tf, x0=x0, fast=fast, **opts)
        best = min(best, time.perf_counter() - t)
    return best, res


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--tf", type=float, default=3.0)
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    print(f"horizon {a.tf:g} s, best of {a.repeat}")
    print(f"{'loop':34s} {'fused s':>9s} {'interconnect s':>15s} {'ratio':>7s} "
          f"{'nfev':>7s} {'max state diff':>15s}")
    for name, (loop, x0, opts) in loops().items():
        tf_, rf = timed(loop, a.tf, x0, True, a.repeat, opts)
        ts_, rs = timed(loop, a.tf, x0, False, 1, opts)
        grid = np.linspace(0, a.tf, 201)
        diff = max(float(np.max(np.abs(np.interp(grid, rf.time, rf.states[i])
                                       - np.interp(grid, rs.time, rs.states[i]))))
                   for i in range(rf.states.shape[0]))
        print(f"{name:34s} {tf_:9.3f} {ts_:15.3f} {ts_ / tf_:7.1f} {rf.nfev:7d} {diff:15.2e}"
              f"   ({rf.path} vs {rs.path})")


if __name__ == "__main__":
    main()
