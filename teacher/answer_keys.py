"""The answers of notebook 09, in clear, and the fingerprints the package ships instead.

Teacher material (not in the wheel, not in the student bundle). ``reference()``
computes every answer with the library (the symbolic design of Exercise 1, the
simulations of Exercises 2-4) and holds the multiple-choice letters;
``write()`` turns them into ``adaptivebook/apps/answer_keys.py``: salted digests
of the values (numbers: the cells within the tolerance; expressions: the values at
fixed sample points), never the values.

    PYTHONPATH=$PWD python teacher/answer_keys.py          # rewrite the fingerprints
    PYTHONPATH=$PWD python teacher/answer_keys.py --check  # exit 1 if they are stale
"""

from __future__ import annotations

import functools
import pathlib
import sys

import numpy as np
import sympy as sp

ROOT = pathlib.Path(__file__).resolve().parents[1]
TARGET = ROOT / "adaptivebook" / "apps" / "answer_keys.py"

#: the multiple-choice answers (the package holds their digests only)
LETTERS = {"new_terms": {"a", "b"}, "refused_by": {"b"}, "why_rho_hat": {"b"},
           "failing_condition": {"c"}, "budget_stops": {"b"}, "lobe_b_neg": {"a"},
           "lambda_is": {"b"}}

#: tolerance of each numeric answer (rtol, atol), as the tasks state them
TOLERANCES = {"t_escape": (1e-3, 0.0), "growth": (0.05, 0.0), "ratios": (1e-4, 0.0),
              "ratios_se": (1e-3, 0.0), "period_min_sc": (0.01, 0.5), "xi_stop_se": (0.0, 0.01),
              "xmax_ratio": (0.02, 0.0), "rates": (1e-3, 0.0)}


def _wing_plant(b=None):
    import adaptivebook as ab

    return ab.wingrock_system().plant(theta=ab.paper.THETA, b=ab.paper.B if b is None else b,
                                      name="plant")


def _adversarial_budget(N, xi, b_lo=1.0, b_hi=3.0):
    v = np.array([N(x) for x in xi])
    f = np.where(v > 0, b_hi, b_lo) * v + 1
    return np.concatenate([[0.0], np.cumsum(0.5 * (f[1:] + f[:-1]) * np.diff(xi))])


@functools.cache
def reference() -> dict:
    """Every answer of notebook 09, computed with the library (about 3 s)."""
    import adaptivebook as ab
    from adaptivebook.nussbaum import SquareCos, sin_exp

    P = ab.paper
    out = {}
    # Exercise 1: the first backstepping step for x1' = theta x1^2 + x2, x2' = b u
    x1, x2 = sp.symbols("x1 x2")
    d = ab.derive(ab.StrictFeedback([x1, x2], [[x1**2], [0]], name="phi1 = x1^2"))
    out.update(W1=sp.Matrix(d.W[0])[0, 0], zeta1=sp.sympify(d.zeta[0]),
               alpha1=sp.sympify(d.alpha[0]), w2=sp.Matrix(d.w[1])[0, 0])
    # Exercise 2: Theorem 1 with the wrong control direction
    ctrl = ab.theorem1_controller(ab.wingrock_system(), lam=P.LAM, delta=P.DELTA, k=P.K,
                                  Gamma=P.GAMMA, rho_hat0=+0.3)
    loop = ab.closed_loop(_wing_plant(), ctrl, check_assumptions=False)
    try:
        ab.simulate(loop, tf=P.TF, x0=P.X0, max_rhs_per_segment=1000)
    except ab.SimulationError as err:
        out["t_escape"] = float(err.t)
    x = ab.analysis.state_norm(ab.simulate(loop, tf=(1 - 1e-4) * out["t_escape"], x0=P.X0))
    out["growth"] = float(x[-1] / x[0])
    # Exercise 3: xi^2 cos xi, not enhanced
    sc = SquareCos()
    out["ratios"] = {m: float(np.divide(*sc.truncated_integrals((2 * m + 1) * np.pi, n=20001)))
                     for m in range(1, 7)}
    out["ratios_se"] = {k: float(np.divide(*sin_exp.truncated_integrals(k * np.pi + np.pi / 2,
                                                                        n=20001)))
                        for k in range(1, 5)}
    xi_sc, xi_se = np.linspace(0, 60, 30001), np.linspace(0, 4, 40001)
    b_sc, b_se = _adversarial_budget(sc, xi_sc), _adversarial_budget(sin_exp, xi_se)
    out["period_min_sc"] = [float(b_sc[(xi_sc > 2 * np.pi * (m - 1)) & (xi_sc <= 2 * np.pi * m)]
                                  .min()) for m in range(1, 10)]
    out["xi_stop_se"] = float(xi_se[np.argmax(b_se < -1.0)])
    xmax, fails = {}, False
    for b_name, b in (("b<0", None), ("b>0", ab.wingrock_b(offset=2.0))):
        for N in (sin_exp, SquareCos()):
            c = ab.theorem2_controller(ab.wingrock_system(), lam=P.LAM, delta=P.DELTA, k=P.K,
                                       Gamma=P.GAMMA, nussbaum=N,
                                       allow_non_enhanced=not N.enhanced)
            try:
                res = ab.simulate(ab.closed_loop(_wing_plant(b), c), tf=P.TF, x0=P.X0)
            except ab.SimulationError:
                fails = True
                continue
            xn = ab.analysis.state_norm(res)
            fails |= bool(xn[-1] > 1e-6 * xn[0])
            xmax[b_name, type(N).__name__] = float(xn.max())
    out["any_run_fails"] = fails
    out["xmax_ratio"] = xmax["b<0", "SquareCos"] / xmax["b<0", "SinExp"]
    # Exercise 4: is lambda the decay rate?
    from adaptivebook.apps.exercises import LAMBDAS

    out["rates"] = {}
    for lam in LAMBDAS:
        lp = P.section5_loops(lam=lam, which=("Theorem1",))["Theorem1"]
        out["rates"][lam] = float(ab.analysis.decay_rate(ab.simulate(lp, tf=P.TF, x0=P.X0)))
    out.update(LETTERS)
    return out


def keys() -> dict:
    """The fingerprints of :func:`reference` (what the package ships)."""
    from adaptivebook.apps import exercises as ex

    ref, out = reference(), {}
    for name in ("W1", "zeta1", "alpha1", "w2"):
        out[name] = ex.expr_key(name, ref[name])
    for name, (rtol, atol) in TOLERANCES.items():
        v = ref[name]
        if isinstance(v, dict):
            out[name] = {k: ex.number_key(f"{name}/{k}", x, rtol, atol) for k, x in v.items()}
        elif isinstance(v, list):
            out[name] = [ex.number_key(f"{name}/{i}", x, rtol, atol) for i, x in enumerate(v)]
        else:
            out[name] = ex.number_key(name, v, rtol, atol)
    out["any_run_fails"] = ex.bool_key("any_run_fails", ref["any_run_fails"])
    return out


def _literal(obj, indent=0) -> str:
    pad = " " * indent
    if isinstance(obj, dict):
        items = [f"{pad}    {k!r}: {_literal(v, indent + 4).lstrip()}," for k, v in obj.items()]
        return "{\n" + "\n".join(items) + f"\n{pad}}}"
    if isinstance(obj, list):
        return "[\n" + "\n".join(f"{pad}    {_literal(v, indent + 4).lstrip()}," for v in obj) \
            + f"\n{pad}]"
    if isinstance(obj, frozenset):
        return "frozenset({" + ", ".join(repr(v) for v in sorted(obj)) + "})"
    if isinstance(obj, tuple):
        return "(" + ", ".join(repr(v) for v in obj) + ("," if len(obj) == 1 else "") + ")"
    return repr(obj)


def text() -> str:
    """The source of ``adaptivebook/apps/answer_keys.py``."""
    body = _literal(keys())
    return ('"""Fingerprints of the answers of notebook 09 (teacher/answer_keys.py wrote them).\n\n'
            "Salted digests only: the cells within each numeric answer's tolerance, the values of\n"
            "each expression at fixed sample points, the digest of a True/False answer. The\n"
            "answers themselves are not in the package.\n"
            '"""\n\n# ruff: noqa: E501\nKEYS = ' + body + "\n")


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    new = text()
    if "--check" in argv:
        ok = TARGET.is_file() and TARGET.read_text() == new
        print(f"{TARGET} is {'up to date' if ok else 'STALE: run teacher/answer_keys.py'}")
        return 0 if ok else 1
    TARGET.write_text(new)
    print(f"wrote {TARGET} ({len(new)} characters)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
