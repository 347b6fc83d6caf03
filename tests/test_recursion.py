"""One backstepping recursion for regulation and tracking: the numbers of the two old ones.

tests/data/recursion_graphs.json holds the values of the tracking laws' step and output
graphs and of the regulation design graph at fixed random points, recorded from the code
that still had two recursions (commit 5fede30, ``python tests/test_recursion.py --record``
run there). The one recursion of :mod:`adaptivebook.synthesis.design` must reproduce them
to round-off (1e-12 relative): every tracking kind, both signs of ``b``, two Nussbaum
functions, ``mu`` before and after its freezing time, ``n = 1..4``, ``q = 1, 2``.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
import sympy as sp

import adaptivebook as ab
from adaptivebook.laws import tracking as tr
from adaptivebook.model.nussbaum import SquareCos, sin_exp
from adaptivebook.synthesis.design import design_graph, recursion

DATA = Path(__file__).parent / "data" / "recursion_graphs.json"
RTOL = 1e-12

SYSTEMS = {
    "n1q1": (["x1"], [["x1**2"]]),
    "n2q2": (["x1", "x2"], [["0", "0"], ["x1", "x2"]]),
    "n3q1": (["x1", "x2", "x3"], [["x1**2"], ["sin(x1)*x2"], ["x1*x3"]]),
    "n3q2": (["x1", "x2", "x3"], [["x1", "x1**2"], ["x2", "x1*x2"], ["x3", "cos(x2)-1"]]),
    # n = 4: the first alpha_i with a mu term (d alpha_2/d mu lambda(t) mu in alpha_3)
    "n4q1": (["x1", "x2", "x3", "x4"], [["x1"], ["x1*x2"], ["0"], ["x4**2"]]),
}
NUSSBAUM = {"sin_exp": sin_exp, "square_cos": SquareCos()}
#: (kind, direction, Nussbaum function)
TRACKING = [("exact", 1, None), ("exact", -1, None), ("nussbaum", 0, "sin_exp"),
            ("nussbaum", 0, "square_cos"), ("practical", 1, None), ("practical", -1, None),
            ("practical_nussbaum", 0, "sin_exp")]
#: (factorization, quad_nodes, printed_psi)
REGULATION = [("structural", 8, False), ("hadamard", 8, False), ("structural", 8, True)]
POINTS = 4


def _system(name):
    states, rows = SYSTEMS[name]
    xs = sp.symbols(states)
    loc = {str(s): s for s in xs}
    return ab.StrictFeedback(list(xs), [[sp.sympify(e, locals=loc) for e in r] for r in rows])


def _controller(system, kind, direction, nussbaum):
    common = dict(lam=0.5, k=1.0, Gamma=0.1)
    if kind == "exact":
        return tr.exact_tracking_controller(system, rho_hat0=0.5 * direction, **common)
    if kind == "nussbaum":
        return tr.nussbaum_tracking_controller(system, nussbaum=NUSSBAUM[nussbaum], **common)
    if kind == "practical":
        return tr.practical_tracking_controller(system, delta=0.6, rho_hat0=0.5 * direction,
                                                mu_max=10.0, **common)
    return tr.practical_nussbaum_tracking_controller(system, delta=0.6, mu_max=10.0,
                                                     nussbaum=NUSSBAUM[nussbaum], **common)


def _freeze_slot(core):
    """Index of the freezing time ``T`` (the slot of ``mu_max``) in ``[t, x, y_r.., states, p]``."""
    names = [name for name, _ in core.pnames]
    before = sum(size for _, size in core.pnames[:names.index("mu_max")])
    return 1 + core.n + (core.n + 1) + core.nstates + before


def _tracking_points(core, rng):
    """Random ``[t, x, y_r.., states, p]``, ``t`` before ``T`` at even points, after at odd."""
    n, q = core.n, core.q
    pts = []
    for i in range(POINTS):
        x = rng.uniform(-1, 1, n)
        y = rng.uniform(-1, 1, n + 1)
        xc = np.concatenate([rng.uniform(-1, 1, q), rng.uniform(-1.5, 1.5, 1)])
        p = rng.uniform(0.2, 1.5, core.n_p)
        a = np.concatenate([[0.0], x, y, xc, p])
        T = a[_freeze_slot(core)]
        a[0] = rng.uniform(0, T) if i % 2 == 0 else rng.uniform(T, T + 2)
        pts.append(a)
    return pts


def _regulation_points(system, rng):
    n, q = system.n, system.q
    pts = []
    for _ in range(POINTS):
        A = rng.uniform(-1, 1, (q, q))
        G = A @ A.T + 0.2 * np.eye(q)
        pts.append(np.concatenate([rng.uniform(-1, 1, n), rng.uniform(-1, 1, q),
                                   [np.exp(rng.uniform(0, 2))], rng.uniform(0.5, 2, n),
                                   rng.uniform(0.2, 1, 3), G.ravel()]))
    return pts


def record(path=DATA):
    """Write the JSON from the code on ``PYTHONPATH`` (run on the old code only)."""
    rng = np.random.default_rng(20260325)
    data = {"tracking": [], "regulation": []}
    for sname in SYSTEMS:
        for kind, direction, nuss in TRACKING:
            system = _system(sname)
            core = tr._core(_controller(system, kind, direction, nuss))
            step, out = core.graphs
            pts = _tracking_points(core, rng)
            data["tracking"].append(dict(
                system=sname, kind=kind, direction=direction, nussbaum=nuss,
                points=[dict(arg=a.tolist(), step=step(a).tolist(), out=out(a).tolist())
                        for a in pts]))
        for fact, nodes, printed in REGULATION:
            g = design_graph(_system(sname), fact, nodes, printed)
            pts = _regulation_points(g, rng)
            data["regulation"].append(dict(
                system=sname, factorization=fact, quad_nodes=nodes, printed_psi=printed,
                points=[dict(arg=a.tolist(), value=g.function(a).tolist()) for a in pts]))
    Path(path).write_text(json.dumps(data, indent=0))


def _recorded(section):
    if not DATA.exists():  # pragma: no cover
        return []
    return json.loads(DATA.read_text())[section]


def _close(got, ref):
    got, ref = np.asarray(got), np.asarray(ref)
    np.testing.assert_allclose(got, ref, rtol=RTOL, atol=RTOL * max(1.0, np.abs(ref).max()))


@pytest.mark.parametrize("case", _recorded("tracking"),
                         ids=lambda c: f"{c['system']}-{c['kind']}{c['direction']:+d}"
                                       f"-{c['nussbaum']}")
def test_tracking_graphs_equal_the_recorded_ones(case):
    system = _system(case["system"])
    core = tr._core(_controller(system, case["kind"], case["direction"], case["nussbaum"]))
    step, out = core.graphs
    for p in case["points"]:
        _close(step(p["arg"]), p["step"])
        _close(out(p["arg"]), p["out"])


@pytest.mark.parametrize("case", _recorded("regulation"),
                         ids=lambda c: f"{c['system']}-{c['factorization']}"
                                       f"{'-printed' if c['printed_psi'] else ''}")
def test_regulation_graph_equals_the_recorded_one(case):
    g = design_graph(_system(case["system"]), case["factorization"], case["quad_nodes"],
                     case["printed_psi"])
    for p in case["points"]:
        _close(g.function(p["arg"]), p["value"])


def test_the_record_covers_both_sides_of_the_freezing_time():
    """Every case has points with ``t < T`` and ``t > T`` (``lambda(t)`` = lambda, then 0)."""
    cases = _recorded("tracking")
    assert len(cases) == len(SYSTEMS) * len(TRACKING)
    for case in cases:
        core = tr._core(_controller(_system(case["system"]), case["kind"], case["direction"],
                                    case["nussbaum"]))
        j = _freeze_slot(core)
        assert {p["arg"][0] < p["arg"][j] for p in case["points"]} == {True, False}


def _args(n=2, q=1):
    x = [ca.SX.sym(f"x{i}") for i in range(n)]
    th = [ca.SX.sym(f"th{c}") for c in range(q)]
    G = [[ca.SX(1.0 if r == c else 0.0) for c in range(q)] for r in range(q)]
    phi = [[x[0] * x[i]] * q for i in range(n)]
    return x, th, ca.SX.sym("mu"), [ca.SX(1.0)] * n, ca.SX(0.5), G, phi


@pytest.mark.parametrize("kw,match", [
    (dict(reference=[ca.SX.sym("y")]), "reference has 1 entries"),
    (dict(reference=[ca.SX.sym(f"y{k}") for k in range(3)], factorization="hadamard"),
     "Remark 4"),
    (dict(leak=[ca.SX(0.1)], factorization="hadamard"), "leak"),
    (dict(delta=ca.SX(0.5)), "both delta and eps_psi"),
    (dict(delta=ca.SX(0.5), eps_psi=ca.SX(1), damp_w=ca.SX(1), factorization="hadamard"),
     "damp_w"),
    (dict(delta=ca.SX(0.5), eps_psi=ca.SX(1)), "need"),
    (dict(factorization="structural"), "Phi"),
    (dict(factorization="exact"), "factorization='exact'"),
])
def test_recursion_refuses_options_that_do_not_fit(kw, match):
    with pytest.raises(ValueError, match=match):
        recursion(*_args(), **kw)


def test_tracking_recursion_without_reference_motion_is_the_regulation_one():
    """Along ``y_r = 0`` (all derivatives 0), with ``lambda(t) = lambda`` and no leakage, the
    tracking recursion is the regulation recursion with the same damping."""
    x, th, mu, k, lam, G, phi = _args(3, 2)
    y = [ca.SX.sym(f"y{j}") for j in range(4)]
    damp = ca.SX(0.3)
    trk = recursion(x, th, mu, k, lam, G, phi, reference=y, mu_rate=lam, damp_w=damp)
    reg = recursion(x, th, mu, k, lam, G, phi, damp_w=damp)
    rate = ca.SX.sym("rate")
    moving = recursion(x, th, mu, k, lam, G, phi, reference=y, mu_rate=rate, damp_w=damp)
    args = [*x, *th, mu, *y, rate]
    pick = lambda d: ca.vertcat(*d["z"], d["psi"], *d["tau"][-1], *d["alpha"])  # noqa: E731
    f = ca.Function("f", [ca.vertcat(*args)], [pick(trk), pick(reg), pick(moving)])
    rng = np.random.default_rng(5)
    for _ in range(5):
        v = rng.uniform(-1, 1, len(args))
        v[5] = np.exp(v[5])  # mu > 0
        v[6:10] = 0.0  # y_r = y_r' = ... = 0
        v[10] = 0.5  # lambda(t) = lambda
        a, b, c = (np.asarray(o).ravel() for o in f(v))
        np.testing.assert_allclose(a, b, rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(c, b, rtol=1e-13, atol=1e-13)
        v[7] = 0.2  # a moving reference changes the numbers
        assert not np.allclose(np.asarray(f(v)[0]).ravel(), b)


if __name__ == "__main__":
    if sys.argv[1:] == ["--record"]:
        record()
    else:
        sys.exit("usage: python tests/test_recursion.py --record  (on the old code only)")
