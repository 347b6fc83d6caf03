"""Plain MRAC (adaptivebook.laws.mrac): the Lyapunov identity, runs, params, pickles.

Every claim is measured: the identity V' = -e'Qe + L at random states through
the interconnection's own dynamics, V along runs, the tracking error over
successive command periods.
"""

from __future__ import annotations

import copy
import pickle

import numpy as np
import pytest

import adaptivebook as ab
from adaptivebook import mrac as mr
from adaptivebook.laws.tracking import SquareWave

WING = ab.wingrock_system()
NOMINAL = ab.paper.THETA_NOMINAL
RHO0 = -0.3  # the same guess of 1/b the tracking designs start from


def _initial_gains(n=2, bandwidth=2.0, theta=NOMINAL, rho0=RHO0):
    """The matching gains for the nominal theta and a guess rho0 of 1/b."""
    Am, Bm = mr.companion_model(n, bandwidth)
    return {"kx0": Am[-1] * rho0, "kr0": float(Bm[-1, 0] * rho0),
            "w0": np.asarray(theta, float) * rho0}


def _ctrl(gamma=100.0, **kw):
    args = dict(direction=-1, gamma_x=gamma, gamma_r=gamma, gamma_w=gamma, **_initial_gains())
    args.update(kw)
    return mr.mrac_controller(WING, **args)


def _loop(theta=NOMINAL, b=-2.0, smooth=True, ctrl=None, period=10.0, check=True):
    return mr.mrac_loop(WING.plant(theta=theta, b=b), ctrl or _ctrl(),
                        mr.mrac_reference_model(2, 2.0, smooth=smooth),
                        SquareWave(0.2, period), check_assumptions=check)


# ----------------------------------------------------------------------------- identity
@pytest.mark.parametrize("smooth", [False, True])
@pytest.mark.parametrize("switching", [False, True])
def test_lyapunov_rate_identity_at_random_states(smooth, switching):
    """grad V . f (f = python-control's dynamics) equals -e'Qe + L, and L = 0 iff ell = truth."""
    ctrl = mr.mrac_controller(WING, direction=-1, gamma_x=[2.0, 3.0], gamma_r=5.0,
                              gamma_w=[[4.0, 1.0], [1.0, 3.0]], Q=[[2.0, 0.5], [0.5, 1.0]])
    theta, b = (ab.paper.THETA, ab.paper.B) if switching else (NOMINAL, -2.0)
    loop = _loop(theta, b, smooth, ctrl)
    rng = np.random.default_rng(7)
    Ls = []
    for _ in range(20):
        X = rng.standard_normal(loop.nstates)
        t = rng.uniform(0.0, 20.0)
        d = mr.lyapunov_rate(loop, t, X)
        assert d["Vdot"] == pytest.approx(d["minus_eQe"] + d["L"], rel=1e-10, abs=1e-12)
        assert d["minus_eQe"] <= 0
        Ls.append(abs(d["L"]))
    if switching:
        assert min(Ls) > 0  # theta(t), b(t) never equal their nominal values
    else:
        assert max(Ls) == 0.0


def test_identity_fails_for_a_wrong_update_sign():
    """The identity is able to fail: the law with sgn(b) flipped leaves a term."""
    loop = _loop(ctrl=_ctrl(direction=+1), check=False)  # closed_loop would refuse it
    X = np.random.default_rng(3).standard_normal(loop.nstates)
    d = mr.lyapunov_rate(loop, 1.0, X, b_l=-2.0)
    assert abs(d["Vdot"] - d["minus_eQe"]) > 1e-3


# ----------------------------------------------------------------------------- runs
@pytest.fixture(scope="module")
def frozen_run():
    return mr.simulate_mrac(_loop(), tf=40.0, x0=[0.0, 0.0], rtol=1e-10, atol=1e-12)


def test_fast_path_agrees_with_python_control_dynamics():
    loop = _loop(ab.paper.THETA, ab.paper.B)
    fast = mr.simulate_mrac(loop, tf=3.0, x0=[0.1, -0.2], rtol=1e-10, atol=1e-12)
    slow = mr.simulate_mrac(loop, tf=3.0, x0=[0.1, -0.2], rtol=1e-10, atol=1e-12, fast=False)
    assert fast.fast and not slow.fast
    for lab in ("x1", "u", "e1", "kr", "w1"):
        a = fast.outputs[fast.output_labels.index(lab)][-1]
        b = slow.outputs[slow.output_labels.index(lab)][-1]
        assert a == pytest.approx(b, rel=1e-6, abs=1e-9), lab


def test_dissipation_identity_and_V_non_increasing_constant_parameters(frozen_run):
    d = mr.mrac_dissipation(frozen_run)
    assert d["L_max"] == 0.0
    # V(t) - V(0) + int e'Qe = 0 to the integration error
    assert d["relative"] < 1e-6, d["relative"]
    # so V never increases by more than that error (1e-6 of V(0), the tolerance the
    # tracking designs' dissipation checks use)
    assert np.max(np.diff(d["V"])) <= 1e-6 * d["V0"]
    assert d["V"][-1] < 0.9 * d["V0"]  # and it does decrease


def test_tracking_error_converges_constant_parameters(frozen_run):
    res = frozen_run
    e = np.abs(res.outputs[res.output_labels.index("e1")])
    # max |e1| over each 10 s period of the command
    peaks = [e[(res.time >= a) & (res.time < a + 10.0)].max() for a in (0.0, 10.0, 20.0, 30.0)]
    assert all(p2 < p1 for p1, p2 in zip(peaks, peaks[1:])), peaks
    assert peaks[-1] < 0.2 * peaks[0], peaks
    # e in L2: int e'Qe <= V(0)
    assert frozen_run.quadratures["int_eQe"][-1] <= mr.mrac_dissipation(res)["V0"]


def test_smooth_reference_model_is_the_tracking_reference():
    """xm1 of the smooth model is y_r of tracking.reference_model(2) (same command, zero states)."""
    from scipy.linalg import expm

    res = mr.simulate_mrac(_loop(), tf=5.0, x0=[0.0, 0.0], rtol=1e-11, atol=1e-13)
    ref = ab.tracking.reference_model(2, 2.0)
    A, B = np.asarray(ref.A), np.asarray(ref.B)
    xm1 = res.outputs[res.output_labels.index("xm1")]
    # r = 0.2 on (0, 5): y_r(t) = [1 0 0] (e^(A t) - I) A^-1 B r exactly
    idx = np.linspace(1, res.time.size - 1, 25).astype(int)
    yr = [((expm(A * res.time[i]) - np.eye(3)) @ np.linalg.solve(A, B))[0, 0] * 0.2 for i in idx]
    np.testing.assert_allclose(xm1[idx], yr, rtol=0, atol=1e-9)


def test_switching_parameters_leave_a_leftover_and_the_identity_still_holds():
    res = mr.simulate_mrac(_loop(ab.paper.THETA, ab.paper.B), tf=10.0, x0=[0.0, 0.0],
                           rtol=1e-10, atol=1e-12)
    d = mr.mrac_dissipation(res)
    assert d["L_max"] > 0
    assert np.max(np.abs(d["D"])) < 1e-6 * d["V0"]


def test_breakpoints_of_command_and_parameters():
    res = mr.simulate_mrac(_loop(ab.paper.THETA, ab.paper.B), tf=4.0, x0=[0.0, 0.0])
    jumps = np.pi / 3 * np.arange(1, 4)
    assert np.allclose(res.breakpoints, jumps)
    res2 = mr.simulate_mrac(_loop(period=2.0), tf=4.0, x0=[0.0, 0.0])
    assert np.allclose(res2.breakpoints, [1.0, 2.0, 3.0])


# ----------------------------------------------------------------------------- params
@pytest.mark.parametrize("kw, match", [
    ({"direction": 0}, r"direction=0 .*sign of b known"),
    ({"direction": True}, r"direction=True"),
    ({"gamma_w": -1.0}, r"gamma_w must be positive definite"),
    ({"gamma_x": [[1.0, 2.0], [0.0, 1.0]]}, r"gamma_x must be symmetric"),
    ({"gamma_r": 0.0}, r"gamma_r=0.0 must be > 0"),
    ({"Q": [1.0, -1.0]}, r"mrac_Q must be positive definite"),
    ({"Am": [[0.0, 1.0], [4.0, -4.0]]}, r"mrac_Am must be Hurwitz"),
    ({"Am": [[-1.0, 0.0], [0.0, -2.0]]}, r"mrac_Am must be in companion form"),
    ({"w0": [1.0, 2.0, 3.0]}, r"mrac_w0 must have 2 entries"),
    ({"kr0": float("nan")}, r"mrac_kr0=nan must be finite"),
])
def test_bad_params_rejected_naming_the_parameter(kw, match):
    with pytest.raises(ValueError, match=match):
        mr.mrac_controller(WING, **{"direction": -1, **kw})


def test_bad_param_override_rejected_at_simulation():
    with pytest.raises(ValueError, match=r"mrac_gamma_r=-1.0 must be > 0"):
        mr.simulate_mrac(_loop(), tf=1.0, x0=[0.0, 0.0], params={"mrac_gamma_r": -1.0})


def test_unmatched_system_and_mismatched_reference_rejected():
    import sympy as sp

    x1, x2 = sp.symbols("x1 x2")
    unmatched = ab.StrictFeedback([x1, x2], [[x1], [x2]])
    with pytest.raises(ValueError, match="matched uncertainty"):
        mr.mrac_controller(unmatched, direction=1)
    ctrl = mr.mrac_controller(WING, direction=-1, bandwidth=3.0)
    with pytest.raises(ValueError, match="differs from the reference model's Am"):
        mr.mrac_loop(WING.plant(theta=NOMINAL, b=-2.0), ctrl, mr.mrac_reference_model(2, 2.0),
                     SquareWave(0.2, 10.0))


def test_scalar_plant_n1():
    sys = ab.scalar_system()
    ctrl = mr.mrac_controller(sys, direction=1, bandwidth=1.0, gamma_x=5.0, gamma_r=5.0,
                              gamma_w=5.0)
    loop = mr.mrac_loop(sys.plant(theta=0.5, b=1.0), ctrl, mr.mrac_reference_model(1, 1.0),
                        SquareWave(0.3, 8.0))
    res = mr.simulate_mrac(loop, tf=8.0, x0=[0.1], rtol=1e-10, atol=1e-12)
    d = mr.mrac_dissipation(res)
    assert d["relative"] < 1e-6 and np.max(np.diff(d["V"])) <= 1e-6 * d["V0"]


# ----------------------------------------------------------------------------- pickles
def test_loop_survives_copy_and_pickle():
    loop = _loop(ab.paper.THETA, ab.paper.B)
    ref = mr.simulate_mrac(loop, tf=2.0, x0=[0.1, 0.0])
    for how, other in {"copy": copy.copy(loop), "deepcopy": copy.deepcopy(loop),
                       "pickle": pickle.loads(pickle.dumps(loop))}.items():
        res = mr.simulate_mrac(other, tf=2.0, x0=[0.1, 0.0])
        np.testing.assert_array_equal(res.states, ref.states, err_msg=how)
        np.testing.assert_array_equal(res.outputs, ref.outputs, err_msg=how)
    ctrl2 = pickle.loads(pickle.dumps(_ctrl()))
    assert ctrl2.params["mrac_gamma_r"] == 100.0
    ref2 = pickle.loads(pickle.dumps(mr.mrac_reference_model(2, 2.0, smooth=True)))
    assert ref2._adaptivebook["smooth"] and ref2.state_labels == ["xm1", "xm2", "rm"]
