"""The Lyapunov identity derived on docs/theory.md, checked symbolically.

The Theory page states that, with the virtual controls (u4.1), the update law
(adaptive4.1), (adaptive4.2) and psi as in (psi) *with Gamma*, the derivative
of (V1) along the closed loop is exactly

    V' = - sum_{i<n} (k_i + zeta_i - lambda) s_i^2 - (kappa - lambda) s_n^2
         + sum_i mu s_i w_i^T Delta_theta + mu s_n psi - kappa Delta_b rho_hat s_n^2

(before the Young bounds (39), (40) turn it into (dV4.2)), and the same with
(b N(xi) + 1) xi' - kappa s_n^2 ... for Theorem 2 and (V2). This test builds
the design from scratch in sympy (independently of the library), with a
generic symmetric
Gamma and regressors whose first row is non-zero, and checks the identity
exactly (rational arithmetic) at random points, and that the printed (psi)
without Gamma breaks it. zeta_i and kappa are arbitrary non-trivial
polynomials: the identity must hold for any smooth choice.

The same machinery checks errata 7 and 8 of ERRATA.md (dynamics-si (35),
37 (37), 38 (38) hold only as corrected). The last part checks the equation
map docs/equations.md: complete, its counts stated where they are quoted, its
library names real, its printed numbers recomputed from the LaTeX source when
that is available, and every page writing "label (number)" consistently.
"""

from __future__ import annotations

import importlib
import os
import re
from pathlib import Path

import pytest

sp = pytest.importorskip("sympy")


def _setup(n, q, phis):
    xs = sp.symbols(f"x1:{n + 1}", real=True)
    th = sp.Matrix(sp.symbols(f"th1:{q + 1}", real=True))  # theta_hat
    ell = sp.Matrix(sp.symbols(f"l1:{q + 1}", real=True))  # ell_theta
    dlt = sp.Matrix(sp.symbols(f"d1:{q + 1}", real=True))  # Delta_theta(t)
    mu, lam = sp.symbols("mu lam", positive=True)
    ks = sp.symbols(f"k1:{n + 1}", positive=True)
    G = sp.zeros(q, q)
    for i in range(q):
        for j in range(i, q):
            G[i, j] = G[j, i] = sp.Symbol(f"G{i}{j}", real=True)
    phi = [sp.Matrix(p(*xs)) for p in phis]
    return xs, th, ell, dlt, mu, lam, ks, G, phi


def _grad(f, th):
    return sp.Matrix([[sp.diff(f, t) for t in th]])  # 1 x q


def _design(n, q, phis, with_gamma_in_psi=True):
    xs, th, ell, dlt, mu, lam, ks, G, phi = _setup(n, q, phis)
    z, alpha, w, tau, zeta = [], [], [], [], []
    for i in range(n):  # 0-based step i is the paper's step i + 1
        a_prev = alpha[i - 1] if i > 0 else sp.S(0)
        z.append(xs[i] - a_prev)
        w.append(phi[i] - sum((sp.diff(a_prev, xs[j]) * phi[j] for j in range(i)),
                              sp.zeros(q, 1)))
        tau.append((tau[i - 1] if i > 0 else sp.zeros(q, 1)) + mu * w[i] * mu * z[i])
        if i == n - 1:
            break
        # any smooth function of (x_1..x_i, theta_hat, mu) will do
        zeta.append(1 + (i + 2) * xs[i] ** 2 * th[0] + xs[0] * mu / 3 + th[-1] ** 2)
        a = (-(ks[i] + zeta[i]) * z[i] - (z[i - 1] if i > 0 else 0) - (w[i].T * th)[0]
             + (_grad(a_prev, th) * G * tau[i])[0]
             + sum((_grad(alpha[J - 1], th) * G * w[i])[0] * mu * mu * z[J] for J in range(1, i))
             + sum(sp.diff(a_prev, xs[j]) * xs[j + 1] for j in range(i))
             + sp.diff(a_prev, mu) * lam * mu)
        alpha.append(a)
    N = n - 1
    a_prev = alpha[N - 1]
    gam = G if with_gamma_in_psi else sp.eye(q)
    psi = (z[N - 1] + (w[N].T * th)[0]
           - sum(sp.diff(a_prev, xs[j]) * xs[j + 1] for j in range(N))
           - (_grad(a_prev, th) * gam * tau[N])[0]
           - sp.diff(a_prev, mu) * lam * mu
           - sum((_grad(alpha[J - 1], th) * G * w[N])[0] * mu * mu * z[J] for J in range(1, N)))
    kappa = 2 + xs[-1] ** 2 * th[0] + xs[0] * xs[-1] * mu + th[-1] / 5
    return dict(xs=xs, th=th, ell=ell, dlt=dlt, mu=mu, lam=lam, ks=ks, G=G, phi=phi,
                z=z, w=w, tau=tau, zeta=zeta, psi=psi, kappa=kappa)


def _Vdot(d, theorem):
    """V' along the closed loop, and the right-hand side claimed on the Theory page."""
    xs, th, ell, dlt, mu, lam, G, phi = (d[k] for k in
                                         ("xs", "th", "ell", "dlt", "mu", "lam", "G", "phi"))
    n, N = len(xs), len(xs) - 1
    z, kappa = d["z"], d["kappa"]
    theta = ell + dlt
    lb, Db, gr, sg = sp.symbols("l_b Delta_b gamma_rho sg", real=True)
    rho, xi = sp.symbols("rho_hat xi", real=True)
    Nf = sp.Symbol("N_xi", real=True)  # the value N(xi); it is never differentiated
    s = [mu * zi for zi in z]
    if theorem == 1:
        ubar = -kappa * z[N]
        u = rho * ubar
        rho_dot = -gr * sg * mu * s[N] * ubar  # (adaptive4.2), sg = sgn(ell_b)
        xi_dot = sp.S(0)
    else:
        ubar = kappa * z[N]  # (u5.1)
        u = Nf * ubar
        rho_dot = sp.S(0)
        xi_dot = mu * s[N] * ubar
    xdot = [(phi[i].T * theta)[0] + (xs[i + 1] if i < N else (lb + Db) * u) for i in range(n)]
    thdot = G * d["tau"][N]  # (adaptive4.1)

    def D(f):
        return (sum(sp.diff(f, xs[i]) * xdot[i] for i in range(n))
                + sum(sp.diff(f, th[j]) * thdot[j] for j in range(len(th)))
                + sp.diff(f, mu) * lam * mu + sp.diff(f, rho) * rho_dot + sp.diff(f, xi) * xi_dot)

    tt = ell - th  # theta tilde
    Vdot = sum(si * D(si) for si in s) - (tt.T * d["tau"][N])[0]  # Gamma^-1 Gamma tau = tau
    if theorem == 1:  # |ell_b| = sg * ell_b
        Vdot += -(sg * lb) / gr * (1 / lb - rho) * rho_dot
    zeta = d["zeta"]
    claim = (-sum((d["ks"][i] + zeta[i] - lam) * s[i] ** 2 for i in range(N))
             - (kappa - lam) * s[N] ** 2
             + sum(mu * s[i] * (d["w"][i].T * dlt)[0] for i in range(n))
             + mu * s[N] * d["psi"])
    if theorem == 1:
        claim += -kappa * Db * rho * s[N] ** 2
    else:
        claim += ((lb + Db) * Nf + 1) * xi_dot
    return Vdot - claim, sg


def _values_at_random_points(expr, sg, count=3, seed=1):
    """Exact values of ``expr`` at random rational points (sgn(ell_b) = +-1)."""
    import random

    rng = random.Random(seed)
    free = sorted(expr.free_symbols - {sg}, key=str)
    out = []
    for k in range(count):
        point = {v: sp.Rational(rng.randint(-40, 40), rng.randint(1, 9)) for v in free}
        for v in free:  # positive symbols (mu, lam, k_i, gamma_rho) get positive values
            if v.is_positive:
                point[v] = abs(point[v]) + sp.Rational(1, 7)
        point[sg] = 1 if k % 2 == 0 else -1
        out.append(sp.nsimplify(expr.xreplace(point)))
    return out


CASES = {
    # n = 2 with phi_1 != 0, so d alpha_1 / d theta_hat != 0 and the erratum matters.
    "n2": (2, 2, [lambda x1, x2: [x1, x1**2], lambda x1, x2: [x1 * x2, x2]]),
    # n = 3 exercises the double sums of (u4.1) and (psi).
    "n3": (3, 1, [lambda x1, x2, x3: [x1], lambda x1, x2, x3: [x2],
                  lambda x1, x2, x3: [x1 * x3]]),
}


@pytest.mark.parametrize("theorem", [1, 2])
@pytest.mark.parametrize("case", sorted(CASES))
def test_lyapunov_identity_of_the_theory_page(case, theorem):
    n, q, phis = CASES[case]
    diff, sg = _Vdot(_design(n, q, phis), theorem)
    values = _values_at_random_points(diff, sg)
    assert values == [0, 0, 0], f"V' differs from the Theory page's expression: {values}"


def test_printed_psi_without_gamma_breaks_the_identity():
    n, q, phis = CASES["n2"]
    diff, sg = _Vdot(_design(n, q, phis, with_gamma_in_psi=False), 1)
    assert all(v != 0 for v in _values_at_random_points(diff, sg))


# ------------------------------------------------------------------ errata 7 and 8
def _closed_loop_theorem1(n, q, phis):
    """Design, closed-loop vector field and helpers for Theorem 1 (as in _Vdot)."""
    d = _design(n, q, phis)
    xs, th, ell, dlt, mu, lam, G, phi = (d[k] for k in
                                         ("xs", "th", "ell", "dlt", "mu", "lam", "G", "phi"))
    N = n - 1
    lb, Db, gr, sg = sp.symbols("l_b Delta_b gamma_rho sg", real=True)
    rho = sp.Symbol("rho_hat", real=True)
    s = [mu * zi for zi in d["z"]]
    ubar = -d["kappa"] * d["z"][N]
    rho_dot = -gr * sg * mu * s[N] * ubar
    xdot = [(phi[i].T * (ell + dlt))[0] + (xs[i + 1] if i < N else (lb + Db) * rho * ubar)
            for i in range(n)]
    thdot = G * d["tau"][N]

    def D(f):
        return (sum(sp.diff(f, xs[i]) * xdot[i] for i in range(n))
                + sum(sp.diff(f, th[j]) * thdot[j] for j in range(q))
                + sp.diff(f, mu) * lam * mu + sp.diff(f, rho) * rho_dot)

    alpha = [xs[i + 1] - d["z"][i + 1] for i in range(N)]
    return d, dict(N=N, lb=lb, Db=Db, gr=gr, sg=sg, rho=rho, s=s, ubar=ubar, rho_dot=rho_dot,
                   thdot=thdot, D=D, alpha=alpha)


def _grad_th(f, th):
    return sp.Matrix([[sp.diff(f, t) for t in th]])


def _eqs_37_38(case):
    """V' of (V1) minus 37 (37) and 38 (38), printed and corrected (errata 8)."""
    n, q, phis = CASES[case]
    d, c = _closed_loop_theorem1(n, q, phis)
    xs, th, ell, dlt, mu, lam, ks, G = (d[k] for k in
                                        ("xs", "th", "ell", "dlt", "mu", "lam", "ks", "G"))
    N, s, alpha, D, sg = c["N"], c["s"], c["alpha"], c["D"], c["sg"]
    w, tau, zeta, kappa = d["w"], d["tau"], d["zeta"], d["kappa"]
    lb, gr, rho, rho_dot, Db, thdot = (c[k] for k in ("lb", "gr", "rho", "rho_dot", "Db", "thdot"))
    tt = ell - th
    Vdot = (sum(si * D(si) for si in s) - (tt.T * tau[N])[0]
            - (sg * lb) / gr * (1 / lb - rho) * rho_dot)
    # zeta_i is arbitrary here, so k_i + zeta_i - lam stands for the printed damping weight
    weights = -sum((ks[i] + zeta[i] - lam) * s[i] ** 2 for i in range(N))
    drift = sum(sp.diff(alpha[N - 1], xs[j]) * xs[j + 1] for j in range(N))
    gtn = mu * s[N] * (_grad_th(alpha[N - 1], th) * G * tau[N])[0]

    def dsum(i):  # the double sum of step i (0-based), from alpha_i of (u4.1)
        return sum(mu * s[i] * (_grad_th(alpha[J - 1], th) * G * w[i])[0] * mu * s[J]
                   for J in range(1, i))

    common37 = (weights + s[N - 1] * s[N] + sum(mu * s[i] * (w[i].T * dlt)[0] for i in range(n))
                - mu * s[N] * sp.diff(alpha[N - 1], mu) * lam * mu
                - (sg * lb) / gr * (1 / lb - rho) * (gr * sg * mu * s[N] * c["ubar"] + rho_dot)
                # (ell - th)^T Gamma^-1 (Gamma sum_i mu s_i w_i - theta_hat'),
                # with theta_hat' = Gamma tau_n
                + (tt.T * (sum((mu * s[i] * w[i] for i in range(n)), sp.zeros(q, 1)) - tau[N]))[0]
                - (kappa - lam) * s[N] ** 2 - kappa * Db * rho * s[N] ** 2
                + mu * s[N] * (w[N].T * th)[0] - mu * s[N] * drift
                + sum(mu * s[i] * (_grad_th(alpha[i - 1], th) * (G * tau[i] - thdot))[0]
                      for i in range(1, n)))
    printed37 = common37 + gtn + sum(dsum(i) for i in range(2, n))
    fixed37 = common37 - gtn + sum(dsum(i) for i in range(2, N))
    common38 = (weights + sum(mu * s[i] * (w[i].T * dlt)[0] for i in range(n))
                - kappa * s[N] ** 2 + lam * s[N] ** 2 - kappa * Db * rho * s[N] ** 2)
    bracket = (d["z"][N - 1] + (w[N].T * th)[0] - drift
               + (_grad_th(alpha[N - 1], th) * G * tau[N])[0]
               - sum((_grad_th(alpha[J - 1], th) * G * w[N])[0] * mu * s[J] for J in range(1, N)))
    printed38 = common38 + mu * s[N] * bracket
    fixed38 = common38 + mu * s[N] * d["psi"]
    return {k: _values_at_random_points(Vdot - e, sg, count=2) for k, e in
            (("printed37", printed37), ("fixed37", fixed37),
             ("printed38", printed38), ("fixed38", fixed38))}


@pytest.mark.parametrize("case", sorted(CASES))
def test_erratum8_37_and_38_hold_only_as_corrected(case):
    v = _eqs_37_38(case)
    assert v["fixed37"] == [0, 0] and v["fixed38"] == [0, 0], v
    assert all(x != 0 for x in v["printed37"] + v["printed38"]), v


def test_erratum7_the_last_line_of_dynamics_si_needs_mu():
    n, q, phis = CASES["n3"]
    d, c = _closed_loop_theorem1(n, q, phis)
    xs, th, ell, dlt, mu, lam = (d[k] for k in ("xs", "th", "ell", "dlt", "mu", "lam"))
    N, s, a, D = c["N"], c["s"], c["alpha"][c["N"] - 1], c["D"]
    w, kappa = d["w"], d["kappa"]
    lb, Db, rho, ubar = c["lb"], c["Db"], c["rho"], c["ubar"]
    common = (-kappa * s[N] + lam * s[N] - kappa * Db * rho * s[N] - mu * lb * (1 / lb - rho) * ubar
              + mu * (w[N].T * th)[0] + mu * (w[N].T * (ell - th))[0] + mu * (w[N].T * dlt)[0]
              - mu * sum(sp.diff(a, xs[j]) * xs[j + 1] for j in range(N))
              - mu * (_grad_th(a, th) * c["thdot"])[0])
    none = sp.Symbol("unused")
    printed = _values_at_random_points(D(s[N]) - (common - sp.diff(a, mu) * lam * mu), none, 1)
    fixed = _values_at_random_points(D(s[N]) - (common - mu * sp.diff(a, mu) * lam * mu), none, 1)
    assert fixed == [0] and printed != [0], (fixed, printed)


# ------------------------------------------------------------------ the equation map
ROOT = Path(__file__).resolve().parents[1]
MAP = ROOT / "docs" / "equations.md"
ROW = re.compile(r'^\| <span id="eq-(\w+)"></span>(?:\((\d+)\)|—) \| (?:`([^`]+)`|—) \|'
                 r" (.*?) \| (.*?) \| (.*?) \| (.*?) \|$", re.MULTILINE)


def _rows():
    rows = ROW.findall(MAP.read_text(encoding="utf-8"))
    assert rows, "no rows found in docs/equations.md"
    return rows


def _label_numbers():
    return {label: int(num) for _, num, label, *_ in _rows() if label and num}


def test_equation_map_is_complete_and_its_counts_are_stated():
    rows = _rows()
    numbers = [int(num) for _, num, *_ in rows if num]
    assert numbers == list(range(1, 56)), "every printed number (1)-(55) once, in order"
    assert [r[0] for r in rows if not r[1]] == ["leq"]
    assert all(r[0] == r[1] for r in rows if r[1]), "anchor eq-N must be on row (N)"
    status = [r[6] for r in rows]
    errata = sum(st.startswith("✗") for st in status)
    notes = sum(st.startswith("✓") and "note" in st for st in status)
    holds = sum(st == "✓ holds" for st in status)
    assert errata + notes + holds == len(rows), "every row has a status"
    counts = (len(rows), errata, notes, holds)
    text = MAP.read_text(encoding="utf-8")
    m = re.search(r"\*\*(\d+) equations audited; (\d+) need an erratum; (\d+) more hold but "
                  r"carry a\s+notational slip; (\d+) hold as printed\.\*\*", text)
    assert m and tuple(map(int, m.groups())) == counts, (m and m.groups(), counts)
    table = dict(re.findall(r"^\| ([a-z][^|]*?) \| (\d+) \|$", text, re.MULTILINE))
    assert (int(table["audited (numbered (1)–(55) and `leq`)"]), int(table["need an erratum"]),
            int(table["hold, with a notational note"]), int(table["hold as printed"])) == counts
    errata_md = (ROOT / "ERRATA.md").read_text(encoding="utf-8")
    m = re.search(r"(\d+) equations of Sections II–IV audited.*?(\d+) of the \1 need an "
                  r"erratum.*?(\d+) more carry a notational slip.*?(\d+) hold as printed",
                  errata_md, re.DOTALL)
    assert m and (int(m.group(1)), int(m.group(2)), int(m.group(3)), int(m.group(4))) == counts


def test_equation_map_names_functions_that_exist():
    pytest.importorskip("adaptivebook")
    names = set(re.findall(r"`(adaptivebook\.[\w.]+):(\w+)`", MAP.read_text(encoding="utf-8")))
    assert len(names) > 10
    for module, func in sorted(names):
        assert hasattr(importlib.import_module(module), func), f"{module}:{func} does not exist"


def _paper_source():
    for candidate in (os.environ.get("ADAPTIVEBOOK_PAPER"),
                      ROOT.parent / "shared" / "paper" / "paper.tex"):
        if candidate and Path(candidate).is_file():
            return Path(candidate).read_text(encoding="utf-8")
    pytest.skip("the paper's LaTeX source is not available (set ADAPTIVEBOOK_PAPER)")


def test_printed_numbers_recomputed_from_the_latex_source():
    """IEEE journal style: numbered displays counted in order, starred ones skipped."""
    src = _paper_source()
    body = src[src.index(r"\begin{document}"):]
    env = re.compile(r"\\begin\{(equation\*?|align\*?|gather\*?|eqnarray\*?|multline\*?)\}"
                     r"(.*?)\\end\{\1\}", re.DOTALL)
    count, from_tex = 0, {}
    for m in env.finditer(body):
        numbered = not m.group(1).endswith("*") and not re.search(r"\\no(number|tag)", m.group(2))
        count += numbered
        for label in re.findall(r"\\label\{([^}]*)\}", m.group(2)):
            if numbered:
                from_tex[label] = count
    in_map = _label_numbers()
    section4_end = body.index(r"\section{Simulations}")
    wanted = {k: v for k, v in from_tex.items()
              if body.index("\\label{" + k + "}") < section4_end and k != "sec:introduction"}
    assert in_map == wanted


def _referenced(text):
    """(label, number) pairs written as 'label (N)' for the map's labels, and link targets."""
    pairs = []
    for label in _label_numbers():
        pat = r"(?<![\w.\-])" + re.escape(label) + r" \((\d+)\)"
        pairs += [(label, int(n)) for n in re.findall(pat, text)]
    links = [(label, int(n), int(t)) for label, n, t in
             re.findall(r"\[\$?([^\]$]*?)\$? \((\d+)\)\]\([./]*equations\.md#eq-(\d+)\)", text)]
    return pairs, links


@pytest.mark.parametrize("page", ["docs/theory.md", "docs/errata.md", "docs/start.md",
                                  "docs/howto/index.md", "docs/howto/lyapunov.md",
                                  "docs/howto/params.md", "ERRATA.md"])
def test_label_and_number_used_together_and_consistently(page):
    text = (ROOT / page).read_text(encoding="utf-8")
    numbers = _label_numbers()
    pairs, links = _referenced(text)
    assert pairs or links, f"{page}: no equation references found"
    for label, n in pairs:
        assert numbers[label] == n, f"{page}: {label} is printed as ({numbers[label]}), not ({n})"
    for label, n, target in links:
        assert n == target, f"{page}: the link for ({n}) points to eq-{target}"
        if label in numbers:
            assert numbers[label] == n, f"{page}: link {label} ({n}), printed ({numbers[label]})"
    assert not re.search(r"\\tag\{", text), f"{page}: \\tag{{label}} without its number"
    assert not re.search(r"\(\\text\{", text), f"{page}: (\\text{{label}}) without its number"
    assert "paper.tex" not in text, f"{page}: paper.tex is not in the repository"


def test_section5_radius_is_the_same_figure_everywhere():
    """The Euclidean radius of theta(t) in Section V, quoted by Theory and ERRATA."""
    ab = pytest.importorskip("adaptivebook")
    quoted = f"{ab.paper.THETA.radius():.4f}"
    for page in ("docs/theory.md", "ERRATA.md"):
        text = (ROOT / page).read_text(encoding="utf-8")
        assert f"{quoted}<" in text or f"{quoted}\\le" in text, (page, quoted)


def test_wing_rock_constants_quoted_on_the_theory_page():
    """Section 7 of the Theory page: zeta_1 and c = k_1 + zeta_1 for lambda = 0.6 and 0."""
    ab = pytest.importorskip("adaptivebook")
    text = (ROOT / "docs" / "theory.md").read_text(encoding="utf-8")
    x1 = ab.wingrock_system().states[0]
    quoted = []
    for lam in (0.6, 0.0):
        d = ab.derive(ab.wingrock_system(), k=[1, 1], lam=lam, delta=0.6, eps_psi=1)
        c = -sp.nsimplify(d.alpha[0] / x1)  # alpha_1 = -c x1
        zeta1 = sp.nsimplify(d.zeta[0])
        quoted.append((f"{float(zeta1):.1f}", f"{float(c):.1f}"))
    assert f"$\\zeta_1={quoted[0][0]}$ and $c={quoted[0][1]}$" in text, quoted
    assert f"$\\zeta_1={quoted[1][0]}$, $c={quoted[1][1]}$" in text, quoted


# Pages whose prose may name equations (the API pages are ::: directives only).
_PROSE = sorted({p.relative_to(ROOT).as_posix() for p in (ROOT / "docs").rglob("*.md")
                 if "reference" not in p.relative_to(ROOT / "docs").parts[:1]
                 and "_hooks" not in p.parts} | {"ERRATA.md", "README.md", "CHANGELOG.md"})
_NOT_PROSE = re.compile(r"```.*?```|`[^`\n]*`|\$\$.*?\$\$|\$[^$\n]+\$|\\\(.*?\\\)|\\\[.*?\\\]"
                        r"|\]\([^)\s]*\)|<[^>\n]+>", re.DOTALL)
# a number that names an equation: after a word that introduces one
_NUMERIC_REF = r"(?:\b(?:in|of|and|before|after|from|corrected|see|by|with|to)\s+)"


def bare_label_references(text: str, numbers: dict[str, int]) -> list[str]:
    """Equation labels named in prose without their printed number ("label (N)").

    Code, math, link targets and HTML tags are left out first. A label with a
    letter and a digit (``V1``, ``u4.1``, ``dV3.1.1``), or one of the word
    labels (``leq``, ``taui``, ``psi``, ``dynamics-si``, ...), must be
    followed by `` (N)`` (``leq``: `` (unnumbered)``); any label in
    parentheses, ``(u3.3)``, is a bare reference; a numeric label (``37``)
    after "in", "of", "and", ... must be followed by its number.

    >>> bare_label_references("as in u4.1 and in 37; V1 (36); (psi)",
    ...                       {"u4.1": 32, "37": 37, "V1": 36, "psi": 30})
    ['u4.1', '37', 'psi']
    >>> bare_label_references("u4.1 (32), 37 (37), leq (unnumbered), 38 %, $V1$", {"u4.1": 32,
    ...                       "37": 37, "V1": 36, "leq": 0, "38": 38})
    []
    """
    prose = _NOT_PROSE.sub(" ", text)
    found = []
    for label, n in numbers.items():
        number = r" \(unnumbered\)" if label == "leq" else rf" \({n}\)"
        word = r"(?<![\w.\-\\])" + re.escape(label) + r"(?![\w\-]|\.\w)"
        if label.isdigit():
            hits = re.findall(_NUMERIC_REF + re.escape(label) + r"(?![\w.,%]|\s*%|" + number
                              + ")", prose)
        elif (re.search(r"[A-Za-z]", label) and re.search(r"\d", label)) or label in (
                "leq", "taui", "psi", "dynamics-si", "initial-condition"):
            hits = re.findall(word + "(?!" + number + ")", prose)
        else:  # word labels that are also plain words ("u", "system", "error variables")
            hits = []
        if len(label) > 1 and not label.isdigit():  # "(37)" is a printed number
            hits += re.findall(r"\(" + re.escape(label) + r"\)", prose)
        found += [label] * bool(hits)
    return found


def test_no_bare_label_references():
    """Everywhere on the site an equation is named 'label (printed number)', not a bare label."""
    numbers = dict(_label_numbers(), leq=0)
    problems = {}
    for page in _PROSE:
        bad = bare_label_references((ROOT / page).read_text(encoding="utf-8"), numbers)
        if bad:
            problems[page] = bad
    assert not problems, "labels without their printed number: " + "; ".join(
        f"{page}: {', '.join(bad)}" for page, bad in problems.items())
