"""Property-based tests (hypothesis) over the public constructors, signals and simulate options.

The property, for every generated input: it is accepted and gives finite
results, or it raises one of adaptivebook's documented exceptions
(``ValueError``/``TypeError`` and their subclasses in
:mod:`adaptivebook.core.validation`) whose message names the parameter. Example
counts are modest so that the file runs in about a minute; run with
``--hypothesis-show-statistics`` to see how many cases each test generated.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
import sympy as sp
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import adaptivebook as ab
from adaptivebook import validation as v

WING = ab.wingrock_system()
X1, X2 = sp.symbols("x1 x2")
SETTINGS = dict(deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                      HealthCheck.function_scoped_fixture],
                derandomize=True)

#: numbers a careless user passes: ordinary, tiny, huge, zero, negative, nan, inf
reals = st.one_of(
    st.floats(min_value=-10, max_value=10, allow_nan=False),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 1e-300, 1e300, -1.0, 0.6, 1.0]),
)
#: and things that are not numbers at all
junk = st.one_of(st.none(), st.text(max_size=3), st.just(1 + 2j), st.just([1.0, "a"]),
                 st.booleans())
values = st.one_of(reals, reals, reals, junk)


def _names_parameter(err: BaseException, names) -> bool:
    msg = str(err)
    return any(n in msg or repr(n) in msg for n in names)


def _accepted_or_named(fn, names):
    """Run ``fn``; a documented exception must name one of ``names``."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # warnings (kappa, Assumption 1) are allowed
            return fn()
    except (ValueError, TypeError) as err:
        assert _names_parameter(err, names), f"{type(err).__name__}: {err} (names none of {names})"
        return None


# ----------------------------------------------------------------------------- constructors
@settings(max_examples=40, **SETTINGS)
@given(lam=values, delta=values, k=st.one_of(values, st.lists(reals, min_size=1, max_size=3)),
       Gamma=st.one_of(values, st.lists(reals, min_size=2, max_size=2)), eps_psi=values)
def test_theorem2_constructor(lam, delta, k, Gamma, eps_psi):
    ctrl = _accepted_or_named(
        lambda: ab.theorem2_controller(WING, lam=lam, delta=delta, k=k, Gamma=Gamma,
                                       eps_psi=eps_psi),
        ["lam", "delta", "k", "Gamma", "eps_psi"])
    if ctrl is not None:
        for key, val in ctrl.params.items():
            assert np.all(np.isfinite(np.asarray(val, float))), key


@settings(max_examples=30, **SETTINGS)
@given(rho_hat0=values, gamma_rho=values, direction=st.sampled_from([None, 1, -1, 0, 2, "x"]),
       theta_hat0=st.one_of(values, st.lists(reals, min_size=1, max_size=3)))
def test_theorem1_constructor(rho_hat0, gamma_rho, direction, theta_hat0):
    ctrl = _accepted_or_named(
        lambda: ab.theorem1_controller(WING, lam=0.6, delta=0.6, k=1.0, Gamma=1e-3,
                                       rho_hat0=rho_hat0, gamma_rho=gamma_rho,
                                       direction=direction, theta_hat0=theta_hat0),
        ["rho_hat0", "gamma_rho", "direction", "theta_hat0"])
    if ctrl is not None:
        rho = ctrl.params["ctrl_rho_hat0"]
        assert rho != 0 and math.isfinite(rho)


@settings(max_examples=40, **SETTINGS)
@given(kind=st.sampled_from(["a", "b", "c"]), lam=values, delta=values, k=values,
       gamma_a=values, damping=st.one_of(st.booleans(), values))
def test_section3_constructors(kind, lam, delta, k, gamma_a, damping):
    make = {"a": lambda: ab.example_a_controller(lam=lam, k=k, gamma_a=gamma_a),
            "b": lambda: ab.example_b_controller(lam=lam, delta=delta, k=k, gamma_a=gamma_a,
                                                 damping=damping),
            "c": lambda: ab.example_c_controller(lam=lam, delta=delta, k=k, gamma_a=gamma_a)}
    ctrl = _accepted_or_named(make[kind], ["lam", "delta", "k", "gamma_a", "damping"])
    if ctrl is not None:
        assert all(math.isfinite(float(val)) for val in ctrl.params.values())
        if kind == "b":
            assert ctrl.params["ctrl_damping"] in (0.0, 1.0)


# ----------------------------------------------------------------------------- regressors
atoms = st.sampled_from([X1, X2, X1**2, X1 * X2, sp.sin(X1), sp.exp(X2) - 1, sp.sqrt(X1),
                         sp.Abs(X2), sp.I * X1, sp.log(1 + X1**2), sp.sign(X1),
                         1 / (1 + X1**2), sp.tanh(X2), sp.floor(X1), X1 ** sp.Rational(1, 3)])


@settings(max_examples=40, **SETTINGS)
@given(a=atoms, b=atoms, op=st.sampled_from(["+", "*", "-"]))
def test_regressors(a, b, op):
    e = {"+": a + b, "*": a * b, "-": a - b}[op]
    e = e - e.subs({X1: 0, X2: 0})  # phi_i(0) = 0, so only smoothness and reality are tested
    sysm = _accepted_or_named(lambda: ab.StrictFeedback([X1, X2], [[X1], [e]]),
                              ["regressor phi_2"])
    if sysm is not None:
        pts = np.random.default_rng(1).uniform(-3, 3, (20, 2))
        vals = np.array([sysm.regressor(p) for p in pts])
        assert np.all(np.isfinite(vals))


# ----------------------------------------------------------------------------- signals
@settings(max_examples=50, **SETTINGS)
@given(nominal=st.one_of(values, st.lists(reals, min_size=1, max_size=3)),
       relative=values, omega=values, phase=values, t=st.floats(0, 50))
def test_switching(nominal, relative, omega, phase, t):
    sig = _accepted_or_named(lambda: ab.Switching(nominal, relative=relative, omega=omega,
                                                  phase=phase),
                             ["nominal", "relative", "omega", "phase"])
    if sig is not None:
        assert np.all(np.isfinite(sig(t))) and math.isfinite(sig.radius())
        assert sig.n_breakpoints(0.0, 1.0) >= 0


@settings(max_examples=40, **SETTINGS)
@given(offset=values, amplitude=values, omega=values, nu=values, t=st.floats(0, 50))
def test_wingrock_b(offset, amplitude, omega, nu, t):
    sig = _accepted_or_named(lambda: ab.wingrock_b(offset=offset, amplitude=amplitude,
                                                   omega=omega, nu=nu),
                             ["offset", "amplitude", "omega", "nu"])
    if sig is not None:
        val = sig.value(t)
        assert math.isfinite(val) and val != 0 and np.sign(val) == np.sign(sig.nominal[0])


@settings(max_examples=40, **SETTINGS)
@given(out=st.one_of(values, st.lists(reals, min_size=0, max_size=3)),
       nominal=st.one_of(reals, st.lists(reals, min_size=1, max_size=2)))
def test_custom_signal(out, nominal):
    sig = _accepted_or_named(lambda: ab.Custom(lambda t: out, nominal=nominal),
                             ["nominal", "func(t)"])
    if sig is not None:
        val = sig(1.0)
        assert val.shape == sig.nominal.shape and np.all(np.isfinite(val))


# ----------------------------------------------------------------------------- simulate options
@pytest.fixture(scope="module")
def loop():
    return ab.paper.section5_loops(which=("Theorem2",))["Theorem2"]


methods = st.one_of(st.sampled_from(list(v.SOLVER_METHODS)),
                    st.sampled_from(["lsoda", "Euler", "", "rk45"]), st.none())
small_pos = st.one_of(st.floats(1e-12, 1e-3), reals)
ints = st.one_of(st.integers(-5, 5000), st.floats(allow_nan=True), st.just("10"))


@settings(max_examples=40, **SETTINGS)
@given(method=methods, rtol=small_pos, atol=small_pos, n_points=ints, dense=ints,
       max_rhs=st.one_of(st.integers(-5, 100_000), reals), max_step=st.one_of(reals, small_pos))
def test_simulate_options(loop, method, rtol, atol, n_points, dense, max_rhs, max_step):
    names = ["method", "rtol", "atol", "n_points", "dense_per_step", "max_rhs_per_segment",
             "max_step", "right-hand-side calls"]
    try:
        res = _accepted_or_named(
            lambda: ab.simulate(loop, tf=0.02, x0=ab.paper.X0, method=method, rtol=rtol,
                                atol=atol, n_points=n_points, dense_per_step=dense,
                                max_rhs_per_segment=max_rhs, max_step=max_step), names)
    except ab.SimulationError as err:  # a budget of calls too small for these tolerances
        assert "right-hand-side calls" in str(err), str(err)
        return
    if res is not None:
        assert np.all(np.isfinite(res.states)) and np.all(np.isfinite(res.outputs))


keys = st.one_of(st.sampled_from(["ctrl_Gamma", "ctrl_k", "ctrl_lam", "ctrl_delta", "ctrl_xi0",
                                  "ctrl_eps_psi", "ctrl_theta_hat0", "ctrl_Gama", "Gamma",
                                  "ctrl_gamma_rho", "plant_theta", "ctrl_xi_0"]),
                 st.text(min_size=1, max_size=8))


@settings(max_examples=40, **SETTINGS)
@given(key=keys, value=st.one_of(values, st.lists(reals, min_size=2, max_size=2)))
def test_simulate_params(loop, key, value):
    res = _accepted_or_named(
        lambda: ab.simulate(loop, tf=0.02, x0=ab.paper.X0, params={key: value}), [key])
    if res is not None:
        assert key in loop.params or key in ab.loop_parts(loop)[1].params
        assert np.all(np.isfinite(res.states)) and np.all(np.isfinite(res.outputs))


@settings(max_examples=30, **SETTINGS)
@given(tf=values, x0=st.one_of(values, st.lists(reals, min_size=1, max_size=5)))
def test_simulate_tf_and_x0(loop, tf, x0):
    try:
        res = _accepted_or_named(lambda: ab.simulate(loop, tf=tf, x0=x0, n_points=11),
                                 ["tf", "x0", "rho_hat", "xi(0)"])
    except ab.SimulationError as err:  # a huge state: the failure names time and signal
        assert "t=" in str(err), str(err)
        return
    if res is not None:
        assert np.all(np.isfinite(res.states))


# ----------------------------------------------------------------------------- issue 17 families
#: text a careless or hostile user types as a regressor or an answer
_tokens = st.sampled_from(["x1", "x2", "x3", "2", "0.5", "0.0", "+", "-", "*", "/", "**", "(",
                           ")", "sin(", "erf(", "exp(", "__import__", ".", "[", "]", ",", "'",
                           "lambda", ":", "True", "1j", " ", "os", "=", "<"])
texts = st.lists(_tokens, min_size=1, max_size=12).map("".join)


@settings(max_examples=200, **SETTINGS)
@given(text=texts)
def test_the_expression_parser_builds_or_refuses_naming_the_text(text):
    from adaptivebook.core.expressions import parse

    names = {"x1": X1, "x2": X2}
    try:
        e = parse(text, names, what="regressor phi_1")
    except v.InputError as err:
        assert "regressor phi_1" in str(err)
        return
    # accepted: a sympy expression in the given names only, equal to what sympy reads
    assert isinstance(e, sp.Expr)
    assert e.free_symbols <= {X1, X2}
    ref = sp.sympify(text, locals=dict(names))  # only arithmetic got here: safe to compare
    assert sp.simplify(e - ref) == 0 or (e.has(sp.zoo, sp.nan) and ref.has(sp.zoo, sp.nan))


#: what Python would coerce silently into a number
coercible = st.one_of(st.booleans(), st.text(alphabet="0123456789.-", min_size=1, max_size=4),
                      st.complex_numbers(allow_nan=False, allow_infinity=False,
                                         max_magnitude=10).filter(lambda z: z.imag != 0),
                      st.lists(st.booleans(), min_size=1, max_size=2))


@settings(max_examples=60, **SETTINGS)
@given(key=st.sampled_from(["lam", "delta", "k", "Gamma", "rho_hat0", "theta_hat0", "mu_max",
                            "eps_psi", "printed_psi"]), value=coercible)
def test_no_constant_is_coerced_from_a_bool_a_string_or_a_complex(key, value):
    base = dict(lam=0.6, delta=0.6, k=[1, 1], Gamma=1e-3, rho_hat0=-0.3)
    with pytest.raises((TypeError, ValueError), match=key):
        ab.theorem1_controller(WING, **{**base, key: value})


@settings(max_examples=60, **SETTINGS)
@given(d=st.floats(1e-3, 1.0), off=st.floats(-1e-13, 1e-13), scale=st.sampled_from(
    [1.0, 1e-200, 1e-310, 1e100]))
def test_gamma_is_stored_exactly_symmetric_or_refused(d, off, scale):
    G = np.array([[d, d * off], [0.0, 2 * d]]) * scale
    try:
        ctrl = ab.theorem1_controller(WING, lam=0.6, delta=0.6, k=1, Gamma=G, rho_hat0=-0.3)
    except ValueError as err:
        assert "Gamma" in str(err)
        assert scale == 1e-310 or abs(off) * d * scale > 1e-12 * 2 * d * scale
        return
    S = np.asarray(ctrl.params["ctrl_Gamma"])
    assert np.array_equal(S, S.T) and np.linalg.eigvalsh(S).min() >= np.finfo(float).tiny


# ----------------------------------------------------------------------------- issue 27: claims
#: the third-order system of benchmarks/bench_backends.py (its regressor in the last row)
S3 = ab.StrictFeedback([X1, X2, sp.Symbol("x3")], [[0], [0], [sp.sin(sp.Symbol("x3"))]])
#: words a refusal during the run uses to say why (the gain at x0, the certificate, what to do)
REASONS = ("gain at x0", "kappa", "identity", "tighten", "overflow", "horizon", "smaller",
           "right-hand-side calls", "not finite", "Nussbaum", "mu")


def claims_loop(kind, n, sign, lam, k, Gamma, delta_factor):
    """A Theorem 1 or 2 loop on the wing rock (n = 2) or the sin(x3) system (n = 3), with
    switching theta(t) inside delta (Assumption 1) and b(t) of sign ``sign``."""
    if n == 2:
        system, theta = WING, ab.paper.THETA
        b = ab.wingrock_b(offset=2.0 * sign)
    else:
        system, theta = S3, ab.Switching([0.8], relative=0.2, omega=3.0)
        b = ab.wingrock_b(offset=1.5 * sign, amplitude=0.3)
    delta = theta.radius() * delta_factor
    if kind == "Theorem1":
        ctrl = ab.theorem1_controller(system, lam=lam, delta=delta, k=k, Gamma=Gamma,
                                      rho_hat0=0.3 * sign)
    else:
        ctrl = ab.theorem2_controller(system, lam=lam, delta=delta, k=k, Gamma=Gamma)
    return ab.closed_loop(system.plant(theta=theta, b=b, name="plant"), ctrl)


def claims_outcome(kind, n, sign, x0, lam, k, Gamma, delta_factor, tf, backend="auto",
                   budget=1000):
    """``(outcome, detail)``: ``"held"`` (a result, and the claims hold on it), ``"refused
    before"`` (an InputError naming a parameter), ``"refused during"`` (a SimulationError
    that says why), or ``"broken"`` (a result that breaks the library's own identity, or a
    refusal without a reason). ``budget``: ``max_rhs_per_segment`` (the default 10,000 takes
    30-90 s to refuse a loop whose gain at x0 is 2e6; 1,000 refuses it in a few seconds)."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # kappa, the gain at x0: said, allowed
            loop = claims_loop(kind, n, sign, lam, k, Gamma, delta_factor)
            res = ab.simulate(loop, tf=tf, x0=x0, backend=backend, max_rhs_per_segment=budget)
            d = ab.analysis.dissipation(res)
    except v.InputError as err:
        named = any(w in str(err) for w in ("x0", "lam", "delta", "k", "Gamma", "atol"))
        return ("refused before" if named else "broken"), str(err)[:160]
    except ab.SimulationError as err:
        said = any(w in str(err) for w in REASONS)
        return ("refused during" if said else "broken"), str(err)[:160]
    if not (np.all(np.isfinite(res.states)) and np.all(np.isfinite(res.outputs))):
        return "broken", "non-finite result"
    if not d.claimed:
        return "broken", f"claims withdrawn on a loop inside the assumptions: {d.why_not}"
    if not d.relative_margin <= 1e-6:
        return "broken", f"dissipation margin {d.relative_margin:.3g} V(0) > 1e-6"
    if kind == "Theorem2" and not d.xi_dot_min >= 0:
        return "broken", f"xi' = {d.xi_dot_min:.3g} < 0"
    return "held", f"margin {d.relative_margin:.2g}"


#: the harder ranges of issue 27: x0 up to 3 per state, gains k up to 20, any Gamma
hard_claims = dict(
    kind=st.sampled_from(["Theorem1", "Theorem2"]), n=st.sampled_from([2, 3]),
    sign=st.sampled_from([-1.0, 1.0]),
    x0=st.lists(st.floats(-3.0, 3.0, allow_nan=False), min_size=3, max_size=3),
    lam=st.floats(0.1, 1.2), k=st.floats(0.1, 20.0),
    Gamma=st.sampled_from([1e-4, 1e-3, 1e-2, 0.1, 1.0]), delta_factor=st.floats(1.0, 3.0),
    tf=st.sampled_from([2.0, 4.0]))


def check_claims(kind, n, sign, x0, lam, k, Gamma, delta_factor, tf):
    outcome, detail = claims_outcome(kind, n, sign, x0[:n], lam, k, Gamma, delta_factor, tf)
    assert outcome != "broken", detail
    return outcome


@settings(max_examples=25, **SETTINGS)
@given(**hard_claims)
def test_every_run_holds_the_claims_or_is_refused_with_the_reason(kind, n, sign, x0, lam, k,
                                                                   Gamma, delta_factor, tf):
    """Issue 27: none returns a result that breaks the library's own identity; the large run
    is benchmarks/property_claims.py (500 examples)."""
    check_claims(kind, n, sign, x0, lam, k, Gamma, delta_factor, tf)
