"""Bad input gets a clear exception naming the parameter and the assumption it breaks.

Every check below is one the paper makes (Assumptions 1-3, Definition 1,
Theorems 1-2) or one a student hits first (wrong lengths, NaN). The messages
are matched with ``pytest.raises(..., match=...)``: the parameter's name must
be in the message, and the assumption or equation where one applies.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import sympy as sp

import adaptivebook as ab
from adaptivebook.laws.regulation import controller_info

WING = ab.wingrock_system()
X1, X2, Y = sp.symbols("x1 x2 y")


def t1(**kw):
    """Theorem 1 controller with the Section V constants, overridable."""
    args = dict(lam=0.6, delta=0.6, k=[1.0, 1.0], Gamma=1e-3, rho_hat0=-0.3)
    args.update(kw)
    return ab.theorem1_controller(WING, **args)


def t2(**kw):
    args = dict(lam=0.6, delta=0.6, k=[1.0, 1.0], Gamma=1e-3)
    args.update(kw)
    return ab.theorem2_controller(WING, **args)


def asym(**kw):
    args = dict(delta=0.6, k=[1.0, 1.0], Gamma=1e-3, rho_hat0=-0.3)
    args.update(kw)
    return ab.asymptotic_controller(WING, **args)


def ex_a(**kw):
    return ab.example_a_controller(**{"lam": 1.0, **kw})


def ex_b(**kw):
    return ab.example_b_controller(**{"lam": 1.0, "delta": 0.5, **kw})


def ex_c(**kw):
    return ab.example_c_controller(**{"lam": 1.0, "delta": 0.5, **kw})


def section5_plant(b=None, theta=None):
    return WING.plant(theta=ab.paper.THETA if theta is None else theta,
                      b=ab.paper.B if b is None else b, name="plant")


@pytest.fixture(scope="module")
def t2_loop():
    return ab.closed_loop(section5_plant(), t2())


@pytest.fixture(scope="module")
def t1_loop():
    return ab.closed_loop(section5_plant(), t1())


# ----------------------------------------------------------------------------- lambda
@pytest.mark.parametrize("factory", [t1, t2, ex_a, ex_b, ex_c],
                         ids=["theorem1", "theorem2", "example_a", "example_b", "example_c"])
def test_negative_lambda_is_refused(factory):
    with pytest.raises(ValueError, match=r"lam=-0\.1 must be >= 0.*decay rate"):
        factory(lam=-0.1)


@pytest.mark.parametrize("factory", [t1, t2], ids=["theorem1", "theorem2"])
def test_zero_lambda_is_refused_by_the_exponential_controllers(factory):
    with pytest.raises(ValueError, match=r"lam=0 .*lambda > 0 in Theorems 1 and 2.*"
                                         r"asymptotic_controller"):
        factory(lam=0.0)


def test_asymptotic_controller_is_theorem1_with_lambda_zero():
    ctrl = asym()
    assert controller_info(ctrl)["core"].lam == 0.0
    # mu = e^(lambda t) stays 1 without the exponential scaling, unlike Theorem 1
    xc, x = [0.0, 0.0, -0.3], [-1.0, 2.5]
    mu_idx = ctrl.output_labels.index("mu")
    assert ctrl.output(5.0, xc, x)[mu_idx] == 1.0
    assert ctrl.output(5.0, xc, x)[mu_idx] != t1().output(5.0, xc, x)[mu_idx]


@pytest.mark.parametrize("factory", [ex_a, ex_b, ex_c], ids=["a", "b", "c"])
def test_example_controllers_accept_lambda_zero(factory):
    # Remark 4: lambda = 0 is the classical (asymptotic) adaptive law of Section III
    ctrl = factory(lam=0.0)
    assert ctrl.params["ctrl_lam"] == 0.0


@pytest.mark.parametrize("factory", [t1, t2], ids=["theorem1", "theorem2"])
def test_nan_lambda_is_refused(factory):
    with pytest.raises(ValueError, match=r"lam=nan must be finite"):
        factory(lam=float("nan"))


# ----------------------------------------------------------------------------- Gamma
BAD_GAMMAS = [
    ([[1.0, 0.5], [0.0, 1.0]], r"Gamma must be symmetric.*Gamma = Gamma\^T > 0"),
    ([[1.0, 0.0], [0.0, -1.0]], r"Gamma must be positive definite.*Gamma\^T > 0"),
    ([[1.0, 2.0], [2.0, 1.0]], r"Gamma must be positive definite"),  # symmetric, indefinite
    (np.zeros((2, 2)), r"Gamma must be positive definite"),
    (-1.0, r"Gamma must be positive definite"),
    ([1e-3, -1e-3], r"Gamma must be positive definite"),
    (np.eye(3), r"Gamma must be a scalar, 2 diagonal entries or a 2x2 matrix, got shape \(3, 3\)"),
    (np.ones((2, 2, 2)), r"Gamma must be a scalar, 2 diagonal entries or a 2x2 matrix, got "
                         r"shape \(2, 2, 2\)"),
    ([1.0, 2.0, 3.0], r"Gamma as a vector must have 2 entries \(the diagonal\)"),
    ([[1.0, np.nan], [np.nan, 1.0]], r"Gamma must be finite"),
    ([[np.inf, 0.0], [0.0, 1.0]], r"Gamma must be finite"),
]


@pytest.mark.parametrize("factory", [t1, t2, asym], ids=["theorem1", "theorem2", "asymptotic"])
@pytest.mark.parametrize("Gamma, match", BAD_GAMMAS,
                         ids=["nonsymmetric", "negative-eig", "indefinite", "zero", "neg-scalar",
                              "neg-diagonal", "3x3", "3-D", "vector-len3", "nan", "inf"])
def test_bad_gamma_is_refused(factory, Gamma, match):
    with pytest.raises(ValueError, match=match):
        factory(Gamma=Gamma)


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_infinite_scalar_gamma_is_refused():
    with pytest.raises(ValueError, match=r"Gamma must be finite"):
        t2(Gamma=np.inf)


def test_infinite_scalar_gamma_is_refused_without_a_numpy_warning():
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        with pytest.raises(ValueError, match=r"Gamma must be finite"):
            t2(Gamma=np.inf)


def test_valid_gamma_forms_are_accepted():
    for G in (1e-3, [1e-3, 2e-3], [[1e-3, 1e-4], [1e-4, 2e-3]]):
        ctrl = t2(Gamma=G)
        Gm = ctrl.params["ctrl_Gamma"]
        assert Gm.shape == (2, 2)
        assert np.all(np.linalg.eigvalsh(Gm) > 0)


# ----------------------------------------------------------------------------- k, delta
@pytest.mark.parametrize("factory", [t1, t2, asym], ids=["theorem1", "theorem2", "asymptotic"])
@pytest.mark.parametrize("k, match", [
    ([1.0, 0.0], r"k\[1\] = k_2 = 0\.0 must be > 0.*k_i > 0"),
    ([-1.0, 1.0], r"k\[0\] = k_1 = -1\.0 must be > 0.*k_i > 0"),
    (0.0, r"k\[0\] = k_1 = 0\.0 must be > 0"),
    ([1.0, np.inf], r"k\[1\] = k_2 = inf must be > 0 and finite"),
    ([np.nan, 1.0], r"k\[0\] = k_1 = nan must be > 0 and finite"),
    ([1.0, 1.0, 1.0], r"k must have n = 2 entries \(one gain per step\), got 3"),
], ids=["k2=0", "k1<0", "scalar0", "inf", "nan", "len3"])
def test_bad_gains_are_refused(factory, k, match):
    with pytest.raises(ValueError, match=match):
        factory(k=k)


@pytest.mark.parametrize("factory", [ex_a, ex_b, ex_c], ids=["a", "b", "c"])
def test_example_gain_k_must_be_positive(factory):
    with pytest.raises(ValueError, match=r"k=0\.0 must be > 0 \(k > 0 in \(u3"):
        factory(k=0.0)


@pytest.mark.parametrize("factory", [t1, t2, asym, ex_b, ex_c],
                         ids=["theorem1", "theorem2", "asymptotic", "example_b", "example_c"])
def test_negative_delta_is_refused(factory):
    with pytest.raises(ValueError, match=r"delta=-0\.1 must be >= 0.*radius.*Assumption 1"):
        factory(delta=-0.1)


@pytest.mark.parametrize("factory", [t1, t2], ids=["theorem1", "theorem2"])
def test_nan_delta_is_refused(factory):
    with pytest.raises(ValueError, match=r"delta=nan must be finite"):
        factory(delta=float("nan"))


def test_zero_delta_is_accepted_for_constant_parameters():
    assert controller_info(t2(delta=0.0))["core"].delta == 0.0


# ----------------------------------------------------------------------------- eps, gamma_rho
@pytest.mark.parametrize("factory", [t1, t2, asym], ids=["theorem1", "theorem2", "asymptotic"])
@pytest.mark.parametrize("eps", [0.0, -1.0])
def test_eps_psi_must_be_positive(factory, eps):
    with pytest.raises(ValueError, match=rf"eps_psi={eps} must be > 0 \(Young weight"):
        factory(eps_psi=eps)


@pytest.mark.parametrize("factory", [t1, asym], ids=["theorem1", "asymptotic"])
@pytest.mark.parametrize("gamma_rho", [0.0, -1.0])
def test_gamma_rho_must_be_positive(factory, gamma_rho):
    with pytest.raises(ValueError, match=rf"gamma_rho={gamma_rho} must be > 0 .*adaptive4\.2"):
        factory(gamma_rho=gamma_rho)


@pytest.mark.parametrize("factory", [ex_a, ex_b, ex_c], ids=["a", "b", "c"])
def test_example_gamma_a_must_be_positive(factory):
    with pytest.raises(ValueError, match=r"gamma_a=0\.0 must be > 0"):
        factory(gamma_a=0.0)


# ----------------------------------------------------------------------------- rho_hat0, direction
@pytest.mark.parametrize("rho0, direction", [(0.3, -1), (-0.3, 1)])
def test_rho_hat0_sign_must_match_direction(rho0, direction):
    with pytest.raises(ValueError, match=rf"rho_hat0={rho0} has the wrong sign for "
                                         rf"direction={direction}.*sgn\(rho_hat\(0\)\) = sgn\(b\)"
                                         r".*Assumption 2"):
        t1(rho_hat0=rho0, direction=direction)
    with pytest.raises(ValueError, match=r"rho_hat0=.* has the wrong sign"):
        asym(rho_hat0=rho0, direction=direction)


def test_direction_defaults_to_the_sign_of_rho_hat0():
    assert controller_info(t1(rho_hat0=0.3))["core"].direction == 1
    assert controller_info(t1(rho_hat0=-0.3))["core"].direction == -1


@pytest.mark.parametrize("factory", [t1, asym], ids=["theorem1", "asymptotic"])
def test_rho_hat0_zero_is_refused(factory):
    with pytest.raises(ValueError, match=r"rho_hat0 must be nonzero with the sign of b.*Theorem 1"):
        factory(rho_hat0=0.0)


def test_direction_must_be_plus_or_minus_one():
    with pytest.raises(ValueError, match=r"direction=2 must be \+1 or -1.*Assumption 2"):
        t1(rho_hat0=0.3, direction=2)


def test_rho_hat0_override_with_wrong_sign_is_refused_at_simulate_time(t1_loop):
    with pytest.raises(ValueError, match=r"ctrl_rho_hat0=0\.3 must have the sign of the control "
                                         r"direction -1.*Assumption 2"):
        ab.simulate(t1_loop, tf=0.1, x0=ab.paper.X0, params={"ctrl_rho_hat0": 0.3})


# ----------------------------------------------------------------------------- closed_loop vs b(t)
def test_closed_loop_refuses_theorem1_with_the_wrong_direction():
    ctrl = t1(rho_hat0=0.3)  # direction +1, while b(t) = -2 + ... < 0
    with pytest.raises(ValueError, match=r"controller direction 1 but sgn b\(t\) = -1.*"
                                         r"Theorem 1.*Assumption 2.*theorem2_controller"):
        ab.closed_loop(section5_plant(), ctrl)


def test_closed_loop_accepts_theorem1_with_the_right_direction():
    loop = ab.closed_loop(section5_plant(b=ab.wingrock_b(offset=2.0)), t1(rho_hat0=0.3))
    assert loop.output_labels[:3] == ["x1", "x2", "u"]


@pytest.mark.parametrize("factory", [t1, t2, asym], ids=["theorem1", "theorem2", "asymptotic"])
@pytest.mark.parametrize("b", [ab.Custom(lambda t: np.cos(t), nominal=0.0), ab.Constant(0.0)],
                         ids=["cos", "zero"])
def test_closed_loop_refuses_b_that_changes_sign_or_vanishes(factory, b):
    with pytest.raises(ValueError, match=r"b\(t\) changes sign or vanishes at t = .* s "
                                         r"\(within the first \[0, 20\] s\): Assumptions 2 and 3"):
        ab.closed_loop(section5_plant(b=b), factory())


def test_closed_loop_warns_when_theta_varies_more_than_delta():
    r = ab.paper.THETA.radius()
    assert 0.5 < r < ab.paper.DELTA
    with pytest.warns(UserWarning, match=r"theta\(t\) varies by 0\.5335 .*delta=0\.5.*"
                                         r"Assumption 1"):
        ab.closed_loop(section5_plant(), t2(delta=0.5))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # delta = 0.6 covers the radius: no warning
        ab.closed_loop(section5_plant(), t2(delta=0.6))


def test_closed_loop_warns_for_example_b_too():
    plant = ab.scalar_system().plant(theta=ab.Switching([1.0], relative=0.5), b=1.0)
    with pytest.warns(UserWarning, match=r"Assumption 1"):
        ab.closed_loop(plant, ex_b(delta=0.1))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ab.closed_loop(plant, ex_b(delta=0.5))


def test_closed_loop_checks_can_be_switched_off():
    loop = ab.closed_loop(section5_plant(), t1(rho_hat0=0.3), check_assumptions=False)
    assert loop.nstates == 5


# ----------------------------------------------------------------------------- regressors
@pytest.mark.parametrize("rows, match", [
    ([[X2], [X1]], r"regressor phi_1 depends on \['x2'\].*strict-feedback form \(1\)"),
    ([[X1 + 1], [X1]], r"regressor phi_1 .* does not vanish at x = 0 \(it is 1\).*phi_i\(0\) = 0"),
    ([[X1], [sp.cos(X2)]], r"regressor phi_2 .* does not vanish at x = 0"),
    ([[Y * X1], [X1]], r"regressor phi_1 contains symbols \['y'\] that are not states"),
    ([[X1], [X1, X2]], r"every regressor row must have the same length q >= 1, got \{1, 2\}"),
    ([[], []], r"every regressor row must have the same length q >= 1"),
    ([[X1]], r"regressors must have one row per state: got 1 rows for 2 states"),
    ([[X1], [X1], [X2]], r"regressors must have one row per state: got 3 rows for 2 states"),
], ids=["later-state", "nonvanishing", "nonvanishing-cos", "non-state", "ragged", "empty",
        "too-few", "too-many"])
def test_bad_regressors_are_refused(rows, match):
    with pytest.raises(ValueError, match=match):
        ab.StrictFeedback([X1, X2], rows)


def test_states_must_be_distinct_symbols():
    with pytest.raises(ValueError, match=r"states must be distinct"):
        ab.StrictFeedback([X1, X1], [[X1], [X1]])
    with pytest.raises(ValueError, match=r"states must be a non-empty sequence of sympy Symbols"):
        ab.StrictFeedback(["x1"], [[X1]])


def test_plant_theta_of_the_wrong_length_is_refused():
    with pytest.raises(ValueError, match=r"theta has 3 entries, the regressors need q = 2"):
        WING.plant(theta=[1.0, 2.0, 3.0], b=1.0)
    with pytest.raises(ValueError, match=r"theta must be finite"):
        WING.plant(theta=[1.0, np.nan], b=1.0)


# ----------------------------------------------------------------------------- lengths, NaN
@pytest.mark.parametrize("x0", [[1.0], [1.0, 2.0, 3.0]])
def test_x0_of_the_wrong_length_is_refused(t2_loop, x0):
    with pytest.raises(ValueError, match=rf"x0 has {len(x0)} entries: give the plant's 2 states "
                                         r"\['x1', 'x2'\] \(or all 5 loop states\)"):
        ab.simulate(t2_loop, tf=0.1, x0=x0)


def test_x0_with_nan_is_refused(t2_loop):
    with pytest.raises(ValueError, match=r"x0 must be finite, got \[1\.0, nan\]"):
        ab.simulate(t2_loop, tf=0.1, x0=[1.0, np.nan])


@pytest.mark.parametrize("factory", [t1, t2], ids=["theorem1", "theorem2"])
def test_theta_hat0_of_the_wrong_length_or_nan_is_refused(factory):
    with pytest.raises(ValueError, match=r"theta_hat0 must have 2 entries, got 3"):
        factory(theta_hat0=[0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match=r"theta_hat0 must be finite, got \[1\.0, nan\]"):
        factory(theta_hat0=[1.0, np.nan])


def test_theta_hat0_override_of_the_wrong_length_is_refused(t2_loop):
    with pytest.raises(ValueError, match=r"ctrl_theta_hat0 must have 2 entries, got 3"):
        ab.simulate(t2_loop, tf=0.1, x0=ab.paper.X0, params={"ctrl_theta_hat0": [0, 0, 0]})


def test_non_numeric_constant_is_a_type_error():
    with pytest.raises(TypeError, match=r"delta must be a real number, got 'big'"):
        t2(delta="big")


# ----------------------------------------------------------------------------- xi0, Nussbaum
@pytest.mark.parametrize("factory", [t2, ex_c], ids=["theorem2", "example_c"])
def test_negative_xi0_is_refused(factory):
    with pytest.raises(ValueError, match=r"xi0=-1\.0 must be >= 0.*Definition 1"):
        factory(xi0=-1.0)


def test_negative_xi0_override_is_refused_at_simulate_time(t2_loop):
    with pytest.raises(ValueError, match=r"ctrl_xi0=-1\.0 must be >= 0 \(Definition 1\)"):
        ab.simulate(t2_loop, tf=0.1, x0=ab.paper.X0, params={"ctrl_xi0": -1.0})


@pytest.mark.parametrize("factory", [t2, ex_c], ids=["theorem2", "example_c"])
def test_non_enhanced_nussbaum_is_refused_unless_allowed(factory):
    sq = ab.nussbaum.SquareCos()
    with pytest.raises(ValueError, match=r"xi\*\*2\*cos\(xi\) is not an enhanced Nussbaum "
                                         r"function \(Definition 1\)"):
        factory(nussbaum=sq)
    ctrl = factory(nussbaum=sq, allow_non_enhanced=True)
    assert "xi" in ctrl.state_labels


def test_theorem2_message_says_how_to_allow_non_enhanced():
    with pytest.raises(ValueError, match=r"Lemma 1 does not apply; pass allow_non_enhanced=True"):
        t2(nussbaum=ab.nussbaum.SquareCos())


def test_theorem2_refuses_a_nussbaum_that_is_not_a_nussbaum_function():
    with pytest.raises(TypeError, match=r"nussbaum must be an adaptivebook\.model\.nussbaum"):
        t2(nussbaum=np.sin)


# ----------------------------------------------------------------------------- simulate time
@pytest.mark.parametrize("Gamma, match", [
    (-1.0, r"ctrl_Gamma must be positive definite \(Gamma = Gamma\^T > 0"),
    ([[1e-3, 1e-4], [0.0, 1e-3]], r"ctrl_Gamma must be symmetric"),
    (np.nan, r"ctrl_Gamma must be finite"),
], ids=["negative", "nonsymmetric", "nan"])
def test_bad_gamma_override_at_simulate_time(t2_loop, Gamma, match):
    with pytest.raises(ValueError, match=match):
        ab.simulate(t2_loop, tf=0.1, x0=ab.paper.X0, params={"ctrl_Gamma": Gamma})
    # the refused override does not stick to the loop: the next run uses the default
    res = ab.simulate(t2_loop, tf=0.1, x0=ab.paper.X0)
    assert np.all(np.isfinite(res.states))


def test_bad_gamma_rho_override_at_simulate_time(t1_loop):
    with pytest.raises(ValueError, match=r"ctrl_gamma_rho=-1\.0 must be > 0"):
        ab.simulate(t1_loop, tf=0.1, x0=ab.paper.X0, params={"ctrl_gamma_rho": -1.0})


@pytest.mark.parametrize("tf", [0.0, -1.0, float("nan"), float("inf")])
def test_tf_must_be_finite_and_positive(t2_loop, tf):
    with pytest.raises(ValueError, match=r"tf=.* must be finite and > t0=0\.0"):
        ab.simulate(t2_loop, tf=tf, x0=ab.paper.X0)


def test_wingrock_b_amplitude_must_keep_b_away_from_zero():
    with pytest.raises(ValueError, match=r"amplitude=2\.5 must be smaller than \|offset\|=2\.0.*"
                                         r"Assumptions 2 and 3"):
        ab.wingrock_b(amplitude=2.5)
