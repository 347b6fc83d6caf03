"""Issue 30's table: a researcher's own part against the library's own, ms per run.

The plant of the issue (n = 3, regressors x1 cos x1, x2^3/(1+x1^2), tanh x3, x1 x2), 10 s
runs on the default back end (``backend="auto"``). Every row times the same loop twice,
once with the researcher's part and once with the library's equivalent (the same
function of t as a ``Signal`` subclass with ``segment_sx``; ``reference_model`` for a
reference; ``SquareWave`` for a command), after one warm-up run of each (designs and
integrators built), and prints the median of ``--repeat`` runs, the ratio, the back end
that ran and whether the dissipation check is kept (``analysis.dissipation`` answers).
The study row runs a study family of the researcher's own (theta(t), b(t), x0 from a
factory) against the library's ``vary`` of the same quantities, runs per second, serial.

    PYTHONPATH=. python benchmarks/bench_own_parts.py [--repeat 5]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import time
import warnings

import casadi as ca
import control as ct
import numpy as np
import sympy as sp

import adaptivebook as ab
from adaptivebook.laws.tracking import (
    exact_tracking_controller,
    practical_tracking_controller,
    tracking_loop,
)
from adaptivebook.model.references import SquareWave, reference_model
from adaptivebook.model.signals import Custom, Signal

X1, X2, X3 = sp.symbols("x1 x2 x3")
MINE = ab.StrictFeedback([X1, X2, X3], [[X1 * sp.cos(X1), 0, 0, 0],
                                         [0, X2**3 / (1 + X1**2), 0, 0],
                                         [0, 0, sp.tanh(X3), X1 * X2]])
NOM = np.array([0.5, -0.25, 0.2, 0.1])
X0 = [0.5, -0.2, 0.1]
W = 2.0


def theta_fn(t):
    """theta(t): a sinusoid plus a jump at 5 s."""
    return [0.5 + 0.1 * np.sin(2.0 * t), -0.3 + 0.1 * (t >= 5.0), 0.2, 0.1]


def jump5(t0, tf):
    return [5.0] if t0 < 5.0 < tf else []


class ThetaSignal(Signal):
    """The same theta(t) as a Signal subclass with the compiled back end's hook."""

    def __init__(self):
        self.nominal = NOM.copy()

    def __call__(self, t):
        return np.array(theta_fn(t), float)

    def breakpoints(self, t0, tf):
        return jump5(t0, tf)

    def segment_numbers(self, ta, tb):
        return np.array([-0.3 + 0.1 * (0.5 * (ta + tb) >= 5.0)])

    def segment_sx(self, t, z):
        return [0.5 + 0.1 * ca.sin(2.0 * t), z[0], ca.SX(0.2), ca.SX(0.1)]


def b_fn(t, s=1.0):
    return s * (2.0 + 0.5 * np.cos(1.5 * t))


class BSignal(Signal):
    def __init__(self, s=1.0):
        self.nominal, self.s = np.array([2.0 * s]), s

    def __call__(self, t):
        return np.array([b_fn(t, self.s)])

    def segment_numbers(self, ta, tb):
        return np.array([self.s])

    def segment_sx(self, t, z):
        return [z[0] * (2.0 + 0.5 * ca.cos(1.5 * t))]


def _timed(make, repeat):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        loop, kw = make()
        res = ab.simulate(loop, **kw)  # warm-up: designs, integrators
        times = []
        for _ in range(repeat):
            t0 = time.perf_counter()
            res = ab.simulate(loop, **kw)
            times.append(time.perf_counter() - t0)
        try:
            kept = "yes" if ab.analysis.dissipation(res).claimed else "no (not claimed)"
        except Exception as err:  # noqa: BLE001 - what the researcher would meet
            kept = f"no ({type(err).__name__})"
            if "practical tracking design claims no dissipation identity" in str(err):
                kept = "none claimed by the law (as with the library's part)"
    return statistics.median(times), res.backend, kept


def _regulation(theta, b, theorem):
    def make():
        if theorem == 1:
            ctrl = ab.theorem1_controller(MINE, lam=0.5, delta=0.25, k=[1, 1, 1], Gamma=0.1,
                                          rho_hat0=0.5)
        else:
            ctrl = ab.theorem2_controller(MINE, lam=0.5, delta=0.25, k=[1, 1, 1], Gamma=0.1)
        return ab.closed_loop(MINE.plant(theta=theta, b=b), ctrl), dict(tf=10.0, x0=X0)
    return make


def _ss_filter():
    A = np.diag(np.ones(3), 1)
    A[-1, :] = -np.poly([-W] * 4)[1:][::-1]
    B = np.zeros((4, 1))
    B[-1, 0] = W**4
    return ct.ss(A, B, np.eye(4), np.zeros((4, 1)), inputs=["r"],
                 outputs=["yr", "yr_d1", "yr_d2", "yr_d3"], name="ref")


def _nl_update(t, x, u, params):
    w = params["w"]
    return [x[1], x[2], x[3],
            w**4 * (u[0] - x[0]) - 4 * w**3 * x[1] - 6 * w**2 * x[2] - 4 * w * x[3]]


def _nl_output(t, x, u, params):
    return x


def _nlsys():
    return ct.nlsys(_nl_update, _nl_output, inputs=["r"], states=4,
                    outputs=["yr", "yr_d1", "yr_d2", "yr_d3"], params={"w": W}, name="ref")


def _square(t):
    return 0.2 * np.sign(np.sin(2 * np.pi * t / 10.0))


def _tracking(ref, practical=False, command=None):
    def make():
        plant = MINE.plant(theta=NOM if not practical else ThetaSignal(), b=2.0, name="plant")
        if practical:
            ctrl = practical_tracking_controller(MINE, lam=0.5, delta=0.25, k=[1, 1, 1],
                                                 Gamma=0.1, rho_hat0=0.5, mu_max=10.0)
        else:
            ctrl = exact_tracking_controller(MINE, lam=0.5, k=[1, 1, 1], Gamma=0.1,
                                             rho_hat0=0.5, mu_max=10.0)
        sq = SquareWave(amplitude=0.2, period=10.0)
        cmd = sq if command is None else command(sq)
        return (tracking_loop(plant, ctrl, ref(), command=cmd),
                dict(tf=10.0, x0=[0.1, 0.0, 0.0]))
    return make


def _family(rng):
    a = float(rng.uniform(0.05, 0.1))
    return {"theta": Custom(_FamTheta(a), nominal=[0.5, 0.2], breakpoints=lambda t0, tf: []),
            "b": Custom(b_fn, nominal=2.0, breakpoints=lambda t0, tf: []),
            "x0": (float(rng.uniform(-1.0, 1.0)), 0.5)}


class _FamTheta:
    def __init__(self, a):
        self.a = a

    def __call__(self, t):
        return [0.5 + self.a * np.sign(np.sin(3.0 * t)), 0.2]


def _study_rate(own: bool, runs: int):
    from adaptivebook.apps import studies

    two = studies.System(("x1", "x2"), (("x1*cos(x1)", "0"), ("0", "x1*x2")), name="mine")
    consts = {"delta": 0.2, "rho_hat0": 0.5, "theta_nominal": (0.5, 0.2)}
    if own:
        st = studies.Study(two, controllers=("Theorem1",), family=_family, runs=runs, tf=10.0,
                           constants=consts)
    else:  # the library's own: a switching theta, wingrock_b-like b, x0 drawn
        st = studies.Study(two, controllers=("Theorem1",), runs=runs, tf=10.0,
                           constants={**consts, "b_offset": 2.0, "b_amplitude": 0.5},
                           vary={"theta_radius": studies.Uniform(0.05, 0.1),
                                 "x0": studies.Uniform((-1.0, 0.5), (1.0, 0.5))})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        studies.run_study(studies.Study(**{**st.__dict__, "runs": 1}), executor="serial")
        t0 = time.perf_counter()
        res = studies.run_study(st, executor="serial")
    ok = int((res.table["status"] == "ok").sum())
    return runs / (time.perf_counter() - t0), ok


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--runs", type=int, default=20, help="runs of the study row")
    args = ap.parse_args(argv)
    print("uptime:", subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip())
    print(f"cpus {os.cpu_count()}; median of {args.repeat} runs after a warm-up; tf = 10 s")
    theta_c = lambda: Custom(theta_fn, nominal=NOM, breakpoints=jump5)  # noqa: E731
    b_c = lambda: Custom(b_fn, nominal=2.0, breakpoints=lambda t0, tf: [])  # noqa: E731
    b_neg = lambda: Custom(lambda t: b_fn(t, -1.0), nominal=-2.0,  # noqa: E731
                           breakpoints=lambda t0, tf: [])
    rows = [
        ("theta(t) Custom callable, Theorem 1",
         _regulation(theta_c(), 2.0, 1), _regulation(ThetaSignal(), 2.0, 1)),
        ("theta(t) and b(t) > 0 Custom callables, Theorem 1",
         _regulation(theta_c(), b_c(), 1), _regulation(ThetaSignal(), BSignal(), 1)),
        ("theta(t) and b(t) < 0 Custom callables, Theorem 2",
         _regulation(theta_c(), b_neg(), 2), _regulation(ThetaSignal(), BSignal(-1.0), 2)),
        ("b(t) < 0 Custom callable, Theorem 2",
         _regulation(NOM, b_neg(), 2), _regulation(NOM, BSignal(-1.0), 2)),
        ("theta(t) as text (Expression), Theorem 1",
         _regulation(["0.5 + 0.1*sin(2*t)", "-0.25", "0.2", "0.1"], 2.0, 1),
         _regulation(ThetaSignal(), 2.0, 1)),
        ("ct.ss reference (4th-order filter of a square wave), exact",
         _tracking(_ss_filter), _tracking(lambda: reference_model(3, bandwidth=W))),
        ("ct.tf reference, exact",
         _tracking(lambda: ct.tf([W**4], np.poly([-W] * 4))),
         _tracking(lambda: reference_model(3, bandwidth=W))),
        ("ct.nlsys reference with an output function, exact",
         _tracking(_nlsys), _tracking(lambda: reference_model(3, bandwidth=W))),
        ("ct.ss reference, practical",
         _tracking(_ss_filter, practical=True),
         _tracking(lambda: reference_model(3, bandwidth=W), practical=True)),
        ("ct.nlsys reference, practical",
         _tracking(_nlsys, practical=True),
         _tracking(lambda: reference_model(3, bandwidth=W), practical=True)),
        ("command as a callable (square wave), exact",
         _tracking(lambda: reference_model(3, bandwidth=W),
                   command=lambda sq: Custom(_square, nominal=0.2, breakpoints=sq.breakpoints)),
         _tracking(lambda: reference_model(3, bandwidth=W))),
        ("command as a callable (square wave), practical",
         _tracking(lambda: reference_model(3, bandwidth=W), practical=True,
                   command=lambda sq: Custom(_square, nominal=0.2, breakpoints=sq.breakpoints)),
         _tracking(lambda: reference_model(3, bandwidth=W), practical=True)),
    ]
    print(f"{'the researcher’s own part':58s} {'own ms':>8s} {'lib ms':>8s} {'ratio':>6s} "
          f"{'back end':>9s}  dissipation check kept")
    for name, own, lib in rows:
        t_lib, _, _ = _timed(lib, args.repeat)
        try:  # (the code before issue 30 refused some of these parts)
            t_own, be, kept = _timed(own, args.repeat)
        except Exception as err:  # noqa: BLE001
            print(f"{name:58s} {'fails':>8s} {t_lib * 1e3:8.1f}   {type(err).__name__}: "
                  f"{str(err)[:90]}")
            continue
        print(f"{name:58s} {t_own * 1e3:8.1f} {t_lib * 1e3:8.1f} {t_own / t_lib:6.2f} "
              f"{be:>9s}  {kept}")
    r_lib, ok_lib = _study_rate(False, args.runs)
    name = "study family of your own (theta, b, x0 from a factory)"
    try:
        r_own, ok_own = _study_rate(True, args.runs)
    except Exception as err:  # noqa: BLE001
        print(f"{name:58s} {'fails':>8s} {r_lib:6.1f}/s   {type(err).__name__}: "
              f"{str(err)[:90]}")
    else:
        print(f"{name:58s} {r_own:6.1f}/s {r_lib:6.1f}/s {r_lib / r_own:6.2f}   serial  "
              f"{ok_own}/{args.runs} ok (library's vary: {ok_lib}/{args.runs})")
    print("uptime:", subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip())


if __name__ == "__main__":
    main()
