"""The lab as a teacher runs it: the student bundle, and grading a folder of submissions.

One concept: what goes to 30 students and what comes back.

*Hand-out.* :func:`handout` writes a folder a teacher can zip or copy to a
course page: ``notebooks/`` (the student notebooks, notebook 09 as its student
copy, no teacher material), a wheel of the package, ``INSTALL.txt`` with a
one-line install, and ``MANIFEST.txt`` (every file with its SHA-256). It
refuses to write a bundle that holds a cell tagged ``solution`` or a file of
``teacher/``.

*Grading.* :func:`grade` follows nbgrader's conventions: the answer cells of the
student copy carry nbgrader's metadata of autograded answer cells (``grade_id``,
``points``: one per answer), submissions come as ``SUBMITTED/<student>/*.ipynb``
(or loose ``SUBMITTED/<student>.ipynb``), and the result is a score table
(``grades.csv``) and one feedback file per student (``feedback/<student>.md``).
Each submission is executed in a fresh kernel, errors allowed (a broken cell
leaves its answers unset, the rest still counts), then the package's checkers
judge the answers (they hold fingerprints, not the answers). A file is
recognised by its answer cells, not by its name; an unreadable file, a
notebook without answer cells, or a kernel that dies gets a row that says so and
scores 0. The student's code runs with the teacher's rights, as in nbgrader:
grade in a throw-away account or container.

Both need Jupyter (``pip install "adaptivebook[lab]"``): ``nbformat``,
``nbclient`` and a ``python3`` kernel.

Examples
--------
>>> from adaptivebook.apps import classroom
>>> classroom.student_of("submitted/alice/09_exercises_student.ipynb", "submitted")
'alice'
"""

from __future__ import annotations

import csv
import hashlib
import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

__all__ = ["handout", "grade", "student_of", "add_parser", "run", "ClassroomError"]

ROOT = Path(__file__).resolve().parents[2]
MARK = "ADAPTIVEBOOK-GRADE "
#: the cell appended to a submission to collect and check its answers (runs in its kernel)
GRADER_CELL = f'''
import json as _json
from adaptivebook.apps import exercises as _ex
_names = [_n for _parts in _ex.ANSWERS.values() for _, _n in _parts]
_given = {{_n: globals().get(_n) for _n in _names}}
_report = _ex.check_all(**_given)
print({MARK!r} + _json.dumps([[a.exercise, a.name, a.status, a.message] for a in _report.answers]))
'''


class ClassroomError(Exception):
    """A problem with the hand-out's or the grader's folders, said in one line."""


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _has_solution(nb) -> bool:
    return any("solution" in c.get("metadata", {}).get("tags", []) for c in nb.cells)


def handout(out, root: Path | None = None, wheel: bool = True) -> Path:
    """Write the student bundle into ``out`` (a new or empty folder); returns its path.

    ``root`` is the repository (default: the one this package was installed
    from in editable mode). ``wheel=False`` leaves the wheel out (tests).
    """
    import nbformat

    root = Path(root) if root is not None else ROOT
    out = Path(out)
    if out.exists() and any(out.iterdir()):
        raise ClassroomError(f"{out} exists and is not empty: choose a new folder")
    src = root / "notebooks"
    if not src.is_dir():
        raise ClassroomError(f"no notebooks/ in {root}: run from the repository")
    (out / "notebooks").mkdir(parents=True, exist_ok=True)
    for nb_path in sorted(src.glob("*.ipynb")):
        nb = nbformat.read(str(nb_path), as_version=4)
        if _has_solution(nb):
            raise ClassroomError(f"{nb_path.name} holds a cell tagged 'solution': not handed out")
        shutil.copy2(nb_path, out / "notebooks" / nb_path.name)
    for extra in ("README.md",):
        if (root / extra).is_file():
            shutil.copy2(root / extra, out / extra)
    whl = None
    if wheel:
        # pip builds the wheel in an isolated environment with the build-system of pyproject.toml
        cmd = [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(out), str(root)]
        left = [root / "build", root / "adaptivebook.egg-info"]
        before = [p.exists() for p in left]
        done = subprocess.run(cmd, capture_output=True, text=True)
        for p, existed in zip(left, before):  # setuptools builds in the tree: leave it as it was
            if p.exists() and not existed:
                shutil.rmtree(p, ignore_errors=True)
        whl = next(iter(sorted(out.glob("adaptivebook-*.whl"))), None)
        if done.returncode or whl is None:
            raise ClassroomError("pip wheel failed: " + (done.stderr.strip().splitlines()
                                                          or ["no wheel written"])[-1])
        import zipfile

        names = zipfile.ZipFile(whl).namelist()
        leaked = [n for n in names if n.startswith("teacher/") or "09_exercises.ipynb" in n]
        if leaked:
            raise ClassroomError(f"the wheel holds teacher material: {leaked[:3]}")
    install = (f'python -m pip install "./{whl.name}[lab]"' if whl else
               'python -m pip install "adaptivebook[lab]"')
    (out / "INSTALL.txt").write_text(
        "Install (one line, in a fresh virtual environment, from this folder):\n\n"
        f"    {install}\n\n"
        "then: jupyter lab notebooks/\n"
        "(the [lab] extra adds JupyterLab and ipywidgets: the sliders of notebooks 05-07;\n"
        " notebook 08's Monte Carlo section also needs the [studies] extra: [lab,studies])\n",
        encoding="utf-8")
    files = sorted(p for p in out.rglob("*") if p.is_file() and p.name != "MANIFEST.txt")
    (out / "MANIFEST.txt").write_text(
        "".join(f"{_sha(p)}  {p.relative_to(out).as_posix()}\n" for p in files), encoding="utf-8")
    return out


def student_of(path, submitted) -> str:
    """The student a submission belongs to: its folder under ``submitted``, else its file stem.

    Examples
    --------
    >>> from adaptivebook.apps.classroom import student_of
    >>> student_of("in/bob.ipynb", "in"), student_of("in/erin/Copy of ex (1).ipynb", "in")
    ('bob', 'erin')
    """
    rel = Path(path).relative_to(Path(submitted))
    return rel.parts[0] if len(rel.parts) > 1 else rel.stem


def _answer_cells(nb) -> list:
    return [c for c in nb.cells if c.get("cell_type") == "code"
            and (c.get("metadata", {}).get("nbgrader", {}).get("grade")
                 or c.get("metadata", {}).get("adaptivebook", {}).get("answers"))]


def grade_one(path: Path, timeout: int = 600) -> dict:
    """Execute one submission and check its answers: a row of the score table, with feedback."""
    import nbformat
    from nbclient import NotebookClient

    from . import exercises as ex

    names = [n for parts in ex.ANSWERS.values() for _, n in parts]
    row = {"file": str(path), "status": "graded", "answers": {}, "why": "", "seconds": 0.0}
    t0 = time.perf_counter()
    try:
        nb = nbformat.read(str(path), as_version=4)
    except Exception as err:  # not JSON, not a notebook
        row.update(status="unreadable", why=f"not a notebook ({type(err).__name__}: "
                                            f"{str(err).splitlines()[0][:120]})")
        return row
    if not _answer_cells(nb):
        row.update(status="not the exercises", why="no answer cell of notebook 09 in this file")
        return row
    for cell in nb.cells:  # outputs a student left are not evidence
        if cell.get("cell_type") == "code":
            cell.outputs, cell.execution_count = [], None
    nb.cells.append(nbformat.v4.new_code_cell(GRADER_CELL))
    client = NotebookClient(nb, timeout=timeout, kernel_name="python3", allow_errors=True,
                            resources={"metadata": {"path": str(path.parent)}})
    try:
        client.execute()
    except Exception as err:  # the kernel died or a cell timed out
        row.update(status="not run", why=f"{type(err).__name__}: {str(err).splitlines()[0][:160]}")
    row["seconds"] = round(time.perf_counter() - t0, 1)
    errors = [f"cell {i}: {o.get('ename')}: {o.get('evalue', '')[:100]}"
              for i, c in enumerate(nb.cells) if c.get("cell_type") == "code"
              for o in c.get("outputs", []) if o.get("output_type") == "error"]
    row["errors"] = errors
    text = "".join(o.get("text", "") for o in nb.cells[-1].get("outputs", [])
                   if o.get("output_type") == "stream")
    line = next((ln for ln in text.splitlines() if ln.startswith(MARK)), None)
    if line is None:
        if row["status"] == "graded":
            row.update(status="not run", why="the answers could not be collected: "
                                             + (errors[-1] if errors else "no output"))
        return row
    for exercise, name, status, message in json.loads(line[len(MARK):]):
        row["answers"][name] = (exercise, status, message)
    missing = [n for n in names if n not in row["answers"]]
    for n in missing:
        row["answers"][n] = ("?", "not answered", "")
    return row


def _feedback(student: str, rows: list, names: list) -> str:
    lines = [f"# Feedback for {student}", ""]
    for row in rows:
        lines += [f"## {Path(row['file']).name}", "", f"status: {row['status']}"
                  + (f" ({row['why']})" if row["why"] else ""), ""]
        if row.get("errors"):
            lines += ["Cells that stopped with an error (their answers count as not answered):",
                      ""] + [f"- {e}" for e in row["errors"]] + [""]
        for n in names:
            if n in row["answers"]:
                ex_, status, msg = row["answers"][n]
                lines.append(f"- Ex. {ex_} `{n}`: {status}" + (f": {msg}" if msg else ""))
        lines.append("")
    return "\n".join(lines)


def grade(submitted, out, timeout: int = 600) -> Path:
    """Grade every ``*.ipynb`` under ``submitted`` into ``out``: ``grades.csv``, ``feedback/``.

    One point per correct answer (nbgrader's ``points`` of the answer cells). A
    student with several notebooks is graded on the best one (all are in the feedback).
    Returns the path of ``grades.csv``.
    """
    from . import exercises as ex

    submitted, out = Path(submitted), Path(out)
    if not submitted.is_dir():
        raise ClassroomError(f"{submitted} is not a folder of submissions")
    files = sorted(p for p in submitted.rglob("*.ipynb") if ".ipynb_checkpoints" not in p.parts)
    if not files:
        raise ClassroomError(f"no .ipynb under {submitted}")
    names = [n for parts in ex.ANSWERS.values() for _, n in parts]
    by_student: dict[str, list] = {}
    for f in files:
        by_student.setdefault(student_of(f, submitted), []).append(grade_one(f, timeout))
    (out / "feedback").mkdir(parents=True, exist_ok=True)
    table = out / "grades.csv"
    with table.open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(["student", "file", "status", "score", "max"] + names + ["why"])
        for student, rows in sorted(by_student.items()):
            def score(r):
                return sum(a[1] == "correct" for a in r["answers"].values())
            best = max(rows, key=score)
            w.writerow([student, Path(best["file"]).name, best["status"], score(best),
                        len(names)] + [best["answers"].get(n, ("", "-", ""))[1] for n in names]
                       + [best["why"]])
            (out / "feedback" / f"{student}.md").write_text(_feedback(student, rows, names),
                                                             encoding="utf-8")
    return table


# --------------------------------------------------------------------------- command line


def add_parser(subparsers) -> None:
    """Register ``adaptivebook lab handout|grade`` on an ``argparse`` subparsers object."""
    p = subparsers.add_parser("lab", help="the student bundle and grading of notebook 09",
                              description=__doc__.split("\n\n")[1])
    sub = p.add_subparsers(dest="lab_command", required=True)
    h = sub.add_parser("handout", help="write the student bundle into a new folder")
    h.add_argument("out", help="new or empty folder")
    h.add_argument("--no-wheel", action="store_true", help="leave the wheel out")
    g = sub.add_parser("grade", help="grade a folder of submissions")
    g.add_argument("submitted", help="SUBMITTED/<student>/*.ipynb or SUBMITTED/<student>.ipynb")
    g.add_argument("--out", default="graded", help="folder for grades.csv and feedback/")
    g.add_argument("--timeout", type=int, default=600, help="seconds per cell (default 600)")


def run(args) -> int:
    """Carry out ``adaptivebook lab ...`` for parsed ``args``; returns the exit code."""
    try:
        if args.lab_command == "handout":
            out = handout(args.out, wheel=not args.no_wheel)
            print(f"wrote the student bundle to {out} (see {out / 'INSTALL.txt'})")
        else:
            table = grade(args.submitted, args.out, timeout=args.timeout)
            print(table.read_text(encoding="utf-8"), end="")
            print(f"wrote {table} and {table.parent / 'feedback'}/")
    except (ClassroomError, ImportError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    return 0
