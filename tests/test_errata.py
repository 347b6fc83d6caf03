"""The errata of ERRATA.md, measured, and every number ERRATA.md quotes.

Erratum 1 (psi (30) lacks Gamma) is measured by ONE experiment, defined once:
the code block of docs/howto/lyapunov.md, section "What a violation looks
like". This module runs that block and checks the percentage that both
ERRATA.md and the how-to quote. Erratum 4 (sn4.1 (42)) and erratum 9 ((53))
are measured on runs as well.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

sp = pytest.importorskip("sympy")
ab = pytest.importorskip("adaptivebook")

ROOT = Path(__file__).resolve().parents[1]
ERRATA = ROOT / "ERRATA.md"
LYAPUNOV = ROOT / "docs" / "howto" / "lyapunov.md"
FENCE = re.compile(r"^```python\n(.*?)^```", re.DOTALL | re.MULTILINE)
QUOTE = re.compile(r"by about (\d+) % of\s+\$V\(0\)\$")


@pytest.fixture(scope="module")
def psi_experiment():
    """Namespace after the how-to's first two blocks (setup, then the experiment)."""
    blocks = FENCE.findall(LYAPUNOV.read_text(encoding="utf-8"))
    assert any("printed_psi=printed" in b for b in blocks), "the experiment block is gone"
    namespace: dict = {"__name__": "howto_lyapunov"}
    for code in blocks:
        exec(compile(code, str(LYAPUNOV), "exec"), namespace)
        if "printed_psi=printed" in code:
            return namespace
    raise AssertionError("unreachable")


def test_corrected_psi_keeps_the_lyapunov_inequality(psi_experiment):
    assert psi_experiment["margins"]["corrected"] <= 1e-9


def test_printed_psi_breaks_it_when_gamma_is_not_identity(psi_experiment):
    assert psi_experiment["margins"]["printed"] > 1e-2


def test_errata_and_howto_quote_the_measured_percentage(psi_experiment):
    measured = round(100 * psi_experiment["margins"]["printed"])
    for page in (ERRATA, LYAPUNOV):
        quoted = QUOTE.findall(page.read_text(encoding="utf-8"))
        assert quoted, f"{page.name}: no 'by about NN % of $V(0)$'"
        assert {int(q) for q in quoted} == {measured}, (page.name, quoted, measured)


def test_both_agree_for_the_wing_rock():
    """phi_1 = 0 makes d alpha_1 / d theta_hat = 0: the erratum does not touch Section V."""
    a = ab.derive(ab.wingrock_system(), k=[1, 1], lam=0.6, delta=0.6, eps_psi=1)
    b = ab.derive(ab.wingrock_system(), k=[1, 1], lam=0.6, delta=0.6, eps_psi=1,
                  printed_psi=True)
    assert sp.simplify(a.kappa - b.kappa) == 0


# ---------------------------------------------------------------- erratum 4, sn4.1 (42)
def _s_norm(res, n):
    s = np.vstack([ab.analysis.signal(res, f"s{i + 1}") for i in range(n)])
    return np.sqrt(np.sum(s**2, axis=0))


def _printed_bound(s0, l_theta, theta_hat0, Gamma, l_b, gamma_rho, rho_hat0):
    """sn4.1 (42) as printed, for a scalar Gamma."""
    e = np.asarray(l_theta, float) - np.asarray(theta_hat0, float)
    rho_term = abs(l_b) / (2 * gamma_rho) * (1 / l_b - rho_hat0) ** 2
    return np.sqrt(s0**2 + e @ e / (2 * Gamma) + rho_term)


def test_s_stays_below_sqrt_2V0_and_the_printed_bound_is_smaller(psi_experiment):
    """On the how-to's system with Gamma = 10: |s| <= sqrt(2 V(0)), and (42) as printed is lower."""
    ns_ = psi_experiment
    c = ab.theorem1_controller(ns_["sys2"], lam=0.5, delta=0.43, k=[1, 1], Gamma=10.0,
                               rho_hat0=1.0)
    res = ab.simulate(ab.closed_loop(ns_["plant2"], c), tf=5.0, x0=[1.0, 1.0])
    ns = _s_norm(res, 2)
    V = ab.analysis.lyapunov(res)
    corrected = np.sqrt(2 * V[0])
    assert ns.max() <= corrected * (1 + 1e-9)
    # l_theta = [1, 1], theta_hat(0) = 0, Gamma = 10, b = 1, rho_hat(0) = 1
    printed = _printed_bound(ns[0], [1.0, 1.0], [0.0, 0.0], 10.0, 1.0, 1.0, 1.0)
    assert printed < corrected * (1 - 1e-3), "the printed (42) should be the smaller bound"


def test_section5_numbers_quoted_for_sn41():
    """ERRATA quotes sup|s|, the printed and the corrected bound for Section V, Theorem 1."""
    P = ab.paper
    res = ab.simulate(P.section5_loops(which=("Theorem1",))["Theorem1"], tf=P.TF, x0=P.X0)
    ns = _s_norm(res, 2)
    l_b = P.B.closest_to_zero(0.0, P.TF)
    printed = _printed_bound(ns[0], P.THETA_NOMINAL, [0.0, 0.0], P.GAMMA, l_b, P.GAMMA_RHO,
                             P.RHO_HAT0)
    corrected = np.sqrt(2 * ab.analysis.lyapunov(res)[0])
    m = re.search(r"\\sup\\\|\\underline s\\\|=([\d.]+)\$,\s+printed bound (\d+), corrected (\d+)",
                  ERRATA.read_text(encoding="utf-8"))
    assert m, "ERRATA.md no longer quotes the Section V numbers of erratum 4"
    assert f"{ns.max():.2f}" == m.group(1), (ns.max(), m.group(1))
    assert f"{printed:.0f}" == m.group(2), (printed, m.group(2))
    assert f"{corrected:.0f}" == m.group(3), (corrected, m.group(3))
    assert ns.max() <= corrected


# ---------------------------------------------------------------- erratum 9, (53)
def test_strong_form_of_dV51_holds_with_k_n_below_lambda():
    """With kappa carrying lambda, V' <= -sum k_i s_i^2 + (b N + 1) xi' holds even for
    k_n < lambda, where the printed (52)-(53) would not conclude (54)."""
    P = ab.paper
    wing = ab.wingrock_system()
    ctrl = ab.theorem2_controller(wing, lam=0.6, delta=P.DELTA, k=[1.0, 0.2], Gamma=P.GAMMA)
    plant = wing.plant(theta=P.THETA, b=P.B, name="plant")
    res = ab.simulate(ab.closed_loop(plant, ctrl), tf=5.0, x0=P.X0)
    d = ab.analysis.dissipation(res)
    assert d.relative_margin <= 1e-9, d.relative_margin
    assert d.xi_dot_min >= 0.0
