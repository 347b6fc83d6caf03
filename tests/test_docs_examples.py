"""Every docstring example of the package runs when pasted into a fresh Python.

The doctests (``--doctest-modules``) run each example in its module's
namespace, so an example may use ``np`` or a function of the module without
importing it, and still pass, while a reader who pastes it into a new
interpreter gets a NameError. Here each docstring's examples (collected with
``doctest.DocTestFinder``) become one script, its statements in order, and
the script runs in a namespace that holds nothing but ``__name__``: only what
the example imports itself is there. A process of its own (current directory a
temporary folder of its own) runs the scripts of one module, each in its own
empty namespace, so no test global and no name of an earlier example can help:
one fresh interpreter imports the package once and forks that process for each
module (``tests/_children.run_scripts``; elsewhere a fresh interpreter per module).
Importing the package took 2.7 of the 3 s each module's own interpreter cost,
121 s of a CI run.
Expected output is not compared (the doctests do that); an example whose
expected output is an exception must raise it, and examples marked ``+SKIP``
are left out.
"""

from __future__ import annotations

import doctest
import importlib
import json
import os
import pkgutil
from pathlib import Path

import pytest
from _children import run_scripts

ROOT = Path(__file__).resolve().parents[1]

_RUNNER = r'''
import json, sys, warnings
warnings.simplefilter("ignore")
import matplotlib
matplotlib.use("Agg")
results = {}
for name, steps in json.load(open(sys.argv[1], encoding="utf-8")):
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


def _run_all(jobs: dict, tmp_path) -> dict:
    """{job: its examples' results, or why its process gave none}: one process a job
    (``_children.run_scripts``: the package imported once, a process forked a job)."""
    tmp_path = Path(tmp_path)
    (tmp_path / "runner.py").write_text(_RUNNER, encoding="utf-8")
    argvs = []
    for i, examples in enumerate(jobs.values()):
        (tmp_path / f"{i}.json").write_text(json.dumps(examples), encoding="utf-8")
        (tmp_path / f"cwd-{i}").mkdir()
        argvs.append(([tmp_path / "runner.py", tmp_path / f"{i}.json"], tmp_path / f"cwd-{i}"))
    env = dict(os.environ, PYTHONPATH=str(ROOT), MPLBACKEND="Agg")
    out = {}
    for name, (code, stdout, stderr) in zip(jobs, run_scripts(argvs, tmp_path, env=env)):
        out[name] = (json.loads(stdout.strip().splitlines()[-1]) if code == 0 and stdout.strip()
                     else f"its process ended with {code}: {stderr[-1500:]}")
    return out


def _run(examples, tmp_path) -> dict[str, str | None]:
    return _run_all({"examples": examples}, tmp_path)["examples"]


@pytest.fixture(scope="module")
def pasted(tmp_path_factory):
    """{module: results of its examples, or None without examples}, every module at once."""
    jobs = {name: _examples(name) for name in _modules()}
    got = _run_all({k: v for k, v in jobs.items() if v}, tmp_path_factory.mktemp("pasted"))
    return {name: got.get(name) for name in jobs}


@pytest.mark.parametrize("module_name", _modules())
def test_examples_run_in_a_fresh_interpreter(module_name, pasted):
    results = pasted[module_name]
    if results is None:
        pytest.skip(f"{module_name} has no docstring examples")
    assert isinstance(results, dict), results  # the module's process died: why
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


def test_the_forked_check_isolates_modules_and_names(tmp_path):
    """With the package imported once and a process forked per module: a name an earlier
    example of another module defined, or the package imported by the runner, does not
    help; a module's state (a global it sets, its current directory) does not leak."""
    got = _run_all({
        "first": [("sets", [("import os\n", None), ("os.environ['AB_LEAK'] = '1'\n", None),
                            ("os.chdir('/')\n", None), ("x = 1\n", None)])],
        "second": [("uses_x", [("x\n", None)]),
                   ("uses_the_package", [("adaptivebook.__version__\n", None)]),
                   ("env_and_cwd", [("import os\n", None),
                                    ("assert 'AB_LEAK' not in os.environ\n", None),
                                    ("assert os.getcwd() != '/'\n", None)])],
    }, tmp_path)
    assert got["first"]["sets"] is None
    assert got["second"]["uses_x"].startswith("NameError")
    assert got["second"]["uses_the_package"].startswith("NameError")
    assert got["second"]["env_and_cwd"] is None, got["second"]["env_and_cwd"]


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


@pytest.mark.skipif(not hasattr(os, "fork"), reason="the fork server is POSIX's")
def test_the_fork_server_reports_each_jobs_exit_and_output(tmp_path):
    """``_children.run_scripts``: each job's own exit code, stdout and stderr, and its own
    process (a job that dies or exits does not stop the next)."""
    ok, boom, leave, die = (tmp_path / f"{n}.py" for n in ("ok", "boom", "leave", "die"))
    ok.write_text("import sys\nprint('hello', sys.argv[1])\n", encoding="utf-8")
    boom.write_text("raise ValueError('no')\n", encoding="utf-8")
    leave.write_text("import sys\nsys.exit(3)\n", encoding="utf-8")
    die.write_text("import os, signal\nos.kill(os.getpid(), signal.SIGKILL)\n",
                   encoding="utf-8")
    got = run_scripts([([ok, "x"], tmp_path), ([boom], tmp_path), ([leave], tmp_path),
                       ([die], tmp_path), ([ok, "y"], tmp_path)], tmp_path, preload=())
    assert [g[0] for g in got] == [0, 1, 3, -9, 0]
    assert got[0][1] == "hello x\n" and got[4][1] == "hello y\n"
    assert "ValueError: no" in got[1][2]
