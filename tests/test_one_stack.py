"""One simulator, one set of options, one error hierarchy, one result type: for every loop kind.

Each check here runs against every kind of loop the library builds (regulation,
regulation with blocks, tracking, MRAC), parametrized, so that a new kind cannot
skip it: add it to ``KINDS``.
"""

from __future__ import annotations

import copy
import pickle

import numpy as np
import pytest

import adaptivebook as ab
from adaptivebook import mrac, tracking
from adaptivebook.core.params import ParamsCache, value_key
from adaptivebook.core.results import Dissipation
from adaptivebook.core.validation import InputError

WING = ab.wingrock_system()
TH = ab.paper.THETA_NOMINAL


def _regulation():
    return ab.paper.section5_loops()["Theorem2"], ab.paper.X0


def _blocks():
    ctrl = ab.theorem2_controller(WING, lam=0.6, delta=0.6, k=1, Gamma=1e-3)
    loop = ab.closed_loop(WING.plant(theta=ab.paper.THETA, b=ab.paper.B), ctrl,
                          actuator=[ab.blocks.saturation(200.0)])
    return loop, ab.paper.X0


def _tracking():
    ctrl = tracking.exact_tracking_controller(WING, lam=0.5, k=1, Gamma=1e-3, rho_hat0=-0.3)
    loop = ab.closed_loop(WING.plant(theta=TH, b=-2.0), ctrl,
                          reference=tracking.sine_reference(2, [0.2], [1.0]))
    return loop, [0.1, 0.0]


def _mrac():
    loop = mrac.mrac_loop(WING.plant(theta=TH, b=-2.0),
                          mrac.mrac_controller(WING, direction=-1, gamma_w=5.0),
                          mrac.mrac_reference_model(2), tracking.SquareWave(0.2, 10.0))
    return loop, [0.0, 0.0]


KINDS = {"regulation": _regulation, "blocks": _blocks, "tracking": _tracking, "mrac": _mrac}


@pytest.fixture(params=list(KINDS), ids=list(KINDS))
def kind(request):
    loop, x0 = KINDS[request.param]()
    return request.param, loop, x0


def _core(loop):
    ctrl = ab.loop_parts(loop)[1]
    info = ctrl._adaptivebook
    return info.get("core", info.get("law")), ctrl


# ----------------------------------------------------------------------------- params, options
def test_a_misspelled_param_is_refused_for_every_kind(kind):
    name, loop, x0 = kind
    with pytest.raises(InputError, match=r"unknown parameter 'ctrl_Gama'|unknown parameter "
                                         r"'mrac_Gama'"):
        ab.simulate(loop, 0.5, x0, params={"ctrl_Gama": 0.5, "mrac_Gama": 0.5})


@pytest.mark.parametrize("option, value, text", [
    ("rtol", 1.0, "rtol=1 must be <= 0.01"), ("atol", -1.0, "atol"),
    ("n_points", 1, "n_points"), ("method", "Euler", "method"), ("fast", "yes", "fast")])
def test_bad_solver_options_are_refused_for_every_kind(kind, option, value, text):
    name, loop, x0 = kind
    with pytest.raises((InputError, TypeError), match=text):
        ab.simulate(loop, 0.5, x0, **{option: value})


def test_params_in_effect_are_on_the_response(kind):
    name, loop, x0 = kind
    res = ab.simulate(loop, 0.2, x0, n_points=11)
    core, ctrl = _core(loop)
    for key, value in ctrl.params.items():
        assert key in res.params, (name, key)
        assert value_key(res.params[key]) == value_key(value), (name, key)


# ----------------------------------------------------------------------------- params cache
@pytest.mark.parametrize("which", ["regulation", "tracking", "mrac"])
def test_the_params_cache_returns_fresh_values_for_fresh_floats(which):
    loop, _ = KINDS[which]()
    core, ctrl = _core(loop)
    params = dict(ctrl.params)
    key = next(k for k in params if k.endswith("Gamma") or k.endswith("gamma_w"))
    stale = 0
    for i in range(200):
        params[key] = float(f"{1e-3 * (i + 2):.6g}")  # a new float object every time
        got = core.pvector(params) if hasattr(core, "pvector") else core.constants(params)
        fresh = copy.deepcopy(core)  # an empty cache: computes from scratch
        want = (fresh.pvector(params) if hasattr(fresh, "pvector")
                else fresh.constants(params))
        if isinstance(got, dict):
            stale += any(not np.array_equal(np.asarray(got[k]), np.asarray(want[k]))
                         for k in want)
        else:
            stale += not np.array_equal(got, want)
    assert stale == 0, f"{stale} of 200 calls returned a stale constant vector"


def test_the_cache_sees_an_array_mutated_in_place():
    cache, calls = ParamsCache(), []
    G = np.eye(2)

    def build():
        calls.append(G.copy())
        return float(G[0, 0])

    assert cache.get([G], build) == 1.0
    G[0, 0] = 5.0
    assert cache.get([G], build) == 5.0 and len(calls) == 2
    assert cache.get([G.copy()], build) == 5.0 and len(calls) == 2  # equal value: a hit
    assert value_key(1) != value_key(True) and value_key(1.0) != value_key(1)
    assert value_key([object()]) is None  # no value to compare: never cached


# ----------------------------------------------------------------------------- pickling
def test_every_kind_pickles_and_simulates_identically(kind):
    name, loop, x0 = kind
    again = pickle.loads(pickle.dumps(loop))
    twin = copy.deepcopy(loop)
    a = ab.simulate(loop, 0.5, x0, n_points=51)
    for other in (again, twin):
        b = ab.simulate(other, 0.5, x0, n_points=51)
        assert np.array_equal(a.time, b.time) and np.array_equal(a.outputs, b.outputs), name
    assert ab.loop_parts(again)[1].name == ab.loop_parts(loop)[1].name


@pytest.mark.parametrize("ref", [tracking.sine_reference(2, [0.3], [1.0], name="r1"),
                                 tracking.reference_model(2, 3.0, name="r2")],
                         ids=["sine", "model"])
def test_references_pickle(ref):
    again = pickle.loads(pickle.dumps(ref))
    assert type(again) is type(ref) and again.output_labels == ref.output_labels
    assert again._adaptivebook["kind"] == ref._adaptivebook["kind"]


# ----------------------------------------------------------------------------- one simulator
def test_simulate_passes_every_option_to_a_tracking_loop(capsys):
    loop, x0 = _tracking()
    base = ab.simulate(loop, 1.0, x0, n_points=11)
    dense = ab.simulate(loop, 1.0, x0, n_points=11, dense_per_step=8)
    assert dense.time.size > base.time.size  # dense_per_step is used, not dropped
    assert base.quadratures is not None
    assert ab.simulate(loop, 1.0, x0, n_points=11, quadratures=False).quadratures is None
    ab.simulate(loop, 1.0, x0, n_points=11, progress=True)
    assert "segment" in capsys.readouterr().err
    alias = tracking.simulate_tracking(loop, 1.0, x0, n_points=11)
    assert alias.atol == base.atol and np.array_equal(alias.outputs, base.outputs)


def test_the_tracking_fast_path_is_chosen_by_what_the_parts_are_not_their_identity():
    ctrl = tracking.exact_tracking_controller(WING, lam=0.5, k=1, Gamma=1e-3, rho_hat0=-0.3)
    copy_of_system = ab.StrictFeedback(list(WING.states), WING.phi.tolist())
    assert copy_of_system == WING and copy_of_system is not WING
    loop = ab.closed_loop(copy_of_system.plant(theta=TH, b=-2.0), ctrl,
                          reference=tracking.sine_reference(2, [0.2], [1.0]))
    res = ab.simulate(loop, 0.5, [0.1, 0.0])
    assert res.path == "fused" and res.path_why == ""
    slow = ab.simulate(loop, 0.5, [0.1, 0.0], fast=False)
    assert slow.path == "generic" and "fast=False" in slow.path_why


def test_errors_of_every_kind_are_simulation_errors():
    assert issubclass(mrac.MRACSimulationError, ab.SimulationError)
    assert issubclass(tracking.TrackingSimulationError, ab.SimulationError)
    err = pickle.loads(pickle.dumps(mrac.MRACSimulationError("at t=1 s", t=1.0, signal="e1")))
    assert (err.t, err.signal) == (1.0, "e1")


def test_an_error_in_a_users_callable_reaches_the_caller_as_theirs():
    def theta(t):
        if t > 0.3:
            raise ValueError("my table of theta ends at 0.3 s")
        return TH

    ctrl = ab.theorem1_controller(WING, lam=0.6, delta=0.6, k=1, Gamma=1e-3, rho_hat0=-0.3)
    loop = ab.closed_loop(WING.plant(theta=ab.Custom(theta, nominal=TH), b=-2.0), ctrl,
                          check_assumptions=False)
    with pytest.raises(ValueError, match="my table of theta ends") as info:
        ab.simulate(loop, 1.0, ab.paper.X0)
    assert not isinstance(info.value, ab.SimulationError)
    assert "Nussbaum" not in str(info.value)
    assert any("inside the loop's right-hand side" in n for n in info.value.__notes__)


# ----------------------------------------------------------------------------- one analysis
def test_dissipation_returns_one_type_with_attributes(kind):
    name, loop, x0 = kind
    res = ab.simulate(loop, 1.0, x0, n_points=51)
    with pytest.warns(UserWarning) if name == "blocks" else _nothing():
        d = ab.analysis.dissipation(res)  # one entry point for every kind
    assert isinstance(d, Dissipation)
    V = ab.analysis.lyapunov(res)
    assert np.array_equal(V, d.V) and V.shape == res.time.shape
    for field in ("V", "D", "V0", "margin", "relative_margin", "dissipated",
                  "margin_vs_dissipated", "claimed"):
        assert hasattr(d, field) and d[field] is getattr(d, field), (name, field)
    assert not hasattr(d, "x") and d.dissipated > 0
    assert d.claimed == (name != "blocks")
    if d.claimed:
        assert d.margin_vs_dissipated <= 1e-6, (name, d.margin_vs_dissipated)


class _nothing:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


def test_practical_tracking_refuses_a_dissipation_identity():
    ctrl = tracking.practical_tracking_controller(WING, lam=0.5, delta=0.6, k=1, Gamma=1e-3,
                                                  rho_hat0=-0.3, mu_max=10.0)
    loop = ab.closed_loop(WING.plant(theta=ab.paper.THETA, b=ab.paper.B), ctrl,
                          reference=tracking.sine_reference(2, [0.2], [1.0]))
    res = ab.simulate(loop, 0.5, [0.1, 0.0], n_points=11)
    with pytest.raises(InputError, match="claims no dissipation identity.*practical_bound"):
        ab.analysis.dissipation(res)


def test_an_argument_without_a_role_is_refused():
    res = ab.simulate(ab.paper.section5_loops()["Theorem2"], 0.5, ab.paper.X0, n_points=11)
    with pytest.raises(InputError, match=r"l_b=-2.0 has no role.*no 1/b term"):
        ab.analysis.dissipation(res, l_b=-2.0)
    ok = ab.simulate(ab.paper.section5_loops()["Theorem1"], 0.5, ab.paper.X0, n_points=11)
    assert ab.analysis.dissipation(ok, l_b=-1.8).claimed  # Theorem 1's V has 1/ell_b


def test_lyapunov_on_a_users_plant_with_the_constants_given():
    import control as ct

    own = ct.nlsys(lambda t, x, u, p: [x[1], TH[0] * x[0] + TH[1] * x[1] - 2.0 * u[0]], None,
                   inputs=["u"], outputs=["x1", "x2"], states=2, name="own")
    ctrl = ab.theorem1_controller(WING, lam=0.6, delta=0.6, k=1, Gamma=1e-3, rho_hat0=-0.3)
    res = ab.simulate(ab.closed_loop(own, ctrl), tf=2.0, x0=[-1.0, 2.5])
    with pytest.raises(InputError, match="pass l_theta and l_b"):
        ab.analysis.lyapunov(res)
    d = ab.analysis.dissipation(res, l_theta=TH, l_b=-2.0)  # the true constants of `own`
    assert d.claimed and d.margin_vs_dissipated <= 1e-6, d.margin_vs_dissipated


def test_a_controllers_own_arrays_cannot_be_changed_in_place(kind):
    """In-place edits would bypass validation and every cache: refused (params= is the way)."""
    name, loop, x0 = kind
    core, ctrl = _core(loop)
    arrays = [k for k, v in ctrl.params.items() if isinstance(v, np.ndarray)]
    assert arrays, name
    for key in arrays:
        with pytest.raises(ValueError, match="read-only"):
            ctrl.params[key].flat[0] = 123.0


# ----------------------------------------------------------------------------- one defaults table
def test_one_defaults_table_for_every_simulator_entry():
    import inspect

    from adaptivebook.core.validation import SOLVER_DEFAULTS

    for fn in (ab.simulate, tracking.simulate_tracking, mrac.simulate_mrac):
        sig = inspect.signature(fn)
        for name, param in sig.parameters.items():
            if name in SOLVER_DEFAULTS and param.default is not inspect.Parameter.empty:
                assert param.default == SOLVER_DEFAULTS[name], (fn.__name__, name)
    sig = inspect.signature(ab.simulate)
    assert {n for n in SOLVER_DEFAULTS} <= set(sig.parameters)


@pytest.mark.parametrize("tf, x0, text", [
    (0.0, None, "tf=0.0 must be finite and > t0"), (float("nan"), None, "tf=nan"),
    ("1", None, "tf must be a real number"), (True, None, "tf must be a real number"),
    (1.0, "bad", "x0"), (1.0, [float("nan"), 0.0], "x0")])
def test_the_span_and_initial_state_are_checked_alike_for_every_kind(kind, tf, x0, text):
    name, loop, good_x0 = kind
    with pytest.raises((InputError, TypeError), match=text):
        ab.simulate(loop, tf, good_x0 if x0 is None else x0)


# ----------------------------------------------------------------------------- reliability rows
# The rows of tests/test_reliability.py that concern a loop, run against every kind with a
# plant of the kind's choosing: ``BUILD[kind](theta, b)`` -> (loop, x0).
def _plant(theta, b):
    return WING.plant(theta=theta, b=b, name="plant")


BUILD = {
    "regulation": lambda th, b: (ab.closed_loop(_plant(th, b), ab.theorem2_controller(
        WING, lam=0.6, delta=0.6, k=1, Gamma=1e-3)), ab.paper.X0),
    "blocks": lambda th, b: (ab.closed_loop(_plant(th, b), ab.theorem2_controller(
        WING, lam=0.6, delta=0.6, k=1, Gamma=1e-3), actuator=[ab.blocks.saturation(200.0)]),
        ab.paper.X0),
    "tracking": lambda th, b: (ab.closed_loop(_plant(th, b), tracking.exact_tracking_controller(
        WING, lam=0.5, k=1, Gamma=1e-3, rho_hat0=-0.3),
        reference=tracking.sine_reference(2, [0.2], [1.0])), [0.1, 0.0]),
    "mrac": lambda th, b: (ab.closed_loop(_plant(th, b), mrac.mrac_controller(
        WING, direction=-1, gamma_w=5.0), reference=mrac.mrac_reference_model(2),
        command=tracking.SquareWave(0.2, 10.0)), [0.0, 0.0]),
}


@pytest.fixture(params=list(BUILD), ids=list(BUILD))
def build(request):
    return request.param, BUILD[request.param]


def test_build_covers_every_kind():
    assert set(BUILD) == set(KINDS), "a new loop kind needs its BUILD entry too"


def test_row7_fast_switching_is_refused_at_once_for_every_kind(build, monkeypatch):
    import sys
    name, make = build
    theta = ab.Switching(TH, relative=0.02, omega=1e6)
    loop, x0 = make(theta, -2.0)
    monkeypatch.setattr(sys.modules["adaptivebook.integration.backends"], "solve_ivp",
                        lambda *a, **k: pytest.fail("integrated before refusing"))
    with pytest.raises(ab.core.validation.SegmentBudgetError,
                       match=r"solver segments over \[0, 1\] s.*refused above"):
        ab.simulate(loop, tf=1.0, x0=x0)


def test_row6_b_changing_sign_within_the_horizon_is_refused_for_every_kind(build):
    name, make = build
    b = ab.Custom(lambda t: -2.0 if t < 25.0 else 2.0, nominal=-2.0,
                  breakpoints=lambda t0, tf: [25.0])
    loop, x0 = make(TH, b)  # fine on the [0, 20] s closed_loop checks
    with pytest.raises(InputError, match=r"b\(t\) changes sign or vanishes at t = 25 s"):
        ab.simulate(loop, tf=30.0, x0=x0)


def test_row13_a_nan_theta_mid_run_is_named_for_every_kind(build):
    name, make = build
    theta = ab.Custom(lambda t: TH if t < 0.05 else TH * np.nan, nominal=TH)
    with pytest.raises((InputError, ab.SimulationError), match=r"theta\(t\) is NaN at t = "):
        loop, x0 = make(theta, -2.0)  # refused when the loop is built, or when it runs
        ab.simulate(loop, tf=0.1, x0=x0)


def test_row15_python_controls_own_simulation_runs_every_kind(build):
    import control as ct
    name, make = build
    loop, x0 = make(TH, -2.0)
    X0 = ab.simulate(loop, tf=0.01, x0=x0).states[:, 0]
    res = ct.input_output_response(loop, np.linspace(0.0, 1.0, 21), 0.0, X0)
    assert np.all(np.isfinite(res.states)), f"{name}: python-control's run is not finite"


def test_a_control_direction_of_the_wrong_sign_is_refused_for_every_kind_that_has_one(build):
    name, make = build
    if name in ("regulation", "blocks"):  # Theorem 2: the direction is unknown on purpose
        loop, x0 = make(TH, 2.0)  # accepted
        assert loop.kind == "regulation"
        return
    with pytest.raises(InputError, match=r"Assumption 2"):
        make(TH, 2.0)  # the law's direction is -1, b = +2


def test_exact_tracking_on_a_time_varying_plant_says_its_argument_does_not_hold():
    ctrl = tracking.exact_tracking_controller(WING, lam=0.5, k=1, Gamma=1e-3, rho_hat0=-0.3)
    ref = tracking.sine_reference(2, [0.2], [1.0])
    with pytest.warns(UserWarning, match=r"theta\(t\) varies by .* assumes a constant theta"):
        ab.closed_loop(_plant(ab.paper.THETA, -2.0), ctrl, reference=ref)
    with pytest.warns(UserWarning, match=r"b\(t\) varies by .* assumes a constant b"):
        ab.closed_loop(_plant(TH, ab.paper.B), ctrl, reference=ref)
    import warnings
    with warnings.catch_warnings():  # constant theta and b: nothing to say
        warnings.simplefilter("error")
        ab.closed_loop(_plant(TH, -2.0), ctrl, reference=ref)
    practical = tracking.practical_tracking_controller(
        WING, lam=0.5, k=1, Gamma=1e-3, delta=0.6, rho_hat0=-0.3, mu_max=10.0)
    with warnings.catch_warnings():  # the practical design covers a varying theta and b
        warnings.simplefilter("error")
        ab.closed_loop(_plant(ab.paper.THETA, ab.paper.B), practical, reference=ref)


def test_the_exact_tracking_stiffening_horizon_is_said_before_the_run(monkeypatch):
    import sys
    import warnings

    class Ran(Exception):
        pass

    sim = sys.modules["adaptivebook.sim.simulator"]  # the one pipeline runs every loop kind
    monkeypatch.setattr(sim, "integrate", lambda *a, **k: (_ for _ in ()).throw(Ran()))
    monkeypatch.setattr(sim._sundials, "integrate", lambda *a, **k: (_ for _ in ()).throw(Ran()))
    native = sys.modules["adaptivebook.integration.native"]
    monkeypatch.setattr(native, "integrate", lambda *a, **k: (_ for _ in ()).throw(Ran()))
    sys_ = ab.scalar_system()
    ref = tracking.sine_reference(1, [0.5], [1.0])
    plant = sys_.plant(theta=1.0, b=1.0)
    ctrl = tracking.exact_tracking_controller(sys_, lam=0.3, k=1, Gamma=1.0, rho_hat0=1.0)
    loop = ab.closed_loop(plant, ctrl, reference=ref)
    with pytest.warns(ab.core.validation.HorizonWarning,
                      match=r"passes \S+ 1/s at t = [0-9.]+ s .*freeze mu with mu_max") as rec, \
            pytest.raises(Ran):
        ab.simulate(loop, tf=25.0, x0=[0.2])
    import re

    t_s = float(re.search(r"at t = ([0-9.]+) s", str(rec[0].message)).group(1))
    assert 0 < t_s < 25.0
    for tf, params in [(0.9 * t_s, None), (25.0, {"ctrl_mu_max": 100.0})]:
        with warnings.catch_warnings(), pytest.raises(Ran):
            warnings.simplefilter("error", ab.core.validation.HorizonWarning)
            ab.simulate(loop, tf=tf, x0=[0.2], params=params)  # before t_s, or mu frozen


def test_a_params_change_after_the_loop_was_built_is_refused_not_ignored(build):
    name, make = build
    loop, x0 = make(TH, -2.0)
    ctrl = loop.controller
    key = next(k for k in ctrl.params if k.endswith(("lam", "gamma_r")))
    old = ctrl.params[key]
    ctrl.params[key] = 2 * old
    with pytest.raises(InputError, match=r"params changed after the loop .* was built"):
        ab.simulate(loop, tf=0.1, x0=x0)
    ctrl.params[key] = old  # back to what the loop holds: runs
    assert ab.simulate(loop, tf=0.1, x0=x0, n_points=11).outputs.size
    ctrl.params = {**ctrl.params, key: 2 * old}  # a new dict alike
    with pytest.raises(InputError, match=r"params changed after the loop"):
        ab.simulate(loop, tf=0.1, x0=x0)
