"""The layout shows the architecture: floors that import only downwards, no cycle, no
private name taken across modules, the 0.2 names still importing, no shadowed submodule."""

from __future__ import annotations

import ast
import importlib
import pickle
from pathlib import Path

import pytest

import adaptivebook as ab

PKG = Path(ab.__file__).parent
#: the floors, bottom first; a module may import from its own floor or one before it
FLOORS = ["core", "model", "synthesis", "integration", "loop", "laws", "sim", "evaluation",
          "apps"]


def _modules():
    for path in sorted(PKG.rglob("*.py")):
        rel = path.relative_to(PKG)
        if len(rel.parts) == 2:
            yield rel.parts[0], path


def _imports(path: Path):
    """(target module, names) of every relative import in ``path`` (functions' too)."""
    here = ["adaptivebook", *path.relative_to(PKG).with_suffix("").parts]
    if here[-1] == "__init__":
        here = here[:-1] + ["__init__"]
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.level:
            base = here[:len(here) - node.level]
            target = base + (node.module.split(".") if node.module else [])
            names = [a.name for a in node.names]
            if not node.module:  # from .. import a, b: each name is a module
                for n in names:
                    yield ".".join(target + [n]), []
            else:
                yield ".".join(target), names


def test_every_module_sits_in_a_floor():
    shims = {f"{old}.py" for old in ab.MOVED}  # the 0.2.0 module names, three lines each
    loose = [p.name for p in PKG.glob("*.py")
             if p.name not in ("__init__.py", "__main__.py") and p.name not in shims]
    assert not loose, f"modules outside the floor folders: {loose}"
    for name in shims - {"simulate.py"}:
        code = [ln for ln in (PKG / name).read_text().splitlines()
                if ln.strip() and not ln.startswith(('"""', "old pickles"))]
        assert len(code) == 3, f"{name} is a shim: an import and a sys.modules entry only"
    floors = sorted(p.name for p in PKG.iterdir() if p.is_dir() and (p / "__init__.py").exists())
    assert floors == sorted(FLOORS), f"floor folders {floors}, expected {sorted(FLOORS)}"


@pytest.mark.parametrize("floor,path", list(_modules()), ids=lambda v: str(v))
def test_a_floor_imports_only_from_floors_below_it(floor, path):
    mine = FLOORS.index(floor)
    up = []
    for target, _ in _imports(path):
        parts = target.split(".")
        if len(parts) >= 2 and parts[1] in FLOORS and FLOORS.index(parts[1]) > mine:
            up.append(target)
    assert not up, f"{path.relative_to(PKG)} (floor {floor}) imports from above: {up}"


def test_no_private_name_is_imported_across_modules():
    taken = []
    for _, path in _modules():
        for target, names in _imports(path):
            taken += [f"{path.relative_to(PKG)}: {target}.{n}" for n in names
                      if n.startswith("_") and not n.startswith("__")]
    assert not taken, f"private names imported across modules: {taken}"


def test_no_private_attribute_of_another_module_is_used():
    """``from ..core import validation as _validation`` then ``_validation._x``: also private."""
    taken = []
    for _, path in _modules():
        tree = ast.parse(path.read_text())
        here = ["adaptivebook", *path.relative_to(PKG).with_suffix("").parts]
        aliases = {}
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.level:
                base = here[:len(here) - node.level] + (node.module.split(".")
                                                        if node.module else [])
                for a in node.names:
                    target = PKG.joinpath(*base[1:], a.name + ".py")
                    if target.is_file():
                        aliases[a.asname or a.name] = ".".join(base + [a.name])
        for node in ast.walk(tree):
            if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
                    and node.value.id in aliases and node.attr.startswith("_")
                    and not node.attr.startswith("__")):
                taken.append(f"{path.relative_to(PKG)}:{node.lineno}: "
                             f"{aliases[node.value.id]}.{node.attr}")
    assert not taken, f"private attributes of other modules used: {taken}"


def test_no_import_cycle_between_modules():
    graph = {}
    for _, path in _modules():
        name = "adaptivebook." + ".".join(path.relative_to(PKG).with_suffix("").parts)
        name = name.removesuffix(".__init__")
        graph[name] = {t for t, _ in _imports(path) if t != name}
    state, cycle = {}, []

    def visit(node, stack):
        state[node] = 1
        for nxt in graph.get(node, ()):
            if nxt not in graph:
                continue
            if state.get(nxt) == 1:
                cycle.append(stack[stack.index(nxt):] + [nxt])
            elif not state.get(nxt):
                visit(nxt, stack + [nxt])
        state[node] = 2

    for node in graph:
        if not state.get(node):
            visit(node, [node])
    # a floor package's __init__ is imported with its modules: only module-level cycles count
    real = [c for c in cycle if not any(n.count(".") == 1 for n in c)]
    assert not real, f"import cycles: {real}"


@pytest.mark.parametrize("old", sorted(ab.MOVED))
def test_the_flat_names_of_0_2_import_the_same_module(old):
    """Every module of 0.2.0 imports as the module at its new place; ``adaptivebook.simulate``
    (the package attribute is the function) refuses, naming the new path."""
    import sys

    new = importlib.import_module(f"adaptivebook.{ab.MOVED[old]}")
    if old == "simulate":
        sys.modules.pop("adaptivebook.simulate", None)
        with pytest.raises(ImportError, match="adaptivebook.sim.simulator"):
            importlib.import_module("adaptivebook.simulate")
        assert callable(ab.simulate) and ab.simulate is new.simulate
        return
    assert importlib.import_module(f"adaptivebook.{old}") is new
    assert getattr(ab, old) is new
    assert new.__spec__.name == f"adaptivebook.{ab.MOVED[old]}"


def test_only_released_names_are_kept():
    """0.2.0 had these 14 modules (git ls-tree of its commit): the table keeps exactly them."""
    assert set(ab.MOVED) == {"analysis", "cli", "controllers", "design", "engine", "exercises",
                             "figures", "nussbaum", "paper", "signals", "simulate", "studies",
                             "systems", "validation"}


def test_submodules_are_not_shadowed_by_functions():
    import types
    for floor in FLOORS:
        pkg = importlib.import_module(f"adaptivebook.{floor}")
        for path in (PKG / floor).glob("*.py"):
            if path.stem == "__init__":
                continue
            mod = importlib.import_module(f"adaptivebook.{floor}.{path.stem}")
            attr = getattr(pkg, path.stem, mod)
            assert isinstance(attr, types.ModuleType), (
                f"adaptivebook.{floor}.{path.stem} is shadowed by {attr!r}")


def test_a_pickle_of_0_2_names_loads():
    """A class pickled under its 0.2 module path still loads (old pickles keep working)."""
    payload = pickle.dumps(ab.signals.Constant(2.0), protocol=0)  # names as text lines
    old = payload.replace(b"adaptivebook.model.signals", b"adaptivebook.signals")
    assert old != payload
    assert pickle.loads(old).value(0.0) == 2.0


# ----------------------------------------------------------------------------- the law contract
def _law_words() -> set:
    from adaptivebook.laws.registry import LAWS

    return set(LAWS) | {"theorem1", "theorem2", "example_a", "example_b", "example_c",
                        "exact", "nussbaum", "practical", "practical_nussbaum", "regulation",
                        "tracking", "mrac", "asymptotic", "model", "sines"}


def _strings(node) -> set:
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        return {node.value}
    if isinstance(node, (ast.Tuple, ast.List, ast.Set)):
        return set().union(*(_strings(e) for e in node.elts)) if node.elts else set()
    return set()


def kind_comparisons(path: Path) -> list:
    """Comparisons against a law's or loop's kind string or a law's label (another
    vocabulary's kinds, a block's or a lab parameter's, are not the law's)."""
    words, found = _law_words(), []
    for node in ast.walk(ast.parse(path.read_text())):
        if not isinstance(node, ast.Compare):
            continue
        sides = [node.left, *node.comparators]
        strings = set().union(*(_strings(s) for s in sides))
        if strings & words:  # a law's or loop's kind, or a law's label
            found.append(f"{path.relative_to(PKG)}:{node.lineno}: {ast.unparse(node)}")
    return found


def test_no_module_outside_laws_compares_a_kind_or_a_label():
    """Code outside laws/ asks the law (its contract), it never switches on what it is
    called (issue 25: 55 kind comparisons in 6 modules, 22 outside laws/, and 12 label
    comparisons in studies)."""
    found = [hit for floor, path in _modules() if floor != "laws"
             for hit in kind_comparisons(path)]
    assert not found, "\n".join(found)


def test_the_kind_scan_finds_what_it_must(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text("def f(law, info, res):\n"
                   "    a = law.kind == 'theorem1'\n"
                   "    b = info.get('kind') in ('tracking', 'y')\n"
                   "    c = res.controller == 'Theorem2'\n"
                   "    d = arr.dtype.kind == 'O'\n"
                   "    e = spec.kind == 'choice'\n")
    global PKG
    old, PKG = PKG, tmp_path
    try:
        hits = kind_comparisons(bad)
    finally:
        PKG = old
    assert [h.split(":")[1] for h in hits] == ["2", "3", "4"]


def test_core_holds_no_law_limits():
    """core/ holds no law's rules (the Section III rules live with the law; core's own
    examples may still build a controller)."""
    text = " ".join(p.read_text() for p in (PKG / "core").glob("*.py"))
    for name in ("SECTION3_RULES", "check_section3", '"example_a"', '"theorem1"',
                 '"theorem2"'):
        assert name not in text, name
