"""Issue 27, the parts outside the simulation pipeline: bounded parser, a cache that
verifies, the CLI's last mile, immutable signals, the role of b, smaller refusals."""

from __future__ import annotations

import time

import pytest
import sympy as sp
from _children import default_signals

from adaptivebook.core.expressions import MAX_TERMS, bound, parse, to_expr
from adaptivebook.core.validation import InputError

X = sp.symbols("x1:9")
NAMES = {str(s): s for s in X}


# ------------------------------------------------------------------ item 3: bounded values
@pytest.mark.parametrize("text, why", [
    ("((9**999)**999)**999", "digits"),
    ("((x1+1)**1000)**1000", "terms"),
    ("(x1+x2+x3+x4+x5+x6+x7+x8)**1000", "terms"),
    ("(x1**1000)**1000", "degree"),
    ("exp(9**999)", "digits"),
    ("(x1+1)**1000*(x2+1)**1000", "terms"),
])
def test_parser_refuses_values_too_large_fast(text, why):
    t0 = time.perf_counter()
    with pytest.raises(InputError, match=f"W1 = .* is too large .*{why}"):
        parse(text, NAMES, what="W1")
    assert time.perf_counter() - t0 < 0.5


@pytest.mark.parametrize("text", ["9**999", "(x1+1)**1000", "x1**1000*x2**1000",
                                  "(x1+x2+1)**40", "1e-300**13", "x1**(x2+1000)",
                                  "sin(x1)**1000/(x2+1)**30", "exp(700)"])
def test_parser_keeps_large_but_bounded_values(text):
    e = parse(text, NAMES)
    assert e == sp.sympify(text, locals=NAMES)


def test_bound_counts_terms_as_expand_does():
    x1, x2 = X[:2]
    e = (x1 + x2 + 1) ** 20
    assert round(10 ** bound(e).terms) >= len(sp.expand(e).args) == 231
    assert 10 ** bound((x1 + 1) ** 1000).terms == pytest.approx(1001)


def test_sympy_values_are_bounded_too():
    with pytest.raises(InputError, match="phi_1 is too large"):
        to_expr(sp.Add(*X) ** 1000, NAMES, what="phi_1")
    assert MAX_TERMS >= 1001


def test_strict_feedback_regressor_strings_are_bounded():
    from adaptivebook.model.systems import StrictFeedback

    t0 = time.perf_counter()
    with pytest.raises(InputError, match="regressor phi_1 .* too large"):
        StrictFeedback([X[0]], [["((x1+1)**1000)**1000 - 1"]])
    with pytest.raises(InputError, match="regressor phi_2 .* too large"):
        StrictFeedback(X[:2], [["x1", "0"], ["(x1+x2)**999*(x1-x2)**999", "x2"]])
    assert time.perf_counter() - t0 < 1.0


def test_real_forms_abs_squared_and_unevaluated_derivative():
    x1 = X[0]
    assert to_expr(sp.Abs(x1) ** 2, NAMES) == x1**2
    assert to_expr("abs(x1)**4 + abs(x1)", NAMES) == x1**4 + sp.Abs(x1)
    assert to_expr(sp.Derivative(x1**3, x1), NAMES) == 3 * x1**2
    with pytest.raises(InputError, match="derivative of order"):
        to_expr(sp.Derivative(x1**3, (x1, 10**6)), NAMES, what="W1")


def test_checker_accepts_abs_squared_and_derivative_forms():
    import adaptivebook as ab
    from adaptivebook.apps import exercises as ex

    # the answers, computed as the teacher's script does (the package holds fingerprints)
    x1, x2 = sp.symbols("x1 x2")
    d = ab.derive(ab.StrictFeedback([x1, x2], [[x1**2], [0]]))
    zeta = sp.sympify(d.zeta[0]).subs(x1**2, sp.Abs(x1) ** 2)
    assert zeta.has(sp.Abs)
    assert ex.check_ex1(zeta1=zeta).answers[0].status == "correct"
    assert ex.check_ex1(zeta1=str(zeta)).answers[0].status == "correct"
    assert ex.check_ex1(W1=sp.Derivative(x1**2, x1) / 2).answers[0].status == "correct"


# ------------------------------------------------------------- item 4: a cache that verifies
def _compiled_child(cache, cc=None, scale=5.0, timeout=120, wait=True):
    """A child process that compiles and evaluates ``scale x1 x2 + x1`` at (2, 3)."""
    import os
    import subprocess
    import sys

    code = ("import warnings, adaptivebook.core.engine as e\n"
            "warnings.simplefilter('always')\n"
            "x = e.symbols('x', 2)\n"
            f"f = e.Function('trust5f', [x[0], x[1]], [{scale} * x[0] * x[1] + x[0]], "
            "compiled=True)\n"
            "print(f.compiled, f([2.0, 3.0])[0])\n")
    env = dict(os.environ, ADAPTIVEBOOK_CACHE=str(cache))
    env.pop("CC", None)
    if cc is not None:
        env["CC"] = str(cc)
    if not wait:
        # Ctrl-C at its default action in the child, as in a user's shell: a disposition the
        # test process was left with (SIG_IGN survives exec) must not decide the test
        return subprocess.Popen([sys.executable, "-c", code], env=env, text=True,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                preexec_fn=default_signals)
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=env, timeout=timeout)


def _script(path, body):
    path.write_text("#!/bin/sh\n" + body)
    path.chmod(0o755)
    return path


needs_cc = pytest.mark.skipif(__import__("shutil").which("gcc") is None, reason="no gcc")


@needs_cc
def test_a_compiler_that_writes_junk_does_not_poison_the_cache(tmp_path):
    junk = _script(tmp_path / "junkcc", 'while [ $# -gt 0 ]; do [ "$1" = -o ] && '
                   'echo junk > "$2"; shift; done; exit 0\n')
    cache = tmp_path / "cache"
    bad = _compiled_child(cache, cc=junk)
    assert bad.returncode == 0, bad.stderr[-1500:]
    assert bad.stdout.split() == ["False", "32.0"]
    assert "exited 0 but its library" in bad.stderr and "check $CC" in bad.stderr
    assert not list(cache.glob("*.json"))
    good = _compiled_child(cache)  # the system's gcc, later
    assert good.returncode == 0 and good.stdout.split() == ["True", "32.0"], good.stderr[-1500:]


@needs_cc
def test_a_valid_manifest_for_a_library_that_does_not_load_is_rebuilt(tmp_path):
    import hashlib
    import json

    first = _compiled_child(tmp_path)
    assert first.stdout.split() == ["True", "32.0"]
    (so,) = tmp_path.glob("trust5f_*.so")
    so.write_bytes(b"junk\n")  # and a manifest that vouches for it (an old poisoned cache)
    man = so.with_suffix(".json")
    info = json.loads(man.read_text())
    man.write_text(json.dumps(dict(info, binary=hashlib.sha256(b"junk\n").hexdigest())))
    again = _compiled_child(tmp_path)
    assert again.returncode == 0 and again.stdout.split() == ["True", "32.0"], again.stderr


@needs_cc
@pytest.mark.parametrize("which", ["json", "so"])
def test_a_fifo_in_the_cache_is_ignored_not_opened(tmp_path, which):
    import os

    first = _compiled_child(tmp_path)
    assert first.stdout.split() == ["True", "32.0"]
    (path,) = tmp_path.glob(f"trust5f_*.{which}")
    path.unlink()
    os.mkfifo(path)
    again = _compiled_child(tmp_path, timeout=30)
    assert again.returncode == 0 and again.stdout.split() == ["True", "32.0"], again.stderr
    assert path.is_file()  # replaced by the rebuild


def _alive(pid):
    try:
        with open(f"/proc/{pid}/status") as fh:
            return "\tZ" not in next(ln for ln in fh if ln.startswith("State:"))
    except (OSError, StopIteration):
        return False


@pytest.mark.skipif(not __import__("os").path.isdir("/proc"), reason="needs /proc")
@pytest.mark.parametrize("sig", ["SIGINT", "SIGTERM", "SIGHUP"])
def test_an_interrupted_compile_ends_the_compilers_process_group(tmp_path, sig):
    import os
    import signal
    import subprocess

    pidfile = tmp_path / "cc1.pid"
    slow = _script(tmp_path / "slowcc", f"sleep 300 &\necho $! > {pidfile}\nwait\n")
    child = _compiled_child(tmp_path / "cache", cc=slow, wait=False)
    cc1 = None
    try:
        for _ in range(600):
            if pidfile.exists() and pidfile.read_text().strip():
                break
            time.sleep(0.05)
        cc1 = int(pidfile.read_text())
        assert _alive(cc1)
        child.send_signal(getattr(signal, sig))
        try:
            child.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            child.kill()
            _, err = child.communicate()
            pytest.fail(f"the child did not end within 60 s of a {sig} during a compile "
                        f"(test process's SIGINT: {signal.getsignal(signal.SIGINT)}); "
                        f"its stderr: {err[-1500:]}")
        for _ in range(100):
            if not _alive(cc1):
                break
            time.sleep(0.05)
        assert not _alive(cc1), f"the compiler's child {cc1} outlived a {sig}"
        if sig != "SIGINT":  # the process still ends by the signal, as without a compile
            assert child.returncode == -getattr(signal, sig)
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
        if cc1 is not None and _alive(cc1):
            os.kill(cc1, signal.SIGKILL)


# ------------------------------------------------------------------ item 6: the last mile
def _cli(args, fsize=None, timeout=600):
    import os
    import resource
    import subprocess
    import sys

    def limit():
        if fsize is not None:
            resource.setrlimit(resource.RLIMIT_FSIZE, (fsize, fsize))

    env = dict(os.environ)
    return subprocess.run([sys.executable, "-m", "adaptivebook", *args], capture_output=True,
                          text=True, timeout=timeout, preexec_fn=limit, env=env)


@pytest.mark.parametrize("cmd, first", [
    (["reproduce", "--tf", "1", "--quiet"], "fig1_states.png"),
    (["study", "--runs", "2", "--tf", "1", "--executor", "serial", "--quiet"], "into"),
])
def test_a_write_refused_by_a_file_size_limit_is_one_line(tmp_path, cmd, first):
    out = tmp_path / "D"
    r = _cli([*cmd, "--out", str(out)], fsize=20 * 1024)
    assert r.returncode == 1, r.stderr[-2000:]
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr[-2000:]
    assert lines[0].startswith("error: cannot write ") and str(out) in lines[0]
    assert first in lines[0] and f"{out} is as it was" in lines[0]
    assert "File too large" in lines[0] and "ulimit -f" in lines[0]
    assert not out.exists() and not [p for p in tmp_path.iterdir() if ".tmp-" in p.name]


def test_study_and_reproduce_folders_have_the_same_mode(tmp_path):
    import os

    from adaptivebook.apps.studies import atomic_dir
    from adaptivebook.core.outdir import make_temp

    umask = os.umask(0o022)
    try:
        with atomic_dir(tmp_path / "study") as tmp:
            (tmp / "x").write_text("1")
        rep = make_temp(tmp_path / "rep")
    finally:
        os.umask(umask)
    assert (tmp_path / "study").stat().st_mode & 0o777 == 0o755
    assert rep.stat().st_mode & 0o777 == 0o755


@pytest.mark.parametrize("exc", [KeyboardInterrupt, lambda: SystemExit(143)])
def test_a_signal_after_the_reproduce_output_is_complete_exits_0(tmp_path, monkeypatch, capsys,
                                                                 exc):
    from adaptivebook.apps import cli

    def late(summary):  # called after the new folder is in place (not quiet)
        raise exc()

    monkeypatch.setattr(cli, "format_table", late)
    assert cli.main(["reproduce", "--tf", "1", "--out", str(tmp_path / "R")]) == 0
    err = capsys.readouterr().err
    assert "output was complete" in err and "nothing written" not in err
    assert (tmp_path / "R" / "summary.json").is_file()


def test_a_signal_after_the_study_output_is_complete_exits_0(tmp_path, monkeypatch, capsys):
    from adaptivebook.apps import cli, studies

    calls = []
    original = studies.StudyResult.summary_text

    def text(self):  # the first call writes summary.txt; the second prints it, afterwards
        calls.append(1)
        if len(calls) > 1:
            raise KeyboardInterrupt
        return original(self)

    monkeypatch.setattr(studies.StudyResult, "summary_text", text)
    out = tmp_path / "S"
    assert cli.main(["study", "--runs", "2", "--tf", "1", "--executor", "serial",
                     "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "output was complete" in err and (out / "runs.parquet").is_file()


def test_an_interrupt_before_the_output_still_says_nothing_written(tmp_path, monkeypatch,
                                                                   capsys):
    from adaptivebook.apps import cli

    def early(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "_run", early)
    assert cli.main(["reproduce", "--tf", "1", "--out", str(tmp_path / "R")]) == 130
    assert "nothing written" in capsys.readouterr().err
    assert not (tmp_path / "R").exists()


# ------------------------------------------------- item 2 (part): immutable signals, b's role
@pytest.mark.parametrize("make, attr, value", [
    (lambda: __import__("adaptivebook").Switching([1.0, 2.0], relative=0.02), "nominal", [5, 5]),
    (lambda: __import__("adaptivebook").Switching([1.0, 2.0], relative=0.02), "relative", 0.5),
    (lambda: __import__("adaptivebook").Switching([1.0], relative=0.02), "omega", 30.0),
    (lambda: __import__("adaptivebook").Constant([1.0]), "nominal", [2.0]),
    (lambda: __import__("adaptivebook").Custom(lambda t: 1.0, nominal=1.0), "func",
     lambda t: -1.0),
    (lambda: __import__("adaptivebook").wingrock_b(), "amplitude", 5.0),
])
def test_signals_are_immutable_once_built(make, attr, value):
    sig = make()
    with pytest.raises(AttributeError, match=f"{attr} cannot be changed after the signal is "
                                             "built.*build a new"):
        setattr(sig, attr, value)
    arr = getattr(sig, attr)
    if hasattr(arr, "flags"):
        with pytest.raises(ValueError, match="read-only"):
            arr[0] = 99.0
    sig.label = "renamed"  # the name in messages only
    assert sig.label == "renamed"


def _narrow_flips(t):  # -2, but +2 in windows of 1.3 ms that miss the checks' 5 ms grid
    return 2.0 if 0.0011 < t % 0.3 < 0.0024 else -2.0


@pytest.mark.parametrize("label, nominal", [("b", -2.0), ("gain", -2.0), ("b", 0.0),
                                            ("gain", 0.0), (None, -2.0)])
def test_the_plants_b_is_sign_checked_whatever_its_label_or_nominal(label, nominal):
    import warnings

    import adaptivebook as ab

    b = ab.Custom(_narrow_flips, nominal=nominal, label=label, breakpoints=lambda t0, tf: [])
    plant = ab.wingrock_system().plant(theta=ab.paper.THETA, b=b, name="plant")
    ctrl = ab.theorem1_controller(ab.wingrock_system(), lam=0.6, delta=0.6, k=[1, 1],
                                  Gamma=1e-3, rho_hat0=-0.3)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        loop = ab.closed_loop(plant, ctrl)
        with pytest.raises(InputError, match=r"b\(t\).* = 2 at t = .*its nominal value is "
                                             r"(-2|0 and b\(0\) = -2)"):
            ab.simulate(loop, tf=1.0, x0=ab.paper.X0)
    assert b._gain_sign is None  # the user's own signal is not changed into a gain


def test_a_b_that_vanishes_at_0_with_nominal_0_is_refused_when_read():
    import adaptivebook as ab

    b = ab.Custom(lambda t: 0.0 if t < 1 else 1.0, nominal=0.0, label="g").gain()
    with pytest.raises(InputError, match="must not vanish"):
        b.value(0.5)


# ------------------------------------------------------------------ item 7: smaller ones
def _refusal(fn, name):
    with pytest.raises((ValueError, TypeError)) as info:
        fn()
    import re

    assert re.search(rf"(?<![\w.]){re.escape(name)}(?![\w(])", str(info.value)), info.value
    return str(info.value)


@pytest.mark.parametrize("x0", [[True, False], __import__("numpy").array([True, False]),
                                [1.0, True]])
def test_booleans_are_refused_in_x0(x0):
    import adaptivebook as ab

    loop = ab.paper.section5_loops()["Theorem1"]
    assert "is a bool" in _refusal(lambda: ab.simulate(loop, tf=0.1, x0=x0), "x0")


@pytest.mark.parametrize("kw, name", [
    (dict(n=True, amplitudes=1.0, omegas=1.0), "n"),
    (dict(n=2, amplitudes=True, omegas=1.0), "amplitudes"),
    (dict(n=2, amplitudes=1.0, omegas=[True]), "omegas"),
    (dict(n=2, amplitudes=1.0, omegas=1.0, phases=False), "phases"),
    (dict(n=2, amplitudes=1.0, omegas=1.0, name=""), "name"),
])
def test_sine_reference_refuses_booleans_and_empty_names(kw, name):
    from adaptivebook.model.references import sine_reference

    _refusal(lambda: sine_reference(**kw), name)


@pytest.mark.parametrize("kw, name", [(dict(n=True), "n"), (dict(n=2, name=""), "name"),
                                      (dict(n=2, name="a.b"), "name")])
def test_reference_model_refuses_booleans_and_bad_names(kw, name):
    from adaptivebook.model.references import reference_model

    _refusal(lambda: reference_model(**kw), name)


def test_empty_names_are_refused_naming_the_argument():
    import adaptivebook as ab

    x1 = X[0]
    _refusal(lambda: ab.StrictFeedback([x1], [[x1]], name=""), "name")
    _refusal(lambda: ab.wingrock_system().plant(theta=ab.paper.THETA, b=-2.0, name=""), "name")
    _refusal(lambda: ab.wingrock_system().plant(theta=ab.paper.THETA, b=-2.0, name=None),
             "name")


def test_check_prefix_names_the_argument():
    from adaptivebook.core.validation import check_prefix

    assert check_prefix("ctrl_") == "ctrl_"
    _refusal(lambda: check_prefix(None), "prefix")
    _refusal(lambda: check_prefix("1x"), "prefix")


@pytest.mark.parametrize("kw, name", [
    (dict(x=[1.0]), "x"), (dict(x=[1.0, 2.0, 3.0]), "x"), (dict(theta=[1.0]), "theta"),
    (dict(theta=[[1.0, 2.0, 3.0]]), "theta"), (dict(b=[1.0, 2.0]), "b"), (dict(u=[1.0, 2.0]), "u"),
    (dict(x=[True, 1.0]), "x"),
])
def test_strict_feedback_dynamics_refuses_wrong_lengths(kw, name):
    import adaptivebook as ab

    args = dict(t=0.0, x=[1.0, 2.0], u=1.0, theta=[1.0, 2.0], b=1.0)
    args.update(kw)
    _refusal(lambda: ab.wingrock_system().dynamics(**args), name)


def test_a_sympy_matrix_is_accepted_as_the_regressors():
    import adaptivebook as ab

    x1, x2 = X[:2]
    phi = sp.Matrix([[0, 0], [x1, x2]])
    assert ab.StrictFeedback([x1, x2], phi) == ab.wingrock_system()
    assert ab.StrictFeedback([x1, x2], sp.Matrix([x1, x2])).q == 1
    _refusal(lambda: ab.StrictFeedback([x1, x2], [x1, x2]), "regressors row 1")


@pytest.mark.parametrize("kw, name", [(dict(dim=10**9), "dim"), (dict(n_tones=10**9), "n_tones"),
                                      (dict(dim=True), "dim"), (dict(n_tones="8"), "n_tones")])
def test_a_huge_or_odd_sine_noise_size_is_refused_naming_it(kw, name):
    from adaptivebook.model.blocks import SineNoise

    t0 = time.perf_counter()
    _refusal(lambda: SineNoise(0.1, **kw), name)
    assert time.perf_counter() - t0 < 0.5


def test_a_regressor_number_beyond_float64_is_refused_naming_the_row():
    import adaptivebook as ab

    for text in ["x2*abs(2**100)**30", "x2*((3.7)**10)**100"]:
        with pytest.raises(InputError, match="regressor phi_2 has the number .* beyond float64"):
            ab.StrictFeedback(list(X[:2]), [["0"], [text]])


def test_abs_squared_rewrite_is_bounded_after_it_unfolds():
    with pytest.raises(InputError, match="2001 terms"):
        parse("abs((x1+1)**1000)**2", NAMES)


def test_an_immutable_signal_error_is_an_attribute_error_and_an_input_error():
    import adaptivebook as ab
    from adaptivebook.model.signals import ImmutableSignalError

    with pytest.raises(ImmutableSignalError) as info:
        ab.Constant(1.0).nominal = 2.0
    assert isinstance(info.value, AttributeError) and isinstance(info.value, InputError)


@pytest.mark.parametrize("kw, name", [(dict(prefix=None), "prefix"), (dict(prefix="1a"), "prefix"),
                                      (dict(name=""), "name"), (dict(name="c.1"), "name")])
def test_controller_names_and_prefixes_are_checked(kw, name):
    import adaptivebook as ab

    _refusal(lambda: ab.theorem1_controller(ab.wingrock_system(), lam=0.6, delta=0.6, k=[1, 1],
                                            Gamma=1e-3, rho_hat0=-0.3, **kw), name)
