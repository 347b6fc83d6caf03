"""Benchmark: SUNDIALS CVODE called from C on the Section V loop of bench_simulate.py.

A candidate of the compiled-integration issue that is not a project dependency:
``bench_simulate.hand_rhs`` (wing rock + Theorem 2, Section V, 10 s) written in C
(``cvode_wingrock.c``, next to this script) with its Jacobian written out by hand,
integrated by CVODE (BDF, Newton, dense linear solver) over the segments between the
jumps of sgn(sin 3t) (``merged_breakpoints([P.THETA, P.B], 0, tf)``, the cuts of
``hand_simulate``), ``CVodeReInit`` at every cut, the sign of each segment held over it
(its value at the midpoint). One ``wr_run`` call through ctypes is one whole run:
context, vectors, solver and matrix are made and freed inside it.

Before timing, the script checks the C right-hand side against ``hand_rhs`` and the
analytic Jacobian against central differences of the C right-hand side (it exits when
either check fails). Tolerances 1e-12/1e-20, 1e-10/1e-18 and 1e-8/1e-16 with the
analytic Jacobian, and 1e-10/1e-18 with CVODE's difference-quotient Jacobian.

"error" is the relative error of x(10) (largest of the two components) and of xi(10)
against ``hand_simulate(tf, 1e-12, 1e-20, "LSODA")``, the yardstick of the benchmark
table; "x*, xi*" the same against ``hand_simulate(tf, 1e-13, 1e-22, "LSODA")``, with
the yardstick's own error printed (about 5e-8 in x(10), 1e-11 in xi(10) when written:
errors below it in the first columns are the yardstick's). Times: interleaved rounds
(best and median) of every variant, the baseline
``hand_simulate(tf, 1e-8, 1e-16, "LSODA", dense=False)`` and the library's default
``ab.simulate(loop, tf=10, x0=P.X0)`` in the same process, pinned to one CPU.

SUNDIALS is not a dependency of the project: on Debian ``apt-get install
libsundials-dev`` (6.4.1 when written); the script exits with a message when the
compiler, the headers or the libraries are missing. ``--cc`` and ``--cflags`` pick the
compiler and its flags (``CPATH``/``LIBRARY_PATH`` for a SUNDIALS elsewhere).

    python benchmarks/bench_cvode_c.py [--rounds 11]

Prints the load average before and after; asserts nothing about time.
"""

import argparse
import ctypes
import os
import shutil
import subprocess
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import bench_simulate as B  # noqa: E402
from bench_simulate import DELTA, EPS, K2, LAM, C, G, P, interleaved, rel_errors  # noqa: E402

from adaptivebook.model.signals import merged_breakpoints  # noqa: E402

SOURCE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "cvode_wingrock.c")
LIBS = ["-lsundials_cvode", "-lsundials_nvecserial", "-lsundials_sunmatrixdense",
        "-lsundials_sunlinsoldense", "-lm"]
MAX_STEPS = 200_000
STATS = ("steps", "rhs", "jac", "lsetups", "etf", "newton", "ncf", "dq_rhs")
NO_SUNDIALS = ("bench_cvode_c: SUNDIALS CVODE (headers and libraries) not found; "
               "install it apart, e.g. `apt-get install libsundials-dev` on Debian, or set "
               "CPATH/LIBRARY_PATH to a SUNDIALS 6.x install")

D = ctypes.POINTER(ctypes.c_double)
L = ctypes.POINTER(ctypes.c_long)


def sundials_version():
    """SUNDIALS_VERSION from the installed sundials_config.h, or None."""
    for d in os.environ.get("CPATH", "").split(os.pathsep) + ["/usr/local/include",
                                                            "/usr/include"]:
        f = os.path.join(d, "sundials", "sundials_config.h")
        if d and os.path.exists(f):
            for line in open(f):
                if line.startswith("#define SUNDIALS_VERSION "):
                    return line.split()[2].strip('"')
    return None


def build(cc, cflags):
    """Compile cvode_wingrock.c into a shared library in a temporary folder; load it."""
    if shutil.which(cc) is None:
        sys.exit(f"bench_cvode_c: no C compiler {cc!r} (--cc)")
    out = tempfile.mkdtemp(prefix="bench_cvode_c_")
    so = os.path.join(out, "cvode_wingrock.so")
    cmd = [cc, *cflags.split(), "-shared", "-fPIC", SOURCE, "-o", so, *LIBS]
    t0 = time.perf_counter()
    r = subprocess.run(cmd, capture_output=True, text=True)
    dt = time.perf_counter() - t0
    if r.returncode != 0:
        msg = r.stderr.strip()
        if ("cvode.h" in msg or "sundials" in msg or "nvector" in msg
                or "sunlinsol" in msg or "sunmatrix" in msg):
            sys.exit(f"{NO_SUNDIALS}\n{' '.join(cmd)}\n{msg}")
        sys.exit(f"bench_cvode_c: compiling {SOURCE} failed:\n{' '.join(cmd)}\n{msg}")
    try:
        lib = ctypes.CDLL(so)
    except OSError as exc:  # e.g. a static-only SUNDIALS without its shared libraries
        sys.exit(f"{NO_SUNDIALS}\n{exc}")
    finally:
        shutil.rmtree(out, ignore_errors=True)  # the loaded library stays mapped
    lib.wr_rhs.argtypes = [D, ctypes.c_double, ctypes.c_double, D, D]
    lib.wr_jac.argtypes = [D, ctypes.c_double, ctypes.c_double, D, D]
    lib.wr_run.argtypes = [D, ctypes.c_int, D, D, D, ctypes.c_double, ctypes.c_double,
                           ctypes.c_int, ctypes.c_long, D, L]
    lib.wr_run.restype = ctypes.c_int
    return lib, dt, " ".join(cmd)


def ptr(a):
    return a.ctypes.data_as(D)


PARS = np.array([*(float(v) for v in P.THETA_NOMINAL), K2, LAM, DELTA, EPS, G, C])


def c_rhs(lib, sq, t, X):
    X, F = np.ascontiguousarray(X, dtype=float), np.empty(5)
    lib.wr_rhs(ptr(PARS), sq, t, ptr(X), ptr(F))
    return F


def c_jac(lib, sq, t, X):
    X, J = np.ascontiguousarray(X, dtype=float), np.empty((5, 5))
    lib.wr_jac(ptr(PARS), sq, t, ptr(X), ptr(J))
    return J


def check(lib, n=40, seed=0):
    """C right-hand side = hand_rhs; analytic Jacobian = central differences (exit if not)."""
    rng = np.random.default_rng(seed)
    worst_f = worst_j = 0.0
    for _ in range(n):
        t = rng.uniform(0.0, 10.0)
        if abs(np.sin(3 * t)) < 1e-3:
            continue
        sq = float(np.sign(np.sin(3 * t)))
        X = np.concatenate([rng.uniform(-2, 2, 2), rng.uniform(-40, 5, 2),
                            rng.uniform(-1.5, 1.5, 1)])
        F, Fh = c_rhs(lib, sq, t, X), np.array(B.hand_rhs(t, X))
        worst_f = max(worst_f, float(np.max(np.abs(F - Fh)) / np.max(np.abs(Fh))))
        J = c_jac(lib, sq, t, X)
        Jd = np.empty((5, 5))
        for j in range(5):
            h = 1e-6 * max(1.0, abs(X[j]))
            e = np.zeros(5)
            e[j] = h
            Jd[:, j] = (c_rhs(lib, sq, t, X + e) - c_rhs(lib, sq, t, X - e)) / (2 * h)
        scale = np.maximum(np.abs(Jd), np.max(np.abs(Jd), axis=1, keepdims=True) * 1e-9)
        worst_j = max(worst_j, float(np.max(np.abs(J - Jd) / scale)))
    if worst_f > 1e-13:
        sys.exit(f"bench_cvode_c: the C right-hand side differs from hand_rhs ({worst_f:.1e})")
    if worst_j > 1e-5:
        sys.exit(f"bench_cvode_c: the analytic Jacobian differs from central differences "
                 f"({worst_j:.1e})")
    return worst_f, worst_j


def cvode_run(lib, tf, rtol, atol, analytic=True):
    """fn() -> (X(tf), stats dict): one wr_run call, every segment."""
    cuts = np.array([0.0] + merged_breakpoints([P.THETA, P.B], 0.0, tf) + [tf])
    signs = np.sign(np.sin(3 * (cuts[:-1] + cuts[1:]) / 2))
    X0 = np.array([*P.X0, 0.0, 0.0, 0.0])
    Xout, st = np.empty(5), np.zeros(8, dtype=np.int64)
    args = (ptr(PARS), len(cuts) - 1, ptr(cuts), ptr(signs), ptr(X0), rtol, atol,
            int(analytic), MAX_STEPS, ptr(Xout), st.ctypes.data_as(L))
    run = lib.wr_run

    def fn():
        flag = run(*args)
        if flag != 0:
            raise RuntimeError(f"CVODE failed, flag {flag} ({rtol:g}/{atol:g})")
        return Xout.copy(), dict(zip(STATS, (int(v) for v in st)))
    return fn




def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--rounds", type=int, default=11)
    ap.add_argument("--cc", default=os.environ.get("CC", "cc"))
    ap.add_argument("--cflags", default="-O2")
    args = ap.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    print(f"load average before: {os.getloadavg()}")
    lib, build_s, cmd = build(args.cc, args.cflags)
    print(f"SUNDIALS {sundials_version() or '?'}; built in {build_s:.2f} s: {cmd}")
    wf, wj = check(lib)
    print(f"checks: C right-hand side vs hand_rhs {wf:.1e} (relative); analytic Jacobian vs "
          f"central differences {wj:.1e} (relative, entrywise)")
    tf = P.TF
    loop, ref_x, fine_x, fns = B.yardsticks(tf)
    base, libd = B.BASELINE, B.LIBRARY
    variants = {}
    for rtol, atol in ((1e-12, 1e-20), (1e-10, 1e-18), (1e-8, 1e-16)):
        tol = f"{rtol:.0e}/{atol:.0e}".replace("e-0", "e-")
        variants[f"CVODE BDF from C, analytic Jacobian, {tol}"] = cvode_run(lib, tf, rtol, atol)
    variants["CVODE BDF from C, DQ Jacobian, 1e-10/1e-18"] = cvode_run(lib, tf, 1e-10, 1e-18,
                                                                       analytic=False)
    fns.update(variants)
    out, best, med = interleaved(fns, args.rounds)  # warm first: the library builds its C
    print(f"\nSection V, Theorem 2, tf = {tf:g} s; {args.rounds} interleaved rounds, one CPU; "
          "error against hand_simulate LSODA 1e-12/1e-20")
    print(f"{'variant':52s} {'best ms':>8s} {'med ms':>8s} {'/base':>6s} {'/lib':>6s} "
          f"{'steps':>6s} {'RHS':>6s} {'Jac':>5s} {'setup':>5s} {'err x':>8s} {'err xi':>8s} "
          f"{'x*':>8s} {'xi*':>8s}")
    for k in fns:
        r = out[k]
        if k == base:
            x, cols = r[0], f"{'':6s} {r[1]:6d} {'':5s} {'':5s}"
        elif k == libd:
            x, cols = r.states[:, -1], f"{'':6s} {r.nfev:6d} {'':5s} {'':5s}"
        else:
            x, s = r
            cols = (f"{s['steps']:6d} {s['rhs'] + s['dq_rhs']:6d} {s['jac']:5d} "
                    f"{s['lsetups']:5d}")
        ex, exi = rel_errors(x, ref_x)
        fx, fxi = rel_errors(x, fine_x)
        print(f"{k:52s} {best[k] * 1e3:8.3f} {med[k] * 1e3:8.3f} {med[k] / med[base]:6.3f} "
              f"{med[k] / med[libd]:6.3f} {cols} {ex:8.1e} {exi:8.1e} {fx:8.1e} {fxi:8.1e}")
    print("ratios are of medians; RHS: right-hand-side calls (for CVODE with the DQ "
          "Jacobian including its difference-quotient calls); Jac: Jacobian evaluations; "
          "setup: linear-solver setups")
    for k in variants:
        s = out[k][1]
        print(f"  {k}: error-test failures {s['etf']}, Newton iterations {s['newton']}, "
              f"Newton convergence failures {s['ncf']}, DQ-Jacobian RHS calls {s['dq_rhs']}")
    B.print_yardstick(ref_x, fine_x, out[libd].backend)


if __name__ == "__main__":
    main()
