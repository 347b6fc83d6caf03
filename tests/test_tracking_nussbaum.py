"""Practical tracking with a Nussbaum gain: time-varying theta(t), b(t) of unknown sign.

``tracking.practical_nussbaum_tracking_controller`` and the bounds of the
docs page "Tracking", section 6 (``tracking.practical_nussbaum_bound``):

* (N1), proven: ``V(t) <= R/c + (V(0) - R/c) e^(-c t) + J(t)`` with ``J`` the
  discounted wrong-direction cost of the Nussbaum gain along the run's own
  ``xi(t)``, and ``|e(t)| <= sqrt(2 V_bound(t)) / mu(t)``;
* (N2), proven on the finite horizon ``[0, t_f]``: ``xi <= xi_star(V(0) + R t_f)``
  (the paper's Lemma 1 argument with ``c_0 = V(0) + R t_f``) and
  ``V <= V_horizon``;
* measured, not proven: that ``xi`` stays bounded beyond the horizon (it creeps
  up: the leftover of theta(t), b(t) keeps ``s_n != 0``).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp
from _tracking_ad import vdot_function

import adaptivebook as ab
from adaptivebook import tracking as tr

NOMINAL = np.asarray(ab.paper.THETA_NOMINAL, float)
TF = 100.0
LAM = 0.5


def _sig(res, name):
    return res.outputs[res.output_labels.index(name)]


def _wingrock_run(b_sign):
    """Section V plant, the paper's switching theta(t) and b(t) = +-(2 + 0.2 sgn(sin 3t) cos t)."""
    wing = ab.wingrock_system()
    plant = wing.plant(theta=ab.paper.THETA, b=ab.signals.wingrock_b(offset=2.0 * b_sign),
                       name="plant")
    ctrl = tr.practical_nussbaum_tracking_controller(
        wing, lam=LAM, delta=0.6, k=1, Gamma=0.01, mu_max=10.0, eps_w=50.0, eps_psi=50.0,
        sigma=2.0, theta_hat0=NOMINAL)
    ref = tr.sine_reference(2, [0.2, 0.1], [0.5, 1.3])
    return tr.simulate_tracking(tr.tracking_loop(plant, ctrl, ref), tf=TF, x0=[0.1, 0.0],
                                rtol=1e-7, atol=1e-10)


@pytest.fixture(scope="module", params=[-1, 1], ids=["b<0", "b>0"])
def run(request):
    res = _wingrock_run(request.param)
    return request.param, res, tr.practical_nussbaum_bound(res)


def test_every_signal_bounded_and_inside_the_proven_bounds(run):
    """(N1) and (N2) at every sample of 100 s of switching theta(t), b(t): proven bounds."""
    b_sign, res, bd = run
    assert res.fused and len(res.breakpoints) > 90  # restarts at every jump and at T
    assert bd["sign"] == b_sign and bd["b_lo"] == pytest.approx(1.8, abs=1e-6)
    assert bd["b_hi"] == pytest.approx(2.2, abs=1e-6)
    assert np.all(np.isfinite(res.outputs)) and np.all(np.isfinite(res.states))
    t, V = res.time, bd["V"]
    # (N1): at t = 0 it is an equality, so the tolerance is relative round-off only
    assert np.all(V <= bd["V_bound"] * (1 + 1e-9) + 1e-12)
    assert np.all(bd["e"] <= bd["e_bound"] * (1 + 1e-9) + 1e-12)
    # (N2): xi below xi_star, V below V_horizon over the whole horizon
    xi = bd["xi"]
    assert math.isfinite(bd["xi_star"]) and bd["xi_star"] < ab.nussbaum.sin_exp.xi_max
    assert xi.max() <= bd["xi_star"]
    assert V.max() <= bd["V_horizon"]
    # every signal bounded: theta_hat inside the ball V_horizon gives (lambda_max(Gamma) = 0.01)
    th_hat = np.vstack([res.states[res.state_labels.index(f"ctrl_theta_hat{j}")]
                        for j in (1, 2)])
    assert np.all(np.linalg.norm(th_hat - NOMINAL[:, None], axis=0)
                  <= math.sqrt(2 * bd["V_horizon"] * 0.01))
    # N(xi) bounded by its largest value on [xi0, xi_star], which the proof allows
    grid = np.linspace(0.0, bd["xi_star"], 20001)
    N = _sig(res, "N")
    assert np.all(np.isfinite(N))
    assert np.abs(N).max() <= np.abs(ab.nussbaum.sin_exp.many(grid)).max() * (1 + 1e-9)
    # no growth once the Nussbaum transient is over
    mid, late = (t > 25.0) & (t <= 50.0), t > 50.0
    for name in ("x1", "x2", "u", "xi", "kappa"):
        assert np.abs(_sig(res, name)[late]).max() <= 1.5 * np.abs(_sig(res, name)[mid]).max()


def test_xi_nonnegative_nondecreasing_and_the_integrated_inequality(run):
    """xi' = kappa s_n^2 >= 0 (what Lemma 1 needs); V - V(0) - int (bN+1) xi' <= R t (proven)."""
    _, res, bd = run
    xi = bd["xi"]
    assert xi[0] == 0.0 and xi.min() >= -1e-12
    assert np.all(np.diff(xi) >= -1e-9 * (1 + np.abs(xi[1:])))
    # the quadrature int_0^t (b(tau) N(xi) + 1) xi' uses the true b(t): an independent check
    Q = res.quadratures["int_bN1_xi_dot"]
    assert np.all(bd["V"] - bd["V"][0] - Q <= bd["R"] * res.time + 1e-9 * (1 + np.abs(Q)))


def test_error_inside_the_residual_after_the_transient(run):
    """After 50 s the proven bound is the known-sign radius sqrt(2 R/c)/mu_max (proven, with
    the run's xi); the measured error is far inside it (measured)."""
    b_sign, res, bd = run
    t = res.time
    late = t > 50.0
    known_sign = math.sqrt(2 * bd["R"] / bd["c"]) / 10.0
    assert bd["e_bound"][late].max() <= known_sign * (1 + 1e-3)  # J(t) has died out
    assert bd["e"][late].max() <= bd["e_bound"][late].max()
    assert known_sign < 0.2  # smaller than the reference's amplitude 0.3: not vacuous
    # measured: the late error is far smaller than the bound (the numbers for the docs)
    assert bd["e"][late].max() < 0.1 * known_sign
    # the transient is where the two signs differ: b > 0 meets the wrong lobe of
    # sin(xi) e^(xi^2) on [0, pi], V and u spike (the spike's height depends on the solver and
    # the sampling: measured 32-1255 for max V) and xi ends past pi, in the right lobe
    if b_sign > 0:
        assert bd["xi"][-1] > math.pi and bd["V"].max() > 100 * bd["V"][0]
    else:
        assert bd["xi"][-1] < math.pi and bd["V_horizon"] < 2.0


def test_dead_zone_keeps_bound_n1_along_a_run():
    """With a dead zone on xi' (d0 = 0.01, b < 0, 20 s): (N1) with J driven by kappa s_n^2
    holds at every sample (proven); (N2) is not claimed. Whether the zone stops the creep of
    xi is measured only (docs, section 6), not asserted here."""
    wing = ab.wingrock_system()
    plant = wing.plant(theta=ab.paper.THETA, b=ab.paper.B, name="plant")
    ctrl = tr.practical_nussbaum_tracking_controller(
        wing, lam=LAM, delta=0.6, k=1, Gamma=0.01, mu_max=10.0, eps_w=50.0, eps_psi=50.0,
        sigma=2.0, theta_hat0=NOMINAL, dead_zone=0.01)
    res = tr.simulate_tracking(tr.tracking_loop(plant, ctrl, tr.sine_reference(
        2, [0.2, 0.1], [0.5, 1.3])), tf=20.0, x0=[0.1, 0.0], rtol=1e-7, atol=1e-10)
    bd = tr.practical_nussbaum_bound(res)
    z = np.hypot(_sig(res, "z1"), _sig(res, "z2"))
    assert (z < 0.01).mean() > 0.1 and (z > 0.01).mean() > 0.1  # the zone is met, both ways
    assert np.all(bd["V"] <= bd["V_bound"] * (1 + 1e-9) + 1e-12)
    assert np.all(bd["e"] <= bd["e_bound"] * (1 + 1e-9) + 1e-12)
    # xi' = f kappa s_n^2 >= 0 exactly (pointwise test below); on the samples, the solver's
    # dense output (rtol = 1e-7) wiggles by up to 1e-7 where f reaches 0 (measured 9.7e-8)
    assert np.all(np.diff(bd["xi"]) >= -1e-6 * (1 + bd["xi"][1:])) and bd["xi"].min() >= 0
    assert bd["xi_star"] == math.inf and bd["V_horizon"] == math.inf


# ----------------------------------------------------------------------------- pointwise
x1, x2, x3 = sp.symbols("x1 x2 x3")
SYSTEMS = {
    1: (ab.scalar_system(), np.array([0.8])),
    2: (ab.StrictFeedback([x1, x2], [[x1**2, 0], [0, x2]]), np.array([0.8, -0.5])),
    3: (ab.StrictFeedback([x1, x2, x3], [[x1**2], [0], [x2 * x3]]), np.array([0.5])),
}


def _controller(system, n, **kw):
    return tr.practical_nussbaum_tracking_controller(
        system, lam=LAM, delta=0.3, k=[1.0, 1.5, 0.8][:n], Gamma=0.5, mu_max=math.e,
        eps_w=3.0, eps_psi=2.0, sigma=0.7, theta_hat0=[0.2, 0.1][:system.q], **kw)


@pytest.mark.parametrize("n,d0", [(1, 0.0), (2, 0.0), (3, 0.0), (2, 0.8)])
def test_identity_with_named_terms_pointwise(n, d0):
    """V' = -sum_{i<n} (k_i + lam - lam(t) + d|w_i|^2) s_i^2 - (kappa - lam(t)) s_n^2
    + mu s_n psi + sum_i mu s_i w_i' Delta_theta + sigma theta_tilde' Gamma^-1 (theta_hat -
    theta_hat0) + (b N(xi) + 1) kappa s_n^2, any theta, any b of either sign; xi' = f kappa
    s_n^2 with f = max(0, 1 - d0/|z|) (f = 1 without a dead zone: the term is (bN+1) xi')."""
    system, l_theta = SYSTEMS[n]
    q, k = system.q, [1.0, 1.5, 0.8][:n]
    ctrl = _controller(system, n, dead_zone=d0)
    f, _, outputs = vdot_function(ctrl, system, l_theta)
    th0, d = np.array([0.2, 0.1][:q]), 0.5 * 0.3 * 3.0
    N = ab.nussbaum.sin_exp
    rng = np.random.default_rng(11)
    fs = []
    for _ in range(40):
        t = rng.uniform(0, 4.0)  # T = ln(e)/lambda = 2 s: both sides of the freezing
        th = l_theta + rng.normal(size=q)
        b = rng.choice([-1, 1]) * rng.uniform(0.2, 3.0)
        xc = np.concatenate([rng.normal(size=q), [rng.uniform(0.0, 3.0)]])
        args = np.concatenate([[t], rng.normal(size=n), rng.normal(size=n + 1), xc, th, [b]])
        V, Vdot, _, _, *_, xi_dot, _ = np.asarray(f(args)).ravel()
        o = outputs(args)
        lam_t = LAM if t < 2.0 else 0.0
        s = np.array([o[f"s{i + 1}"] for i in range(n)])
        w = np.array([[o[f"w{i + 1}_{c + 1}"] for c in range(q)] for i in range(n)])
        mu, kappa, psi = o["mu"], o["kappa"], o["psi"]
        z = np.array([o[f"z{i + 1}"] for i in range(n)])
        fz = max(0.0, 1.0 - d0 / np.linalg.norm(z))
        fs.append(fz)
        assert xi_dot == pytest.approx(fz * kappa * s[-1] ** 2, rel=1e-12, abs=1e-300)
        assert xi_dot >= 0
        assert o["N"] == pytest.approx(N(xc[q]), rel=1e-12)
        th_t = l_theta - xc[:q]
        target = (-sum((k[i] + LAM - lam_t + d * w[i] @ w[i]) * s[i] ** 2 for i in range(n - 1))
                  - (kappa - lam_t) * s[-1] ** 2 + mu * s[-1] * psi
                  + mu * (s @ w) @ (th - l_theta)
                  + 0.7 * th_t @ (xc[:q] - th0) / 0.5
                  + (b * o["N"] + 1) * kappa * s[-1] ** 2)
        assert Vdot == pytest.approx(target, rel=1e-9,
                                     abs=1e-9 * (1 + abs(V) + kappa * s[-1] ** 2))
    if d0 > 0:  # the dead zone was met: inside (f = 0), across and outside it
        assert min(fs) == 0.0 and any(0.0 < fz < 1.0 for fz in fs)


@pytest.mark.parametrize("n", [2, 3])
def test_young_bounded_inequality_pointwise(n):
    """V' <= -sum k_i s_i^2 - sigma V_theta + mu^2 R_mu + R_sigma + (b N + 1) xi' for
    |theta - ell_theta| <= delta and any b (its sign and size enter only the last term)."""
    system, l_theta = SYSTEMS[n]
    q, k, delta = system.q, np.array([1.0, 1.5, 0.8][:n]), 0.3
    ctrl = _controller(system, n)
    f, _, outputs = vdot_function(ctrl, system, l_theta)
    R_mu = n * delta / (2 * 3.0) + 1 / (2 * 2.0)
    d0 = l_theta - np.array([0.2, 0.1][:q])
    R_sigma = 0.5 * 0.7 * float(d0 @ d0) / 0.5
    rng = np.random.default_rng(13)
    worst = -np.inf
    for _ in range(60):
        t = rng.uniform(0, 4.0)
        dth = rng.normal(size=q)
        dth *= delta * rng.uniform(0, 1) / np.linalg.norm(dth)
        b = rng.choice([-1, 1]) * rng.uniform(0.2, 3.0)
        xc = np.concatenate([rng.normal(size=q), [rng.uniform(0.0, 3.0)]])
        args = np.concatenate([[t], rng.normal(size=n), rng.normal(size=n + 1), xc,
                               l_theta + dth, [b]])
        V, Vdot, V_th, _, *_, xi_dot, _ = np.asarray(f(args)).ravel()
        o = outputs(args)
        s = np.array([o[f"s{i + 1}"] for i in range(n)])
        rhs = (-(k @ s**2) - 0.7 * V_th + o["mu"] ** 2 * R_mu + R_sigma
               + (b * o["N"] + 1) * xi_dot)
        worst = max(worst, Vdot - rhs)
        assert Vdot <= rhs + 1e-9 * (1 + abs(rhs) + abs(xi_dot))
    assert worst < 0  # an inequality that is checked, not an identity by construction


# ----------------------------------------------------------------------------- bad params
def test_bad_params_name_the_parameter_and_the_assumption():
    wing = ab.wingrock_system()
    kw = dict(lam=0.5, delta=0.6, k=1, Gamma=0.01, mu_max=10.0)
    make = tr.practical_nussbaum_tracking_controller
    with pytest.raises(ValueError, match="mu_max=inf"):
        make(wing, **{**kw, "mu_max": math.inf})
    with pytest.raises(ValueError, match=r"nussbaum=.*not an enhanced.*Definition 1"):
        make(wing, nussbaum=ab.SquareCos(), **kw)
    with pytest.raises(TypeError, match="nussbaum"):
        make(wing, nussbaum=lambda xi: xi, **kw)
    with pytest.raises(ValueError, match=r"xi0=-1.*Definition 1"):
        make(wing, xi0=-1.0, **kw)
    with pytest.raises(ValueError, match="sigma"):
        make(wing, sigma=0.0, **kw)
    with pytest.raises(ValueError, match=r"delta.*Assumption 1"):
        make(wing, **{**kw, "delta": -0.1})
    with pytest.raises(ValueError, match=r"dead_zone=-0.1 must be >= 0"):
        make(wing, dead_zone=-0.1, **kw)
    with pytest.raises(ValueError, match="k_1"):
        make(wing, **{**kw, "k": [0.0, 1.0]})
    # allowed on request, as for Theorem 2's controller
    assert make(wing, nussbaum=ab.SquareCos(), allow_non_enhanced=True, **kw).nstates == 3
    # params overridden at simulation time are checked too, naming the prefixed param
    loop = tr.tracking_loop(wing.plant(theta=NOMINAL, b=-2.0), make(wing, **kw),
                            tr.sine_reference(2, [0.2], [0.5]))
    with pytest.raises(ValueError, match=r"ctrl_xi0.*Definition 1"):
        tr.simulate_tracking(loop, 1.0, [0.0, 0.0], params={"ctrl_xi0": -0.5})
    with pytest.raises(ValueError, match="ctrl_sigma"):
        tr.simulate_tracking(loop, 1.0, [0.0, 0.0], params={"ctrl_sigma": 0.0})
