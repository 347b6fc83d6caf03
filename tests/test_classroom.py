"""The lab as a teacher runs it: the student bundle and the grader on planted submissions.

Planted: right (the teacher copy, handed in under a student's name), wrong answers, empty
(the student copy as handed out), broken (not JSON), code strings as answers, a renamed file
in a student's folder with a cell that raises, and a notebook that is not the exercises.

    python -m pytest -o addopts="" tests/test_classroom.py -q
"""

from __future__ import annotations

import csv
import json
import zipfile
from pathlib import Path

import pytest

from adaptivebook.apps import classroom
from adaptivebook.apps import exercises as ex

nbformat = pytest.importorskip("nbformat")
pytest.importorskip("nbclient")

ROOT = Path(__file__).resolve().parents[1]
TEACHER = ROOT / "teacher" / "09_exercises.ipynb"
STUDENT = ROOT / "notebooks" / "09_exercises_student.ipynb"
NAMES = [n for parts in ex.ANSWERS.values() for _, n in parts]

WRONG = {"W1": '"x1**2"', "zeta1": '"lam + delta"', "alpha1": '"-k1*x1"', "w2": '"x1"',
         "new_terms": '{"c"}', "refused_by": '"a"', "t_escape": "1.0", "growth": "2.0",
         "why_rho_hat": '"a"', "ratios": "{m: 1.0 for m in range(1, 7)}",
         "ratios_se": "{k: 1.0 for k in range(1, 5)}", "failing_condition": '"a"',
         "period_min_sc": "[0.0] * 9", "xi_stop_se": "1.0", "budget_stops": '"a"',
         "any_run_fails": "True", "lobe_b_neg": '"b"', "xmax_ratio": "1.0",
         "rates": "{0.3: 0.3, 0.6: 0.6, 1.2: 1.2}", "lambda_is": '"a"'}
CODE = {"alpha1": "\"__import__('os').system('touch PWNED')\"",
        "t_escape": "\"__import__('os').getpid()\""}


def _fill(nb, values: dict):
    """The student copy with the stubs' None replaced by ``values`` (source text)."""
    nb = nbformat.from_dict(json.loads(json.dumps(nb)))
    for c in nb.cells:
        for name in c.get("metadata", {}).get("adaptivebook", {}).get("answers", []):
            if name in values:
                c.source = c.source.replace(f"{name} = None", f"{name} = {values[name]}")
    return nb


@pytest.fixture(scope="module")
def graded(tmp_path_factory):
    sub = tmp_path_factory.mktemp("submitted")
    student = nbformat.read(str(STUDENT), as_version=4)
    (sub / "alice").mkdir()
    nbformat.write(nbformat.read(str(TEACHER), as_version=4),
                   str(sub / "alice" / "09_exercises_student.ipynb"))
    nbformat.write(_fill(student, WRONG), str(sub / "bob.ipynb"))
    (sub / "carol").mkdir()
    nbformat.write(student, str(sub / "carol" / "09_exercises_student.ipynb"))
    (sub / "dave.ipynb").write_text('{"cells": [ this is not json', encoding="utf-8")
    # erin: a renamed file, Exercise 4 right (the teacher's code), a cell that raises before it
    teacher = nbformat.read(str(TEACHER), as_version=4)
    sol4 = next(c for c in teacher.cells if "rates" in
                c.get("metadata", {}).get("adaptivebook", {}).get("answers", []))
    erin = _fill(student, {})
    i4 = next(i for i, c in enumerate(erin.cells)
              if "rates" in c.get("metadata", {}).get("adaptivebook", {}).get("answers", []))
    erin.cells[i4].source = sol4.source
    erin.cells.insert(i4, nbformat.v4.new_code_cell('raise RuntimeError("I broke this cell")'))
    (sub / "erin").mkdir()
    nbformat.write(erin, str(sub / "erin" / "Copy of exercises (1).ipynb"))
    nbformat.write(_fill(student, CODE), str(sub / "frank.ipynb"))
    nbformat.write(nbformat.read(str(ROOT / "notebooks" / "01_introduction.ipynb"),
                                 as_version=4), str(sub / "gina.ipynb"))
    out = tmp_path_factory.mktemp("graded")
    table = classroom.grade(sub, out, timeout=300)
    rows = {r["student"]: r for r in csv.DictReader(table.open(encoding="utf-8"))}
    return sub, out, rows


@pytest.mark.slow
def test_right_wrong_and_empty_submissions_get_their_scores(graded):
    _, out, rows = graded
    assert set(rows) == {"alice", "bob", "carol", "dave", "erin", "frank", "gina"}
    assert rows["alice"]["score"] == str(len(NAMES)) == rows["alice"]["max"], rows["alice"]
    assert rows["bob"]["score"] == "0" and all(rows["bob"][n] == "wrong" for n in NAMES)
    assert rows["carol"]["score"] == "0" and all(rows["carol"][n] == "not answered"
                                                 for n in NAMES)
    feedback = (out / "feedback" / "bob.md").read_text(encoding="utf-8")
    assert "Ex. 2.2 `t_escape`: wrong" in feedback and "not within the tolerance" in feedback


@pytest.mark.slow
def test_broken_renamed_and_foreign_files_are_said_not_crashed(graded):
    _, out, rows = graded
    assert rows["dave"]["status"] == "unreadable" and rows["dave"]["score"] == "0"
    assert "not a notebook" in rows["dave"]["why"]
    # the renamed file is found by its answer cells; the raising cell does not stop the rest
    assert rows["erin"]["file"] == "Copy of exercises (1).ipynb"
    n4 = len(ex.ANSWERS[4])  # the teacher's cell of Exercise 4 sets both of its answers
    assert rows["erin"]["rates"] == "correct" and rows["erin"]["score"] == str(n4), rows["erin"]
    assert "I broke this cell" in (out / "feedback" / "erin.md").read_text(encoding="utf-8")
    assert rows["gina"]["status"] == "not the exercises" and rows["gina"]["score"] == "0"


@pytest.mark.slow
def test_code_strings_are_refused_never_run(graded):
    sub, _, rows = graded
    assert rows["frank"]["alpha1"] == "wrong" and rows["frank"]["t_escape"] == "wrong"
    assert not list(sub.rglob("PWNED")) and not Path("PWNED").exists()


def test_handout_holds_the_student_material_and_no_teacher_file(tmp_path):
    out = classroom.handout(tmp_path / "bundle", wheel=False)
    names = sorted(p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file())
    assert "notebooks/09_exercises_student.ipynb" in names and "INSTALL.txt" in names
    assert not [n for n in names if n.startswith("teacher") or n.endswith("09_exercises.ipynb")]
    for p in (out / "notebooks").glob("*.ipynb"):
        nb = nbformat.read(str(p), as_version=4)
        assert not [c for c in nb.cells if "solution" in c.metadata.get("tags", [])], p.name
    manifest = (out / "MANIFEST.txt").read_text(encoding="utf-8")
    assert all(n in manifest for n in names if n != "MANIFEST.txt")
    with pytest.raises(classroom.ClassroomError, match="not empty"):
        classroom.handout(out, wheel=False)


def test_handout_refuses_a_notebook_with_solutions(tmp_path):
    root = tmp_path / "repo"
    (root / "notebooks").mkdir(parents=True)
    (root / "notebooks" / "09_exercises.ipynb").write_bytes(TEACHER.read_bytes())
    with pytest.raises(classroom.ClassroomError, match="solution"):
        classroom.handout(tmp_path / "out", root=root, wheel=False)


@pytest.mark.slow
def test_the_wheel_holds_fingerprints_and_no_teacher_material(tmp_path):
    out = classroom.handout(tmp_path / "bundle")
    whl = next(out.glob("adaptivebook-*.whl"))
    names = zipfile.ZipFile(whl).namelist()
    assert "adaptivebook/apps/answer_keys.py" in names
    assert not [n for n in names if n.startswith("teacher/") or n.endswith(".ipynb")]
    assert f'"./{whl.name}[lab]"' in (out / "INSTALL.txt").read_text(encoding="utf-8")
