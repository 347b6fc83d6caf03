"""Run notebooks with constants other than the shipped ones, one at a time, and tabulate.

For the teacher preparing a lab (not shipped to students): each case is a notebook, the
constants papermill injects, what the screen must say (``says``: every substring must be
printed or be in the error) and what it must not (``not_says``), and whether the run is
expected to stop (``stops``: the notebook ends with an error naming the constant). The table
has: ran (to the end, or the error's type), seconds, true on screen (the expectations met).

    PYTHONPATH=$PWD python teacher/papermill_table.py [--only 01,05] [--out table.md]
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
NB = ROOT / "notebooks"
PASSED = "all assertions passed"

# (notebook, params, says, not_says, stops)
CASES = [
    # 01: the cases
    ("01_introduction", dict(DELTA=0.5), ["Assumption 1 is broken", "does not apply"], [PASSED],
     False),
    ("01_introduction", dict(GAMMA=5.0, GAMMA_BIG=50.0), ["not observed on this run"], [], False),
    ("01_introduction", dict(K=2.0), [PASSED], [], False),
    ("01_introduction", dict(K="[2, 1]", LAM=1.0), [PASSED], [], False),
    ("01_introduction", dict(RHO_HAT0=0.3), ["RHO_HAT0 = 0.3", "Assumption 2"], [], True),
    ("01_introduction", dict(K="fast"), ["K = 'fast'"], [], True),
    ("01_introduction", dict(GAMMA=1e-7), [PASSED], [], False),
    ("01_introduction", dict(X0=[0.5, -0.5], TF=8.0), [PASSED], [], False),
    # 05
    ("05_theorem1_backstepping", dict(GAMMA=1e-7), [PASSED], ["fails on this run"], False),
    ("05_theorem1_backstepping", dict(K=2.0), [PASSED], [], False),
    ("05_theorem1_backstepping", dict(DELTA=0.3), ["Assumption 1 is broken"], [PASSED], False),
    ("05_theorem1_backstepping", dict(THETA_REL=0.03), ["Assumption 1 is broken"], [PASSED], False),
    ("05_theorem1_backstepping", dict(GAMMA=10.0, TF=8.0), [PASSED], [], False),
    ("05_theorem1_backstepping", dict(LAM=2.0, TF=6.0), [PASSED], [], False),
    ("05_theorem1_backstepping", dict(K=[1.0, 2.0, 3.0]), ["K = [1.0, 2.0, 3.0]"], [], True),
    ("05_theorem1_backstepping", dict(GAMMA_RHO=0.1, EPS_PSI=4.0), [PASSED], [], False),
    # 06
    ("06_theorem2_nussbaum", dict(K=2.0), [PASSED], [], False),
    ("06_theorem2_nussbaum", dict(GAMMA=1e-7), [PASSED], [], False),
    ("06_theorem2_nussbaum", dict(DELTA=0.45), ["Assumption 1 is broken"], [PASSED], False),
    ("06_theorem2_nussbaum", dict(XI0=-1.0), ["XI0 = -1.0"], [], True),
    ("06_theorem2_nussbaum", dict(LAM=1.0, TF=6.0), [PASSED], [], False),
    ("06_theorem2_nussbaum", dict(B_NEG=-2.0), ["B_NEG = -2.0: got one number"], [], True),
    ("06_theorem2_nussbaum", dict(THETA_REL=0.3), ["Assumption 1 is broken"], [PASSED], False),
    # 07
    # with changed constants 07 asserts the guarantees and prints its judgements of the paper
    ("07_section5_wing_rock", dict(K=2.0, TF=6.0, EPS_SWEEP=[0.5, 2.0], GRHO_SWEEP=[0.5, 2.0]),
     ["all guarantees hold"], ["np.float64", "Assumption 1 is broken"], False),
    ("07_section5_wing_rock", dict(GAMMA=1e-7, TF=6.0, EPS_SWEEP=[0.5, 2.0],
                                   GRHO_SWEEP=[0.5, 2.0]), ["all guarantees hold"],
     ["np.float64", "fails on this run"], False),
    ("07_section5_wing_rock", dict(DELTA=0.5, TF=6.0, EPS_SWEEP=[0.5, 2.0],
                                   GRHO_SWEEP=[0.5, 2.0]), ["Assumption 1 is broken"], [PASSED],
     False),
    ("07_section5_wing_rock", dict(EPS_SWEEP=[4.0, 1.0]), ["EPS_SWEEP"], [], True),
    ("07_section5_wing_rock", dict(THETA_REL=0.03, TF=6.0, EPS_SWEEP=[0.5, 2.0],
                                   GRHO_SWEEP=[0.5, 2.0]), ["Assumption 1 is broken"],
     [PASSED, "all guarantees hold"], False),
    # 10
    ("10_higher_order", dict(N=5), ["The run is skipped"], ["checks passed"], False),
    ("10_higher_order", dict(N=5, REL=0.02), ["The run is skipped"], ["checks passed"], False),
    ("10_higher_order", dict(N=3), ["checks passed"], [], False),
    ("10_higher_order", dict(N=4, REL=0.5), ["checks passed"], [], False),
    ("10_higher_order", dict(N=4, REL=0.5, KAPPA_SIM_MAX=1e5), ["REL <= "], ["checks passed"],
     False),
    ("10_higher_order", dict(N=2.5), ["N = 2.5"], [], True),
    # 12
    ("12_limits", dict(NOISE_AMPLITUDES=1e-4), [], [], False),
    ("12_limits", dict(NOISE_AMPLITUDES="1e-3", LIMITS=20.0, TRACK_MU_MAX=10.0,
                       HORIZON_LAMS=10.0), [], [], False),
    ("12_limits", dict(NOISE_AMPLITUDES=["a"]), ["NOISE_AMPLITUDES"], [], True),
    ("12_limits", dict(LAM=0.4), [], [], False),
    # the others
    ("01b_classical_adaptive_backstepping", dict(K=3.0, GAMMA_A=0.2), [], [], False),
    ("01b_classical_adaptive_backstepping", dict(X0=3.0), [], [], False),
    ("02_scaling_constant_parameter", dict(K=2.0, LAM=0.5), ["LAM_FAST = 1.5 with K = 2"], [],
     True),
    ("02_scaling_constant_parameter", dict(K=2.0, LAM=0.5, LAM_FAST=2.5), [PASSED], [], False),
    ("02_scaling_constant_parameter", dict(LAMS=1.0), [PASSED], [], False),
    ("02_scaling_constant_parameter", dict(LAM_FAST=0.5), ["LAM_FAST = 0.5"], [], True),
    ("02_scaling_constant_parameter", dict(X0=3.0), [PASSED], [], False),
    ("03_congelation_time_varying", dict(DELTA=0.7, K=2.0), [], [], False),
    ("03_congelation_time_varying", dict(REL=0.3), [], [], False),
    ("03_congelation_time_varying", dict(DELTA=0.2), ["Assumption 1 is broken"], [], True),
    ("04_nussbaum_unknown_gain", dict(B_AMP=0.5, X0=2.0), [], [], False),
    ("04_nussbaum_unknown_gain", dict(B_AMP=1.5), ["B_AMP"], [], True),
    ("04_nussbaum_unknown_gain", dict(X0=2.0), [], [], False),
    ("11_tracking", dict(GAMMA=0.1, TF=20.0, MRAC_GAMMAS=100.0), [], [], False),
    ("A1_theorem1_verification", dict(N_PTS=200, ERR_GAMMAS=1.0), ["not observed on this run"],
     [], False),
    ("A2_section5_tolerances", dict(K=2.0, TF=8.0), [], [], False),
    ("08_beyond_the_paper", dict(N_RUNS=20, EXECUTOR="serial", LAMS=0.6), [], [], False),
    ("08_beyond_the_paper", dict(EXECUTOR="threads"), ["EXECUTOR = 'threads'"], [], True),
]


def run_case(name, params, timeout=300):
    """Execute one notebook; return (error type or None, seconds, printed text)."""
    import nbformat
    import papermill as pm

    with tempfile.TemporaryDirectory() as tmp:
        out = pathlib.Path(tmp) / "out.ipynb"
        t0 = time.perf_counter()
        err, text = None, ""
        try:
            pm.execute_notebook(str(NB / f"{name}.ipynb"), str(out), parameters=params,
                                kernel_name="python3", cwd=str(NB), progress_bar=False,
                                log_output=False, request_save_on_cell_execute=False,
                                execution_timeout=timeout)
        except pm.PapermillExecutionError as exc:
            err = exc.ename
            text = f"{exc.ename}: {exc.evalue}\n"
        except Exception as exc:  # a timeout of the kernel
            err = type(exc).__name__
            text = f"{err}: {exc}\n"
        secs = time.perf_counter() - t0
        if out.exists():
            nb = nbformat.read(out, as_version=4)
            text = "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code"
                           for o in c.get("outputs", [])
                           if o.get("output_type") == "stream") + text
    return err, secs, text


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--only", default="")
    ap.add_argument("--out", default="papermill_table.md")
    ap.add_argument("--log", default="papermill_runs.jsonl")
    a = ap.parse_args(argv)
    only = [s for s in a.only.split(",") if s]
    rows = []
    for name, params, says, not_says, stops in CASES:
        if only and not any(name.startswith(o) for o in only):
            continue
        err, secs, text = run_case(name, params)
        ok_text = all(s in text for s in says) and not any(s in text for s in not_says)
        ran = "to the end" if err is None else err
        true = ok_text and ((err is not None) == stops) and (err != "TypeError")
        last = [ln for ln in text.strip().splitlines() if ln.strip()][-1:] or [""]
        row = dict(notebook=name, params=params, ran=ran, seconds=round(secs, 1),
                   true_on_screen=true, last=last[0][:240])
        rows.append(row)
        with open(a.log, "a") as f:
            f.write(json.dumps(row) + "\n")
        print(json.dumps(row), flush=True)
    with open(a.out, "w") as f:
        f.write("| notebook | constants | ran | s | true on screen | last line |\n"
                "|---|---|---|---|---|---|\n")
        for r in rows:
            p = ", ".join(f"{k}={v!r}" for k, v in r["params"].items())
            f.write(f"| {r['notebook'][:2]} | `{p}` | {r['ran']} | {r['seconds']} | "
                    f"{'yes' if r['true_on_screen'] else 'NO'} | {r['last'].replace('|', '/')} |\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
