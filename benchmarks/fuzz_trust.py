"""Fuzz the input families of issue 17 and count the outcomes per class.

Every case says what a correct library does with it: refuse it (with an error
that names ``param``) or accept it (and a check of the result holds). Each case
runs in a forked child with a time limit, and is classed as

* ``clear``: refused with a ValueError/TypeError naming the parameter;
* ``handled``: accepted, and the result is right;
* ``unclear``: refused without naming the parameter, or a valid input refused;
* ``silent``: a bad input accepted, or a wrong result;
* ``hang``: over the time limit; ``crash``: the child died.

Not a test: ``python benchmarks/fuzz_trust.py [seed]`` prints the counts per
family and class, and every case not ``clear``/``handled``.
"""

from __future__ import annotations

import collections
import os
import pickle
import random
import signal
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import sympy as sp

import adaptivebook as ab
from adaptivebook import exercises, studies
from adaptivebook.core.expressions import parse

LIMIT = 60.0  # s per case
x1, x2, x3 = sp.symbols("x1 x2 x3")
WING = ab.wingrock_system()
T1 = dict(lam=0.6, delta=0.6, k=[1, 1], Gamma=1e-3, rho_hat0=-0.3)
T2 = dict(lam=0.6, delta=0.6, k=[1, 1], Gamma=1e-3)


class Case:
    def __init__(self, family, label, fn, refuse=None, check=None, either=False):
        self.family, self.label, self.fn = family, label, fn
        self.refuse, self.check = refuse, check  # refuse: the name the error must carry
        # either: a refusal naming ``refuse`` is right, and so is an acceptance whose check holds
        self.either = either


def run_case(case):
    """('clear' | 'handled' | 'unclear' | 'silent' | 'hang' | 'crash', detail)."""
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:  # child
        os.close(r)
        import warnings

        warnings.simplefilter("ignore")
        try:
            out = case.fn()
            if case.refuse is not None and not case.either:
                res = ("silent", f"accepted: {str(out)[:120]}")
            elif case.check is None or case.check(out):
                res = ("handled", "")
            else:
                res = ("silent", f"wrong result: {str(out)[:120]}")
        except (ValueError, TypeError) as err:
            msg = f"{type(err).__name__}: {err}"
            if case.refuse is None:
                res = ("unclear", f"valid input refused: {msg[:200]}")
            elif case.refuse.lower() in str(err).lower():
                res = ("clear", msg[:200])
            else:
                res = ("unclear", msg[:200])
        except BaseException as err:  # noqa: BLE001 - classify everything
            res = ("unclear", f"{type(err).__name__}: {str(err)[:200]}")
        with os.fdopen(w, "wb") as fh:
            fh.write(pickle.dumps(res))
        os._exit(0)
    os.close(w)
    t0 = time.monotonic()
    data = b""
    os.set_blocking(r, False)
    while True:
        try:
            chunk = os.read(r, 65536)
            if chunk:
                data += chunk
                continue
        except BlockingIOError:
            chunk = None
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            try:
                while True:
                    more = os.read(r, 65536)
                    if not more:
                        break
                    data += more
            except BlockingIOError:
                pass
            os.close(r)
            if data:
                return pickle.loads(data)
            return ("crash", f"status {status}")
        if chunk == b"":
            pass
        if time.monotonic() - t0 > LIMIT:
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
            os.close(r)
            return ("hang", f"> {LIMIT:g} s")
        time.sleep(0.01)


# ----------------------------------------------------------------------------- families
BAD_VALUES = [True, False, np.True_, "1", "0.6", "no", b"1", 1j, np.complex128(1 + 0j),
              [1, True], ["1", "2"], None, np.array([True, False]), [1.0, "x"], {"a": 1}]


def parser_cases(rng):
    names = {"x1": x1, "x2": x2}
    good_atoms = ["x1", "x2", "0.5", "2", "3.25", "pi"]
    funcs = ["sin", "cos", "exp", "tanh", "sqrt", "abs", "erf", "log"]
    ops = ["+", "-", "*", "/", "**"]

    def expr(depth):
        if depth == 0 or rng.random() < 0.3:
            return rng.choice(good_atoms)
        k = rng.random()
        if k < 0.5:
            op = rng.choice(ops)
            right = rng.choice(["2", "3", "0.5"]) if op == "**" else expr(depth - 1)
            return f"({expr(depth - 1)} {op} {right})"
        if k < 0.8:
            return f"{rng.choice(funcs)}({expr(depth - 1)})"
        return f"-{expr(depth - 1)}"

    cases = []
    for _ in range(90):
        text = expr(4)

        def fn(text=text):
            return parse(text, names, what="regressor phi_1")

        def check(e, text=text):
            ref = sp.sympify(text, locals=dict(names))  # a generated, harmless string
            real = {s: sp.Symbol(str(s), real=True) for s in names.values()}
            # the parser reads every value as real (|x1|**2 is x1**2): compare as real
            return sp.simplify((e - ref).xreplace(real)) == 0

        ref = sp.sympify(text, locals=dict(names))
        # a division by zero (zoo, nan) is no regressor: refusing it is right
        bad = ref.has(sp.zoo, sp.nan, sp.oo, -sp.oo)
        cases.append(Case("parser: valid arithmetic" if not bad else "parser: division by 0",
                          text, fn, refuse="divides by zero" if bad else None, check=check))
    bad = ["__import__('os').system('touch /tmp/pwned_fuzz')", "x1.__class__", "(lambda: 1)()",
           "[x1][0]", "x1 if x1 else 0", "open('f')", "sin(x1, x2)", "x1 < 2", "'x1'",
           "9**9**9", "1j*x1", "True", "x1**", "", "x1; x2", "f(x1)", "x1 @ x2",
           "sin(x=x1)", "x3*x1", "getattr(x1, 'a')", "().__class__", "{1: 2}", "x1 and x2",
           "not x1", "x1 // 2", "x1 % 2", "x1 ^ 2", "~x1", "x1[0]", "*x1", "x1 == x1",
           "lambda: 0", "eval('1')", "exec('1')", "globals()", "x1.real", "b'1'", "...",
           "None", "nan", "inf", "1/0", "x1**1e9", "(" * 200 + "x1" + ")" * 200,
           "x1+" * 800 + "x1", "sin" * 50, "é", "x1\n+x2", "x1 # comment",
           "await x1", "yield x1", "[i for i in (1,)]", "f'{x1}'"]
    for text in bad:
        ok_anyway = text in ("x1 # comment", "(" * 200 + "x1" + ")" * 200)
        cases.append(Case("parser: not allowed", text[:40],
                          lambda text=text: parse(text, {"x1": x1, "x2": x2},
                                                  what="regressor phi_1"),
                          refuse=None if ok_anyway else "regressor phi_1"))
    return cases


def coercion_cases(rng):
    cases = []
    t1 = ["lam", "delta", "k", "Gamma", "rho_hat0", "theta_hat0", "mu_max", "printed_psi",
          "eps_psi", "gamma_rho", "dead_zone"]
    t2 = ["xi0", "allow_non_enhanced", "lam", "k", "Gamma"]
    flags = ("printed_psi", "allow_non_enhanced")  # a bool is the valid value of a switch

    def valid(key, v):
        return key in flags and isinstance(v, (bool, np.bool_))

    for key in t1:
        for v in BAD_VALUES:
            cases.append(Case("constructor: bool/str/complex", f"T1 {key}={v!r}",
                              lambda key=key, v=v: ab.theorem1_controller(WING, **{**T1, key: v}),
                              refuse=None if valid(key, v) else key))
    for key in t2:
        for v in BAD_VALUES[:10]:
            cases.append(Case("constructor: bool/str/complex", f"T2 {key}={v!r}",
                              lambda key=key, v=v: ab.theorem2_controller(WING, **{**T2, key: v}),
                              refuse=None if valid(key, v) else key))
    for v in [True, np.True_, "1", 1j, b"0"]:
        cases.append(Case("nussbaum argument", f"SinExp()({v!r})",
                          lambda v=v: ab.nussbaum.SinExp()(v), refuse="xi"))
    return cases


_LOOP = {}


def _loop():
    if "t1" not in _LOOP:
        _LOOP["t1"] = ab.closed_loop(WING.plant(theta=ab.paper.THETA_NOMINAL, b=-2.0),
                                     ab.theorem1_controller(WING, **T1))
    return _LOOP["t1"]


def params_cases(rng):
    cases = []
    for key in ["ctrl_k", "ctrl_lam", "ctrl_Gamma", "ctrl_delta", "ctrl_mu_max", "ctrl_rho_hat0",
                "ctrl_theta_hat0"]:
        for v in [True, "0.6", 1j, [1, True], ["1", "1"], np.bool_(False)]:
            cases.append(Case("params overrides", f"{key}={v!r}",
                              lambda key=key, v=v: ab.simulate(_loop(), 0.2, ab.paper.X0,
                                                               params={key: v}),
                              refuse=key))
    return cases


def gamma_cases(rng):
    cases = []
    for _ in range(25):
        kind = rng.choice(["near", "nonsym", "subnormal", "negative", "good"])
        g = np.diag([rng.uniform(1e-4, 1.0), rng.uniform(1e-4, 1.0)])
        if kind == "near":
            g[0, 1] += 1e-14 * g.max()
        elif kind == "nonsym":
            g[0, 1] += 0.1 * g.max()
        elif kind == "subnormal":
            g = g * 1e-310
        elif kind == "negative":
            g[1, 1] = -g[1, 1]

        def fn(g=g):
            return np.asarray(ab.theorem1_controller(WING, **{**T1, "Gamma": g}).params[
                "ctrl_Gamma"])

        def check(G, g=g):  # the documented rule: stored as (g + g^T)/2
            return np.array_equal(G, G.T) and np.array_equal(G, (g + g.T) / 2)

        refuse = None if kind in ("near", "good") else "Gamma"
        cases.append(Case("Gamma matrices", f"{kind} {g.ravel().tolist()}", fn,
                          refuse=refuse, check=check))
    return cases


def names_cases(rng):
    signals_ = ["u", "xi", "theta_hat1", "mu", "kappa", "N", "V_s", "s1", "s2", "z1", "z2"]
    fine = ["x1", "y", "q1", "alpha", "pos", "vel", "theta_hat2"]  # q = 1: no theta_hat2
    cases = []
    for name in signals_ + fine:
        def fn(name=name):
            y, other = sp.Symbol(name), sp.Symbol("w2" if name != "w2" else "w3")
            sysm = ab.StrictFeedback([y, other], [[0], [y]])
            return ab.closed_loop(sysm.plant(theta=[1.0], b=-2.0),
                                  ab.theorem2_controller(sysm, **T2))

        cases.append(Case("state names", name, fn,
                          refuse=name if name in signals_ else None))
    for kw in [dict(positive=True), dict(negative=True), dict(nonnegative=True),
               dict(integer=True), dict(real=True)]:
        def fn(kw=kw):
            xp = sp.Symbol("x1", **kw)
            return ab.StrictFeedback([xp, x2], [[0], [sp.tanh(xp) * xp * sp.Abs(xp) / (
                sp.Abs(xp) + 1) if kw != dict(real=True) else sp.tanh(xp) * xp]])

        def check(sysm):  # with real=True: the regressor as written, x1 tanh(x1)
            return sysm.phi[1, 0].subs(sysm.states[0], -2) == 2 * sp.tanh(2)

        cases.append(Case("state assumptions", str(kw), fn,
                          refuse=None if kw == dict(real=True) else "x1", check=check))
    return cases


def study_cases(rng):
    cases = []
    bad = [("constants", {"Gamma": -1.0}, "Gamma"), ("constants", {"Gamma": 0.0}, "Gamma"),
           ("constants", {"lam": "0.6"}, "lam"), ("constants", {"k": True}, "k"),
           ("constants", {"k": -1.0}, "k"), ("constants", {"delta": -0.1}, "delta"),
           ("constants", {"eps_psi": 0.0}, "eps_psi"), ("constants", {"xi0": -1.0}, "xi0"),
           ("constants", {"lam": 1j}, "lam"), ("constants", {"x0": [1.0, True]}, "x0"),
           ("sim", {"rtol": 0}, "rtol"), ("sim", {"atol": -1}, "atol"),
           ("sim", {"method": "Euler"}, "method"), ("sim", {"n_points": 1}, "n_points"),
           ("sim", {"dense_per_step": -1}, "dense_per_step"), ("sim", {"rtoll": 1}, "rtoll"),
           ("sim", {"max_step": 0}, "max_step"), ("runs", True, "runs"), ("runs", 0, "runs"),
           ("runs", 2.5, "runs"), ("runs", "3", "runs"), ("seed", 1.5, "seed"),
           ("seed", True, "seed"), ("seed", -1, "seed"), ("tf", "10", "tf"), ("tf", -1, "tf"),
           ("tf", float("nan"), "tf"), ("trace_points", 1, "trace_points"),
           ("check_assumptions", "no", "check_assumptions")]
    for key, v, name in bad:
        cases.append(Case("Study up front", f"{key}={v!r}",
                          lambda key=key, v=v: studies.Study("section5", **{"runs": 2, key: v}),
                          refuse=name))
    for rows, name in [((("x1**", "0"), ("x1", "x2")), "x1**"),
                       ((("x3*x1", "0"), ("x1", "x2")), "x3"),
                       ((("__import__('os')", "0"), ("x1", "x2")), "__import__"),
                       ((("x1", "0"), ("x1", "x2"), ("x1", "x1")), "rows"),
                       ((("1", "0"), ("x1", "x2")), "vanish")]:
        cases.append(Case("Study regressors", str(rows)[:40],
                          lambda rows=rows: studies.System(("x1", "x2"), rows).build(),
                          refuse=name))
    for rows in [(("0.0", "0"), ("x1", "x2")), (("0", "0"), ("x1*erf(x1)", "x2")),
                 (("x1**2", "0"), ("sin(x1)*x2", "x2"))]:
        cases.append(Case("Study regressors", str(rows)[:40],
                          lambda rows=rows: studies.System(("x1", "x2"), rows).build(),
                          check=lambda s: s.n == 2))
    cases.append(Case("Grid", "ragged", lambda: studies.Grid([(1.0, 2.0), (1.0,)]),
                      refuse="same size"))
    for kw, name in [(dict(chunksize=-1), "chunksize"), (dict(chunksize=0), "chunksize"),
                     (dict(workers=0), "workers"), (dict(workers=True), "workers"),
                     (dict(workers=-3), "workers"), (dict(chunksize=1.5), "chunksize")]:
        cases.append(Case("run_study options", str(kw),
                          lambda kw=kw: studies.run_study(
                              studies.Study("section3a", runs=2, tf=1.0), **kw),
                          refuse=name))
    cases.append(Case("run_study options", "workers=40 for 2 runs",
                      lambda: studies.run_study(studies.Study("section3a", runs=2, tf=1.0),
                                                workers=40),
                      check=lambda r: len(r.table) == 2 and r.workers <= 2))
    return cases


def output_cases(rng):
    cases = []

    def save_into(kind):
        base = Path(tempfile.mkdtemp())
        os.chdir(base)
        res = studies.run_study(studies.Study("section3a", runs=1, tf=1.0), executor="serial")
        target = {"empty-string": "", "dot": ".", "dotdot": "..", "cwd-abs": str(base)}.get(kind)
        if kind == "file":
            (base / "notes.txt").write_text("mine")
            target = "notes.txt"
        elif kind == "user-folder":
            (base / "mine").mkdir()
            (base / "mine" / "a.tex").write_text("mine")
            target = "mine"
        elif kind == "ours":
            res.save("ours", figures=False)
            target = "ours"
        elif kind == "legacy":
            (base / "old").mkdir()
            (base / "old" / "runs.parquet").write_bytes(b"x")
            target = "old"
        elif kind == "new":
            target = "a/b/new"
        elif kind == "empty-folder":
            (base / "e").mkdir()
            target = "e"
        elif kind == "symlink":
            (base / "real").mkdir()
            (base / "real" / "x").write_text("mine")
            os.symlink(base / "real", base / "link")
            target = "link"
        res.save(target, figures=False)
        return base, target

    expect = {"empty-string": "out", "dot": "out", "dotdot": "out", "cwd-abs": "out",
              "file": "out", "user-folder": "out", "symlink": "out", "ours": None,
              "legacy": None, "new": None, "empty-folder": None}
    for kind, refuse in expect.items():
        cases.append(Case("save targets", kind, lambda kind=kind: save_into(kind),
                          refuse=refuse,
                          check=lambda bt: studies.load(bt[0] / bt[1]).table is not None))
    for name, refuse in [("../escape.ipynb", "--name"), ("", "--name"), (" ", "--name"),
                         ("a/b.ipynb", "--name"), ("..", "--name"), ("/tmp/abs.ipynb", "--name"),
                         ("ok.ipynb", None)]:
        def fn(name=name):
            d = Path(tempfile.mkdtemp())
            target = exercises.write_student_copy(d / "s", name=name)
            if d / "s" not in target.resolve().parents:
                raise AssertionError(f"written outside: {target}")
            return target

        cases.append(Case("exercises --name", repr(name), fn, refuse=refuse))
    return cases


def answer_cases(rng):
    cases = []
    x1, x2 = sp.symbols("x1 x2")  # the answer, as the teacher's script computes it
    ref = sp.Matrix(ab.derive(ab.StrictFeedback([x1, x2], [[x1**2], [0]])).W[0])[0, 0]
    marker = Path(tempfile.gettempdir()) / f"fuzz_answer_{os.getpid()}"
    payloads = [f"__import__('pathlib').Path({str(marker)!r}).touch()",
                "exec('1')", "eval('x1')", "x1.__class__.__mro__", "().__class__.__bases__",
                "lambda: 0", "[x1]", "{x1}", "x1 if 1 else 2", "open('/etc/passwd')",
                "__builtins__", "globals()['x']", "x1 and x2", "import os"]
    for p in payloads:
        def fn(p=p):
            rep = exercises.check_ex1(W1=p)
            if marker.exists():
                return "EXECUTED"
            return rep.answers[0].status

        cases.append(Case("exercise answers: code", p[:40], fn,
                          check=lambda s: s == "wrong"))
    for text, want in [(str(ref), "correct"), (str(-ref), "wrong"), (str(ref) + " + x2", "wrong"),
                       (str(sp.expand(ref)), "correct"), ("x1**2", "wrong")]:
        cases.append(Case("exercise answers: text", text[:40],
                          lambda text=text: exercises.check_ex1(W1=text).answers[0].status,
                          check=lambda s, want=want: s == want))
    return cases


def env_cases(rng):
    cases = []
    for raw, want in [("0", False), ("false", False), ("no", False), ("off", False),
                      ("FALSE", False), ("", False), (" Off ", False), ("1", True),
                      ("true", True), ("yes", True), ("on", True), ("TRUE", True),
                      ("maybe", "refuse"), ("2", "refuse"), ("y", "refuse"), ("nope", "refuse")]:
        def fn(raw=raw):
            os.environ["ADAPTIVEBOOK_COMPILE"] = raw
            os.environ["ADAPTIVEBOOK_CACHE"] = tempfile.mkdtemp()
            x = ab.engine.symbols("x", 1)
            return ab.engine.Function("fz", [x[0]], [3 * x[0]]).compiled

        cases.append(Case("ADAPTIVEBOOK_COMPILE", repr(raw), fn,
                          refuse="ADAPTIVEBOOK_COMPILE" if want == "refuse" else None,
                          check=lambda c, want=want: c is want or (want and ab.engine.compiler()
                                                                    is None)))
    for damage in ["truncate", "zero", "swap", "garbage-manifest", "no-manifest",
                   "cache-is-file"]:
        def fn(damage=damage):
            d = Path(tempfile.mkdtemp())
            os.environ["ADAPTIVEBOOK_CACHE"] = str(d)
            x = ab.engine.symbols("x", 2)
            ab.engine.Function("fy", [x[0], x[1]], [5 * x[0] * x[1]], compiled=True)
            (so,) = d.glob("fy_*.so")
            if damage == "truncate":
                so.write_bytes(so.read_bytes()[:1000])
            elif damage == "zero":
                so.write_bytes(b"\0" * so.stat().st_size)
            elif damage == "swap":
                ab.engine.Function("fy", [x[0], x[1]], [7 * x[0] * x[1]], compiled=True)
                other = [p for p in d.glob("fy_*.so") if p != so][0]
                so.write_bytes(other.read_bytes())
            elif damage == "garbage-manifest":
                so.with_suffix(".json").write_text("{not json")
            elif damage == "no-manifest":
                so.with_suffix(".json").unlink()
            elif damage == "cache-is-file":
                f = d / "file"
                f.write_text("x")
                os.environ["ADAPTIVEBOOK_CACHE"] = str(f)
            g = ab.engine.Function("fy", [x[0], x[1]], [5 * x[0] * x[1]], compiled=True)
            return g([2.0, 3.0])[0]

        cases.append(Case("compiled cache", damage, fn, check=lambda v: v == 30.0))
    return cases


def peak_cases(rng):
    from tests.test_simulate_mechanics import _third_order_nussbaum_loop

    loop = _third_order_nussbaum_loop()
    ref = {}

    def peak(res):
        return float(np.max(np.abs(ab.analysis.signal(res, "u"))))

    cases = []
    for _ in range(8):
        tf = rng.choice([0.5, 1.0, 3.0, 10.0])
        d = rng.choice([0, 1, 2, 5, 20, 50, 100])

        def fn(tf=tf, d=d):
            if "v" not in ref:
                ref["v"] = peak(ab.simulate(loop, tf=1.0, x0=[-1.0, 1.0, 0.5]))
            return peak(ab.simulate(loop, tf=tf, x0=[-1.0, 1.0, 0.5], dense_per_step=d)), ref["v"]

        cases.append(Case("true peaks", f"tf={tf} dense_per_step={d}", fn,
                          check=lambda pr: abs(pr[0] - pr[1]) <= 1e-9 * pr[1]))
    return cases


# ----------------------------------------------------------------------------- the edges
# (tests/test_edges.py): stiff gains, segment budgets, expansions, noise floors, unseen
# jumps, per-state tolerances, programming errors in studies. A case that must warn
# returns ("warned", ...) from inside the child only when the warning was emitted.
def _caught(fn, category):
    """Run fn, return (value, messages of ``category`` warnings it emitted)."""
    import warnings

    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        out = fn()
    return out, [str(w.message) for w in rec if issubclass(w.category, category)]


def _t1(k, b=-2.0):
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ctrl = ab.theorem1_controller(WING, lam=0.6, delta=0.6, k=k, Gamma=1e-3, rho_hat0=-0.3)
    return ab.closed_loop(WING.plant(theta=ab.paper.THETA_NOMINAL, b=b), ctrl), ctrl


def _announced(loop, ctrl, tf, method, x0):
    from adaptivebook.core import validation as v
    from adaptivebook.integration.backends import check_run
    from adaptivebook.laws.regulation import controller_info

    core = controller_info(ctrl)["core"]
    kappa = core.reference_kappa(dict(ctrl.params))
    instr = sum(g.graph.n_instructions() for g in core.graphs)
    _, msgs = _caught(lambda: check_run(loop, tf, x0, dict(v.SOLVER_DEFAULTS, method=method)),
                      v.WorkWarning)
    return kappa, msgs, method, tf, instr


def _announced_right(out):
    """Warned exactly when the documented rules say so, with the law's own kappa."""
    from adaptivebook.core import validation as v

    kappa, msgs, method, tf, instr = out
    budget = v.SOLVER_DEFAULTS["max_rhs_per_segment"]
    explicit = method in v.EXPLICIT_STABILITY and (
        kappa * tf / v.EXPLICIT_STABILITY[method] * v.EXPLICIT_STAGES[method] > budget)
    per_segment = (1 + v.FALLBACK_FACTOR) * budget * (
        v.RHS_COST + v.RHS_COST_PER_INSTRUCTION * instr)
    must = kappa > v.STIFF_RATE or explicit or (kappa > v.SLOW_RATE
                                                and per_segment > v.SLOW_SEGMENT)
    if not must:
        return not msgs
    return bool(msgs) and f"about {kappa:.3g} 1/s" in msgs[0]


def stiffness_cases(rng):
    from adaptivebook.core import validation as v

    cases = []
    methods = ["LSODA", "BDF", "Radau", "RK45", "RK23", "DOP853"]
    ks = [1.0, 3.0, 10.0, 100.0, 1e3, 1e4, 1e5, 1e6, 1e8, 1e12, 1e30, [1.0, 1e6], [1e6, 1.0]]
    for _ in range(48):
        k, method = rng.choice(ks), rng.choice(methods)
        tf = rng.choice([0.1, 1.0, 20.0])

        def fn(k=k, method=method, tf=tf):
            loop, ctrl = _t1(k)
            return _announced(loop, ctrl, tf, method, list(ab.paper.X0))

        cases.append(Case("stiff gains: announced", f"k={k} {method} tf={tf}", fn,
                          check=_announced_right))
    for n in (1, 2, 3, 4, 5, 6):  # integrator chains: kappa and the graph grow with n
        for method in ("LSODA", "RK45"):
            def fn(n=n, method=method):
                import warnings

                xs = sp.symbols(f"x1:{n + 1}")
                chain = ab.StrictFeedback(list(xs), [[xi] for xi in xs])
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    ctrl = ab.theorem1_controller(chain, lam=0.6, delta=0.6, k=1, Gamma=1e-3,
                                                  rho_hat0=-0.3)
                loop = ab.closed_loop(chain.plant(theta=[1.0], b=-2.0), ctrl)
                return _announced(loop, ctrl, 1.0, method, [0.5] * n)

            cases.append(Case("stiff gains: chains", f"n={n} {method}", fn,
                              check=_announced_right))
    # real runs: finish (warned) or fail fast with the remedy max_rhs_per_segment
    for k, method, budget in [(1e3, "LSODA", 10_000), (1e6, "LSODA", 10_000),
                              (1e6, "BDF", 200), (1e7, "LSODA", 200), (1e12, "LSODA", 200),
                              (1e6, "RK45", 200), (100.0, "RK45", 10_000), (1.0, "RK45", 10_000)]:
        def fn(k=k, method=method, budget=budget):
            loop, _ = _t1(k)
            import warnings

            with warnings.catch_warnings(record=True) as rec:
                warnings.simplefilter("always")
                try:
                    ab.simulate(loop, 1.0, ab.paper.X0, method=method, max_rhs_per_segment=budget)
                    status = "finished"
                except ab.SimulationError:
                    status = "failed"
            warned = any(issubclass(w.category, v.WorkWarning) for w in rec)
            return status, warned

        # a run finishes, or fails after a WorkWarning announced its stiffness and its cost
        cases.append(Case("stiff gains: runs", f"k={k} {method} budget={budget}", fn,
                          check=lambda out: out[0] == "finished" or out[1]))
    return cases


def breakpoint_cases(rng):
    from adaptivebook.core import validation as v

    cases = []
    counts = [0, 1, 10, 1000, 20_000, v.MAX_SEGMENTS, v.MAX_SEGMENTS + 1, 200_000, 10**6]
    kinds = ["list", "array", "tuple", "generator"]
    for n in counts:
        for kind in kinds:
            def fn(n=n, kind=kind):
                def bp(t0, tf, n=n, kind=kind):
                    pts = (t0 + (tf - t0) * (i + 1) / (n + 1) for i in range(n))
                    if kind == "generator":
                        return pts
                    lst = list(pts)
                    return {"list": lst, "array": np.array(lst), "tuple": tuple(lst)}[kind]
                return len(ab.Custom(lambda t: -2.0, nominal=-2.0, breakpoints=bp)
                           .breakpoints(0.0, 1.0))

            cases.append(Case("Custom breakpoints: budget", f"{n} as {kind}", fn,
                              refuse="segment budget" if n > v.MAX_SEGMENTS else None,
                              check=lambda got, n=n: got == n))
    for label, ret, refuse in [("None", None, "breakpoints"), ("a number", 0.5, "breakpoints"),
                               ("a string", "0.5", "breakpoints"), ("NaN", [0.5, np.nan],
                                                                   "breakpoints"),
                               ("inf", [np.inf], "breakpoints"), ("strings", ["a"], "breakpoints"),
                               ("out of range", [-1.0, 2.0], None), ("unsorted", [0.7, 0.2], None),
                               ("0-d array", np.array(0.5), "breakpoints")]:
        def fn(ret=ret):
            return ab.Custom(lambda t: -2.0, nominal=-2.0,
                             breakpoints=lambda t0, tf: ret).breakpoints(0.0, 1.0)

        cases.append(Case("Custom breakpoints: odd returns", label, fn, refuse=refuse,
                          check=lambda got: got == sorted(t for t in got if 0 < t < 1)))
    for n in [1000, 60_000, 200_000]:  # up front: closed_loop refuses before sampling them all
        def fn(n=n):
            b = ab.Custom(lambda t: -2.0, nominal=-2.0,
                          breakpoints=lambda t0, tf: list(np.linspace(t0, tf, n + 2)[1:-1]))
            t0 = time.monotonic()
            loop = ab.closed_loop(WING.plant(theta=ab.paper.THETA_NOMINAL, b=b), _t1(1.0)[1])
            return loop, time.monotonic() - t0

        cases.append(Case("Custom breakpoints: closed_loop", f"{n} jumps", fn,
                          refuse="segment budget" if n > v.MAX_SEGMENTS else None,
                          check=lambda out: out[1] < 30))
    return cases


def expansion_cases(rng):
    from adaptivebook.synthesis import design

    cases = []
    specs = [(n, kind) for n in (1, 2, 3, 4, 5, 6) for kind in ("last", "all", "square")]
    for n, kind in specs:
        if (n, kind) in ((5, "all"), (5, "square")):
            continue  # about 30 s each: within the budget, measured in the note
        def fn(n=n, kind=kind):
            xs = sp.symbols(f"x1:{n + 1}")
            if kind == "last":
                phi = [[sp.Integer(0)] for _ in range(n)]
                phi[-1] = [xs[0]]
            elif kind == "all":
                phi = [[xi] for xi in xs]
            else:
                phi = [[xi * xs[0]] for xi in xs]
            d = ab.derive(ab.StrictFeedback(list(xs), phi))
            size = d.size()
            _ = d.alpha
            return size

        def refuse_for(n=n, kind=kind):
            xs = sp.symbols(f"x1:{n + 1}")
            phi = ([[sp.Integer(0)] for _ in range(n - 1)] + [[xs[0]]] if kind == "last" else
                   [[xi] for xi in xs] if kind == "all" else [[xi * xs[0]] for xi in xs])
            size = ab.derive(ab.StrictFeedback(list(xs), phi)).size()
            return "would take about" if size > design.EXPANDED_LIMIT else None

        cases.append(Case("derive: expansion", f"n={n} {kind}", fn, refuse=refuse_for(),
                          check=lambda size: size <= design.EXPANDED_LIMIT))
    return cases


def _resp(t, x, atol=1e-14):
    import control as ct

    res = ct.TimeResponseData(t, x[None, :], x[None, :], np.zeros((0, t.size)),
                              output_labels=["x1"], state_labels=["x1"], input_labels=[],
                              issiso=False)
    res.atol = atol
    return res


def floor_cases(rng):
    from adaptivebook.core import validation as v
    from adaptivebook.evaluation import analysis

    cases = []
    t = np.linspace(0.0, 20.0, 2001)
    for _ in range(40):
        r = 10 ** rng.uniform(-1, 1.5)
        lvl = rng.choice([1e-300, 1e-200, 1e-30, 1e-16, 1e-8, 1e-4])
        noisy = rng.random() < 0.5
        seed = rng.randrange(10**6)

        def fn(r=r, lvl=lvl, noisy=noisy, seed=seed):
            g = np.random.default_rng(seed)
            floor_part = lvl * (np.abs(1 + 0.5 * g.standard_normal(t.size)) if noisy else 1.0)
            x = np.maximum(np.exp(-r * t), floor_part)
            rate, msgs = _caught(lambda: analysis.decay_rate(_resp(t, x), labels=["x1"]),
                                 v.NoiseFloorWarning)
            return rate, msgs, x, r

        def check(out):
            rate, msgs, x, r = out
            fl = 1e3 * 1e-14
            above = np.flatnonzero(x > fl)
            t_end = t[above[-1]]
            win = (t >= t_end / 2) & (t <= t_end) & (x > fl)
            clean = np.all(np.isclose(x[win], np.exp(-r * t[win]), rtol=1e-12, atol=0))
            if clean:  # the window is the decay alone: its rate, and no warning
                return not msgs and abs(rate - r) <= 1e-6 * r
            # floor samples in the window: warned, or a rate within 5 % of the decay's (what
            # a fit of an oscillating decay carries anyway: e^(-0.3 t)(1 + 0.3 sin t) fits
            # 0.286), never a rate further off without a word
            return bool(msgs) or abs(rate - r) <= 0.05 * r

        cases.append(Case("decay_rate: floors", f"r={r:.3g} floor={lvl:g} noisy={noisy}", fn,
                          check=check))
    for _ in range(12):
        r = 10 ** rng.uniform(-0.5, 1)
        lvl = rng.choice([1e-12, 1e-10, 1e-6])
        lam = rng.choice([0.5 * r, r, 2 * r])

        def fn(r=r, lvl=lvl, lam=lam):
            x = np.maximum(np.exp(-r * t), lvl)
            N, msgs = _caught(lambda: analysis.envelope(_resp(t, x), lam=lam, labels=["x1"]),
                              v.NoiseFloorWarning)
            return N, msgs, x, lam

        def check(out):
            N, msgs, x, lam = out
            keep = x > 1e3 * 1e-14
            want = float(np.max((x * np.exp(lam * t))[keep]))
            full = float(np.max(x * np.exp(lam * t)))
            return abs(N - want) <= 1e-12 * want and (bool(msgs) == (full > want))

        cases.append(Case("envelope: floors", f"r={r:.3g} floor={lvl:g} lam={lam:.3g}", fn,
                          check=check))
    x = np.exp(-2.0 * t)
    for key, val in [("floor", True), ("floor", "1e-3"), ("floor", -1.0), ("floor", np.nan),
                     ("floor", 1j), ("t_start", "2"), ("t_start", True), ("t_start", np.nan),
                     ("labels", "x1"), ("labels", [])]:
        kw = {"labels": ["x1"], key: val}
        cases.append(Case("decay_rate: odd options", f"{key}={val!r}",
                          lambda kw=kw: analysis.decay_rate(_resp(t, x), **kw), refuse=key))
    cases.append(Case("decay_rate: odd options", "all below the floor",
                      lambda: analysis.decay_rate(_resp(t, np.full(t.size, 1e-20)),
                                                  labels=["x1"]), refuse="too few samples"))
    return cases


def jump_cases(rng):
    cases = []
    for _ in range(24):
        width = 10 ** rng.uniform(-6, -1)
        at = rng.uniform(0.1, 0.9)
        kind = rng.choice(["flip", "nan", "jump"])
        declared = rng.random() < 0.3

        def fn(width=width, at=at, kind=kind, declared=declared):
            val = {"flip": 2.0, "nan": float("nan"), "jump": -3.0}[kind]
            if kind == "jump":
                def f(t):
                    return -2.0 if t < at else val
            else:
                def f(t):
                    return val if at < t < at + width else -2.0
            bp = (lambda t0, tf: [s for s in (at, at + width) if t0 < s < tf]) if declared \
                else None
            b = ab.Custom(f, nominal=-2.0, breakpoints=bp)
            loop, msgs = _caught(lambda: ab.closed_loop(
                WING.plant(theta=ab.paper.THETA_NOMINAL, b=b), _t1(1.0)[1]),
                ab.signals.BreakpointWarning)
            res = ab.simulate(loop, 1.0, ab.paper.X0)
            return res, msgs, declared

        # declared: the checks see both sides: a flip or NaN is refused before the run;
        # undeclared: always a BreakpointWarning, and a flip the solver meets is refused
        refuse = None
        if declared and kind == "flip":
            refuse = "changes sign"
        elif declared and kind == "nan":
            refuse = "NaN"
        label = f"{kind} width={width:.2g} at={at:.3f} declared={declared}"

        def check(out):
            res, msgs, declared = out
            return declared or bool(msgs)

        if not declared and kind != "jump":
            def fn2(fn=fn):  # refused during the run, or warned and run through
                try:
                    return fn()
                except (ValueError, TypeError) as err:
                    if "b(t)" in str(err):
                        return None, ["refused: " + str(err)[:80]], False
                    raise
            cases.append(Case("Custom signals: unseen jumps", label, fn2, check=check))
        else:
            cases.append(Case("Custom signals: unseen jumps", label, fn, refuse=refuse,
                              check=check))
    return cases


def tolerance_cases(rng):
    cases = []
    loop = ab.paper.section5_loops()["Theorem2"]
    n = loop.nstates
    bad = [np.full(n, 1e-14), np.full(n + 2, 1e-14), np.full(2, 1e-12), [1e-12], [],
           [[1e-12]], np.full(n, np.nan), [1e-12, -1.0], [True, 1e-12], "1e-12", True, 1j,
           -1e-12, 0.0, np.nan, np.inf, 1.0]
    for backend in ["scipy", "sundials", "auto"]:
        for name in ["atol", "rtol"]:
            for val in bad:
                if name == "rtol" and isinstance(val, np.ndarray) and val.size and \
                        val.flat[0] == 1e-14:
                    val = np.full(val.size, 1e-8)
                cases.append(Case("per-state tolerances", f"{backend} {name}={val!r}"[:60],
                                  lambda backend=backend, name=name, val=val: ab.simulate(
                                      loop, 0.1, ab.paper.X0, backend=backend, **{name: val}),
                                  refuse=name))
        for name, val in [("atol", 1e-12), ("rtol", 1e-8), ("atol", np.float64(1e-13))]:
            cases.append(Case("per-state tolerances", f"{backend} {name}={val!r}",
                              lambda backend=backend, name=name, val=val: ab.simulate(
                                  loop, 0.1, ab.paper.X0, backend=backend, **{name: val}),
                              check=lambda r: np.all(np.isfinite(r.states))))
        from adaptivebook.integration.sundials import DEFAULT_TOLERANCES
        for name in ("atol", "rtol"):  # None: the default of the back end that ran
            cases.append(Case("per-state tolerances", f"{backend} {name}=None",
                              lambda backend=backend, name=name: ab.simulate(
                                  loop, 0.1, ab.paper.X0, backend=backend, **{name: None}),
                              check=lambda r: np.all(np.isfinite(r.states)) and (
                                  (r.rtol, r.atol) == DEFAULT_TOLERANCES[r.backend])))
    return cases


def study_error_cases(rng):
    from adaptivebook.core.validation import InputError
    from adaptivebook.model.nussbaum import NussbaumOverflowError

    cases = []
    programming = [ValueError("operands could not be broadcast"), TypeError("unhashable"),
                   ZeroDivisionError("division by zero"), KeyError("ctrl_k"),
                   AttributeError("no attribute"), IndexError("index 3"),
                   RuntimeError("bug"), AssertionError("internal")]
    library = [ab.SimulationError("LSODA failed", t=0.1), InputError("delta=-1 must be >= 0"),
               NussbaumOverflowError("N(xi) overflows"), FloatingPointError("overflow"),
               OverflowError("math range error"), np.linalg.LinAlgError("singular")]
    for err in programming + library:
        for where in ("run_one", "run_study"):
            def fn(err=err, where=where):
                def boom(*a, **kw):
                    raise err

                studies._merits = boom
                st = studies.Study("section3a", runs=2, tf=0.5)
                try:
                    if where == "run_one":
                        row, _ = studies.run_one(st, 0, "III-A")
                        return "recorded", row["status"], row["reason"]
                    tab = studies.run_study(st, executor="serial").table
                    return "recorded", tab.status.tolist()[0], tab.reason.tolist()[0]
                except type(err):
                    return "propagated", type(err).__name__, ""

            is_lib = err in library

            def check(out, is_lib=is_lib, err=err):
                if is_lib:
                    return out[0] == "recorded" and out[1] == "failed" and str(err) in out[2]
                return out[0] == "propagated"

            cases.append(Case("studies: programming errors", f"{type(err).__name__} {where}",
                              fn, check=check))
    for missing in [("pandas",), ("pyarrow",), ("pandas", "pyarrow"), ("tqdm",)]:
        for what in ("run_study", "load", "save"):
            def fn(missing=missing, what=what):
                import importlib.util

                real = importlib.util.find_spec
                importlib.util.find_spec = (lambda name, *a: None if name in missing
                                            else real(name, *a))
                st = studies.Study("section3a", runs=1, tf=0.5)
                d = Path(tempfile.mkdtemp())
                if what == "run_study":
                    return studies.run_study(st, executor="serial", progress=True)
                if what == "load":
                    importlib.util.find_spec = real
                    studies.run_study(st, executor="serial").save(d / "out", figures=False)
                    importlib.util.find_spec = (lambda name, *a: None if name in missing
                                                else real(name, *a))
                    return studies.load(d / "out")
                importlib.util.find_spec = real
                res = studies.run_study(st, executor="serial")
                importlib.util.find_spec = (lambda name, *a: None if name in missing
                                            else real(name, *a))
                return res.save(d / "out", figures=False)

            needed = {"run_study": ("pandas", "tqdm"), "load": ("pandas", "pyarrow"),
                      "save": ("pandas", "pyarrow")}[what]
            hit = any(m in needed for m in missing)

            def fn_import(fn=fn):
                try:
                    return fn()
                except ImportError as err:
                    raise ValueError(str(err)) from None  # classed by its message

            cases.append(Case("studies: missing extra", f"{what} without {'+'.join(missing)}",
                              fn_import,
                              refuse='pip install "adaptivebook[studies]"' if hit else None))
    return cases


# ----------------------------------------------------------------------------- issue 27 families
def _fast_refusal(fn, budget=1.0):
    """``fn()``; a refusal that takes longer than ``budget`` s is not one (a RuntimeError)."""
    from adaptivebook.core.validation import InputError

    t0 = time.perf_counter()
    try:
        return fn()
    except InputError:
        if time.perf_counter() - t0 > budget:
            raise RuntimeError(f"refused, but after {time.perf_counter() - t0:.1f} s") from None
        raise


def _random_big_text(rng):
    """A power, product or sum that may be small or too large to expand or compare."""
    syms = [f"x{i}" for i in range(1, 9)]
    p = rng.choice([2, 3, 10, 30, 100, 300, 999, 1000])
    kind = rng.choice(["tower", "sum", "product", "nested", "function", "quotient", "mixed"])
    if kind == "tower":
        a = rng.choice(["2", "9", "10", "0.5", "1e-3", "3.7"])
        e = [rng.choice([2, 3, 10, 100, 999]) for _ in range(rng.randint(1, 3))]
        text = a
        for k in e:
            text = f"({text})**{k}"
    elif kind == "sum":
        text = f"({'+'.join(rng.sample(syms, rng.randint(1, 8)))})**{p}"
    elif kind == "product":
        k = rng.randint(2, 4)
        text = "*".join(f"({rng.choice(syms)}+{rng.randint(1, 9)})**"
                        f"{rng.choice([2, 10, 100, 1000])}" for _ in range(k))
    elif kind == "nested":
        text = f"((x1+{rng.randint(1, 5)})**{rng.choice([2, 10, 1000])})**{p}"
    elif kind == "function":
        f = rng.choice(["sin", "exp", "tanh", "abs", "sqrt", "cos"])
        inner = rng.choice(["x1+x2", "9**999", "x1", "(x1+1)**1000", "2**100"])
        text = f"{f}({inner})**{p}"
    elif kind == "quotient":
        text = (f"(x1+x2+1)**{rng.choice([2, 10, 40, 100])}/"
                f"(x3+1)**{rng.choice([2, 10, 100, 1000])}")
    else:
        text = (f"(x1**{rng.choice([2, 100, 1000])})**{rng.choice([2, 10, 1000])}"
                f" + (x2+x3)**{rng.choice([2, 50, 500])}")
    return kind, text


def _expands_within_bounds(e):
    from adaptivebook.core.expressions import MAX_TERMS

    ex = sp.expand(e)
    n = len(ex.args) if isinstance(ex, sp.Add) else 1
    return n <= MAX_TERMS


def value_bound_cases(rng):
    """Issue 27 item 3: every power and product bounded before it is built (three routes)."""
    cases = []
    names = {f"x{i}": sp.Symbol(f"x{i}") for i in range(1, 9)}
    for _ in range(150):
        kind, text = _random_big_text(rng)
        route = rng.choice(["parse", "parse", "parse", "regressor", "checker"])
        if route == "parse":
            def fn(text=text):
                return _fast_refusal(lambda: parse(text, names, what="W"))
            cases.append(Case(f"values: parse ({kind})", text[:50], fn, refuse="too large",
                              check=_expands_within_bounds, either=True))
        elif route == "regressor":
            def fn(text=text):
                xs = sp.symbols("x1:9")
                return _fast_refusal(lambda: ab.StrictFeedback(  # the last row: any state
                    list(xs), [["0"]] * 7 + [[f"x1*({text})"]]))
            # refused as too large, or by a rule of (1) naming the row (not smooth, overflows)
            cases.append(Case(f"values: regressor ({kind})", text[:50], fn,
                              refuse="phi_8", check=lambda sf: sf.n == 8, either=True))
        else:
            def fn(text=text):
                from adaptivebook.core.validation import InputError

                a = _fast_refusal(lambda: exercises.check_ex1(W1=text).answers[0])
                if "too large" in a.message:
                    raise InputError(a.message)
                return a.status
            cases.append(Case(f"values: checker ({kind})", text[:50], fn, refuse="too large",
                              check=lambda st: st == "wrong", either=True))
    # the issue's own three, each route
    for text in ["((9**999)**999)**999", "((x1+1)**1000)**1000",
                 "(x1+x2+x3+x4+x5+x6+x7+x8)**1000"]:
        cases.append(Case("values: the issue's cases", text, lambda text=text: _fast_refusal(
            lambda: parse(text, names, what="W")), refuse="too large"))
    return cases


def _junk_cc(d: Path, body: str) -> str:
    cc = d / "cc.sh"
    cc.write_text("#!/bin/sh\n" + body)
    cc.chmod(0o755)
    return str(cc)


def cache_poison_cases(rng):
    """Issue 27 item 4: a cache that cannot be poisoned, FIFOs never opened, no orphans."""
    cases = []
    if ab.engine.compiler() is None:
        return cases
    junk_write = 'while [ $# -gt 0 ]; do [ "$1" = -o ] && echo junk > "$2"; shift; done\n'
    damages = ["junk-cc", "junk-cc-then-gcc", "empty-output-cc", "copy-source-cc",
               "fifo-manifest", "fifo-library", "dir-manifest", "dir-library",
               "manifest-vouching-junk", "symlink-manifest-to-fifo"]
    for damage in damages:
        def fn(damage=damage):
            import hashlib
            import json

            d = Path(tempfile.mkdtemp())
            cache = d / "cache"
            os.environ["ADAPTIVEBOOK_CACHE"] = str(cache)
            x = ab.engine.symbols("x", 2)
            build = lambda: ab.engine.Function("fp", [x[0], x[1]], [5 * x[0] * x[1]],  # noqa: E731
                                               compiled=True)
            if damage.endswith("cc") or damage == "junk-cc-then-gcc":
                body = {"junk-cc": junk_write, "junk-cc-then-gcc": junk_write,
                        "empty-output-cc": 'while [ $# -gt 0 ]; do [ "$1" = -o ] && : > "$2"; '
                                           "shift; done\n",
                        "copy-source-cc": 'src=$4; while [ $# -gt 0 ]; do [ "$1" = -o ] && '
                                          'cp "$src" "$2"; shift; done\n'}[damage]
                os.environ["CC"] = _junk_cc(d, body)
                g = build()
                first = (g.compiled, g([2.0, 3.0])[0], len(list(cache.glob("*.json"))))
                del os.environ["CC"]
                if damage != "junk-cc-then-gcc":
                    return first == (False, 30.0, 0)
                g = build()
                return first == (False, 30.0, 0) and g.compiled and g([2.0, 3.0])[0] == 30.0
            build()
            (so,) = cache.glob("fp_*.so")
            man = so.with_suffix(".json")
            if damage == "fifo-manifest":
                man.unlink()
                os.mkfifo(man)
            elif damage == "fifo-library":
                so.unlink()
                os.mkfifo(so)
            elif damage == "dir-manifest":
                man.unlink()
                man.mkdir()
            elif damage == "dir-library":
                so.unlink()
                so.mkdir()
            elif damage == "manifest-vouching-junk":
                so.write_bytes(b"junk")
                info = json.loads(man.read_text())
                man.write_text(json.dumps(dict(info, binary=hashlib.sha256(b"junk").hexdigest())))
            elif damage == "symlink-manifest-to-fifo":
                man.unlink()
                os.mkfifo(d / "fifo")
                man.symlink_to(d / "fifo")
            g = build()
            return g([2.0, 3.0])[0] == 30.0

        cases.append(Case("cache: poison and FIFOs", damage, fn, check=lambda ok: bool(ok)))
    for sig in ["SIGINT", "SIGTERM", "SIGHUP", "SIGQUIT", "SIGUSR1", "SIGALRM"]:
        def fn(sig=sig):
            import subprocess

            d = Path(tempfile.mkdtemp())
            pidfile = d / "cc1.pid"
            cc = _junk_cc(d, f"sleep 120 &\necho $! > {pidfile}\nwait\n")
            code = ("import adaptivebook.core.engine as e\nx = e.symbols('x', 1)\n"
                    "e.Function('fq', [x[0]], [3 * x[0]], compiled=True)\n")
            env = dict(os.environ, CC=cc, ADAPTIVEBOOK_CACHE=str(d / "cache"))
            child = subprocess.Popen([sys.executable, "-c", code], env=env,
                                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            for _ in range(1200):
                if pidfile.exists() and pidfile.read_text().strip():
                    break
                time.sleep(0.05)
            pid = int(pidfile.read_text())
            child.send_signal(getattr(signal, sig))
            child.wait(timeout=30)
            time.sleep(0.5)
            try:
                state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
            except OSError:
                state = "gone"
            if state not in ("gone", "Z"):
                os.kill(pid, signal.SIGKILL)
                return f"orphaned compiler child (state {state})"
            return "ended"

        cases.append(Case("cache: interrupted compile", sig, fn, check=lambda r: r == "ended"))
    return cases


def signal_immutable_cases(rng):
    """Issue 27 item 2 (part): a built signal refuses changes, naming the attribute."""
    makers = {
        "Switching": (lambda: ab.Switching([1.0, 2.0], relative=0.02),
                      ["nominal", "relative", "omega", "phase"]),
        "Constant": (lambda: ab.Constant([1.0, -2.0]), ["nominal"]),
        "Custom": (lambda: ab.Custom(lambda t: [1.0], nominal=1.0), ["nominal", "func"]),
        "wingrock_b": (lambda: ab.wingrock_b(), ["nominal", "amplitude", "omega", "nu"]),
        "SineNoise": (lambda: ab.blocks.SineNoise(1e-3), ["a", "omega", "phase", "amplitude"]),
    }
    cases = []
    for kind, (make, attrs) in makers.items():
        for attr in attrs:
            hows = ("set", "delete") + (("inplace",) if isinstance(getattr(make(), attr),
                                                                   np.ndarray) else ())
            for how in hows:
                def fn(make=make, attr=attr, how=how):
                    sig = make()
                    if how == "set":
                        setattr(sig, attr, 5.0)
                    elif how == "delete":
                        delattr(sig, attr)
                    else:
                        getattr(sig, attr).flat[0] = 99.0
                    return sig
                refuse = "read-only" if how == "inplace" else attr
                cases.append(Case("signals: immutable", f"{kind}.{attr} {how}", fn,
                                  refuse=refuse))
    cases.append(Case("signals: immutable", "label may be renamed",
                      lambda: setattr(ab.Constant(1.0), "label", "b") or "ok",
                      check=lambda r: r == "ok"))
    return cases


def _flips(t):  # -2, but +2 in windows of 1.3 ms that miss the checks' 5 ms grid
    return 2.0 if 0.0011 < t % 0.3 < 0.0024 else -2.0


def b_role_cases(rng):
    """Issue 27 item 2 (part): the plant's b is sign-checked whatever its label or nominal."""
    cases = []
    for label in ["b", "gain", None, "theta", ""]:
        for nominal in [-2.0, 0.0]:
            for flips in (True, False):
                def fn(label=label, nominal=nominal, flips=flips):
                    import warnings

                    func = _flips if flips else (lambda t: -2.0 + 0.1 * np.cos(t))
                    b = ab.Custom(func, nominal=nominal, label=label or None,
                                  breakpoints=lambda t0, tf: [])
                    plant = WING.plant(theta=ab.paper.THETA, b=b, name="plant")
                    ctrl = ab.theorem1_controller(WING, **T1)
                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore")
                        loop = ab.closed_loop(plant, ctrl)
                        res = ab.simulate(loop, tf=1.0, x0=ab.paper.X0)
                    return float(np.abs(res.states[:, -1]).max())

                cases.append(Case("b: role, not label", f"label={label!r} nominal={nominal} "
                                  f"flips={flips}", fn, refuse="b(t)" if flips else None,
                                  check=None if flips else (lambda v: np.isfinite(v))))
    return cases


def small_refusal_cases(rng):
    """Issue 27 item 7: each a clear error naming the argument."""
    from adaptivebook.model import references as refs

    L = _loop()
    cases = []
    for x0 in ([True, False], np.array([True, False]), [1.0, True], [np.True_, 0.5]):
        cases.append(Case("small: booleans", f"x0={x0!r}",
                          lambda x0=x0: ab.simulate(L, tf=0.1, x0=x0), refuse="x0"))
    for kw, name in [(dict(n=True), "n"), (dict(amplitudes=True), "amplitudes"),
                     (dict(omegas=[True]), "omegas"), (dict(phases=False), "phases"),
                     (dict(name=""), "name"), (dict(name=None), "name"),
                     (dict(name="r.1"), "name"), (dict(n="2"), "n")]:
        args = dict(n=2, amplitudes=1.0, omegas=1.0)
        args.update(kw)
        cases.append(Case("small: sine_reference", str(kw),
                          lambda args=args: refs.sine_reference(**args), refuse=name))
    for kw, name in [(dict(n=True), "n"), (dict(n=2, bandwidth=True), "bandwidth"),
                     (dict(n=2, name=""), "name"), (dict(n=2.5), "n")]:
        cases.append(Case("small: reference_model", str(kw),
                          lambda kw=kw: refs.reference_model(**kw), refuse=name))
    for kw in [dict(name=""), dict(name=None), dict(name="a.b"), dict(name=" ")]:
        cases.append(Case("small: names", f"plant {kw}", lambda kw=kw: WING.plant(
            theta=ab.paper.THETA, b=-2.0, **kw), refuse="name"))
    cases.append(Case("small: names", "StrictFeedback name=''",
                      lambda: ab.StrictFeedback([x1], [[x1]], name=""), refuse="name"))
    for make in ("theorem1_controller", "theorem2_controller"):
        for kw, name in [(dict(prefix=None), "prefix"), (dict(name=""), "name")]:
            def fn(make=make, kw=kw):
                base = T1 if make == "theorem1_controller" else T2
                return getattr(ab, make)(WING, **base, **kw)
            cases.append(Case("small: controller names", f"{make} {kw}", fn, refuse=name))
    for kw, name in [(dict(x=[1.0]), "x"), (dict(x=[1.0, 2.0, 3.0]), "x"),
                     (dict(theta=[1.0]), "theta"), (dict(b=[1.0, 2.0]), "b"),
                     (dict(u=[1.0, 2.0]), "u"), (dict(x=[True, 1.0]), "x"),
                     (dict(theta="12"), "theta")]:
        args = dict(t=0.0, x=[1.0, 2.0], u=1.0, theta=[1.0, 2.0], b=1.0)
        args.update(kw)
        cases.append(Case("small: dynamics lengths", str(kw),
                          lambda args=args: WING.dynamics(**args), refuse=name))
    cases.append(Case("small: Matrix regressors", "2x2 Matrix",
                      lambda: ab.StrictFeedback([x1, x2], sp.Matrix([[0, 0], [x1, x2]])),
                      check=lambda s: s == WING))
    cases.append(Case("small: Matrix regressors", "column Matrix",
                      lambda: ab.StrictFeedback([x1, x2], sp.Matrix([x1, x2])),
                      check=lambda s: s.q == 1))
    cases.append(Case("small: Matrix regressors", "flat list",
                      lambda: ab.StrictFeedback([x1, x2], [x1, x2]), refuse="regressors"))
    for kw, name in [(dict(dim=10**9), "dim"), (dict(n_tones=10**9), "n_tones"),
                     (dict(dim=True), "dim"), (dict(n_tones=0), "n_tones"),
                     (dict(dim=10**4, n_tones=10**4), "n_tones"), (dict(dim=2.5), "dim")]:
        cases.append(Case("small: SineNoise size", str(kw),
                          lambda kw=kw: ab.blocks.SineNoise(0.1, **kw), refuse=name))
    return cases


ISSUE27_FAMILIES = [value_bound_cases, cache_poison_cases, signal_immutable_cases, b_role_cases,
                    small_refusal_cases]


# ----------------------------------------------------------------------------- issue 27, item 5
def _tol_loops():
    """Small loops of every kind, keyed by name: ``(loop, tf, x0)``."""
    from adaptivebook import mrac
    from adaptivebook import tracking as tr

    out = {k: (v, 1.0, ab.paper.X0) for k, v in ab.paper.section5_loops().items()
           if k in ("Theorem1", "Theorem2")}
    ctrl = tr.nussbaum_tracking_controller(ab.scalar_system(), lam=0.5, k=1, Gamma=0.5,
                                           nussbaum=ab.SinExp())
    out["Nussbaum tracking"] = (tr.tracking_loop(
        ab.scalar_system().plant(theta=[0.8], b=1.5), ctrl,
        tr.sine_reference(1, [0.5, 0.2], [1.0, 2.3])), 1.0, [0.3])
    Am, Bm = mrac.companion_model(2, 2.0)
    mc = mrac.mrac_controller(WING, direction=-1, gamma_x=10.0, gamma_r=10.0, gamma_w=10.0)
    out["MRAC"] = (mrac.mrac_loop(WING.plant(theta=ab.paper.THETA, b=ab.paper.B), mc,
                                  mrac.mrac_reference_model(2, 2.0), tr.SquareWave(0.2, 10.0)),
                   1.0, [0.0, 0.0])
    out["III-A"] = (ab.closed_loop(ab.scalar_system().plant(theta=1.0, b=1.0),
                                   ab.example_a_controller(lam=1.0)), 1.0, [2.0])
    return out


def _works(res):
    """An accepted run: finite, and its claimed identity held (simulate certifies it)."""
    from adaptivebook.laws.base import law_of

    if not (np.all(np.isfinite(res.states)) and np.all(np.isfinite(res.outputs))):
        return False
    law = law_of(res.loop.controller)
    return law is None or law.certify(res) == ""


def tolerance_float64_cases(rng):
    """Every decade of atol and rtol on every kind and back end: refused naming it (with the
    float64 reason below the floors) or a run that works; never a failure inside the run."""
    from adaptivebook.core import validation as v

    cases = []
    loops = _tol_loops()
    atols = [1e-320, 1e-310, 1e-300, 1e-200, 1e-155, 1e-100, 1e-50, 1e-34, v.ATOL_MIN,
             v.ATOL_MIN * 30, 1e-29, 1e-25, 1e-20, 1e-16, 1e-12, 1e-8, 1e-5, 1e-4, 2e-4]
    rtols = [1e-17, 1e-16, 2e-15, 2.2e-14, 3e-14, 1e-13, 1e-12, 1e-10, 1e-6, 1e-3, 1e-2, 0.02]
    for name, (loop, tf, x0) in loops.items():
        for backend in ("scipy", "sundials", "auto"):
            for key, vals in (("atol", atols), ("rtol", rtols)):
                for val in vals:
                    cases.append(Case(
                        "tolerances by decade", f"{name} {backend} {key}={val:g}",
                        lambda loop=loop, tf=tf, x0=x0, backend=backend, key=key, val=val:
                        ab.simulate(loop, tf, x0, backend=backend, **{key: val}),
                        refuse=key, check=_works, either=True))
    loop = loops["Theorem1"][0]
    for scale in (1e-3, 1.0, 1e3, 1e6, 1e9):
        for atol in (1e-150, 1e-40, 1e-30, 1e-25, 1e-20, 1e-14):
            for backend in ("scipy", "sundials"):
                x0 = list(np.asarray(ab.paper.X0) * scale)
                cases.append(Case(
                    "atol vs the states' scale", f"x0 x{scale:g} atol={atol:g} {backend}",
                    lambda x0=x0, atol=atol, backend=backend: ab.simulate(
                        loop, 0.05, x0, backend=backend, atol=atol, max_rhs_per_segment=2000),
                    refuse="atol", check=_works, either=True))
    return cases


def tolerance_type_cases(rng):
    """Odd types of a tolerance: refused naming it, or the number it means."""
    import decimal
    import fractions

    loop = ab.paper.section5_loops()["Theorem2"]
    good = [np.float32(1e-10), np.float64(1e-10), np.array(1e-10), fractions.Fraction(1, 10**10),
            decimal.Decimal("1e-10"), 1e-10, np.longdouble(1e-10)]
    bad = ["1e-10", b"1e-10", True, False, np.bool_(True), 1j, complex(1e-10, 0), [1e-10],
           (1e-10,), {"x": 1e-10}, object(), np.array([1e-10]), np.array("1e-10"), -0.0, 0,
           float("nan"), float("inf"), -float("inf"), np.nan, np.ma.masked,
           np.datetime64("2020"), {1e-10}, lambda t: 1e-10]
    cases = []
    for key in ("rtol", "atol"):
        for backend in ("scipy", "sundials"):
            for val in good:
                cases.append(Case("tolerance types", f"{backend} {key}={val!r}"[:60],
                                  lambda key=key, val=val, backend=backend: ab.simulate(
                                      loop, 0.1, ab.paper.X0, backend=backend, **{key: val}),
                                  refuse=key, either=True,
                                  check=lambda r, key=key: getattr(r, key) == 1e-10 or
                                  abs(getattr(r, key) - 1e-10) < 1e-16))
            for val in bad:
                cases.append(Case("tolerance types", f"{backend} {key}={val!r}"[:60],
                                  lambda key=key, val=val, backend=backend: ab.simulate(
                                      loop, 0.1, ab.paper.X0, backend=backend, **{key: val}),
                                  refuse=key))
    return cases


def tolerance_boundary_cases(rng):
    """The floors and ceilings exactly, and one float beyond them."""
    from adaptivebook.core import validation as v

    loop = ab.paper.section5_loops()["Theorem1"]
    up, down = (lambda x: float(np.nextafter(x, np.inf))), (lambda x: float(np.nextafter(x, 0)))
    scale = 26.6667  # theta_hat0 of Section V: the largest initial state
    rows = [("rtol", v.RTOL_MIN, True), ("rtol", down(v.RTOL_MIN), False),
            ("rtol", v.RTOL_MAX, True), ("rtol", up(v.RTOL_MAX), False),
            ("atol", v.ATOL_MAX, True), ("atol", up(v.ATOL_MAX), False),
            ("atol", v.ATOL_MIN, False), ("atol", down(v.ATOL_MIN), False),
            ("atol", scale * v.ATOL_MIN * 1.001, True), ("atol", 5e-324, False),
            ("atol", float(np.finfo(float).tiny), False), ("rtol", 5e-324, False)]
    cases = []
    for key, val, accepted in rows:
        for backend in ("scipy", "sundials", "auto"):
            def fn(key=key, val=val, backend=backend):
                return ab.simulate(loop, 1.0, ab.paper.X0, backend=backend, **{key: val})
            label = f"{backend} {key}={val!r}"
            if accepted:
                cases.append(Case("tolerance boundaries", label, fn, check=_works))
            else:
                cases.append(Case("tolerance boundaries", label, fn, refuse=key))
    return cases


def default_tolerance_cases(rng):
    """Every back end's defaults (or the law's own) meet the library's 1e-6 on each kind."""
    import sys as _sys

    from adaptivebook.integration.sundials import DEFAULT_TOLERANCES
    from adaptivebook.laws.base import law_of

    _sys.path.insert(0, str(Path(__file__).resolve().parent))
    from bench_default_tolerances import margin, nussbaum_cases

    cases = []
    picked = {k: v for k, v in nussbaum_cases().items() if "n = 3" not in k}  # n = 3: ~20 s
    picked.update({k: (loop, tf, x0) for k, (loop, tf, x0) in _tol_loops().items()})
    for name, (loop, tf, x0) in picked.items():
        for backend in ("scipy", "sundials", "auto"):
            def check(r, loop=loop):
                own = law_of(loop.controller).default_tolerances(r.backend)
                want = own or DEFAULT_TOLERANCES[r.backend]
                m = margin(r)
                return (r.rtol, r.atol) == want and (not m == m or m <= 1e-6) and _works(r)
            cases.append(Case("defaults meet 1e-6", f"{name} {backend}",
                              lambda loop=loop, tf=tf, x0=x0, backend=backend: ab.simulate(
                                  loop, tf, x0, backend=backend), check=check))
        for given in (dict(rtol=1e-8), dict(atol=1e-12)):  # a given tolerance wins
            def check_given(r, given=given, loop=loop):
                key, val = next(iter(given.items()))
                return getattr(r, key) == val and _works(r)
            cases.append(Case("defaults meet 1e-6", f"{name} given {given}",
                              lambda loop=loop, tf=tf, x0=x0, given=given: ab.simulate(
                                  loop, min(tf, 1.0), x0, **given), check=check_given))
    return cases


def claims_cases(rng):
    """The widened property test's examples (harder ranges) as cases: held or refused
    with the reason, never a result that breaks the identity."""
    _sys = __import__("sys")
    _sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from tests.test_properties import claims_outcome

    cases = []
    for _ in range(60):
        kind, n = rng.choice(["Theorem1", "Theorem2"]), rng.choice([2, 3])
        args = (kind, n, rng.choice([-1.0, 1.0]), [rng.uniform(-3, 3) for _ in range(n)],
                rng.uniform(0.1, 1.2), rng.uniform(0.1, 20.0),
                rng.choice([1e-4, 1e-3, 1e-2, 0.1, 1.0]), rng.uniform(1.0, 3.0),
                rng.choice([2.0, 4.0]))

        def fn(args=args):
            out, detail = claims_outcome(*args)
            if out == "refused before":
                raise ValueError(f"refused: {detail}")
            return out, detail
        cases.append(Case("claims, harder ranges", f"{args[:3]} x0={np.round(args[3], 2)} "
                          f"k={args[5]:.3g}", fn, refuse="refused", either=True,
                          check=lambda out: out[0] in ("held", "refused during")))
    return cases


ISSUE27_ITEM5_FAMILIES = [tolerance_float64_cases, tolerance_type_cases,
                          tolerance_boundary_cases, default_tolerance_cases, claims_cases]


EDGE_FAMILIES = [stiffness_cases, breakpoint_cases, expansion_cases, floor_cases, jump_cases,
                 tolerance_cases, study_error_cases]


def loadavg() -> str:
    try:
        return Path("/proc/loadavg").read_text().strip()
    except OSError:  # pragma: no cover - not Linux
        return "n/a"


FAMILIES = [parser_cases, coercion_cases, params_cases, gamma_cases, names_cases, study_cases,
            output_cases, answer_cases, env_cases, peak_cases, *EDGE_FAMILIES,
            *ISSUE27_FAMILIES, *ISSUE27_ITEM5_FAMILIES]


def main(seed=17, families=None):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    rng = random.Random(seed)
    print(f"load before: {loadavg()}")
    _loop()  # built once: the forked cases share its design graph
    cases = [c for fam in (FAMILIES if families is None else families) for c in fam(rng)]
    counts = collections.Counter()
    per_family = collections.defaultdict(collections.Counter)
    odd = []
    t0 = time.monotonic()
    for c in cases:
        cls, detail = run_case(c)
        counts[cls] += 1
        per_family[c.family][cls] += 1
        if cls not in ("clear", "handled"):
            odd.append((c.family, c.label, cls, detail))
    print(f"{len(cases)} cases in {time.monotonic() - t0:.0f} s")
    for fam, cnt in per_family.items():
        print(f"  {fam:32s} " + ", ".join(f"{k} {v}" for k, v in sorted(cnt.items())))
    print("total: " + ", ".join(f"{k} {counts.get(k, 0)}" for k in
                                ("clear", "handled", "unclear", "silent", "hang", "crash")))
    for fam, label, cls, detail in odd:
        print(f"[{cls}] {fam}: {label}: {detail}")
    print(f"load after: {loadavg()}")


if __name__ == "__main__":
    # python benchmarks/fuzz_trust.py [seed] [--edges | --issue27 | --item5 | --trust6]: the
    # edges' families alone, issue 27's alone, its item 5's (tolerances, defaults, the
    # claims' harder ranges) alone, issue 27's with every tolerance family (the run of the
    # second pass), or every family (the default)
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    which = (EDGE_FAMILIES if "--edges" in sys.argv else ISSUE27_FAMILIES
             if "--issue27" in sys.argv else [*ISSUE27_FAMILIES, tolerance_cases,
                                              *ISSUE27_ITEM5_FAMILIES]
             if "--trust6" in sys.argv else ISSUE27_ITEM5_FAMILIES
             if "--item5" in sys.argv else FAMILIES)
    main(int(args[0]) if args else 17, which)
