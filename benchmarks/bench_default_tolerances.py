"""Benchmark (j): every back end at its own default tolerances against the library's thresholds.

Issue 27, item 5: the defaults of each back end must meet the library's own thresholds on
every loop of ``bench_backends.py`` and on the tracking loops with a Nussbaum gain (the
scalar one kept its identity to 3.7e-6 at scipy's global defaults, where the checks ask
1e-6). For each loop and back end (``scipy``, ``sundials``) this runs ``simulate`` with no
``rtol``/``atol`` and prints

* the tolerances that ran (the back end's, or the law's own default, ``Law.tolerances``);
* the margin the tests and docs check: the dissipation identity's (tracking, MRAC:
  ``max |D| / V(0)``) or inequality's (regulation: ``relative_margin``) relative margin,
  against ``1e-6`` (``nan``: the law claims none on this run);
* the certificate of ``Law.certify``: the identity's error as a fraction of how much its
  terms move, against the law's ``CERTIFICATE_TOL`` (``refused``: ``simulate`` raised);
* the wall time of the run (one run, after a warm-up run; the load average is printed).

Not a test: ``python benchmarks/bench_default_tolerances.py [--only NAME] [--old]``
(``--old``: the global defaults, ignoring the laws' own, to show what they fix).
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import time
import warnings

import adaptivebook as ab
from adaptivebook import tracking as tr
from adaptivebook.laws.base import law_of

sys.path.insert(0, os.path.dirname(__file__))
from bench_backends import cases as backend_cases  # noqa: E402

THRESHOLD = 1e-6  # the tests' and the docs' margin


def nussbaum_cases() -> dict:
    """The tracking loops with a Nussbaum gain of tests/test_tracking.py, at the defaults."""
    import sympy as sp

    x1, x2, x3 = sp.symbols("x1:4")
    systems = {1: (ab.scalar_system(), [0.8]),
               2: (ab.StrictFeedback([x1, x2], [[x1**2, 0], [0, x2]]), [0.8, -0.5]),
               3: (ab.StrictFeedback([x1, x2, x3], [[x1**2], [0], [x2 * x3]]), [0.5])}
    out = {}
    for n, (system, theta) in systems.items():
        for b in (1.5, -1.5):
            for nuss in ("SquareCos", "SinExp"):
                ctrl = tr.nussbaum_tracking_controller(system, lam=0.5, k=1, Gamma=0.5,
                                                       nussbaum=getattr(ab, nuss)())
                ref = tr.sine_reference(n, [0.5, 0.2], [1.0, 2.3])
                loop = tr.tracking_loop(system.plant(theta=theta, b=b), ctrl, ref)
                out[f"Nussbaum tracking, {nuss}, n = {n}, b = {b:+g}, 8 s"] = (
                    loop, 8.0, [0.3] + [0.0] * (n - 1))
    return out


def certificate(res) -> float:
    """``Law.certify``'s number: the identity's error over how much its terms move."""
    law = law_of(res.loop.controller)
    return float("nan") if law is None else law.certificate_ratio(res)


def margin(res) -> float:
    """The margin the tests check (``nan``: none claimed on this run)."""
    law = law_of(res.loop.controller)
    try:
        d = law.dissipation(res)
    except ValueError:
        return float("nan")
    if not d.get("claimed", True):
        return float("nan")
    return float(d["relative"] if "relative" in d else d.relative_margin)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--only", default="", help="run the cases whose name contains this")
    ap.add_argument("--old", action="store_true",
                    help="the back ends' global defaults, not the laws' own")
    args = ap.parse_args()
    warnings.simplefilter("ignore")
    from adaptivebook.integration.sundials import DEFAULT_TOLERANCES

    print(subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip())
    print(f"global defaults: {DEFAULT_TOLERANCES}; threshold {THRESHOLD:g}\n")
    print("| loop | back end | rtol, atol | margin | ok | certificate | time (s) |")
    print("|---|---|---|---|---|---|---|", flush=True)
    bad = 0
    for name, (loop, tf, x0) in {**backend_cases(), **nussbaum_cases()}.items():
        if args.only not in name:
            continue
        for backend in ("scipy", "sundials"):
            kw = dict(zip(("rtol", "atol"), DEFAULT_TOLERANCES[backend])) if args.old else {}
            try:
                ab.simulate(loop, tf=tf, x0=x0, backend=backend, **kw)  # warm
                t0 = time.perf_counter()
                res = ab.simulate(loop, tf=tf, x0=x0, backend=backend, **kw)
                wall = time.perf_counter() - t0
            except ab.SimulationError as err:
                bad += 1
                print(f"| {name} | {backend} | | | refused | {str(err)[:120]} | |", flush=True)
                continue
            m, c = margin(res), certificate(res)
            ok = math.isnan(m) or m <= THRESHOLD
            law = law_of(res.loop.controller)
            cok = math.isnan(c) or c <= law.CERTIFICATE_TOL
            bad += not (ok and cok)
            ran = res.backend + ("" if res.backend == backend else " (fell back)")
            print(f"| {name} | {ran} | {res.rtol:g}, {res.atol:g} | {m:.2e} | "
                  f"{'yes' if ok else 'NO'} | {c:.1e}{'' if cok else ' NO'} | {wall:.2f} |",
                  flush=True)
    print(f"\n{bad} runs below a threshold")
    print(subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip())
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
