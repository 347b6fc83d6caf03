"""Issue 17: numbers you can trust (no code from data, no silent coercion, nothing lost).

Each test states the defect it pins; each failed against the code before the fix.
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

import adaptivebook as ab
from adaptivebook import exercises, studies
from adaptivebook.core import outdir
from adaptivebook.core.expressions import parse, to_expr
from adaptivebook.core.validation import InputError

x1, x2 = sp.symbols("x1 x2")


# ----------------------------------------------------------------------------- no code from data
def test_an_answer_string_is_parsed_not_executed(tmp_path):
    target = tmp_path / "created"
    code = f"__import__('pathlib').Path({str(target)!r}).touch()"
    report = exercises.check_ex1(W1=code)
    assert not target.exists()
    assert report.answers[0].status == "wrong", report
    # an answer written as text is still read, in the task's symbols
    # the answer, computed as the teacher's script does (the package holds fingerprints only)
    x1, x2 = sp.symbols("x1 x2")
    W1 = sp.Matrix(ab.derive(ab.StrictFeedback([x1, x2], [[x1**2], [0]])).W[0])[0, 0]
    assert exercises.check_ex1(W1=str(W1)).answers[0].status == "correct"
    assert exercises.check_ex1(W1=W1).answers[0].status == "correct"


@pytest.mark.parametrize("text", [
    "__import__('os').system('true')", "x1.__class__", "(lambda: 1)()", "[x1][0]",
    "x1 if x1 else 0", "open('f')", "sin(x1, x2)", "x1 < 2", "'x1'", "9**9**9", "1j*x1",
    "True", "x1**", "", "x1; x2", "f(x1)", "x1 @ x2", "sin(x=x1)",
])
def test_the_parser_refuses_everything_but_arithmetic_on_known_names(text):
    with pytest.raises(InputError, match="regressor phi_1"):
        parse(text, {"x1": x1, "x2": x2}, what="regressor phi_1")


def test_the_parser_builds_the_same_expression_as_sympy_for_arithmetic():
    names = {"x1": x1, "x2": x2}
    for text in ["x1**2*sin(x2) - 0.5*x2", "-x1/(1 + x2**2)", "x1*tanh(x1) + exp(-x2)*x2",
                 "sqrt(1 + x1**2) - 1", "abs(x1)*x1", "x1*erf(x1)", "2**-3*x1", "pi*x1"]:
        assert sp.simplify(parse(text, names) - sp.sympify(text, locals=names)) == 0, text


def test_float_zero_regressors_are_zero():
    # sympy >= 1.13: Float(0.0) != 0, and phi(0) = 0.0 was refused as "does not vanish"
    wing = ab.StrictFeedback([x1, x2], [[0.0, 0.0], [x1, x2]])
    assert wing.phi == sp.Matrix([[0, 0], [x1, x2]])
    desc = studies.System(("x1", "x2"), (("0.0", "0"), ("x1", "x2")))
    assert desc.build().phi == wing.phi
    assert to_expr(np.float64(0.0), {}) == 0


def test_erf_regressors_can_be_built():
    sysm = ab.StrictFeedback([x1], [[x1 * sp.erf(x1)]])
    assert sysm.phi[0, 0] == x1 * sp.erf(x1)
    assert studies.System(("x1",), (("x1*erf(x1)",),)).build().q == 1


@pytest.mark.parametrize("rows, match", [
    ((("x1**", "0"), ("x1", "x2")), r"x1\*\*.*does not parse"),
    ((("x3*x1", "0"), ("x1", "x2")), r"'x3' is not one of the names \['x1', 'x2'\]"),
    ((("__import__('os')", "0"), ("x1", "x2")), r"not allowed|not a known function"),
])
def test_a_study_system_with_a_bad_regressor_string_is_refused_when_made(rows, match):
    with pytest.raises(InputError, match=match):
        studies.System(("x1", "x2"), rows)


def test_strict_feedback_strings_are_parsed_and_bools_refused():
    sysm = ab.StrictFeedback([x1, x2], [["0"], ["x1*x2"]])
    assert sysm.phi[1, 0] == x1 * x2
    with pytest.raises(InputError, match="bool"):
        ab.StrictFeedback([x1, x2], [[True], [x1]])


# ----------------------------------------------------------------------------- compiled cache
needs_cc = pytest.mark.skipif(ab.engine.compiler() is None, reason="no C compiler")


def _graph(scale, name="trustf"):
    x = ab.engine.symbols("x", 2)
    return ab.engine.Function(name, [x[0], x[1]], [scale * x[0] * x[1] + x[0]], compiled=False)


def _run_compiled(cache, scale, name="trustf"):
    """Evaluate a compiled graph in a child process (a bad library must not crash pytest)."""
    import subprocess
    import sys
    code = ("import warnings, adaptivebook.core.engine as e\n"
            "x = e.symbols('x', 2)\n"
            f"f = e.Function({name!r}, [x[0], x[1]], [{scale} * x[0] * x[1] + x[0]], "
            "compiled=True)\n"
            "print(f.compiled, f([2.0, 3.0])[0])\n")
    env = dict(__import__("os").environ, ADAPTIVEBOOK_CACHE=str(cache))
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=env, timeout=300)


@needs_cc
def test_a_truncated_cached_library_is_rebuilt_not_loaded(tmp_path):
    first = _run_compiled(tmp_path, 5.0)
    assert first.returncode == 0 and first.stdout.split() == ["True", "32.0"], first
    (so,) = tmp_path.glob("trustf_*.so")
    data = so.read_bytes()
    so.write_bytes(data[: len(data) // 2])
    again = _run_compiled(tmp_path, 5.0)
    assert again.returncode == 0, again.stderr[-2000:]
    assert again.stdout.split() == ["True", "32.0"]


@needs_cc
def test_a_cached_library_swapped_for_another_graphs_is_rebuilt(tmp_path):
    a = _run_compiled(tmp_path / "a", 5.0)
    b = _run_compiled(tmp_path / "b", 7.0)
    assert a.stdout.split()[1] == "32.0" and b.stdout.split()[1] == "44.0"
    (so_a,) = (tmp_path / "a").glob("trustf_*.so")
    (so_b,) = (tmp_path / "b").glob("trustf_*.so")
    so_a.write_bytes(so_b.read_bytes())  # same function name, another graph
    again = _run_compiled(tmp_path / "a", 5.0)
    assert again.returncode == 0 and again.stdout.split() == ["True", "32.0"], again


@needs_cc
def test_a_cache_path_that_is_a_file_falls_back_to_the_interpreted_graph(tmp_path, monkeypatch):
    blocker = tmp_path / "not-a-dir"
    blocker.write_text("mine")
    monkeypatch.setenv("ADAPTIVEBOOK_CACHE", str(blocker))
    x = ab.engine.symbols("x", 2)
    with pytest.warns(RuntimeWarning, match="ADAPTIVEBOOK_CACHE|cache"):
        f = ab.engine.Function("trustg", [x[0], x[1]], [x[0] * x[1]], compiled=True)
    assert not f.compiled and f([2.0, 3.0])[0] == 6.0
    assert blocker.read_text() == "mine"


@needs_cc
@pytest.mark.parametrize("value, compiled", [
    ("false", False), ("0", False), ("no", False), ("off", False), ("", False),
    ("FALSE", False), ("1", True), ("true", True), ("yes", True), ("On", True),
])
def test_the_compile_switch_reads_as_a_boolean(value, compiled, tmp_path, monkeypatch):
    monkeypatch.setenv("ADAPTIVEBOOK_CACHE", str(tmp_path))
    monkeypatch.setenv("ADAPTIVEBOOK_COMPILE", value)
    x = ab.engine.symbols("x", 1)
    assert ab.engine.Function("trusth", [x[0]], [2 * x[0]]).compiled is compiled


def test_an_unreadable_compile_switch_is_refused(monkeypatch):
    monkeypatch.setenv("ADAPTIVEBOOK_COMPILE", "maybe")
    x = ab.engine.symbols("x", 1)
    with pytest.raises(InputError, match="ADAPTIVEBOOK_COMPILE"):
        ab.engine.Function("trusti", [x[0]], [2 * x[0]])


# ----------------------------------------------------------------------------- no coercion
WING = ab.wingrock_system()
T1 = dict(lam=0.6, delta=0.6, k=[1, 1], Gamma=1e-3, rho_hat0=-0.3)
T2 = dict(lam=0.6, delta=0.6, k=[1, 1], Gamma=1e-3)


@pytest.mark.parametrize("factory, key, value", [
    (ab.theorem1_controller, "lam", "0.6"), (ab.theorem1_controller, "lam", True),
    (ab.theorem1_controller, "k", "1"), (ab.theorem1_controller, "k", ["1", "2"]),
    (ab.theorem1_controller, "k", True), (ab.theorem1_controller, "k", [1, True]),
    (ab.theorem1_controller, "k", 1 + 1j), (ab.theorem1_controller, "k", [[1, 1]]),
    (ab.theorem1_controller, "delta", True), (ab.theorem1_controller, "Gamma", True),
    (ab.theorem1_controller, "Gamma", [[True, 0], [0, 1]]),
    (ab.theorem1_controller, "rho_hat0", "-0.3"), (ab.theorem1_controller, "theta_hat0", [0, True]),
    (ab.theorem1_controller, "mu_max", "10"), (ab.theorem1_controller, "printed_psi", "no"),
    (ab.theorem2_controller, "xi0", "0"), (ab.theorem2_controller, "xi0", True),
    (ab.theorem2_controller, "allow_non_enhanced", "no"),
    (ab.theorem2_controller, "printed_psi", "yes"),
], ids=lambda v: repr(v) if not callable(v) else v.__name__)
def test_booleans_strings_and_complex_numbers_are_refused_naming_the_constant(factory, key,
                                                                              value):
    base = T1 if factory is ab.theorem1_controller else T2
    with pytest.raises((TypeError, ValueError), match=key):
        factory(WING, **{**base, key: value})


@pytest.mark.parametrize("override", [
    {"ctrl_k": True}, {"ctrl_lam": "0.6"}, {"ctrl_Gamma": True}, {"ctrl_k": [1, True]},
    {"ctrl_delta": "0.6"}, {"ctrl_mu_max": True},
])
def test_params_overrides_are_refused_the_same_way(override):
    loop = ab.closed_loop(WING.plant(theta=ab.paper.THETA_NOMINAL, b=-2.0),
                          ab.theorem1_controller(WING, **T1))
    with pytest.raises((TypeError, ValueError), match=next(iter(override))):
        ab.simulate(loop, 0.2, ab.paper.X0, params=override)


@pytest.mark.parametrize("xi", [True, np.bool_(True), "1", 1j])
def test_a_nussbaum_function_refuses_a_non_number(xi):
    with pytest.raises(TypeError, match="xi must be a real number"):
        ab.nussbaum.SinExp()(xi)


def test_gamma_symmetric_to_round_off_is_stored_symmetric_and_subnormal_refused():
    ctrl = ab.theorem1_controller(WING, **{**T1, "Gamma": [[1e-3, 1e-19], [0.0, 1e-3]]})
    G = np.asarray(ctrl.params["ctrl_Gamma"])
    assert np.array_equal(G, G.T)
    assert G[0, 1] == pytest.approx(5e-20)
    with pytest.raises(ValueError, match="Gamma.*smallest normal float"):
        ab.theorem1_controller(WING, **{**T1, "Gamma": 1e-320})


@pytest.mark.parametrize("name", ["u", "xi", "theta_hat1", "mu", "kappa", "N", "s1"])
def test_a_plant_state_named_like_a_controller_signal_is_refused(name):
    y, x2 = sp.symbols(f"{name} x2")
    sysm = ab.StrictFeedback([y, x2], [[0], [y]])
    ctrl = ab.theorem2_controller(sysm, **T2)
    with pytest.raises(InputError, match=rf"\['{name}'\].*read by name"):
        ab.closed_loop(sysm.plant(theta=[1.0], b=-2.0), ctrl)


def test_a_rho_hat_state_is_refused_by_theorem1():
    r, x2 = sp.symbols("rho_hat x2")
    sysm = ab.StrictFeedback([r, x2], [[0], [r]])
    with pytest.raises(InputError, match="rho_hat"):
        ab.closed_loop(sysm.plant(theta=[1.0], b=-2.0), ab.theorem1_controller(sysm, **T1))


def test_a_state_with_sign_assumptions_is_refused():
    xp = sp.Symbol("x1", positive=True)
    with pytest.raises(ValueError, match=r"x1 carries the sympy assumptions \['nonnegative', "
                                         r"'nonzero', 'positive'\]"):
        ab.StrictFeedback([xp, x2], [[0], [sp.Abs(xp) * xp]])
    real = sp.Symbol("x1", real=True)
    assert ab.StrictFeedback([real, x2], [[0], [real]]).n == 2


# ----------------------------------------------------------------------------- nothing lost
from adaptivebook.apps.cli import main  # noqa: E402


def _tiny_result():
    return studies.run_study(studies.Study("section3a", runs=2, tf=1.0), executor="serial")


def test_save_refuses_a_folder_of_ones_own_files(tmp_path):
    mine = tmp_path / "notes"
    mine.mkdir()
    (mine / "thesis.tex").write_text("mine")
    with pytest.raises(InputError, match="did not write"):
        _tiny_result().save(mine, figures=False)
    assert [p.name for p in mine.iterdir()] == ["thesis.tex"]


@pytest.mark.parametrize("target", ["", ".", "..", "file"])
def test_save_refuses_empty_current_parent_and_file_targets(target, tmp_path, monkeypatch):
    sub = tmp_path / "here"
    sub.mkdir()
    (sub / "file").write_text("mine")
    monkeypatch.chdir(sub)
    with pytest.raises(InputError, match="out"):
        _tiny_result().save(target, figures=False)
    assert (sub / "file").read_text() == "mine"


def test_save_replaces_a_previous_output_and_a_legacy_one(tmp_path):
    res = _tiny_result()
    out = tmp_path / "o"
    res.save(out, figures=False)
    assert (out / outdir.MARKER).is_file()
    res.save(out, figures=False)  # ours: replaced whole
    legacy = tmp_path / "legacy"
    legacy.mkdir()
    (legacy / "runs.parquet").write_bytes(b"x")
    (legacy / "summary.txt").write_text("old")
    res.save(legacy, figures=False)
    assert studies.load(legacy).table.equals(res.table)


def test_a_concurrent_save_into_the_same_folder_is_refused(tmp_path):
    out = tmp_path / "o"
    with outdir.Lock(out, "test"):
        with pytest.raises(InputError, match=r"another adaptivebook study \(pid"):
            _tiny_result().save(out, figures=False)
    assert not out.exists()


def test_a_folder_left_hidden_by_a_kill_between_two_renames_is_recovered(tmp_path):
    out = tmp_path / "D"
    old = tmp_path / ".D.old-abc"
    old.mkdir()
    (old / "summary.json").write_text("the only copy")
    (tmp_path / ".D.tmp-xyz").mkdir()  # a half-written new folder
    outdir.recover(out)
    assert (out / "summary.json").read_text() == "the only copy"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["D"]


def test_swap_into_place_exchanges_in_one_step(tmp_path):
    out, new = tmp_path / "D", tmp_path / ".D.tmp-1"
    out.mkdir()
    (out / "a").write_text("old")
    new.mkdir()
    (new / "a").write_text("new")
    outdir.swap_into_place(new, out)
    assert (out / "a").read_text() == "new"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["D"]


def test_cli_study_refuses_an_existing_file_before_any_work(tmp_path, capsys):
    notes = tmp_path / "notes.txt"
    notes.write_text("mine")
    code = main(["study", "--runs", "50", "--tf", "10", "--out", str(notes), "--quiet"])
    assert code == 2 and notes.read_text() == "mine"
    assert "existing file" in capsys.readouterr().err


def test_an_all_failed_study_still_writes_its_failure_reasons(tmp_path):
    st = studies.Study("section5", controllers=("Theorem1", "Theorem2"), runs=2, tf=1.0,
                       sim={"max_rhs_per_segment": 1, "fallback": "RK23"})
    res = studies.run_study(st, executor="serial")
    assert (res.table.status != "ok").all()
    files = res.save(tmp_path / "o")
    text = (tmp_path / "o" / "summary.txt").read_text()
    assert "failures:" in text and "no run succeeded" in text
    assert {f.name for f in files} >= {"runs.parquet", "summary.txt"}


@pytest.mark.parametrize("name", ["../escape.ipynb", "", "  ", "sub/x.ipynb", "..", "/tmp/x"])
def test_exercises_name_stays_in_its_folder(name, tmp_path, capsys):
    student = tmp_path / "student"
    code = main(["exercises", "--student", str(student), "--name", name])
    assert code == 2
    assert "--name" in capsys.readouterr().err
    assert not (tmp_path / "escape.ipynb").exists()
    assert not student.exists() or not any(student.iterdir())


# ----------------------------------------------------------------------------- studies up front
@pytest.mark.parametrize("kw, match", [
    (dict(constants={"Gamma": -1.0}), "Gamma"),
    (dict(constants={"lam": "0.6"}), "lam"),
    (dict(constants={"k": True}), "k"),
    (dict(sim={"rtol": 0}), "rtol"),
    (dict(sim={"rtoll": 1e-6}), "rtoll"),
    (dict(runs=True), "runs"), (dict(runs=2.5), "runs"), (dict(seed=1.5), "seed"),
    (dict(seed=True), "seed"), (dict(tf="10"), "tf"),
])
def test_a_study_is_checked_completely_when_made(kw, match):
    with pytest.raises((TypeError, ValueError), match=match):
        studies.Study("section5", **{"runs": 2, **kw})


def test_a_grid_with_ragged_values_is_refused():
    with pytest.raises(ValueError, match="same size"):
        studies.Grid([(1.0, 2.0), (1.0,)])


@pytest.mark.parametrize("kw, match", [(dict(chunksize=-1), "chunksize"),
                                       (dict(chunksize=0), "chunksize"),
                                       (dict(workers=0), "workers"),
                                       (dict(workers=True), "workers")])
def test_run_study_refuses_bad_pool_options(kw, match):
    with pytest.raises((TypeError, ValueError), match=match):
        studies.run_study(studies.Study("section3a", runs=2, tf=1.0), **kw)


# ----------------------------------------------------------------------------- horizons, work
@pytest.mark.parametrize("kw, match", [
    (dict(max_step=1e-6), r"max_step=1e-06 forces at least 1e\+07 solver steps"),
    (dict(n_points=10_000_000), r"n_points=10000000 keeps .* GB"),
])
def test_options_that_take_minutes_are_announced_before_the_run(kw, match):
    import warnings

    from adaptivebook.core.validation import WorkWarning

    loop = ab.closed_loop(WING.plant(theta=ab.paper.THETA_NOMINAL, b=-2.0),
                          ab.theorem1_controller(WING, **T1))
    with warnings.catch_warnings():
        warnings.simplefilter("error", WorkWarning)  # stops before the long run
        with pytest.raises(WorkWarning, match=match):
            ab.simulate(loop, 10.0, ab.paper.X0, **kw)


def test_t0_nan_is_refused_up_front():
    loop = ab.closed_loop(WING.plant(theta=ab.paper.THETA_NOMINAL, b=-2.0),
                          ab.theorem1_controller(WING, **T1))
    with pytest.raises(ValueError, match="t0=nan must be finite"):
        ab.simulate(loop, 1.0, ab.paper.X0, t0=float("nan"))
