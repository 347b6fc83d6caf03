"""Notebooks 01b-07, 10-12, appendices A1-A2 re-run with other constants in their parameters cell.

Each notebook opens with one code cell tagged ``parameters`` (the papermill
convention) that feeds every loop, plot, bound and check. nbval runs the
stored notebooks with the paper's settings; here papermill injects other
parameter sets (two or three per notebook) and requires a clean run, so that a
student who changes a constant gets either a working notebook or a check that
says what it assumed. Other parameter sets break an assumption on purpose
(``BROKEN``): notebook 03 must stop with its explanatory assertion; 05, 06 and
07 must run to the end, say on screen that Assumption 1 is broken and that the
theorem does not apply, and claim no guarantee; 10 with ``N = 5`` must stop at
once with the gain-growth explanation instead of a minutes-long stiff run.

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
    # issue 28: the observations of 01 are printed, not asserted (GAMMA = 5: the estimates move
    # far); one number for both gains; a Gamma so small that V(0) = 3.6e9 (round-off floor)
    "01_introduction": [
        dict(GAMMA=5.0, GAMMA_BIG=50.0),
        dict(K=2.0, GAMMA=1e-7),
    ],
    "01b_classical_adaptive_backstepping": [
        dict(X0=3.0, K=2.0, RATE_TRIED=2.5, TF=8.0),
    ],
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
        dict(LAM=1.5, TF=5.0),
        dict(LAM=0.1, K=[2.0, 1.0], GAMMA=0.01, TF=6.0),
        # a smaller variation of theta(t) that a smaller delta still covers (radius 0.267)
        dict(THETA_REL=0.01, DELTA=0.3, TF=6.0),
        # issue 28: a dissipation margin of 1e-16 of V(0) = 3.6e9 is round-off, not a violation
        dict(GAMMA=1e-7, K=2.0),
    ],
    # the appendix of 05 (factorizations, the psi (30) erratum) with other design constants
    "A1_theorem1_verification": [
        dict(LAM=1.0, DELTA=0.8, EPS_PSI=0.5, N_PTS=400, SEED=11, ERR_GAMMAS=[0.01, 1.0, 20.0]),
    ],
    # the appendix of 07 (solver tolerances) with other constants: a longer horizon, another gain
    "A2_section5_tolerances": [
        dict(LAM=1.0, K=2.0, TF=8.0),
    ],
    "06_theorem2_nussbaum": [
        dict(LAM=1.5, TF=5.0),
        dict(LAM=0.1, B_NEG=[-0.6, 0.1], B_POS=[0.5, 0.1], TF=6.0),
        dict(THETA_REL=0.01, DELTA=0.35, TF=6.0),
        dict(GAMMA=1e-7, K=2.0, TF=6.0),
    ],
    "07_section5_wing_rock": [
        dict(LAM=1.5, TF=6.0, EPS_SWEEP=[0.25, 4.0], GRHO_SWEEP=[0.1, 10.0]),
        dict(LAM=0.3, GAMMA=0.01, TF=6.0, EPS_SWEEP=[0.25, 4.0], GRHO_SWEEP=[0.1, 10.0]),
        # one number for both gains (the library accepts a scalar k)
        dict(K=1.5, TF=6.0, EPS_SWEEP=[0.5, 2.0], GRHO_SWEEP=[0.5, 2.0]),
    ],
    "10_higher_order": [
        dict(N=3, LAM=0.5, TF=5.0),
        dict(REL=0.1, B_OFFSET=-1.2, TF=5.0),
    ],
    "11_tracking": [
        dict(LAM=0.8, AMPLITUDE=0.3, PERIOD=8.0, MRAC_GAMMAS=[100.0]),
        # shorter than two command periods: the late window comes from TF, not a fixed 20 s
        dict(TF=16.0, MRAC_GAMMAS=[100.0]),
    ],
    "12_limits": [
        dict(LAM=0.8, NOISE_AMPLITUDES=[1e-5, 1e-3], LIMITS=[10.0, 30.0],
             TRACK_MU_MAX=[5.0, 20.0], HORIZON_LAMS=[10.0]),
        # a slower lambda (failures come later: the noise horizon follows LAM), and amplitudes as
        # strings, which is what papermill's YAML makes of "-p NOISE_AMPLITUDES '[1e-5, 1e-3]'"
        dict(LAM=0.45, NOISE_AMPLITUDES=["1e-5", "1e-3"], LIMITS=[10.0, 30.0],
             TRACK_MU_MAX=[5.0, 20.0], HORIZON_LAMS=[10.0]),
        # issue 28: one number where a list is expected
        dict(NOISE_AMPLITUDES=1e-4, LIMITS=20.0, TRACK_MU_MAX=10.0, HORIZON_LAMS=10.0),
    ],
}


#: kernel starts tried per notebook run before its test reports the failure
_STARTS = 3


def _never_started(exc: BaseException) -> bool:
    """Whether ``exc`` is nbclient's report of a kernel that never answered (no cell ran)."""
    return "didn't respond" in str(exc) or "died before replying" in str(exc)


def _run(name: str, params: dict, out: str):
    """Execute one notebook with injected parameters into ``out``: (error or None, printed text).

    The error is None for a clean run, else ``(ename, evalue)``; the text is every stream
    output of the executed notebook (what a student reads on screen).
    """
    import nbformat
    from traitlets.config import Config

    err = None
    for attempt in range(_STARTS):
        try:
            pm.execute_notebook(
                str(NOTEBOOKS / f"{name}.ipynb"), out,
                parameters=params, kernel_name="python3", cwd=str(NOTEBOOKS),
                progress_bar=False, log_output=False, request_save_on_cell_execute=False,
                # IPC sockets, not TCP ports: with TCP, the port a kernel is handed can be taken
                # by another kernel of the suite before it binds it, and the kernel dies silently
                # ("Kernel didn't respond in 60 seconds", CI of stop 33). The sockets' path is
                # this run's own: the default ("kernel-ipc" in cwd) is shared by all runs.
                config=Config({"KernelManager": {
                    "transport": "ipc", "ip": f"{pathlib.Path(out).with_suffix('')}-{attempt}"}}))
            break
        except pm.PapermillExecutionError as exc:
            err = (exc.ename, exc.evalue)
            break
        except RuntimeError as exc:
            # a kernel that never started ran no cell: start another, a few times at most
            if not _never_started(exc) or attempt == _STARTS - 1:
                raise
    nb = nbformat.read(out, as_version=4)
    injected = [c for c in nb.cells if "injected-parameters" in c.metadata.get("tags", [])]
    if len(injected) != 1 or not all(k in injected[0].source for k in params):
        return ("NoParameters", "papermill found no cell tagged 'parameters'"), ""
    text = "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code"
                   for o in c.get("outputs", []) if o.get("output_type") == "stream")
    return err, text


#: runs that break an assumption on purpose -> (notebook, parameters, how it must end, message)
#: ("error": the notebook stops with an AssertionError carrying the message; "says": it runs to
#: the end and prints the message, and no line claims that the guarantees hold)
BROKEN = {
    # delta below the radius 0.5 of a(t) breaks Assumption 1 in notebook 03
    "broken-03": ("03_congelation_time_varying", dict(DELTA=0.2, TF=4.0, X0S=[1.0]), "error",
                  "DELTA = 0.2 is below the radius 0.5 of a(t): Assumption 1 is broken"),
    # theta(t) varies by 3 %: radius 0.80 above delta = 0.6
    "broken-05": ("05_theorem1_backstepping", dict(THETA_REL=0.03, TF=6.0), "says",
                  "Assumption 1 is broken: the theorem does not apply; measured: radius of "
                  "theta(t) = 0.8003 > delta = 0.6"),
    # delta 0.45 below the Section V radius 0.5335
    "broken-06": ("06_theorem2_nussbaum", dict(DELTA=0.45, TF=6.0), "says",
                  "Assumption 1 is broken: the theorem does not apply; measured: radius of "
                  "theta(t) = 0.5335 > delta = 0.45"),
    "broken-07": ("07_section5_wing_rock", dict(THETA_REL=0.025, TF=6.0, EPS_SWEEP=[0.5, 2.0],
                                                GRHO_SWEEP=[0.5, 2.0]), "says",
                  "Assumption 1 is broken: the theorem does not apply; measured: radius of "
                  "theta(t) = 0.6669 > delta = 0.6"),
    # n = 5: kappa ~1e6 at the origin, 2.5e17 at x(0): a stiff run of minutes; it must stop at once
    "broken-10": ("10_higher_order", dict(N=5), "says",
                  "The run is skipped: kappa reaches 2.55e+17 between the origin and x(0)"),
    # issue 28: n = 5 with a smaller delta passed the gate at the origin (1.8e3) and failed
    # after 68 s; kappa where the run starts (x(0)) is 5.6e14, and no REL helps at n = 5
    "broken-10b": ("10_higher_order", dict(N=5, REL=0.02), "says",
                   "A smaller REL does not help at this order"),
    # issue 28: delta 0.5 below the radius 0.5335: 01 must not claim Theorem 1
    "broken-01": ("01_introduction", dict(DELTA=0.5), "says",
                  "Assumption 1 is broken (radius of theta(t) = 0.5335 > delta = 0.5): Theorem 1 "
                  "does not apply"),
}
#: constants of the wrong type or value -> (notebook, parameters, the message naming them)
REFUSED = {
    "refused-01": ("01_introduction", dict(K="fast"), "K = 'fast'"),
    "refused-06": ("06_theorem2_nussbaum", dict(B_NEG=-2.0), "B_NEG = -2.0: got one number"),
    "refused-10": ("10_higher_order", dict(N=2.5), "N = 2.5: 2.5 is not a whole number"),
}
JOBS = {f"{n.split('_')[0]}-{i}": (n, p) for n, ps in CASES.items() for i, p in enumerate(ps)}
JOBS.update({key: (n, p) for key, (n, p, _, _) in BROKEN.items()})
JOBS.update({key: (n, p) for key, (n, p, _) in REFUSED.items()})
#: lines that claim the guarantees; none may appear when an assumption is broken
CLAIMS = ("all assertions passed", "all claims of this notebook hold", "all guarantees hold",
          "checks passed")


@pytest.fixture(scope="module")
def executed(request, tmp_path_factory):
    """The notebook runs the selected tests need, two at a time (one per core), keyed by test id."""
    from concurrent.futures import ProcessPoolExecutor

    wanted = {item.callspec.params["key"] for item in request.session.items
              if hasattr(item, "callspec") and "key" in item.callspec.params} or set(JOBS)
    out = tmp_path_factory.mktemp("papermill")
    with ProcessPoolExecutor(max_workers=2) as pool:
        futures = {key: pool.submit(_run, *JOBS[key], str(out / f"{key}.ipynb"))
                   for key in JOBS if key in wanted}
        # one notebook's failure is its own tests' failure, not every test's of this file
        return {key: f.exception() or f.result() for key, f in futures.items()}


def _outcome(executed: dict, key: str):
    """The ``(error, text)`` of one notebook run; raises what stopped the run from finishing."""
    got = executed[key]
    if isinstance(got, BaseException):
        raise got
    return got


@pytest.mark.slow
@pytest.mark.parametrize("key", [k for k in JOBS if k not in BROKEN and k not in REFUSED])
def test_notebook_runs_clean_with_other_parameters(key, executed):
    """The notebook's own checks pass for another admissible parameter set."""
    err, text = _outcome(executed, key)
    assert err is None, (
        f"expected a clean run of {JOBS[key][0]} with {JOBS[key][1]}, it stopped: {err}")
    assert "Assumption 1 is broken" not in text, (
        f"{JOBS[key]}: an admissible parameter set was reported as breaking Assumption 1")


@pytest.mark.slow
@pytest.mark.parametrize("key", list(BROKEN))
def test_broken_assumption_is_said_on_screen(key, executed):
    """A run that breaks an assumption says so in words and claims no guarantee."""
    name, params, how, message = BROKEN[key]
    err, text = _outcome(executed, key)
    if how == "error":
        assert err is not None, f"{name} ran clean with {params}: its check cannot fail"
        assert err[0] == "AssertionError" and message in err[1], (
            f"{name} with {params}: expected an AssertionError saying {message!r}, got {err}")
        return
    assert err is None, f"{name} with {params}: expected a run to the end that says why, got {err}"
    assert message in text, (
        f"{name} with {params}: expected the screen to say {message!r}; it printed:\n"
        f"{text[-3000:]}")
    claimed = [c for c in CLAIMS if c in text]
    assert not claimed, f"{name} with {params}: a guarantee is claimed although broken: {claimed}"


@pytest.mark.slow
@pytest.mark.parametrize("key", list(REFUSED))
def test_a_constant_of_the_wrong_type_is_named_at_once(key, executed):
    """One ParameterError naming the constant, before any simulation (no bare TypeError)."""
    name, params, message = REFUSED[key]
    err, _ = _outcome(executed, key)
    assert err is not None and err[0] == "ParameterError" and message in err[1], (
        f"{name} with {params}: expected a ParameterError saying {message!r}, got {err}")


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

    for path in sorted([*NOTEBOOKS.glob("0[1-7]*_*.ipynb"), *NOTEBOOKS.glob("A[0-9]_*.ipynb")]):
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
