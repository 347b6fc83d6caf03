"""Solutions out of students' reach: the student site holds no solution, the teacher build does.

The teacher copy of notebook 09 (``teacher/09_exercises.ipynb``) lies outside
``notebooks/`` and outside ``docs/``. The default build (``mkdocs.yml``) is the
student site; ``mkdocs-teacher.yml`` adds ``teacher/`` on purpose. Both are
built here with ``--strict`` and every page is searched, as text (tags
stripped, entities decoded, whitespace collapsed, so syntax highlighting does
not hide a line), for the code lines of the solution cells. The teacher build
must contain them: that is what shows the search would find a leak.

Example
-------
Slow (two site builds)::

    python -m pytest -o addopts="" tests/test_teacher_build.py -q
"""

from __future__ import annotations

import html
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
pytest.importorskip("mkdocs")

ROOT = Path(__file__).resolve().parents[1]
TEACHER = ROOT / "teacher" / "09_exercises.ipynb"
STUDENT = ROOT / "notebooks" / "09_exercises_student.ipynb"


def _norm(text: str) -> str:
    return " ".join(text.split())


def solution_lines(min_len: int = 30) -> list[str]:
    """Distinctive code lines of the teacher copy's solution cells, in no student material."""
    teacher = nbformat.read(TEACHER, as_version=4)
    # what students get anyway: every notebook of notebooks/ (a generic line such as
    # "fig, ax = plt.subplots(...)" is no solution) and the docs pages
    shared = [c.source for path in sorted((ROOT / "notebooks").glob("*.ipynb"))
              for c in nbformat.read(path, as_version=4).cells]
    shared += [path.read_text(encoding="utf-8") for path in (ROOT / "docs").rglob("*.md")]
    student_text = _norm("\n".join(shared))
    lines = []
    for cell in teacher.cells:
        if cell.cell_type != "code" or "solution" not in cell.metadata.get("tags", []):
            continue
        for line in cell.source.splitlines():
            s = _norm(line.split("  #")[0])
            if len(s) >= min_len and not s.startswith("#") and s not in student_text:
                lines.append(s)
    return lines


def _build(config: str, site: Path) -> str:
    cmd = [sys.executable, "-m", "mkdocs", "build", "--strict", "--clean",
           "--config-file", str(ROOT / config), "--site-dir", str(site)]
    # the stored 1x figures: what this test reads is the solution cells, and a re-run of
    # every notebook for the 2x figures (test_docs_site checks those) would double CI's work
    env = dict(os.environ, NO_MKDOCS_2_WARNING="1", ADAPTIVEBOOK_SITE_FIGURES="stored")
    proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=900)
    log = proc.stdout + proc.stderr
    assert proc.returncode == 0, f"mkdocs build --strict -f {config} failed:\n{log[-4000:]}"
    return log


def _site_text(site: Path) -> str:
    """Every page and data file of a built site as plain text."""
    parts = []
    for path in site.rglob("*"):
        if path.suffix in (".html", ".json", ".js", ".ipynb", ".md", ".txt") and path.is_file():
            raw = path.read_text(encoding="utf-8", errors="replace")
            if path.suffix == ".html":
                raw = html.unescape(re.sub(r"<[^>]+>", "", raw))
            parts.append(raw.replace("\\n", "\n").replace('\\"', '"'))
    return _norm("\n".join(parts))


@pytest.fixture(scope="module")
def sites(tmp_path_factory, built_site):
    """The text of the student site (the suite's one build of ``mkdocs.yml``) and the teacher's."""
    teacher = tmp_path_factory.mktemp("teacher")
    _build("mkdocs-teacher.yml", teacher)
    return {"student": _site_text(built_site[0]), "teacher": _site_text(teacher)}


def test_the_teacher_copy_has_solution_code_to_look_for():
    lines = solution_lines()
    assert len(lines) >= 10, (
        f"expected at least 10 distinctive solution lines in {TEACHER.name}, found {len(lines)}: "
        "the leak search below would have nothing to find")


@pytest.mark.slow
def test_student_site_holds_no_solution(sites):
    leaked = [line for line in solution_lines() if line in sites["student"]]
    assert not leaked, (
        f"expected no solution code on the student site (mkdocs.yml), found {len(leaked)} "
        f"lines, e.g. {leaked[:3]}: the teacher copy is reachable by students")


@pytest.mark.slow
def test_teacher_build_holds_the_solutions(sites):
    lines = solution_lines()
    found = [line for line in lines if line in sites["teacher"]]
    assert len(found) >= 0.8 * len(lines), (
        f"expected the teacher build (mkdocs-teacher.yml) to show the solution code, found "
        f"{len(found)} of {len(lines)} lines: the leak search of the student site is blind")
    assert "Keys of the" in sites["teacher"] and "Keys of the" not in sites["student"], (
        "expected the keys of the try-this prompts on the teacher build only")


def test_the_teacher_copy_runs_under_nbval():
    """The README's test command executes the teacher copy: pytest collects ``teacher/`` (nbval).

    Its cell "final-assert" asserts that every worked solution is marked correct by the checks the
    students' answers go through, so a solution that drifts from its check fails the suite.
    """
    import tomllib

    ini = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    ini = ini["tool"]["pytest"]["ini_options"]
    assert "teacher" in ini["testpaths"], (
        f"expected teacher/ among pytest's testpaths, found {ini['testpaths']}: the teacher copy "
        "of the exercises would not run under nbval")
    assert "--nbval-lax" in ini["addopts"], (
        f"expected --nbval-lax in pytest's addopts, found {ini['addopts']!r}: no notebook "
        "would run")
    cells = nbformat.read(TEACHER, as_version=4).cells
    final = [c for c in cells if c.get("id") == "final-assert"]
    assert len(final) == 1 and "assert report.all_correct" in final[0].source, (
        "expected the teacher copy to hold one cell 'final-assert' asserting that every "
        f"solution is correct, found {[c.source for c in final]}")
