"""List the public objects the API pages document that have no docstring of their own.

The API pages (docs/**/*.md) render objects with mkdocstrings' ``::: path``
directives; this script reads those directives and their ``members`` /
``filters`` options, loads the package statically with griffe (as
mkdocstrings does, nothing imported) and walks what each directive renders:
the object, and below it the members whose names pass the filters (default
``!^_``), not inherited, not imported unless public (in the module's
``__all__``), submodules left out (as the pages' options), with the site's
griffe extension (docs/_hooks/griffe_rst.py: no undocumented class attribute
on the pages). An object lacks a
docstring of its own when griffe finds none (or only whitespace): an
inherited docstring does not count (griffe does not inherit; the page shows
nothing). For a class, its own docstring or its ``__init__``'s (merged into
the class on the page).

Run from the repository root::

    python benchmarks/api_docstrings.py          # the objects without one
    python benchmarks/api_docstrings.py --all    # every documented object

tests/test_api_docstrings.py fails while the list is not empty.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DIRECTIVE = re.compile(r"^::: ([\w.]+)[ \t]*\n((?:[ \t]+.*\n|[ \t]*\n(?=[ \t]+\S))*)", re.MULTILINE)


def directives(docs: Path | None = None) -> list[tuple[str, dict]]:
    """Every ``::: path`` directive of the docs pages with its options (a YAML block)."""
    import yaml

    docs = ROOT / "docs" if docs is None else docs
    out = []
    for page in sorted(docs.rglob("*.md")):
        text = page.read_text(encoding="utf-8")
        for m in DIRECTIVE.finditer(text + "\n"):
            block = yaml.safe_load(m.group(2)) if m.group(2).strip() else None
            out.append((m.group(1), ((block or {}).get("options") or {})))
    return out


def _keep(name: str, filters: list[str]) -> bool:
    keep = True
    for f in filters:
        neg = f.startswith("!")
        if re.search(f[1:] if neg else f, name):
            keep = not neg
    return keep


def documented_objects(default_filters=("!^_",), package: str = "adaptivebook"):
    """[(path, griffe object)] of every object the API pages render, in page order."""
    import griffe

    # the site's griffe extension too: it drops class attributes without a docstring
    # from the pages (properties included), as mkdocstrings does when it builds them
    ext = griffe.load_extensions(str(ROOT / "docs/_hooks/griffe_rst.py") + ":RstToMarkdown")
    pkg = griffe.load(package, search_paths=[str(ROOT)], resolve_aliases=True,
                      resolve_external=False, extensions=ext)
    seen: dict[str, object] = {}

    def target(obj):
        return obj.final_target if obj.is_alias else obj

    def walk(obj, filters, members, root):
        t = target(obj)
        seen.setdefault(obj.path, t)
        if not (t.is_module or t.is_class):
            return
        for name, child in t.members.items():
            if child.is_alias:
                try:
                    child.final_target  # noqa: B018
                except Exception:  # an external object (numpy, control): not rendered
                    continue
            if root and members is not None and members is not True:
                if members is False or name not in members:
                    continue
            elif not _keep(name, filters):
                continue
            if getattr(child, "inherited", False):
                continue
            if target(child).is_module:
                continue  # show_submodules is off
            if not root or members is None:
                if child.is_alias and not child.is_public:
                    continue
            walk(child, filters, None, False)

    for path, opts in directives():
        if path.split(".")[0] != package:
            continue
        obj = pkg
        for part in path.split(".")[1:]:
            obj = obj.members[part]
        walk(obj, list(opts.get("filters", default_filters)), opts.get("members"), True)
    return list(seen.items())


def own_docstring(obj) -> str:
    """The object's own docstring (a class: its own, else its ``__init__``'s), or ''."""
    text = obj.docstring.value.strip() if obj.docstring else ""
    if not text and obj.is_class and "__init__" in obj.members:
        init = obj.members["__init__"]
        text = init.docstring.value.strip() if init.docstring else ""
    return text


def is_public(obj) -> bool:
    """No underscore, and in the module's ``__all__`` when it has one (a class member: its
    class public)."""
    if obj.name.startswith("_"):
        return False
    parent = obj.parent
    if parent is None:
        return True
    if parent.is_module:
        exports = parent.exports
        return exports is None or obj.name in [str(e) for e in exports]
    return is_public(parent)


def public_documented(package: str = "adaptivebook") -> list[tuple[str, object]]:
    """The documented objects that are public (:func:`is_public`)."""
    return [(path, obj) for path, obj in documented_objects(package=package) if is_public(obj)]


def without_docstring(package: str = "adaptivebook") -> list[str]:
    """Paths of the public documented objects without a docstring of their own."""
    return [path for path, obj in public_documented(package) if not own_docstring(obj)]


def main(argv: list[str]) -> int:
    every = documented_objects()
    objs = [(p, o) for p, o in every if is_public(o)]
    missing = [p for p, o in objs if not own_docstring(o)]
    print(f"{len(every)} documented objects, {len(objs)} of them public")
    for path, obj in objs:
        if "--all" in argv or path in missing:
            print(f"{obj.kind.value:9s} {path}" + ("  (no docstring)" if path in missing else ""))
    print(f"{len(objs)} public documented objects, {len(missing)} without a docstring of "
          "their own")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
