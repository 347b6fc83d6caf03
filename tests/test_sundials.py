"""The compiled back end (CVODES on the fused loop graph) against the scipy back end.

Both back ends integrate the same equations; at tight tolerances they must
agree to the digits the tolerances promise: Section V (|x| at 1, 2, 5, 10 s,
xi(10), the peak of |u|), the Nussbaum flip case (its true peak, which lasts
microseconds), a tracking run, a loop with saturation and sensor noise, random
n = 1..3 designs, the dissipation quadratures. A loop with a Python signal
falls back to scipy and says why; pickled loops simulate identically in worker
processes.
"""

import pickle
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest
import sympy as sp

import adaptivebook as ab
from adaptivebook import blocks
from adaptivebook.evaluation.analysis import dissipation, signal, state_norm
from adaptivebook.integration import sundials

TIGHT = dict(rtol=1e-11, atol=1e-20)


def both(loop, tf, x0, **kw):
    out = {}
    for backend in ("scipy", "sundials"):
        out[backend] = ab.simulate(loop, tf=tf, x0=x0, backend=backend, **kw)
        assert out[backend].backend == backend, out[backend].backend_reason
    return out["scipy"], out["sundials"]


def at(res, t, values):
    """The value at the sample ``t`` (scipy drops a grid point within 1e-9 of a step: then
    the step next to it, linearly interpolated)."""
    j = np.flatnonzero(np.abs(res.time - t) < 1e-12)
    if j.size:
        return values[j[0]]
    k = int(np.searchsorted(res.time, t))
    assert 0 < k < res.time.size and res.time[k] - res.time[k - 1] < 1e-6, t
    return np.interp(t, res.time[k - 1:k + 1], values[k - 1:k + 1])


def rel(a, b):
    return abs(a - b) / abs(b)


# ----------------------------------------------------------------------------- Section V
@pytest.fixture(scope="module")
def section5():
    loops = ab.paper.section5_loops()
    return {k: both(loop, ab.paper.TF, ab.paper.X0, **TIGHT) for k, loop in loops.items()}


@pytest.mark.parametrize("key", ["AC", "Theorem1", "Theorem2"])
def test_section5_both_back_ends_agree(section5, key):
    sci, sun = section5[key]
    for t in (1.0, 2.0, 5.0, 10.0):
        a, b = at(sci, t, state_norm(sci)), at(sun, t, state_norm(sun))
        assert rel(b, a) <= 1e-6, (t, a, b)
    ua, ub = np.max(np.abs(signal(sci, "u"))), np.max(np.abs(signal(sun, "u")))
    assert rel(ub, ua) <= 2e-5
    # the refined peak is a value of the trajectory: never below the sampled one
    assert ub >= ua * (1 - 1e-8)
    if key == "Theorem2":
        assert rel(signal(sun, "xi")[-1], signal(sci, "xi")[-1]) <= 1e-8


@pytest.mark.parametrize("key", ["AC", "Theorem1", "Theorem2"])
def test_section5_dissipation_quadratures_agree(section5, key):
    sci, sun = section5[key]
    for name in ("int_k_s2", "int_bN1_xi_dot"):
        qa, qb = sci.quadratures[name][-1], sun.quadratures[name][-1]
        assert abs(qb - qa) <= 1e-8 * max(1.0, abs(qa)), name
    da, db = dissipation(sci), dissipation(sun)
    assert db.relative_margin <= 1e-6
    assert abs(db.V[-1] - da.V[-1]) <= 1e-8 * da.V[0]


def test_section5_default_tolerances_agree_where_the_states_are_large():
    loop = ab.paper.section5_loops(which=("Theorem2",))["Theorem2"]
    sci, sun = both(loop, ab.paper.TF, ab.paper.X0)
    for t in (1.0, 2.0, 5.0):
        assert rel(at(sun, t, state_norm(sun)), at(sci, t, state_norm(sci))) <= 1e-5
    assert sun.segments[0]["method"] == "CVODES-BDF" and len(sun.segments) == 10
    assert sun.nfev > 0 and sun.time[0] == 0.0 and sun.time[-1] == ab.paper.TF
    assert np.all(np.diff(sun.time) >= 0)


@pytest.mark.parametrize("n_points", [2, 3, 11])
def test_segments_without_grid_points_inside(n_points):
    """Segments shorter than the grid spacing: sampled at their ends only."""
    loop = ab.paper.section5_loops(which=("Theorem2",))["Theorem2"]
    sci, sun = both(loop, ab.paper.TF, ab.paper.X0, n_points=n_points, **TIGHT)
    assert rel(state_norm(sun)[-1], state_norm(sci)[-1]) <= 1e-6
    grid = np.linspace(0.0, ab.paper.TF, n_points)
    assert np.all(np.isin(grid, sun.time))



def test_a_segment_whose_ends_are_on_the_grid_is_one_cvodes_call(monkeypatch):
    """Section III-A has no jump: its one segment [0, 6] is the grid, one piece of 2000
    equal intervals (not three: [0, dt], the grid, [tf - dt, tf]). In Section V the jumps
    fall between grid points: a segment keeps a piece to the grid at such an end, and
    t = 0 and tf, on the grid, join the grid's piece."""
    seen = []
    pieces = sundials._pieces

    def spy(ta, tb, inner, dt):
        out = pieces(ta, tb, inner, dt)
        seen.append([M for *_, M, _ in out])
        return out

    monkeypatch.setattr(sundials, "_pieces", spy)
    loop = ab.closed_loop(ab.scalar_system().plant(theta=1.0, b=1.0),
                          ab.example_a_controller(lam=1.0))
    res = ab.simulate(loop, tf=6.0, x0=[2.0], backend="sundials")
    assert seen == [[2000]]
    ref = ab.simulate(loop, tf=6.0, x0=[2.0], backend="scipy", rtol=1e-13, atol=1e-20)
    assert rel(res.states[0, -1], ref.states[0, -1]) <= 1e-7
    assert np.all(np.isin(np.linspace(0.0, 6.0, 2001), res.time))
    seen.clear()
    ab.simulate(ab.paper.section5_loops(which=("AC",))["AC"], tf=3.0, x0=ab.paper.X0,
                backend="sundials")
    assert [[M == 1 for M in m] for m in seen] == [[False, True], [True, False, True],
                                                   [True, False]]

# ----------------------------------------------------------------------------- true peaks
def test_flip_case_true_peak_is_found():
    loop = ab.paper.section5_loops(b=ab.wingrock_b(offset=2.0), which=("Theorem2",))["Theorem2"]
    sci, sun = both(loop, 2.0, ab.paper.X0)
    u = np.abs(signal(sun, "u"))
    peak = u.max()
    assert peak > 5e6
    assert rel(peak, np.max(np.abs(signal(sci, "u")))) <= 1e-4
    # the uniform grid alone misses it by orders of magnitude: the refinement found it
    grid = np.linspace(0.0, 2.0, 2001)
    on_grid = np.isin(sun.time, grid)
    assert u[on_grid].max() < peak / 10
    # a real value of the loop's output at that state
    j = int(np.argmax(u))
    out = loop.output(sun.time[j], sun.states[:, j], np.zeros(0))
    assert out[loop.output_labels.index("u")] == pytest.approx(signal(sun, "u")[j], rel=1e-12)
    # and the state's peak too
    assert rel(np.max(np.abs(signal(sun, "x2"))), np.max(np.abs(signal(sci, "x2")))) <= 1e-4
    assert rel(signal(sun, "xi")[-1], signal(sci, "xi")[-1]) <= 1e-6


def test_flip_case_peak_is_refined_past_the_scipy_samples():
    """With a tight peak tolerance the refined peak is the trajectory's maximum to ~1e-6."""
    loop = ab.paper.section5_loops(b=ab.wingrock_b(offset=2.0), which=("Theorem2",))["Theorem2"]
    coarse = ab.simulate(loop, tf=0.2, x0=ab.paper.X0, backend="sundials", n_points=21,
                         **TIGHT)
    fine = ab.simulate(loop, tf=0.2, x0=ab.paper.X0, backend="sundials", n_points=20001,
                       **TIGHT)
    a, b = (np.max(np.abs(signal(r, "u"))) for r in (coarse, fine))
    assert rel(a, b) <= 1e-5  # 21 samples or 20,001: the same true peak


# ----------------------------------------------------------------------------- other loops
def test_tracking_run_agrees():
    wing = ab.wingrock_system()
    tr = ab.tracking
    ctrl = tr.exact_tracking_controller(wing, lam=0.5, k=1, Gamma=0.01, rho_hat0=-0.3,
                                        mu_max=50.0)
    plant = wing.plant(theta=ab.paper.THETA, b=ab.paper.B)
    loop = ab.closed_loop(plant, ctrl, reference=tr.reference_model(2),
                          command=tr.SquareWave(0.2, 4.0))
    sci, sun = both(loop, 10.0, [0.1, 0.0], **TIGHT)
    grid = np.linspace(0.0, 10.0, 2001)[::100]
    for name in ("x1", "e", "u"):
        a = np.array([at(sci, t, signal(sci, name)) for t in grid])
        b = np.array([at(sun, t, signal(sun, name)) for t in grid])
        assert np.max(np.abs(a - b)) <= 1e-6 * max(1.0, np.max(np.abs(a))), name
    for name in sci.quadratures:
        qa, qb = sci.quadratures[name][-1], sun.quadratures[name][-1]
        assert abs(qb - qa) <= 1e-7 * max(1.0, abs(qa)), name
    assert sun.breakpoints == sci.breakpoints


@pytest.mark.parametrize("switching", [False, True])
def test_mrac_run_agrees(switching):
    """MRAC on CVODES (its graph's signal slots: theta, b and the command r)."""
    from test_mrac import _loop

    loop = _loop(ab.paper.THETA, ab.paper.B) if switching else _loop()
    # (not TIGHT: at rtol 1e-11 LSODA repeats a step time near t = 19.9 s on this loop)
    sci, sun = both(loop, 20.0, [0.0, 0.0], rtol=1e-10, atol=1e-12)
    grid = np.linspace(0.0, 20.0, 2001)[::100]
    for name in ("x1", "x2", "u"):
        a = np.array([at(sci, t, signal(sci, name)) for t in grid])
        b = np.array([at(sun, t, signal(sun, name)) for t in grid])
        assert np.max(np.abs(a - b)) <= 1e-6 * max(1.0, np.max(np.abs(a))), name
    qa, qb = sci.quadratures["int_eQe"][-1], sun.quadratures["int_eQe"][-1]
    assert abs(qb - qa) <= 1e-8 * abs(qa)
    da, db = ab.mrac.mrac_dissipation(sci), ab.mrac.mrac_dissipation(sun)
    assert db["relative"] <= 1e-6
    if switching:  # the leftover L of the switching parameters, integrated alike
        assert abs(db["int_L"][-1] - da["int_L"][-1]) <= 1e-7 * abs(da["int_L"][-1])
    else:  # L = 0 exactly at every sample; CVODES' Newton solves leave round-off in int L
        assert da["L_max"] == 0.0 and db["L_max"] == 0.0
        assert np.max(np.abs(db["int_L"])) <= 1e-15 * db["dissipated"]


# ----------------------------------------------------------------------------- the default
def test_the_default_back_end_is_compiled_with_its_own_tolerances(section5):
    """``backend="auto"``: native (else CVODES) at its own defaults; given ones used as given."""
    from adaptivebook.integration import native

    first = "native" if native.available() is None else "sundials"
    loop = ab.paper.section5_loops(which=("Theorem2",))["Theorem2"]
    ref = section5["Theorem2"][0]  # scipy at rtol 1e-11, atol 1e-20
    auto = ab.simulate(loop, tf=ab.paper.TF, x0=ab.paper.X0)
    sci = ab.simulate(loop, tf=ab.paper.TF, x0=ab.paper.X0, backend="scipy")
    own = ab.laws.base.law_of(loop.controller).default_tolerances(first)  # native: 3e-10
    assert (auto.backend, auto.rtol, auto.atol) == (
        first, *(own or sundials.DEFAULT_TOLERANCES[first]))
    assert (sci.rtol, sci.atol) == sundials.DEFAULT_TOLERANCES["scipy"]
    # the default is chosen because it is at least as accurate: x(10) and xi(10)
    for name in ("x1", "x2", "xi"):
        want = signal(ref, name)[-1]
        assert rel(signal(auto, name)[-1], want) <= rel(signal(sci, name)[-1], want), name
    given = ab.simulate(loop, tf=1.0, x0=ab.paper.X0, rtol=1e-8, atol=1e-16)
    assert (given.backend, given.rtol, given.atol) == (first, 1e-8, 1e-16)
    dense = ab.simulate(loop, tf=1.0, x0=ab.paper.X0, dense_per_step=5)
    assert dense.backend == "scipy" and "dense_per_step=5" in dense.backend_reason
    assert (dense.rtol, dense.atol) == sundials.DEFAULT_TOLERANCES["scipy"]
    # the choice depends on the inputs alone: the same call, the same back end and numbers
    again = ab.simulate(loop, tf=ab.paper.TF, x0=ab.paper.X0)
    np.testing.assert_array_equal(again.states, auto.states)


def _wing_loop(limit=20.0, amplitude=1e-3):
    wing = ab.wingrock_system()
    noise = blocks.SineNoise(amplitude, dim=2, seed=7)
    plant = wing.plant(theta=ab.paper.THETA, b=ab.paper.B, name="plant")
    ctrl = ab.theorem2_controller(wing, lam=0.6, delta=0.6, k=[1, 1], Gamma=1e-3)
    loop = ab.closed_loop(plant, ctrl, actuator=[blocks.saturation(limit)],
                          sensor=[blocks.sensor_noise(noise, ["x1", "x2"])])
    return loop, noise


def test_saturation_and_noise_agree():
    loop, noise = _wing_loop()
    sci, sun = both(loop, 3.0, ab.paper.X0, **TIGHT)
    assert sun.path == "fused"
    grid = np.linspace(0.0, 3.0, 2001)[::50]  # samples of both back ends
    for name in ("x1", "x2", "xi", "sat_u", "sensor_x1"):
        a = np.array([at(sci, t, signal(sci, name)) for t in grid])
        b = np.array([at(sun, t, signal(sun, name)) for t in grid])
        assert np.max(np.abs(a - b)) <= 1e-6 * max(1.0, np.max(np.abs(a))), name
    u, applied = signal(sun, "u"), signal(sun, "sat_u")
    assert np.max(np.abs(u)) > 20.0 and np.array_equal(applied, np.clip(u, -20.0, 20.0))
    meas = signal(sun, "sensor_x1") - signal(sun, "x1")
    assert np.allclose(meas, noise.values(sun.time)[0], rtol=0, atol=1e-15)


X1, X2, X3 = sp.symbols("x1 x2 x3")
RANDOM_PHI = {1: [[X1**2]], 2: [[sp.sin(X1)], [X1 * X2]], 3: [[X1], [0], [X3**2]]}


@pytest.mark.parametrize("n", [1, 2, 3])
@pytest.mark.parametrize("seed", [0, 1])
def test_random_designs_agree(n, seed):
    rng = np.random.default_rng(100 + 10 * n + seed)
    xs = [X1, X2, X3][:n]
    phi = RANDOM_PHI[n]
    system = ab.StrictFeedback(xs, phi)
    theta = ab.Switching(rng.uniform(-1.5, 1.5, size=len(phi[0])),
                         relative=rng.uniform(0.05, 0.4), omega=rng.uniform(1.0, 6.0))
    sign = 1.0 if seed else -1.0
    b = ab.wingrock_b(offset=sign * 1.5, amplitude=0.3, omega=theta.omega)
    lam = float(rng.uniform(0.2, 1.0))
    ctrl = ab.theorem2_controller(system, lam=lam, delta=theta.radius() * 1.05, k=1.0,
                                  Gamma=0.5)
    loop = ab.closed_loop(system.plant(theta=theta, b=b, name="plant"), ctrl)
    x0 = rng.uniform(-1.0, 1.0, size=n)
    sci, sun = both(loop, 4.0, x0, **TIGHT)
    for t in (1.0, 2.0, 4.0):
        a, b = at(sci, t, state_norm(sci)), at(sun, t, state_norm(sun))
        if a > 1e-10:  # relative where the states are well above what atol resolves
            assert rel(b, a) <= 1e-6, t
        else:
            assert b <= 1e-9, t
    assert rel(signal(sun, "xi")[-1], signal(sci, "xi")[-1]) <= 1e-7
    # the refined peak is at least the sampled one (scipy can miss a spike between its
    # samples: test_a_spike_between_samples_is_real), and a value of the trajectory
    u = np.abs(signal(sun, "u"))
    assert u.max() >= np.max(np.abs(signal(sci, "u"))) * (1 - 1e-4)
    j = int(np.argmax(u))
    out = loop.output(sun.time[j], sun.states[:, j], np.zeros(0))
    assert abs(out[loop.output_labels.index("u")]) == pytest.approx(u[j], rel=1e-12)
    assert dissipation(sun).relative_margin <= 1e-6


def test_a_spike_between_samples_is_real():
    """n = 3, b > 0: u peaks at 5.1e11 for ~1e-8 s; an independent dense scipy run agrees."""
    import importlib

    from scipy.integrate import solve_ivp

    rng = np.random.default_rng(131)
    system = ab.StrictFeedback([X1, X2, X3], RANDOM_PHI[3])
    theta = ab.Switching(rng.uniform(-1.5, 1.5, size=1), relative=rng.uniform(0.05, 0.4),
                         omega=rng.uniform(1.0, 6.0))
    b = ab.wingrock_b(offset=1.5, amplitude=0.3, omega=theta.omega)
    ctrl = ab.theorem2_controller(system, lam=float(rng.uniform(0.2, 1.0)),
                                  delta=theta.radius() * 1.05, k=1.0, Gamma=0.5)
    loop = ab.closed_loop(system.plant(theta=theta, b=b, name="plant"), ctrl)
    x0 = rng.uniform(-1.0, 1.0, size=3)
    sun = ab.simulate(loop, tf=0.02, x0=x0, backend="sundials", **TIGHT)
    u = np.abs(signal(sun, "u"))
    j = int(np.argmax(u))
    tp, peak = sun.time[j], u[j]
    assert peak > 1e11
    # independent: LSODA from x0 on the same equations, its dense output around tp
    fused = importlib.import_module("adaptivebook.sim.fused").FusedLoop(loop, None)
    fused.start_segment(0.0, sun.segments[0]["t1"])
    assert tp < sun.segments[0]["t1"]
    X0 = np.concatenate([sun.states[:, 0], [0.0, 0.0]])
    sol = solve_ivp(fused.rhs, (0.0, tp + 1e-6), X0, method="LSODA", jac=fused.jac,
                    rtol=1e-12, atol=1e-22, dense_output=True)
    tt = np.unique(np.concatenate([sol.t, np.linspace(tp - 3e-7, tp + 3e-7, 60001)]))
    Y = fused.outputs_many(tt, sol.sol(tt)[:fused.nx])
    independent = np.max(np.abs(Y[loop.output_labels.index("u")]))
    assert rel(peak, independent) <= 1e-3


# ----------------------------------------------------------------------------- fallbacks
def test_user_callable_signal_falls_back_to_scipy_and_says_why():
    wing = ab.wingrock_system()
    import math  # math.cos on a symbolic t cannot be traced (np.cos can: tests/test_own_parts)

    b = ab.Custom(lambda t: -2.0 + 0.1 * math.cos(t), nominal=-2.0)
    loop = ab.closed_loop(wing.plant(theta=ab.paper.THETA, b=b),
                          ab.theorem2_controller(wing, lam=0.6, delta=0.6, k=1, Gamma=1e-3))
    res = ab.simulate(loop, tf=1.0, x0=ab.paper.X0, backend="sundials")
    assert res.backend == "scipy" and res.path == "fused"
    assert "b(t) cannot be traced" in res.backend_reason and "np.sin" in res.backend_reason
    auto = ab.simulate(loop, tf=1.0, x0=ab.paper.X0, backend="auto")
    assert auto.backend == "scipy"
    np.testing.assert_array_equal(auto.states, res.states)


def test_user_plant_falls_back_to_scipy():
    import control as ct

    def upd(t, x, u, params):
        return [x[1], -26.6667 * x[0] + 0.67485 * x[1] - 2.0 * u[0]]

    plant = ct.nlsys(upd, None, inputs=["u"], states=["x1", "x2"], outputs=["x1", "x2"],
                     name="plant")
    ctrl = ab.theorem2_controller(ab.wingrock_system(), lam=0.6, delta=0.6, k=1, Gamma=1e-3)
    res = ab.simulate(ab.closed_loop(plant, ctrl), tf=0.5, x0=ab.paper.X0,
                      backend="sundials")
    assert res.backend == "scipy" and "not one fused graph" in res.backend_reason


def test_auto_keeps_an_explicit_scipy_method():
    loop = ab.paper.section5_loops(which=("Theorem2",))["Theorem2"]
    assert ab.simulate(loop, tf=0.5, x0=ab.paper.X0, backend="auto").backend != "scipy"
    res = ab.simulate(loop, tf=0.5, x0=ab.paper.X0, backend="auto", method="Radau")
    assert res.backend == "scipy" and "Radau" in res.backend_reason


def test_max_step_falls_back_to_scipy():
    loop = ab.paper.section5_loops(which=("Theorem2",))["Theorem2"]
    res = ab.simulate(loop, tf=0.5, x0=ab.paper.X0, backend="sundials", max_step=0.01)
    assert res.backend == "scipy" and "max_step" in res.backend_reason


def test_bad_backend_is_refused():
    loop = ab.paper.section5_loops(which=("Theorem2",))["Theorem2"]
    with pytest.raises(ValueError, match="backend='cvode'"):
        ab.simulate(loop, tf=0.5, x0=ab.paper.X0, backend="cvode")


@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")
def test_a_failing_run_fails_in_scipy_with_the_time():
    """CVODES gives up on a finite escape; scipy then names the time, as it always did."""
    from test_simulate_mechanics import _blowup_loop

    with pytest.raises(ab.SimulationError, match=r"at t=0\.00500") as err:
        ab.simulate(_blowup_loop(), tf=1.0, x0=[10.0], backend="sundials")
    assert err.value.t == pytest.approx(1.0 / (2.0 * 10.0**2), rel=1e-4)


def test_integrators_are_built_once_and_reused():
    loop = ab.paper.section5_loops(which=("Theorem2",))["Theorem2"]
    ab.simulate(loop, tf=2.0, x0=ab.paper.X0, backend="sundials")
    system = ab.systems.plant_signals(ab.loop_parts(loop)[0])["system"]
    designs = [v[1] for k, v in system._cache.items() if k[0] == "sundials"]
    assert len(designs) == 1
    n = len(designs[0].segments)
    r1 = ab.simulate(loop, tf=2.0, x0=[0.5, -1.0], backend="sundials",
                     params={"ctrl_Gamma": 0.01})
    assert len(designs[0].segments) == n  # new x0 and params: the same integrators
    r2 = ab.simulate(loop, tf=2.0, x0=[0.5, -1.0], backend="sundials",
                     params={"ctrl_Gamma": 0.01})
    np.testing.assert_array_equal(r1.states, r2.states)
    r0 = ab.simulate(loop, tf=2.0, x0=[0.5, -1.0], backend="sundials")
    assert not np.array_equal(r0.states, r1.states)  # the params did reach the integrator


def test_loops_sharing_one_design_get_their_own_signals_and_params():
    """The integrators are shared by every loop of one structure; the numbers are not."""
    wing = ab.wingrock_system()
    runs = [(ab.paper.THETA, ab.wingrock_b(), 1e-3, [-1.0, 2.5]),
            (ab.Switching(ab.paper.THETA_NOMINAL, relative=0.01, omega=4.0, phase=0.3),
             ab.wingrock_b(offset=-1.7, amplitude=0.4, omega=4.0, nu=2.0), 5e-3, [0.5, -1.0])]
    for theta, b, gamma, x0 in runs:
        ctrl = ab.theorem2_controller(wing, lam=0.6, delta=0.6, k=1, Gamma=gamma)
        loop = ab.closed_loop(wing.plant(theta=theta, b=b), ctrl)
        sci, sun = both(loop, 3.0, x0, **TIGHT)
        for t in (0.75, 1.5, 3.0):  # samples of the grid
            assert rel(at(sun, t, state_norm(sun)), at(sci, t, state_norm(sci))) <= 1e-6, t
    system = ab.systems.plant_signals(ab.loop_parts(loop)[0])["system"]
    assert len([k for k in system._cache if k[0] == "sundials"]) == 1  # one shared design


# ----------------------------------------------------------------------------- processes
def _run_pickled(blob):
    loop = pickle.loads(blob)
    res = ab.simulate(loop, tf=3.0, x0=ab.paper.X0, backend="sundials")
    return res.backend, np.asarray(res.time), np.asarray(res.states)


def test_pickled_loops_simulate_identically_in_a_process_pool():
    loop = ab.paper.section5_loops(which=("Theorem2",))["Theorem2"]
    here = ab.simulate(loop, tf=3.0, x0=ab.paper.X0, backend="sundials")
    blob = pickle.dumps(loop)
    with ProcessPoolExecutor(max_workers=2) as pool:
        results = list(pool.map(_run_pickled, [blob, blob]))
    for backend, t, x in results:
        assert backend == "sundials"
        np.testing.assert_array_equal(t, np.asarray(here.time))
        np.testing.assert_array_equal(x, np.asarray(here.states))


def test_every_library_signal_has_an_expression():
    import casadi as ca

    t = ca.SX.sym("t")
    sigs = [ab.Constant([1.0, 2.0]), ab.Switching([1.0, -2.0], relative=0.3, omega=2.0),
            ab.wingrock_b(), blocks.SineNoise(1e-2, dim=2, seed=1),
            ab.tracking.SquareWave(0.5, 3.0)]
    for sig in sigs:
        for ta, tb in ((0.1, 0.2), (1.2, 1.4), (3.5, 4.1)):  # no jump inside
            z = sig.segment_numbers(ta, tb)
            f = ca.Function("f", [t], [ca.vertcat(*sig.segment_sx(t, ca.DM(z)))])
            for tt in np.linspace(ta, tb, 5)[1:-1]:
                np.testing.assert_allclose(np.asarray(f(tt)).ravel(), sig(tt), rtol=0,
                                           atol=1e-15)
    assert sundials.unsupported is not None
    # a Custom function is traced where it can be (tests/test_own_parts.py); else it has none
    assert ab.Custom(lambda t: 1.0, nominal=1.0, trace=False).segment_numbers(0.0, 1.0) is None
    assert ab.Custom(lambda t: 1.0 if t < 1 else 2.0, nominal=1.0).segment_numbers(0, 1) is None


def test_a_runs_segment_numbers_in_one_call_are_each_segments_own():
    # segment_numbers_many is the fast path of the compiled back ends: it must give, row by
    # row and to the last bit, what segment_numbers gives segment by segment (cut sets of
    # the signals' own jumps, random ones, one segment, and a cut on a jump instant)
    from adaptivebook.model.signals import Switching

    rng = np.random.default_rng(7)
    sigs = [ab.Constant([1.0, 2.0]), ab.wingrock_b(), ab.paper.THETA, ab.paper.B,
            Switching([1.0, -2.0], relative=0.3, omega=2.0, phase=0.4)]
    for sig in sigs:
        jumps = list(getattr(sig, "breakpoints", lambda a, b: [])(0.0, 12.0))
        for cuts in ([0.0] + jumps + [12.0], [0.0, 12.0],
                     np.sort(np.concatenate([[0.0, 12.0], rng.uniform(0, 12, 9)])),
                     [0.0, np.pi / 3, 2 * np.pi / 3, 5.0]):
            cuts = np.asarray(cuts, float)
            many = sig.segment_numbers_many(cuts)
            each = np.array([sig.segment_numbers(a, b) for a, b in zip(cuts[:-1], cuts[1:])])
            assert many.shape == each.shape
            np.testing.assert_array_equal(many, each)


def test_a_subclass_that_changes_its_levels_is_asked_segment_by_segment():
    # a Switching of your own with its own __call__: the inherited segment_numbers_many would
    # not see it, so the compiled back end asks segment_numbers (which does) on each segment
    from adaptivebook.integration.compiled import _segment_rows
    from adaptivebook.model.signals import Switching

    class Doubled(Switching):
        def __call__(self, t):
            return 2.0 * super().__call__(t)

    sig = Doubled([1.0, -2.0], relative=0.3, omega=2.0)
    cuts = np.array([0.0] + sig.breakpoints(0.0, 6.0) + [6.0])
    rows = _segment_rows(sig, cuts, 2)
    np.testing.assert_array_equal(rows, [2.0 * Switching.__call__(sig, 0.5 * (a + b))
                                         for a, b in zip(cuts[:-1], cuts[1:])])


def test_the_compiled_dae_gives_the_same_run(monkeypatch, tmp_path):
    """$ADAPTIVEBOOK_COMPILE=1: the DAE and its Jacobian as C; the numbers do not change."""
    from adaptivebook.core import engine

    if engine.compiler() is None:
        pytest.skip("no C compiler")
    monkeypatch.setenv("ADAPTIVEBOOK_CACHE", str(tmp_path))
    loop = ab.paper.section5_loops(which=("Theorem2",))["Theorem2"]
    runs = {}
    for flag in ("0", "1"):
        monkeypatch.setenv("ADAPTIVEBOOK_COMPILE", flag)
        runs[flag] = ab.simulate(loop, tf=2.0, x0=ab.paper.X0, backend="sundials")
    off, on = runs["0"], runs["1"]
    assert not off.segments[0]["compiled"] and on.segments[0]["compiled"]
    assert list(tmp_path.glob("adaptivebook_dae_*.so"))  # cached on disk
    np.testing.assert_array_equal(on.time, off.time)
    np.testing.assert_array_equal(on.states, off.states)
    assert on.nfev == off.nfev
