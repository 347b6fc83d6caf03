"""The native back end (adaptivebook.integration.native): whole runs and batches in C.

Measured on simulated trajectories: accuracy against a tight reference, restarts at
every jump, true peaks, the hand-off of stiff runs to CVODES, batches identical to
single runs, and what happens without a (working) compiler.
"""

import os
import sys

import numpy as np
import pytest

import adaptivebook as ab
from adaptivebook.core import engine
from adaptivebook.integration import native, sundials
from adaptivebook.sim.simulator import simulate_batch

pytestmark = pytest.mark.skipif(native.available() is not None,
                                reason=f"native back end unavailable: {native.available()}")
P = ab.paper


@pytest.fixture(scope="module")
def thm2():
    return P.section5_loops(which=("Theorem2",))["Theorem2"]


@pytest.fixture(scope="module")
def reference(thm2):
    """Section V, Theorem 2, 10 s at CVODES rtol 1e-13, atol 1e-20 (the accuracy yardstick)."""
    return ab.simulate(thm2, tf=P.TF, x0=P.X0, backend="sundials", rtol=1e-13, atol=1e-20)


def _rel(a, b):
    return np.abs(a - b) / np.maximum(np.abs(b), 1e-300)


def test_auto_takes_native_and_is_at_least_as_accurate_as_cvodes_default(thm2, reference):
    auto = ab.simulate(thm2, tf=P.TF, x0=P.X0)
    cv = ab.simulate(thm2, tf=P.TF, x0=P.X0, backend="sundials")
    assert auto.backend == "native" and "Dormand-Prince" in auto.backend_reason
    law = ab.laws.base.law_of(thm2.controller)  # the backstepping laws' own (3e-10, 1e-18)
    assert (auto.rtol, auto.atol) == law.default_tolerances("native")
    assert auto.rtol > sundials.DEFAULT_TOLERANCES["native"][0]
    want = reference.states[:, -1]
    e_nat, e_cv = _rel(auto.states[:, -1], want), _rel(cv.states[:, -1], want)
    assert np.max(e_nat) <= np.max(e_cv) and np.median(e_nat) <= np.median(e_cv)
    d_nat = ab.analysis.dissipation(auto).relative_margin
    assert d_nat <= max(ab.analysis.dissipation(cv).relative_margin, 1e-12)


def test_restarts_at_every_jump_and_states_are_continuous(thm2):
    res = ab.simulate(thm2, tf=2.5, x0=P.X0, backend="native")
    cuts = [s["t0"] for s in res.segments] + [res.segments[-1]["t1"]]
    np.testing.assert_allclose(cuts, [0.0, np.pi / 3, 2 * np.pi / 3, 2.5], atol=1e-12)
    assert all(s["method"] == "DOPRI5 (C)" and s["steps"] > 0 for s in res.segments)
    assert res.nfev == sum(s["nfev"] for s in res.segments)
    seg = np.asarray(res.segment_of)
    for k in range(1, len(res.segments)):  # the last sample of k-1 and the first of k
        i = np.flatnonzero(seg == k)[0]
        assert res.time[i - 1] == res.time[i]
        np.testing.assert_array_equal(res.states[:, i - 1], res.states[:, i])


def test_true_peak_of_u_matches_a_fine_reference(thm2):
    """|u| peaks at t ~ 0.0559 s between samples: found to 1e-6 of a 1e-6 s grid's value."""
    res = ab.simulate(thm2, tf=1.0, x0=P.X0, backend="native")
    fine = ab.simulate(thm2, tf=0.2, x0=P.X0, backend="sundials", rtol=1e-13, atol=1e-20,
                       n_points=200_001)
    peak = np.max(np.abs(ab.analysis.signal(res, "u")))
    want = np.max(np.abs(ab.analysis.signal(fine, "u")))
    assert abs(peak - want) <= 1e-6 * want
    # the sample grid alone misses it by more than that
    grid = ab.simulate(thm2, tf=1.0, x0=P.X0, backend="native", n_points=2001)
    on_grid = np.isin(grid.time, np.linspace(0, 1, 2001))
    assert want - np.max(np.abs(ab.analysis.signal(grid, "u")[on_grid])) > 1e-6 * want


def test_samples_between_steps_are_as_accurate_as_the_steps(thm2):
    """The uniform samples come from the continuous extension, not from steps landing on them.

    Every state at every uniform sample of 3 s agrees with a CVODES run at 1e-13 to 2e-7 of
    the state's scale, and 20,001 samples cost no more steps than 2,001 (the old driver
    landed a step on each: at least one step a sample).
    """
    ref = ab.simulate(thm2, tf=3.0, x0=P.X0, backend="sundials", rtol=1e-13, atol=1e-20)
    res = ab.simulate(thm2, tf=3.0, x0=P.X0, backend="native")
    grid = np.linspace(0.0, 3.0, 2001)
    a, b = np.isin(res.time, grid), np.isin(ref.time, grid)
    assert a.sum() >= 2001 and a.sum() == b.sum()
    np.testing.assert_array_equal(res.time[a], ref.time[b])
    scale = np.max(np.abs(ref.states), axis=1, keepdims=True)
    assert np.max(np.abs(res.states[:, a] - ref.states[:, b]) / scale) < 2e-7
    u_ref, u = ab.analysis.signal(ref, "u")[b], ab.analysis.signal(res, "u")[a]
    assert np.max(np.abs(u - u_ref)) < 2e-7 * np.max(np.abs(u_ref))
    steps = [sum(s["steps"] for s in ab.simulate(thm2, tf=3.0, x0=P.X0, backend="native",
                                                  n_points=n).segments) for n in (2001, 20001)]
    assert steps[1] < 2001 and steps[1] <= 1.05 * steps[0]


def test_true_peaks_of_the_states_found_in_c_match_cvodes_refinement(thm2):
    """ab_refine (C) and compiled.refine_peaks (Python, on CVODES) find the same true peaks:
    |u| and each |x_i| agree to 1e-6 (PEAK_RTOL), and the refined samples sit strictly
    inside their segments, in time order."""
    nat = ab.simulate(thm2, tf=2.5, x0=P.X0, backend="native")
    cv = ab.simulate(thm2, tf=2.5, x0=P.X0, backend="sundials", rtol=1e-13, atol=1e-20)
    for name in ("u", "x1", "x2"):
        a = np.max(np.abs(ab.analysis.signal(nat, name)))
        b = np.max(np.abs(ab.analysis.signal(cv, name)))
        assert abs(a - b) <= 1e-6 * b, name
    assert nat.time.size > 2001  # refined samples were added
    assert np.all(np.diff(nat.time) >= 0)
    seg = np.asarray(nat.segment_of)
    assert np.all(np.diff(seg) >= 0)
    for k, s in enumerate(nat.segments):
        t = nat.time[seg == k]
        assert t[0] == s["t0"] and t[-1] == s["t1"]


def test_a_stiff_run_is_handed_to_cvodes_and_says_so():
    import sympy as sp

    x1, x2, x3, x4 = sp.symbols("x1:5")
    s4 = ab.StrictFeedback([x1, x2, x3, x4], [[x1**2], [0], [0], [0]])
    c4 = ab.theorem1_controller(s4, lam=0.5, delta=0.0, k=1, Gamma=0.5, rho_hat0=0.5,
                                mu_max=1.5)
    loop = ab.closed_loop(s4.plant(theta=[0.5], b=1.5), c4)
    # auto: the law's rate estimate (kappa = 1.9e3 at x0: explicit steps below 1.7 ms) routes
    # it to CVODES before the run when the samples are farther apart (8 s / 2000 = 4 ms)
    res = ab.simulate(loop, tf=8.0, x0=[0.5, 0.0, 0.0, 0.0])
    assert res.backend == "sundials" and "fastest rate" in res.backend_reason
    # asked for: the explicit integrator finds it stiff and hands it on
    res = ab.simulate(loop, tf=2.0, x0=[0.5, 0.0, 0.0, 0.0], backend="native")
    assert res.backend == "sundials"
    assert "turned stiff" in res.backend_reason and "CVODES" in res.backend_reason
    # CVODES then runs at its own defaults, not at the law's looser native tolerances
    assert (res.rtol, res.atol) == sundials.DEFAULT_TOLERANCES["sundials"]
    # the Section V loops (kappa = 28.6: steps of 0.1 s allowed, samples 5 ms apart) stay native
    sec5 = P.section5_loops(which=("Theorem1",))["Theorem1"]
    assert ab.simulate(sec5, tf=1.0, x0=P.X0).backend == "native"


def test_a_batch_gives_the_numbers_of_single_runs(thm2):
    x0s = [[-1.0, 2.5], [0.5, -0.5], [2.0, 0.0]]
    jobs = [dict(loop=thm2, tf=3.0, x0=x) for x in x0s] + [dict(loop=thm2, tf=3.0, x0=[1.0])]
    out = simulate_batch(jobs)
    assert isinstance(out[-1], ab.core.validation.InputError)  # a bad job is its own result
    for x, res in zip(x0s, out):
        one = ab.simulate(thm2, tf=3.0, x0=x)
        assert res.backend == one.backend == "native"
        np.testing.assert_array_equal(res.time, one.time)
        np.testing.assert_array_equal(res.states, one.states)
        np.testing.assert_array_equal(res.outputs, one.outputs)


@pytest.mark.skipif(sys.platform == "win32", reason="ELF/Mach-O symbol visibility")
def test_the_library_exports_its_four_entry_points_and_hides_the_generated_code(thm2):
    """Hidden, the generated right-hand side and CasADi's helpers can be inlined into the
    steps (exported, gcc calls each through the PLT); the entry points stay callable."""
    from adaptivebook.sim.fused import FusedLoop

    f = FusedLoop(thm2, {})
    cdll = native.design(f, 0.0, 1.0, f.nout > f.nx).lib.cdll
    for name in ("ab_batch", "ab_refine", "ab_probe", "ab_outputs"):
        assert callable(getattr(cdll, name))
    for name in ("ab_rhs", "ab_out", "ab_u", "ab_rhs_sq", "ab_rhs_work", "ab_rhs_n_in"):
        with pytest.raises(AttributeError):
            getattr(cdll, name)


def test_batch_refuses_initial_states_of_the_wrong_size(thm2):
    from adaptivebook.sim.fused import FusedLoop

    f = FusedLoop(thm2, {})
    with pytest.raises(ValueError, match="entries"):
        native.integrate_batch([(f, [0.0, 1.0], [0.0, 1.0])])


def test_without_a_compiler_auto_takes_cvodes_and_says_why(thm2, monkeypatch):
    monkeypatch.setattr(ab.core.engine, "compiler", lambda: None)
    res = ab.simulate(thm2, tf=0.5, x0=P.X0)
    assert res.backend == "sundials" and "no C compiler" in res.backend_reason
    monkeypatch.undo()
    monkeypatch.setenv("ADAPTIVEBOOK_NATIVE", "0")
    res = ab.simulate(thm2, tf=0.5, x0=P.X0)
    assert res.backend == "sundials" and "ADAPTIVEBOOK_NATIVE" in res.backend_reason
    res = ab.simulate(thm2, tf=0.5, x0=P.X0, backend="native")
    assert res.backend == "sundials" and "ADAPTIVEBOOK_NATIVE" in res.backend_reason


@pytest.mark.skipif(engine._zig_command() is None,
                    reason="the ziglang wheel is not installed (adaptivebook[compiler])")
def test_without_a_c_toolchain_the_ziglang_wheel_builds_the_native_back_end(thm2, tmp_path):
    """No gcc, cc or clang on the PATH: zig's clang from the wheel builds the native library
    (in a fresh process, so nothing built before is reused), with the numbers of the
    system's compiler to the last bit. Its cache folder set where nothing can be made
    (zig 0.17 spins forever there), zig gets one inside the library's cache instead."""
    import subprocess

    code = ("import numpy as np, adaptivebook as ab\n"
            "from adaptivebook.core import engine\n"
            "print(engine.compiler_command()[1:])\n"
            "loop = ab.paper.section5_loops(which=('Theorem2',))['Theorem2']\n"
            "res = ab.simulate(loop, tf=2.0, x0=ab.paper.X0)\n"
            "print(res.backend)\n"
            f"np.save({str(tmp_path / 'states.npy')!r}, res.states)\n")
    env = {k: v for k, v in os.environ.items() if k != "CC"}
    env.update(PATH=str(tmp_path / "no-compilers-here"), ADAPTIVEBOOK_CACHE=str(tmp_path / "c"))
    if os.path.isdir("/proc/self"):
        env["ZIG_GLOBAL_CACHE_DIR"] = "/proc/self/no-such-folder"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.split("\n")[:2] == ["['cc', '-mcpu=baseline']", "native"], out.stdout
    assert list((tmp_path / "c").glob("ab_native_*.so"))  # built by zig, verified, cached
    if "ZIG_GLOBAL_CACHE_DIR" in env:
        assert (tmp_path / "c" / "zig" / "o").is_dir()  # zig's runtime, in a folder it can use
    if native.available() is None and not os.environ.get("CC"):  # the system's compiler
        want = ab.simulate(thm2, tf=2.0, x0=P.X0)
        assert want.backend == "native"
        np.testing.assert_array_equal(np.load(tmp_path / "states.npy"), want.states)


def test_a_compiler_that_writes_junk_is_caught_before_the_cache_trusts_it(thm2, monkeypatch,
                                                                          tmp_path):
    fake = tmp_path / "cc"
    fake.write_text("#!/bin/sh\nwhile [ $# -gt 0 ]; do [ \"$1\" = -o ] && echo junk > \"$2\";"
                    " shift; done\nexit 0\n")
    fake.chmod(0o755)
    monkeypatch.setenv("CC", str(fake))
    monkeypatch.setenv("ADAPTIVEBOOK_CACHE", str(tmp_path / "cache"))
    loop = P.section5_loops(which=("AC",))["AC"]  # its own design: nothing cached for it yet
    res = ab.simulate(loop, tf=0.5, x0=P.X0, backend="native")  # said, not warned
    assert res.backend == "sundials" and "could not be built" in res.backend_reason
    assert "not usable" in res.backend_reason
    assert not list((tmp_path / "cache").glob("ab_native_*.json"))  # no manifest written


def test_a_failed_certificate_on_native_is_rerun_on_cvodes(thm2, monkeypatch):
    law = ab.laws.base.law_of(thm2.controller)
    real = type(law).certify

    def certify(self, res):  # an injected fault: the native run's identity "fails"
        return "the identity is off by 1 (injected)" if res.backend == "native" else real(
            self, res)
    monkeypatch.setattr(type(law), "certify", certify)
    for backend in ("auto", "native"):
        res = ab.simulate(thm2, tf=1.0, x0=P.X0, backend=backend)
        assert res.backend == "sundials"
        assert res.backend_reason.startswith("the native run failed its certificate")


def test_refined_samples_merge_in_segment_then_time_order():
    from adaptivebook.integration.compiled import with_refined

    rng = np.random.default_rng(3)
    # two segments [0, 1] and [1, 2]: the jump instant t = 1 is sampled by both
    T = np.array([0.0, 0.25, 0.5, 0.75, 1.0, 1.0, 1.5, 2.0])
    SO = np.array([0, 0, 0, 0, 0, 1, 1, 1])
    XS = np.arange(T.size, dtype=float)[None, :]
    inside = [(np.sort(rng.uniform(0.0, 1.0, 5)), 0), (np.sort(rng.uniform(1.0, 2.0, 4)), 1)]
    extra = [(t, -np.ones((1, t.size)), k) for t, k in inside]
    t, x, so = with_refined(T, XS, SO, extra)
    key = np.lexsort((np.concatenate([T] + [e[0] for e in extra]),
                      np.concatenate([SO] + [np.full(e[0].size, e[2]) for e in extra])))
    assert np.array_equal(t, np.concatenate([T] + [e[0] for e in extra])[key])
    assert np.all(np.diff(so) >= 0) and np.all(np.diff(t) >= 0)
    # a refined time of segment 0 that rounded onto the jump instant stays in segment 0's
    # samples, before segment 1's sample at the same instant
    t, x, so = with_refined(T, XS, SO, [(np.array([0.9, 1.0]), -np.ones((1, 2)), 0)])
    assert np.all(np.diff(so) >= 0)
    at = np.flatnonzero(t == 1.0)
    assert so[at].tolist() == [0, 0, 1] and x[0, at[-1]] == 5.0
