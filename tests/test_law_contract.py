"""The law contract: every law of the registry passes one battery (issue 25).

Parametrized over ``adaptivebook.laws.registry.LAWS``: a law added to the registry
cannot skip it. Each law builds its example loop, then: a params typo is refused, a bad
``x0`` and ``t0`` are handled alike, the loop and the run pickle, every analysis
function answers (a number, or an error that names what the law does not claim), both
back ends run and agree, and the entry's declared assumptions are the law's own.
"""

from __future__ import annotations

import pickle
import warnings

import numpy as np
import pytest

import adaptivebook as ab
from adaptivebook.core.validation import InputError
from adaptivebook.laws.base import law_of
from adaptivebook.laws.registry import LAWS, get
from adaptivebook.sim.simulator import example_loop

LABELS = sorted(LAWS)


@pytest.fixture(scope="module")
def runs():
    """One default run of every registered law's example (built once)."""
    out = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for label in LABELS:
            loop, x0, tf = example_loop(label)
            out[label] = (loop, x0, tf, ab.simulate(loop, tf=tf, x0=x0))
    return out


def test_every_shipped_law_is_registered():
    assert {"AC", "Theorem1", "Theorem2", "III-A", "III-B", "III-C", "exact", "nussbaum",
            "practical", "practical_nussbaum", "MRAC"} <= set(LAWS)


@pytest.mark.parametrize("label", LABELS)
def test_a_params_typo_is_refused_with_a_suggestion(runs, label):
    loop, x0, tf, _ = runs[label]
    law = law_of(loop.controller)
    name = law.prefix + law.pnames[0][0]
    with pytest.raises(InputError, match=rf"unknown parameter '{name}x'.*did you mean "
                                         rf"'{name}'"):
        ab.simulate(loop, tf=tf, x0=x0, params={name + "x": 1.0})


@pytest.mark.parametrize("label", LABELS)
def test_a_bad_x0_gets_one_message_on_every_loop_kind(runs, label):
    loop, x0, tf, _ = runs[label]
    bad = list(x0) + [0.0, 0.0, 0.0, 0.0]
    n = loop.plant.nstates
    with pytest.raises(InputError, match=rf"x0 has {len(bad)} entries: give the plant's {n} "
                                         rf"states .* \(or all {loop.nstates} loop states\)"):
        ab.simulate(loop, tf=tf, x0=bad)


@pytest.mark.parametrize("label", LABELS)
def test_t0_works_on_every_loop_kind(runs, label):
    loop, x0, tf, res = runs[label]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        late = ab.simulate(loop, tf=1.0 + tf, x0=x0, t0=1.0)
    assert late.time[0] == 1.0 and late.time[-1] == 1.0 + tf
    assert np.all(np.isfinite(late.states))


@pytest.mark.parametrize("label", LABELS)
def test_the_loop_and_the_run_pickle(runs, label):
    loop, x0, tf, res = runs[label]
    loop2 = pickle.loads(pickle.dumps(loop))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res2 = ab.simulate(loop2, tf=tf, x0=x0)
    np.testing.assert_array_equal(res2.states, res.states)
    res3 = pickle.loads(pickle.dumps(res))
    np.testing.assert_array_equal(res3.outputs, res.outputs)


@pytest.mark.parametrize("label", LABELS)
def test_every_analysis_function_answers(runs, label):
    """A number, or an InputError that names the law and what it does not claim."""
    loop, x0, tf, res = runs[label]
    law = law_of(loop.controller)
    answered = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for name in ("lyapunov", "dissipation", "envelope", "decay_rate", "state_norm",
                     "summary"):
            try:
                answered[name] = getattr(ab.analysis, name)(res)
            except InputError as err:
                assert law.title in str(err) or "claims no" in str(err), (name, str(err))
                answered[name] = None
    assert answered["state_norm"].shape == res.time.shape
    assert np.isfinite(answered["decay_rate"])
    assert isinstance(answered["summary"], dict) and answered["summary"]["state_norm"]
    if answered["dissipation"] is not None:
        d = answered["dissipation"]
        assert d.relative_margin <= 1e-6 or not d.claimed, (label, d.relative_margin)
    if answered["lyapunov"] is not None:
        assert np.all(answered["lyapunov"] >= 0)


@pytest.mark.parametrize("label", LABELS)
def test_both_back_ends_run_and_agree(runs, label):
    loop, x0, tf, res = runs[label]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sci = ab.simulate(loop, tf=tf, x0=x0, backend="scipy")
        sun = ab.simulate(loop, tf=tf, x0=x0, backend="sundials")
    assert sci.backend == "scipy" and sun.backend in ("sundials", "scipy")
    scale = np.max(np.abs(sci.states), axis=1) + 1e-12
    assert np.all(np.abs(sci.states[:, -1] - sun.states[:, -1]) <= 1e-5 * scale)


@pytest.mark.parametrize("label", LABELS)
def test_the_entry_declares_what_the_law_assumes(runs, label):
    loop = runs[label][0]
    law, entry = law_of(loop.controller), get(label)
    consts = law.constants(loop.controller.params)
    assert entry.known_direction == (law.assumed_direction(consts) != 0)
    assert entry.nussbaum == (getattr(law, "nussbaum", None) is not None)
    assert entry.family == law.family == loop.kind
    if entry.b_is_one:
        with pytest.raises(InputError, match="b = 1"):
            law.check_plant(ab.Constant(2.0))


@pytest.mark.parametrize("label", [lab for lab in LABELS if get(lab).study is not None])
def test_a_study_row_for_every_law_a_study_can_build(label):
    from adaptivebook.apps import studies

    example = next(k for k, v in studies.EXAMPLES.items() if label in v["controllers"])
    st = studies.Study(example, controllers=(label,), runs=1, tf=1.0)
    row, trace = studies.run_one(st, 0, label)
    assert row["status"] == "ok", row["reason"]
    assert row["dissipation_margin"] <= 1e-6 and np.all(np.isfinite(trace))


# ----------------------------------------------------------------------------- what broke
def test_a_nussbaum_subclass_keeping_the_paper_name_gets_its_own_graph():
    import sympy as sp

    from adaptivebook.model.nussbaum import XI, SinExp

    class Twice(SinExp):  # same name as the paper's, twice the gain
        expr = 2 * sp.sin(XI) * sp.exp(XI**2)

    wing = ab.wingrock_system()
    paper = ab.theorem2_controller(wing, lam=0.6, delta=0.6, k=1, Gamma=1e-3)
    mine = ab.theorem2_controller(wing, lam=0.6, delta=0.6, k=1, Gamma=1e-3, nussbaum=Twice())
    N = paper.output_labels.index("N")
    y_paper = paper.output(0.0, [0.0, 0.0, 1.0], [0.1, 0.2])[N]
    y_mine = mine.output(0.0, [0.0, 0.0, 1.0], [0.1, 0.2])[N]
    assert y_paper == pytest.approx(SinExp()(1.0)) and y_mine == pytest.approx(2 * y_paper)


def test_a_controller_of_another_system_runs_but_claims_nothing():
    import sympy as sp

    x1, x2 = sp.symbols("x1 x2")
    two = ab.StrictFeedback([x1, x2], [[x1, 0], [0, x2]])   # q = 2
    one = ab.StrictFeedback([x1, x2], [[x1], [0]])            # q = 1
    ctrl = ab.theorem1_controller(two, lam=0.5, delta=0.0, k=1, Gamma=1.0, rho_hat0=1.0)
    loop = ab.closed_loop(one.plant(theta=[1.0], b=1.0), ctrl)
    res = ab.simulate(loop, tf=1.0, x0=[0.5, 0.0])
    with pytest.warns(UserWarning, match="designed for the system"):
        d = ab.analysis.dissipation(res, l_theta=[1.0, 0.0])
    assert not d.claimed and "q = 2" in d.why_not and "q = 1" in d.why_not


def test_exact_tracking_on_a_varying_theta_claims_nothing():
    from adaptivebook.laws import tracking as tr

    sys_ = ab.scalar_system()
    ctrl = tr.exact_tracking_controller(sys_, lam=0.5, k=1, Gamma=1.0, rho_hat0=1.0)
    plant = sys_.plant(theta=ab.Switching([1.0], relative=0.3, omega=3.0), b=1.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        loop = ab.closed_loop(plant, ctrl, reference=tr.sine_reference(1, [0.3], [1.0]))
        res = ab.simulate(loop, tf=2.0, x0=[0.2])
    with pytest.warns(UserWarning, match="assumes a constant theta"):
        d = ab.analysis.dissipation(res)
    assert not d.claimed and "theta(t) varies" in d.why_not


def test_a_command_the_reference_cannot_read_is_refused():
    from adaptivebook.laws import tracking as tr
    from adaptivebook.model.references import SquareWave

    sys_ = ab.scalar_system()
    ctrl = tr.exact_tracking_controller(sys_, lam=0.5, k=1, Gamma=1.0, rho_hat0=1.0)
    with pytest.raises(InputError, match="has no input r, so nothing would read it"):
        ab.closed_loop(sys_.plant(theta=1.0, b=1.0), ctrl,
                       reference=tr.sine_reference(1, [0.3], [1.0]),
                       command=SquareWave(0.2, 4.0))


def test_analysis_asks_the_law_on_an_mrac_run(runs):
    res = runs["MRAC"][3]
    assert ab.analysis.state_norm(res).shape == res.time.shape
    assert np.isfinite(ab.analysis.decay_rate(res))
    with pytest.raises(InputError, match="MRAC claims no exponential rate"):
        ab.analysis.envelope(res)
    assert ab.analysis.envelope(res, lam=0.1) > 0
    s = ab.analysis.summary(res)
    assert s["envelope"] is None and "claims no exponential rate" in s["envelope_why"]


def test_a_run_that_breaks_its_own_identity_is_not_returned(monkeypatch):
    """The certificate (issue 27, item 1): a solver that returns while the run's integrated
    identity is broken is refused (explicit back end), or rerun on the other back end and
    said (auto). The break is injected into the quadrature the run integrates."""
    from adaptivebook.core.errors import SimulationError
    from adaptivebook.sim import fused

    loop = ab.paper.section5_loops()["Theorem1"]
    real = fused._build

    def broken(*args):  # the quadrature of sum k s^2 integrates twice it: D must grow
        loop_fn, out_fn, in_fn, reads = real(*args)
        import casadi as ca

        g = loop_fn.graph
        z = g.sx_in(0)
        y = g.call([z])[0]
        nx = loop.nstates
        y[nx] = 2.0 * y[nx]
        from adaptivebook.core import engine
        return (engine.Function._from_casadi(ca.Function("broken", [z], [y])), out_fn, in_fn,
                reads)

    monkeypatch.setattr(fused, "_build", broken)
    from adaptivebook.model.systems import plant_signals

    plant_signals(loop.plant)["system"]._cache.clear()
    with pytest.raises(SimulationError, match=r"dissipation identity fails by .* did not "
                                              r"converge on the scipy back end"):
        ab.simulate(loop, tf=2.0, x0=ab.paper.X0, backend="scipy")
    with pytest.raises(SimulationError, match="did not converge"):
        ab.simulate(loop, tf=2.0, x0=ab.paper.X0)  # CVODES, then LSODA: both broken
    monkeypatch.setattr(fused, "_build", real)
    plant_signals(loop.plant)["system"]._cache.clear()
    res = ab.simulate(loop, tf=2.0, x0=ab.paper.X0)
    assert law_of(loop.controller).certify(res) == ""


def test_the_gain_at_x0_is_said_before_and_in_the_failure():
    import sympy as sp

    from adaptivebook.core.errors import SimulationError
    from adaptivebook.core.validation import WorkWarning

    x1, x2, x3 = sp.symbols("x1 x2 x3")
    sysm = ab.StrictFeedback([x1, x2, x3], [[x1**2, 0], [0, x1 * x2], [x3, x1]])
    ctrl = ab.theorem2_controller(sysm, lam=0.5, delta=0.3, k=1, Gamma=1.0)
    loop = ab.closed_loop(sysm.plant(theta=[0.5, -0.3], b=-2.0), ctrl)
    with pytest.warns(WorkWarning, match=r"kappa = 5\.\d+e\+12 at x0 = \[2\.0, -2\.0, 2\.0\]"), \
            pytest.raises(SimulationError, match=r"fastest rate at the start is about 5\.\d+e\+12"):
        ab.simulate(loop, tf=6.0, x0=[2.0, -2.0, 2.0])
