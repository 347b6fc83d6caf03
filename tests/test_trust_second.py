"""Issue 27, the parts outside the simulation pipeline: bounded parser, a cache that
verifies, the CLI's last mile, immutable signals, the role of b, smaller refusals."""

from __future__ import annotations

import time

import pytest
import sympy as sp

from adaptivebook.core.expressions import MAX_TERMS, bound, parse, to_expr
from adaptivebook.core.validation import InputError

X = sp.symbols("x1:9")
NAMES = {str(s): s for s in X}


# ------------------------------------------------------------------ item 3: bounded values
@pytest.mark.parametrize("text, why", [
    ("((9**999)**999)**999", "digits"),
    ("((x1+1)**1000)**1000", "terms"),
    ("(x1+x2+x3+x4+x5+x6+x7+x8)**1000", "terms"),
    ("(x1**1000)**1000", "degree"),
    ("exp(9**999)", "digits"),
    ("(x1+1)**1000*(x2+1)**1000", "terms"),
])
def test_parser_refuses_values_too_large_fast(text, why):
    t0 = time.perf_counter()
    with pytest.raises(InputError, match=f"W1 = .* is too large .*{why}"):
        parse(text, NAMES, what="W1")
    assert time.perf_counter() - t0 < 0.5


@pytest.mark.parametrize("text", ["9**999", "(x1+1)**1000", "x1**1000*x2**1000",
                                  "(x1+x2+1)**40", "1e-300**13", "x1**(x2+1000)",
                                  "sin(x1)**1000/(x2+1)**30", "exp(700)"])
def test_parser_keeps_large_but_bounded_values(text):
    e = parse(text, NAMES)
    assert e == sp.sympify(text, locals=NAMES)


def test_bound_counts_terms_as_expand_does():
    x1, x2 = X[:2]
    e = (x1 + x2 + 1) ** 20
    assert round(10 ** bound(e).terms) >= len(sp.expand(e).args) == 231
    assert 10 ** bound((x1 + 1) ** 1000).terms == pytest.approx(1001)


def test_sympy_values_are_bounded_too():
    with pytest.raises(InputError, match="phi_1 is too large"):
        to_expr(sp.Add(*X) ** 1000, NAMES, what="phi_1")
    assert MAX_TERMS >= 1001


def test_strict_feedback_regressor_strings_are_bounded():
    from adaptivebook.model.systems import StrictFeedback

    t0 = time.perf_counter()
    with pytest.raises(InputError, match="regressor phi_1 .* too large"):
        StrictFeedback([X[0]], [["((x1+1)**1000)**1000 - 1"]])
    with pytest.raises(InputError, match="regressor phi_2 .* too large"):
        StrictFeedback(X[:2], [["x1", "0"], ["(x1+x2)**999*(x1-x2)**999", "x2"]])
    assert time.perf_counter() - t0 < 1.0


def test_real_forms_abs_squared_and_unevaluated_derivative():
    x1 = X[0]
    assert to_expr(sp.Abs(x1) ** 2, NAMES) == x1**2
    assert to_expr("abs(x1)**4 + abs(x1)", NAMES) == x1**4 + sp.Abs(x1)
    assert to_expr(sp.Derivative(x1**3, x1), NAMES) == 3 * x1**2
    with pytest.raises(InputError, match="derivative of order"):
        to_expr(sp.Derivative(x1**3, (x1, 10**6)), NAMES, what="W1")


def test_checker_accepts_abs_squared_and_derivative_forms():
    from adaptivebook.apps import exercises as ex

    refs, allowed = ex._ref_ex1()
    x1 = allowed["x1"]
    zeta = refs["zeta1"].subs(x1**2, sp.Abs(x1) ** 2)
    assert zeta.has(sp.Abs)
    assert ex.check_ex1(zeta1=zeta).answers[0].status == "correct"
    assert ex.check_ex1(zeta1=str(zeta)).answers[0].status == "correct"
    assert ex.check_ex1(W1=sp.Derivative(x1**2, x1) / 2).answers[0].status == "correct"
