"""Estimates that come before the failure (issue 30, item 4): the exact tracking horizon from
the adaptation rate along the reference, and the announced C compile.

The researcher's plant of issue 30: n = 3, regressors x1 cos x1, x2^3/(1 + x1^2), tanh x3,
x1 x2; exact tracking of 0.5 sin t with lambda = 0.5, k = 1. Measured on this machine (scipy
back end after CVODES, default budgets): Gamma = 1 runs to tf = 7 (206 231 right-hand-side
calls, 28 s) and fails from tf = 7.5 on ("needed more than 500000 right-hand-side calls");
Gamma = 0.1 runs to tf = 10 (310 326 calls, 38 s) and fails at tf = 12. The warnings put the
onsets at 4.2 s and 7.0 s; the mu_max they suggest (5 and 10) run both in under a second.
"""

from __future__ import annotations

import math
import re
import subprocess
import sys
import warnings

import numpy as np
import pytest
import sympy as sp
from _children import default_signals

import adaptivebook as ab
from adaptivebook.core.validation import HorizonWarning
from adaptivebook.laws import tracking as tr

X1, X2, X3 = sp.symbols("x1 x2 x3")
RESEARCHER = ab.StrictFeedback(
    [X1, X2, X3], [[X1 * sp.cos(X1), 0, 0, 0], [0, X2**3 / (1 + X1**2), 0, 0],
                   [0, 0, sp.tanh(X3), X1 * X2]], name="researcher")
X0 = [0.2, 0.0, 0.0]
#: the shortest horizons measured to fail (the longest measured to run: 7 and 10 s)
FAILS_FROM = {1.0: 7.5, 0.1: 12.0}
RUNS_TO = {1.0: 7.0, 0.1: 10.0}


def _loop(Gamma, mu_max=math.inf, amplitude=0.5):
    plant = RESEARCHER.plant(theta=[0.5, -0.3, 0.4, 0.2], b=1.5)
    ctrl = tr.exact_tracking_controller(RESEARCHER, lam=0.5, k=1, Gamma=Gamma, rho_hat0=1.0,
                                        mu_max=mu_max)
    return tr.tracking_loop(plant, ctrl, tr.sine_reference(3, [amplitude], [1.0]))


def _warning(Gamma, tf, **kw):
    """The HorizonWarning of simulate (raised as an error: the run does not start)."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", HorizonWarning)
        with pytest.raises(HorizonWarning) as info:
            ab.simulate(_loop(Gamma, **kw), tf, X0)
    return str(info.value)


def _onset(msg):
    return float(re.search(r"passes \S+ 1/s at t = ([0-9.]+) s", msg).group(1))


@pytest.mark.parametrize("Gamma, tf", [(1.0, 10.0), (0.1, 20.0)])
def test_exact_tracking_is_warned_before_it_fails(Gamma, tf):
    """Gamma = 1, tf = 10 had no warning; Gamma = 0.1, tf = 20 put the onset at 13.8 s, after
    the run had failed (at 12 s here)."""
    msg = _warning(Gamma, tf)
    onset = _onset(msg)
    assert onset < RUNS_TO[Gamma] < FAILS_FROM[Gamma] <= tf
    assert "mu_max" in msg


@pytest.mark.parametrize("Gamma, tf", [(1.0, 10.0), (0.1, 20.0)])
def test_the_suggested_mu_max_runs_without_a_warning(Gamma, tf):
    msg = _warning(Gamma, tf)
    mu_max = float(re.search(r"mu_max=([0-9.e+]+) keeps", msg).group(1))
    assert 2 <= mu_max <= 1e3
    with warnings.catch_warnings():
        warnings.simplefilter("error", HorizonWarning)
        res = ab.simulate(_loop(Gamma, mu_max=mu_max), tf, X0)
    # solver steps (an explicit step costs 6 calls, an implicit one about 1): the budget of
    # one segment is 10 000 calls (then 500 000)
    assert sum(seg.get("steps", seg["nfev"]) for seg in res.segments) < 50_000
    assert abs(ab.analysis.signal(res, "e")[-1]) < 0.1


def test_the_onset_follows_the_reference_not_gamma_alone():
    """Derived from the law's equations: the rate reads the regressors along y_r, so a
    reference 10x smaller (|W| much smaller for x2^3, x1 x2) stiffens later."""
    core = tr._core(_loop(1.0).controller)
    onsets = []
    for amp in (0.5, 0.05):
        loop = _loop(1.0, amplitude=amp)
        from adaptivebook.sim.simulator import _initial_state

        X0full = _initial_state(loop, core, np.asarray(X0, float), dict(loop.controller.params),
                                None)
        T, r = tr.adaptation_rate(core, dict(loop.controller.params), loop, X0full, 0, 30)
        assert np.all(np.diff(np.log(np.maximum(r, 1e-300))[T > 15]).mean() > 0)
        onsets.append(float(T[np.argmax(r > tr.STIFF_ADAPTATION)]))
    assert onsets[1] > onsets[0] + 1.0


def test_a_reference_model_with_a_command_is_read_before_the_run():
    sysm = ab.wingrock_system()
    ctrl = tr.exact_tracking_controller(sysm, lam=0.6, k=1, Gamma=1e-3, rho_hat0=-0.5)
    ref = tr.reference_model(2, bandwidth=2.0)
    loop = tr.tracking_loop(sysm.plant(theta=[-0.5, 0.3], b=-1.0), ctrl, ref,
                            command=tr.SquareWave(0.3, 8.0))
    from adaptivebook.sim.simulator import _initial_state

    X0full = _initial_state(loop, tr._core(ctrl), np.array([0.1, 0.0]), dict(ctrl.params),
                            None)
    T, r = tr.adaptation_rate(tr._core(ctrl), dict(ctrl.params), loop, X0full, 0.0, 30.0)
    assert np.all(np.isfinite(r)) and r[-1] > r[len(r) // 4]
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        ab.simulate(loop, 3.0, [0.1, 0.0])  # short: no warning
    assert not [x for x in w if issubclass(x.category, HorizonWarning)]


# ----------------------------------------------------------------------------- the C compile
_SCRIPT = r"""
import os, sys, casadi as ca
os.environ["ADAPTIVEBOOK_CACHE"] = sys.argv[1]
from adaptivebook.core import engine
x = ca.SX.sym("x", 4)
e = x[0]
for i in range(int(sys.argv[2])):
    e = ca.sin(e * x[(i % 3) + 1] + 1e-3 * i) + x[i % 4]
f = ca.Function("big", [x], [e])
print("instructions", f.n_instructions(), flush=True)
lib = engine._compile(f)
print("compiled", lib is not None, flush=True)
"""


@pytest.mark.skipif(__import__("shutil").which("gcc") is None, reason="no gcc")
def test_a_long_compile_is_announced_with_the_way_to_skip_it(tmp_path):
    from adaptivebook.core import engine

    n = 2000  # about 4 instructions each: expected past COMPILE_ANNOUNCE
    assert engine.compile_seconds(4 * n) > engine.COMPILE_ANNOUNCE
    out = subprocess.run([sys.executable, "-c", _SCRIPT, str(tmp_path), str(n)],
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    assert "compiled True" in out.stdout
    assert "adaptivebook: compiling 'big' to C" in out.stderr
    assert "ADAPTIVEBOOK_COMPILE=0" in out.stderr and "compiled in" in out.stderr
    small = subprocess.run([sys.executable, "-c", _SCRIPT, str(tmp_path / "s"), "5"],
                           capture_output=True, text=True, timeout=300)
    assert "compiling" not in small.stderr  # a short compile says nothing


def test_compile_seconds_is_linear_in_the_instructions():
    from adaptivebook.core import engine

    a, b = engine.compile_seconds(1000), engine.compile_seconds(11000)
    assert b - a == pytest.approx(10000 * engine.COMPILE_COST)


@pytest.mark.skipif(not __import__("os").path.isdir("/proc"), reason="needs /proc")
def test_an_interrupt_during_an_announced_compile_ends_the_compiler(tmp_path):
    """The announced compile waits in steps (for its progress lines): an interrupt there
    still ends the compiler's whole process group (a fake compiler that sleeps)."""
    import os
    import signal
    import time

    pidfile = tmp_path / "cc1.pid"
    slow = tmp_path / "slowcc"
    slow.write_text(f"#!/bin/sh\nsleep 300 &\necho $! > {pidfile}\nwait\n")
    slow.chmod(0o755)
    env = dict(os.environ, CC=str(slow))
    child = subprocess.Popen([sys.executable, "-c", _SCRIPT, str(tmp_path / "c"), "2000"],
                             env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True, preexec_fn=default_signals)
    sleeper = None
    try:
        for _ in range(1200):
            if pidfile.exists() and pidfile.read_text().strip():
                break
            time.sleep(0.05)
        sleeper = int(pidfile.read_text())
        child.send_signal(signal.SIGINT)
        try:
            _, err = child.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            child.kill()
            _, err = child.communicate()
            pytest.fail(f"the child did not end within 60 s of SIGINT; its stderr:\n{err}")
        for _ in range(100):
            if not os.path.exists(f"/proc/{sleeper}") or "\tZ" in open(
                    f"/proc/{sleeper}/status").read():
                break
            time.sleep(0.05)
        assert "adaptivebook: compiling 'big' to C" in err
        assert not os.path.exists(f"/proc/{sleeper}") or "\tZ" in open(
            f"/proc/{sleeper}/status").read(), "the compiler outlived the interrupt"
    finally:
        if child.poll() is None:
            child.kill()
        if sleeper is not None:
            with __import__("contextlib").suppress(OSError):
                os.kill(sleeper, signal.SIGKILL)
