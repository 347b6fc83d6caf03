"""The symbolic design of Section IV, checked against a hand derivation and against itself."""

import numpy as np
import pytest
import sympy as sp

import adaptivebook as ab
from adaptivebook.synthesis.design import derive, hadamard

X1, X2, X3 = sp.symbols("x1 x2 x3")


def test_wingrock_design_matches_hand_derivation():
    """n = 2, phi_1 = 0, phi_2 = [x1, x2], derived by hand from (u4.1)-(u4.2).

    w_1 = 0, W_1 = 0, zeta_1 = lam + delta + 1/(2 eps); alpha_1 = c x1 with
    c = -(k1 + zeta_1); x = M z with M = [[1, 0], [c, 1]]; w_2 = [x1, x2] = M z,
    so W_2 = M^T; psi = z_1 + w_2^T theta_hat - (d alpha_1/d x1) x2
    = (1 + th1) x1 + (th2 - c) x2, hence psibar = M^T [1 + th1, th2 - c];
    kappa = k2 + lam + (delta (|W_2|^2 + 1) + 1/eps + eps |psibar|^2) / 2.
    """
    d = derive(ab.wingrock_system())
    k1, k2 = d.k
    lam, delta, eps = d.lam, d.delta, d.eps_psi
    th1, th2 = d.theta_hat
    c = -(k1 + lam + delta + 1 / (2 * eps))
    M = sp.Matrix([[1, 0], [c, 1]])
    psibar = M.T * sp.Matrix([1 + th1, th2 - c])
    W2 = M.T
    kappa = k2 + lam + (delta * (sum(e**2 for e in W2) + 1) + 1 / eps
                        + eps * sum(e**2 for e in psibar)) / 2
    assert sp.simplify(d.alpha[0] - c * X1) == 0
    assert sp.simplify(d.W[1] - W2) == sp.zeros(2, 2)
    assert d.W[0] == sp.zeros(1, 2)
    assert sp.simplify(d.psibar - psibar) == sp.zeros(2, 1)
    assert sp.simplify(d.kappa - kappa) == 0
    assert sp.simplify(d.zeta[0] - (lam + delta + 1 / (2 * eps))) == 0
    mu = d.mu
    assert sp.simplify(d.tau[1] - mu**2 * (X2 - c * X1) * sp.Matrix([X1, X2])) == sp.zeros(2, 1)


def test_wingrock_numeric_code_matches_hand_formulas():
    """The generated evaluator gives the hand-derived kappa and tau at random points."""
    k1, k2, lam, delta, eps = 1.0, 1.0, 0.6, 0.6, 1.0
    d = derive(ab.wingrock_system(), k=[k1, k2], lam=lam, delta=delta, eps_psi=eps)
    rng = np.random.default_rng(0)
    c = -(k1 + lam + delta + 1 / (2 * eps))
    for _ in range(20):
        x = rng.normal(size=2)
        th = rng.normal(size=2)
        mu = float(np.exp(rng.uniform(0, 3)))
        z, kappa, tau = d.evaluate(x, th, mu, 1e-3 * np.eye(2))
        z2 = x[1] - c * x[0]
        pb = np.array([1 + th[0] + c * (th[1] - c), th[1] - c])
        kap = k2 + lam + 0.5 * (delta * (2 + c**2 + 1) + 1 / eps + eps * pb @ pb)
        np.testing.assert_allclose(z, [x[0], z2], rtol=1e-13)
        np.testing.assert_allclose(kappa, kap, rtol=1e-13)
        np.testing.assert_allclose(tau, mu**2 * z2 * x, rtol=1e-13)


def test_hadamard_exact_for_polynomials_and_accurate_otherwise():
    x, y = sp.symbols("x y")
    f = 3 * x**3 * y + x * y**2 - 2 * y
    g = hadamard(f, [x, y])
    assert sp.expand(g[0] * x + g[1] * y - f) == 0
    h = hadamard(sp.sin(x) * y + sp.cos(y) - 1, [x, y])
    fn = sp.lambdify([x, y], h[0] * x + h[1] * y - (sp.sin(x) * y + sp.cos(y) - 1))
    rng = np.random.default_rng(1)
    for xv, yv in rng.uniform(-2.5, 2.5, size=(20, 2)):
        assert abs(fn(xv, yv)) < 1e-13


CASES = {
    "n3-poly": ([X1, X2, X3], [[X1**2], [0], [0]]),
    "n3-cross": ([X1, X2, X3], [[0], [X1 * X2], [0]]),
    "n2-sin": ([X1, X2], [[sp.sin(X1)], [X1 * X2]]),
    "n2-q2": ([X1, X2], [[X1, 0], [0, X2**2]]),
}


@pytest.mark.parametrize("key", list(CASES))
def test_factorizations_hold_at_random_points(key):
    """w_i = W_i^T z_1..i, psi = psibar^T z and x = M z, at random (x, theta_hat, mu, Gamma)."""
    states, phi = CASES[key]
    system = ab.StrictFeedback(states, phi)
    d = derive(system, k=[1.0] * system.n, lam=0.5, delta=0.4, eps_psi=2.0)
    n = system.n
    args = list(states) + list(d.theta_hat) + [d.mu] + d.gamma_symbols()
    z = sp.Matrix(d.z)
    checks = [d.psi - (d.psibar.T * z)[0, 0]]
    checks += [e for e in (sp.Matrix(states) - d.M * z)]
    for i in range(n):
        checks += [e for e in (d.w[i] - d.W[i].T * z[: i + 1, :])]
    fn = sp.lambdify(args, checks, "math")
    scale = sp.lambdify(args, [d.psi] + list(d.w[-1]), "math")
    rng = np.random.default_rng(7)
    for _ in range(15):
        vals = list(rng.uniform(-1.2, 1.2, size=len(args)))
        vals[n + system.q] = float(np.exp(rng.uniform(0, 2)))  # mu >= 1
        res = np.abs(fn(*vals))
        ref = 1.0 + max(abs(v) for v in scale(*vals))
        assert res.max() <= 1e-10 * ref


@pytest.mark.parametrize("key", list(CASES))
def test_generated_code_equals_direct_evaluation(key):
    """The expression graph's numbers vs the sympy recursion evaluated in mpmath."""
    states, phi = CASES[key]
    system = ab.StrictFeedback(states, phi)
    d = derive(system, k=[1.0] * system.n, lam=0.5, delta=0.4, eps_psi=2.0)
    args = list(states) + list(d.theta_hat) + [d.mu] + d.gamma_symbols()
    direct = sp.lambdify(args, list(d.z) + [d.kappa] + list(d.tau[-1]), "mpmath")
    rng = np.random.default_rng(3)
    n, q = system.n, system.q
    for _ in range(10):
        x = rng.uniform(-1, 1, size=n)
        th = rng.uniform(-1, 1, size=q)
        mu = float(np.exp(rng.uniform(0, 2)))
        G = rng.uniform(0.1, 1.0, size=len(d.gamma_symbols()))
        Gm = np.zeros((q, q))
        Gm[np.triu_indices(q)] = G
        Gm = Gm + np.triu(Gm, 1).T
        z, kappa, tau = d.evaluate(x, th, mu, Gm)
        ref = [float(v) for v in direct(*x, *th, mu, *G)]
        got = list(z) + [kappa] + list(tau)
        np.testing.assert_allclose(got, ref, rtol=1e-9, atol=1e-12)


def test_states_named_x0_x1_evaluate_correctly():
    """States called x0, x1 (the names sympy gives its temporaries) keep their meaning."""
    x0, x1 = sp.symbols("x0 x1")
    system = ab.StrictFeedback([x0, x1], [[x0**2], [x0 * x1]])
    d = derive(system, k=[1.0, 1.0], lam=0.5, delta=0.3, eps_psi=1.0)
    args = [x0, x1] + list(d.theta_hat) + [d.mu] + d.gamma_symbols()
    direct = sp.lambdify(args, list(d.z) + [d.kappa], "math")
    vals = dict(x=[0.3, -0.7], th=[0.2], mu=1.7, G=[0.5])
    z, kappa, _ = d.evaluate(vals["x"], vals["th"], vals["mu"], [[0.5]])
    ref = direct(*vals["x"], *vals["th"], vals["mu"], *vals["G"])
    np.testing.assert_allclose(list(z) + [kappa], ref, rtol=1e-12)


def test_latex_display_of_derived_quantities():
    d = derive(ab.wingrock_system())
    text = d.latex("alpha", 1)
    assert text.startswith(r"\alpha_{1} = ") and r"\zeta_{1}" in text and "z_{1}" in text
    assert "x_{1}" in d.latex("alpha", 1, expanded=True)
    # the compact form exists for any n, with the previous step's partial derivatives
    x = sp.symbols("x1:6")
    big = derive(ab.StrictFeedback(x, [[xi, x[0]] for xi in x]))
    assert r"\frac{\partial \alpha_{3}}{\partial \hat\theta}" in big.latex("alpha", 4)
    assert r"\int_0^1" in big.latex("W", 2)
    assert d.latex("kappa").startswith(r"\kappa = ")
    with pytest.raises(ValueError, match="indexed"):
        d.latex("alpha")


def test_design_is_cached_and_symbolic_constants_stay_symbols():
    system = ab.wingrock_system()
    assert derive(system) is derive(system)
    d = derive(system)
    assert {str(s) for s in d.kappa.free_symbols} >= {"k2", "lam", "delta", "eps_psi"}
