"""What a study computes once and shares between runs: each run must still get its own numbers.

A chunk's runs share their controller when the constants its factory reads are equal
(``LawEntry.study_reads``), the controllers of one run share its params and signals, and
every Theorem 2 run reads the Nussbaum budget's N from kept blocks. Each test compares
with the run computed alone, from a cold cache, or with the block-by-block loop.
"""

import functools
import math
import warnings
from collections.abc import Mapping

import numpy as np
import pytest

import adaptivebook as ab
from adaptivebook import studies
from adaptivebook.apps import studies as S
from adaptivebook.laws import registry
from adaptivebook.laws.regulation import controller_info
from adaptivebook.model.nussbaum import SinExp, SquareCos, sin_exp

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning:distributed.*")


def _cold():
    S._CONTROLLERS.clear()
    S._BUDGET_GRIDS.clear()


def _bits(x) -> int:
    return int(np.float64(x).view(np.int64))


@pytest.fixture
def counted():
    """Theorem 2 registered again as "T2-counted": it counts its constructions and warns
    once per construction, naming its gain k."""
    built = []

    def factory(system, p):
        built.append(p["k"])
        warnings.warn(f"constructed with k={p['k']:g}", UserWarning, stacklevel=2)
        return registry.LAWS["Theorem2"].study(system, p)

    t2 = registry.get("Theorem2")
    registry.register(registry.LawEntry(
        "T2-counted", "Theorem 2, counted", "regulation", t2.example, factory,
        nussbaum=True, needs_lam=True, study_reads=t2.study_reads))
    _cold()
    yield built
    registry.LAWS.pop("T2-counted")
    _cold()


def test_runs_share_a_controller_only_when_its_constants_are_equal(counted):
    st = studies.Study("section5", controllers=("T2-counted",), runs=4, tf=1.0, seed=3, vary={
        "k": studies.Grid([1.0, 1.5]), "x0": studies.Uniform((-1.5, -3.0), (1.5, 3.0))})
    res = studies.run_study(st, executor="serial", chunksize=4)
    assert sorted(counted) == [1.0, 1.5]                      # built once per distinct k
    t = res.table
    assert (t.status == "ok").all(), t.reason.tolist()
    for _, row in t.iterrows():                               # each row: its own warning
        assert f"constructed with k={row.k:g}" in row.reason
        assert row.reason.count("constructed with") == 1, row.reason
    for i in range(st.runs):                                  # each row: its own numbers
        _cold()
        alone, trace = studies.run_one(st, i, "T2-counted")
        alone.pop("wall_s")
        shared = t.iloc[i]
        for key, value in alone.items():
            if isinstance(value, float):
                assert _bits(shared[key]) == _bits(value), (i, key, shared[key], value)
            else:
                assert shared[key] == value, (i, key)
        assert np.array_equal(res.traces[i], trace, equal_nan=True)


def test_a_reused_controller_carries_the_run_s_constants():
    st = studies.Study("section5", runs=4, tf=1.0, vary={"Gamma": studies.Grid([1e-3, 2e-3])})
    system = st.example["system"].build()
    desc = st.example["system"]
    _cold()
    got = [S._shared_controller("Theorem1", desc, system, st.params(i))[0] for i in range(4)]
    assert got[0] is got[2] and got[1] is got[3] and got[0] is not got[1]
    assert [float(np.ravel(c.params["ctrl_Gamma"])[0]) for c in got] == [1e-3, 2e-3] * 2
    # the bound of each run is its own: V(0) holds Gamma^-1 of the run's controller
    bounds = [S.lyapunov_bound("Theorem1", c, system, st.params(i)) for i, c in enumerate(got)]
    assert bounds[0]["V0"] != bounds[1]["V0"]
    _cold()


def test_the_cache_key_is_the_content_of_what_the_factory_reads():
    entry, desc = registry.get("Theorem2"), studies.System(("a",), (("a",),))
    p = studies.default_study(runs=1).params(0)
    key = S._controller_key(entry, desc, p)
    assert key == S._controller_key(entry, desc, dict(p, x0=(0.1, 0.2), b_offset=-1.7))
    assert key != S._controller_key(entry, desc, dict(p, k=1.0 + 2**-52))
    assert key != S._controller_key(entry, desc, dict(p, theta_hat0=-0.0))  # not 0.0
    assert key != S._controller_key(entry, desc, dict(p, xi0=np.float64(p["xi0"])))
    assert key != S._controller_key(registry.get("Theorem1"), desc, p)
    assert S._controller_key(entry, desc, dict(p, k=[1.0, 2.0])) is None  # not plain data
    own = registry.LawEntry("own", "own", "regulation", dict, entry.study)  # reads unknown
    assert S._controller_key(own, desc, p) is None


class _Reads(Mapping):
    """A study's params that note which keys are read (iteration reads all of them)."""

    def __init__(self, p):
        self.p, self.read = p, set()

    def __getitem__(self, k):
        self.read.add(k)
        return self.p[k]

    def __iter__(self):
        self.read.update(self.p)
        return iter(self.p)

    def __len__(self):
        return len(self.p)


@pytest.mark.parametrize("label", [lab for lab, e in registry.LAWS.items()
                                   if e.study_reads is not None])
def test_study_reads_names_every_key_the_factory_reads(label):
    example = next(k for k, e in studies.EXAMPLES.items() if label in e["controllers"])
    st = studies.Study(example, controllers=(label,), runs=1, tf=1.0)
    p = _Reads(st.params(0))
    ctrl = registry.get(label).study(st.example["system"].build(), p)
    assert controller_info(ctrl)
    assert p.read <= set(registry.get(label).study_reads), p.read


def _scaled(c):
    """Another N under the paper's name and one class name for every ``c``: a kept grid is
    found by what N computes."""

    class Scaled(SinExp):
        expr = c * SinExp.expr

    return Scaled()


_Twice = functools.partial(_scaled, 2)


@pytest.mark.parametrize("v0, b_lo, b_hi, xi0, N, step", [
    (3.6e5, -2.3, -1.7, 0.0, sin_exp, 1e-4), (0.5, -1.0, -1.0, 0.0, sin_exp, 1e-4),
    (3.6e5, 1.2, 2.9, 0.5, sin_exp, 1e-4), (0.0, -2.0, -1.0, 0.0, sin_exp, 1e-4),
    (3.6e5, -2.3, -1.7, 0.0, _Twice(), 1e-4), (1e306, -3.0, -1.0, 20.0, sin_exp, 1e-4),
    (1.0, -2.2, -1.8, 26.6, sin_exp, 1e-4), (5.0, 1.0, 2.0, 0.0, SquareCos(), 1e-3),
    (7.0, -2.0, -1.5, 1.3, sin_exp, 1e-3)])
def test_nussbaum_budget_from_kept_blocks_is_the_loop_bit_for_bit(v0, b_lo, b_hi, xi0, N,
                                                                   step):
    def run(f):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            out = f()
        return out, [str(w.message) for w in caught]

    loop = run(lambda: S._budget_blocks(N, v0, b_lo, b_hi, step, float(xi0)))
    for _ in range(2):  # the first call keeps the blocks, the second reads them
        kept = run(lambda: studies.nussbaum_budget(v0, b_lo, b_hi, xi0, N, step))
        assert [_bits(x) for x in kept[0]] == [_bits(x) for x in loop[0]], (kept, loop)
        assert kept[1] == loop[1]


def test_nussbaum_budget_past_the_kept_blocks_and_for_other_n(monkeypatch):
    _cold()
    monkeypatch.setattr(S._BudgetGrid, "MAX_POINTS", 5000)  # two blocks kept, then the loop
    for xi0 in (0.0, 1.0, 0.0):  # a grid per xi0 (the kept blocks start there)
        ref = S._budget_blocks(sin_exp, 0.5, -1.0, -1.0, 1e-4, xi0)
        assert studies.nussbaum_budget(0.5, -1.0, -1.0, xi0=xi0) == ref
    assert ref != S._budget_blocks(sin_exp, 0.5, -1.0, -1.0, 1e-4, 1.0)
    assert len(S._BUDGET_GRIDS) == 2 and all(g.closed and g.points <= 6003
                                             for g in S._BUDGET_GRIDS.values())
    twice = studies.nussbaum_budget(0.5, -1.0, -1.0, nussbaum=_Twice())
    assert twice != ref and twice == S._budget_blocks(_Twice(), 0.5, -1.0, -1.0, 1e-4, 0.0)
    thrice = studies.nussbaum_budget(0.5, -1.0, -1.0, nussbaum=_scaled(3))
    assert thrice != twice and thrice == S._budget_blocks(_scaled(3), 0.5, -1.0, -1.0, 1e-4,
                                                           0.0)
    _cold()


def test_shared_signals_keep_each_controller_s_warnings_and_checks():
    # theta beyond delta (Assumption 1 broken, a warning in every row) and b of both signs
    # (Theorems 1 and the baseline refuse b > 0, Theorem 2 runs)
    st = studies.Study("section5", runs=2, tf=0.5, check_assumptions=False,
                       constants={"theta_radius": 0.7},
                       vary={"b_offset": studies.Grid([-2.0, 2.0])})
    t = studies.run_study(st, executor="serial", chunksize=2).table
    assert list(t.status) == ["ok", "ok", "ok", "failed", "failed", "ok"], t.reason.tolist()
    for i in (0, 1, 2, 5):
        assert "Assumption 1 is broken" in t.reason[i], t.reason[i]
    assert all("Assumption 2" in t.reason[i] for i in (3, 4))
    assert not math.isnan(t.xi_max[5])


def test_the_norm_computed_once_gives_decay_rate_and_envelope_their_numbers():
    import adaptivebook as ab
    from adaptivebook.core.validation import InputError
    from adaptivebook.evaluation import analysis

    res = ab.simulate(ab.paper.section5_loops(which=("Theorem2",))["Theorem2"], tf=2.0,
                      x0=ab.paper.X0)
    xn = analysis.exact_norm(res)
    assert _bits(analysis.decay_rate(res, norm=xn)) == _bits(analysis.decay_rate(res))
    assert _bits(analysis.envelope(res, norm=xn)) == _bits(analysis.envelope(res))
    with pytest.raises(InputError, match="norm= has shape"):
        analysis.decay_rate(res, norm=xn[:-1])
    with pytest.raises(InputError, match="labels= or norm="):
        analysis.envelope(res, labels=["x1"], norm=xn)


def test_the_certificate_s_dissipation_gives_the_row_its_margin_once():
    """Theorem 2's margin in a study row is the certificate's own dissipation (one
    computation, not two), equal to a fresh one at the row's congealed constants; Theorem 1
    (l_b from the sampled b range) still computes its own."""
    from adaptivebook.evaluation import analysis
    from adaptivebook.laws.base import law_of

    st = studies.default_study(runs=2, tf=2.0)
    p = st.params(1)
    for name, reused in (("Theorem2", True), ("Theorem1", False)):
        system = st.example["system"].build()
        theta, b = studies._signals(p, name)
        ctrl = studies._controller(name, system, p)
        loop = ab.closed_loop(system.plant(theta=theta, b=b, name="plant"), ctrl,
                              check_assumptions=False)
        res = ab.simulate(loop, tf=st.tf, x0=p["x0"])
        law = law_of(ctrl)
        want = float(law.dissipation(res, **studies._congealed(law, p))["relative_margin"])
        calls = []
        real = type(law).dissipation

        def counted(self, *a, calls=calls, real=real, **k):
            calls.append(1)
            return real(self, *a, **k)
        type(law).dissipation = counted
        try:
            got = studies._dissipation_margin(res, name, p, analysis)
        finally:
            type(law).dissipation = real
        assert got == want
        assert (len(calls) == 0) is reused, name
        assert law.certified_dissipation(res) is not None
