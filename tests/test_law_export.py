"""The law in readable and reusable form (issue 30, item 5): named signals and the expanded
u, the law as generated C, the linearization along a run, the story plot; and the
factorization of non-polynomial regressors (item 6)."""

from __future__ import annotations

import math
import shutil
import subprocess

import casadi as ca
import matplotlib
import numpy as np
import pytest
import sympy as sp

import adaptivebook as ab
from adaptivebook.core.validation import InputError
from adaptivebook.laws import tracking as tr
from adaptivebook.laws.base import law_of

matplotlib.use("Agg")

X1, X2, X3 = sp.symbols("x1 x2 x3")
#: the researcher's plant of issue 30 (n = 3, q = 4)
RESEARCHER = ab.StrictFeedback(
    [X1, X2, X3], [[X1 * sp.cos(X1), 0, 0, 0], [0, X2**3 / (1 + X1**2), 0, 0],
                   [0, 0, sp.tanh(X3), X1 * X2]], name="researcher")


# ----------------------------------------------------------------------------- 5a named signals
def test_steps_name_every_signal_and_the_expanded_u_matches_the_numbers():
    d = ab.derive(ab.wingrock_system(), k=[1, 1], lam=0.6, delta=0.6, eps_psi=1)
    names = [name for name, _, _ in d.steps("theorem2")]
    for want in ("z1", "w1", "tau1", "zeta1", "alpha1", "dalpha1_dx1", "z2", "psi", "kappa",
                 "ubar", "u", "theta_hat_dot", "xi_dot"):
        assert want in names
    tex = d.steps_latex("theorem2")
    assert tex.startswith("\\begin{aligned}") and "\\alpha_{1} &=" in tex
    assert "_{1}_{" not in tex  # no double subscripts
    # the expanded u of Theorem 1 against the controller's own graph at random points
    u = d.u_expanded("theorem1", max_ops=100_000)
    ctrl = ab.theorem1_controller(ab.wingrock_system(), lam=0.6, delta=0.6, k=1,
                                  Gamma=[[0.3, 0.1], [0.1, 0.2]], rho_hat0=-0.7)
    law = law_of(ctrl)
    rng = np.random.default_rng(3)
    fsym = sp.lambdify([X1, X2, *d.theta_hat, d.mu, sp.Symbol("rho_hat", real=True),
                        *d.gamma_symbols()], u)
    for _ in range(5):
        x, th = rng.normal(size=2), rng.normal(size=2)
        rho, t = -abs(rng.normal()), abs(rng.normal())
        mu = math.exp(0.6 * t)
        got = law.outfcn(t, np.r_[th, rho], x, ctrl.params)[0]
        want = fsym(*x, *th, mu, rho, 0.3, 0.1, 0.2)
        assert got == pytest.approx(want, rel=1e-10, abs=1e-12)


def test_the_expanded_u_is_refused_past_max_ops_with_its_size():
    d = ab.derive(ab.wingrock_system())
    with pytest.raises(ValueError, match=r"operations .* more than max_ops=10: read steps"):
        d.u_expanded(max_ops=10)
    with pytest.raises(ValueError, match=r"expanded kappa has \d+ operations"):
        d.expanded(max_ops=5)
    assert "kappa" in d.expanded(max_ops=100_000)
    with pytest.raises(ValueError, match="law="):
        d.steps("theorem3")


# ----------------------------------------------------------------------------- 5b the law as C
def _controllers():
    wing = ab.wingrock_system()
    yield ab.theorem1_controller(wing, lam=0.6, delta=0.6, k=1, Gamma=1e-3, rho_hat0=-0.3)
    yield ab.theorem2_controller(RESEARCHER, lam=0.5, delta=0.3, k=1, Gamma=0.1,
                                 mu_max=50.0)
    yield tr.exact_tracking_controller(RESEARCHER, lam=0.5, k=1, Gamma=1.0, rho_hat0=1.0)


@pytest.mark.parametrize("k", range(3))
def test_the_generated_c_compiles_and_gives_the_graphs_u(tmp_path, k):
    from adaptivebook.laws.export import law_signature, write_law_c

    ctrl = list(_controllers())[k]
    law = law_of(ctrl)
    path = write_law_c(ctrl, tmp_path / "law.c", name="mylaw")
    src = path.read_text()
    sig = law_signature(ctrl)
    assert "inputs (flat" in src and ", ".join(sig["out"][:3]) in src
    cc = shutil.which("gcc") or shutil.which("cc")
    if cc is None:
        pytest.skip("no C compiler")
    so = tmp_path / "law.so"
    subprocess.run([cc, "-O1", "-fPIC", "-shared", str(path), "-o", str(so), "-lm"],
                   check=True, timeout=300)
    step = ca.external("mylaw_step", str(so))
    out = ca.external("mylaw_out", str(so))
    rng = np.random.default_rng(k)
    ni, ns = len(law.inputs), law.nstates
    for _ in range(5):
        t = float(rng.uniform(0, 3))
        x = rng.normal(scale=0.5, size=ni)
        xc = law.initial_state(ctrl.params) + rng.normal(scale=0.1, size=ns)
        flat = np.concatenate([[t], x, xc, sig["p"]])
        y_c = np.asarray(out(flat), float).ravel()
        y_py = law.outfcn(t, xc, x, ctrl.params)
        assert y_c[0] == pytest.approx(y_py[0], rel=1e-12, abs=1e-14)  # u
        np.testing.assert_allclose(y_c, y_py, rtol=1e-12, atol=1e-14)
        d_c = np.asarray(step(flat), float).ravel()[1:1 + ns]
        np.testing.assert_allclose(d_c, law.updfcn(t, xc, x, ctrl.params), rtol=1e-12,
                                   atol=1e-14)


def test_write_law_c_refuses_what_it_cannot_write(tmp_path):
    from adaptivebook.core.validation import InputError, InputTypeError
    from adaptivebook.laws.export import write_law_c

    ctrl = next(_controllers())
    with pytest.raises(InputError, match="name="):
        write_law_c(ctrl, tmp_path / "a.c", name="9bad")
    with pytest.raises(InputError, match=r"must end in \.c"):
        write_law_c(ctrl, tmp_path / "a.txt")
    with pytest.raises(InputTypeError, match="not a controller adaptivebook built"):
        write_law_c(ab.wingrock_system().plant(theta=[0, 0], b=1.0), tmp_path / "a.c")


# ----------------------------------------------------------------------------- 5c linearize
def _fd_jacobian(loop, t, X, params, h=1e-6):
    f = lambda v: np.asarray(loop.dynamics(t, v, [], params), float)  # noqa: E731
    J = np.empty((X.size, X.size))
    for j in range(X.size):
        e = np.zeros(X.size)
        e[j] = h * max(1.0, abs(X[j]))
        J[:, j] = (f(X + e) - f(X - e)) / (2 * e[j])
    return J


@pytest.mark.parametrize("which", ["Theorem2", "exact", "MRAC"])
def test_linearize_along_a_run_matches_finite_differences(which):
    from adaptivebook.sim.simulator import example_loop

    loop, x0, tf = example_loop(which)
    res = ab.simulate(loop, tf, x0)
    for frac in (0.13, 0.37, 0.81):  # at samples inside a segment: state and signals exact
        j = int(np.argmin(np.abs(res.time - frac * tf)))
        t = float(res.time[j])
        lin = ab.analysis.linearize(res, t)
        assert lin.A.shape == (loop.nstates, loop.nstates) and lin.ninputs == 1
        J = _fd_jacobian(loop, t, res.states[:, j], res.sim_params)
        scale = max(1.0, float(np.max(np.abs(J))))
        assert np.max(np.abs(lin.A - J)) <= 1e-6 * scale
    # B: the plant's response to a disturbance at its input, b(t) at the last state
    i = list(loop.state_labels).index(next(s for s in loop.state_labels
                                           if s.startswith(loop.plant.name + "_")))
    assert np.any(lin.B[i:i + loop.plant.nstates] != 0)


def test_linearize_is_not_only_at_t0():
    res = ab.simulate(ab.paper.section5_loops()["Theorem1"], tf=2.0, x0=ab.paper.X0)
    A0, A1 = ab.analysis.linearize(res, 0.0).A, ab.analysis.linearize(res, 1.5).A
    assert np.max(np.abs(A0 - A1)) > 1e-3
    with pytest.raises(InputError, match="outside the run"):
        ab.analysis.linearize(res, 3.0)


# ----------------------------------------------------------------------------- 5d the story
@pytest.mark.parametrize("which", ["Theorem1", "Theorem2", "III-A", "exact",
                                   "practical_nussbaum", "MRAC"])
def test_the_story_plot_of_every_loop_kind(which):
    from adaptivebook.sim.simulator import example_loop

    loop, x0, tf = example_loop(which)
    res = ab.simulate(loop, tf, x0)
    axes = res.plot()
    law = law_of(loop.controller)
    assert axes[0].get_yscale() == "log"
    labels = axes[0].get_legend_handles_labels()[1]
    try:
        lam = law.rate(res.params)
    except InputError:
        lam = None
    if lam:
        assert f"N e^(-{lam:g} t)" in labels  # the envelope the law claims
        env = axes[0].get_lines()[1].get_ydata()
        err = ab.analysis.state_norm(res)
        assert np.all(err <= env * (1 + 1e-9) + 1e-300)
    else:
        assert len(labels) == 1
    drawn = {ln.get_label() for ax in axes for ln in ax.get_lines()}
    assert set(s for s in law.states if s != "xi") <= drawn  # the estimates
    if "xi" in law.states:
        assert "xi" in drawn
    assert len(axes) in (3, 4)
    matplotlib.pyplot.close("all")


# ----------------------------------------------------------------------------- 6 factorization
def test_exact_factors_where_sympy_divides():
    from adaptivebook.synthesis.design import factorization_error, hadamard

    xs = [X1, X2, X3]
    assert hadamard(X1 * sp.cos(X1), xs) == [sp.cos(X1), 0, 0]
    assert hadamard(X2 / (1 + X2**2), xs) == [0, 1 / (X2**2 + 1), 0]
    g = hadamard(sp.tanh(X3), xs, 4)  # tanh(x3)/x3 is not smooth as written: quadrature
    assert any(isinstance(e, sp.Float) for e in sp.preorder_traversal(g[2]))
    exact = ab.StrictFeedback([X1, X2], [[X1 * sp.cos(X1)], [X2 / (1 + X2**2)]])
    X = 30 * np.random.default_rng(0).normal(size=(20, 2))
    assert factorization_error(exact, X, 1) < 1e-12  # one node: nothing is a quadrature


def test_raising_quad_nodes_reduces_the_error_at_large_states():
    from adaptivebook.synthesis.design import factorization_error

    rng = np.random.default_rng(1)
    X = rng.normal(size=(40, 3))
    X = 30 * X / np.linalg.norm(X, axis=1)[:, None]  # |x| = 30
    errs = [factorization_error(RESEARCHER, X, m) for m in (8, 16, 32)]
    assert errs[0] > 1e-2  # the 8-node quadrature of tanh(x3) at |x| ~ 30
    assert errs[1] < 1e-2 * errs[0] and errs[2] < 1e-3 * errs[1]


def test_quad_nodes_is_a_validated_parameter_of_the_factories():
    from adaptivebook.core.validation import InputError

    sysm = ab.StrictFeedback([X1, X2], [[0], [sp.tanh(X2)]])
    c8 = ab.theorem1_controller(sysm, lam=0.5, delta=0.1, k=1, Gamma=0.1, rho_hat0=1.0)
    c32 = ab.theorem1_controller(sysm, lam=0.5, delta=0.1, k=1, Gamma=0.1, rho_hat0=1.0,
                                 quad_nodes=32)
    assert law_of(c32).quad_nodes == 32
    x = np.array([25.0, -30.0])
    k8, k32 = (law_of(c).kappa_at(c.params, x) for c in (c8, c32))
    assert k8 != k32  # the graph follows the nodes
    t2 = ab.theorem2_controller(sysm, lam=0.5, delta=0.1, k=1, Gamma=0.1, quad_nodes=12)
    assert law_of(t2).quad_nodes == 12
    for bad in (0, 65, 2.5, True, "8"):
        with pytest.raises(InputError, match="quad_nodes"):
            ab.theorem1_controller(sysm, lam=0.5, delta=0.1, k=1, Gamma=0.1, rho_hat0=1.0,
                                   quad_nodes=bad)
    import pickle

    again = pickle.loads(pickle.dumps(c32))
    assert law_of(again).quad_nodes == 32
