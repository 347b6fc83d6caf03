"""Issue 9: one test per row of its table (and its list of smaller cases).

Each input here was accepted silently or failed misleadingly before the
validation layer (:mod:`adaptivebook.core.validation`). A test asserts the clear
error (its type and that the message names the parameter and the reason), or
the behaviour the issue asks for (atomic output, a lock, deterministic SVGs).
"""

from __future__ import annotations

import json
import math
import os
import re
import signal
import subprocess
import sys
import time
import warnings
import xml.dom.minidom
from pathlib import Path

import control as ct
import numpy as np
import pytest
import sympy as sp

import adaptivebook as ab
from adaptivebook import studies
from adaptivebook import validation as v
from adaptivebook.apps.cli import main

WING = ab.wingrock_system()
X1, X2 = sp.symbols("x1 x2")
FIGS = ["fig1_states", "fig2_input", "fig3_estimates", "fig4_rho_xi_N", "fig5_parameters"]


def t1(**kw):
    args = dict(lam=0.6, delta=0.6, k=[1.0, 1.0], Gamma=1e-3, rho_hat0=-0.3)
    args.update(kw)
    return ab.theorem1_controller(WING, **args)


def t2(**kw):
    args = dict(lam=0.6, delta=0.6, k=[1.0, 1.0], Gamma=1e-3)
    args.update(kw)
    return ab.theorem2_controller(WING, **args)


def plant(b=None, theta=None, name="plant"):
    return WING.plant(theta=ab.paper.THETA if theta is None else theta,
                      b=ab.paper.B if b is None else b, name=name)


@pytest.fixture(scope="module")
def t1_loop():
    return ab.closed_loop(plant(), t1())


@pytest.fixture(scope="module")
def t2_loop():
    return ab.closed_loop(plant(), t2())


def scalar_loop(ctrl, b=1.0, theta=1.0):
    return ab.closed_loop(ab.scalar_system().plant(theta=theta, b=b), ctrl)


# ----------------------------------------------------------------------------- row 1: params keys
UNKNOWN_KEYS = ["ctrl_Gama", "Gamma", "ctrl_xi_0", "ctrl_gamma_rho", "plant_theta", "ctrl_lam"]


@pytest.mark.parametrize("key", UNKNOWN_KEYS)
def test_row1_unknown_params_keys_are_errors_naming_the_key_and_the_valid_ones(t2_loop, key):
    if key in t2_loop.params:  # the new engine makes ctrl_lam a param of Theorem 2
        pytest.skip(f"{key} is a param of this controller")
    with pytest.raises(v.InputError, match=rf"unknown parameter '{key}'.*valid keys are .*"
                                           r"ctrl_Gamma"):
        ab.simulate(t2_loop, tf=0.1, x0=ab.paper.X0, params={key: 0.5})


def test_row1_check_params_names_the_owner_and_suggests_the_close_key(t2_loop):
    parts = ab.loop_parts(t2_loop)
    with pytest.raises(v.InputError, match=r"'ctrl_Gama' for controller 'ctrl'.*did you mean "
                                           r"'ctrl_Gamma'\?"):
        v.check_params({"ctrl_Gama": 0.5}, parts)
    with pytest.raises(v.InputError, match=r"'ctrl_gamma_rho'.*a Nussbaum controller has no "
                                           r"rho_hat"):
        v.check_params({"ctrl_gamma_rho": 1.0}, parts)
    with pytest.raises(v.InputError, match=r"'plant_theta' for plant 'plant'.*"
                                           r"StrictFeedback\.plant\(theta="):
        v.check_params({"plant_theta": 1.0}, parts)
    assert v.check_params({"ctrl_Gamma": 0.01}, parts) == {"ctrl_Gamma": 0.01}


def test_row1_a_user_subsystem_may_read_its_own_unprefixed_keys():
    # outside an all-adaptivebook loop only adaptivebook's prefixes are checked
    user = ct.nlsys(lambda t, x, u, p: -x, None, inputs=1, states=1, name="user")
    v.check_params({"my_gain": 2.0}, [user, t2()])
    with pytest.raises(v.InputError, match=r"unknown parameter 'ctrl_Gama'"):
        v.check_params({"ctrl_Gama": 2.0}, [user, t2()])


# ----------------------------------------------------------------------------- row 2: Section III
@pytest.mark.parametrize("params, match", [
    ({"ctrl_k": -1}, r"ctrl_k=-1 must be > 0 \(k > 0 in \(u3"),
    ({"ctrl_delta": -1}, r"ctrl_delta=-1 must be >= 0.*Assumption 1"),
    ({"ctrl_damping": 5}, r"ctrl_damping=5 must be True/False \(or 1/0\)"),
    ({"ctrl_lam": -0.5}, r"ctrl_lam=-0\.5 must be >= 0"),
])
def test_row2_section3_params_get_the_constructors_checks(params, match):
    loop = scalar_loop(ab.example_b_controller(lam=1.0, delta=0.5))
    with pytest.raises(ValueError, match=match):
        ab.simulate(loop, tf=0.5, x0=[1.0], params=params)


def test_row2_the_section3_rules_have_one_source_the_law():
    """check_param (what the constructor, the params cache and simulate all call) applies
    the Section III rules; no second copy elsewhere (issue 25: ctrl_delta=0.5 for III-A
    passed check_param and was refused by simulate)."""
    law_a = ab.controller_info(ab.example_a_controller(lam=1.0))["core"]
    law_b = ab.controller_info(ab.example_b_controller(lam=1.0, delta=0.5))["core"]
    with pytest.raises(v.InputError, match=r"ctrl_k=-1 must be > 0"):
        law_b.check_param("k", -1)
    with pytest.raises(v.InputError, match=r"ctrl_delta=0\.5 must be 0 \(Section III-A"):
        law_a.check_param("delta", 0.5)
    assert law_b.check_param("damping", True).tolist() == [1.0]
    assert not hasattr(v, "check_section3_params") and not hasattr(v, "SECTION3_RULES")


# ----------------------------------------------------------------------------- row 3: full x0
@pytest.mark.parametrize("rho", [0.0, 0.3])
def test_row3_full_loop_x0_with_a_bad_rho_hat_is_refused(t1_loop, rho):
    x0 = [-1.0, 2.5, 0.0, 0.0, rho]
    with pytest.raises(v.InputError, match=r"rho_hat\(0\) = .* nonzero with the sign of the "
                                           r"control direction -1.*Assumption 2"):
        ab.simulate(t1_loop, tf=0.1, x0=x0)


def test_row3_full_loop_x0_with_a_negative_xi_is_refused(t2_loop):
    with pytest.raises(v.InputError, match=r"xi\(0\) = -1 .* >= 0 \(Definition 1"):
        ab.simulate(t2_loop, tf=0.1, x0=[-1.0, 2.5, 0.0, 0.0, -1.0])


# ----------------------------------------------------------------------------- row 4: prefixes
def test_row4_two_controllers_with_one_prefix_are_refused():
    a, b = t2(name="ctrl_a"), t2(name="ctrl_b", Gamma=0.5)
    with pytest.raises(v.InputError, match=r"'ctrl_a' and 'ctrl_b' both use the params prefix "
                                           r"'ctrl_'.*share ctrl_Gamma"):
        v.check_unique_prefixes([a, b])
    v.check_unique_prefixes([a, t2(name="c2", prefix="c2_")])


def test_row4_an_interconnect_of_two_loops_sharing_a_prefix_is_refused_by_simulate():
    l1 = ab.closed_loop(plant(name="p1"), t2(name="c1"), name="l1")
    l2 = ab.closed_loop(plant(name="p2"), t2(name="c2", Gamma=0.5), name="l2")
    both = ct.interconnect([l1, l2], inplist=[], outlist=["l1.x1", "l2.x1"], name="both")
    with pytest.raises(v.InputError, match=r"both use the params prefix 'ctrl_'"):
        ab.simulate(both, tf=0.1, x0=np.zeros(both.nstates))


# ----------------------------------------------------------------------------- row 5: III-A/B, b
@pytest.mark.parametrize("factory", [lambda: ab.example_a_controller(lam=1.0),
                                     lambda: ab.example_b_controller(lam=1.0, delta=0.5)],
                         ids=["example_a", "example_b"])
def test_row5_section3ab_laws_refuse_a_plant_with_b_not_one(factory):
    with pytest.raises(v.InputError, match=r"x' = u \+ a x\^2 \(b = 1\), but this plant's b\(t\)"
                                           r" is 0\.1.*example_c_controller"):
        scalar_loop(factory(), b=0.1)
    scalar_loop(factory(), b=1.0)  # b = 1 is the law's plant


# ----------------------------------------------------------------------------- row 6: horizon
def _b_flips_at_25():
    return ab.Custom(lambda t: -2.0 if t < 25.0 else 2.0, nominal=-2.0,
                     breakpoints=lambda t0, tf: [25.0])


@pytest.mark.parametrize("factory", [t1, t2], ids=["theorem1", "theorem2"])
def test_row6_b_changing_sign_after_20s_is_caught_over_the_simulated_horizon(factory):
    loop = ab.closed_loop(plant(b=_b_flips_at_25()), factory())  # fine on [0, 20]
    with pytest.raises(v.InputError, match=r"b\(t\) changes sign or vanishes at t = 25 s "
                                           r"\(within the simulated \[0, 30\] s\)"):
        ab.simulate(loop, tf=30.0, x0=ab.paper.X0)


def test_row6_theta_leaving_delta_after_20s_warns_over_the_simulated_horizon():
    nominal = ab.paper.THETA_NOMINAL
    theta = ab.Custom(lambda t: nominal * (1.0 if t < 20.5 else 1.05), nominal=nominal,
                      breakpoints=lambda t0, tf: [20.5])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        loop = ab.closed_loop(plant(theta=theta), t2())  # nothing to say on [0, 20]
    with pytest.warns(UserWarning, match=r"theta\(t\) varies by 1\.33.*delta=0\.6 \(first at "
                                         r"t = 20\.5 s of \[0, 30\] s\).*Assumption 1"):
        ab.simulate(loop, tf=30.0, x0=ab.paper.X0)


# ----------------------------------------------------------------------------- row 7: segments
@pytest.mark.parametrize("omega, tf", [(1e5, 5.0), (1e6, 1.0), (1e6, 10.0)])
def test_row7_a_fast_switching_signal_is_refused_at_once_with_the_numbers(omega, tf):
    theta = ab.Switching(ab.paper.THETA_NOMINAL, relative=0.02, omega=omega)
    loop = ab.closed_loop(plant(theta=theta), t2())
    n = math.floor(omega * tf / math.pi) + math.floor(3.0 * tf / math.pi) + 1  # theta, b jumps
    with pytest.MonkeyPatch.context() as mp, pytest.raises(
            v.SegmentBudgetError, match=rf"{n} solver segments over \[0, {tf:g}\] s"
                                                   r" \(the solver restarts at every jump of "
                                                   r"theta\(omega=.*GB of samples.*refused above "
                                                   r"50000"):
        mp.setattr(sys.modules["adaptivebook.integration.backends"], "solve_ivp",
                   lambda *a, **k: pytest.fail("integrated"))
        ab.simulate(loop, tf=tf, x0=ab.paper.X0)


def test_row7_count_segments_matches_the_listed_jumps():
    for omega, phase, t0, tf in [(3.0, 0.0, 0.0, 10.0), (-3.0, 0.4, 0.1, 10.0), (7.0, 1.0, 2.0,
                                                                                   9.5)]:
        s = ab.Switching([1.0], omega=omega, phase=phase)
        assert s.n_breakpoints(t0, tf) == len(s.breakpoints(t0, tf))
        b = ab.wingrock_b(omega=omega)
        assert b.n_breakpoints(t0, tf) == len(b.breakpoints(t0, tf))


# ----------------------------------------------------------------------------- row 8: round-off
@pytest.mark.slow
def test_row8_theorem2_past_150s_runs_and_stays_accurate(t2_loop):
    # v0.1 broke at 144.8 s ("xi = -1375245 < 0 ... from xi(0) >= 0"), blaming xi(0)
    with warnings.catch_warnings():
        warnings.simplefilter("error", v.HorizonWarning)  # 160 s is well inside the horizon
        res = ab.simulate(t2_loop, tf=160.0, x0=ab.paper.X0, n_points=401)
    d = ab.analysis.dissipation(res)
    assert d.relative_margin < 1e-9
    xi = ab.analysis.signal(res, "xi")
    assert xi.min() >= 0 and abs(xi[-1] - xi[np.searchsorted(res.time, 10.0)]) < 1e-6


def test_row8_the_usable_horizon_is_said_up_front(t2_loop):
    T = v.usable_horizon(0.6)
    assert 144.8 < T < v.overflow_horizon(0.6) == pytest.approx(591.49, abs=0.01)
    with warnings.catch_warnings(), pytest.MonkeyPatch.context() as mp:
        mp.setattr(sys.modules["adaptivebook.integration.backends"], "solve_ivp",
                   lambda *a, **k: pytest.fail("integrated"))
        warnings.simplefilter("error", v.HorizonWarning)  # raised before any work
        with pytest.raises(v.HorizonWarning, match=r"tf=590 is beyond the usable horizon of "
                                                   r"583\.2 s for lambda = 0\.6.*within a factor"
                                                   r".*mu\^2 overflows at t = 591\.5 s"):
            ab.simulate(t2_loop, tf=590.0, x0=ab.paper.X0)


@pytest.mark.slow
def test_row8_when_a_run_still_breaks_the_quantity_is_named_not_xi0(t2_loop, monkeypatch):
    """Past the usable horizon the run must break, before mu^2 leaves float64, and say why.

    Two round-off events compete near t = 591 s: mu^2 = e^(2 lambda t) overflowing
    (at ``overflow_horizon``, exactly) and e^(lambda t) amplifying the solver's
    round-off into a NaN derivative a little earlier. Which comes first depends on
    the last bits of the solver's steps (it changed with a scipy/numpy release), so
    the test asserts what holds for any correct solver: the break lies in the window
    [usable_horizon, overflow_horizon] (the run cannot pass mu^2's overflow, and the
    usable horizon keeps a factor e^10 of room below it), and the message names mu^2
    and the numerical cause (the overflow or the usable horizon), never xi(0).
    """
    simmod = sys.modules["adaptivebook.sim.simulator"]
    monkeypatch.setattr(simmod._validation, "check_horizon", lambda *a, **k: 0.0)  # no refusal
    with pytest.raises(ab.SimulationError) as err:
        ab.simulate(t2_loop, tf=700.0, x0=ab.paper.X0, n_points=201)
    msg, t_break = str(err.value), err.value.t
    lam = ab.paper.LAM
    lo, hi = v.usable_horizon(lam), v.overflow_horizon(lam)
    # the solver may try a step that crosses the overflow time, but never one that crosses
    # the segment's end: theta(t) and b(t) of Section V jump at every multiple of pi/3
    # (sgn(sin 3t)), where the run restarts
    seg_end = (math.floor(hi / (math.pi / 3)) + 1) * (math.pi / 3)
    assert t_break is not None and lo <= t_break <= seg_end * (1 + 1e-12), (
        f"the run broke at t = {t_break} s, expected inside [usable horizon {lo:.4g} s, "
        f"end {seg_end:.6g} s of the segment where mu^2 overflows at {hi:.6g} s]")
    assert "mu^2" in msg and "xi(0)" not in msg, msg
    overflow = re.search(r"mu\^2 = e\^\(2 lambda t\) = e\^7\S* overflows float64 at "
                         r"t = ([\d.]+) s", msg)
    roundoff = re.search(r"amplifies the solver's round-off.*usable horizon is ([\d.]+) s", msg)
    assert overflow or roundoff, f"neither the overflow nor the round-off is named: {msg}"
    if overflow:
        assert float(overflow.group(1)) == pytest.approx(t_break, rel=1e-5)
    if roundoff:
        assert float(roundoff.group(1)) == pytest.approx(lo, rel=1e-3)


def test_row8_usable_horizon_formula():
    for lam in (0.15, 0.3, 0.6, 1.2, 2.4):
        assert v.usable_horizon(lam) == pytest.approx((math.log(np.finfo(float).max) - 10)
                                                      / (2 * lam))
    assert v.usable_horizon(0.0) == math.inf
    with pytest.raises(v.InputError, match=r"atol=0 must be > 0"):
        v.usable_horizon(0.6, atol=0.0)


def test_row8_explain_failure_names_the_round_off_not_xi0():
    msg = v.explain_failure(144.79, lam=0.6, message="xi=-1375245 < 0")
    assert "amplifies the solver's round-off" in msg and "usable horizon is 583.2 s" in msg
    assert "not the initial state" in msg


# ----------------------------------------------------------------------------- row 9: overflow
def test_row9_x0_zero_tf_2000_is_said_up_front_and_the_overflow_named(t2_loop):
    with pytest.warns(v.HorizonWarning, match=r"tf=2000 is beyond the usable horizon.*"
                                              r"mu\^2 overflows at t = 591\.5 s.*the run will "
                                              r"stop there"):
        with pytest.raises(ab.SimulationError, match=r"mu\^2 = e\^\(2 lambda t\) = e\^7.* "
                                                     r"overflows float64 at t = 591\.") as err:
            ab.simulate(t2_loop, tf=2000.0, x0=[0.0, 0.0], n_points=201)
    assert "Numerical result out of range" not in str(err.value) and "xi(0)" not in str(err.value)


def test_row9_explain_failure_names_mu_mu2_kappa_and_N():
    assert "mu = e^(lambda t) = e^720 overflows float64" in v.explain_failure(1200.0, lam=0.6)
    assert "mu^2 = e^(2 lambda t)" in v.explain_failure(600.0, lam=0.6)
    assert "kappa overflows" in v.explain_failure(0.1, lam=0.6, k=[1e300, 1.0])
    assert "kappa overflows" in v.explain_failure(0.1, lam=0.6, eps_psi=1e-300)
    assert "N(xi) overflows float64 at xi = 30" in v.explain_failure(
        1.0, lam=0.6, xi=30.0, xi_max=ab.SinExp.xi_max)


@pytest.mark.parametrize("kw, match", [
    (dict(lam=1e300), r"(beyond the usable horizon|overflows)"),
    (dict(k=[1e300, 1.0]), r"kappa"),
    (dict(eps_psi=1e-300), r"kappa"),
], ids=["lam", "k", "eps_psi"])
def test_row9_huge_constants_say_which_quantity_overflowed(kw, match):
    try:
        ctrl = t2(**kw)
    except v.InputError:
        return  # refused at construction with a clear message: fine too
    loop = ab.closed_loop(plant(), ctrl)
    with pytest.raises((v.InputError, ab.SimulationError), match=match) as err:
        ab.simulate(loop, tf=1.0, x0=ab.paper.X0)
    assert "Numerical result out of range" not in str(err.value) or "kappa" in str(err.value)


# ----------------------------------------------------------------------------- row 10: tolerances
@pytest.mark.parametrize("kw, match", [
    (dict(rtol=float("nan")), r"rtol must be finite, got \[nan\]"),
    (dict(atol=float("nan")), r"atol must be finite, got \[nan\]"),
    (dict(rtol=1.0), r"rtol=1 must be <= 0\.01"),
    (dict(atol=1e10), r"atol=1e\+10 must be <= 0\.0001"),
    (dict(atol=0.0), r"atol=0 must be > 0"),
    (dict(rtol=1e-20), r"rtol=1e-20 must be >= 2\.22e-14"),
    (dict(max_rhs_per_segment=-1), r"max_rhs_per_segment=-1 must be >= 1"),
    (dict(n_points=1), r"n_points=1 must be >= 2"),
    (dict(dense_per_step=-1), r"dense_per_step=-1 must be >= 0"),
    (dict(max_step=0.0), r"max_step=0\.0 must be > 0"),
    (dict(max_step=float("nan")), r"max_step=nan must be > 0"),
    (dict(progress="yes"), r"progress must be True or False"),
], ids=["rtol-nan", "atol-nan", "rtol-1", "atol-1e10", "atol-0", "rtol-tiny", "max_rhs-neg",
        "n_points-1", "dense-neg", "max_step-0", "max_step-nan", "progress-str"])
def test_row10_solver_options_are_checked_before_any_work(t2_loop, kw, match):
    with pytest.raises(v.InputError, match=match):
        ab.simulate(t2_loop, tf=0.1, x0=ab.paper.X0, **kw)


# ----------------------------------------------------------------------------- row 11: method
@pytest.mark.parametrize("method, hint", [("lsoda", "did you mean 'LSODA'"),
                                          ("Euler", "fixed-step"), ("", "")])
def test_row11_unknown_method_lists_the_choices(t2_loop, method, hint):
    with pytest.raises(v.InputError, match=r"method=.*unknown method; choose from LSODA, RK45, "
                                           r"RK23, DOP853, Radau, BDF") as err:
        ab.simulate(t2_loop, tf=0.1, x0=ab.paper.X0, method=method)
    assert hint in str(err.value)
    assert "Nussbaum" not in str(err.value)


def test_row11_unknown_fallback_too(t2_loop):
    with pytest.raises(v.InputError, match=r"fallback='radau': unknown method"):
        ab.simulate(t2_loop, tf=0.1, x0=ab.paper.X0, fallback="radau")


# ----------------------------------------------------------------------------- row 12: regressors
@pytest.mark.parametrize("expr, match", [
    (sp.sqrt(X1), r"sqrt\(x1\) needs x1 > 0"),
    (sp.Abs(X1), r"is not smooth: Abs"),
    (sp.I * X1, r"is not real"),
    (sp.sign(X1) * X1, r"is not smooth: sign"),
    (sp.Piecewise((X1, X1 > 0), (0, True)), r"is not smooth: Piecewise"),
    (sp.floor(X1), r"is not smooth: floor"),
    (sp.log(1 + X1) * X1, r"log\(x1 \+ 1\) has a singular point"),
    (X1 ** sp.Rational(5, 3), r"needs x1 > 0"),
], ids=["sqrt", "Abs", "I", "sign", "Piecewise", "floor", "log", "5/3"])
def test_row12_regressors_that_are_not_smooth_or_not_real_are_refused_at_construction(expr,
                                                                                       match):
    with pytest.raises(v.InputError, match=r"regressor phi_2.*" + match):
        ab.StrictFeedback([X1, X2], [[0], [expr]])


def test_row12_smooth_regressors_stay_accepted():
    for e in (X1**2, sp.sin(X1) * X2, X1 / (1 + X1**2), sp.sqrt(1 + X1**2) - 1,
              sp.log(1 + X1**2), sp.exp(X1) - 1, sp.atan(X2), X1 * sp.tanh(X1)):
        v.check_regressor(e, [X1, X2], "phi_2")
        ab.StrictFeedback([X1, X2], [[0], [e]])


# ----------------------------------------------------------------------------- row 13: signals
def test_row13_theta_of_another_shape_is_named_with_both_shapes(t2_loop):
    nominal = ab.paper.THETA_NOMINAL
    theta = ab.Custom(lambda t: nominal if t < 0.05 else np.append(nominal, 1.0),
                      nominal=nominal)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises((ValueError, ab.SimulationError),
                           match=r"theta\(t\) returned shape \(3,\) at t = .*expected \(2,\)"):
            loop = ab.closed_loop(plant(theta=theta), t2())
            ab.simulate(loop, tf=0.1, x0=ab.paper.X0)


def test_row13_theta_returning_nan_or_none_is_named():
    nominal = ab.paper.THETA_NOMINAL
    nan_theta = ab.Custom(lambda t: nominal if t < 0.05 else nominal * np.nan, nominal=nominal)
    p = plant(theta=nan_theta)
    with pytest.raises(v.InputError, match=r"theta\(t\) is NaN at t = 0\.1 "):
        p.dynamics(0.1, [0.0, 0.0], [0.0])
    with pytest.raises(v.InputTypeError, match=r"theta\(t\) returned None at t = 0"):
        WING.plant(theta=lambda t: None, b=1.0)


def test_row13_nan_b_is_named_not_called_a_sign_change():
    b = ab.Custom(lambda t: -2.0 if t < 0.5 else float("nan"), nominal=-2.0)
    with pytest.raises(v.InputError, match=r"b\(t\) is NaN at t = 0\.5"):
        ab.closed_loop(plant(b=b), t2())


@pytest.mark.parametrize("kw", [dict(amplitude=float("nan")), dict(offset=float("nan")),
                                dict(omega=float("inf")), dict(nu=float("nan"))])
def test_row13_wingrock_b_with_nan_is_refused(kw):
    name = next(iter(kw))
    with pytest.raises(v.InputError, match=rf"{name} must be finite"):
        ab.wingrock_b(**kw)


# ----------------------------------------------------------------------------- row 14: Custom b
def test_row14_custom_b_returning_two_values_is_a_shape_error():
    with pytest.raises(v.InputError, match=r"returned shape \(2,\) at t = 0, expected \(1,\)"):
        ab.Custom(lambda t: [-2.0, 1.0], nominal=-2.0)
    with pytest.raises(v.InputError, match=r"b\(t\) returned shape \(2,\)"):
        WING.plant(theta=ab.paper.THETA, b=lambda t: [-2.0, 1.0])


# ----------------------------------------------------------------------------- row 15: RK45
def test_row15_python_controls_own_simulation_does_not_raise_on_trial_points(t2_loop):
    T = np.linspace(0.0, 20.0, 201)
    X0 = np.concatenate([ab.paper.X0, ab.initial_state(ab.loop_parts(t2_loop)[1])])
    res = ct.input_output_response(t2_loop, T, 0.0, X0)
    xi = res.states[t2_loop.state_labels.index("ctrl_xi")]
    assert np.all(np.isfinite(res.states)) and xi.min() >= 0.0


# ----------------------------------------------------------------------------- rows 16-18: CLI
def _complete(folder: Path) -> bool:
    """All five figures (PNG and SVG, whole) and a parseable summary.json."""
    for stem in FIGS:
        png, svg = folder / f"{stem}.png", folder / f"{stem}.svg"
        if not (png.exists() and svg.exists()):
            return False
        if not png.read_bytes().endswith(b"IEND\xaeB`\x82"):
            return False
        xml.dom.minidom.parseString(svg.read_bytes())
    json.loads((folder / "summary.json").read_text())
    return True


def _leftovers(folder: Path) -> list:
    return sorted(p.name for p in folder.parent.glob(f".{folder.name}.*"))


def _run(out, tf, **kw):
    return subprocess.Popen([sys.executable, "-m", "adaptivebook", "reproduce", "--out",
                             str(out), "--tf", str(tf), "--quiet"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **kw)


@pytest.mark.slow
def test_row16_ctrl_c_never_leaves_partial_files(tmp_path):
    out = tmp_path / "rep"
    assert main(["reproduce", "--out", str(out), "--tf", "2", "--quiet"]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    (out / "marker").write_text("old run")
    for delay in (1.0, 2.5, 4.0, 5.5):
        proc = _run(out, 3)
        time.sleep(delay)
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=120)
        assert proc.returncode in (0, 130, -signal.SIGINT), proc.returncode
        assert _complete(out)
        if (out / "marker").exists():  # interrupted: the old folder, untouched
            assert {p.name: p.read_bytes() for p in out.iterdir() if p.name != "marker"} == before
        else:  # finished: the new folder, whole (horizon 3 s)
            assert set(json.loads((out / "summary.json").read_text())["AC"]["state_norm"]) == {
                "1", "2"}
            (out / "marker").write_text("old run")
        assert _leftovers(out) == [], _leftovers(out)


@pytest.mark.slow
def test_row17_two_runs_into_one_folder_never_mix(tmp_path):
    out = tmp_path / "rep"
    a, b = _run(out, 2), _run(out, 5)
    (_, ea), (_, eb) = a.communicate(timeout=300), b.communicate(timeout=300)
    codes = sorted([a.returncode, b.returncode])
    assert codes in ([0, 0], [0, 2]), (ea, eb)
    if codes == [0, 2]:
        assert "another adaptivebook reproduce" in (ea + eb)
    assert _complete(out) and _leftovers(out) == []
    keys = set(json.loads((out / "summary.json").read_text())["Theorem2"]["state_norm"])
    assert keys in ({"1", "2"}, {"1", "2", "5"})


@pytest.mark.parametrize("args, match", [
    (["--tf", "600"], r"^error: --tf 600 is beyond the usable horizon of 583\.2 s"),
    (["--tf", "0"], r"^error: --tf 0 must be >= 1 s"),
    (["--tf", "-1"], r"^error: --tf -1 must be >= 1 s"),
    (["--tf", "nan"], r"^error: --tf nan must be a finite number"),
    (["--tf", "inf"], r"^error: --tf inf must be a finite number"),
    (["--tf", "1e-9"], r"^error: --tf 1e-09 must be >= 1 s"),
], ids=["600", "0", "-1", "nan", "inf", "1e-9"])
def test_row18_bad_tf_is_one_line_error_before_any_work(tmp_path, monkeypatch, capsys, args,
                                                        match):
    simmod = sys.modules["adaptivebook.sim.simulator"]

    monkeypatch.setattr(simmod, "simulate", lambda *a, **k: pytest.fail("simulated"))
    out = tmp_path / "rep"
    assert main(["reproduce", "--out", str(out), "--quiet", *args]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and __import__("re").match(match, err), err
    assert not out.exists() and _leftovers(out) == []


def test_row18_out_an_existing_file_is_refused(tmp_path, capsys):
    f = tmp_path / "afile"
    f.write_text("x")
    assert main(["reproduce", "--out", str(f), "--quiet", "--tf", "1"]) == 2
    assert capsys.readouterr().err.startswith(f"error: --out {f} is an existing file")
    assert f.read_text() == "x"


def test_row18_read_only_target_is_refused_before_simulating(tmp_path, monkeypatch, capsys):
    import tempfile

    simmod = sys.modules["adaptivebook.sim.simulator"]

    monkeypatch.setattr(simmod, "simulate", lambda *a, **k: pytest.fail("simulated"))

    def read_only(*a, **k):
        raise OSError(30, "Read-only file system")

    monkeypatch.setattr(tempfile, "mkdtemp", read_only)
    assert main(["reproduce", "--out", str(tmp_path / "rep"), "--quiet", "--tf", "1"]) == 2
    assert "error: cannot write next to" in capsys.readouterr().err


@pytest.mark.skipif(os.geteuid() != 0 or not Path("/sys").exists(), reason="needs /sys")
def test_row18_unwritable_folder_is_refused(capsys):
    assert main(["reproduce", "--out", "/sys/adaptivebook-out", "--quiet", "--tf", "1"]) == 2
    assert capsys.readouterr().err.startswith("error: cannot write to /sys")


def test_row18_a_failed_controller_keeps_the_others_results(tmp_path, monkeypatch, capsys):
    simmod = sys.modules["adaptivebook.sim.simulator"]

    real = simmod.simulate

    def flaky(loop, *a, **k):
        if loop.name == "Theorem1":
            raise ab.SimulationError("Radau failed on [1, 2] s (injected)", t=1.0)
        return real(loop, *a, **k)

    monkeypatch.setattr(simmod, "simulate", flaky)
    out = tmp_path / "rep"
    assert main(["reproduce", "--out", str(out), "--quiet", "--tf", "1"]) == 1
    summary = json.loads((out / "summary.json").read_text())
    assert summary["Theorem1"] == {"status": "failed",
                                   "error": "SimulationError: Radau failed on [1, 2] s (injected)"}
    assert summary["AC"]["status"] == summary["Theorem2"]["status"] == "ok"
    assert summary["Theorem2"]["state_norm"]["1"] > 0
    assert _complete(out)
    assert "error: Theorem1 failed" in capsys.readouterr().err


# ----------------------------------------------------------------------------- row 19: derive
def test_row19_derive_uses_or_refuses_lam():
    try:
        d = ab.derive(WING, k=None, lam=0.6)
    except (ValueError, TypeError) as err:
        assert "lam" in str(err)
        return
    alpha1 = d.alpha[0] if isinstance(d.alpha, (list, tuple)) else d.alpha
    assert "lam" not in {str(s) for s in sp.sympify(alpha1).free_symbols}  # it was used


# ----------------------------------------------------------------------------- row 20: open plant
def test_row20_simulate_on_an_open_plant_says_it_needs_a_closed_loop():
    with pytest.raises(v.InputError, match=r"simulate needs a closed loop "
                                           r"\(closed_loop\(plant, controller\)\)"):
        ab.simulate(plant(), tf=1.0, x0=ab.paper.X0)
    with pytest.raises(v.InputError, match=r"simulate needs a closed loop"):
        ab.simulate(t2(), tf=1.0, x0=ab.paper.X0)


# ----------------------------------------------------------------------------- the smaller ones
def test_svgs_and_pngs_are_byte_identical_between_runs(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    assert main(["reproduce", "--out", str(a), "--tf", "1", "--quiet"]) == 0
    assert main(["reproduce", "--out", str(b), "--tf", "1", "--quiet"]) == 0
    for stem in FIGS:
        for ext in ("svg", "png"):
            assert (a / f"{stem}.{ext}").read_bytes() == (b / f"{stem}.{ext}").read_bytes()
    assert b"dc:date" not in (a / "fig1_states.svg").read_bytes()


def test_switching_with_a_huge_relative_amplitude_is_refused():
    with pytest.raises(v.InputError, match=r"relative=\[1e\+300\] makes the levels.*too large"):
        ab.Switching([1.0], relative=1e300)


def test_complex_gamma_is_refused_not_truncated():
    with pytest.raises((TypeError, ValueError), match=r"Gamma must be real"):
        t2(Gamma=1e-3 + 1e-3j)
    with pytest.raises((TypeError, ValueError), match=r"Gamma must be real"):
        t2(Gamma=[[1e-3, 1e-4j], [-1e-4j, 1e-3]])


def test_complex_signal_values_are_refused_not_truncated():
    with pytest.raises(v.InputTypeError, match=r"value must be real"):
        ab.Constant(1.0 + 2j)
    with pytest.raises(v.InputTypeError, match=r"nominal must be real"):
        ab.Switching([1.0 + 1j])


@pytest.fixture(scope="module")
def t1_res(t1_loop):
    return ab.simulate(t1_loop, tf=1.0, x0=ab.paper.X0)


@pytest.mark.parametrize("l_b, match", [(0.0, r"l_b=0\.0 must be nonzero with the sign of b"),
                                        (float("nan"), r"l_b=nan must be finite"),
                                        (1.8, r"l_b=1\.8 must be nonzero with the sign of b\(t\) "
                                              r"\(-1\)")])
def test_dissipation_l_b_zero_nan_or_wrong_sign_is_a_clear_error(t1_res, l_b, match):
    with pytest.raises(v.InputError, match=match):
        ab.analysis.dissipation(t1_res, l_b=l_b)


def test_dissipation_l_theta_of_the_wrong_length_is_refused(t1_res):
    with pytest.raises(v.InputError, match=r"l_theta has shape \(3,\), expected \(2,\)"):
        ab.analysis.dissipation(t1_res, l_theta=[1.0, 2.0, 3.0])


def test_check_flag_refuses_strings_that_python_reads_as_true():
    with pytest.raises(v.InputTypeError, match=r"damping must be True or False"):
        v.check_flag("no", "damping")
    assert v.check_flag(np.bool_(False), "damping") is False and v.check_flag(1, "d") is True


def test_damping_no_is_refused_by_example_b():
    with pytest.raises((TypeError, ValueError), match=r"damping='no' must be True/False"):
        ab.example_b_controller(lam=1.0, delta=0.5, damping="no")


def test_nussbaum_negative_xi_message_does_not_blame_xi0():
    with pytest.raises(v.InputError, match=r"xi=-2\.0 < 0.*Definition 1.*solver's round-off") as e:
        ab.SinExp()(-2.0)
    assert "from xi(0)" not in str(e.value)
    assert ab.SinExp().clipped(-1e-6) == 0.0


# ----------------------------------------------------------------------------- issue 17 rows
@pytest.mark.parametrize("make, match", [
    (lambda: t1(lam=True), r"lam must be a real number, got True \(True is a bool"),
    (lambda: t1(k=["1", "2"]), r"k must be a positive number or 2 of them, got \['1', '2'\]"),
    (lambda: t1(k=[[1, 1]]), r"k must be a number or a flat list of n = 2 gains"),
    (lambda: t1(printed_psi="no"), r"printed_psi must be True or False"),
    (lambda: t1(Gamma=1e-320), r"Gamma has an eigenvalue 1e-320 below the smallest normal"),
    (lambda: t1(mu_max="10"), r"mu_max must be a real number >= 1 \(or inf\), got '10'"),
    (lambda: ab.nussbaum.SinExp()(True), r"xi must be a real number, got True"),
    (lambda: ab.StrictFeedback([X1, X2], [["x1**"], ["x2"]]), r"regressor phi_1 = 'x1\*\*'"),
    (lambda: ab.StrictFeedback([sp.Symbol("x1", positive=True), X2], [[0], [X2]]),
     r"state x1 carries the sympy assumptions"),
    (lambda: studies.Study("section5", runs=True), r"runs must be an integer, got True"),
    (lambda: studies.Study("section5", constants={"Gamma": -1.0}),
     r"Gamma \(constants or vary\) must be positive definite"),
    (lambda: studies.Study("section5", sim={"rtol": 0}), r"rtol"),
    (lambda: studies.System(("x1", "x2"), (("x3", "0"), ("x1", "x2"))),
     r"'x3' is not one of the names \['x1', 'x2'\]"),
], ids=["lam-bool", "k-strings", "k-2d", "printed_psi-str", "Gamma-subnormal", "mu_max-str",
        "N-bool", "regressor-syntax", "positive-symbol", "runs-bool", "study-Gamma",
        "study-rtol", "study-x3"])
def test_issue17_rows(make, match):
    with pytest.raises((TypeError, ValueError), match=match):
        make()


@pytest.mark.parametrize("args, match", [
    (["study", "--out", "", "--runs", "2"], r"--out must name a folder"),
    (["study", "--out", ".", "--runs", "2"], r"is the current folder"),
    (["reproduce", "--out", "."], r"is the current folder"),
    (["exercises", "--student", "s", "--name", ""], r"--name '' must be a file name"),
    (["exercises", "--student", "s", "--name", "../e.ipynb"], r"must be a plain file name"),
], ids=["study-empty", "study-dot", "reproduce-dot", "name-empty", "name-escape"])
def test_issue17_cli_rows(args, match, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(args) == 2
    assert __import__("re").search(match, capsys.readouterr().err)
    assert sorted(os.listdir(tmp_path)) == []
