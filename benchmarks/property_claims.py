"""The large run of tests/test_properties.py's claims property (issue 27): N examples.

Each example (Theorem 1 or 2; the wing rock, n = 2, or the sin(x3) system, n = 3; b of
either sign; x0 up to 3 per state, k up to 20, lambda, Gamma, delta drawn by hypothesis
from the test's own strategy) ends as ``held`` (the result keeps the dissipation
inequality to 1e-6 of V(0), and xi' >= 0 for Theorem 2), ``refused before`` (an InputError
naming a parameter), ``refused during`` (a SimulationError that says why) or ``broken`` (a
result that breaks the library's own identity, or a refusal without a reason). Each example
runs in a forked child with a time limit (``hang`` past it).

Not a test: ``python benchmarks/property_claims.py [N] [seed]`` prints the counts, every
example not ``held``, and the load average.
"""

from __future__ import annotations

import collections
import os
import pickle
import signal
import subprocess
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
import hypothesis  # noqa: E402
from hypothesis import HealthCheck, given, settings  # noqa: E402

from tests.test_properties import claims_outcome, hard_claims  # noqa: E402

LIMIT = 120.0  # s per example


def in_child(args) -> tuple:
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:
        os.close(r)
        try:
            res = claims_outcome(*args)
        except BaseException as err:  # noqa: BLE001 - classify everything
            res = ("crash", f"{type(err).__name__}: {str(err)[:160]}")
        with os.fdopen(w, "wb") as fh:
            fh.write(pickle.dumps(res))
        os._exit(0)
    os.close(w)
    t0 = time.monotonic()
    while True:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            break
        if time.monotonic() - t0 > LIMIT:
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
            os.close(r)
            return "hang", f"over {LIMIT:g} s"
        time.sleep(0.02)
    with os.fdopen(r, "rb") as fh:
        data = fh.read()
    return pickle.loads(data) if data else ("crash", f"child died (status {status})")


def main(n=500, seed_value=0):
    print(subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip(), flush=True)
    counts, rows = collections.Counter(), []
    t_start = time.perf_counter()

    @hypothesis.seed(seed_value)
    @settings(max_examples=n, deadline=None, database=None,
              suppress_health_check=list(HealthCheck), phases=["generate"])
    @given(**hard_claims)
    def one(kind, n, sign, x0, lam, k, Gamma, delta_factor, tf):
        args = (kind, n, sign, x0[:n], lam, k, Gamma, delta_factor, tf)
        t0 = time.perf_counter()
        outcome, detail = in_child(args)
        counts[outcome] += 1
        if outcome != "held":
            rows.append(f"{time.perf_counter() - t0:6.1f} s {outcome:14s} {kind} n={n} "
                        f"sign={sign:+.0f} x0={[round(a, 3) for a in x0[:n]]} lam={lam:.3g} "
                        f"k={k:.3g} Gamma={Gamma:g} delta x{delta_factor:.3g} tf={tf:g}: "
                        f"{detail[:200]}")
        total = sum(counts.values())
        if total % 50 == 0:
            print(f"  {total} examples, {dict(counts)}, {time.perf_counter() - t_start:.0f} s",
                  flush=True)

    one()
    print(f"\n{sum(counts.values())} examples in {time.perf_counter() - t_start:.0f} s: "
          f"{dict(counts)}")
    for row in rows:
        print(row)
    print(subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip())
    return 1 if counts["broken"] or counts["hang"] or counts["crash"] else 0


if __name__ == "__main__":
    sys.exit(main(*(int(a) for a in sys.argv[1:3])))
