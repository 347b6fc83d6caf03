"""The remedies of docs/limitations.md (``mu_max``, ``dead_zone``), measured on trajectories.

Section V's wing rock (Theorem 2 unless said otherwise) with the blocks of
:mod:`adaptivebook.model.blocks`. Every bound below is a stated limit the run must
stay under, not a recorded value: see docs/limitations.md for the numbers
measured when the bounds were chosen.
"""

from __future__ import annotations

import math
import warnings

import casadi as ca
import numpy as np
import pytest
import sympy as sp

import adaptivebook as ab
from adaptivebook import blocks, validation
from adaptivebook import paper as P
from adaptivebook.laws.regulation import dead_zone_factor
from adaptivebook.synthesis.design import design_graph

WING = ab.wingrock_system()


def _ctrl(kind="Theorem2", **kw):
    common = dict(lam=P.LAM, delta=P.DELTA, k=P.K, Gamma=P.GAMMA, eps_psi=P.EPS_PSI)
    common.update(kw)
    if kind == "Theorem2":
        return ab.theorem2_controller(WING, **common)
    return ab.theorem1_controller(WING, rho_hat0=P.RHO_HAT0, **common)


def _loop(ctrl, noise=None, limit=None):
    sensor = [blocks.sensor_noise(noise, ["x1", "x2"])] if noise is not None else []
    actuator = [blocks.saturation(limit)] if limit else []
    return ab.closed_loop(WING.plant(theta=P.THETA, b=P.B), ctrl, actuator=actuator,
                          sensor=sensor)


def _sig(res, name):
    return np.asarray(ab.analysis.signal(res, name), float)


# ----------------------------------------------------------------------------- defaults
@pytest.mark.parametrize("kind", ["Theorem1", "Theorem2"])
def test_defaults_change_nothing(kind):
    """mu_max = inf and dead_zone = 0 give the paper's law and trajectory.

    Two checks: a run of a controller built with the options passed explicitly
    and overridden through ``params`` equals the one built without them; and
    the law equals the design recursion evaluated directly (``u = -+ N kappa
    z_n`` from :func:`design_graph` with ``mu = e^(lambda t)``) at random points,
    so the comparison does not rest on the new graph alone.
    """
    base = _ctrl(kind)
    other = _ctrl(kind, mu_max=50.0, dead_zone=0.3)
    params = {"ctrl_mu_max": math.inf, "ctrl_dead_zone": 0.0}
    r0 = ab.simulate(_loop(base), tf=6.0, x0=P.X0)
    r1 = ab.simulate(_loop(other), tf=6.0, x0=P.X0, params=params)
    assert r0.time.shape == r1.time.shape and np.array_equal(r0.time, r1.time)
    scale = np.max(np.abs(r0.states), axis=1, keepdims=True)
    assert np.all(np.abs(r0.states - r1.states) <= 1e-12 * scale)
    # the law against the recursion itself
    core = ab.controller_info(base)["core"]
    g = design_graph(WING)
    rng = np.random.default_rng(3)
    c = core.constants(base.params)
    for _ in range(20):
        t = rng.uniform(0, 30)
        x, th = rng.normal(size=2), rng.normal(size=2)
        last = abs(rng.normal()) if kind == "Theorem2" else -abs(rng.normal())
        mu = math.exp(P.LAM * t)
        z, kappa, tau = g.evaluate(x, th, mu, c["k"], c["lam"], c["delta"], c["eps_psi"],
                                   c["Gamma"])
        if kind == "Theorem2":
            u_ref = float(ab.nussbaum.sin_exp(last)) * kappa * z[-1]
        else:
            u_ref = last * (-kappa * z[-1])
        u = core.outfcn(t, np.append(th, last), x, base.params)[0]
        assert u == pytest.approx(u_ref, rel=1e-12, abs=1e-300)
        dxc = core.updfcn(t, np.append(th, last), x, base.params)
        assert np.allclose(dxc[:2], c["Gamma"] @ tau, rtol=1e-12, atol=0)


# ----------------------------------------------------------------------------- mu_max
@pytest.mark.parametrize("kind", ["Theorem1", "Theorem2"])
def test_mu_frozen_and_dissipation_on_both_sides(kind):
    mu_max = 5.0
    ctrl = _ctrl(kind, mu_max=mu_max)
    core = ab.controller_info(ctrl)["core"]
    T = math.log(mu_max) / P.LAM
    assert core.breakpoints(ctrl.params, 0.0, 10.0) == [pytest.approx(T, rel=1e-15)]
    assert core.breakpoints(ctrl.params, T, 10.0) == []
    res = ab.simulate(_loop(ctrl), tf=10.0, x0=P.X0)
    t, mu = res.time, _sig(res, "mu")
    assert mu.max() <= mu_max * (1 + 1e-12)
    before = t < T
    assert np.allclose(mu[before], np.exp(P.LAM * t[before]), rtol=1e-12)
    assert np.allclose(mu[~before], mu_max, rtol=1e-12)
    assert any(abs(s["t0"] - T) < 1e-12 for s in res.segments), "no solver restart at T"
    d = ab.analysis.dissipation(res)
    assert d.claimed and d.freeze_time == pytest.approx(T)
    assert d.margin_before <= 1e-6 * d.V0 and d.margin_after <= 1e-6 * d.V0
    assert d.jump_at_sample
    # n = 2: alpha_1 does not depend on mu, so with lambda kept in the damping V is continuous
    assert abs(d.V_jump) <= 1e-9 * d.V_s_before_jump
    # the state still converges after T, at no guaranteed rate
    assert ab.analysis.state_norm(res)[-1] < 1e-6


def test_jump_of_V_at_T_is_measured_for_n4():
    """n = 4: alpha_3 contains d alpha_2/d mu lambda(t) mu, so z_4 and V jump at T."""
    xs = sp.symbols("x1:5")
    system = ab.StrictFeedback(list(xs), [[xs[0] ** 2], [0], [0], [0]])
    ctrl = ab.theorem1_controller(system, lam=0.5, delta=0.0, k=1, Gamma=0.5, rho_hat0=0.5,
                                  mu_max=1.5)
    res = ab.simulate(ab.closed_loop(system.plant(theta=[0.5], b=1.5), ctrl), tf=8.0,
                      x0=[0.5, 0.0, 0.0, 0.0])
    d = ab.analysis.dissipation(res)
    assert d.margin_before <= 1e-6 * d.V0 and d.margin_after <= 1e-6 * d.V0
    # a jump far above round-off (V_s is ~1e-1 at T here; round-off is ~1e-16 of it)
    assert abs(d.V_jump_vs_V_s) > 1e-6 and abs(d.V_jump) > 1e-8
    # An interval straddling T sees the jump. Split any t1 < T <= t2 at T:
    # D(t2) - D(t1) = [D(T-) - D(t1)] + V_jump + [D(t2) - D(T+)], so the straddling margin
    # is at most margin_before + V_jump + margin_after; and the pair (last sample before T,
    # first sample at or after T) gives at least V_jump less what the solver dissipated on
    # that last interval, D(t_last) - D(T-), computed here from the run (not assumed small:
    # it depends on where the samples fall).
    t, D = np.asarray(d.time), np.asarray(d.D)
    j = int(np.searchsorted(t, d.freeze_time))  # first sample at or after T
    assert d.jump_at_sample, "the solver restarts at T, so a sample sits exactly at T"
    D_left = D[j] - d.V_jump  # D(T-): the states are continuous at T, V jumps by V_jump
    dissipated_last = D[j - 1] - D_left
    assert dissipated_last >= -1e-6 * d.V0  # the inequality holds up to T-
    assert d.margin_straddling >= d.V_jump - dissipated_last - 1e-12 * d.V0
    assert d.margin_straddling <= d.margin_before + max(d.V_jump, 0.0) + d.margin_after \
        + 1e-12 * d.V0


def test_finite_horizon_disappears_with_mu_max():
    system = ab.scalar_system()
    lam = 20.0
    t_over = validation.overflow_horizon(lam)
    out = {}
    for mm in (math.inf, 1e6):
        ctrl = ab.theorem1_controller(system, lam=lam, delta=0.0, k=1.0, Gamma=0.5,
                                      rho_hat0=0.5, mu_max=mm)
        loop = ab.closed_loop(system.plant(theta=[0.8], b=1.5), ctrl)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", validation.HorizonWarning)
            try:
                out[mm] = ab.simulate(loop, tf=1.5 * t_over, x0=[0.5])
            except ab.SimulationError as err:
                out[mm] = err
    assert isinstance(out[math.inf], ab.SimulationError)
    assert abs(out[math.inf].t - t_over) < 0.5, out[math.inf].t
    assert "mu^2" in str(out[math.inf])
    res = out[1e6]
    assert not isinstance(res, ab.SimulationError)
    assert abs(_sig(res, "x")[-1]) < 1e-10 and _sig(res, "mu").max() <= 1e6 * (1 + 1e-12)


# ----------------------------------------------------------------------------- validation
@pytest.mark.parametrize("value, exc, text", [
    (0.5, ValueError, ">= 1"), (float("nan"), ValueError, ">= 1"), ("big", TypeError, "real"),
    (-math.inf, ValueError, ">= 1")])
def test_mu_max_rejected(value, exc, text):
    with pytest.raises(exc, match=text) as info:
        _ctrl(mu_max=value)
    assert "mu_max" in str(info.value)
    ctrl = _ctrl()
    with pytest.raises(exc, match="ctrl_mu_max"):
        ab.simulate(_loop(ctrl), tf=0.1, x0=P.X0, params={"ctrl_mu_max": value})


@pytest.mark.parametrize("value, exc", [(-1e-3, ValueError), (float("nan"), ValueError),
                                        (math.inf, ValueError), ("wide", TypeError)])
def test_dead_zone_rejected(value, exc):
    with pytest.raises(exc) as info:
        _ctrl("Theorem1", dead_zone=value)
    assert "dead_zone" in str(info.value)
    with pytest.raises(exc, match="ctrl_dead_zone"):
        ab.simulate(_loop(_ctrl()), tf=0.1, x0=P.X0, params={"ctrl_dead_zone": value})


def test_mu_max_one_is_accepted_and_never_scales():
    res = ab.simulate(_loop(_ctrl(mu_max=1.0)), tf=2.0, x0=P.X0)
    assert np.all(_sig(res, "mu") == 1.0)


# ----------------------------------------------------------------------------- dead zone
def test_dead_zone_factor_is_finite_and_exact():
    z = ca.SX.sym("z", 2)
    d0 = ca.SX.sym("d0")
    f = dead_zone_factor([z[0], z[1]], d0)
    F = ca.Function("F", [z, d0], [f, ca.jacobian(f, z)])
    for zz in ([0.0, 0.0], [1e-200, 0.0], [0.3, 0.4], [1e3, -2.0]):
        for dd in (0.0, 1e-3, 0.5):
            val, jac = (np.asarray(v, float) for v in F(zz, dd))
            val = val.item()
            assert np.all(np.isfinite(val)) and np.all(np.isfinite(jac)), (zz, dd)
            nz = math.hypot(*zz)
            want = 1.0 if dd == 0 else max(0.0, 1 - dd / nz) if nz > 0 else 0.0
            assert val == pytest.approx(want, rel=1e-15, abs=0)
            if dd == 0:
                assert val == 1.0 and np.all(jac == 0)


def test_dead_zone_stops_adaptation_and_is_not_claimed():
    d0 = 0.05
    res = ab.simulate(_loop(_ctrl(dead_zone=d0)), tf=6.0, x0=P.X0)
    t = res.time
    Z = np.vstack([_sig(res, "z1"), _sig(res, "z2")])
    inside = np.linalg.norm(Z, axis=0) <= d0
    xi, th = _sig(res, "xi"), _sig(res, "theta_hat1")
    t_in = t[np.flatnonzero(~inside)[-1]]
    assert t_in < 4.0  # the error enters the zone and stays
    # from then on no estimate moves (0.5 s later: the solver's interpolant has forgotten the
    # last step with f > 0)
    after = t > t_in + 0.5
    assert np.ptp(xi[after]) <= 1e-12 * xi[-1] and np.ptp(th[after]) <= 1e-12 * abs(th[-1])
    assert np.ptp(xi[t <= t_in]) > 1e-3  # it did adapt outside the zone
    with pytest.warns(UserWarning, match="dead zone"):
        d = ab.analysis.dissipation(res)
    assert d.claimed is False and "not claimed" in d.why_not and "dead_zone" in d.why_not
    # xi' = f kappa s_n^2 >= 0 on every sample (the law), xi non-decreasing up to the solver's
    # dense-output interpolation (measured: 5e-11 of xi)
    assert d.xi_dot_min >= 0.0
    assert np.all(np.diff(xi) >= -1e-9 * xi.max())


# ----------------------------------------------------------------------------- the issue
#: the remedy of the issue's test (docs/limitations.md: chosen from the notebook's sweep)
MU_MAX, DEAD_ZONE, NOISE = 1e3, 5e-3, 1e-3


def test_noise_plain_fails_remedy_bounded_over_100s():
    """Issue 11: noise of amplitude 1e-3 breaks the plain design before 100 s; the remedy holds."""
    noise = blocks.SineNoise(NOISE, dim=2)
    with pytest.raises(ab.SimulationError) as info, warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        ab.simulate(_loop(_ctrl(), noise=noise), tf=100.0, x0=P.X0)
    assert info.value.t < 100.0
    res = ab.simulate(_loop(_ctrl(mu_max=MU_MAX, dead_zone=DEAD_ZONE), noise=noise), tf=100.0,
                      x0=P.X0)
    t = res.time
    assert t[-1] == pytest.approx(100.0)
    xn = ab.analysis.state_norm(res)
    u, xi, mu = _sig(res, "u"), _sig(res, "xi"), _sig(res, "mu")
    th = np.vstack([_sig(res, "theta_hat1"), _sig(res, "theta_hat2")])
    # every signal bounded over 100 s (limits stated, not recorded)
    assert xn.max() < 5.0 and np.abs(u).max() < 100.0
    assert 0.0 <= xi.min() and xi.max() < 3.0 and np.abs(th).max() < 1e-2
    assert mu.max() <= MU_MAX * (1 + 1e-12)
    # the residual: after the transient the error is inside the dead zone and stays there,
    # so no estimate moves (xi and theta_hat constant over the second half)
    late = t >= 50.0
    Z = np.vstack([_sig(res, "z1"), _sig(res, "z2")])
    assert np.linalg.norm(Z, axis=0)[late].max() <= DEAD_ZONE
    assert xn[late].max() <= DEAD_ZONE
    assert np.ptp(xi[late]) == 0.0 and np.all(np.ptp(th[:, late], axis=1) == 0.0)
    assert np.abs(u[late]).max() < 0.1


# ----------------------------------------------------------------------------- saturation
def test_saturation_breaks_the_nussbaum_search_and_the_remedies_do_not_help():
    r10 = {}
    for name, kw in (("plain", {}), ("remedy", dict(mu_max=MU_MAX, dead_zone=1e-4))):
        with pytest.raises(ab.SimulationError) as info:
            ab.simulate(_loop(_ctrl(**kw), limit=10.0), tf=5.0, x0=P.X0)
        r10[name] = info.value.t
    assert r10["plain"] < 1.0 and r10["remedy"] < 1.0
    # Theorem 1 (known sign: no search) copes with the same limit; |u| <= 20 holds for Theorem 2
    for ctrl, lim in ((_ctrl("Theorem1"), 10.0), (_ctrl(mu_max=MU_MAX, dead_zone=1e-4), 20.0)):
        res = ab.simulate(_loop(ctrl, limit=lim), tf=5.0, x0=P.X0)
        assert ab.analysis.state_norm(res)[-1] < 1e-4
        assert np.abs(_sig(res, "sat_u")).max() <= lim
