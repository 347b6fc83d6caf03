"""Loops with more blocks: saturation, input disturbance, sensor noise, on the fast path.

Each block's map is checked on the run's own samples (the applied input is the
clipped command, the measured state the true one plus the noise), the fused
path against python-control's own interconnection, and the analysis on
responses of every kind.
"""

import pickle
import warnings

import control as ct
import numpy as np
import pytest

import adaptivebook as ab
from adaptivebook import blocks
from adaptivebook.core.validation import InputError, InputTypeError
from adaptivebook.evaluation.analysis import signal


def _wing_loop(limit=20.0, amplitude=1e-3, seed=1, lam=0.6):
    wing = ab.wingrock_system()
    plant = wing.plant(theta=ab.paper.THETA, b=ab.paper.B, name="plant")
    ctrl = ab.theorem2_controller(wing, lam=lam, delta=0.6, k=1, Gamma=1e-3)
    noise = blocks.SineNoise(amplitude, dim=2, seed=seed)
    return ab.closed_loop(plant, ctrl, actuator=[blocks.saturation(limit)],
                          sensor=[blocks.sensor_noise(noise, wing)]), noise


def test_sine_noise_is_bounded_and_its_expression_matches():
    n = blocks.SineNoise(2e-3, dim=2, n_tones=6, band=(0.5, 40.0), seed=3)
    t = np.linspace(0.0, 200.0, 400_001)
    v = n.values(t)
    assert v.shape == (2, t.size)
    assert np.max(np.abs(v)) <= 2e-3
    assert np.max(np.abs(v)) > 0.3 * 2e-3  # not a vanishing signal
    import casadi as ca

    ts = ca.SX.sym("t")
    f = ca.Function("n", [ts], [ca.vertcat(*n.sx(ts))])
    for tt in (0.0, 1.234, 77.7):
        assert np.allclose(np.asarray(f(tt)).ravel(), n(tt), rtol=0, atol=1e-15)
    assert np.allclose(blocks.SineNoise(1.0, seed=5).values(t[:50]),
                       blocks.SineNoise(1.0, seed=5).values(t[:50]))  # deterministic


def test_saturation_and_noisy_sensor_run_on_the_fast_path():
    loop, noise = _wing_loop()
    res = ab.simulate(loop, tf=3.0, x0=ab.paper.X0)
    assert res.path == "fused"
    u, applied = signal(res, "u"), signal(res, "sat_u")
    assert np.max(np.abs(applied)) <= 20.0
    assert np.max(np.abs(u)) > 20.0  # the limit is active in this run
    assert np.array_equal(applied, np.clip(u, -20.0, 20.0))
    meas = np.vstack([signal(res, "sensor_x1"), signal(res, "sensor_x2")])
    true = np.vstack([signal(res, "x1"), signal(res, "x2")])
    assert np.allclose(meas - true, noise.values(res.time), rtol=0, atol=1e-15)
    # the controller saw the measured state: its s1 is mu (x1 + n1)
    assert np.allclose(signal(res, "s1"), signal(res, "mu") * meas[0], rtol=1e-12, atol=0)


def test_fast_path_equals_the_interconnection():
    loop, _ = _wing_loop()
    # Same equations, two integrations: they differ by the solvers' errors, amplified in u by
    # the law's gains (measured 8e-6 at rtol 1e-9, 1.9e-6 at 1e-10, 1.4e-7 at 1e-11: it
    # shrinks with rtol, as a solver error must). At rtol 1e-10 the bound below has a
    # factor 10 of room, not a last digit that a patch release of scipy can move.
    fast = ab.simulate(loop, tf=0.6, x0=ab.paper.X0, n_points=61, rtol=1e-10, atol=1e-16)
    slow = ab.simulate(loop, tf=0.6, x0=ab.paper.X0, n_points=61, fast=False, rtol=1e-10,
                       atol=1e-16)
    assert slow.path == "generic"
    # compare at the uniform grid, which is a sample of both runs (a linear interpolation
    # between each run's own samples would measure where the samples fall, not the paths)
    grid = np.linspace(0, 0.6, 61)

    def at_grid(res, name):
        j = np.searchsorted(res.time, grid)
        j = np.where(j < res.time.size, j, res.time.size - 1)
        assert np.allclose(res.time[j], grid, rtol=0, atol=1e-12), "grid point not sampled"
        return signal(res, name)[j]

    for name in ("x1", "x2", "xi", "sat_u"):
        a, b = at_grid(fast, name), at_grid(slow, name)
        assert np.max(np.abs(a - b)) <= 1e-6 * max(1.0, np.max(np.abs(b))), name


def test_the_issue_saturation_measurements():
    """|u| <= 10 breaks Theorem 2 within a second (issue: 0.154 s); |u| <= 20 holds."""
    loop10, _ = _wing_loop(limit=10.0, amplitude=0.0)
    with pytest.raises(ab.SimulationError) as err:
        ab.simulate(loop10, tf=5.0, x0=ab.paper.X0)
    assert err.value.t is not None and err.value.t < 1.0
    loop20, _ = _wing_loop(limit=20.0, amplitude=0.0)
    res = ab.simulate(loop20, tf=5.0, x0=ab.paper.X0)
    assert abs(signal(res, "x1")[-1]) < 1e-4
    assert np.max(signal(res, "xi")) < 10.0


def test_switching_disturbance_restarts_the_solver():
    sys = ab.scalar_system()
    plant = sys.plant(theta=1.0, b=1.0)
    d = ab.Custom(lambda t: 0.1 if np.sin(2.0 * t) > 0 else -0.1, nominal=0.0,
                  breakpoints=lambda t0, tf: [k * np.pi / 2 for k in range(1, 20)
                                              if t0 < k * np.pi / 2 < tf])
    loop = ab.closed_loop(plant, ab.example_a_controller(lam=1.0),
                          actuator=[blocks.input_disturbance(d)])
    res = ab.simulate(loop, tf=5.0, x0=[0.5])
    assert res.path == "fused"
    starts = [s["t0"] for s in res.segments]
    assert all(any(abs(t - k * np.pi / 2) < 1e-12 for t in starts) for k in (1, 2, 3))
    offset = signal(res, "dist_u") - signal(res, "u")
    t0 = np.array([s["t0"] for s in res.segments])[res.segment_of]
    t1 = np.array([s["t1"] for s in res.segments])[res.segment_of]
    inside = (res.time > t0) & (res.time < t1)
    assert np.allclose(offset[inside], d.values(res.time[inside])[0], rtol=0, atol=1e-15)
    assert set(np.round(offset[inside], 12)) == {0.1, -0.1}


def test_tracking_loop_with_blocks_on_the_fast_path():
    wing = ab.wingrock_system()
    tr = ab.tracking
    ctrl = tr.exact_tracking_controller(wing, lam=0.5, k=1, Gamma=0.01, rho_hat0=-0.3)
    plant = wing.plant(theta=ab.paper.THETA.nominal if hasattr(ab.paper.THETA, "nominal")
                       else ab.paper.THETA, b=-2.0)
    loop = ab.closed_loop(plant, ctrl, reference=tr.reference_model(2),
                          command=tr.SquareWave(0.2, 10.0),
                          actuator=[blocks.saturation(30.0)],
                          sensor=[blocks.sensor_noise(blocks.SineNoise(1e-4, seed=2), wing)])
    fast = ab.simulate(loop, tf=1.0, x0=[0.1, 0.0], rtol=1e-8, atol=1e-10)
    assert fast.path == "fused"
    slow = ab.simulate(loop, tf=1.0, x0=[0.1, 0.0], rtol=1e-8, atol=1e-10, fast=False)
    grid = np.linspace(0, 1.0, 41)
    for name in ("x1", "e", "sat_u", "sensor_x1"):
        a = np.interp(grid, fast.time, signal(fast, name))
        b = np.interp(grid, slow.time, signal(slow, name))
        assert np.max(np.abs(a - b)) <= 1e-5 * max(1.0, np.max(np.abs(b))), name
    assert np.max(np.abs(signal(fast, "sat_u"))) <= 30.0


def test_block_input_errors_name_the_parameter():
    with pytest.raises(InputError, match="limit"):
        blocks.saturation(0.0)
    with pytest.raises(InputTypeError, match="limit"):
        blocks.saturation("10")
    with pytest.raises(InputError, match="amplitude"):
        blocks.SineNoise(-1.0)
    with pytest.raises(InputError, match="channels"):
        blocks.sensor_noise(blocks.SineNoise(1.0, dim=3), ["x1", "x2"])
    wing = ab.wingrock_system()
    plant = wing.plant(theta=ab.paper.THETA, b=ab.paper.B)
    ctrl = ab.theorem2_controller(wing, lam=0.6, delta=0.6, k=1, Gamma=1e-3)
    with pytest.raises(InputTypeError, match="sensor block"):
        ab.closed_loop(plant, ctrl, sensor=[blocks.sensor_noise(0.1, ["y"])])
    with pytest.raises(InputTypeError, match="actuator block"):
        ab.closed_loop(plant, ctrl, actuator=[blocks.sensor_noise(0.1, ["x1"])])
    with pytest.raises(ValueError, match="distinct names"):
        ab.closed_loop(plant, ctrl, actuator=[blocks.saturation(5.0), blocks.saturation(9.0)])
    with pytest.raises(ValueError, match="tracking controller"):
        ab.closed_loop(plant, ctrl, reference=ab.tracking.reference_model(2))


def test_loop_with_blocks_pickles():
    loop, _ = _wing_loop()
    again = pickle.loads(pickle.dumps(loop))
    assert again.output_labels == loop.output_labels
    a = ab.simulate(loop, tf=0.3, x0=ab.paper.X0)
    b = ab.simulate(again, tf=0.3, x0=ab.paper.X0)
    assert np.array_equal(a.outputs, b.outputs)


def test_analysis_on_any_response():
    loop, _ = _wing_loop()
    res = ab.simulate(loop, tf=2.0, x0=ab.paper.X0)
    with pytest.warns(UserWarning, match="measured here, not claimed"):
        d = ab.analysis.dissipation(res)
    assert d["claimed"] is False and "sat" in d["why_not"]
    assert ab.analysis.residual(res, t_start=1.0) == pytest.approx(
        np.max(ab.analysis.state_norm(res)[res.time >= 1.0]))
    # a response python-control made: labels are needed, and then everything works
    sys = ct.ss([[-2.0]], [[1.0]], [[1.0]], [[0.0]], outputs=["y"], states=["x"])
    foreign = ct.initial_response(sys, T=np.linspace(0, 3, 301), X0=[1.0])
    with pytest.raises(ValueError, match="labels="):
        ab.analysis.state_norm(foreign)
    with pytest.raises(ValueError, match="adaptivebook.closed_loop"):
        ab.analysis.dissipation(foreign)
    rate = ab.analysis.decay_rate(foreign, labels=["y"], floor=1e-12)
    assert rate == pytest.approx(2.0, rel=1e-3)
    assert ab.analysis.envelope(foreign, lam=2.0, labels=["y"]) == pytest.approx(1.0, rel=1e-6)
    with pytest.raises(ValueError, match="give lam"):
        ab.analysis.envelope(foreign, labels=["y"])


def test_own_plant_without_signals_gets_a_clear_message():
    wing = ab.wingrock_system()
    own = ct.nlsys(lambda t, x, u, p: [x[1], -x[0] + u[0]], None, inputs=["u"],
                   outputs=["x1", "x2"], states=2, name="own")
    ctrl = ab.theorem2_controller(wing, lam=0.6, delta=0.6, k=1, Gamma=1e-3)
    res = ab.simulate(ab.closed_loop(own, ctrl), tf=0.5, x0=[0.1, 0.0])
    with pytest.raises(ValueError, match=r"carries no theta\(t\), b\(t\).*pass l_theta"):
        ab.analysis.lyapunov(res)
    assert ab.analysis.envelope(res) > 0  # the state's envelope needs no signals
    # with the congealed constant given, V needs no signal of the plant (Theorem 2: no l_b)
    V = ab.analysis.lyapunov(res, l_theta=[0.0, 0.0])
    assert V.shape == res.time.shape and np.all(np.isfinite(V)) and np.all(V >= 0)
    with pytest.raises(ValueError, match=r"l_b=-2.0 has no role.*no 1/b term"):
        ab.analysis.lyapunov(res, l_theta=[0.0, 0.0], l_b=-2.0)
    # the Nussbaum inequality integrates b(t) N(xi) xi': b(t) is needed, and the message says so
    with pytest.raises(ValueError, match=r"carries no b\(t\)"):
        ab.analysis.dissipation(res, l_theta=[0.0, 0.0])


def test_tracking_response_analysis_uses_the_error():
    sys = ab.scalar_system()
    tr = ab.tracking
    ctrl = tr.exact_tracking_controller(sys, lam=0.5, k=1, Gamma=1.0, rho_hat0=1.0)
    loop = ab.closed_loop(sys.plant(theta=1.0, b=1.0), ctrl,
                          reference=tr.sine_reference(1, [0.3], [1.0]))
    res = ab.simulate(loop, tf=6.0, x0=[0.2])
    e = np.abs(signal(res, "e"))
    assert np.array_equal(ab.analysis.state_norm(res), e)
    env = e * np.exp(0.5 * res.time)
    assert ab.analysis.envelope(res) == pytest.approx(float(np.max(env)))
    assert ab.analysis.dissipation(res)["relative"] < 1e-6
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert ab.analysis.residual(res) < 0.2
