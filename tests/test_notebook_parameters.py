"""Notebooks 02-07, 11 and 12 re-executed with other constants in their ``parameters`` cell.

Each notebook opens with one code cell tagged ``parameters`` (the papermill
convention) that feeds every loop, plot, bound and check. nbval runs the
stored notebooks with the paper's settings; here papermill injects other
parameter sets (two per notebook for 02-07, one for 11 and 12) and requires a
clean run, so that a student who changes a constant gets either a working
notebook or a check that says what it assumed. One parameter set breaks an
assumption on purpose and must make the notebook's own check fail with its
explanatory message.

Horizons (``TF``) are shortened where the notebook allows it, to keep the file
within a few minutes on two cores.

Example
-------
Run only this file (slow: it executes notebooks)::

    python -m pytest tests/test_notebook_parameters.py -q -p no:cacheprovider
"""

from __future__ import annotations

import pathlib

import pytest

pm = pytest.importorskip("papermill")

NOTEBOOKS = pathlib.Path(__file__).resolve().parents[1] / "notebooks"

#: other parameter sets per notebook, each different from the stored run's (lists, not tuples:
#: papermill injects a tuple as its string)
CASES = {
    "02_scaling_constant_parameter": [
        dict(LAM=0.5, LAMS=[0.0, 1.0, 3.0], X0=1.0, A_TRUE=2.0, TF=6.0,
             ICS=[[0.5, 0.0], [1.5, 0.0], [2.0, 1.0], [-1.0, 0.0]]),
        dict(K=2.0, LAM_FAST=2.5, GAMMA_A=0.5, A_HAT0=0.5, LAMS=[0.0, 2.0], TF=6.0,
             ICS=[[1.0, 0.0], [2.0, 0.0], [1.0, 3.0]]),
    ],
    "03_congelation_time_varying": [
        dict(DELTA=0.8, OMEGA=2.0, TF=5.0, X0S=[1.0, 2.0]),
        dict(LAM=2.0, OMEGA=5.0, TF=4.0, X0S=[0.5, 3.0]),
    ],
    "04_nussbaum_unknown_gain": [
        dict(LAM=0.5, B_OFFSET=2.0, B_AMP=0.5, TF=2.0),
        dict(K=2.0, X0=0.5, A_REL=0.3, DELTA=0.3, TF=2.0),
    ],
    "05_theorem1_backstepping": [
        dict(LAM=1.5, TF=5.0, N_PTS=400),
        dict(LAM=0.1, K=[2.0, 1.0], GAMMA=0.01, TF=6.0, N_PTS=400),
    ],
    "06_theorem2_nussbaum": [
        dict(LAM=1.5, TF=5.0),
        dict(LAM=0.1, B_NEG=[-0.6, 0.1], B_POS=[0.5, 0.1], TF=6.0),
    ],
    "07_section5_wing_rock": [
        dict(LAM=1.5, TF=6.0, EPS_SWEEP=[0.25, 4.0], GRHO_SWEEP=[0.1, 10.0]),
        dict(LAM=0.3, GAMMA=0.01, TF=6.0, EPS_SWEEP=[0.25, 4.0], GRHO_SWEEP=[0.1, 10.0]),
    ],
    "11_tracking": [
        dict(LAM=0.8, AMPLITUDE=0.3, PERIOD=8.0, MRAC_GAMMAS=[100.0]),
    ],
    "12_limits": [
        dict(LAM=0.8, NOISE_AMPLITUDES=[1e-5, 1e-3], LIMITS=[10.0, 30.0],
             TRACK_MU_MAX=[5.0, 20.0], HORIZON_LAMS=[10.0]),
    ],
}


def _run(name: str, params: dict, out: str):
    """Execute one notebook with injected parameters into ``out``; None or (ename, evalue)."""
    try:
        nb = pm.execute_notebook(
            str(NOTEBOOKS / f"{name}.ipynb"), out,
            parameters=params, kernel_name="python3", cwd=str(NOTEBOOKS),
            progress_bar=False, log_output=False, request_save_on_cell_execute=False)
    except pm.PapermillExecutionError as err:
        return (err.ename, err.evalue)
    injected = [c for c in nb.cells if "injected-parameters" in c.metadata.get("tags", [])]
    if len(injected) != 1 or not all(k in injected[0].source for k in params):
        return ("NoParameters", "papermill found no cell tagged 'parameters'")
    return None


#: the on-purpose failure: delta below the radius 0.5 of a(t) breaks Assumption 1 in notebook 03
BROKEN = ("03_congelation_time_varying", dict(DELTA=0.2, TF=4.0, X0S=[1.0]))
JOBS = {f"{n[:2]}-{i}": (n, p) for n, ps in CASES.items() for i, p in enumerate(ps)}
JOBS["broken"] = BROKEN


@pytest.fixture(scope="module")
def executed(tmp_path_factory):
    """All notebook runs of this file, two at a time (one per core), keyed like the test ids."""
    from concurrent.futures import ProcessPoolExecutor

    out = tmp_path_factory.mktemp("papermill")
    with ProcessPoolExecutor(max_workers=2) as pool:
        futures = {key: pool.submit(_run, n, p, str(out / f"{key}.ipynb"))
                   for key, (n, p) in JOBS.items()}
        return {key: f.result() for key, f in futures.items()}


@pytest.mark.slow
@pytest.mark.parametrize("key", [k for k in JOBS if k != "broken"])
def test_notebook_runs_clean_with_other_parameters(key, executed):
    """The notebook's own checks pass for another admissible parameter set."""
    assert executed[key] is None, (JOBS[key], executed[key])


@pytest.mark.slow
def test_broken_assumption_fails_with_its_message(executed):
    """delta below the radius of a(t) (Assumption 1): notebook 03's own check fails, saying why."""
    assert executed["broken"] is not None, "notebook 03 ran clean with delta below the radius"
    ename, evalue = executed["broken"]
    assert ename == "AssertionError", (ename, evalue)
    assert "DELTA = 0.2 is below the radius 0.5 of a(t): Assumption 1 is broken" in evalue


def test_every_notebook_has_one_parameters_cell_after_its_title():
    """The papermill contract: exactly one tagged cell, the first code cell, plain constants."""
    import ast

    import nbformat

    for name in CASES:
        nb = nbformat.read(NOTEBOOKS / f"{name}.ipynb", as_version=4)
        tagged = [i for i, c in enumerate(nb.cells) if "parameters" in c.metadata.get("tags", [])]
        assert len(tagged) == 1, name
        code = [i for i, c in enumerate(nb.cells) if c.cell_type == "code"]
        assert tagged[0] == code[0] == 1, name
        # papermill must parse the cell (an apostrophe in a comment made it give up)
        inferred = pm.inspect_notebook(str(NOTEBOOKS / f"{name}.ipynb"))
        tree = ast.parse(nb.cells[tagged[0]].source)
        assert all(isinstance(s, ast.Assign) for s in tree.body), name
        names = {t.id for s in tree.body for t in ast.walk(s) if isinstance(t, ast.Name)}
        assert names <= set(inferred), (name, names - set(inferred))
        for p in CASES[name]:
            assert set(p) <= names, (name, set(p) - names)


def test_stored_notebooks_keep_the_site_contract():
    """Every stored figure has alt text (one per image, in order); set-up cells are removable."""
    import nbformat

    for path in sorted(NOTEBOOKS.glob("0[1-7]_*.ipynb")):
        nb = nbformat.read(path, as_version=4)
        assert any("remove_cell" in c.metadata.get("tags", []) for c in nb.cells), path.name
        for i, c in enumerate(nb.cells):
            if c.cell_type == "markdown":
                assert "\\(" not in c.source and "\\[" not in c.source, (path.name, i)
                continue
            images = [o for o in c.outputs if "image/png" in o.get("data", {})]
            alt = c.metadata.get("adaptivebook", {}).get("alt", [])
            assert len(alt) == len(images), (path.name, i, len(images), alt)
            assert all(isinstance(a, str) and len(a) > 20 for a in alt), (path.name, i)
            assert not [o for o in c.outputs if o.output_type == "error"], (path.name, i)
