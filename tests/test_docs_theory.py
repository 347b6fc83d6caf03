"""The Lyapunov identity derived on docs/theory.md, checked symbolically.

The Theory page states that, with the virtual controls (u4.1), the update law
(adaptive4.1), (adaptive4.2) and psi as in (psi) *with Gamma*, the derivative
of (V1) along the closed loop is exactly

    V' = - sum_{i<n} (k_i + zeta_i - lambda) s_i^2 - (kappa - lambda) s_n^2
         + sum_i mu s_i w_i^T Delta_theta + mu s_n psi - kappa Delta_b rho_hat s_n^2

(before the Young bounds (39), (40) turn it into (dV4.2)), and the same with
(b N(xi) + 1) xi' - kappa s_n^2 ... for Theorem 2 and (V2). This test builds
the design from scratch in sympy (independently of the library), with a
generic symmetric
Gamma and regressors whose first row is non-zero, and checks the identity
exactly (rational arithmetic) at random points, and that the printed (psi)
without Gamma breaks it. zeta_i and kappa are arbitrary non-trivial
polynomials: the identity must hold for any smooth choice.
"""

from __future__ import annotations

import pytest

sp = pytest.importorskip("sympy")


def _setup(n, q, phis):
    xs = sp.symbols(f"x1:{n + 1}", real=True)
    th = sp.Matrix(sp.symbols(f"th1:{q + 1}", real=True))  # theta_hat
    ell = sp.Matrix(sp.symbols(f"l1:{q + 1}", real=True))  # ell_theta
    dlt = sp.Matrix(sp.symbols(f"d1:{q + 1}", real=True))  # Delta_theta(t)
    mu, lam = sp.symbols("mu lam", positive=True)
    ks = sp.symbols(f"k1:{n + 1}", positive=True)
    G = sp.zeros(q, q)
    for i in range(q):
        for j in range(i, q):
            G[i, j] = G[j, i] = sp.Symbol(f"G{i}{j}", real=True)
    phi = [sp.Matrix(p(*xs)) for p in phis]
    return xs, th, ell, dlt, mu, lam, ks, G, phi


def _grad(f, th):
    return sp.Matrix([[sp.diff(f, t) for t in th]])  # 1 x q


def _design(n, q, phis, with_gamma_in_psi=True):
    xs, th, ell, dlt, mu, lam, ks, G, phi = _setup(n, q, phis)
    z, alpha, w, tau, zeta = [], [], [], [], []
    for i in range(n):  # 0-based step i is the paper's step i + 1
        a_prev = alpha[i - 1] if i > 0 else sp.S(0)
        z.append(xs[i] - a_prev)
        w.append(phi[i] - sum((sp.diff(a_prev, xs[j]) * phi[j] for j in range(i)),
                              sp.zeros(q, 1)))
        tau.append((tau[i - 1] if i > 0 else sp.zeros(q, 1)) + mu * w[i] * mu * z[i])
        if i == n - 1:
            break
        # any smooth function of (x_1..x_i, theta_hat, mu) will do
        zeta.append(1 + (i + 2) * xs[i] ** 2 * th[0] + xs[0] * mu / 3 + th[-1] ** 2)
        a = (-(ks[i] + zeta[i]) * z[i] - (z[i - 1] if i > 0 else 0) - (w[i].T * th)[0]
             + (_grad(a_prev, th) * G * tau[i])[0]
             + sum((_grad(alpha[J - 1], th) * G * w[i])[0] * mu * mu * z[J] for J in range(1, i))
             + sum(sp.diff(a_prev, xs[j]) * xs[j + 1] for j in range(i))
             + sp.diff(a_prev, mu) * lam * mu)
        alpha.append(a)
    N = n - 1
    a_prev = alpha[N - 1]
    gam = G if with_gamma_in_psi else sp.eye(q)
    psi = (z[N - 1] + (w[N].T * th)[0]
           - sum(sp.diff(a_prev, xs[j]) * xs[j + 1] for j in range(N))
           - (_grad(a_prev, th) * gam * tau[N])[0]
           - sp.diff(a_prev, mu) * lam * mu
           - sum((_grad(alpha[J - 1], th) * G * w[N])[0] * mu * mu * z[J] for J in range(1, N)))
    kappa = 2 + xs[-1] ** 2 * th[0] + xs[0] * xs[-1] * mu + th[-1] / 5
    return dict(xs=xs, th=th, ell=ell, dlt=dlt, mu=mu, lam=lam, ks=ks, G=G, phi=phi,
                z=z, w=w, tau=tau, zeta=zeta, psi=psi, kappa=kappa)


def _Vdot(d, theorem):
    """V' along the closed loop, and the right-hand side claimed on the Theory page."""
    xs, th, ell, dlt, mu, lam, G, phi = (d[k] for k in
                                         ("xs", "th", "ell", "dlt", "mu", "lam", "G", "phi"))
    n, N = len(xs), len(xs) - 1
    z, kappa = d["z"], d["kappa"]
    theta = ell + dlt
    lb, Db, gr, sg = sp.symbols("l_b Delta_b gamma_rho sg", real=True)
    rho, xi = sp.symbols("rho_hat xi", real=True)
    Nf = sp.Symbol("N_xi", real=True)  # the value N(xi); it is never differentiated
    s = [mu * zi for zi in z]
    if theorem == 1:
        ubar = -kappa * z[N]
        u = rho * ubar
        rho_dot = -gr * sg * mu * s[N] * ubar  # (adaptive4.2), sg = sgn(ell_b)
        xi_dot = sp.S(0)
    else:
        ubar = kappa * z[N]  # (u5.1)
        u = Nf * ubar
        rho_dot = sp.S(0)
        xi_dot = mu * s[N] * ubar
    xdot = [(phi[i].T * theta)[0] + (xs[i + 1] if i < N else (lb + Db) * u) for i in range(n)]
    thdot = G * d["tau"][N]  # (adaptive4.1)

    def D(f):
        return (sum(sp.diff(f, xs[i]) * xdot[i] for i in range(n))
                + sum(sp.diff(f, th[j]) * thdot[j] for j in range(len(th)))
                + sp.diff(f, mu) * lam * mu + sp.diff(f, rho) * rho_dot + sp.diff(f, xi) * xi_dot)

    tt = ell - th  # theta tilde
    Vdot = sum(si * D(si) for si in s) - (tt.T * d["tau"][N])[0]  # Gamma^-1 Gamma tau = tau
    if theorem == 1:  # |ell_b| = sg * ell_b
        Vdot += -(sg * lb) / gr * (1 / lb - rho) * rho_dot
    zeta = d["zeta"]
    claim = (-sum((d["ks"][i] + zeta[i] - lam) * s[i] ** 2 for i in range(N))
             - (kappa - lam) * s[N] ** 2
             + sum(mu * s[i] * (d["w"][i].T * dlt)[0] for i in range(n))
             + mu * s[N] * d["psi"])
    if theorem == 1:
        claim += -kappa * Db * rho * s[N] ** 2
    else:
        claim += ((lb + Db) * Nf + 1) * xi_dot
    return Vdot - claim, sg


def _values_at_random_points(expr, sg, count=3, seed=1):
    """Exact values of ``expr`` at random rational points (sgn(ell_b) = +-1)."""
    import random

    rng = random.Random(seed)
    free = sorted(expr.free_symbols - {sg}, key=str)
    out = []
    for k in range(count):
        point = {v: sp.Rational(rng.randint(-40, 40), rng.randint(1, 9)) for v in free}
        for v in free:  # positive symbols (mu, lam, k_i, gamma_rho) get positive values
            if v.is_positive:
                point[v] = abs(point[v]) + sp.Rational(1, 7)
        point[sg] = 1 if k % 2 == 0 else -1
        out.append(sp.nsimplify(expr.xreplace(point)))
    return out


CASES = {
    # n = 2 with phi_1 != 0, so d alpha_1 / d theta_hat != 0 and the erratum matters.
    "n2": (2, 2, [lambda x1, x2: [x1, x1**2], lambda x1, x2: [x1 * x2, x2]]),
    # n = 3 exercises the double sums of (u4.1) and (psi).
    "n3": (3, 1, [lambda x1, x2, x3: [x1], lambda x1, x2, x3: [x2],
                  lambda x1, x2, x3: [x1 * x3]]),
}


@pytest.mark.parametrize("theorem", [1, 2])
@pytest.mark.parametrize("case", sorted(CASES))
def test_lyapunov_identity_of_the_theory_page(case, theorem):
    n, q, phis = CASES[case]
    diff, sg = _Vdot(_design(n, q, phis), theorem)
    values = _values_at_random_points(diff, sg)
    assert values == [0, 0, 0], f"V' differs from the Theory page's expression: {values}"


def test_printed_psi_without_gamma_breaks_the_identity():
    n, q, phis = CASES["n2"]
    diff, sg = _Vdot(_design(n, q, phis, with_gamma_in_psi=False), 1)
    assert all(v != 0 for v in _values_at_random_points(diff, sg))
