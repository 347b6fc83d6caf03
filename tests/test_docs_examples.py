"""Every docstring example of the package runs when pasted into a fresh Python.

The doctests (``--doctest-modules``) run each example in its module's
namespace, so an example may use ``np`` or a function of the module without
importing it, and still pass, while a reader who pastes it into a new
interpreter gets a NameError. Here each docstring's examples (collected with
``doctest.DocTestFinder``) become one script, its statements in order, and
the script runs in a namespace that holds nothing but ``__name__``: only what
the example imports itself is there. One fresh interpreter (a subprocess,
current directory a temporary folder) runs the scripts of one module, each
in its own empty namespace, so no test global and no name of an earlier
example can help. Expected output is not compared (the doctests do that);
an example whose expected output is an exception must raise it, and
examples marked ``+SKIP`` are left out.
"""

from __future__ import annotations

import doctest
import importlib
import json
import os
import pkgutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

_RUNNER = r'''
import json, sys, traceback, warnings
warnings.simplefilter("ignore")
import matplotlib
matplotlib.use("Agg")
results = {}
for name, steps in json.load(sys.stdin):
    ns = {"__name__": "__main__"}
    try:
        for source, exc in steps:
            code = compile(source, name, "single" if source.count("\n") <= 1 else "exec")
            if exc:
                try:
                    exec(code, ns)
                except Exception:
                    continue
                raise AssertionError("expected an exception: " + exc.strip())
            exec(code, ns)
        results[name] = None
    except BaseException as e:
        results[name] = f"{type(e).__name__}: {e}"[:300] + " (in: " + source.strip()[:80] + ")"
print(json.dumps(results))
'''


def _modules() -> list[str]:
    """Every public module of the package, subpackages and the modules inside them.

    Each counted once, by its real ``__name__``: the 0.2 flat names
    (``adaptivebook.signals`` ...: shim files, ``adaptivebook.MOVED``) are the same
    module objects as ``adaptivebook.model.signals`` ..., so they are skipped.
    """
    import adaptivebook

    names = {"adaptivebook"}
    for m in pkgutil.walk_packages(adaptivebook.__path__, "adaptivebook."):
        parts = m.name.split(".")[1:]
        if any(p.startswith("_") for p in parts):  # private modules and __main__
            continue
        if len(parts) == 1 and parts[0] in adaptivebook.MOVED:  # a 0.2 shim
            continue
        names.add(importlib.import_module(m.name).__name__)
    return sorted(names)


def _examples(module_name: str) -> list[tuple[str, list[tuple[str, str | None]]]]:
    """(docstring name, [(source, expected exception or None), ...]) per docstring."""
    module = importlib.import_module(module_name)
    finder = doctest.DocTestFinder(exclude_empty=True)
    out = []
    for test in finder.find(module, module_name):
        if not test.name.startswith(module_name) or not test.examples:
            continue
        steps = [(ex.source, ex.exc_msg) for ex in test.examples
                 if not ex.options.get(doctest.SKIP)]
        if steps:
            out.append((test.name, steps))
    return out


def _run(examples, tmp_path) -> dict[str, str | None]:
    env = dict(os.environ, PYTHONPATH=str(ROOT), MPLBACKEND="Agg")
    proc = subprocess.run([sys.executable, "-c", _RUNNER], input=json.dumps(examples),
                          capture_output=True, text=True, cwd=tmp_path, env=env, timeout=900)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("module_name", _modules())
def test_examples_run_in_a_fresh_interpreter(module_name, tmp_path):
    examples = _examples(module_name)
    if not examples:
        pytest.skip(f"{module_name} has no docstring examples")
    results = _run(examples, tmp_path)
    failed = {k: v for k, v in results.items() if v}
    print(f"{module_name}: {len(results) - len(failed)} of {len(results)} docstring examples "
          "run pasted")
    assert not failed, f"{len(failed)} example(s) fail when pasted:\n" + "\n".join(
        f"  {k}: {v}" for k, v in failed.items())


def test_the_check_catches_a_missing_import(tmp_path):
    """The runner itself: an example that uses np without importing it fails."""
    results = _run([("ok", [("import math\n", None), ("math.sqrt(4.0)\n", None)]),
                    ("bad", [("np.zeros(2)\n", None)]),
                    ("raises", [("1 / 0\n", "ZeroDivisionError: division by zero\n")])],
                   tmp_path)
    assert results["ok"] is None and results["raises"] is None
    assert results["bad"].startswith("NameError"), results["bad"]


def test_every_module_is_checked():
    """_modules() lists each public module file of the package once (not only the
    top package's direct children, and no 0.2 alias as a second module)."""
    package = ROOT / "adaptivebook"
    files = set()
    import adaptivebook

    for path in package.rglob("*.py"):
        parts = path.relative_to(ROOT).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        if len(parts) == 2 and parts[1] in adaptivebook.MOVED:  # a 0.2 shim, not a module
            continue
        if not any(p.startswith("_") for p in parts):
            files.add(".".join(parts))
    modules = _modules()
    assert len(modules) == len(set(modules))
    assert set(modules) == files
    assert "adaptivebook.sim.simulator" in modules and "adaptivebook.simulate" not in modules
