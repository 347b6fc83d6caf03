"""Every public object the API pages document has a docstring of its own (issue 29).

benchmarks/api_docstrings.py reads the pages' ``::: path`` directives and walks,
with griffe and the site's own griffe extension, the objects mkdocstrings
renders (as the site shows them: tests/test_docs_site.py compares the two lists
on the built site). Public: no underscore, in the module's ``__all__`` when it
has one. An object whose page entry would be empty (no docstring, or only one
it inherits) fails here, listed by path.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
griffe = pytest.importorskip("griffe")  # the docs extra (mkdocstrings' loader)

import api_docstrings  # noqa: E402


def test_documented_public_objects_have_a_docstring_of_their_own():
    objs = api_docstrings.public_documented()
    missing = api_docstrings.without_docstring()
    print(f"{len(objs)} public documented objects, {len(missing)} without a docstring")
    assert len(objs) > 400, f"only {len(objs)} documented objects found (directives changed?)"
    assert not missing, (f"{len(missing)} public objects on the API pages without a docstring "
                         "of their own (a one-line summary each):\n" + "\n".join(missing))


def test_the_check_sees_a_missing_and_an_inherited_docstring(tmp_path):
    """A page's object without a docstring, and a method whose docstring is inherited, fail."""
    pkg = tmp_path / "abprobe"
    (pkg).mkdir()
    (pkg / "__init__.py").write_text('"""A package."""\n')
    (pkg / "m.py").write_text(
        '"""A module."""\n__all__ = ["Base", "Child", "CONST", "f", "hidden"]\n'
        'CONST = 1\n'
        'def f():\n    pass\n'
        'class Base:\n    """Base."""\n    def run(self):\n        """Run."""\n'
        'class Child(Base):\n    """Child."""\n    def run(self):\n        return 1\n'
        'def hidden():\n    """Not on the page (members below)."""\n'
        'def _private():\n    pass\n')
    docs = tmp_path / "docs"
    docs.mkdir()
    (docs / "m.md").write_text("# m\n\n::: abprobe.m\n    options:\n      members:\n"
                               "        - Base\n        - Child\n        - CONST\n        - f\n")
    old = api_docstrings.ROOT
    api_docstrings.ROOT = tmp_path
    try:
        (tmp_path / "docs" / "_hooks").mkdir()
        (tmp_path / "docs" / "_hooks" / "griffe_rst.py").write_text(
            (old / "docs" / "_hooks" / "griffe_rst.py").read_text(encoding="utf-8"))
        missing = api_docstrings.without_docstring("abprobe")
    finally:
        api_docstrings.ROOT = old
    assert sorted(missing) == ["abprobe.m.CONST", "abprobe.m.Child.run", "abprobe.m.f"], missing
