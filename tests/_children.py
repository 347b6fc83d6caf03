"""Child processes of the tests (shared test helper).

``default_signals``: tests/test_trust_second.py and tests/test_horizon.py start a child
that must act on SIGINT with SIGINT, SIGTERM and SIGHUP at their default actions, whatever
the test process was left with (an ignored signal survives exec: a suite started in the
background ignores SIGINT, and then so would the child). ``run_scripts``: the "fresh
interpreter" tests (tests/test_docs_examples.py, tests/test_docs_copy_texts.py) run each
job in a process of its own forked from one interpreter that imported the package once.
"""

import signal


def default_signals():
    """In a child before exec: SIGINT, SIGTERM and SIGHUP at their default actions."""
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, signal.SIG_DFL)


# --------------------------------------------------------------------------- fork server
# The "fresh interpreter" tests (docstring examples, copy texts) ran one interpreter a job,
# and each paid the import of adaptivebook (python-control, scipy, matplotlib, CasADi,
# sympy: 2.7 of the 3 s a job cost; ~250 s of a CI run). Here one fresh interpreter imports
# the package once and forks a process for each job: each job still runs in a process of
# its own (its globals, environment, current directory and open files its own), from a
# state in which only the preloaded modules are imported; the script's namespace holds
# nothing the job did not import itself.

_SERVER = r'''
import json, os, runpy, sys, traceback
spec = json.load(open(sys.argv[1], encoding="utf-8"))
for name in spec["preload"]:
    __import__(name)
codes = []
for job in spec["jobs"]:
    sys.stdout.flush()
    sys.stderr.flush()
    pid = os.fork()
    if pid == 0:
        code = 1
        try:
            os.chdir(job["cwd"])
            for fd, path in ((1, job["stdout"]), (2, job["stderr"])):
                os.dup2(os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644), fd)
            sys.argv = list(job["argv"])
            try:
                runpy.run_path(job["argv"][0], run_name="__main__")
                code = 0
            except SystemExit as e:
                code = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
                if not isinstance(e.code, int) and e.code is not None:
                    print(e.code, file=sys.stderr)
            except BaseException:
                traceback.print_exc()
        finally:
            try:
                sys.stdout.flush()
                sys.stderr.flush()
            finally:
                os._exit(code)
    _, status = os.waitpid(pid, 0)
    codes.append(os.waitstatus_to_exitcode(status))
json.dump(codes, open(sys.argv[2], "w", encoding="utf-8"))
'''


def run_scripts(jobs, workdir, *, env=None, preload=("adaptivebook",), timeout=900):
    """Run ``python SCRIPT ARGS...`` for each ``(argv, cwd)`` of ``jobs``: one fresh
    interpreter imports ``preload`` once and forks a process a job (POSIX; elsewhere a
    fresh interpreter a job). Returns ``[(returncode, stdout, stderr)]`` in order.
    """
    import json
    import os
    import subprocess
    import sys
    from pathlib import Path

    workdir = Path(workdir)
    if not hasattr(os, "fork"):
        out = []
        for argv, cwd in jobs:
            p = subprocess.run([sys.executable, *map(str, argv)], cwd=cwd, env=env,
                               capture_output=True, text=True, timeout=timeout)
            out.append((p.returncode, p.stdout, p.stderr))
        return out
    spec = {"preload": list(preload), "jobs": [
        {"argv": [str(a) for a in argv], "cwd": str(cwd),
         "stdout": str(workdir / f"job-{i}.out"), "stderr": str(workdir / f"job-{i}.err")}
        for i, (argv, cwd) in enumerate(jobs)]}
    (workdir / "server.py").write_text(_SERVER, encoding="utf-8")
    (workdir / "jobs.json").write_text(json.dumps(spec), encoding="utf-8")
    proc = subprocess.run([sys.executable, str(workdir / "server.py"), str(workdir / "jobs.json"),
                           str(workdir / "codes.json")], cwd=workdir, env=env,
                          capture_output=True, text=True, timeout=timeout)
    assert proc.returncode == 0, f"the fork server failed:\n{proc.stderr[-2000:]}"
    codes = json.loads((workdir / "codes.json").read_text(encoding="utf-8"))
    return [(code, Path(j["stdout"]).read_text(encoding="utf-8", errors="replace"),
             Path(j["stderr"]).read_text(encoding="utf-8", errors="replace"))
            for code, j in zip(codes, spec["jobs"])]
