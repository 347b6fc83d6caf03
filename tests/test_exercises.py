"""Notebook 09 as a teacher hands it out: the checkers, the student copy, and both copies run.

The package holds fingerprints of the answers, not the answers
(``adaptivebook/apps/answer_keys.py``, written by ``teacher/answer_keys.py`` from answers it
computes with the library); the tests compare the checkers with answers a student would give
(right, wrong in typical ways, blank) and check that no message, and no file of the package,
gives the reference value away. The student copy is executed as generated (every answer blank)
and with a mix of blank, wrong and right answers; the teacher copy is executed and must pass
everything.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from adaptivebook import exercises as ex

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

ROOT = Path(__file__).resolve().parents[1]
TEACHER = ROOT / "teacher" / "09_exercises.ipynb"
STUDENT = ROOT / "notebooks" / "09_exercises_student.ipynb"
NAMES = [name for parts in ex.ANSWERS.values() for _, name in parts]


# ----------------------------------------------------------------------------- helpers


def _execute(nb, timeout=900):
    client = nbclient.NotebookClient(nb, timeout=timeout, kernel_name="python3",
                                     resources={"metadata": {"path": str(TEACHER.parent)}})
    client.execute()
    return nb


def _text(cell) -> str:
    out = []
    for o in cell.get("outputs", []):
        if o.get("output_type") == "stream":
            out.append(o["text"])
        elif o.get("output_type") == "error":
            out.append(f"{o['ename']}: {o['evalue']}")
        elif "data" in o and "text/plain" in o["data"]:
            out.append(o["data"]["text/plain"])
    return "".join(out)


def _cell(nb, cid):
    return next(c for c in nb.cells if c.get("id") == cid)


def _statuses(text: str) -> dict:
    """name -> status from a printed Report."""
    found = {}
    for line in text.splitlines():
        m = re.match(r"^(?:ok  |FIX |\.\.\. )Ex\. \S+\s+(\w+)\s+(correct|wrong|not answered)", line)
        if m:
            found[m.group(1)] = m.group(2)
    return found


def _teacher_keys():
    import importlib.util

    spec = importlib.util.spec_from_file_location("teacher_answer_keys",
                                                  ROOT / "teacher" / "answer_keys.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _references() -> dict:
    """The right answer to every question, computed by the teacher's script with the library."""
    answers = dict(_teacher_keys().reference())
    assert set(answers) == set(NAMES)
    return answers


def _renderings(value) -> set[str]:
    """How a reference number could show up in a message (at least 4 characters)."""
    if isinstance(value, dict):
        return set().union(*(_renderings(v) for v in value.values()))
    if isinstance(value, (list, tuple)):
        return set().union(*(_renderings(v) for v in value))
    if isinstance(value, sp.Basic):  # "x1" alone is no leak, "W_1 = x1" is
        forms = {str(value), str(sp.expand(value)), sp.latex(value)}
        return ({f for f in forms if len(f) >= 4} | {f"= {f}" for f in forms}
                | {f"={f}" for f in forms})
    if isinstance(value, (bool, set)):
        return set()
    out = set()
    for v in (value, -value, 1e3 * value):
        out |= {f"{v:.{d}g}" for d in range(2, 8)} | {f"{v:.{d}f}" for d in range(1, 5)}
        out |= {f"{v:.{d}e}" for d in range(0, 4)} | {repr(v)}
    return {s for s in out if len(s) >= 4 and s.strip("-0.") != ""}


@pytest.fixture(scope="module")
def refs():
    return _references()


@pytest.fixture(scope="module")
def teacher():
    return nbformat.read(str(TEACHER), as_version=4)


@pytest.fixture(scope="module")
def student():
    return nbformat.read(str(STUDENT), as_version=4)


# ----------------------------------------------------------------------------- the student copy


def test_student_copy_is_up_to_date():
    assert STUDENT.read_text(encoding="utf-8") == ex.student_copy_text(TEACHER), (
        "notebooks/09_exercises_student.ipynb is out of date with the teacher copy: run "
        "`adaptivebook exercises --student notebooks`")


def test_every_answer_is_stubbed_once(teacher, student):
    stubbed = [n for c in teacher.cells if "solution" in c.metadata.get("tags", [])
               for n in c.metadata.get("adaptivebook", {}).get("answers", [])]
    assert sorted(stubbed) == sorted(NAMES), "each answer name must be set by one solution cell"
    stubs = [c for c in student.cells if c.metadata.get("adaptivebook", {}).get("answers")]
    assert [n for c in stubs for n in c.metadata["adaptivebook"]["answers"]] == stubbed
    for c in stubs:
        lines = [ln for ln in c.source.splitlines() if not ln.startswith("#")]
        names = c.metadata["adaptivebook"]["answers"]
        assert lines == [f"{n} = None  # your answer" for n in names]


def test_student_copy_holds_no_solution(teacher, student):
    assert not [c for c in student.cells if "solution" in c.metadata.get("tags", [])]
    assert all(not c.get("outputs") and c.get("execution_count") is None
               for c in student.cells if c.cell_type == "code")
    text = "\n".join(c.source for c in student.cells)
    assert "Solution notes" not in text and "For teachers" not in text
    for c in teacher.cells:
        if "solution" not in c.metadata.get("tags", []):
            continue
        for line in c.source.splitlines():
            line = line.strip()
            if len(line) > 25 and not line.startswith("#"):
                assert line not in text, f"solution line leaked into the student copy: {line}"
    n_sol = sum("solution" in c.metadata.get("tags", []) for c in teacher.cells)
    n_stub = sum(bool(c.metadata.get("adaptivebook", {}).get("answers")) for c in student.cells)
    assert len(student.cells) == len(teacher.cells) - n_sol + n_stub


def test_options_of_every_question_are_in_both_copies(teacher, student):
    for nb in (teacher, student):
        md = "\n".join(c.source for c in nb.cells if c.cell_type == "markdown")
        for name, q in ex.QUESTIONS.items():
            assert q.markdown() in md, f"the options of {name} are not in {nb.metadata}"
            assert f"`{name}`" in md
            assert set(_teacher_keys().LETTERS[name]) <= set(q.options)


def test_site_contract_of_the_teacher_copy(teacher):
    setup = _cell(teacher, "setup")
    assert "remove_cell" in setup.metadata.get("tags", []) and "warnings" in setup.source
    for c in teacher.cells:
        if c.cell_type != "code":
            continue
        images = sum("image/png" in o.get("data", {}) for o in c.outputs)
        alt = c.metadata.get("adaptivebook", {}).get("alt", [])
        assert len(alt) == images, f"cell {c.id}: {images} figures, {len(alt)} alt texts"
        if images:
            assert c.source.count("suptitle(") == images, f"cell {c.id}: a title per figure"
        assert not [o for o in c.outputs if o.get("output_type") == "error"]
    md = "\n".join(c.source for c in teacher.cells if c.cell_type == "markdown")
    assert not re.search(r"\\\(|\\\[", md), "Markdown math must be $...$ / $$...$$"


def test_site_publishes_the_student_copy_and_keeps_the_solutions_out():
    """Students get the student copy; the teacher copy is in teacher/, not docs/ or notebooks/."""
    nav = (ROOT / "mkdocs.yml").read_text(encoding="utf-8")
    assert '"9 · Exercises": notebooks/09_exercises_student.ipynb' in nav
    assert "09_exercises.ipynb" not in nav.replace("09_exercises_student.ipynb", "")
    assert not (ROOT / "notebooks" / "09_exercises.ipynb").exists()
    assert TEACHER.is_file()


# ----------------------------------------------------------------------------- the checkers


def test_blank_answers_are_not_answered_never_an_error():
    report = ex.check_all(**{n: None for n in NAMES})
    assert [a.name for a in report.answers] == NAMES
    assert all(a.status == "not answered" and "not answered yet" in a.message
               for a in report.answers)
    assert not report and "0 correct, 0 wrong, 20 not answered yet (of 20)" in str(report)


def test_names_not_passed_are_left_out_and_unknown_names_refused():
    assert ex.check_ex4().answers == []
    assert not ex.check_ex4()  # an empty report is not a pass
    with pytest.raises(TypeError, match="no exercise asks for alpha_1"):
        ex.check_all(alpha_1=None)


def test_the_reference_answers_pass(refs):
    report = ex.check_all(**refs)
    assert report.all_correct and len(report.answers) == len(NAMES), str(report)


def _wrong_answers(refs):
    x1, th, lam, delta, eps = sp.symbols("x1 theta_hat1 lam delta eps_psi")
    k1 = sp.Symbol("k1")
    te, growth = refs["t_escape"], refs["growth"]
    return [
        ("W1", -refs["W1"], "wrong sign"),
        ("W1", x1**2, "differs from the correct expression in the terms containing x1"),
        ("alpha1", refs["alpha1"] + 3, "terms containing no symbol (a constant)"),
        ("zeta1", lam + delta + 1 / (2 * eps), "does not depend on x1"),
        ("zeta1", refs["zeta1"] + delta, "terms containing delta"),
        ("alpha1", -(k1 + refs["zeta1"]) * x1, "does not depend on theta_hat1"),
        ("alpha1", sp.Symbol("theta") * x1, "symbols the task does not define: theta"),
        ("w2", object(), "not a sympy expression"),
        ("w2", sp.Matrix([[x1, x1]]), "must be a scalar"),
        ("new_terms", {"a"}, "misses a term that is new"),
        ("new_terms", {"a", "b", "c"}, "has a -lambda x1 term as well"),
        ("refused_by", "a", "read the error message again"),
        ("refused_by", "z", "answer with one of the letters"),
        ("why_rho_hat", "a, d", "pick one letter"),
        ("t_escape", -te, "wrong sign"),
        ("t_escape", 1e3 * te, "order of magnitude"),  # milliseconds instead of seconds
        ("t_escape", 1.05 * te, "not within the tolerance"),
        ("t_escape", 1.0012 * te, "not within the tolerance"),   # just outside rtol = 1e-3
        ("t_escape", math.inf, "infinite"),
        ("t_escape", "soon", "not a number"),
        ("growth", 0.5 * growth, "not within the tolerance"),
        ("ratios", {m: 1 / r for m, r in refs["ratios"].items()}, "not within the tolerance"),
        ("ratios", {1: 0.81}, "lacks the entries for m=2"),
        ("ratios_se", {k: 10 * r for k, r in refs["ratios_se"].items()}, "order of magnitude"),
        ("failing_condition", "b", "grow without bound"),
        ("period_min_sc", refs["period_min_sc"][:8], "must have 9 entries"),
        ("period_min_sc", [-v for v in refs["period_min_sc"]], "wrong sign"),
        ("xi_stop_se", np.pi, "not within the tolerance"),
        ("budget_stops", "c", "never goes below"),
        ("any_run_fails", not refs["any_run_fails"], "look at each of your four runs"),
        ("any_run_fails", "no", "answer True or False"),
        ("lobe_b_neg", "b", "compare xi(10)"),
        ("xmax_ratio", 1 / refs["xmax_ratio"], "ratio upside down"),  # inverted: named as such
        # the classic mistake: the rate is lambda itself
        ("rates", {lam_: lam_ for lam_ in refs["rates"]}, "order of magnitude"),
        ("rates", {0.3: 1.0}, "lacks the entries for lam=0.6, lam=1.2"),
        ("lambda_is", "a", "compare your fitted rates with lambda"),
    ]


def test_wrong_answers_are_wrong_and_never_show_the_reference(refs):
    cases = _wrong_answers(refs)
    assert {name for name, _, _ in cases} == set(NAMES), "every question gets a wrong answer"
    for name, value, fragment in cases:
        answer = ex.check_all(**{name: value})[name]
        assert answer.status == "wrong", (name, value, answer)
        assert fragment in answer.message, (name, answer.message)
        for shown in _renderings(refs[name]):
            assert shown not in answer.message, f"{name}: the message shows {shown!r}"
        if name in ex.QUESTIONS:  # no multiple-choice message names the right option
            q = ex.QUESTIONS[name]
            for letter in _teacher_keys().LETTERS[name]:
                assert f"({letter})" not in answer.message
                assert q.options[letter] not in answer.message


def test_the_package_holds_fingerprints_not_answers(refs):
    """No file of the installed package holds an answer; the shipped keys are today's."""
    pkg = ROOT / "adaptivebook"
    text = "\n".join(p.read_text(encoding="utf-8") for p in pkg.rglob("*.py"))
    keys = (pkg / "apps" / "answer_keys.py").read_text(encoding="utf-8")
    # the cell widths are functions of the tolerances only (log1p(rtol / 8), atol / 8)
    widths = re.sub(r"'w': [0-9.e-]+", "'w': W", keys)
    for name, value in refs.items():
        if isinstance(value, (set, bool)) or isinstance(value, sp.Basic):
            continue
        for shown in _renderings(value):
            if len(shown) >= 6:  # 6+ characters of a reference number: never in the keys
                assert shown not in widths, f"{name}: the answer keys show {shown!r}"
    for name in ("W1", "zeta1", "alpha1", "w2"):  # no symbolic answer in any module
        forms = {str(refs[name]), str(sp.expand(refs[name]))}
        assert not [f for f in forms if len(f) >= 12 and f in text], name
    assert not any(hasattr(q, "correct") for q in ex.QUESTIONS.values())
    assert not [n for n in dir(ex) if n.startswith("_ref_")], "a reference function is back"
    assert "'w': W" in widths and re.findall(r"'[0-9a-f]{16}'", widths)
    assert _teacher_keys().text() == keys, "run teacher/answer_keys.py: the fingerprints are stale"


@pytest.mark.parametrize("rtol, ref", [(1e-3, 0.0515824937), (1e-4, 0.81000077), (0.02, -3.0047),
                                       (1e-3, 3.6560595e19)])
def test_a_fingerprint_accepts_inside_its_tolerance_and_never_outside(rtol, ref):
    key = ex.number_key("t", ref, rtol)
    inside = ref * np.linspace(1 - 0.87 * rtol, 1 + 0.87 * rtol, 201)   # within 7/8 of rtol
    assert all(ex._number_problem(v, key, "h") is None for v in inside)
    outside = ref * np.concatenate([np.linspace(1 - 3 * rtol, 1 - 1.0001 * rtol, 50),
                                    np.linspace(1 + 1.0001 * rtol, 1 + 3 * rtol, 50)])
    assert not [v for v in outside if ex._number_problem(v, key, "h") is None]


# ----------------------------------------------------------------------------- running them


def test_student_copy_runs_top_to_bottom_with_every_answer_blank(student):
    nb = _execute(nbformat.from_dict(student))
    for n, (cid, checker) in enumerate((("ex1-check", 1), ("ex2-check", 2), ("ex3-check", 3),
                                        ("ex4-check", 4)), start=1):
        got = _statuses(_text(_cell(nb, cid)))
        assert got == {name: "not answered" for _, name in ex.ANSWERS[checker]}, (n, got)
    final = _text(_cell(nb, "final-check"))
    assert _statuses(final) == {name: "not answered" for name in NAMES}
    assert "0 correct, 0 wrong, 20 not answered yet (of 20)" in final


def test_student_copy_with_some_answers_reports_each(teacher, student):
    """Exercise 1 solved, one wrong answer in Exercise 4, the rest left blank: no NameError."""
    nb = nbformat.from_dict(student)
    _cell(nb, "ex1-solution").source = _cell(teacher, "ex1-solution").source
    _cell(nb, "ex4-solution").source += "\nlambda_is = 'a'  # a wrong answer"
    nb = _execute(nb)
    want = {name: "not answered" for name in NAMES}
    want.update({name: "correct" for _, name in ex.ANSWERS[1]}, lambda_is="wrong")
    assert _statuses(_text(_cell(nb, "final-check"))) == want
    assert _statuses(_text(_cell(nb, "ex4-check"))) == {"rates": "not answered",
                                                       "lambda_is": "wrong"}


@pytest.mark.slow
def test_teacher_copy_passes_every_check(teacher):
    nb = _execute(nbformat.from_dict(teacher))
    final = _text(_cell(nb, "final-check"))
    assert _statuses(final) == {name: "correct" for name in NAMES}
    assert "20 correct, 0 wrong, 0 not answered yet (of 20)" in final


# ----------------------------------------------------------------------------- the command


def test_command_writes_and_checks_the_student_copy(tmp_path):
    from adaptivebook.apps.cli import main

    assert main(["exercises", "--student", str(tmp_path)]) == 0
    written = tmp_path / "09_exercises_student.ipynb"
    assert written.read_text(encoding="utf-8") == STUDENT.read_text(encoding="utf-8")
    assert main(["exercises", "--student", str(tmp_path), "--check"]) == 0
    written.write_text(written.read_text(encoding="utf-8").replace("None  # your answer",
                                                                   "42  # your answer"))
    assert main(["exercises", "--student", str(tmp_path), "--check"]) == 1


def test_student_copy_refuses_a_notebook_without_solutions_and_overwriting(tmp_path):
    plain = tmp_path / "plain.ipynb"
    nbformat.write(nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell("x = 1")]), plain)
    with pytest.raises(ValueError, match="no cell is tagged 'solution'"):
        ex.write_student_copy(tmp_path, plain)
    with pytest.raises(ValueError, match="would overwrite the teacher notebook"):
        ex.write_student_copy(TEACHER.parent, TEACHER, name=TEACHER.name)
