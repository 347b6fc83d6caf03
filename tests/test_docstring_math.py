"""Docstring formulas are typeset as math, not shown as code (issue 20).

The API pages (mkdocstrings, docs/reference/) render the package's public
docstrings; ``:math:`...` `` becomes ``$...$`` there and MathJax typesets it
(docs/_hooks/griffe_rst.py), while a double-backtick span stays code. This
test scans, without importing anything, every public docstring the pages can
show (module, public classes, functions, methods and ``__init__``, documented
module and class attributes; names starting with ``_`` are left out, as the
pages filter ``!^_``) for code spans that look like formulas in the paper's
notation. Each one found is listed as ``file:line: ``span```.

The heuristic, on the text of one span (line breaks folded to spaces, quoted
strings blanked, placeholders like ``<prefix>`` read as a name):

1. never Python here, so a formula: ``^`` (a power or a transpose, never
   xor in these docstrings), ``sgn(``, ``ln``, ``int_0``, ``sum_j``, ``sup_t``,
   ``d/dt``;
2. Python, so code: it parses (``ast.parse``, also as a call's arguments, so
   ``offset=+2`` and ``nussbaum=`` parse) and every name in it is a name a
   user types (a public definition, any function parameter, an attribute, a
   signal or parameter key written as a string, a builtin, ``np``/``ct``/
   ``ab``...), unless it is written in the paper's notation: a paper symbol
   at a time (``theta(t)``, ``b(t)``, ``xi(0)``, ``V(0)``) or a relation on a
   Greek symbol that is no function's parameter. A relation on a parameter
   (``delta >= 0``, ``mu_max >= 1``) states what the user passes: code;
3. otherwise (not Python): a path (``notebooks/09_exercises.ipynb``) or the
   layout of a vector (``(z, kappa, tau_n)``) is code; a prime (``x'``), an
   absolute value ``|x|``, a paper symbol at a time, a math name (a Greek
   letter, possibly with a subscript or ``_hat``, or a subscripted symbol
   such as ``x_i``, ``k_1``, ``y_r``) next to an operator or a second math
   name, or a relation (``x = M z``, ``->``) is a formula.

A lone name (``kappa``, ``mu``, ``rho_hat``) is never flagged: those are
also the controllers' signal and state names. The heuristic misses
relations over names that are also parameters (``x = 0``, ``xi >= 0``):
those were converted by reading.

So ``b(t) = -2 + 0.2 sgn(sin 3t) cos t`` and ``Delta_b * rho_hat >= 0`` are
formulas, while ``nussbaum=``, ``offset=+2``, ``backend="sundials"`` and
``yr_d1`` are Python. ALLOWED lists the few spans that must stay code
although they look like math (with the reason); PENDING lists modules
another branch is rewriting (converted when that work lands: the test fails
as soon as a PENDING module has nothing left to convert, so the list only
shrinks).
"""

from __future__ import annotations

import ast
import builtins
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "adaptivebook"

#: (module path relative to the repository, span text) -> why it stays code.
ALLOWED: dict[tuple[str, str], str] = {
    ("adaptivebook/model/blocks.py", "v -> u"):
        "the signals column of the blocks table: input and output signal names, not a map",
    ("adaptivebook/model/blocks.py", "x_i -> x_i"):
        "the same column: the sensor block's signals keep the plant's state names",
}

#: Modules that another developer is changing in parallel; their spans are
#: converted when that work is merged (issue 20).
PENDING: set[str] = set()  # all converted (mrac, studies, sundials, backends, simulator)

ALIASES = {"np", "ct", "sp", "ab", "plt", "pd", "math", "casadi", "ca", "self", "cls"}

GREEK = ("alpha beta gamma delta epsilon zeta eta theta iota kappa lambda lam mu nu xi "
         "pi rho sigma tau upsilon phi chi psi omega").split()
_GREEK = "|".join(sorted({*GREEK, *(g.capitalize() for g in GREEK)}, key=len, reverse=True))
# a math name: a Greek letter or a symbol with a subscript, possibly hatted/barred
_MATH_NAME = re.compile(
    rf"(?<!\w)(?<![^.]\.)(?:(?:{_GREEK})(?:_?\w*)?|[A-Za-z](?:_(?:\{{[^}}]*\}}|\w+)))(?![\w])"
    rf"|(?<!\w)(?<![^.]\.)(?:{_GREEK})(?![\w])")
_OPERATOR = re.compile(r"(?:[=<>+*/|-]|->|\.\.)")  # ``..``: x_1..x_n
# never Python in this package's docstrings (``^`` is a power or a transpose, not xor)
_NEVER_PYTHON = [
    (re.compile(r"\^"), "^"),
    (re.compile(r"\bsgn\s*\("), "sgn("),
    (re.compile(r"\bln\b"), "ln"),
    (re.compile(r"\b(?:int|sum|sup)_(?:\{|\w\b)"), "int_/sum_/sup_"),
    (re.compile(r"\bd/d\w"), "d/dt"),
]
# math when the span is not Python anyway
_NOT_PYTHON = [
    (re.compile(r"(?<=[\w)\]])'"), "prime"),
    (re.compile(r"\|[^|]+\|"), "|...|"),  # an absolute value or norm
]
_RELATION = re.compile(r"(?:<=|>=|->|[=<>~])")
# theta(t), b(t), xi(0), V(0), r(t): a signal of the paper at a time
_PAPER_CALL = re.compile(rf"(?<![\w.])(?:(?:{_GREEK})(?:_\w+)?|[bxyruVNDdensz](?:_\w+)?)"
                         r"\((?:t|0|s|T[+-]?)\)")
# ``[z (n), kappa, tau_n (q)]``: the layout of a vector (names and sizes), not a formula
_LAYOUT = re.compile(r"[\[(]?\s*\w+(?:\s*\([^()]*\))?(?:\s*,\s*(?:\w+(?:\s*\([^()]*\))?|\.\.\.))+"
                     r"\s*[\])]?")
_SPAN = re.compile(r"(?<![`:\w])``(?!`)(.+?)(?<!`)``(?!`)", re.DOTALL)


def _api_names() -> set[str]:
    """The names a user types: the package's public definitions, every parameter of a
    function, attribute names, signal and parameter keys (identifier strings), builtins.

    Local variables are not included (``xi = ...`` inside a function does not make
    ``xi(0) >= 0`` Python).
    """
    names = set(dir(builtins)) | ALIASES | {"True", "False", "None", "inf", "nan"}
    for path in PACKAGE.rglob("*.py"):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        names.add(path.stem)
        for node in ast.walk(tree):
            if isinstance(node, ast.Attribute):
                names.add(node.attr)
            elif isinstance(node, ast.arg):
                names.add(node.arg)
            elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                names.add(node.name)
            elif isinstance(node, ast.keyword) and node.arg:
                names.add(node.arg)
            elif isinstance(node, ast.alias):
                names.add((node.asname or node.name).split(".")[0])
            elif isinstance(node, ast.Constant) and isinstance(node.value, str):
                if node.value.isidentifier() and len(node.value) < 40:
                    names.add(node.value)
        for node in [*tree.body, *(b for c in tree.body if isinstance(c, ast.ClassDef)
                                   for b in c.body)]:
            for target in (node.targets if isinstance(node, ast.Assign) else
                           [node.target] if isinstance(node, ast.AnnAssign) else []):
                if isinstance(target, ast.Name):
                    names.add(target.id)
    return names


def _parameters() -> set[str]:
    """Every parameter name of a function of the package (``delta``, ``lam``, ``mu_max``)."""
    out = set()
    for path in PACKAGE.rglob("*.py"):
        out |= {n.arg for n in ast.walk(ast.parse(path.read_text(encoding="utf-8")))
                if isinstance(n, ast.arg)}
    return out


def _parse(text: str):
    """The AST of ``text`` as Python (``nussbaum=``: a keyword to fill), or None."""
    for candidate in (text, f"f({text}0)" if text.endswith("=") else f"f({text})"):
        try:
            return ast.parse(candidate)
        except SyntaxError:
            continue
    return None


def _strings_blanked(span: str) -> str:
    """``span`` with quoted strings blanked (math markers in them are text) and
    placeholders such as ``<prefix>`` made a name."""
    span = re.sub(r'"[^"]*"|(?<![\w)\]])\'[^\']*\'', '""', span)
    return re.sub(r"<\w+>", "X", span)


def _path(text: str) -> bool:
    """``notebooks/09_exercises.ipynb``, ``~/.cache``: a path, not a quotient (``349.9/lambda``)."""
    parts = text.split("/")
    return (len(parts) > 1 and all(re.fullmatch(r"[\w.~<>-]*", p) for p in parts)
            and not re.fullmatch(r"[\d.]+", parts[0]) and not any(p in GREEK for p in parts))


def _greek(name: str) -> bool:
    """A Greek letter's name (``theta``, ``Gamma``, ``rho_hat``), not a CONSTANT."""
    return not name.isupper() and name.split("_")[0].lower() in GREEK


def looks_like_formula(span: str, names: set[str], params: set[str]) -> str | None:
    """Why ``span`` is a formula to typeset (a short reason), or None (code)."""
    text = " ".join(span.split())
    bare = _strings_blanked(text)
    if not bare.strip(" \"'") or _path(text):
        return None  # nothing left, or a path
    for rx, why in _NEVER_PYTHON:
        if rx.search(bare):
            return why
    tree = _parse(bare)
    used = {n.id for n in ast.walk(tree) if isinstance(n, ast.Name)} - {"f"} if tree else set()
    if tree is not None and used <= names:
        # Python over the API's names, unless it is written in the paper's notation
        if _PAPER_CALL.search(bare):
            return "a function of time"
        greek = sorted(n for n in used if _greek(n) and n not in params)
        if greek and _OPERATOR.search(bare):
            return f"the symbol {greek[0]!r} in a formula"
        return None
    if _LAYOUT.fullmatch(bare):  # a list of named parts, e.g. ``(z, kappa, tau_n)``
        return None
    for rx, why in _NOT_PYTHON:
        if rx.search(bare):
            return why
    if _PAPER_CALL.search(bare):
        return "a function of time"
    math = [m.group(0) for m in _MATH_NAME.finditer(bare)]
    if math and (_OPERATOR.search(bare) or _PAPER_CALL.search(bare) or len(math) >= 2):
        return f"math name {math[0]!r}"
    if tree is None and _RELATION.search(bare) and re.search(r"[A-Za-z]", bare):
        return "a relation"
    return None


def _docstrings(path: Path):
    """(line, text) of every public docstring of a module (the ones the API pages show)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))

    def doc_of(node):
        body = getattr(node, "body", [])
        if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant) \
                and isinstance(body[0].value.value, str):
            yield body[0].value.lineno, body[0].value.value

    def attribute_docs(body):
        for prev, node in zip(body, body[1:]):
            if isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant) \
                    and isinstance(node.value.value, str):
                targets = (prev.targets if isinstance(prev, ast.Assign) else
                           [prev.target] if isinstance(prev, ast.AnnAssign) else [])
                if any(isinstance(t, ast.Name) and not t.id.startswith("_") for t in targets):
                    yield node.value.lineno, node.value.value

    def walk(body):
        yield from attribute_docs(body)
        for node in body:
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                if node.name.startswith("_") and node.name != "__init__":
                    continue
                yield from doc_of(node)
                if isinstance(node, ast.ClassDef):
                    yield from walk(node.body)

    yield from doc_of(tree)
    yield from walk(tree.body)


def formula_spans(paths=None) -> list[tuple[str, int, str, str]]:
    """(module, line, span, reason) for every formula-like code span in public docstrings."""
    names, params = _api_names(), _parameters()
    found = []
    for path in sorted(paths or PACKAGE.rglob("*.py")):
        rel = path.relative_to(ROOT).as_posix()
        for line, doc in _docstrings(path):
            for m in _SPAN.finditer(doc):
                span = m.group(1)
                why = looks_like_formula(span, names, params)
                if why and (rel, " ".join(span.split())) not in ALLOWED:
                    found.append((rel, line + doc.count("\n", 0, m.start()), span, why))
    return found


def test_the_heuristic():
    names, params = _api_names(), _parameters()
    formulas = ["b(t) = -2 + 0.2 sgn(sin 3t) cos t", "x' = u + a x^2",
                "N(xi) = sin(xi) exp(xi^2)", "Delta_b * rho_hat >= 0", "phi_i(0) = 0",
                "Y_r(s) = omega^(n+1) / (s + omega)^(n+1) R(s)", "e^(-lambda t)",
                "lambda > 0", "k_1..k_n > 0", "int_0^t y", "x_1..x_i", "349.9/lambda",
                "theta(t)", "xi(0) >= 0", "|z| <= d0", "mu^2", "x = M z"]
    python = ["nussbaum=", "offset=+2", 'backend="sundials"', "allow_non_enhanced=True",
              "yr_d1", "params=", "controller.params[...] = ...", "'ctrl_'",
              "ab.analysis.decay_rate", "x1**2*sin(x2) - 0.5*x2", "damping=False",
              "delta >= 0", "mu_max >= 1", "kappa", "(z, kappa, tau_n)", "func(t)",
              "notebooks/09_exercises.ipynb", "<prefix><name>", "yr, yr_d1, ..., yr_d<n>"]
    assert [f for f in formulas if not looks_like_formula(f, names, params)] == []
    assert [p for p in python if looks_like_formula(p, names, params)] == []


def test_docstring_formulas_are_typeset():
    found = formula_spans()
    pending = {rel for rel, *_ in found if rel in PENDING}
    todo = [f"{rel}:{line}: ``{' '.join(span.split())}`` ({why})"
            for rel, line, span, why in found if rel not in PENDING]
    assert not todo, (f"{len(todo)} code span(s) in docstrings look like formulas: write them "
                      "as :math:`...` (TeX; a raw docstring r\"\"\" for backslashes), or add "
                      "them to ALLOWED with the reason they must stay code:\n"
                      + "\n".join(todo))
    assert pending == PENDING, (f"nothing left to convert in {sorted(PENDING - pending)}: "
                                "take it off PENDING")


def test_allowlist_entries_still_exist():
    names, params = _api_names(), _parameters()
    for (rel, span), why in ALLOWED.items():
        assert why, f"{rel}: ``{span}`` is allowed without a reason"
        doc = "\n".join(d for _, d in _docstrings(ROOT / rel))
        spans = {" ".join(m.group(1).split()) for m in _SPAN.finditer(doc)}
        assert span in spans, f"{rel}: allowed span ``{span}`` is no longer there"
        assert looks_like_formula(span, names, params), \
            f"{rel}: ``{span}`` needs no allowlist entry"
