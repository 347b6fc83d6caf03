"""Tracking (adaptivebook.laws.tracking, docs/theory-tracking.md): claims measured on runs."""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pytest
import sympy as sp
from _tracking_ad import vdot_function

import adaptivebook as ab
from adaptivebook import tracking as tr

x1, x2, x3 = sp.symbols("x1 x2 x3")

#: n = 1: x' = theta x^2 + b u;  n = 2: phi_1 = x1^2 != 0 (tuning terms at work);  n = 3 chain
SYSTEMS = {
    1: (ab.scalar_system(), [0.8]),
    2: (ab.StrictFeedback([x1, x2], [[x1**2, 0], [0, x2]]), [0.8, -0.5]),
    3: (ab.StrictFeedback([x1, x2, x3], [[x1**2], [0], [x2 * x3]]), [0.5]),
}
LAM = 0.5
TF = 8.0


def _sig(res, name):
    return res.outputs[res.output_labels.index(name)]


def _run(kind, n, b, tf=TF, **kw):
    system, theta = SYSTEMS[n]
    if kind == "exact":
        ctrl = tr.exact_tracking_controller(system, lam=LAM, k=1, Gamma=0.5,
                                            rho_hat0=0.5 * np.sign(b), **kw)
    else:
        ctrl = tr.nussbaum_tracking_controller(system, lam=LAM, k=1, Gamma=0.5,
                                               nussbaum=ab.SquareCos(), **kw)
    ref = tr.sine_reference(n, [0.5, 0.2], [1.0, 2.3])
    loop = tr.tracking_loop(system.plant(theta=theta, b=b), ctrl, ref)
    return tr.simulate_tracking(loop, tf=tf, x0=[0.3] + [0.0] * (n - 1), rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("n", [1, 2, 3])
@pytest.mark.parametrize("b", [1.5, -1.5])
def test_exact_known_sign_identity_and_envelope(n, b):
    res = _run("exact", n, b)
    assert res.fused
    d = tr.dissipation(res)
    # (T1): V' = -sum (k_i + lambda) s_i^2 exactly, integrated along the run
    assert d["relative"] < 1e-6, d["relative"]
    V, t = d["V"], res.time
    env = np.sqrt(2 * V)
    # the envelope of |e| e^(lambda t) = |s_1| is sqrt(2 V), non-increasing over the whole run
    assert np.all(np.diff(env) <= 1e-7 * env[0])
    s1 = np.abs(_sig(res, "s1"))
    assert np.allclose(s1, np.abs(_sig(res, "e")) * np.exp(LAM * t), rtol=1e-9, atol=1e-12)
    assert np.all(s1 <= env * (1 + 1e-9))
    e = np.abs(_sig(res, "e"))
    assert np.all(e <= math.sqrt(2 * d["V0"]) * np.exp(-LAM * t) * (1 + 1e-9))
    # and it does decay: the envelope lost a real fraction of its size, the error is tracked
    assert env[-1] < 0.9 * env[0]
    assert e[-1] < 0.01 * e[0]
    assert np.all(np.isfinite(res.outputs))


@pytest.mark.parametrize("n", [1, 2, 3])
@pytest.mark.parametrize("b", [1.5, -1.5])
def test_exact_nussbaum_identity_and_envelope(n, b):
    res = _run("nussbaum", n, b)
    d = tr.dissipation(res)
    # (T2): V' = -sum (k_i + lambda) s_i^2 + (b N(xi) + 1) xi', integrated along the run
    assert d["relative"] < 1e-6, d["relative"]
    V, t = d["V"], res.time
    Q = res.quadratures["int_bN1_xi_dot"]
    E = V - Q  # the Nussbaum-corrected energy: non-increasing by (T2)
    assert np.all(np.diff(E) <= 1e-7 * d["V0"])
    s1 = np.abs(_sig(res, "s1"))
    assert np.all(s1 <= np.sqrt(2 * V) * (1 + 1e-9))
    e = np.abs(_sig(res, "e"))
    sup_V = V.max()
    assert np.all(e <= math.sqrt(2 * sup_V) * np.exp(-LAM * t) * (1 + 1e-9))
    # the direction is found: the gain b N(xi) ends negative and the error is tracked
    assert b * _sig(res, "N")[-1] < 0
    assert e[-1] < 0.2 * e[0]


def test_nussbaum_xi_moves_both_ways():
    """In tracking xi' = mu s_n ubar has no sign (the paper's Lemma 1 needs xi' >= 0)."""
    res = _run("nussbaum", 2, -1.5, tf=4.0)
    dxi = np.diff(_sig(res, "xi"))
    assert (dxi > 1e-9).any() and (dxi < -1e-9).any()


def test_frozen_mu_keeps_the_identity_and_restarts_at_T():
    mu_max = math.exp(LAM * 3.0)  # frozen at T = 3 s
    res = _run("exact", 2, 1.5, tf=6.0, mu_max=mu_max)
    assert any(abs(tb - 3.0) < 1e-9 for tb in res.breakpoints)
    mu = _sig(res, "mu")
    assert mu.max() == pytest.approx(mu_max, rel=1e-12)
    assert np.allclose(mu[res.time >= 3.0], mu_max)
    d = tr.dissipation(res)
    assert d["relative"] < 1e-6


def test_practical_tracking_switching_parameters_100s():
    wing = ab.wingrock_system()
    nominal = [-26.6667, 0.67485]
    theta = ab.signals.Switching(nominal, relative=0.02, omega=3.0)
    plant = wing.plant(theta=theta, b=ab.signals.wingrock_b(), name="plant")
    ctrl = tr.practical_tracking_controller(
        wing, lam=0.5, delta=0.6, k=1, Gamma=0.01, rho_hat0=-0.3, mu_max=10.0, eps_w=50.0,
        eps_psi=50.0, sigma=2.0, sigma_rho=2.0, theta_hat0=nominal)
    ref = tr.sine_reference(2, [0.2, 0.1], [0.5, 1.3])
    res = tr.simulate_tracking(tr.tracking_loop(plant, ctrl, ref), tf=100.0, x0=[0.1, 0.0],
                               rtol=1e-7, atol=1e-10)
    assert len(res.breakpoints) > 90  # a restart at every jump of theta(t), b(t) and at T
    bd = tr.practical_bound(res)
    t, e = res.time, bd["e"]
    # the proven bounds, at every sample
    assert np.all(bd["V"] <= bd["V_bound"] * (1 + 1e-6))
    assert np.all(e <= bd["e_bound"] * (1 + 1e-6))
    # every signal bounded over 100 s: V bounded gives s, theta_hat, rho_hat; mu <= mu_max
    assert np.all(np.isfinite(res.outputs)) and np.all(np.isfinite(res.states))
    V_max = bd["V_bound"].max()
    lmax = 0.01  # largest eigenvalue of Gamma: |theta_tilde|^2 <= 2 V lambda_max(Gamma)
    th_hat = res.states[2:4]
    assert np.all(np.linalg.norm(th_hat - np.array(nominal)[:, None], axis=0)
                  <= math.sqrt(2 * V_max * lmax) * (1 + 1e-6))
    assert np.all(_sig(res, "rho_hat") < 0)  # keeps the sign of b (Delta_b rho_hat >= 0)
    late = t > 50.0
    for name in ("x1", "x2", "u"):
        early_max = np.abs(_sig(res, name)[t <= 50.0]).max()
        assert np.abs(_sig(res, name)[late]).max() <= 1.5 * early_max  # no growth
    # the error inside its stated residual radius once converged, and the bound is not vacuous
    assert e[late].max() <= bd["radius"]
    assert bd["radius"] < 0.2  # smaller than the reference's amplitude 0.3
    assert _sig(res, "mu").max() == pytest.approx(10.0)


def test_reference_model_outputs_are_exact_derivatives():
    for n in (1, 2, 3):
        ref = tr.reference_model(n, bandwidth=3.0)
        A, B = ref.A, ref.B
        # state k is y_r^(k): x_k' = x_(k+1) for k < n+1, the outputs are the states
        assert np.allclose(A[:-1], np.eye(n + 1, k=1)[:-1])
        assert np.allclose(ref.C, np.eye(n + 1)) and np.allclose(ref.D, 0)
        assert np.all(np.linalg.eigvals(A).real < 0)
        assert float(ref.dcgain()[0, 0]) == pytest.approx(1.0)
        assert B[-1, 0] == pytest.approx(3.0 ** (n + 1))


def test_sine_reference_derivatives_match_finite_differences():
    ref = tr.sine_reference(3, [0.5, 0.2], [1.0, 2.3], phases=[0.1, -0.4], offset=0.3)
    h, t = 1e-5, 0.7
    y = lambda s: np.asarray(ref.output(s, [], []))  # noqa: E731
    fd = (y(t + h) - y(t - h)) / (2 * h)
    assert np.allclose(fd[:-1], y(t)[1:], rtol=1e-7, atol=1e-8)


def test_square_wave_command_through_reference_model():
    system, theta = SYSTEMS[1]
    ctrl = tr.exact_tracking_controller(system, lam=LAM, k=1, Gamma=0.5, rho_hat0=1.0)
    cmd = tr.SquareWave(amplitude=0.3, period=4.0)
    loop = tr.tracking_loop(system.plant(theta=theta, b=1.5), ctrl, tr.reference_model(1, 2.0),
                            command=cmd)
    res = tr.simulate_tracking(loop, tf=6.0, x0=[0.0], rtol=1e-10, atol=1e-12)
    assert [round(v, 9) for v in res.breakpoints] == [2.0, 4.0]
    assert tr.dissipation(res)["relative"] < 1e-6
    assert np.allclose(_sig(res, "r"), [cmd.value(t) for t in res.time])


def test_generic_path_agrees_with_the_fused_graph():
    system, theta = SYSTEMS[1]
    ctrl = tr.exact_tracking_controller(system, lam=LAM, k=1, Gamma=0.5, rho_hat0=1.0)
    loop = tr.tracking_loop(system.plant(theta=theta, b=1.5), ctrl, tr.reference_model(1, 2.0),
                            command=tr.SquareWave(0.3, 4.0))
    a = tr.simulate_tracking(loop, tf=3.0, x0=[0.3], rtol=1e-10, atol=1e-12, n_points=21)
    g = tr.simulate_tracking(loop, tf=3.0, x0=[0.3], rtol=1e-10, atol=1e-12, n_points=21,
                             fast=False)
    assert a.fused and not g.fused and g.quadratures is None
    assert np.allclose(g.states[:, -1], a.states[:, -1], rtol=1e-6, atol=1e-9)
    assert isinstance(loop, ct.InterconnectedSystem) and loop.ninputs == 0


def test_bad_input_names_the_parameter_and_the_assumption():
    wing = ab.wingrock_system()
    with pytest.raises(ValueError, match="mu_max=inf"):
        tr.practical_tracking_controller(wing, lam=0.5, delta=0.6, k=1, Gamma=0.01,
                                         rho_hat0=-0.3, mu_max=math.inf)
    with pytest.raises(ValueError, match="rho_hat0.*Assumption 2"):
        tr.exact_tracking_controller(wing, lam=0.5, k=1, Gamma=0.1, rho_hat0=0.3,
                                     direction=-1)
    with pytest.raises(ValueError, match="k_2"):
        tr.exact_tracking_controller(wing, lam=0.5, k=[1, -1], Gamma=0.1, rho_hat0=0.3)
    with pytest.raises(ValueError, match="sigma"):
        tr.practical_tracking_controller(wing, lam=0.5, delta=0.6, k=1, Gamma=0.01,
                                         rho_hat0=-0.3, mu_max=10, sigma=0.0)
    ctrl = tr.exact_tracking_controller(wing, lam=0.5, k=1, Gamma=0.1, rho_hat0=0.3)
    with pytest.raises(ValueError, match="yr_d2"):
        tr.tracking_loop(wing.plant(theta=[1.0, 1.0], b=1.0), ctrl, tr.sine_reference(1, [1], [1]))
    with pytest.raises(ValueError, match="command"):
        tr.tracking_loop(wing.plant(theta=[1.0, 1.0], b=1.0), ctrl, tr.reference_model(2))
    loop = tr.tracking_loop(wing.plant(theta=[1.0, 1.0], b=1.0), ctrl,
                            tr.sine_reference(2, [1], [1]))
    with pytest.raises(ValueError, match="ctrl_Gamma"):
        tr.simulate_tracking(loop, 1.0, [0.0, 0.0], params={"ctrl_Gamma": -1.0})


@pytest.mark.parametrize("b_sign", [1, -1])
def test_exact_identity_pointwise(b_sign):
    """(T1) at random points of the state space: V' = -sum (k_i + lambda - lambda(t)) s_i^2."""
    system, theta = SYSTEMS[2]
    ctrl = tr.exact_tracking_controller(system, lam=LAM, k=[1.0, 2.0], Gamma=[[0.5, 0.1],
                                        [0.1, 0.3]], rho_hat0=0.4 * b_sign, mu_max=math.e**1.5)
    b = 1.7 * b_sign
    f, c, _ = vdot_function(ctrl, system, theta, b)
    rng = np.random.default_rng(3)
    T = 3.0  # ln(mu_max) / lambda
    for _ in range(40):
        t = rng.uniform(0, 2 * T)
        args = np.concatenate([[t], rng.normal(size=2), rng.normal(size=3), rng.normal(size=2),
                               [b_sign * rng.uniform(0.1, 2)], theta, [b]])
        V, Vdot, _, _, s1, s2, mu, _, _ = np.asarray(f(args)).ravel()
        lam_t = LAM if t < T else 0.0
        target = -((1.0 + LAM - lam_t) * s1 + (2.0 + LAM - lam_t) * s2)
        assert Vdot == pytest.approx(target, rel=1e-9, abs=1e-9 * (1 + V))


def test_practical_inequality_pointwise():
    """Section 4's V' <= -sum k_i s_i^2 - sigma V_theta - sigma_rho V_rho + mu^2 R_mu + R_sigma."""
    system, l_theta = SYSTEMS[2]
    l_b, delta = -1.8, 0.3
    ctrl = tr.practical_tracking_controller(
        system, lam=LAM, delta=delta, k=[1.0, 1.5], Gamma=0.5, rho_hat0=-0.4, mu_max=math.e,
        eps_w=3.0, eps_psi=2.0, sigma=0.7, sigma_rho=0.9, theta_hat0=[0.2, 0.1])
    f, c, _ = vdot_function(ctrl, system, l_theta, l_b)
    R_mu = 2 * delta / (2 * 3.0) + 1 / (2 * 2.0)
    d0 = np.array(l_theta) - c["theta_hat0"]
    R_sigma = 0.5 * 0.7 * float(d0 @ d0) / 0.5 + 0.9 * abs(l_b) / (2 * 1.0) * (1 / l_b + 0.4) ** 2
    rng = np.random.default_rng(5)
    worst = -np.inf
    for _ in range(60):
        t = rng.uniform(0, 4.0)
        dth = rng.normal(size=2)
        dth *= delta * rng.uniform(0, 1) / np.linalg.norm(dth)  # |Delta_theta| <= delta
        th = np.array(l_theta) + dth
        b = l_b - rng.uniform(0, 0.4)  # same sign as l_b, farther from zero: Delta_b rho_hat >= 0
        args = np.concatenate([[t], rng.normal(size=2), rng.normal(size=3), rng.normal(size=2),
                               [-rng.uniform(0.05, 2)], th, [b]])
        V, Vdot, V_th, V_rho, s1, s2, mu, _, _ = np.asarray(f(args)).ravel()
        rhs = -(1.0 * s1 + 1.5 * s2) - 0.7 * V_th - 0.9 * V_rho + mu**2 * R_mu + R_sigma
        worst = max(worst, Vdot - rhs)
        assert Vdot <= rhs + 1e-9 * (1 + abs(rhs))
    assert worst < 0  # the inequality is checked, not an equality by construction


def test_practical_identity_with_named_terms_pointwise():
    """Section 4's identity for V', term by term, at random points (any theta, b of sign l_b)."""
    system, l_theta = SYSTEMS[2]
    l_b, delta, eps_w, sigma, sigma_rho, gamma_rho = -1.8, 0.3, 3.0, 0.7, 0.9, 1.3
    th0 = np.array([0.2, 0.1])
    ctrl = tr.practical_tracking_controller(
        system, lam=LAM, delta=delta, k=[1.0, 1.5], Gamma=0.5, rho_hat0=-0.4, mu_max=math.e,
        eps_w=eps_w, eps_psi=2.0, sigma=sigma, sigma_rho=sigma_rho, gamma_rho=gamma_rho,
        theta_hat0=th0)
    f, c, outputs = vdot_function(ctrl, system, l_theta, l_b)
    rng = np.random.default_rng(7)
    d = 0.5 * delta * eps_w
    for _ in range(40):
        t = rng.uniform(0, 4.0)
        th = np.array(l_theta) + rng.normal(size=2)
        b = l_b + rng.normal()
        xc = np.concatenate([rng.normal(size=2), [-rng.uniform(0.05, 2)]])
        args = np.concatenate([[t], rng.normal(size=2), rng.normal(size=3), xc, th, [b]])
        V, Vdot = np.asarray(f(args)).ravel()[:2]
        o = outputs(args)
        lam_t = LAM if t < 2.0 else 0.0  # T = ln(e)/lambda = 2 s
        mu, kappa, psi, s1, s2 = o["mu"], o["kappa"], o["psi"], o["s1"], o["s2"]
        w1, w2 = np.array([o["w1_1"], o["w1_2"]]), np.array([o["w2_1"], o["w2_2"]])
        D_th, D_b, rho = th - np.array(l_theta), b - l_b, xc[2]
        th_t, rho_t = np.array(l_theta) - xc[:2], 1 / l_b - rho
        target = (-(1.0 + LAM - lam_t + d * w1 @ w1) * s1**2 - (kappa - lam_t) * s2**2
                  - kappa * D_b * rho * s2**2 + mu * s2 * psi
                  + mu * (s1 * w1 + s2 * w2) @ D_th
                  + sigma * th_t @ (xc[:2] - th0) / 0.5
                  + sigma_rho * abs(l_b) / gamma_rho * rho_t * (rho - (-0.4)))
        assert Vdot == pytest.approx(target, rel=1e-9, abs=1e-9 * (1 + abs(V)))
