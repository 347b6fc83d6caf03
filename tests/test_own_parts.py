"""Issue 30, items 1-3: a researcher's own parts as first-class as the library's.

Signals of your own (a callable, an expression of t) traced onto the compiled back end,
references of your own (``ct.tf``, ``ct.ss``, a traceable ``ct.nlsys``) in the fused
loop with the dissipation check, and study families of your own on every executor.
"""

from __future__ import annotations

import math
import warnings

import control as ct
import numpy as np
import pytest
import sympy as sp

import adaptivebook as ab
from adaptivebook.core.validation import InputError
from adaptivebook.laws.tracking import exact_tracking_controller, tracking_loop
from adaptivebook.model.references import SquareWave, lti_reference, reference_model
from adaptivebook.model.signals import Custom, Expression, TraceError, trace_signal

#: the compiled back ends: native where a C compiler exists, else CVODES
COMPILED = ("native", "sundials")

X1, X2, X3 = sp.symbols("x1 x2 x3")
MINE = ab.StrictFeedback([X1, X2, X3], [[X1 * sp.cos(X1), 0, 0, 0],
                                         [0, X2**3 / (1 + X1**2), 0, 0],
                                         [0, 0, sp.tanh(X3), X1 * X2]])
NOM = [0.5, -0.25, 0.2, 0.1]
X0 = [0.5, -0.2, 0.1]


def _jump5(t0, tf):
    return [5.0] if t0 < 5.0 < tf else []


def _theta(t):
    return [0.5 + 0.1 * np.sin(2.0 * t), -0.3 + 0.1 * (t >= 5.0), 0.2, 0.1]


def _theta_branch(t):
    if t < 5.0:
        return [0.5, -0.3, 0.2, 0.1]
    return [0.5, -0.2, 0.2, 0.1]


def _ctrl1():
    return ab.theorem1_controller(MINE, lam=0.5, delta=0.25, k=[1, 1, 1], Gamma=0.1,
                                  rho_hat0=0.5)


def _run(theta, b, backend="auto", tf=10.0):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        loop = ab.closed_loop(MINE.plant(theta=theta, b=b), _ctrl1())
        return ab.simulate(loop, tf=tf, x0=X0, backend=backend)


# ----------------------------------------------------------------------------- item 1
def test_callable_theta_and_b_run_compiled_with_the_numbers_of_scipy():
    theta = Custom(_theta, nominal=NOM, breakpoints=_jump5)
    b = Custom(lambda t: 2.0 + 0.5 * np.cos(1.5 * t), nominal=2.0, breakpoints=lambda a, c: [])
    res = _run(theta, b)
    assert res.backend in COMPILED, res.backend_reason
    ref = _run(theta, b, backend="scipy", tf=10.0)
    np.testing.assert_allclose(res.states[:3, -1], ref.states[:3, -1], rtol=1e-4, atol=1e-9)
    assert ab.analysis.dissipation(res).claimed


def test_a_plain_function_as_theta_is_traced_too():
    res = _run(_theta, 2.0)  # as_signal makes it a Custom: traced
    assert res.backend in COMPILED, res.backend_reason


def test_an_untraceable_function_runs_on_scipy_and_names_its_line():
    res = _run(Custom(_theta_branch, nominal=NOM, breakpoints=_jump5), 2.0)
    assert res.backend == "scipy"
    assert "if t < 5.0:" in res.backend_reason and "test_own_parts.py" in res.backend_reason
    assert "a Python branch" in res.backend_reason


def test_math_functions_are_refused_not_traced_as_nan():
    with pytest.raises(TraceError, match=r"turned into a Python float.*np\.sin"):
        trace_signal(lambda t: 1.0 + 0.1 * math.sin(t), 1)


def test_a_trace_that_differs_from_the_function_is_not_trusted():
    rng = np.random.default_rng(0)
    with pytest.raises(TraceError, match="not trusted"):
        trace_signal(lambda t: 1.0 + 0.1 * rng.random() * t, 1)


def test_numpy_functions_trace_and_match():
    def f(t):
        return [np.tanh(t) + np.sqrt(1 + t**2), np.abs(np.sin(t)) * np.exp(-0.1 * t),
                np.arctan(t) + np.where(t > 3.0, 1.0, 0.0) + np.minimum(t, 2.0)]

    fn, z, jumps = trace_signal(f, 3)
    assert jumps  # np.where on t: a comparison
    for t in (0.1, 2.9, 3.1, 7.7):
        np.testing.assert_allclose(np.asarray(fn(t, z), float).ravel(), f(t), rtol=1e-14)


def test_signals_that_differ_in_their_numbers_share_one_expression():
    # (numbers that coincide within one signal count as one: all distinct here)
    a = Custom(lambda t: [0.5 + 0.11 * np.sin(1.3 * t), 0.2, 0.15, 0.3], nominal=NOM)
    b = Custom(lambda t: [0.7 + 0.21 * np.sin(2.9 * t), 0.4, 0.35, 0.1], nominal=NOM)
    c = Custom(lambda t: [0.7 + 0.21 * np.cos(2.9 * t), 0.4, 0.35, 0.1], nominal=NOM)
    assert a.segment_key() == b.segment_key() != c.segment_key()
    assert a.segment_numbers(0, 1).tolist() != b.segment_numbers(0, 1).tolist()
    # a design shared by a and b is right for each, and c (as many numbers, another
    # expression) gets its own (compared with scipy)
    assert c.segment_numbers(0, 1).size == b.segment_numbers(0, 1).size
    for sig in (a, b, c):
        res, ref = _run(sig, 2.0, tf=3.0), _run(sig, 2.0, backend="scipy", tf=3.0)
        assert res.backend in COMPILED
        np.testing.assert_allclose(res.states[:3, -1], ref.states[:3, -1], rtol=1e-5)


def test_a_traced_b_that_jumps_undeclared_keeps_its_sign_check_on_scipy():
    b = Custom(lambda t: -2.0 + 4.0 * ((t % 0.3) < 0.0013) + 0.0 * t, nominal=-2.0)
    g = b.gain()
    assert g.segment_why().startswith("func(t) plays the plant's b(t) and jumps")
    assert b.segment_why() == ""  # the same function as theta: no sign to keep
    ctrl = ab.theorem1_controller(ab.wingrock_system(), lam=0.6, delta=0.6, k=[1, 1],
                                  Gamma=1e-3, rho_hat0=-0.3)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        loop = ab.closed_loop(ab.wingrock_system().plant(theta=ab.paper.THETA, b=b), ctrl,
                              check_assumptions=False)
        with pytest.raises(InputError, match=r"b\(t\).* = 2 at t = "):
            ab.simulate(loop, tf=1.0, x0=ab.paper.X0)


def test_expressions_of_t_are_signals_on_the_compiled_back_end():
    th = Expression(["0.5 + 0.1*sin(2*t)", "-0.25", "0.2", "0.1"], label="theta")
    b = ab.signals.as_signal(sp.Integer(2) + sp.cos(sp.Symbol("t")) / 2, "b")
    assert isinstance(b, Expression) and b.nominal.tolist() == [2.5]
    res = _run(th, "2 + 0.5*cos(t)")
    assert res.backend in COMPILED, res.backend_reason
    with pytest.raises(InputError, match="'a' is not one of the names"):
        Expression("t + a")
    import pickle

    assert pickle.loads(pickle.dumps(th))(1.0).tolist() == th(1.0).tolist()


def test_a_traced_signal_pickles_and_traces_again():
    import pickle

    sig = Custom(np.cos, nominal=1.0)
    assert sig.segment_why() == ""
    again = pickle.loads(pickle.dumps(sig))
    assert again.segment_key() == sig.segment_key()


# ----------------------------------------------------------------------------- item 2
def _track():
    return exact_tracking_controller(MINE, lam=0.5, k=[1, 1, 1], Gamma=0.1, rho_hat0=0.5,
                                     mu_max=10.0)


def _track_run(ref, command=None, tf=10.0):
    plant = MINE.plant(theta=[0.5, -0.3, 0.2, 0.1], b=2.0, name="plant")
    cmd = SquareWave(amplitude=0.2, period=10.0) if command is None else command
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return ab.simulate(tracking_loop(plant, _track(), ref, command=cmd), tf=tf,
                           x0=[0.1, 0.0, 0.0])


def test_a_tf_reference_is_fused_with_the_dissipation_check_and_equals_the_library_model():
    w = 2.0
    res = _track_run(ct.tf([w**4], np.poly([-w] * 4)))
    lib = _track_run(reference_model(3, bandwidth=w))
    assert res.path == "fused" and res.backend in COMPILED, res.backend_reason
    d = ab.analysis.dissipation(res)
    assert d.claimed and d.relative_margin < 1e-6
    np.testing.assert_allclose(res.outputs[:3, -1], lib.outputs[:3, -1], rtol=1e-6,
                               atol=1e-10)


def test_a_tf_reference_needs_the_relative_degree():
    with pytest.raises(ValueError, match=r"relative degree 1 < n \+ 1 = 4"):
        lti_reference(ct.tf([1.0, 1.0], [1.0, 2.0, 1.0]), 3)
    with pytest.raises(ValueError, match="D != 0"):
        lti_reference(ct.ss(-1.0, 1.0, 1.0, 1.0), 1)


def _ref_upd(t, x, u, params):
    w = params["w"]
    return [x[1], x[2], x[3],
            w**4 * (u[0] - x[0]) - 4 * w**3 * x[1] - 6 * w**2 * x[2] - 4 * w * x[3]]


def _ref_upd_branch(t, x, u, params):
    if x[0] > 10.0:
        return [0.0, 0.0, 0.0, 0.0]
    return _ref_upd(t, x, u, params)


def _nl_ref(upd):
    return ct.nlsys(upd, lambda t, x, u, params: x, inputs=["r"], states=4,
                    outputs=["yr", "yr_d1", "yr_d2", "yr_d3"], params={"w": 2.0}, name="ref")


def test_a_traceable_nlsys_reference_is_fused_and_an_untraceable_one_says_why():
    res = _track_run(_nl_ref(_ref_upd))
    assert res.path == "fused" and res.backend in COMPILED, res.backend_reason
    assert ab.analysis.dissipation(res).claimed
    lib = _track_run(reference_model(3, bandwidth=2.0))
    np.testing.assert_allclose(res.outputs[:3, -1], lib.outputs[:3, -1], rtol=1e-6,
                               atol=1e-10)
    bad = _track_run(_nl_ref(_ref_upd_branch), tf=2.0)
    assert bad.path == "generic" and bad.backend == "scipy"
    assert "'ref' update function cannot be traced" in bad.backend_reason
    assert "if x[0] > 10.0:" in bad.backend_reason


def test_a_callable_command_runs_compiled():
    res = _track_run(reference_model(3, bandwidth=2.0), command=lambda t: 0.2 * np.sin(0.6 * t),
                     tf=5.0)
    assert res.backend in COMPILED, res.backend_reason


# ----------------------------------------------------------------------------- item 3
class _Th:
    def __init__(self, a, w):
        self.a, self.w = a, w

    def __call__(self, t):
        return [0.5 + self.a * np.sin(self.w * t), 0.2]


def _family(rng):
    a, w = float(rng.uniform(0.0, 0.1)), float(rng.uniform(1.0, 3.0))
    return {"theta": Custom(_Th(a, w), nominal=[0.5, 0.2], breakpoints=lambda t0, tf: []),
            "b": "2 + 0.3*cos(t)", "x0": (float(rng.uniform(-1.0, 1.0)), 0.5)}


def _family_by_run(run):
    return {"x0": (0.1 * (run + 1), 0.0), "theta": lambda t: [0.5, 0.2 + 0.01 * run]}


def _bad_b_in_run_1(run):
    return {"b": (lambda t: -1.0 + 2.0 * np.cos(2.0 * t)) if run == 1 else 2.0}


_TWO = None


def _two():
    from adaptivebook.apps import studies

    return studies.System(("x1", "x2"), (("x1*cos(x1)", "0"), ("0", "x1*x2")), name="mine")


def test_a_study_family_gives_the_same_table_serial_and_process():
    pytest.importorskip("pandas")
    from adaptivebook.apps import studies

    st = studies.Study(_two(), controllers=("Theorem1", "Theorem2"), family=_family, runs=4,
                       tf=3.0, constants={"delta": 0.2, "rho_hat0": 0.5, "theta_nominal": (0.5,
                                                                                        0.2)})
    serial = studies.run_study(st, executor="serial")
    process = studies.run_study(st, executor="process", workers=2)
    assert (serial.table["status"] == "ok").all(), serial.table["reason"].tolist()
    cols = [c for c in serial.table.columns if c not in ("reason",)]
    num = serial.table[cols].select_dtypes("number").columns
    num = [c for c in num if c != "nfev"]
    np.testing.assert_array_equal(serial.table[num].to_numpy(), process.table[num].to_numpy())
    assert serial.table["x0_1"].nunique() == 4  # the family's numbers are columns


def test_study_constants_take_your_own_theta_and_a_family_by_run_index():
    pytest.importorskip("pandas")
    from adaptivebook.apps import studies

    st = studies.Study(_two(), controllers=("Theorem1",), runs=2, tf=2.0,
                       constants={"theta": _Th(0.05, 2.0), "x0": (0.5, 0.0), "delta": 0.2,
                                  "rho_hat0": 0.5})
    assert (studies.run_study(st, executor="serial").table["status"] == "ok").all()
    st2 = studies.Study(_two(), controllers=("Theorem1",), runs=2, tf=2.0,
                        family=studies.Family(_family_by_run, by="run"),
                        constants={"delta": 0.2, "rho_hat0": 0.5})
    assert studies.run_study(st2, executor="serial").table["x0_1"].tolist() == [0.1, 0.2]


def test_study_family_refusals_name_the_quantity_and_a_bad_run_is_recorded():
    pytest.importorskip("pandas")
    from adaptivebook.apps import studies

    with pytest.raises(ValueError, match=r"family: unknown quantities \['omega'\]"):
        studies.Study(_two(), family=lambda rng: {"omega": 1.0}, runs=1,
                      constants={"theta_nominal": (1.0, 1.0), "x0": (1.0, 0.0)})
    with pytest.raises(ValueError, match=r"vary: unknown quantities \['theta'\]"):
        studies.Study(_two(), vary={"theta": studies.Uniform(0.0, 1.0)}, runs=1,
                      constants={"theta_nominal": (1.0, 1.0), "x0": (1.0, 0.0)})
    st = studies.Study(_two(), controllers=("Theorem2",), runs=2, tf=1.0,
                       family=studies.Family(_bad_b_in_run_1, by="run"),
                       constants={"theta_nominal": (0.5, 0.2), "x0": (0.5, 0.0), "delta": 0.2})
    table = studies.run_study(st, executor="serial").table
    assert table["status"].tolist() == ["ok", "failed"]
    assert "contains 0: Assumptions 2-3" in table["reason"].iloc[1]


def _square(t):
    return 0.2 * np.sign(np.sin(2 * np.pi * t / 10.0))


def test_a_traced_command_that_jumps_gives_the_square_waves_numbers():
    # the expression is read inside its segment: at a segment's end, sin of a rounded k pi
    # has either sign, and the level across the jump would enter the solver's last step
    sq = SquareWave(amplitude=0.2, period=10.0)
    cmd = Custom(_square, nominal=0.2, breakpoints=sq.breakpoints)
    assert cmd.segment_why() == "" and cmd.segment_numbers(5.0, 10.0)[-2:].tolist() == [5, 10]
    ref = reference_model(3, bandwidth=2.0)
    res = _track_run(ref, command=cmd, tf=20.0)
    lib = _track_run(ref, command=sq, tf=20.0)
    assert res.backend in COMPILED, res.backend_reason
    # the same levels on the same segments: the same numbers (1.5e-8 apart unclamped)
    np.testing.assert_allclose(res.outputs[:, -1], lib.outputs[:, -1], rtol=1e-12, atol=1e-15)


_CLI_FAMILY = '''
import numpy as np


def family(rng):
    a = float(rng.uniform(0.0, 0.4))
    return {"theta": lambda t: [-26.6667 + a * np.sin(2.0 * t), 0.67485],
            "x0": (float(rng.uniform(-1.0, 1.0)), 2.5)}
'''


def test_the_study_cli_takes_a_family_file(tmp_path, capsys):
    pytest.importorskip("pandas")
    pytest.importorskip("pyarrow")
    import pandas as pd

    from adaptivebook.apps import cli

    (tmp_path / "my_family.py").write_text(_CLI_FAMILY, encoding="utf-8")
    out = tmp_path / "S"
    code = cli.main(["study", "--runs", "2", "--tf", "1", "--executor", "serial", "--quiet",
                     "--out", str(out), "--family", f"{tmp_path / 'my_family.py'}:family"])
    assert code == 0, capsys.readouterr().err
    table = pd.read_parquet(out / "runs.parquet")
    assert (table["status"] == "ok").all() and table["x0_2"].eq(2.5).all()
    assert cli.main(["study", "--out", str(tmp_path / "T"), "--family",
                     f"{tmp_path / 'my_family.py'}:nothing"]) == 2
    assert "has no function 'nothing'" in capsys.readouterr().err
    assert not (tmp_path / "T").exists()
