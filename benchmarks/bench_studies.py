"""Benchmark (c): parameter studies -- per-run overhead and the speedup of the executors.

1. Overhead: one Section V run of each controller through ``studies.run_one``
   (rebuild plant, controller and loop from the description, the a priori
   bound, simulate, reduce to the figures of merit) against a bare
   ``ab.simulate`` of a loop built once, interleaved, median of ``--repeat``.
2. Speedup: the CLI's default study (Section V, all three controllers per run)
   with ``--runs`` runs on the serial, process and Dask (LocalCluster,
   processes) executors with ``--workers`` workers; the Dask cluster's start-up
   is timed apart. The tables are checked to be identical.
3. The time of 10^4 runs, extrapolated from the measured throughput.
4. ``--parts``: runs/s of the default study in process (serial, best of ``--repeat``) and
   its milliseconds per run by component (each stage timed exclusive of the others).
5. ``--backend``: the back end of the study's simulations (``study.sim``);
   ``--compare`` runs the default study on the serial and process executors with
   both back ends, interleaved, and extrapolates 10^4 runs on ``--workers`` cores
   (CVODES integrators are built once per worker process and reused by its runs).

Prints a Markdown section; asserts nothing about time. The machine's load
average is printed before and after (other processes share the cores).

    python benchmarks/bench_studies.py [--runs 200] [--workers 2] [--tf 10] [--repeat 5]
    python benchmarks/bench_studies.py --compare [--runs 200] [--workers 2]
    python benchmarks/bench_studies.py --headline [--runs 300] [--workers 2]
    python benchmarks/bench_studies.py --parts [--runs 60] [--repeat 3]
"""

import argparse
import dataclasses
import os
import statistics
import time

import numpy as np
import pandas as pd

import adaptivebook as ab
from adaptivebook import studies

P = ab.paper


def overhead(repeat: int, tf: float) -> list[dict]:
    study = studies.Study("section5", runs=1, tf=tf)   # the paper's settings, nothing varies
    loops = P.section5_loops()
    rows = []
    for c in P.CONTROLLERS:
        studies.run_one(study, 0, c)                  # warm: design cached in this process
        ab.simulate(loops[c], tf=tf, x0=P.X0)
        bare, full = [], []
        for _ in range(repeat):                       # interleaved
            t0 = time.perf_counter()
            ab.simulate(loops[c], tf=tf, x0=P.X0)
            bare.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            row, _ = studies.run_one(study, 0, c)
            full.append(time.perf_counter() - t0)
            assert row["status"] == "ok", row["reason"]
        b, f = statistics.median(bare), statistics.median(full)
        rows.append(dict(controller=c, bare=b, study=f, overhead=f - b, ratio=f / b))
    return rows


def speedups(runs: int, workers: int, tf: float, report) -> dict:
    """Time the three executors; ``report(name, workers, startup, wall)`` after each."""
    from dask.distributed import Client, LocalCluster

    study = studies.default_study(runs=runs, seed=0, tf=tf)
    t0 = time.perf_counter()
    serial = studies.run_study(study, executor="serial")
    report("serial", 1, 0.0, time.perf_counter() - t0)
    t0 = time.perf_counter()
    proc = studies.run_study(study, executor="process", workers=workers)
    report("process", workers, 0.0, time.perf_counter() - t0)
    t0 = time.perf_counter()
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                      dashboard_address=":0") as cluster, Client(cluster) as client:
        client.run(lambda: __import__("adaptivebook.apps.studies"))   # workers import the library
        startup = time.perf_counter() - t0
        t1 = time.perf_counter()
        dsk = studies.run_study(study, executor="dask", client=client)
        report("dask", workers, startup, time.perf_counter() - t1)
    for name, res in (("process", proc), ("dask", dsk)):
        pd.testing.assert_frame_equal(serial.table, res.table, check_exact=True)
        assert np.array_equal(serial.traces, res.traces, equal_nan=True), name
    return dict(failed=int((serial.table.status != "ok").sum()), sims=len(serial.table))


def _children_cpu() -> float:
    """CPU seconds of the finished child processes (the pool's workers)."""
    import resource

    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def compare(runs: int, workers: int, tf: float) -> None:
    """The default study on both back ends, serial and process pool.

    Wall time depends on what else runs on the cores; CPU time per run does much less:
    the last column extrapolates 10^4 runs from it, as if the workers had their cores.
    """
    base = studies.default_study(runs=runs, seed=0, tf=tf)
    print(f"\nThe default study on both back ends, {runs} runs x 3 controllers, horizon "
          f"{tf:g} s (load average before: {os.getloadavg()[0]:.1f}):\n")
    print("| back end | executor | workers | wall (s) | per run (s) | CPU-s per run | failed | "
          "10^4 runs on the workers, extrapolated: wall | from CPU time |")
    print("|---|---|---|---|---|---|---|---|---|", flush=True)
    tables = {}
    for executor, nw in (("serial", 1), ("process", workers)):
        for backend in ("scipy", "sundials", "native"):
            study = dataclasses.replace(base, sim={"backend": backend})
            kw = {} if executor == "serial" else {"workers": nw}
            c0, k0 = time.process_time(), _children_cpu()
            t0 = time.perf_counter()
            res = studies.run_study(study, executor=executor, **kw)
            wall = time.perf_counter() - t0
            cpu = (time.process_time() - c0) + (_children_cpu() - k0)
            tables[backend, executor] = res.table
            failed = int((res.table.status != "ok").sum())
            per, cpu_per = wall / runs, cpu / runs
            print(f"| {backend} | {executor} | {nw} | {wall:.1f} | {per:.3f} | {cpu_per:.3f} | "
                  f"{failed} | {per * 1e4 / 60:.1f} min | {cpu_per * 1e4 / nw / 60:.1f} min |",
                  flush=True)
    for executor in ("serial", "process"):
        a, b = tables["scipy", executor], tables["sundials", executor]
        ok = (a.status == "ok") & (b.status == "ok")
        num = [c for c in a.columns if a[c].dtype.kind == "f" and c in b.columns]
        diff = {}
        for c in num:  # relative, where the value is above what atol 1e-14 resolves
            big = ok & (np.abs(a[c]) > 1e-10)
            if big.any():
                diff[c] = float(np.nanmax(np.abs(a.loc[big, c] - b.loc[big, c])
                                          / np.abs(a.loc[big, c])))
        worst = sorted(diff.items(), key=lambda kv: -kv[1])[:4]
        print(f"\n{executor}: largest relative differences scipy vs sundials over the "
              f"{int(ok.sum())} runs both finished (values above 1e-10): "
              + ", ".join(f"{c} {v:.1e}" for c, v in worst))
    for backend in ("sundials", "native"):
        pd.testing.assert_frame_equal(tables[backend, "serial"], tables[backend, "process"],
                                      check_exact=True)
    print("sundials and native: serial and process tables are identical (checked).")
    print(f"Load average after: {os.getloadavg()[0]:.1f}.")


def headline(runs: int, workers: int) -> None:
    """The CLI study against hand-written scipy runs of the three controllers.

    ``adaptivebook study --runs RUNS --executor serial`` (a fresh interpreter: imports,
    three controllers a run, Parquet and figures) and the same with the process
    executor, against RUNS x 3 hand-written scipy runs (the Theorem 2 loop of
    bench_simulate.py, LSODA 1e-8/1e-16, stands for each controller: AC and Theorem 1
    have fewer states). Throughput in runs/s/core from an in-process serial study.
    """
    import subprocess
    import sys
    import tempfile

    sys.path.insert(0, os.path.dirname(__file__))
    import bench_simulate as B

    print(f"\n## The CLI study, {runs} runs (load average before: {os.getloadavg()[0]:.2f})\n")
    B.hand_simulate(10.0, 1e-8, 1e-16, "LSODA", dense=False)
    hand = []
    for _ in range(7):
        t0 = time.perf_counter()
        B.hand_simulate(10.0, 1e-8, 1e-16, "LSODA", dense=False)
        hand.append(time.perf_counter() - t0)
    t_hand = statistics.median(hand) * 3 * runs
    print(f"hand-written scipy: {statistics.median(hand) * 1e3:.1f} ms a run, "
          f"{runs} x 3 runs = {t_hand:.1f} s\n")
    print("| command | wall (s) | vs hand-written |")
    print("|---|---|---|")
    for executor in ("serial", "process"):
        with tempfile.TemporaryDirectory() as tmp:
            cmd = [sys.executable, "-m", "adaptivebook", "study", "--runs", str(runs),
                   "--executor", executor, "--workers", str(workers), "--out",
                   os.path.join(tmp, "study"), "--quiet"]
            t0 = time.perf_counter()
            subprocess.run(cmd, check=True)
            wall = time.perf_counter() - t0
        print(f"| `adaptivebook study --runs {runs} --executor {executor}` | {wall:.1f} | "
              f"{wall / t_hand:.2f} |", flush=True)
    st = studies.default_study(runs=runs, seed=0)
    studies.run_study(studies.default_study(runs=2), executor="serial")  # warm: designs built
    c0 = time.process_time()
    res = studies.run_study(st, executor="serial")
    cpu = time.process_time() - c0
    rate = runs / cpu
    print(f"\nin process, serial: {cpu:.1f} CPU-s for {runs} runs x 3 controllers: "
          f"{rate:.1f} runs/s/core ({3 * rate:.0f} simulations/s/core), "
          f"{int((res.table.status != 'ok').sum())} failed")
    print(f"10^5 runs on {workers} cores, from this throughput: "
          f"{1e5 / (rate * workers) / 60:.1f} min")
    print(f"load average after: {os.getloadavg()[0]:.2f}")


#: the stages of a study's run, timed by --parts: (module path, attribute, label)
STAGES = [
    ("adaptivebook.apps.studies", "_prepare_run", "params and signals (once per run)"),
    ("adaptivebook.apps.studies", "_shared_controller", "controller (built or reused)"),
    ("adaptivebook.apps.studies", "_checked_signals", "per-controller signal checks"),
    ("adaptivebook.apps.studies", "lyapunov_bound", "V_bound (without the Nussbaum budget)"),
    ("adaptivebook.apps.studies", "nussbaum_budget", "Nussbaum budget (Theorem 2)"),
    ("adaptivebook.model.systems", "StrictFeedback.plant", "plant"),
    ("adaptivebook.sim.simulator", "closed_loop", "closed_loop"),
    ("adaptivebook.sim.simulator", "_prepare", "simulate_batch: _prepare"),
    ("adaptivebook.integration.native", "integrate_batch", "simulate_batch: native integration"),
    ("adaptivebook.integration.native", "Design.call", "native: the batch's C call"),
    ("adaptivebook.integration.native", "_refine", "native: true peaks (the C refinement)"),
    ("adaptivebook.integration.native", "_outputs_of", "native: outputs at the samples (C)"),
    ("adaptivebook.sim.simulator", "check_run", "_prepare: check_run (with the estimate)"),
    ("adaptivebook.sim.simulator", "_route", "_prepare: the fused loop (route)"),
    ("adaptivebook.laws.base", "Law.certify", "_finish: the certificate"),
    ("adaptivebook.evaluation.analysis", "decay_rate", "merits: decay rate"),
    ("adaptivebook.sim.simulator", "_finish", "simulate_batch: _finish (certificate)"),
    ("adaptivebook.sim.simulator", "simulate_batch", "simulate_batch: the rest"),
    ("adaptivebook.apps.studies", "_dissipation_margin", "merits: dissipation margin"),
    ("adaptivebook.evaluation.analysis", "state_norm", "merits: state norm"),
    ("adaptivebook.apps.studies", "_merits", "merits: the rest"),
    ("adaptivebook.apps.studies", "StudyResult.from_rows", "table (from_rows)"),
    ("adaptivebook.apps.studies", "run_many", "run_many: the rest"),
]


def parts(runs: int, repeat: int) -> None:
    """runs/s of the default study, serial in process, and ms per run by stage.

    Each stage is wrapped by a timer that counts its time without the wrapped stages it
    calls; the wrappers are removed afterwards. The best of ``repeat`` studies is shown.
    """
    import collections
    import functools
    import importlib
    import subprocess

    total = collections.defaultdict(float)
    inner = []
    undo = []
    for mod_name, attr, label in STAGES:
        owner = importlib.import_module(mod_name)
        *path, name = attr.split(".")
        for part in path:
            owner = getattr(owner, part)
        if not hasattr(owner, name):
            continue
        f = getattr(owner, name)

        def timed(*a, _f=f, _label=label, **k):
            t0 = time.perf_counter()
            inner.append(0.0)
            try:
                return _f(*a, **k)
            finally:
                dt, below = time.perf_counter() - t0, inner.pop()
                total[_label] += dt - below
                if inner:
                    inner[-1] += dt
        setattr(owner, name, functools.wraps(f)(timed) if callable(f) else f)
        undo.append((owner, name, f))
    try:
        studies.run_study(studies.default_study(runs=6, seed=1), executor="serial")  # warm
        best = None
        for _ in range(repeat):
            total.clear()
            load = os.getloadavg()[0]
            t0 = time.perf_counter()
            studies.run_study(studies.default_study(runs=runs, seed=0), executor="serial")
            wall = time.perf_counter() - t0
            if best is None or wall < best[0]:
                best = (wall, dict(total), load)
    finally:
        for owner, name, f in undo:
            setattr(owner, name, f)
    wall, got, load = best
    print(f"\nThe default study in process, serial, {runs} runs x 3 controllers (best of "
          f"{repeat}; load average {load:.2f} before it): {runs / wall:.1f} runs/s, "
          f"{1e3 * wall / runs:.1f} ms a run\n")
    print("| stage | ms per run |")
    print("|---|---|")
    for label, v in sorted(got.items(), key=lambda kv: -kv[1]):
        print(f"| {label} | {1e3 * v / runs:.2f} |")
    print(f"| (not in a stage) | {1e3 * (wall - sum(got.values())) / runs:.2f} |")
    print("\n" + subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip())


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=200)
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--tf", type=float, default=10.0)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--compare", action="store_true",
                    help="the default study on both back ends (serial and process) only")
    ap.add_argument("--headline", action="store_true",
                    help="the CLI study against hand-written scipy runs only")
    ap.add_argument("--parts", action="store_true",
                    help="runs/s in process and ms per run by stage only (--runs, --repeat)")
    args = ap.parse_args()
    if args.parts:
        return parts(args.runs, args.repeat)
    if args.headline:
        return headline(args.runs, args.workers)
    if args.compare:
        return compare(args.runs, args.workers, args.tf)
    load0 = os.getloadavg()
    print(f"## (c) Studies\n\n`python benchmarks/bench_studies.py --runs {args.runs} "
          f"--workers {args.workers}` ({os.cpu_count()} cores; load average before: "
          f"{load0[0]:.1f}, {load0[1]:.1f}, {load0[2]:.1f})\n")
    print(f"Per-run overhead, Section V, paper's settings, horizon {args.tf:g} s, median of "
          f"{args.repeat} interleaved:\n")
    print("| controller | bare `simulate` (s) | `studies.run_one` (s) | overhead (s) | ratio |")
    print("|---|---|---|---|---|")
    for r in overhead(args.repeat, args.tf):
        print(f"| {r['controller']} | {r['bare']:.3f} | {r['study']:.3f} | {r['overhead']:.3f} | "
              f"{r['ratio']:.2f} |")
    print(f"\nThe default study, {args.runs} runs x 3 controllers, horizon {args.tf:g} s:\n")
    print("| executor | workers | start-up (s) | wall (s) | per run (s) | speedup | "
          "10^4 runs, extrapolated |")
    print("|---|---|---|---|---|---|---|", flush=True)
    base = {}

    def report(name, nw, startup, wall):
        base.setdefault("serial", wall)
        per = wall / args.runs
        print(f"| {name} | {nw} | {startup:.1f} | {wall:.1f} | {per:.3f} | "
              f"{base['serial'] / wall:.2f} | {(startup + per * 1e4) / 60:.0f} min |", flush=True)

    sp = speedups(args.runs, args.workers, args.tf, report)
    print(f"\n{sp['sims']} simulations ({sp['failed']} failed); the serial, process and Dask "
          "tables are identical (checked).")
    load1 = os.getloadavg()
    print(f"\nLoad average after: {load1[0]:.1f}, {load1[1]:.1f}, {load1[2]:.1f}.")


if __name__ == "__main__":
    main()
