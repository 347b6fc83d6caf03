"""The expression-graph engine: v0.1 agreement, params without re-deriving, pickles, n = 4.

* tests/data/frozen_design_v01.json holds the v0.1 design (sympy polynomial ring and
  expressions, Hadamard's integral) at random points of 15 systems with n <= 3, written by
  benchmarks/freeze_v01_design.py before the engine replaced it: ``factorization="hadamard"``
  must reproduce it to round-off.
* the default ``"structural"`` factorization must satisfy the identities the proof uses
  (w_i = W_i^T z, psi = psibar^T z, x = M z) at random points, for n up to 5.
"""

import copy
import json
import pickle
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
import sympy as sp

import adaptivebook as ab
from adaptivebook import engine
from adaptivebook.evaluation.analysis import dissipation, signal, state_norm
from adaptivebook.laws.regulation import controller_info
from adaptivebook.synthesis.design import design_graph, sx_recursion

FROZEN = json.loads((Path(__file__).parent / "data" / "frozen_design_v01.json").read_text())


def _system(case):
    xs = sp.symbols(case["states"])
    loc = {str(s): s for s in xs}
    phi = [[sp.sympify(e, locals=loc) for e in row] for row in case["regressors"]]
    return ab.StrictFeedback(list(xs), phi), xs, phi


@pytest.mark.parametrize("name", list(FROZEN))
def test_hadamard_factorization_reproduces_the_v01_design(name):
    case = FROZEN[name]
    system, xs, phi = _system(case)
    poly = all(sp.sympify(e).is_polynomial(*xs) for row in phi for e in row)
    # v0.1 was exact for polynomials (16 nodes integrate degree <= 31 exactly; the
    # degrees here reach 27) and used 8 Gauss-Legendre nodes otherwise
    g = design_graph(system, "hadamard", 16 if poly else 8)
    for p in case["points"]:
        z, kappa, tau = g.evaluate(p["x"], p["theta_hat"], p["mu"], case["k"], case["lam"],
                                   case["delta"], case["eps_psi"], p["Gamma"])
        ref = np.array(p["z"] + [p["kappa"]] + p["tau"])
        got = np.concatenate([z, [kappa], tau])
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-13 * np.abs(ref).max())


def _identity_checks(system, factorization="structural"):
    """Residuals of w_i - W_i^T z, psi - psibar^T z and x - M z as one SX Function."""
    n, q = system.n, system.q
    inputs, d = sx_recursion(system, factorization)
    x = inputs[:n]
    z = d["z"]
    res = [d["psi"] - sum(pb * zi for pb, zi in zip(d["psibar"], z))]
    res += [x[i] - sum(d["M"][i][j] * z[j] for j in range(n)) for i in range(n)]
    for i in range(n):
        for c in range(q):
            res.append(d["w"][i][c] - sum(d["W"][i][j][c] * z[j] for j in range(i + 1)))
    scale = [d["psi"], *[e for w in d["w"] for e in w]]
    return engine.Function("checks", inputs, res), engine.Function("scale", inputs, scale)


X = sp.symbols("x1:6")
FAMILIES = {
    "linear": lambda n: [[X[i], X[0]] for i in range(n)],
    "quadratic": lambda n: [[X[i] ** 2, X[0] * X[i]] for i in range(n)],
    "sin": lambda n: [[sp.sin(X[i]), X[0] * X[i]] for i in range(n)],
}


@pytest.mark.parametrize("family", list(FAMILIES))
@pytest.mark.parametrize("n", [2, 3, 4, 5])
def test_structural_factorization_identities_hold(family, n):
    system = ab.StrictFeedback(X[:n], FAMILIES[family](n))
    checks, scale = _identity_checks(system)
    rng = np.random.default_rng(n)
    for _ in range(10):
        v = np.concatenate([rng.uniform(-1, 1, n), rng.uniform(-1, 1, 2),
                            [np.exp(rng.uniform(0, 2))], rng.uniform(0.5, 2, n),
                            rng.uniform(0.1, 1, 3), [0.5, 0.1, 0.1, 0.5]])
        ref = 1.0 + np.abs(scale(v)).max()
        assert np.abs(checks(v)).max() <= 1e-11 * ref


# ----------------------------------------------------------------------------- params
def _loop(which="theorem2", k=1.0, lam=0.6, delta=0.6, Gamma=1e-3):
    wing = ab.wingrock_system()
    plant = wing.plant(theta=ab.paper.THETA, b=ab.paper.B, name="plant")
    if which == "theorem2":
        ctrl = ab.theorem2_controller(wing, lam=lam, delta=delta, k=k, Gamma=Gamma)
    else:
        ctrl = ab.theorem1_controller(wing, lam=lam, delta=delta, k=k, Gamma=Gamma,
                                      rho_hat0=-0.3)
    return ab.closed_loop(plant, ctrl)


@pytest.mark.parametrize("which", ["theorem1", "theorem2"])
@pytest.mark.parametrize("change", [{"k": [2.0, 0.5]}, {"lam": 0.9}, {"delta": 0.8},
                                    {"Gamma": 0.01}, {"eps_psi": 0.5}],
                         ids=["k", "lam", "delta", "Gamma", "eps_psi"])
def test_params_change_the_law_without_rederiving(which, change):
    """params={"ctrl_<name>": v} gives the run of a controller built with that constant."""
    change = dict(change)
    loop = _loop(which)
    system = ab.loop_parts(loop)[1]._adaptivebook["core"].system
    graphs_before = {k: id(v) for k, v in system._cache.items()}
    via_params = ab.simulate(loop, tf=2.0, x0=ab.paper.X0,
                             params={f"ctrl_{k}": v for k, v in change.items()})
    assert {k: id(v) for k, v in system._cache.items() if k in graphs_before} == graphs_before
    kw = {"k": 1.0, "lam": 0.6, "delta": 0.6, "Gamma": 1e-3}
    wing = ab.wingrock_system()
    plant = wing.plant(theta=ab.paper.THETA, b=ab.paper.B, name="plant")
    eps = change.pop("eps_psi", 1.0)
    kw.update(change)
    if which == "theorem2":
        ctrl = ab.theorem2_controller(wing, eps_psi=eps, **kw)
    else:
        ctrl = ab.theorem1_controller(wing, rho_hat0=-0.3, eps_psi=eps, **kw)
    rebuilt = ab.simulate(ab.closed_loop(plant, ctrl), tf=2.0, x0=ab.paper.X0)
    np.testing.assert_allclose(via_params.states[:, -1], rebuilt.states[:, -1], rtol=1e-12,
                               atol=1e-300)
    default = ab.simulate(loop, tf=2.0, x0=ab.paper.X0)
    assert not np.allclose(default.states[:, -1], via_params.states[:, -1], rtol=1e-6)


@pytest.mark.parametrize("key, value, match", [
    ("ctrl_k", -1.0, r"ctrl_k\[0\].*> 0"),
    ("ctrl_k", [1.0, 2.0, 3.0], "ctrl_k must have n = 2"),
    ("ctrl_lam", 0.0, "ctrl_lam=0"),
    ("ctrl_lam", -0.5, "ctrl_lam=-0.5 must be >= 0"),
    ("ctrl_delta", -1.0, "ctrl_delta=-1.0 must be >= 0"),
    ("ctrl_eps_psi", 0.0, "ctrl_eps_psi=0.0 must be > 0"),
    ("ctrl_Gamma", [[1.0, 2.0], [2.0, 1.0]], "ctrl_Gamma must be positive definite"),
])
def test_params_are_validated_as_in_the_constructor(key, value, match):
    with pytest.raises(ValueError, match=match):
        ab.simulate(_loop(), tf=0.5, x0=ab.paper.X0, params={key: value})


# ----------------------------------------------------------------------------- pickles
def _roundtrips(obj):
    return {"copy": copy.copy(obj), "deepcopy": copy.deepcopy(obj),
            "pickle": pickle.loads(pickle.dumps(obj))}


@pytest.mark.parametrize("which", ["theorem1", "theorem2", "example_c"])
def test_plants_controllers_and_loops_survive_copy_and_pickle(which):
    if which == "example_c":
        plant = ab.scalar_system().plant(theta=ab.Switching([1.0], relative=0.2),
                                         b=ab.wingrock_b(offset=1.0), name="plant")
        ctrl = ab.example_c_controller(lam=0.5, delta=0.25)
        x0, tf = [0.8], 2.0
    else:
        loop = _loop(which)
        plant, ctrl = ab.loop_parts(loop)
        x0, tf = ab.paper.X0, 2.0
    loop = ab.closed_loop(plant, ctrl)
    ref = ab.simulate(loop, tf=tf, x0=x0)
    for how, other in _roundtrips(loop).items():
        res = ab.simulate(other, tf=tf, x0=x0)
        np.testing.assert_array_equal(res.states, ref.states, err_msg=how)
        np.testing.assert_array_equal(res.outputs, ref.outputs, err_msg=how)
    for how, (p2, c2) in {k: (v[0], v[1]) for k, v in
                          {"copy": (copy.copy(plant), copy.copy(ctrl)),
                           "deepcopy": (copy.deepcopy(plant), copy.deepcopy(ctrl)),
                           "pickle": pickle.loads(pickle.dumps((plant, ctrl))),
                           "sys.copy": (plant.copy(), ctrl.copy())}.items()}.items():
        p2.name, c2.name = plant.name, ctrl.name
        res = ab.simulate(ab.closed_loop(p2, c2), tf=tf, x0=x0)
        np.testing.assert_array_equal(res.states, ref.states, err_msg=how)


def test_engine_function_pickles_and_maps():
    x = engine.symbols("x", 2)
    f = engine.Function("f", x, [ca.sin(x[0]) * x[1], x[0] ** 2])
    g = pickle.loads(pickle.dumps(f))
    pts = np.random.default_rng(0).normal(size=(2, 1100))  # more than one mapped chunk
    np.testing.assert_array_equal(f.many(pts), g.many(pts))
    np.testing.assert_allclose(f.many(pts)[0], np.sin(pts[0]) * pts[1], rtol=1e-15)
    np.testing.assert_array_equal(f(pts[:, 7]), f.many(pts)[:, 7])


@pytest.mark.skipif(engine.compiler() is None, reason="no C compiler on this machine")
def test_compiled_function_equals_interpreted(tmp_path, monkeypatch):
    monkeypatch.setenv("ADAPTIVEBOOK_CACHE", str(tmp_path))
    g = design_graph(ab.StrictFeedback(X[:3], FAMILIES["sin"](3)))
    c = engine.Function._from_casadi(g.function.graph, compiled=True)
    assert c.compiled and list(tmp_path.glob("*.so"))
    v = np.random.default_rng(1).uniform(0.1, 1, size=g.function.n_in)
    np.testing.assert_allclose(c(v), g.function(v), rtol=1e-13)


@pytest.mark.skipif(not Path("/proc/self/cmdline").exists(), reason="reads /proc")
def test_a_compiler_that_never_finishes_is_stopped_and_says_so(tmp_path, monkeypatch):
    """zig 0.17 spins forever on a cache folder it cannot create: any compile past its time
    limit is ended, process group and all, and the build says why instead of hanging."""
    import time

    monkeypatch.setenv("ADAPTIVEBOOK_CACHE", str(tmp_path))
    stuck = tmp_path / "cc"
    stuck.write_text("#!/bin/sh\nsleep 61.237\n")
    stuck.chmod(0o755)
    monkeypatch.setenv("CC", str(stuck))
    monkeypatch.setattr(engine, "COMPILE_TIMEOUT_MIN", 1.0)
    monkeypatch.setattr(engine, "COMPILE_TIMEOUT_FACTOR", 0.0)
    t0 = time.perf_counter()
    lib, why = engine.build_cached("k", "int f(void){return 1;}", lambda d: (1, ""),
                                   explain=True)
    assert lib is None and "did not finish within 1 s and was stopped" in why, why
    assert time.perf_counter() - t0 < 30

    def running():
        for cmd in Path("/proc").glob("[0-9]*/cmdline"):
            try:
                if b"61.237" in cmd.read_bytes():
                    return True
            except OSError:
                pass
        return False

    deadline = time.time() + 10
    while running() and time.time() < deadline:
        time.sleep(0.05)
    assert not running()  # the compiler's whole group was ended
    assert not list(tmp_path.glob("*.so")) and not list(tmp_path.glob(".build-*"))


@pytest.mark.skipif(engine.compiler() is None, reason="no C compiler on this machine")
def test_a_build_killed_mid_compile_leaves_no_folder_behind(tmp_path, monkeypatch):
    """SIGKILL skips the temporary folder's clean-up: the next build removes it (its
    process is gone), and leaves a running build's folder and other hosts' alone."""
    import os
    import signal
    import subprocess
    import sys
    import time

    from adaptivebook.core.engine import _build_prefix

    monkeypatch.setenv("ADAPTIVEBOOK_CACHE", str(tmp_path))
    slow = tmp_path / "cc"  # a compiler that takes its time, so the build can be killed
    slow.write_text("#!/bin/sh\nsleep 30\n")
    slow.chmod(0o755)
    code = ("from adaptivebook.core import engine\n"
            "engine.build_cached('k', 'int f(void){return 1;}', lambda d: (1, ''))\n")
    env = {**os.environ, "CC": str(slow)}
    proc = subprocess.Popen([sys.executable, "-c", code], env=env)
    deadline = time.time() + 60
    while not list(tmp_path.glob(".build-*")) and time.time() < deadline:
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    left = list(tmp_path.glob(".build-*"))
    assert len(left) == 1 and left[0].name.startswith(_build_prefix(pid=proc.pid))
    other = tmp_path / ".build-otherhost-1-x"
    other.mkdir()
    running = tmp_path / (_build_prefix() + "x")
    running.mkdir()
    monkeypatch.delenv("CC", raising=False)
    engine.compiler.cache_clear() if hasattr(engine.compiler, "cache_clear") else None
    assert engine.build_cached("k", "int f(void){return 1;}", lambda d: (1, "")) == 1
    assert not left[0].exists() and other.exists() and running.exists()


# ----------------------------------------------------------------------------- n = 4 claims
N4 = {"linear": [[X[0]], [X[1]], [0], [X[3]]],
      "mixed": [[0], [X[0] * X[1]], [0], [sp.sin(X[3])]]}


@pytest.mark.slow
@pytest.mark.parametrize("family", list(N4))
@pytest.mark.parametrize("which", ["theorem1", "theorem2"])
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_n4_claims_on_trajectories(family, which, sign):
    """n = 4: the dissipation inequality, a non-growing envelope |x| e^(lam t), xi >= 0."""
    system = ab.StrictFeedback(X[:4], N4[family])
    theta = ab.Switching([0.4], relative=0.2, omega=2.0)
    delta = 1.05 * theta.radius()
    b = ab.wingrock_b(offset=sign * 1.5, amplitude=0.3, omega=2.0)
    plant = system.plant(theta=theta, b=b, name="plant")
    lam = 0.3
    if which == "theorem1":
        ctrl = ab.theorem1_controller(system, lam=lam, delta=delta, k=1.0, Gamma=0.5,
                                      rho_hat0=sign * 0.5)
    else:
        ctrl = ab.theorem2_controller(system, lam=lam, delta=delta, k=1.0, Gamma=0.5)
    res = ab.simulate(ab.closed_loop(plant, ctrl), tf=4.0, x0=[0.3, -0.2, 0.1, 0.2])
    d = dissipation(res)
    assert d.relative_margin <= 1e-6
    t = np.asarray(res.time)
    env = state_norm(res) * np.exp(lam * t)
    half = t <= t[-1] / 2
    assert env[~half].max() <= env[half].max()
    assert np.all(np.isfinite(res.outputs))
    if which == "theorem2":
        assert signal(res, "xi").min() >= 0.0
        assert d.xi_dot_min >= 0.0
    assert controller_info(ab.loop_parts(res.loop)[1])["core"].n == 4
