"""Fuzz the one simulator across loop kinds: odd options, params, spans and analysis arguments.

Every case runs in a forked child with a time limit and is classed by outcome:

* ``clear``: an ``InputError``/``InputTypeError`` (or a ``SimulationError``) whose
  message names the offending parameter;
* ``handled``: a valid input that ran and gave a finite result;
* ``unclear``: an exception whose message does not name the parameter;
* ``silent``: an invalid input accepted without a word;
* ``hang``: over the time limit; ``crash``: the child died.

Run: ``python benchmarks/fuzz_one_stack.py`` (prints the counts and every non-clear,
non-handled case). Not a test: it prints, it asserts nothing.
"""

from __future__ import annotations

import math
import multiprocessing as mp
import os
import sys
from collections import Counter

import numpy as np

ODD = [True, "0.5", 1 + 1j, None, float("nan"), float("inf"), -1.0, 0.0, [1.0, 2.0], {}]


def _loops():
    import adaptivebook as ab
    from adaptivebook import mrac, tracking

    wing = ab.wingrock_system()
    th = ab.paper.THETA_NOMINAL
    reg = ab.paper.section5_loops()["Theorem2"], list(ab.paper.X0)
    blk = ab.closed_loop(wing.plant(theta=ab.paper.THETA, b=ab.paper.B),
                         ab.theorem2_controller(wing, lam=0.6, delta=0.6, k=1, Gamma=1e-3),
                         actuator=[ab.blocks.saturation(200.0)]), list(ab.paper.X0)
    trk = ab.closed_loop(wing.plant(theta=th, b=-2.0),
                         tracking.exact_tracking_controller(wing, lam=0.5, k=1, Gamma=1e-3,
                                                            rho_hat0=-0.3),
                         reference=tracking.sine_reference(2, [0.2], [1.0])), [0.1, 0.0]
    mr = mrac.mrac_loop(wing.plant(theta=th, b=-2.0),
                        mrac.mrac_controller(wing, direction=-1, gamma_w=5.0),
                        mrac.mrac_reference_model(2), tracking.SquareWave(0.2, 10.0)), [0.0, 0.0]
    return {"regulation": reg, "blocks": blk, "tracking": trk, "mrac": mr}


def cases():
    """``(kind, what, kwargs, valid, name)``: name is what a clear error must mention."""
    out = []
    for kind in ("regulation", "blocks", "tracking", "mrac"):
        for opt in ("rtol", "atol", "n_points", "dense_per_step", "max_rhs_per_segment",
                    "method", "fallback", "progress", "fast", "quadratures", "max_step",
                    "backend"):
            for v in ODD:
                out.append((kind, f"{opt}={v!r}", {opt: v}, None, opt))
        for v in ODD + [0.5, 2]:
            out.append((kind, f"tf={v!r}", {"tf": v}, None, "tf"))
            out.append((kind, f"x0={v!r}", {"x0": v}, None, "x0"))
            out.append((kind, f"t0={v!r}", {"t0": v}, None, "t0"))
        for key in ("ctrl_Gamma", "ctrl_lam", "ctrl_k", "mrac_gamma_w", "ctrl_Gama", "plant_x"):
            for v in ODD + [0.5]:
                out.append((kind, f"params {key}={v!r}", {"params": {key: v}}, None, key))
        for v in ODD:
            out.append((kind, f"params={v!r}", {"params": v}, None, "params"))
        # the back ends: each with the options that name scipy's integration, and tolerances
        for backend in ("auto", "scipy", "sundials"):
            for extra in ({}, {"method": "BDF"}, {"dense_per_step": 0}, {"max_step": 0.05},
                          {"rtol": 1e-6}, {"atol": 1e-10}, {"rtol": None, "atol": 1e-16},
                          {"n_points": 2}, {"quadratures": False}):
                out.append((kind, f"backend={backend!r} with {extra}",
                            {"backend": backend, "with": extra}, None, "backend"))
    return out


def _valid(kind, kw):
    """Whether ``kw`` is a valid input for ``kind`` (the oracle)."""
    if set(kw) == {"backend", "with"}:  # the back-end family: every combination is valid
        return True
    k, v = next(iter(kw.items()))
    real = isinstance(v, (int, float)) and not isinstance(v, bool)
    if v is None and k in ("rtol", "atol", "method", "dense_per_step"):
        return True  # None: the back end's own default
    if k == "tf":
        return real and math.isfinite(v) and v > 0
    if k == "x0":
        return False if not isinstance(v, list) else len(v) == 2
    if k == "t0":
        return real and v == 0.0 or (real and math.isfinite(v) and v < 0.3 and kind in (
            "regulation", "blocks"))
    if k == "params":
        if not isinstance(v, dict):
            return v is None
        (pk, pv), = v.items() if v else [(None, None)]
        if pk is None:
            return True
        prefix = "mrac_" if kind == "mrac" else "ctrl_"
        known = {"ctrl_Gamma", "ctrl_lam", "ctrl_k", "mrac_gamma_w"}
        if not pk.startswith(prefix) or pk not in known:
            return False
        if isinstance(pv, bool) or not isinstance(pv, (int, float, list)):
            return False
        arr = np.asarray(pv, float)
        zero_ok = pk == "ctrl_lam" and kind == "tracking"  # lambda = 0: classical tracking
        if not np.all(np.isfinite(arr)) or np.any(arr < 0) or (np.any(arr == 0) and not zero_ok):
            return False
        if pk == "ctrl_lam" and kind == "tracking":
            return arr.size == 1
        if pk in ("ctrl_lam",):
            return arr.size == 1
        return arr.size in (1, 2)
    if k in ("progress", "fast", "quadratures"):  # documented: True/False or 1/0
        return isinstance(v, bool) or (real and v in (0, 1))
    if k == "backend":
        return v in ("scipy", "sundials", "auto")
    if k in ("method", "fallback"):
        return False  # none of the odd values is a method name
    if k == "max_step":
        return real and v > 0
    if k in ("rtol", "atol"):
        return real and v > 0 and math.isfinite(v) and (k == "atol" or v <= 0.01) and (
            k == "rtol" or v <= 1e-3)
    if k in ("n_points", "dense_per_step", "max_rhs_per_segment"):
        lo = {"n_points": 2, "dense_per_step": 0, "max_rhs_per_segment": 1}[k]
        return real and float(v).is_integer() and v >= lo
    return False


LOOPS: dict = {}


def structure_cases():
    """``(kind, what, fn, valid, name)``: building, pickling and taking loops apart."""
    import copy
    import importlib
    import pickle

    import adaptivebook as ab
    from adaptivebook import mrac, tracking
    from adaptivebook.core.params import value_key

    wing = ab.wingrock_system()
    th = ab.paper.THETA_NOMINAL

    def plant(b=-2.0):
        return wing.plant(theta=th, b=b)

    def same(loop):
        other = pickle.loads(pickle.dumps(loop))
        twin = copy.copy(loop)
        ok = (other.kind == loop.kind and other.output_labels == loop.output_labels
              and twin.state_labels == loop.state_labels
              and value_key(other.params) == value_key(loop.params))
        if not ok:
            raise AssertionError("pickle or copy changed the loop")
        return other

    t2 = lambda: ab.theorem2_controller(wing, lam=0.6, delta=0.6, k=1, Gamma=1e-3)  # noqa: E731
    ex = lambda: tracking.exact_tracking_controller(  # noqa: E731
        wing, lam=0.5, k=1, Gamma=1e-3, rho_hat0=-0.3)
    mc = lambda d=-1: mrac.mrac_controller(wing, direction=d, gamma_w=5.0)  # noqa: E731
    ref = lambda: tracking.sine_reference(2, [0.2], [1.0])  # noqa: E731
    out = []
    for kind in ("regulation", "blocks", "tracking", "mrac"):
        out.append((kind, "pickle and copy", lambda k=kind: same(LOOPS[k][0]), True, ""))
        out.append((kind, "loop_parts", lambda k=kind: ab.loop_parts(LOOPS[k][0]), True, ""))
        out.append((kind, "pickled loop simulates", lambda k=kind: ab.simulate(
            same(LOOPS[k][0]), 0.2, LOOPS[k][1], n_points=11), True, ""))
    out += [
        ("mrac", "closed_loop without command", lambda: ab.closed_loop(
            plant(), mc(), reference=mrac.mrac_reference_model(2)), False, "command"),
        ("mrac", "closed_loop with an actuator", lambda: ab.closed_loop(
            plant(), mc(), reference=mrac.mrac_reference_model(2), command=lambda t: 1.0,
            actuator=[ab.blocks.saturation(5.0)]), False, "actuator"),
        ("mrac", "b of the wrong sign", lambda: ab.closed_loop(
            plant(2.0), mc(), reference=mrac.mrac_reference_model(2),
            command=tracking.SquareWave(0.2, 10.0)), False, "direction"),
        ("mrac", "b of the wrong sign, unchecked", lambda: ab.closed_loop(
            plant(2.0), mc(), reference=mrac.mrac_reference_model(2),
            command=tracking.SquareWave(0.2, 10.0), check_assumptions=False), True, ""),
        ("mrac", "command not callable", lambda: ab.closed_loop(
            plant(), mc(), reference=mrac.mrac_reference_model(2), command=3.0), False,
         "command"),
        ("tracking", "closed_loop without reference", lambda: ab.closed_loop(plant(), ex()),
         False, "reference"),
        ("tracking", "b of the wrong sign", lambda: ab.closed_loop(plant(2.0), ex(),
                                                                  reference=ref()), False,
         "direction"),
        ("regulation", "reference given", lambda: ab.closed_loop(plant(), t2(),
                                                                reference=ref()), False,
         "reference"),
        ("regulation", "loop_parts of a plant", lambda: ab.loop_parts(plant()), False,
         "closed_loop"),
        ("regulation", "loop_parts of None", lambda: ab.loop_parts(None), False, "closed_loop"),
        ("regulation", "simulate a plant", lambda: ab.simulate(plant(), 0.1, [0, 0]), False,
         "closed loop"),
    ]
    for old in sorted(ab.MOVED):
        if old != "simulate":
            out.append(("layout", f"import adaptivebook.{old}", lambda o=old: (
                importlib.import_module(f"adaptivebook.{o}") is importlib.import_module(
                    f"adaptivebook.{ab.MOVED[o]}")) or _fail(), True, ""))
            out.append(("layout", f"ab.{old}", lambda o=old: (getattr(ab, o) is
                        importlib.import_module(f"adaptivebook.{ab.MOVED[o]}")) or _fail(),
                        True, ""))
    return out


def _fail():
    raise AssertionError("not the same module")


def _structure_child(fn, q):
    import warnings

    warnings.simplefilter("ignore")
    try:
        fn()
        q.put(("ran", True, ""))
    except Exception as err:
        q.put(("raised", type(err).__name__, str(err)))


def _child(kind, kw, q):
    import warnings

    warnings.simplefilter("ignore")
    import adaptivebook as ab

    loop, x0 = LOOPS[kind]
    args = {"tf": 0.3, "x0": x0, "n_points": 11}
    args.update(kw)
    args.update(args.pop("with", {}))
    try:
        res = ab.simulate(loop, args.pop("tf"), args.pop("x0"), **args)
        finite = bool(np.all(np.isfinite(res.outputs)))
        if "backend" in kw:  # the back end that ran is the one plan() says, for the same inputs
            scipy_named = any(k in kw["with"] for k in ("method", "dense_per_step"))
            want = {"scipy": {"scipy"}, "sundials": {"sundials", "scipy"},
                    "auto": {"scipy"} if scipy_named or "max_step" in kw["with"]
                    else {"sundials", "scipy"}}[kw["backend"]]
            finite = finite and res.backend in want and bool(res.backend_reason) and (
                res.rtol > 0 and res.atol > 0)
        q.put(("ran", finite, ""))
    except Exception as err:  # classed by the parent
        q.put(("raised", type(err).__name__, str(err)))


def run(limit: float = 60.0):
    import warnings

    ctx = mp.get_context("fork")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        LOOPS.update(_loops())  # built once; every forked child shares them
    counts, odd = Counter(), []
    rows = [(k, w, kw, _valid(k, kw), n, _child, (k, kw)) for k, w, kw, _, n in cases()]
    rows += [(k, w, None, v, n, _structure_child, (fn,)) for k, w, fn, v, n in
             structure_cases()]
    for kind, what, _kw, valid, name, target, args in rows:
        q = ctx.Queue()
        p = ctx.Process(target=target, args=(*args, q))
        p.start()
        p.join(limit)
        if p.is_alive():
            p.kill()
            p.join()
            cls = "hang"
        elif p.exitcode != 0 and q.empty():
            cls = "crash"
        else:
            status, a, msg = q.get()
            if status == "ran":
                cls = "handled" if (valid and a) else "silent"
            elif valid:
                cls = "refused-valid"
            else:
                cls = "clear" if name.split("=")[0] in msg else "unclear"
        counts[cls] += 1
        if cls not in ("clear", "handled"):
            odd.append((cls, kind, what))
    return counts, odd


if __name__ == "__main__":
    n = len(cases()) + len(structure_cases())
    print(f"{n} cases over 4 loop kinds and the layout; load {os.getloadavg()[0]:.1f}", flush=True)
    counts, odd = run()
    print(dict(counts))
    for row in odd:
        print(*row, sep="  |  ")
    sys.exit(0)
