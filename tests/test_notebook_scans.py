"""Static scans of the notebooks: nothing false on screen, every check explains itself.

Two rules, read from the code cells' syntax trees (no notebook is executed):

* a printed line never states a comparison as literal text. In
  ``print(f"radius {r:.4f} <= delta = {d}")`` the ``<=`` is on screen even when
  ``r > d``; the sign must be computed (``ab.figures.relation(r, d)``) or the
  line rephrased in words ("min |b(t)| = ...", "above 1e5 for ...").
  Assertion messages are exempt: they are shown only when the assertion fails,
  i.e. when the comparison they state is the measured one.
* every ``assert`` has a message, and the message is text (a string or an
  f-string) saying what was expected, what was measured and what it means -
  never a bare number, name, tuple, list or dict.

Example
-------
::

    python -m pytest -o addopts="" tests/test_notebook_scans.py -q
"""

from __future__ import annotations

import ast
import pathlib
import re

import pytest

nbformat = pytest.importorskip("nbformat")

NOTEBOOKS = pathlib.Path(__file__).resolve().parents[1] / "notebooks"
#: the student notebooks, and the teacher copy of the exercises (it runs under nbval too)
PATHS = sorted(NOTEBOOKS.glob("*.ipynb")) + sorted((NOTEBOOKS.parent / "teacher").glob("*.ipynb"))
#: a comparison written as text: <=, >=, their Unicode forms, or a lone < or > between spaces
LITERAL_COMPARISON = re.compile(r"<=|>=|≤|≥|(?<=\s)[<>](?=\s)")
#: message node types that are text
TEXT = (ast.JoinedStr, ast.Constant, ast.BinOp)


def _cells(path):
    """(cell index, syntax tree) of every code cell, IPython magics and shell lines dropped."""
    nb = nbformat.read(path, as_version=4)
    for i, cell in enumerate(nb.cells):
        if cell.cell_type != "code":
            continue
        src = "\n".join("" if line.lstrip().startswith(("%", "!")) else line
                        for line in cell.source.splitlines())
        yield i, ast.parse(src)


def _literal_text(node) -> str:
    """The literal (non-computed) text of a string expression."""
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        return node.value
    if isinstance(node, ast.JoinedStr):
        return "".join(v.value for v in node.values if isinstance(v, ast.Constant))
    if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Add):
        return _literal_text(node.left) + _literal_text(node.right)
    return ""


def literal_comparisons(tree) -> list[tuple[int, str]]:
    """(line, literal text) of printed strings that state a comparison as text.

    Examples
    --------
    >>> literal_comparisons(ast.parse('print(f"r = {r} <= d = {d}")'))
    [(1, 'r =  <= d = ')]
    >>> literal_comparisons(ast.parse('print(f"r = {r} {rel(r, d)} d = {d}", runs["b > 0"])'))
    []
    """
    out = []
    for node in ast.walk(tree):
        if not (isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
                and node.func.id in ("print", "display", "Markdown", "HTML")):
            continue
        for arg in node.args:
            for sub in _printed(arg):
                text = _literal_text(sub)
                if text and LITERAL_COMPARISON.search(text):
                    out.append((sub.lineno, text))
                    break
    return out


def _printed(node):
    """The string expressions whose literal text reaches the screen (not keys, not arguments)."""
    if isinstance(node, (ast.Constant, ast.JoinedStr)):
        yield node
        if isinstance(node, ast.JoinedStr):   # f"{'a' if c else 'b'}" prints one of its branches
            for v in node.values:
                if isinstance(v, ast.FormattedValue):
                    yield from _printed(v.value)
    elif isinstance(node, ast.BinOp) and isinstance(node.op, ast.Add):
        yield from _printed(node.left)
        yield from _printed(node.right)
    elif isinstance(node, ast.IfExp):
        yield from _printed(node.body)
        yield from _printed(node.orelse)


def bare_assertions(tree) -> list[tuple[int, str]]:
    """(line, test) of assertions without a text message.

    Examples
    --------
    >>> src = "assert x < 1, (x, y)\\nassert y\\nassert z, f'expected z, got {z}'"
    >>> bare_assertions(ast.parse(src))
    [(1, 'x < 1'), (2, 'y')]
    """
    return [(n.lineno, ast.unparse(n.test)) for n in ast.walk(tree)
            if isinstance(n, ast.Assert) and not isinstance(n.msg, TEXT)]


@pytest.mark.parametrize("path", PATHS, ids=[p.stem for p in PATHS])
def test_no_literal_comparison_is_printed(path):
    """A printed comparison sign is computed, never literal text the numbers may contradict."""
    found = [(i, line, text) for i, tree in _cells(path)
             for line, text in literal_comparisons(tree)]
    assert not found, (
        f"{path.name}: printed text states a comparison literally (cell, line, text): {found}; "
        "compute the sign with ab.figures.relation(a, b) or say it in words")


@pytest.mark.parametrize("path", PATHS, ids=[p.stem for p in PATHS])
def test_every_assertion_explains_itself(path):
    """Each assert has a text message (expected, measured, meaning), not a bare value."""
    found = [(i, line, test) for i, tree in _cells(path) for line, test in bare_assertions(tree)]
    assert not found, (
        f"{path.name}: assertions without a text message (cell, line, test): {found}; say what was "
        "expected, what was measured and what it means")


def test_the_scans_can_fail():
    """The two scans flag what they must (so a green run means something)."""
    tree = ast.parse('print(f"radius {r:.4f} <= delta = {d}")\n'
                     'print("b > 0" + f": {x}", runs["b > 0"])\n'
                     'assert r <= d, (r, d)\n'
                     'assert ok\n'
                     'assert r <= d, f"expected radius <= delta, measured {r} > {d}"\n')
    assert [line for line, _ in literal_comparisons(tree)] == [1, 2]
    assert [line for line, _ in bare_assertions(tree)] == [3, 4]


@pytest.mark.parametrize("path", PATHS, ids=[p.stem for p in PATHS])
def test_figures_are_drawn_for_a_projector(path):
    """A notebook that draws sets the projector style (110 dpi, 14 pt) before its first figure."""
    cells = nbformat.read(path, as_version=4).cells
    drawn = [i for i, c in enumerate(cells) if c.cell_type == "code"
             and any("image/png" in o.get("data", {}) for o in c.get("outputs", []))]
    if not drawn:
        pytest.skip(f"{path.name} draws no figure")
    styled = [i for i, c in enumerate(cells) if c.cell_type == "code"
              and 'ab.figures.style("projector")' in c.source]
    assert styled and styled[0] < drawn[0], (
        f"{path.name}: expected ab.figures.style(\"projector\") before the first figure (cell "
        f"{drawn[0]}), found it in cells {styled}: the figures would be drawn at matplotlib's "
        "defaults (100 dpi, 10 pt), too small for a projector")
    inline = [i for i, c in enumerate(cells) if c.cell_type == "code"
              and "%matplotlib inline" in c.source.splitlines()]
    assert inline and inline[0] < drawn[0], (
        f"{path.name}: expected %matplotlib inline before the first figure (cell {drawn[0]}), "
        f"found it in cells {inline}: under MPLBACKEND=Agg (as in CI) the kernel would show no "
        "figure at all")
