"""Issue 17, the edges: stiff gains, segment budgets, expansions, noise floors, unseen
jumps, per-state tolerances and programming errors in studies.

Each test states the defect it pins; each failed against the code before the fix
(commit a8e73bf), as the note after it says.
"""

from __future__ import annotations

import re
import time
import warnings

import control as ct
import numpy as np
import pytest
import sympy as sp

import adaptivebook as ab
from adaptivebook import studies
from adaptivebook.core import validation as v
from adaptivebook.core.validation import SOLVER_DEFAULTS, InputError, WorkWarning
from adaptivebook.evaluation import analysis
from adaptivebook.integration.backends import check_run
from adaptivebook.laws.regulation import controller_info

WING = ab.wingrock_system()
T1 = dict(lam=0.6, delta=0.6, Gamma=1e-3, rho_hat0=-0.3)


def _t1_loop(k, b=-2.0):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # the constructor's own kappa note
        ctrl = ab.theorem1_controller(WING, k=k, **T1)
    return ab.closed_loop(WING.plant(theta=ab.paper.THETA_NOMINAL, b=b), ctrl), ctrl


# ----------------------------------------------------------------------------- stiffness
def test_a_huge_finite_gain_is_announced_before_the_run_with_its_estimate():
    # k = 1e6 gave no word before the run; with BDF one segment of 1 s ran 68 s and failed
    loop, ctrl = _t1_loop(1e6)
    kappa = controller_info(ctrl)["core"].reference_kappa(dict(ctrl.params))
    with pytest.warns(WorkWarning) as rec:
        check_run(loop, 1.0, ab.paper.X0, dict(SOLVER_DEFAULTS, method="BDF"))
    msg = " ".join(str(w.message) for w in rec)
    rate = float(re.search(r"fastest rate is about (\S+) 1/s", msg).group(1))
    assert rate == pytest.approx(kappa, rel=1e-2)  # the estimate is the law's own kappa
    assert "k = [1000000.0]" in msg and "stiffness past what double precision" in msg
    calls = (1 + v.FALLBACK_FACTOR) * SOLVER_DEFAULTS["max_rhs_per_segment"]
    assert f"{calls} right-hand-side calls per segment" in msg
    assert "Smaller gains k" in msg
    # (before: no warning at all -> pytest.warns failed)


def test_an_explicit_method_on_a_stiff_loop_is_told_it_will_spend_its_budget():
    loop, ctrl = _t1_loop(100.0)
    kappa = controller_info(ctrl)["core"].reference_kappa(dict(ctrl.params))
    with pytest.warns(WorkWarning, match=r"the explicit RK45 is stable only for steps below") \
            as rec:
        check_run(loop, 1.0, ab.paper.X0, dict(SOLVER_DEFAULTS, method="RK45"))
    steps = float(re.search(r"at least (\S+) steps", str(rec[0].message)).group(1))
    assert steps == pytest.approx(kappa * 1.0 / v.EXPLICIT_STABILITY["RK45"], rel=1e-2)
    # (before: no warning)


def test_a_costly_fast_loop_is_announced_with_the_time_its_budget_allows():
    # an n = 6 chain (kappa = 1.5e7, 26 102 graph instructions, ~0.5 ms per call) ran
    # 4-5 min per segment before it failed, with no word before the run
    xs = sp.symbols("x1:7")
    chain = ab.StrictFeedback(list(xs), [[xi] for xi in xs])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        ctrl = ab.theorem1_controller(chain, k=1, **T1)
    loop = ab.closed_loop(chain.plant(theta=[1.0], b=-2.0), ctrl)
    near = [1e-3] * 6  # kappa there is the origin's (1.5e7): fast, and each call is costly
    with pytest.warns(WorkWarning, match=r"a segment can take its whole budget before it "
                                         r"fails, 510000 right-hand-side calls per segment") \
            as rec:
        check_run(loop, 1.0, near, dict(SOLVER_DEFAULTS))
    core = controller_info(ctrl)["core"]
    instr = sum(g.graph.n_instructions() for g in core.graphs)
    per_call = v.RHS_COST + v.RHS_COST_PER_INSTRUCTION * instr
    assert f"{per_call * 1e6:.3g} us per call (a law of {instr} graph" in str(rec[0].message)
    with warnings.catch_warnings():  # the remedy it names: a smaller budget fails sooner
        warnings.simplefilter("error")
        check_run(loop, 1.0, near, dict(SOLVER_DEFAULTS, max_rhs_per_segment=100))
    # at x0 = 0.5 the gain is 1e18: past what double precision resolves, said with x0
    with pytest.warns(WorkWarning, match=r"kappa = 1\.\d+e\+18 at x0 = \[0\.5, .*a rate "
                                         r"beyond 1e\+12 1/s"):
        check_run(loop, 1.0, [0.5] * 6, dict(SOLVER_DEFAULTS))


def test_the_paper_gains_get_no_stiffness_warning():
    loop, _ = _t1_loop(1.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_run(loop, 20.0, ab.paper.X0, dict(SOLVER_DEFAULTS))
        check_run(loop, 20.0, ab.paper.X0, dict(SOLVER_DEFAULTS, method="RK45"))


# ----------------------------------------------------------------------------- segment budget
def _many(n):
    return lambda t0, tf: list(np.linspace(t0, tf, n + 2)[1:-1])


def test_a_custom_signal_declaring_2e5_breakpoints_is_refused_at_once():
    # before: closed_loop sampled all of them for 14-32 s, then simulate refused
    b = ab.Custom(lambda t: -2.0, nominal=-2.0, breakpoints=_many(200_000))
    with pytest.raises(v.SegmentBudgetError,
                       match=rf"declares 200000 jumps, past the segment budget of "
                             rf"{v.MAX_SEGMENTS} solver restarts"):
        b.breakpoints(0.0, 1.0)
    ctrl = ab.theorem1_controller(WING, k=1, **T1)
    t0 = time.perf_counter()
    with pytest.raises(v.SegmentBudgetError, match="refused before any work"):
        ab.closed_loop(WING.plant(theta=ab.paper.THETA_NOMINAL, b=b), ctrl)
    assert time.perf_counter() - t0 < 5.0
    # an iterator is read no further than the budget
    gen = ab.Custom(lambda t: -2.0, nominal=-2.0,
                    breakpoints=lambda t0, tf: (t0 + (tf - t0) * i / 1e9 for i in range(1, 10**9)))
    with pytest.raises(v.SegmentBudgetError, match=rf"more than {v.MAX_SEGMENTS} jumps"):
        gen.breakpoints(0.0, 1.0)
    # within the budget: listed as before
    ok = ab.Custom(lambda t: -2.0, nominal=-2.0, breakpoints=_many(10))
    assert len(ok.breakpoints(0.0, 1.0)) == 10
    # (before: breakpoints() returned 200000 instants, no error)


@pytest.mark.parametrize("ret", [None, 0.5, "0.5", np.array(0.5), np.array([[0.5]])],
                         ids=["None", "number", "string", "0-d array", "2-d array"])
def test_breakpoints_returning_no_list_are_refused_naming_breakpoints(ret):
    # before: "'NoneType' object is not iterable", "len() of unsized object", or a string
    # read character by character
    b = ab.Custom(lambda t: -2.0, nominal=-2.0, breakpoints=lambda t0, tf: ret)
    with pytest.raises(v.InputTypeError, match=r"breakpoints\(0, 1\) returned .*: it must "
                                               r"return the jump instants"):
        b.breakpoints(0.0, 1.0)


# ----------------------------------------------------------------------------- design
def _chain(n):
    xs = sp.symbols(f"x1:{n + 1}")
    return ab.StrictFeedback(list(xs), [[xi] for xi in xs])


def test_the_expansion_of_an_n6_chain_is_refused_at_once_with_its_expected_cost():
    # before: d.alpha of an n = 6, q = 1 chain ran for many minutes (12 991 instructions
    # were under the 20 000 limit)
    from adaptivebook.synthesis import design

    d = ab.derive(_chain(6))
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match=r"expanding it in sympy would take about (\d+ min|"
                                         r"\d+\.\d h)") as info:
        _ = d.alpha
    assert time.perf_counter() - t0 < 5.0
    est = design.EXPAND_COST * d.size() ** 2
    assert f"{d.size()} instructions (n = 6, q = 1)" in str(info.value)
    assert est > design.EXPAND_BUDGET
    assert "latex(name, i)" in str(info.value)
    # a small design still expands, and says nothing
    assert ab.derive(_chain(3)).alpha[0] is not None


# ----------------------------------------------------------------------------- noise floor
def _response(t, x):
    res = ct.TimeResponseData(t, x[None, :], x[None, :], np.zeros((0, t.size)),
                              output_labels=["x1"], state_labels=["x1"], input_labels=[],
                              issiso=False)
    res.atol = 1e-14
    return res


T = np.linspace(0.0, 20.0, 2001)


def test_decay_rate_on_a_noise_floor_warns_and_says_where():
    # before: 0.0244 from a window [10, 20] s that is all noise, without a word (the issue's
    # sensor-noise run gave -0.0155)
    rng = np.random.default_rng(0)
    x = np.maximum(np.exp(-2.0 * T), 1e-4 * np.abs(1 + 0.5 * rng.standard_normal(T.size)))
    with pytest.warns(v.NoiseFloorWarning, match=r"fit window \[10, 20\] s (looks like|is on) "
                                                 r"a noise floor"):
        analysis.decay_rate(_response(T, x), labels=["x1"])
    with warnings.catch_warnings():  # floor= above the level, as the warning says: the decay
        warnings.simplefilter("error")
        assert analysis.decay_rate(_response(T, x), labels=["x1"], floor=1e-3) == \
            pytest.approx(2.0, rel=1e-9)


def test_decay_rate_warns_when_its_window_reaches_a_floor_halfway():
    x = np.exp(-2.0 * T) + 1e-6 * np.abs(np.sin(37.0 * T))
    with pytest.warns(v.NoiseFloorWarning, match=r"reaches a noise floor: \|x\| decays at"):
        analysis.decay_rate(_response(T, x), labels=["x1"], t_start=2.0)


def test_decay_rate_warns_when_a_floor_holds_the_tail_of_its_window():
    # fuzz: |x| = max(e^(-0.513 t), 1e-4) fitted 0.457 on [10, 20] s without a word
    x = np.maximum(np.exp(-0.513 * T), 1e-4)
    with pytest.warns(v.NoiseFloorWarning, match=r"\|x\| stays at 0\.0001 from t = 17\.9\d* s "
                                                 r"to the end of the fit window"):
        analysis.decay_rate(_response(T, x), labels=["x1"])


def test_decay_rate_cuts_round_off_at_the_edge_of_float64_and_says_so():
    # |x| = 1e-300: a floor at the edge of float64 (state_norm keeps it: see the next test);
    x = np.maximum(np.exp(-40.0 * T), 1e-300)
    with pytest.warns(v.NoiseFloorWarning, match=r"below the edge of float64 \(1e-290\)"):
        r = analysis.decay_rate(_response(T, x), labels=["x1"], floor=0.0)
    assert r == pytest.approx(40.0, rel=1e-9)


def test_state_norm_keeps_values_whose_squares_underflow():
    # before: sqrt(x1^2 + x2^2) read |x| < 1.5e-154 as 0 (the squares underflow)
    x = np.array([1e-200, 3e-160, 0.0, 1e300])
    res = _response(np.arange(4.0), x)
    X = np.vstack([x, x])
    res2 = ct.TimeResponseData(np.arange(4.0), X, X, np.zeros((0, 4)),
                               output_labels=["x1", "x2"], state_labels=["x1", "x2"],
                               input_labels=[], issiso=False)
    np.testing.assert_array_equal(analysis.state_norm(res, ["x1"]), np.abs(x))
    np.testing.assert_allclose(analysis.state_norm(res2, ["x1", "x2"]), np.sqrt(2) * np.abs(x),
                               rtol=1e-15)


def test_a_clean_decay_gets_its_rate_and_no_warning():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        x = np.exp(-2.0 * T) * (1.0 + 0.3 * np.sin(5.0 * T))
        assert analysis.decay_rate(_response(T, x), labels=["x1"]) == pytest.approx(2.0,
                                                                                    rel=2e-2)
        assert analysis.decay_rate(_response(T, np.exp(-0.05 * T)), labels=["x1"]) == \
            pytest.approx(0.05, rel=1e-9)
        slow = np.exp(-0.3 * T) * (1.0 + 0.3 * np.sin(T))  # a slow oscillation is no floor
        assert analysis.decay_rate(_response(T, slow), labels=["x1"]) > 0


def test_envelope_leaves_the_floor_out_and_says_when_it_would_have_set_it():
    # before: 2.35e5, the noise 1e-12 times e^(2 t) at t = 20 s
    x = np.maximum(np.exp(-2.0 * T), 1e-12)
    with pytest.warns(v.NoiseFloorWarning, match=r"would give sup \|x\| e\^\(lambda t\)"):
        N = analysis.envelope(_response(T, x), lam=2.0, labels=["x1"])
    assert N == pytest.approx(1.0, rel=1e-12)


def test_decay_rate_with_too_few_samples_is_a_fit_error():
    with pytest.raises(v.FitError, match="too few samples"):
        analysis.decay_rate(_response(T, np.full(T.size, 1e-20)), labels=["x1"])



def test_the_fitted_line_is_the_exact_least_squares_line():
    # decay_rate's closed-form line against the normal equations solved in exact rationals
    from fractions import Fraction

    rng = np.random.default_rng(7)
    for _ in range(20):
        t = np.sort(rng.uniform(0.0, 20.0, int(rng.integers(3, 60))))
        y = -rng.uniform(0.1, 5.0) * t + rng.normal(0.0, 1e-3, t.size) + rng.normal()
        tq, yq = [Fraction(float(a)) for a in t], [Fraction(float(b)) for b in y]
        n, st, sy = len(tq), sum(tq), sum(yq)
        stt, sty = sum(a * a for a in tq), sum(a * b for a, b in zip(tq, yq))
        exact = (n * sty - st * sy) / (n * stt - st * st)
        slope, intercept = analysis._line(t, y)
        assert abs(slope - float(exact)) <= 1e-12 * abs(float(exact))
        assert abs(intercept - float((sy - exact * st) / n)) <= 1e-11 * (1 + abs(intercept))


def test_a_fit_on_samples_at_one_instant_is_a_fit_error_not_nan():
    # a jump repeats its sample: three copies of one instant span no time
    with pytest.raises(v.FitError, match="all sit at t = 2 s"):
        analysis._line(np.full(3, 2.0), np.array([1.0, 2.0, 3.0]))

# ----------------------------------------------------------------------------- unseen jumps
def _plant_b(b):
    return WING.plant(theta=ab.paper.THETA_NOMINAL, b=b)


def test_an_undeclared_jump_of_a_custom_signal_is_found_and_named():
    # before: b(t) jumping from -2 to -3 at t = 0.7 without breakpoints ran without a word
    b = ab.Custom(lambda t: -2.0 if t < 0.7 else -3.0, nominal=-2.0)
    with pytest.warns(ab.signals.BreakpointWarning, match=r"b\(t\) jumps at t = 0\.7(0000)* s"):
        ab.closed_loop(_plant_b(b), ab.theorem1_controller(WING, k=1, **T1))


def test_a_custom_signal_without_breakpoints_is_said_to_be_sampled_only():
    # a NaN window of 1e-4 s at 0.3 s: between the checks' samples and the solver's steps
    b = ab.Custom(lambda t: float("nan") if 0.3 < t < 0.3001 else -2.0, nominal=-2.0)
    with pytest.warns(ab.signals.BreakpointWarning,
                      match=r"without declared breakpoints: the checks sample it on 4001 "
                            r"points.*a NaN window or a sign flip narrower than that passes "
                            r"unnoticed"):
        ab.closed_loop(_plant_b(b), ab.theorem1_controller(WING, k=1, **T1))
    declared = ab.Custom(lambda t: -2.0 - 0.1 * np.cos(t), nominal=-2.0,
                         breakpoints=lambda t0, tf: [])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ab.closed_loop(_plant_b(declared), ab.theorem1_controller(WING, k=1, **T1))


def test_a_sign_flip_of_b_that_the_solver_meets_is_an_error_naming_the_assumption():
    # before: a flip of 4 ms between two samples of the checks' grid ran to the end
    b = ab.Custom(lambda t: 2.0 if 0.5006 < t < 0.5046 else -2.0, nominal=-2.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ab.signals.BreakpointWarning)
        loop = ab.closed_loop(_plant_b(b), ab.theorem2_controller(WING, k=1, lam=0.6, delta=0.6,
                                                                   Gamma=1e-3))
    with pytest.raises(InputError, match=r"b\(t\) = 2 at t = 0\.50(0[6-9]|[1-3]|4[0-5])\d* s, "
                                         r"but its nominal value is -2.*Assumptions 2-3"):
        ab.simulate(loop, 1.0, ab.paper.X0)


# ----------------------------------------------------------------------------- atol arrays
@pytest.mark.parametrize("backend", ["scipy", "sundials"])
@pytest.mark.parametrize("extra", [0, 2, -3])
def test_a_per_state_atol_is_refused_alike_for_every_back_end_saying_why(backend, extra):
    # before: scipy "LSODA failed ... `atol` has wrong shape" for loop.nstates (accepted for
    # nstates + 2, the hidden quadratures), sundials a bare TypeError for any array
    loop = ab.paper.section5_loops()["Theorem2"]
    atol = np.full(loop.nstates + extra, 1e-14)
    with pytest.raises(InputError, match=rf"atol has {atol.size} entries: give one number\. "
                                         r"Per-state tolerances are not accepted, for every "
                                         r"back end alike.*quadratures.*CVODES"):
        ab.simulate(loop, 0.1, ab.paper.X0, atol=atol, backend=backend)


def test_a_one_entry_atol_is_refused_too_and_a_number_runs():
    # before: [1e-12] failed mid-run, "LSODA failed ... `atol` has wrong shape"
    loop = ab.paper.section5_loops()["Theorem2"]
    with pytest.raises(InputError, match=r"atol has 1 entry: give one number.*atol=1e-12\)"):
        ab.simulate(loop, 0.1, ab.paper.X0, atol=[1e-12])
    assert ab.simulate(loop, 0.1, ab.paper.X0, atol=1e-12).atol == 1e-12


# ----------------------------------------------------------------------------- studies
def _study():
    return studies.Study("section3a", runs=2, tf=0.5)


def test_a_programming_error_in_a_run_propagates_not_recorded_as_failed(monkeypatch):
    # before: a numpy broadcast ValueError (or a ZeroDivisionError) was a row
    # "failed: ValueError: operands could not be broadcast"
    def broken(*args, **kw):
        raise ValueError("operands could not be broadcast together with shapes (2,) (3,)")

    monkeypatch.setattr(studies, "_merits", broken)
    with pytest.raises(ValueError, match="operands could not be broadcast") as info:
        studies.run_one(_study(), 1, "III-A")
    notes = " ".join(getattr(info.value, "__notes__", []))
    if notes:  # Python >= 3.11
        assert "run 1, controller 'III-A'" in notes and "run_one" in notes

    def zero(*args, **kw):
        return 1 / 0

    monkeypatch.setattr(studies, "_merits", zero)
    with pytest.raises(ZeroDivisionError):
        studies.run_study(_study(), executor="serial")


def test_a_library_failure_is_still_a_failed_run(monkeypatch):
    def fails(*args, **kw):
        raise ab.SimulationError("LSODA failed at t=0.1", t=0.1)

    monkeypatch.setattr(studies, "_merits", fails)
    row, _ = studies.run_one(_study(), 0, "III-A")
    assert row["status"] == "failed" and row["reason"].startswith("SimulationError: LSODA")

    def refused(*args, **kw):
        raise InputError("delta=-1 must be >= 0")

    monkeypatch.setattr(studies, "_merits", refused)
    row, _ = studies.run_one(_study(), 0, "III-A")
    assert row["status"] == "failed" and row["reason"] == "ValueError: delta=-1 must be >= 0"


def test_a_missing_studies_extra_names_the_extra_and_its_install_line(monkeypatch):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name in ("pandas", "pyarrow") else real(name, *a))
    line = re.escape('pip install "adaptivebook[studies]"')
    t0 = time.perf_counter()
    with pytest.raises(ImportError, match=rf"run_study needs pandas.*\[studies\] extra.*{line}"):
        studies.run_study(_study(), executor="serial")
    assert time.perf_counter() - t0 < 1.0  # before any run
    with pytest.raises(ImportError, match=rf"studies\.load.*pandas and pyarrow.*{line}"):
        studies.load("anywhere")


def test_a_step_below_the_resolution_of_t_is_said_so_with_what_to_do():
    # LSODA's first step on [19.8968, 20] s is 0 at rtol 1e-11, atol 1e-16 (below
    # spacing(t) = 3.6e-15): scipy's "ts must be strictly increasing" was blamed on a
    # Nussbaum gain near overflow, in a loop that has none
    from test_mrac import _loop

    loop = _loop(ab.paper.THETA, ab.paper.B)
    with pytest.raises(ab.SimulationError, match=r"t=19\.8968.*step fell below the resolution "
                                                 r"of t .*rtol=1e-11, atol=1e-16.*loosen"):
        ab.simulate(loop, tf=20.0, x0=[0.0, 0.0], backend="scipy", rtol=1e-11, atol=1e-16)
