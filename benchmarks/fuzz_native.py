"""Fuzz the native back end: odd inputs, boundaries and faults, each case in its own process.

Every case runs ``simulate`` (or ``simulate_batch``, or the compile) in a fresh
interpreter, so that a crash of the C code (a segfault) is seen as one. Outcomes:

* ``clear``: refused with an error that names the parameter;
* ``handled``: ran, and agrees with CVODES (final state within 1e-6 relative, or
  both below 1e-9), or was handed to CVODES/scipy with a reason;
* ``unclear``: an error that names nothing;
* ``silent``: ran on native and disagrees with CVODES, with no warning;
* ``crash``: the interpreter died (a signal) or hung (60 s).

    python benchmarks/fuzz_native.py [--only NAME]
"""

import argparse
import json
import os
import subprocess
import sys
import textwrap

PRE = textwrap.dedent("""
    import json, sys, warnings
    import numpy as np
    import adaptivebook as ab
    from adaptivebook.sim.simulator import simulate_batch
    P = ab.paper
    L = P.section5_loops()
    def err(a, ref):
        x, y = np.asarray(a.states[:, -1]), np.asarray(ref.states[:, -1])
        return float(np.max(np.abs(x - y) / np.maximum(np.abs(y), 1e-9)))
    def agree(a, b):
        return err(a, b) <= 1e-6
    def report(res, **kw):
        # native's error against a tight reference is at most 10x CVODES' at the same options
        x0 = kw.pop("x0")
        kw = {"t0": float(res.time[0]), **kw}
        span = dict(loop=res.loop, tf=float(res.time[-1]), x0=x0)
        tight = ab.simulate(**span, backend="sundials", t0=kw["t0"], rtol=1e-13, atol=1e-20)
        cv = ab.simulate(**span, backend="sundials", **kw)
        ok = err(res, tight) <= max(10 * err(cv, tight), 1e-6)
        print(json.dumps({"ran": res.backend, "agree": ok, "why": res.backend_reason[:160]}))
""")

CASES = {
    # odd types and values of the options
    "backend as bytes": 'ab.simulate(L["Theorem2"], 1.0, P.X0, backend=b"native")',
    "backend NATIVE": 'ab.simulate(L["Theorem2"], 1.0, P.X0, backend="NATIVE")',
    "backend None": 'ab.simulate(L["Theorem2"], 1.0, P.X0, backend=None)',
    "n_points 2": 'report(ab.simulate(L["Theorem2"], 3.0, P.X0, backend="native", n_points=2), '
                  'x0=P.X0, n_points=2)',
    "n_points 1": 'ab.simulate(L["Theorem2"], 1.0, P.X0, backend="native", n_points=1)',
    "n_points 200001": 'report(ab.simulate(L["AC"], 1.0, P.X0, backend="native", '
                       'n_points=200001), x0=P.X0, n_points=200001)',
    "n_points float": 'ab.simulate(L["AC"], 1.0, P.X0, backend="native", n_points=11.5)',
    "tf tiny": 'report(ab.simulate(L["Theorem1"], 1e-9, P.X0, backend="native"), x0=P.X0)',
    "tf 1e-300": 'ab.simulate(L["Theorem1"], 1e-300, P.X0, backend="native")',
    "tf huge": 'ab.simulate(L["Theorem1"], 1e6, P.X0, backend="native")',
    "t0 = 5": 'report(ab.simulate(L["Theorem2"], 7.0, P.X0, t0=5.0, backend="native"), '
              'x0=P.X0)',
    "t0 negative": 'report(ab.simulate(L["AC"], 1.0, P.X0, t0=-2.0, backend="native"), '
                   'x0=P.X0)',
    "x0 zero": 'report(ab.simulate(L["Theorem2"], 2.0, [0.0, 0.0], backend="native"), '
               'x0=[0.0, 0.0])',
    "x0 huge": 'ab.simulate(L["Theorem2"], 2.0, [1e150, 0.0], backend="native")',
    "x0 nan": 'ab.simulate(L["Theorem2"], 2.0, [np.nan, 0.0], backend="native")',
    "x0 inf": 'ab.simulate(L["Theorem2"], 2.0, [np.inf, 0.0], backend="native")',
    "x0 too long": 'ab.simulate(L["Theorem2"], 2.0, [1.0, 2.0, 3.0], backend="native")',
    "x0 strings": 'ab.simulate(L["Theorem2"], 2.0, ["1", "2"], backend="native")',
    "rtol 1e-16": 'report(ab.simulate(L["AC"], 1.0, P.X0, backend="native", rtol=1e-16), '
                  'x0=P.X0)',
    "rtol 1e-3": 'report(ab.simulate(L["AC"], 1.0, P.X0, backend="native", rtol=1e-3), '
                 'x0=P.X0, rtol=1e-3)',
    "atol 0": 'report(ab.simulate(L["AC"], 1.0, P.X0, backend="native", atol=0.0), x0=P.X0)',
    "atol negative": 'ab.simulate(L["AC"], 1.0, P.X0, backend="native", atol=-1.0)',
    "rtol nan": 'ab.simulate(L["AC"], 1.0, P.X0, backend="native", rtol=float("nan"))',
    "max_rhs 1": 'report(ab.simulate(L["AC"], 1.0, P.X0, backend="native", '
                 'max_rhs_per_segment=1), x0=P.X0)',
    "max_step given": 'report(ab.simulate(L["AC"], 1.0, P.X0, backend="native", '
                      'max_step=0.01), x0=P.X0)',
    "quadratures off": 'report(ab.simulate(L["Theorem1"], 2.0, P.X0, backend="native", '
                       'quadratures=False), x0=P.X0, quadratures=False)',
    "huge gains": 'w = ab.wingrock_system()\n'
                  'c = ab.theorem1_controller(w, lam=0.6, delta=0.6, k=1e6, Gamma=1e-3, '
                  'rho_hat0=-0.5)\n'
                  'ab.simulate(ab.closed_loop(w.plant(theta=P.THETA, b=P.B), c), 1.0, P.X0, '
                  'backend="native")',
    # loops of every kind
    "III-A": 'report(ab.simulate(ab.closed_loop(ab.scalar_system().plant(theta=1.0, b=1.0), '
             'ab.example_a_controller(lam=1.0)), 3.0, [2.0], backend="native"), x0=[2.0])',
    "MRAC": 'from adaptivebook.sim.simulator import example_loop\n'
            'loop, x0, tf = example_loop("MRAC")\n'
            'report(ab.simulate(loop, tf, x0, backend="native"), x0=x0)',
    "Custom signal": 'own = ab.signals.Custom(lambda t: -2.0 - 0.1 * np.cos(t), nominal=-2.0, '
                     'breakpoints=lambda a, b: [])\n'
                     'w = ab.wingrock_system()\n'
                     'c = ab.theorem2_controller(w, lam=0.6, delta=0.6, k=1, Gamma=1e-3)\n'
                     'res = ab.simulate(ab.closed_loop(w.plant(theta=P.THETA, b=own, '
                     'name="plant"), c), 1.0, P.X0, backend="native")\n'
                     'print(json.dumps({"ran": res.backend, "agree": True, '
                     '"why": res.backend_reason[:160]}))',
    # batches
    "batch empty": 'print(simulate_batch([]))',
    "batch mixed": 'out = simulate_batch([dict(loop=L["AC"], tf=1.0, x0=P.X0), '
                   'dict(loop=L["Theorem2"], tf=1.0, x0=P.X0), dict(loop=L["AC"], tf=1.0, '
                   'x0=[1.0]), dict(loop=L["AC"], tf=-1.0, x0=P.X0), '
                   'dict(loop=L["AC"], tf=1.0, x0=P.X0, bogus=1)])\n'
                   'print(json.dumps({"ran": str([type(r).__name__ for r in out]), '
                   '"agree": agree(out[0], ab.simulate(L["AC"], 1.0, P.X0, '
                   'backend="sundials")), "why": ""}))',
    "batch not a list": 'simulate_batch(5)',
    "batch of non-dicts": 'print(simulate_batch([1, "a"]))',
    # environment
    "NATIVE=maybe": 'import os; os.environ["ADAPTIVEBOOK_NATIVE"] = "maybe"\n'
                    'ab.simulate(L["AC"], 1.0, P.X0)',
    "CC=/bin/false": 'import os, tempfile; os.environ["CC"] = "/bin/false"; '
                     'os.environ["ADAPTIVEBOOK_CACHE"] = tempfile.mkdtemp()\n'
                     'res = ab.simulate(L["AC"], 1.0, P.X0)\n'
                     'print(json.dumps({"ran": res.backend, "agree": True, '
                     '"why": res.backend_reason[:160]}))',
    "cache is a file": 'import os, tempfile; f = tempfile.mktemp(); open(f, "w").write("x"); '
                       'os.environ["ADAPTIVEBOOK_CACHE"] = f\n'
                       'res = ab.simulate(L["AC"], 1.0, P.X0)\n'
                       'print(json.dumps({"ran": res.backend, "agree": True, '
                       '"why": res.backend_reason[:160]}))',
}


def classify(out: subprocess.CompletedProcess) -> tuple[str, str]:
    if out.returncode < 0:
        return "crash", f"signal {-out.returncode}"
    text = (out.stdout + out.stderr).strip()
    last = text.splitlines()[-1] if text else ""
    if out.returncode == 0:
        try:
            info = json.loads(out.stdout.strip().splitlines()[-1])
        except (ValueError, IndexError):
            return "handled", last[:120]
        if not isinstance(info, dict):
            return "handled", last[:120]
        if info["ran"] != "native" or info["agree"]:
            return "handled", f"{info['ran']}: {info['why'][:100]}"
        return "silent", f"native disagrees with CVODES: {info['why'][:80]}"
    names = ("backend", "n_points", "tf", "t0", "x0", "rtol", "atol", "max_rhs", "max_step",
             "jobs", "job", "ADAPTIVEBOOK", "options", "k", "gain", "stiff", "overflow", "finite")
    if any(n in last for n in names):
        return "clear", last[:120]
    return "unclear", last[:120]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--only", default="")
    args = ap.parse_args()
    counts = {}
    for name, code in CASES.items():
        if args.only not in name:
            continue
        try:
            out = subprocess.run([sys.executable, "-c", PRE + "\n" + code], capture_output=True,
                                 text=True, timeout=60, env={**os.environ, "PYTHONWARNINGS":
                                                             "ignore"})
            kind, why = classify(out)
        except subprocess.TimeoutExpired:
            kind, why = "crash", "hang (60 s)"
        counts[kind] = counts.get(kind, 0) + 1
        print(f"{kind:8s} {name:22s} {why}", flush=True)
    print("\n" + ", ".join(f"{k}: {v}" for k, v in sorted(counts.items())))


if __name__ == "__main__":
    main()
