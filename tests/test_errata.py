"""Erratum 1 of ERRATA.md, measured: (psi) as printed lacks Gamma in its tuning term."""

import sympy as sp

import adaptivebook as ab
from adaptivebook.analysis import dissipation

X1, X2 = sp.symbols("x1 x2")


def run(printed: bool, gamma: float):
    system = ab.StrictFeedback([X1, X2], [[X1**2, 0], [0, X2]])
    theta = ab.Switching([1.0, -1.0], relative=0.3, omega=3.0)
    plant = system.plant(theta=theta, b=ab.wingrock_b(offset=2.0), name="plant")
    ctrl = ab.theorem1_controller(system, lam=0.5, delta=theta.radius() * 1.01, k=1.0,
                                  Gamma=gamma, rho_hat0=0.5, printed_psi=printed)
    return dissipation(ab.simulate(ab.closed_loop(plant, ctrl), tf=5.0, x0=[1.0, -1.0]))


def test_corrected_psi_keeps_the_lyapunov_inequality():
    assert run(printed=False, gamma=10.0).relative_margin <= 1e-9


def test_printed_psi_breaks_it_when_gamma_is_not_identity():
    assert run(printed=True, gamma=10.0).relative_margin > 1e-2


def test_both_agree_for_the_wing_rock():
    """phi_1 = 0 makes d alpha_1 / d theta_hat = 0: the erratum does not touch Section V."""
    a = ab.derive(ab.wingrock_system(), k=[1, 1], lam=0.6, delta=0.6, eps_psi=1)
    b = ab.derive(ab.wingrock_system(), k=[1, 1], lam=0.6, delta=0.6, eps_psi=1,
                  printed_psi=True)
    assert sp.simplify(a.kappa - b.kappa) == 0
