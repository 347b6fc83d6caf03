"""The paper's claims, measured on simulated trajectories.

* Section III: each scalar law makes x decay at least like e^(-lambda t) and
  satisfies its dissipation inequality.
* Section V: every controller keeps all signals bounded, converges, and
  satisfies the integrated Lyapunov inequality (margin <= 1e-6 of V(0)).
* Random n = 1, 2, 3 systems (polynomial and non-polynomial regressors,
  switching theta(t) within delta, b(t) of either sign for Theorem 2): the
  dissipation inequality holds, |x| e^(lambda t) does not grow, xi >= 0.
"""

import numpy as np
import pytest
import sympy as sp

import adaptivebook as ab
from adaptivebook.evaluation.analysis import decay_rate, dissipation, envelope, signal, state_norm


def envelope_halves(res, lam):
    """sup |x| e^(lam t) over the first and the second half of the run."""
    t = np.asarray(res.time)
    e = state_norm(res) * np.exp(lam * t)
    half = t <= t[-1] / 2
    return e[half].max(), e[~half].max()


# ----------------------------------------------------------------------------- Section III
@pytest.mark.parametrize("lam", [0.5, 1.0, 2.0])
def test_example_a_decays_like_exp_minus_lambda(lam):
    plant = ab.scalar_system().plant(theta=2.0, b=1.0)
    res = ab.simulate(ab.closed_loop(plant, ab.example_a_controller(lam=lam, k=1.0)),
                      tf=6.0, x0=[1.5])
    first, second = envelope_halves(res, lam)
    assert second <= first
    assert decay_rate(res) >= lam
    d = dissipation(res, l_theta=[2.0])
    assert d.relative_margin <= 1e-6


def test_example_a_lambda_zero_is_slower_than_lambda_positive():
    plant = ab.scalar_system().plant(theta=2.0, b=1.0)
    r0 = ab.simulate(ab.closed_loop(plant, ab.example_a_controller(lam=0.0)), tf=6.0, x0=[1.5])
    plant = ab.scalar_system().plant(theta=2.0, b=1.0)
    r1 = ab.simulate(ab.closed_loop(plant, ab.example_a_controller(lam=1.5)), tf=6.0, x0=[1.5])
    assert abs(signal(r1, "x")[-1]) < abs(signal(r0, "x")[-1])
    assert decay_rate(r1) > decay_rate(r0)


def test_example_a_estimate_converges_without_pe():
    """a_hat has a limit (a_hat' in L1) that need not be the true a."""
    a = 2.0
    plant = ab.scalar_system().plant(theta=a, b=1.0)
    res = ab.simulate(ab.closed_loop(plant, ab.example_a_controller(lam=1.0)), tf=8.0, x0=[1.0])
    a_hat = signal(res, "a_hat")
    t = np.asarray(res.time)
    late = a_hat[t >= 4.0]
    assert np.ptp(late) < 1e-6 * max(1.0, abs(late[-1]))
    assert abs(a_hat[-1] - a) > 0.1  # converged, but not to a: no persistence of excitation


def test_example_b_switching_parameter():
    a = ab.Switching([1.0], relative=0.5, omega=3.0)
    lam, delta = 1.0, a.radius()
    plant = ab.scalar_system().plant(theta=a, b=1.0)
    res = ab.simulate(ab.closed_loop(plant, ab.example_b_controller(lam=lam, delta=delta)),
                      tf=6.0, x0=[2.0])
    first, second = envelope_halves(res, lam)
    assert second <= first
    assert decay_rate(res) >= lam
    assert dissipation(res).relative_margin <= 1e-6
    assert len(res.segments) == len(a.breakpoints(0.0, 6.0)) + 1


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_example_c_unknown_gain_both_signs(sign):
    a = ab.Switching([1.0], relative=0.2, omega=3.0)
    b = ab.wingrock_b(offset=sign * 1.0, amplitude=0.2)
    lam = 0.5
    plant = ab.scalar_system().plant(theta=a, b=b)
    ctrl = ab.example_c_controller(lam=lam, delta=a.radius())
    res = ab.simulate(ab.closed_loop(plant, ctrl), tf=6.0, x0=[1.0])
    xi = signal(res, "xi")
    assert xi.min() >= 0.0 and np.all(np.diff(xi) >= -1e-12)
    d = dissipation(res)
    assert d.xi_dot_min >= 0.0
    assert d.relative_margin <= 1e-6
    first, second = envelope_halves(res, lam)
    assert second <= first
    assert decay_rate(res) >= lam


# ----------------------------------------------------------------------------- Section V
@pytest.fixture(scope="module")
def section5():
    loops = ab.paper.section5_loops()
    return {k: ab.simulate(loop, tf=ab.paper.TF, x0=ab.paper.X0) for k, loop in loops.items()}


@pytest.mark.parametrize("key", ["AC", "Theorem1", "Theorem2"])
def test_section5_bounded_convergent_dissipative(section5, key):
    res = section5[key]
    xn = state_norm(res)
    assert np.all(np.isfinite(res.outputs)) and np.all(np.isfinite(res.states))
    assert xn[-1] < 1e-8 * xn[0]  # converges
    assert np.max(np.abs(signal(res, "u"))) < 1e3  # bounded input (b < 0: no sign flip)
    for j in (1, 2):
        assert np.max(np.abs(signal(res, f"theta_hat{j}"))) < 1.0
    d = dissipation(res)
    assert d.relative_margin <= 1e-6
    # the controller's known part of V, and the whole V never below it
    s2 = signal(res, "s1") ** 2 + signal(res, "s2") ** 2
    np.testing.assert_allclose(signal(res, "V_s"), 0.5 * s2, rtol=1e-12, atol=1e-300)
    assert np.all(d.V >= signal(res, "V_s"))
    # the part of V that is not the (large) estimation error: still no violation
    assert d.margin <= 1e-6 * 0.5 * float(np.sum(np.asarray(ab.paper.X0) ** 2))
    assert d.margin_vs_dissipated <= 1e-6


def test_section5_theorem2_xi_nonnegative_and_nondecreasing(section5):
    xi = signal(section5["Theorem2"], "xi")
    assert xi.min() >= 0.0
    assert np.all(np.diff(xi) >= -1e-12)


@pytest.mark.parametrize("key", ["Theorem1", "Theorem2"])
def test_section5_exponential_rate(section5, key):
    res = section5[key]
    assert decay_rate(res) >= ab.paper.LAM
    first, second = envelope_halves(res, ab.paper.LAM)
    assert second <= first
    assert np.isfinite(envelope(res))


def test_section5_theorem2_positive_b_needs_a_sign_flip():
    loop = ab.paper.section5_loops(b=ab.wingrock_b(offset=2.0), which=("Theorem2",))["Theorem2"]
    res = ab.simulate(loop, tf=4.0, x0=ab.paper.X0)
    xi, N = signal(res, "xi"), signal(res, "N")
    assert xi.min() >= 0 and xi.max() > np.pi  # xi passed pi: sin(xi) changed sign
    assert N.min() < 0
    assert state_norm(res)[-1] < 1e-3 * state_norm(res)[0]
    assert dissipation(res).relative_margin <= 1e-6


# ----------------------------------------------------------------------------- random systems
X1, X2, X3 = sp.symbols("x1 x2 x3")
POOL = {
    1: [[[X1**2]], [[X1]], [[sp.sin(X1)]], [[X1, X1**2]]],
    2: [[[X1, 0], [0, X2]], [[X1**2], [X2]], [[sp.sin(X1)], [X1 * X2]], [[0, 0], [X1, X2]]],
    3: [[[X1], [0], [0]], [[X1**2], [0], [0]], [[0], [X1 * X2], [0]], [[0], [0], [X3**2]],
        [[0], [0], [sp.sin(X3)]]],
}


def random_cases(seed=20261213, per_n=3):
    rng = np.random.default_rng(seed)
    cases = []
    for n in (1, 2, 3):
        for j in range(per_n):
            phi = POOL[n][int(rng.integers(len(POOL[n])))] if j else POOL[n][j]
            if n == 1 and j == 2:
                phi = POOL[1][2]  # always one non-polynomial scalar case
            q = len(phi[0])
            nominal = rng.uniform(-1.5, 1.5, size=q)
            rel = rng.uniform(0.05, 0.4)
            omega = rng.uniform(1.0, 6.0)
            sign = 1.0 if rng.random() < 0.5 else -1.0
            x0 = rng.uniform(-1.0, 1.0, size=n)
            lam = float(rng.uniform(0.2, 1.0))
            cases.append((n, phi, nominal, rel, omega, sign, x0, lam))
    return cases


CASES = random_cases()


@pytest.mark.parametrize("case", CASES, ids=[f"n{c[0]}-{i}" for i, c in enumerate(CASES)])
@pytest.mark.parametrize("which", ["theorem1", "theorem2"])
def test_random_systems(case, which):
    n, phi, nominal, rel, omega, sign, x0, lam = case
    xs = [X1, X2, X3][:n]
    system = ab.StrictFeedback(xs, phi)
    theta = ab.Switching(nominal, relative=rel, omega=omega)
    delta = theta.radius() * 1.05
    b = ab.wingrock_b(offset=sign * 1.5, amplitude=0.3, omega=omega)
    plant = system.plant(theta=theta, b=b, name="plant")
    if which == "theorem1":
        ctrl = ab.theorem1_controller(system, lam=lam, delta=delta, k=1.0, Gamma=0.5,
                                      rho_hat0=sign * 0.5)
    else:
        ctrl = ab.theorem2_controller(system, lam=lam, delta=delta, k=1.0, Gamma=0.5)
    res = ab.simulate(ab.closed_loop(plant, ctrl), tf=4.0, x0=x0)
    d = dissipation(res)
    assert d.relative_margin <= 1e-6
    first, second = envelope_halves(res, lam)
    assert second <= first
    if which == "theorem2":
        xi = signal(res, "xi")
        assert xi.min() >= 0.0
        assert d.xi_dot_min >= 0.0
