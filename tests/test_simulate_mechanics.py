"""How :func:`adaptivebook.sim.simulator` integrates: segments, routing, errors, samples, budget.

Nothing here checks a stored number of a previous run: results are compared
with the analytic breakpoints, with python-control's own interconnect
right-hand side, with a second, independent way of computing the same thing,
or with a bound from the problem's formula.
"""

from __future__ import annotations

import math
import warnings

import control as ct
import numpy as np
import pytest

import adaptivebook as ab
from adaptivebook.laws.regulation import controller_info
from adaptivebook.sim.fused import FusedLoop

X0 = ab.paper.X0
WING = ab.wingrock_system()
THETA_NOM = ab.paper.THETA_NOMINAL


@pytest.fixture(scope="module")
def loops():
    return ab.paper.section5_loops()


def analytic_breaks(omegas, t0, tf):
    pts = {round(k * math.pi / w, 12) for w in omegas for k in range(1, 200)}
    return sorted(t for t in pts if t0 < t < tf)


# ----------------------------------------------------------------------------- segments
def test_segments_stop_at_every_jump_of_theta_and_b():
    # theta jumps at k pi/3, b (omega = 2) at k pi/2: pi is shared
    loop = ab.paper.section5_loops(b=ab.wingrock_b(omega=2.0), which=("AC",))["AC"]
    tf = 5.0
    res = ab.simulate(loop, tf=tf, x0=X0)
    cuts = [s["t0"] for s in res.segments] + [res.segments[-1]["t1"]]
    expected = [0.0] + analytic_breaks((3.0, 2.0), 0.0, tf) + [tf]
    assert len(cuts) == len(expected) == 8
    np.testing.assert_allclose(cuts, expected, rtol=0, atol=1e-12)
    for a, b in zip(res.segments[:-1], res.segments[1:]):
        assert a["t1"] == b["t0"]  # contiguous
    # samples: ordered, both ends included, every sample inside its own segment
    assert np.all(np.diff(res.time) >= 0)
    assert res.time[0] == 0.0 and res.time[-1] == tf
    seg = np.asarray(res.segment_of)
    assert np.all(np.diff(seg) >= 0)
    t_lo = np.array([res.segments[k]["t0"] for k in seg])
    t_hi = np.array([res.segments[k]["t1"] for k in seg])
    assert np.all((t_lo <= res.time) & (res.time <= t_hi))
    for tb in cuts[1:-1]:
        at = np.flatnonzero(res.time == tb)
        assert at.size >= 1  # the jump instant itself is a sample
        # the states are continuous across the jump: all copies carry the same state
        for j in at:
            np.testing.assert_array_equal(res.states[:, j], res.states[:, at[0]])


def test_paper_loop_segments(loops):
    res = ab.simulate(loops["Theorem2"], tf=2.5, x0=X0)
    cuts = [s["t0"] for s in res.segments] + [res.segments[-1]["t1"]]
    np.testing.assert_allclose(cuts, [0.0, math.pi / 3, 2 * math.pi / 3, 2.5], atol=1e-12)
    method = {"scipy": "LSODA", "sundials": "CVODES-BDF", "native": "DOPRI5 (C)"}[res.backend]
    assert all(s["method"] == method and s["nfev"] > 0 for s in res.segments)
    assert res.nfev == sum(s["nfev"] for s in res.segments)


def test_plant_without_jumps_is_one_segment():
    plant = WING.plant(theta=THETA_NOM, b=-2.0)
    ctrl = ab.theorem1_controller(WING, lam=0.6, delta=0.6, k=1.0, Gamma=1e-3, rho_hat0=-0.3)
    res = ab.simulate(ab.closed_loop(plant, ctrl), tf=2.0, x0=X0)
    assert [(s["t0"], s["t1"]) for s in res.segments] == [(0.0, 2.0)]


# ----------------------------------------------------------------------------- fast routing
@pytest.mark.parametrize("key", ab.paper.CONTROLLERS)
def test_fast_routing_equals_the_interconnect(loops, key):
    # fast=True also integrates two dissipation quadratures, which changes the solver's
    # step control: the two runs are different discretizations of the same equations.
    # At rtol = 1e-11 their discretization error is well below the 1e-9 compared here.
    # One integrator for both (the back ends are compared in test_sundials).
    fast = ab.simulate(loops[key], tf=2.0, x0=X0, fast=True, rtol=1e-11, backend="scipy")
    slow = ab.simulate(loops[key], tf=2.0, x0=X0, fast=False, rtol=1e-11, backend="scipy")
    np.testing.assert_allclose(fast.states[:, -1], slow.states[:, -1], rtol=1e-9, atol=0)
    np.testing.assert_allclose(fast.outputs[:, -1], slow.outputs[:, -1], rtol=1e-9, atol=0)


@pytest.mark.parametrize("key", ab.paper.CONTROLLERS)
@pytest.mark.parametrize("params", [{}, {"ctrl_Gamma": 0.05}], ids=["defaults", "override"])
def test_fast_rhs_equals_python_control_rhs_at_random_states(loops, key, params):
    """The fused loop graph against python-control's own (public) interconnect dynamics."""
    loop = loops[key]
    fl = FusedLoop(loop, params)
    plant, ctrl = ab.loop_parts(loop)
    b = plant._adaptivebook["b"]
    k = np.asarray(controller_info(ctrl)["core"].constants({**ctrl.params, **params})["k"])
    nx = loop.nstates
    rng = np.random.default_rng(sum(map(ord, key)))
    labels = loop.state_labels
    out_labels = loop.output_labels
    for _ in range(25):
        X = rng.normal(scale=2.0, size=nx)
        if "ctrl_xi" in labels:  # N(xi) is defined on xi >= 0
            X[labels.index("ctrl_xi")] = abs(X[labels.index("ctrl_xi")]) % 5.0
        if "ctrl_rho_hat" in labels:
            X[labels.index("ctrl_rho_hat")] = -abs(X[labels.index("ctrl_rho_hat")])
        t = float(rng.uniform(0.0, 10.0))
        ref = loop.dynamics(t, X, np.zeros(0), params)
        ref_out = loop.output(t, X, np.zeros(0), params)
        # the fast loop may carry extra quadrature states after the loop's own
        Xq = np.concatenate([X, rng.normal(size=2)]) if fl.quad else X
        fl.start_segment(t, t)
        got = fl.rhs(t, Xq)
        np.testing.assert_allclose(got[:nx], ref, rtol=1e-13, atol=0)
        np.testing.assert_allclose(fl.outputs(t, Xq), ref_out, rtol=1e-13, atol=0)
        if fl.quad:  # d/dt int sum k_i s_i^2 and d/dt int (b N + 1) xi'
            s = np.array([ref_out[out_labels.index(f"s{i + 1}")] for i in range(k.size)])
            assert got[nx] == pytest.approx(float(np.dot(k, s * s)), rel=1e-13)
            if "ctrl_xi" in labels:
                N = ref_out[out_labels.index("N")]
                xi_dot = ref[labels.index("ctrl_xi")]
                assert got[nx + 1] == pytest.approx((b(t)[0] * N + 1.0) * xi_dot, rel=1e-12)
            else:
                assert got[nx + 1] == 0.0


# ----------------------------------------------------------------------------- SimulationError
def _blowup_loop():
    """A user plant x' = x^3 + 1e-6 u: finite escape at t* = 1 / (2 x0^2) whatever u does."""
    plant = ct.nlsys(lambda t, x, u, params: [x[0] ** 3 + 1e-6 * u[0]], None, inputs=["u"],
                     states=["x"], outputs=["x"], name="plant")
    return ab.closed_loop(plant, ab.example_a_controller(lam=1.0))


@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")
def test_finite_escape_raises_simulation_error_with_the_time():
    loop = _blowup_loop()
    x0 = 10.0
    t_escape = 1.0 / (2.0 * x0**2)
    with pytest.raises(ab.SimulationError, match=r"at t=0\.00500") as info:
        ab.simulate(loop, tf=1.0, x0=[x0], method="Radau")
    err = info.value
    assert err.t is not None and 0.0 < err.t < 1.0
    # the 1e-6 u term shifts the escape by a relative O(1e-6) only
    assert err.t == pytest.approx(t_escape, rel=1e-4)
    assert f"t={err.t:.9g}" in str(err)


@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")
def test_infinite_derivative_names_the_state_and_the_time():
    loop = _blowup_loop()
    with pytest.raises(ab.SimulationError, match=r"the derivative of plant_x is -?inf at "
                                                  r"t=0\.00500") as info:
        ab.simulate(loop, tf=1.0, x0=[10.0], method="LSODA", max_rhs_per_segment=200_000)
    assert info.value.signal == loop.state_labels[0] == "plant_x"
    assert info.value.t == pytest.approx(1.0 / (2.0 * 10.0**2), rel=1e-4)


@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")
def test_nussbaum_gain_at_the_edge_of_float64_raises_simulation_error(loops):
    # xi(0) = 26.6 < xi_max: N ~ 1e307 is finite but u = N ubar is not
    with pytest.raises(ab.SimulationError, match=r"is inf at t=0 s") as info:
        ab.simulate(loops["Theorem2"], tf=0.1, x0=X0, params={"ctrl_xi0": 26.6})
    assert info.value.t == 0.0
    assert info.value.signal.startswith("plant_")


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_overflowing_jacobian_raises_simulation_error(loops):
    with pytest.raises(ab.SimulationError, match=r"t="):
        ab.simulate(loops["Theorem2"], tf=0.1, x0=X0, params={"ctrl_xi0": 26.5},
                    method="Radau")


# ----------------------------------------------------------------------------- dense samples
def test_samples_include_solver_steps_and_capture_the_peak():
    loop = ab.paper.section5_loops(b=ab.wingrock_b(offset=2.0), which=("Theorem2",))["Theorem2"]
    n_points, dense = 2001, 3
    res = ab.simulate(loop, tf=1.0, x0=X0, n_points=n_points, dense_per_step=dense)
    u = ab.analysis.signal(res, "u")
    steps = sum(s["steps"] for s in res.segments)
    # every step end plus `dense` points inside each step, on top of the uniform grid
    assert res.time.size >= steps * (dense + 1) + 1
    assert res.time.size > n_points
    peak = np.max(np.abs(u))
    grid = np.linspace(0.0, 1.0, n_points)
    on_grid = np.max(np.abs(np.interp(grid, res.time, u)))
    assert peak > 1e6
    assert on_grid < peak / 10  # a uniform grid alone would miss the peak of u
    # the peak is a real value of the loop's output at that state, not an artefact
    j = int(np.argmax(np.abs(u)))
    out = loop.output(res.time[j], res.states[:, j], np.zeros(0))
    assert out[loop.output_labels.index("u")] == pytest.approx(u[j], rel=1e-12)


def test_every_solver_step_is_a_sample_however_close():
    from adaptivebook.integration.samples import sample_times
    steps = np.array([0.0, 0.0453, 0.0453 + 1.5e-9, 0.0453 + 3e-9, 0.0453 + 4.5e-9, 1.0])
    inner = (steps[:-1, None] + np.diff(steps)[:, None] * (np.arange(1, 101) / 101)).ravel()
    ts = sample_times(steps, np.concatenate([inner, np.linspace(0, 1, 2001)]))
    assert np.all(np.isin(steps, ts))
    assert np.all(np.diff(ts) > 0)
    # every dense point of a step (1/101 of it apart) is kept too: none is a near-duplicate
    assert np.all(np.isin(inner, ts))


def _third_order_nussbaum_loop():
    import sympy as sp
    x1, x2, x3 = sp.symbols("x1 x2 x3")
    chain = ab.StrictFeedback(states=[x1, x2, x3], regressors=[[0], [0], [x1**2]])
    ctrl = ab.theorem2_controller(chain, lam=0.5, delta=0.5, k=[1, 1, 1], Gamma=1e-2,
                                  nussbaum=ab.nussbaum.SinExp())
    return ab.closed_loop(chain.plant(theta=[1.0], b=2.0, name="plant"), ctrl)


def _peak(res):
    u = ab.analysis.signal(res, "u")
    j = int(np.argmax(np.abs(u)))
    return abs(u[j]), res.time[j]


def test_a_peak_does_not_depend_on_tf_or_dense_per_step():
    # b > 0 unknown to Theorem 2: xi travels and u peaks for microseconds near t = 1 ms,
    # on solver steps about 1e-9 s apart; one segment [0, tf], so tf must not matter
    loop = _third_order_nussbaum_loop()
    x0 = [-1.0, 1.0, 0.5]
    # (scipy's dense output; the compiled back end's peaks: test_sundials)
    runs = {(tf, 3): ab.simulate(loop, tf=tf, x0=x0, backend="scipy")
            for tf in (1.0, 10.0, 30.0)}
    runs.update({(1.0, d): ab.simulate(loop, tf=1.0, x0=x0, dense_per_step=d, backend="scipy")
                 for d in (1, 20, 100)})
    peaks = {key: _peak(r) for key, r in runs.items()}
    ref_u, ref_t = peaks[(1.0, 3)]
    assert ref_u > 1e7
    for key, (u, t) in peaks.items():
        assert u == pytest.approx(ref_u, rel=1e-9), key
        assert t == pytest.approx(ref_t, abs=1e-12), key
    # the peak is the loop's own output at that state, not an interpolation artefact
    res = runs[(1.0, 100)]
    j = int(np.argmax(np.abs(ab.analysis.signal(res, "u"))))
    out = loop.output(res.time[j], res.states[:, j], np.zeros(0))
    assert abs(out[loop.output_labels.index("u")]) == pytest.approx(ref_u, rel=1e-12)


def test_the_howto_hard_case_peak_with_many_dense_points():
    # docs/howto/solver.md "The hard case": max |u| about 5.8e6 whatever dense_per_step
    loop = ab.paper.section5_loops(b=ab.wingrock_b(offset=2.0), which=("Theorem2",))["Theorem2"]
    peaks = [_peak(ab.simulate(loop, tf=2.0, x0=X0, dense_per_step=d))[0] for d in (3, 100)]
    assert peaks[0] > 5.7e6
    assert peaks[1] == pytest.approx(peaks[0], rel=1e-9)


# ----------------------------------------------------------------------------- user plant
def _user_wingrock(b=-2.0):
    th = THETA_NOM

    def upd(t, x, u, params):
        return [x[1], th[0] * x[0] + th[1] * x[1] + b * u[0]]

    return ct.nlsys(upd, None, inputs=["u"], states=["x1", "x2"], outputs=["x1", "x2"],
                    name="plant")


@pytest.mark.parametrize("which", ["theorem1", "theorem2"])
def test_user_nlsys_plant_works_and_converges(which):
    if which == "theorem1":
        ctrl = ab.theorem1_controller(WING, lam=0.6, delta=0.6, k=[1, 1], Gamma=1e-3,
                                      rho_hat0=-0.3)
    else:
        ctrl = ab.theorem2_controller(WING, lam=0.6, delta=0.6, k=[1, 1], Gamma=1e-3)
    tf, lam = 5.0, 0.6
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no plant signals: no assumption check, no warning
        loop = ab.closed_loop(_user_wingrock(), ctrl)
    res = ab.simulate(loop, tf=tf, x0=X0, rtol=1e-11)
    x = res.outputs[:2]
    assert np.linalg.norm(x[:, -1]) < np.linalg.norm(X0) * math.exp(-lam * tf)
    # the same equations built by the library (constant theta, b = -2) give the same run;
    # the library plant carries b(t), so that run also integrates the dissipation
    # quadratures (other solver steps): rtol = 1e-11 keeps both well inside the 1e-9 here,
    # and atol = 1e-12 (vs |x0| = 2.7) covers states that have decayed to ~1e-6
    ref_loop = ab.closed_loop(WING.plant(theta=ab.Constant(THETA_NOM), b=-2.0), ctrl)
    ref = ab.simulate(ref_loop, tf=tf, x0=X0, rtol=1e-11)
    np.testing.assert_allclose(res.states[:, -1], ref.states[:, -1], rtol=1e-9, atol=1e-12)


def test_user_plant_skips_the_direction_check_that_a_library_plant_gets():
    ctrl = ab.theorem1_controller(WING, lam=0.6, delta=0.6, k=[1, 1], Gamma=1e-3,
                                  rho_hat0=0.3)  # direction +1, but b = -2
    with pytest.raises(ValueError, match=r"Assumption 2"):
        ab.closed_loop(WING.plant(theta=THETA_NOM, b=-2.0), ctrl)
    loop = ab.closed_loop(_user_wingrock(), ctrl)  # nothing to check against
    assert loop.nstates == 5


# ----------------------------------------------------------------------------- params override
def test_params_override_changes_the_result_and_does_not_stick(loops):
    loop = loops["Theorem1"]
    labels = list(loop.state_labels)
    th = [labels.index("ctrl_theta_hat1"), labels.index("ctrl_theta_hat2")]
    small = ab.simulate(loop, tf=1.0, x0=X0, params={"ctrl_Gamma": 1e-3})
    large = ab.simulate(loop, tf=1.0, x0=X0, params={"ctrl_Gamma": 1e-1})
    default = ab.simulate(loop, tf=1.0, x0=X0)
    a, b = small.states[th, -1], large.states[th, -1]
    assert not np.allclose(a, b, rtol=1e-3, atol=0)
    # theta_hat(0) = 0 and theta_hat' = Gamma tau: the larger gain moves the estimate more
    assert np.linalg.norm(b) > 10 * np.linalg.norm(a)
    # the default Gamma is 1e-3: same run, so the 1e-1 override did not stick to the loop
    np.testing.assert_array_equal(default.states[:, -1], small.states[:, -1])
    assert large.sim_params == {"ctrl_Gamma": 1e-1}


def test_controller_dynamics_follow_a_params_override_at_the_same_point():
    ctrl = ab.theorem2_controller(WING, lam=0.6, delta=0.6, k=1.0, Gamma=1e-3)
    xc, x = np.array([0.1, -0.2, 0.3]), np.array([-1.0, 2.5])
    d_small = ctrl.dynamics(0.0, xc, x, params={"ctrl_Gamma": 1e-3})
    d_large = ctrl.dynamics(0.0, xc, x, params={"ctrl_Gamma": 1e-1})
    # theta_hat' = Gamma tau_n: 100 times the gain, 100 times the derivative
    np.testing.assert_allclose(d_large[:2], 100 * d_small[:2], rtol=1e-12)


# ----------------------------------------------------------------------------- budget fallback
def test_budget_fallback_to_radau(loops):
    loop = loops["Theorem1"]
    ref = ab.simulate(loop, tf=1.0, x0=X0)  # LSODA
    plain = ab.simulate(loop, tf=1.0, x0=X0, method="RK45")
    assert [s["method"] for s in plain.segments] == ["RK45"]  # within the default budget
    budget = 200
    res = ab.simulate(loop, tf=1.0, x0=X0, method="RK45", max_rhs_per_segment=budget)
    assert [s["method"] for s in res.segments] == ["Radau"]
    assert res.nfev > budget  # the aborted RK45 attempt is counted too
    assert res.nfev > res.segments[0]["nfev"]
    # both at rtol 1e-9: the fallback run is the same solution
    np.testing.assert_allclose(res.states[:, -1], ref.states[:, -1], rtol=1e-7, atol=0)


def test_budget_fallback_also_exhausted_raises():
    loop = ab.paper.section5_loops(which=("Theorem1",))["Theorem1"]
    with pytest.raises(ab.SimulationError, match=r"needed more than 50 right-hand-side calls "
                                                  r"with RK45 and Radau") as info:
        ab.simulate(loop, tf=1.0, x0=X0, method="RK45", max_rhs_per_segment=1)
    assert info.value.t == 0.0


def test_controller_info_reports_the_nussbaum(loops):
    _, ctrl = ab.loop_parts(loops["Theorem2"])
    assert isinstance(controller_info(ctrl)["core"].nussbaum, ab.SinExp)
