"""Issue 27, item 5: tolerances that mean what they say.

Every accepted ``rtol``/``atol`` either works or is refused before the run with the float64
reason; the defaults of each back end (or the law's own, ``Law.default_tolerances``) meet
the library's thresholds (benchmarks/bench_default_tolerances.py measures every loop).
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import adaptivebook as ab
from adaptivebook import tracking as tr
from adaptivebook.core import validation as v
from adaptivebook.integration.sundials import DEFAULT_TOLERANCES


@pytest.fixture(scope="module")
def theorem1():
    return ab.paper.section5_loops(which=("Theorem1",))["Theorem1"]


# ------------------------------------------------------------------ refused up front, why
@pytest.mark.parametrize("atol", [1e-200, 1e-160, 1e-300, 1e-310, 1e-34])
def test_an_atol_below_the_float64_floor_is_refused_before_the_run(theorem1, atol):
    # 1e-200 was accepted and failed inside Radau with "derivatives too large ... e.g. a
    # Nussbaum gain near overflow" on this loop, which has none
    for backend in ("scipy", "sundials", "auto"):
        with pytest.raises(v.InputError, match=r"atol=.* must be >= .*2 eps\^2 S.*stalls") as err:
            ab.simulate(theorem1, tf=10.0, x0=ab.paper.X0, atol=atol, backend=backend)
        assert "Nussbaum" not in str(err.value)


def test_the_atol_floor_scales_with_the_states(theorem1):
    x0 = np.asarray(ab.paper.X0) * 1e6
    with pytest.raises(v.InputError, match=r"atol=1e-25 must be >= .* scale of x0"):
        ab.simulate(theorem1, tf=0.01, x0=x0, atol=1e-25, backend="scipy")


@pytest.mark.parametrize("backend", ["scipy", "sundials"])
def test_an_atol_just_above_the_floor_works(theorem1, backend):
    """The floor is 2 eps^2 S (S the states' scale, 26.7 here): accepted, it works."""
    scale = max(1.0, float(np.max(np.abs(ab.simulate(
        theorem1, tf=1e-3, x0=ab.paper.X0).states[:, 0]))))
    atol = 1.01 * scale * v.ATOL_MIN
    res = ab.simulate(theorem1, tf=10.0, x0=ab.paper.X0, atol=atol, backend=backend)
    assert res.atol == atol and np.all(np.isfinite(res.states))
    assert ab.analysis.dissipation(res).relative_margin <= 1e-6


def test_an_mrac_loop_from_rest_is_refused_below_the_floor():
    """All states at 0: 1e-34 was accepted and failed after 10 s of calls on every back end."""
    from adaptivebook import mrac

    wing = ab.wingrock_system()
    ctrl = mrac.mrac_controller(wing, direction=-1, gamma_x=10.0, gamma_r=10.0, gamma_w=10.0)
    loop = mrac.mrac_loop(wing.plant(theta=ab.paper.THETA, b=ab.paper.B), ctrl,
                          mrac.mrac_reference_model(2, 2.0), tr.SquareWave(0.2, 10.0))
    with pytest.raises(v.InputError, match=r"atol=1e-34 must be >= 9.86e-32"):
        ab.simulate(loop, 1.0, [0.0, 0.0], atol=1e-34)
    assert np.all(np.isfinite(ab.simulate(loop, 1.0, [0.0, 0.0], atol=1e-28).states))


def test_an_rtol_below_100_eps_is_refused_with_the_reason(theorem1):
    with pytest.raises(v.InputError, match=r"rtol=1e-15 must be >= 2.22e-14: .*100 eps.*"
                                           "round-off"):
        ab.simulate(theorem1, tf=1.0, x0=ab.paper.X0, rtol=1e-15)


@pytest.mark.parametrize("backend", ["scipy", "sundials"])
def test_the_smallest_accepted_rtol_works(theorem1, backend):
    res = ab.simulate(theorem1, tf=10.0, x0=ab.paper.X0, rtol=v.RTOL_MIN, backend=backend)
    assert res.backend == backend and res.rtol == v.RTOL_MIN
    assert ab.analysis.dissipation(res).relative_margin <= 1e-6


# ------------------------------------------------------------------ defaults that hold
def _scalar_sin_exp_flip():
    """The scalar Nussbaum tracking loop whose N(xi) starts in the wrong direction."""
    ctrl = tr.nussbaum_tracking_controller(ab.scalar_system(), lam=0.5, k=1, Gamma=0.5,
                                           nussbaum=ab.SinExp())
    ref = tr.sine_reference(1, [0.5, 0.2], [1.0, 2.3])
    return tr.tracking_loop(ab.scalar_system().plant(theta=[0.8], b=1.5), ctrl, ref)


@pytest.mark.parametrize("backend", ["scipy", "sundials"])
def test_nussbaum_tracking_keeps_its_identity_at_the_defaults(backend):
    """9.0e-6 (scipy) and 2.7e-6 (CVODES) at the back ends' global defaults; the checks ask
    1e-6. The law declares its own defaults (tracking.NUSSBAUM_TOLERANCES)."""
    loop = _scalar_sin_exp_flip()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = ab.simulate(loop, tf=8.0, x0=[0.3], backend=backend)
    assert res.backend == backend
    assert (res.rtol, res.atol) == tr.NUSSBAUM_TOLERANCES[backend]
    assert tr.dissipation(res)["relative"] <= 1e-6


def test_a_given_tolerance_wins_over_the_laws_default():
    res = ab.simulate(_scalar_sin_exp_flip(), tf=0.5, x0=[0.3], backend="sundials", rtol=1e-9)
    assert (res.rtol, res.atol) == (1e-9, tr.NUSSBAUM_TOLERANCES["sundials"][1])
    other = ab.simulate(ab.paper.section5_loops(which=("Theorem2",))["Theorem2"], tf=0.5,
                        x0=ab.paper.X0, backend="sundials")
    assert (other.rtol, other.atol) == DEFAULT_TOLERANCES["sundials"]


# ------------------------------------------------------------------ a failure names the gain
def test_a_run_that_exhausts_its_budget_names_the_gain_at_the_start():
    """Found by the widened property test: an n = 3 Theorem 2 loop with kappa = 1.9e6 at the
    origin ended in "segment [0, 1.0472] s needed more than ... calls" and nothing else."""
    import sympy as sp

    x1, x2, x3 = sp.symbols("x1:4")
    s3 = ab.StrictFeedback([x1, x2, x3], [[0], [0], [sp.sin(x3)]])
    theta = ab.Switching([0.8], relative=0.2, omega=3.0)
    ctrl = ab.theorem2_controller(s3, lam=1.13, delta=theta.radius() * 2.04, k=10.3,
                                  Gamma=1e-3)
    loop = ab.closed_loop(s3.plant(theta=theta, b=ab.wingrock_b(offset=-1.5, amplitude=0.3),
                                   name="plant"), ctrl)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(ab.SimulationError, match=r"right-hand-side calls.*fastest rate at "
                                                     r"the start is about 1.87e\+06 1/s"):
            ab.simulate(loop, tf=2.0, x0=[-0.7, 2.14, 2.73], max_rhs_per_segment=200)


def test_a_budget_failure_names_the_gain_even_when_moderate():
    """Found by benchmarks/property_claims.py: kappa = 3.8e4 at the origin, and the failure said
    only "Radau failed ... Required step size is less than spacing between numbers"."""
    theta = ab.paper.THETA
    wing = ab.wingrock_system()
    ctrl = ab.theorem2_controller(wing, lam=0.1, delta=theta.radius() * 2.43, k=14.7,
                                  Gamma=0.1)
    loop = ab.closed_loop(wing.plant(theta=theta, b=ab.wingrock_b(offset=-2.0), name="plant"),
                          ctrl)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(ab.SimulationError, match=r"fastest rate at the start is about "
                                                     r"3.8e\+04 1/s \(the final gain kappa"):
            ab.simulate(loop, tf=4.0, x0=[-2.593, -2.593], max_rhs_per_segment=1000)


def test_the_certificate_does_not_refuse_round_off_of_v():
    """Found by benchmarks/property_claims.py: a Theorem 1 run from x0 ~ 1e-8 was refused, its
    identity failing by 4.0e-16 (V moved by 2.4e-12) where V ~ 3 is resolved to 7e-16."""
    import sympy as sp

    x1, x2, x3 = sp.symbols("x1:4")
    s3 = ab.StrictFeedback([x1, x2, x3], [[0], [0], [sp.sin(x3)]])
    theta = ab.Switching([0.8], relative=0.2, omega=3.0)
    ctrl = ab.theorem1_controller(s3, lam=0.1, delta=theta.radius() * 2.56, k=10.0,
                                  Gamma=0.1, rho_hat0=-0.3)
    loop = ab.closed_loop(s3.plant(theta=theta, b=ab.wingrock_b(offset=-1.5, amplitude=0.3),
                                   name="plant"), ctrl)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = ab.simulate(loop, tf=2.0, x0=[1e-8, 0.0, 0.0])
    assert ab.analysis.dissipation(res).relative_margin <= 1e-6


@pytest.mark.parametrize("backend", ["scipy", "sundials"])
def test_the_loosest_accepted_atol_runs(backend):
    """Found by the fuzz: atol = 1e-4 (accepted) on III-A broke the certificate by 1.6e-4 of
    the identity's terms, which only rtol was allowed to explain."""
    loop = ab.closed_loop(ab.scalar_system().plant(theta=1.0, b=1.0),
                          ab.example_a_controller(lam=1.0))
    res = ab.simulate(loop, 1.0, [2.0], atol=v.ATOL_MAX, backend=backend)
    assert res.atol == v.ATOL_MAX and np.all(np.isfinite(res.states))


@pytest.mark.parametrize("value", [np.longdouble(1e-10), np.float32(1e-10), np.array(1e-10)])
def test_a_tolerance_of_another_float_type_runs_as_the_number(value):
    """Found by the fuzz: np.longdouble reached LSODA ("Cannot cast scalar from float128")."""
    res = ab.simulate(ab.paper.section5_loops(which=("Theorem2",))["Theorem2"], 0.1,
                      ab.paper.X0, backend="scipy", atol=value, rtol=value)
    assert type(res.atol) is float and res.atol == pytest.approx(1e-10, rel=1e-7)
