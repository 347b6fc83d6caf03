"""Studies: same seed -> same table on every executor; failures recorded; pickling; CLI."""

import math
import os
import pickle

import numpy as np
import pandas as pd
import pytest

from adaptivebook import paper, studies
from adaptivebook.apps.cli import main
from adaptivebook.core.outdir import MARKER

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning:distributed.*")


@pytest.fixture(scope="module")
def small():
    """The CLI's default study, small: 6 runs at tf = 2 (18 simulations), run serially."""
    st = studies.default_study(runs=6, seed=11, tf=2.0)
    return st, studies.run_study(st, executor="serial")


def _same(a, b):
    pd.testing.assert_frame_equal(a.table, b.table, check_exact=True)
    assert np.array_equal(a.traces, b.traces, equal_nan=True)


def test_serial_table_has_the_columns_and_the_claims_hold(small):
    st, res = small
    t = res.table
    assert list(t.columns[:12]) == ["run", "seed", "controller", "status", "x_norm_1",
                                    "x_norm_2", "x_norm_5", "x_norm_10", "max_abs_u",
                                    "decay_rate", "dissipation_margin", "xi_min"]
    for name in ("theta_radius", "theta_omega", "theta_phase", "b_offset", "b_amplitude",
                 "x0_1", "x0_2"):
        assert name in t
    assert len(t) == 6 * 3 and (t.status == "ok").all(), t.reason.tolist()
    assert t.x_norm_5.isna().all() and t.x_norm_10.isna().all()   # horizon 2 s
    # the draws respect the description and differ between runs
    assert (t.theta_radius <= paper.DELTA).all() and t.theta_radius.nunique() == 6
    assert t.x0_1.between(-1.5, 1.5).all() and t.x0_2.between(-3, 3).all()
    assert (t.b_offset + t.b_amplitude.abs() < 0).all()          # Assumption 2: b < 0
    # the paper's claims, measured on each run
    assert (t.dissipation_margin <= 1e-6).all()
    assert (t.s_ratio <= 1.0).all() and (t.s_ratio > 0).all()     # a priori bound on |s|
    thm = t[t.controller != "AC"]
    assert (thm.decay_rate >= paper.LAM).all()
    assert np.all(thm.envelope < np.inf)
    t2 = t[t.controller == "Theorem2"]
    assert (t2.xi_min >= 0).all() and (t2.xi_max <= t2.xi_bound).all()
    assert t[t.controller != "Theorem2"].xi_min.isna().all()
    # |x(2)| from the row and from the stored trace agree (the trace grid contains t = 2)
    assert np.allclose(res.traces[:, -1], t.x_norm_2, rtol=1e-12)


def test_process_executor_gives_the_same_table(small):
    st, serial = small
    _same(serial, studies.run_study(st, executor="process", workers=2, chunksize=1))
    _same(serial, studies.run_study(st, executor="process", workers=1))


def test_dask_local_cluster_gives_the_same_table(small):
    pytest.importorskip("dask.distributed")
    st, serial = small
    _same(serial, studies.run_study(st, executor="dask", workers=2, processes=False))


def test_draws_depend_on_seed_and_run_index_only():
    a = studies.default_study(runs=10, seed=5)
    b = studies.default_study(runs=40, seed=5)
    assert all(a.draw(i) == b.draw(i) for i in range(10))
    assert a.draw(3) != studies.default_study(runs=10, seed=6).draw(3)
    child = np.random.SeedSequence(5).spawn(10)[7]
    assert studies.run_rng(5, 7).random() == np.random.default_rng(child).random()
    with pytest.raises(IndexError):
        a.draw(10)


def test_grids_form_a_product_and_take_no_random_numbers():
    st = studies.Study("section3a", runs=6, tf=1.0, vary={
        "lam": studies.Grid([0.5, 1.0]), "x0": studies.Uniform(0.5, 1.5),
        "k": studies.Grid([1.0, 2.0, 3.0])})
    pts = [(st.draw(i)["lam"], st.draw(i)["k"]) for i in range(6)]
    assert pts == [(0.5, 1.0), (1.0, 1.0), (0.5, 2.0), (1.0, 2.0), (0.5, 3.0), (1.0, 3.0)]
    alone = studies.Study("section3a", runs=6, vary={"x0": studies.Uniform(0.5, 1.5)})
    assert [st.draw(i)["x0"] for i in range(6)] == [alone.draw(i)["x0"] for i in range(6)]


def test_a_failed_run_is_recorded_and_the_rest_complete():
    # b of both signs on purpose: Theorem 1 and the baseline need the known direction
    # (Assumption 2) and refuse b > 0; Theorem 2 runs. An RK45 budget too small for the
    # stiff Nussbaum flip makes Theorem 2 fail mid-simulation (SimulationError) for b > 0.
    vary = {"b_offset": studies.Grid([-2.0, 2.0])}
    with pytest.raises(ValueError, match="Assumption 2"):
        studies.Study("section5", runs=2, tf=1.0, vary=vary)
    st = studies.Study("section5", runs=2, tf=1.0, vary=vary, check_assumptions=False)
    t = studies.run_study(st, executor="serial").table.set_index(["run", "controller"])
    assert (t.loc[0].status == "ok").all()
    assert list(t.loc[1].status) == ["failed", "failed", "ok"]
    assert t.loc[(1, "Theorem1"), "reason"].startswith("ValueError") and \
        "Assumption 2" in t.loc[(1, "Theorem1"), "reason"]
    assert math.isnan(t.loc[(1, "Theorem1"), "max_abs_u"])
    assert t.loc[(1, "Theorem2"), "xi_max"] > np.pi            # the gain flipped and it worked
    budget = studies.Study("section5", controllers=("Theorem2",), runs=2, tf=1.0, vary=vary,
                           check_assumptions=False,
                           sim=dict(method="RK45", fallback="RK45", max_rhs_per_segment=50,
                                    rtol=1e-6, atol=1e-9))
    t = studies.run_study(budget, executor="serial").table
    assert list(t.status) == ["ok", "failed"]
    assert t.reason[1].startswith("SimulationError") and "right-hand-side calls" in t.reason[1]


def test_broken_assumptions_are_refused_with_the_assumption_named():
    with pytest.raises(ValueError, match="Assumption 1"):
        studies.Study("section5", vary={"theta_radius": studies.Uniform(0.0, 0.7)})
    with pytest.raises(ValueError, match="Assumptions 2-3"):
        studies.Study("section5", controllers=("Theorem2",),
                      vary={"b_amplitude": studies.Uniform(0.0, 2.5)})
    with pytest.raises(ValueError, match="unknown quantities"):
        studies.Study("section5", vary={"theta": studies.Uniform(0, 1)})
    with pytest.raises(ValueError, match="x0 has 3 entries"):
        studies.Study("section5", constants={"x0": (1.0, 2.0, 3.0)})
    with pytest.raises(ValueError, match="not available"):
        studies.Study("section3a", controllers=("Theorem1",))


def test_study_description_round_trips_through_pickle():
    custom = studies.System(("x1", "x2"), (("x1**2", "0"), ("0", "x2")), name="mine")
    st = studies.Study(custom, controllers=("Theorem2",), runs=3, seed=9, tf=1.0,
                       constants={"theta_nominal": (1.0, -1.0), "theta_radius": 0.3,
                                  "delta": 0.45, "b_offset": 2.0, "b_amplitude": 0.2},
                       vary={"x0": studies.Uniform((-1.0, -1.0), (1.0, 1.0)),
                             "Gamma": studies.LogUniform(0.1, 2.0),
                             "lam": studies.Choice([0.3, 0.5]),
                             "k": studies.Grid([1.0, 2.0])})
    blob = pickle.dumps(st)
    assert b"lambdify" not in blob and len(blob) < 4000     # a description, no generated code
    back = pickle.loads(blob)
    assert back == st and [back.draw(i) for i in range(3)] == [st.draw(i) for i in range(3)]
    row_a, tr_a = studies.run_one(st, 1, "Theorem2")
    row_b, tr_b = studies.run_one(back, 1, "Theorem2")
    row_a.pop("wall_s"), row_b.pop("wall_s")
    assert row_a == row_b and row_a["status"] == "ok" and np.array_equal(tr_a, tr_b)


@pytest.mark.parametrize("example, controller", [("section5", "Theorem1"), ("section3c", "III-C")])
def test_lyapunov_of_a_run_is_the_library_s(example, controller):
    import adaptivebook as ab

    st = studies.Study(example, controllers=(controller,), runs=1, tf=1.0)
    p = st.params(0)
    system = st.example["system"].build()
    theta, b = studies._signals(p, controller)
    ctrl = studies._controller(controller, system, p)
    bound = studies.lyapunov_bound(controller, ctrl, system, p)    # before the simulation
    res = ab.simulate(ab.closed_loop(system.plant(theta=theta, b=b), ctrl), tf=1.0, x0=p["x0"])
    l_b = p["b_offset"] - math.copysign(abs(p["b_amplitude"]), p["b_offset"])
    kw = {"l_b": l_b} if controller == "Theorem1" else {}  # (V2), III-C: no 1/ell_b term
    V = ab.analysis.lyapunov(res, **kw)
    assert abs(bound["V0"] - V[0]) <= 1e-12 * V[0]
    assert np.all(V <= bound["V_bound"] * (1 + 1e-9))
    margin = studies._dissipation_margin(res, controller, p, ab.analysis)
    lib = ab.analysis.dissipation(res, **kw)["relative_margin"]
    assert abs(margin - lib) <= 1e-12 and margin <= 1e-6


def test_nussbaum_budget_matches_quadrature():
    from scipy.integrate import quad
    from scipy.optimize import brentq

    def G(x, b):
        return x + b * quad(lambda s: math.sin(s) * math.exp(s * s), 0, x, limit=200)[0]

    for v0, b in [(0.5, -1.0), (3.0, -2.0)]:
        g, xb = studies.nussbaum_budget(v0, b, b)
        x_ref = brentq(lambda x, b=b, v0=v0: G(x, b) + v0, 0.3, 3.1)
        assert abs(xb - x_ref) < 2e-4
        xs = np.linspace(0, x_ref, 2001)
        assert abs(g - max(G(x, b) for x in xs)) < 1e-6


def test_cli_writes_its_files_atomically(tmp_path):
    out = tmp_path / "study"
    args = ["study", "--runs", "2", "--workers", "1", "--executor", "serial", "--tf", "1",
            "--seed", "4", "--out", str(out), "--quiet", "--csv"]
    assert main(args) == 0
    names = {p.name for p in out.iterdir()}
    assert names == {"runs.parquet", "runs.csv", "traces.parquet", "band.png", "band.svg",
                     "rate_effort.png", "rate_effort.svg", "summary.txt", MARKER}
    t = pd.read_parquet(out / "runs.parquet")
    assert len(t) == 6 and set(t.controller) == set(paper.CONTROLLERS) and (t.seed == 4).all()
    assert "Theorem2" in (out / "summary.txt").read_text()
    svg = (out / "band.svg").read_text()
    assert "<dc:date>" not in svg
    first = {p.name: p.read_bytes() for p in out.iterdir()}
    (out / "stale.txt").write_text("from an earlier run")
    assert main(args) == 0                                     # replaces the folder whole
    assert {p.name: p.read_bytes() for p in out.iterdir()} == first
    assert os.listdir(tmp_path) == ["study"]                   # no temporary folders left
    loaded = studies.load(out)
    assert loaded.table.equals(t) and loaded.traces.shape == (6, 201)
