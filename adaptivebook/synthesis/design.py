r"""The recursive backstepping design of Section IV, written once.

For a :class:`~adaptivebook.model.systems.StrictFeedback` system the recursion of
Section IV gives, step by step,

=================  ===========================================================
symbol             meaning (label in the paper's source)
=================  ===========================================================
``z_i``            error coordinates :math:`z_i=x_i-\alpha_{i-1}`
``mu``             :math:`\mu=e^{\lambda t}`; :math:`s_i=\mu z_i` (exponential scaling)
``w_i``            :math:`\phi_i-\sum_j\partial_{x_j}\alpha_{i-1}\,\phi_j` (new regressors)
``W_i``            :math:`w_i=W_i^\top\underline z_i` (Remark 4; label 23, printed (26))
``tau_i``          tuning functions :math:`\tau_i=\tau_{i-1}+\mu w_is_i` (taui)
``zeta_i``         damping gains (zeta)
``alpha_i``        virtual controls (u4.1)
``psi, psibar``    the uncancelled last-step term (psi) and :math:`\psi=\bar\psi^\top\underline z_n`
``kappa``          final gain (u4.2): :math:`\bar u=\mp\kappa z_n` (Theorem 1: -, 2: +)
=================  ===========================================================

:func:`recursion` is that recursion, on any algebra with ``+``, ``*`` and a
derivative, and the only one of the package: its parameters also give the tracking laws'
recursion (:mod:`adaptivebook.laws.tracking`: :math:`\alpha_0 = y_r` and the reference
terms, the rate :math:`\lambda(t)` of a frozen :math:`\mu`, leakage, the damping
:math:`\lambda + d |w_i|^2` instead of :math:`\zeta_i`). It runs on CasADi expression
graphs for the numbers (derivatives by automatic differentiation, every design constant
an input, so that changing ``k_i``, ``lambda``, ``delta``, ``epsilon_psi`` or ``Gamma``
never re-derives), and on sympy for display (:func:`derive`, small ``n`` only).

Factorizations. ``W_i`` and ``psibar`` are not unique for :math:`n \ge 2`; every
valid choice keeps the proof, but ``kappa`` and the trajectories depend on it.

* ``"structural"`` (the default): each regressor row is factored once,
  :math:`\phi_i = \Phi_i^\top x`, by Hadamard's lemma
  :math:`\Phi_{ij} = \int_0^1 \partial\phi_i/\partial x_j(s x)\, ds` (exact, monomial by monomial,
  for polynomials; Gauss-Legendre
  quadrature with ``quad_nodes`` nodes otherwise); then every quantity that
  vanishes at :math:`x = 0` carries its factor through the recursion by the rules
  :math:`(f + g) \to F + G` and :math:`(c f) \to c F`. Exact for any ``n`` whenever the
  rows' factors are, and the graph stays small.
* ``"hadamard"``: Hadamard's integral of every ``alpha_i``, ``w_i`` and ``psi``
  by Gauss-Legendre quadrature with ``quad_nodes`` nodes (exact for
  polynomial integrands of degree up to ``2 quad_nodes - 1``). It is the choice
  of adaptivebook 0.1 (which expanded polynomials); each node copies the
  graph, so it is meant for :math:`n \le 3`.

Then :math:`x = M z` with ``M`` unit lower triangular (:math:`x_i = z_i + \alpha_{i-1}`), so a
factor ``F`` in ``x`` is :math:`M^\top F` in ``z``.

Erratum (see ERRATA.md): the printed (psi) has
:math:`\partial\alpha_{n-1}/\partial\hat\theta\, \tau_n`; the Lyapunov argument needs
:math:`\partial\alpha_{n-1}/\partial\hat\theta\, \Gamma \tau_n` because
:math:`\dot{\hat\theta} = \Gamma \tau_n`. This module uses the latter
(``printed_psi=True`` builds the printed one, for comparison).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import casadi as ca
import numpy as np
import sympy as sp

from ..core import engine
from ..core.validation import format_duration
from ..model.systems import StrictFeedback

__all__ = ["BacksteppingDesign", "derive", "hadamard", "design_graph", "DesignGraph",
           "recursion", "sx_recursion", "FACTORIZATIONS", "factorization_error",
           "check_quad_nodes"]

FACTORIZATIONS = ("structural", "hadamard")
"""The ways of choosing ``W_i``, ``M`` and ``psibar`` (the module docstring)."""


def _gauss_legendre_01(m: int):
    nodes, weights = np.polynomial.legendre.leggauss(m)
    return (nodes + 1) / 2, weights / 2


#: the most Gauss-Legendre nodes accepted (each node copies the regressor in the graph)
MAX_QUAD_NODES = 64


def check_quad_nodes(quad_nodes, name: str = "quad_nodes") -> int:
    """``quad_nodes``: a whole number in ``1..MAX_QUAD_NODES`` (a clear error otherwise).

    Examples
    --------
    >>> from adaptivebook.synthesis.design import check_quad_nodes
    >>> check_quad_nodes(16), check_quad_nodes(32.0)
    (16, 32)
    """
    from ..core.validation import InputError

    if isinstance(quad_nodes, bool) or not isinstance(quad_nodes, (int, np.integer)) and not (
            isinstance(quad_nodes, float) and quad_nodes.is_integer()):
        raise InputError(f"{name}={quad_nodes!r} must be a whole number of Gauss-Legendre "
                         f"nodes, 1..{MAX_QUAD_NODES}")
    m = int(quad_nodes)
    if not 1 <= m <= MAX_QUAD_NODES:
        raise InputError(f"{name}={quad_nodes} must be in 1..{MAX_QUAD_NODES}: the nodes of "
                         "the quadrature that factors a non-polynomial regressor (each node "
                         "copies it in the graph)")
    return m


def _smooth_quotient(d: sp.Expr, xj, xs):
    """``d / xj`` when sympy writes it without dividing by something that vanishes at 0."""
    try:
        g = sp.cancel(sp.together(d / xj))
    except (sp.PolynomialError, TypeError, ValueError):  # pragma: no cover - sympy's limits
        return None
    den = sp.sympify(sp.denom(g))
    at0 = den.xreplace({x: sp.Integer(0) for x in xs})
    if at0.is_number and at0 != 0 and not at0.has(sp.nan, sp.zoo, sp.oo, -sp.oo):
        num = sp.sympify(sp.numer(g)).xreplace({x: sp.Integer(0) for x in xs})
        if num.is_number and num.is_finite:
            return g
    return None


def hadamard(f: sp.Expr, xs, quad_nodes: int = 8) -> list[sp.Expr]:
    r"""``g`` with :math:`f = \sum_j g_j x_j` for ``f`` vanishing at :math:`x = 0`.

    :math:`g_j = \int_0^1 \partial f/\partial x_j(s x)\, ds` (Hadamard): exact, monomial by
    monomial, for polynomials in ``xs`` (coefficients may hold any other symbols); exact
    for a function of one state :math:`x_j` whenever sympy writes :math:`f/x_j` without
    dividing by something that vanishes at 0 (the integral is then :math:`f/x_j`:
    ``x1*cos(x1)`` gives ``cos(x1)``); otherwise Gauss-Legendre quadrature of the integral
    with :math:`m` = ``quad_nodes`` nodes (``tanh(x3)``, ``x2**3/(1 + x1**2)``). The
    quadrature's error in ``f`` is, with :math:`h_j(s) = \partial_j f(s x)`,

    .. math::

        |f - \textstyle\sum_j g_j x_j| \le \sum_j |x_j|
        \frac{(m!)^4}{(2m+1)\,((2m)!)^3} \max_{s \in [0, 1]} |h_j^{(2m)}(s)|,
        \qquad h_j^{(2m)}(s) = \bigl((x \cdot \nabla)^{2m} \partial_j f\bigr)(s x),

    small near the origin and fast-growing with :math:`|x|` (``tanh(x)`` on
    :math:`|x| \le 3, 10, 30`: at most 4.8e-7, 2.3e-3, 0.12 with 8 nodes; 4.5e-14, 6.1e-7,
    5.9e-4 with 16; 1e-15, 9e-15, 6.8e-8 with 32, measured); :func:`factorization_error`
    measures it. Every factorization keeps the design's structure
    (:math:`\phi_i = \Phi_i^\top x`); the proof needs it exact, so with a quadrature its
    inequality holds up to that error (raise ``quad_nodes`` for runs through large states).

    Examples
    --------
    >>> from adaptivebook.synthesis.design import hadamard
    >>> import sympy as sp
    >>> x, y = sp.symbols("x y")
    >>> hadamard(x**2 + 3*x*y, [x, y])
    [x + 3*y/2, 3*x/2]
    >>> hadamard(x * sp.cos(x), [x, y])
    [cos(x), 0]
    """
    xs = list(xs)
    f = sp.sympify(f, strict=True)  # strict: text is never evaluated
    if f == 0:
        return [sp.Integer(0)] * len(xs)
    try:
        poly = sp.Poly(f, *xs)
    except sp.PolynomialError:
        poly = None
    if poly is not None:
        g = [sp.Integer(0)] * len(xs)
        for monom, coeff in poly.terms():
            d = sum(monom)
            if d == 0:
                raise ValueError(f"cannot factor {f}: it does not vanish at 0 (constant {coeff})")
            base = coeff * sp.Mul(*[x**e for x, e in zip(xs, monom)])
            for j, e in enumerate(monom):
                if e:
                    g[j] += sp.Rational(e, d) * base / xs[j]
        return [sp.expand(gj) for gj in g]
    m = check_quad_nodes(quad_nodes)
    deps = [x for x in xs if x in f.free_symbols]
    if len(deps) == 1:  # Hadamard's integral is f / x_j: exact where sympy writes it smooth
        exact = _smooth_quotient(f, deps[0], xs)
        if exact is not None:
            return [exact if x == deps[0] else sp.Integer(0) for x in xs]
    nodes, weights = _gauss_legendre_01(m)
    g = []
    for xj in xs:
        d = sp.diff(f, xj)
        g.append(sp.Add(*[sp.Float(wk) * d.xreplace({x: sp.Float(tk) * x for x in xs})
                          for tk, wk in zip(nodes, weights)]))
    return g


def factorization_error(system: StrictFeedback, x, quad_nodes: int = 8) -> float:
    r""":math:`\max_{i,c} |\phi_{ic}(x) - \Phi_{ic}(x)^\top x|` at the states ``x`` (rows: points).

    Zero (to round-off) where every regressor is factored exactly (:func:`hadamard`); the
    quadrature's error otherwise, which grows with :math:`|x|` and falls with
    ``quad_nodes``.

    Examples
    --------
    >>> import numpy as np, sympy as sp
    >>> import adaptivebook as ab
    >>> from adaptivebook.synthesis.design import factorization_error
    >>> x1, x2 = sp.symbols("x1 x2")
    >>> sysm = ab.StrictFeedback([x1, x2], [[x1 * sp.cos(x1)], [sp.tanh(x2)]])
    >>> X = np.array([[3.0, 30.0], [-2.0, -29.0]])
    >>> e8, e32 = factorization_error(sysm, X, 8), factorization_error(sysm, X, 32)
    >>> bool(e32 < 1e-3 * e8)
    True
    """
    X = np.atleast_2d(np.asarray(x, float))
    xs = list(system.states)
    Phi = _regressor_factors(system, check_quad_nodes(quad_nodes))
    worst = 0.0
    for i in range(system.n):
        for c in range(system.q):
            phi = sp.lambdify(xs, system.phi[i, c], "numpy")
            fac = sp.lambdify(xs, sum((g * x for g, x in zip(Phi[i][c], xs)), sp.Integer(0)),
                              "numpy")
            for row in X:
                worst = max(worst, abs(float(phi(*row)) - float(fac(*row))))
    return worst


# ----------------------------------------------------------------------------- algebras
class _SXAlgebra:
    """CasADi SX graphs: derivatives by automatic differentiation."""

    zero = ca.SX(0)
    one = ca.SX(1)
    half = ca.SX(0.5)

    def const(self, v):
        return ca.SX(float(v))

    def grad(self, e, variables):
        if not variables:
            return []
        g = ca.gradient(e, ca.vertcat(*variables))
        return [g[j] for j in range(len(variables))]

    def dvar(self, exprs, var):
        if not exprs:
            return []
        J = ca.jacobian(ca.vertcat(*exprs), var)
        return [J[j] for j in range(len(exprs))]

    def scaled(self, exprs, xs, s):
        out = ca.substitute([ca.vertcat(*exprs)], [ca.vertcat(*xs)], [s * ca.vertcat(*xs)])[0]
        return [out[j] for j in range(len(exprs))]


class _SympyAlgebra:
    """sympy expressions, for display."""

    zero = sp.Integer(0)
    one = sp.Integer(1)
    half = sp.Rational(1, 2)

    def const(self, v):
        return sp.nsimplify(v) if isinstance(v, (int, float)) else sp.sympify(v)

    def grad(self, e, variables):
        return [sp.diff(e, v) for v in variables]

    def dvar(self, exprs, var):
        return [sp.diff(e, var) for e in exprs]

    def scaled(self, exprs, xs, s):
        rep = {x: sp.Float(s) * x for x in xs}
        return [sp.sympify(e).xreplace(rep) for e in exprs]


def recursion(x, th, mu, k, lam, G, phi, *, reference=None, mu_rate=None, leak=None,
              delta=None, eps_psi=None, damp_w=None, factorization=None, Phi=None,
              quad_nodes=8, printed_psi=False, algebra=None):
    r"""Section IV's backstepping recursion, for regulation and for tracking, written once.

    Step :math:`i` (:math:`z_0 = 0`, :math:`\tau_0 = 0`) forms
    :math:`z_i = x_i - \alpha_{i-1}`,
    :math:`w_i = \phi_i - \sum_{j<i} \partial_{x_j}\alpha_{i-1}\,\phi_j`,
    :math:`\tau_i = \tau_{i-1} + \mu^2 z_i w_i`, the damping gain :math:`\zeta_i` and

    .. math::

        \alpha_i = -(k_i + \zeta_i) z_i - z_{i-1} - w_i^\top\hat\theta + D_i + C_i,
        \qquad \psi = z_{n-1} + w_n^\top\hat\theta - D_n - C_n,

    with the known part of :math:`\dot\alpha_{i-1}`

    .. math::

        D_i = \sum_{j<i} \partial_{x_j}\alpha_{i-1}\, x_{j+1}
        + \partial_{\hat\theta}\alpha_{i-1} \bigl(\Gamma \tau_i - \ell\bigr)
        + \partial_\mu\alpha_{i-1}\, \lambda(t) \mu
        + \sum_{k<i} \partial_{y_r^{(k)}}\alpha_{i-1}\, y_r^{(k+1)}

    and the tuning cross term
    :math:`C_i = \sum_{j=2}^{i-1} \partial_{\hat\theta}\alpha_{j-1} \Gamma \mu s_j w_i`.
    Regulation (the paper): :math:`\alpha_0 = 0`, :math:`\lambda(t) = \lambda`, no
    leakage :math:`\ell`, :math:`\zeta_i` of (zeta). Tracking (docs page "Tracking"):
    :math:`\alpha_0 = y_r`, the reference terms, :math:`\lambda(t)` the rate of a
    frozen :math:`\mu`, the leakage :math:`\ell = \sigma (\hat\theta - \hat\theta_0)`, and
    :math:`\zeta_i = \lambda + d |w_i|^2`.

    Parameters
    ----------
    x, th, k : lists of n, q, n scalars of the algebra
        States, ``theta_hat``, gains :math:`k_i`.
    mu, lam : scalars
        The scaling :math:`\mu` (a variable: the recursion differentiates in it) and
        :math:`\lambda`.
    G, phi : lists of lists
        ``Gamma`` (q x q) and the regressors (n x q).
    reference : list of n + 1 scalars, optional
        :math:`y_r, \dot y_r, \dots, y_r^{(n)}` (variables): tracking, :math:`\alpha_0 = y_r`.
        ``None``: regulation, :math:`\alpha_0 = 0`.
    mu_rate : scalar, optional
        :math:`\lambda(t)` in :math:`\dot\mu = \lambda(t) \mu` (with a frozen :math:`\mu`,
        :math:`\lambda` before the freezing time and 0 after); ``None``: ``lam``.
    leak : list of q scalars, optional
        :math:`\ell` in the update law :math:`\dot{\hat\theta} = \Gamma \tau_n - \ell`.
    delta, eps_psi : scalars, optional
        The paper's damping :math:`\zeta_i = \lambda + \tfrac12((n+1-i)\delta +
        1/\epsilon_\psi + \delta |W_i|_F^2)` and gain :math:`\kappa` (u4.2); they need a
        ``factorization``.
    damp_w : scalar, optional
        The tracking laws' damping :math:`\zeta_i = \lambda + d |w_i|^2`, ``d = damp_w``.
        Neither this nor ``delta``: :math:`\zeta_i = \lambda`.
    factorization : {None, "structural", "hadamard"}
        How ``W_i`` (:math:`w_i = W_i^\top z`), ``M`` (:math:`x = M z`) and ``psibar``
        are chosen (module docstring); ``None`` builds none of them (along a reference
        :math:`w_i` does not vanish at :math:`z = 0`, so they do not exist).
    Phi : list, optional
        ``Phi[i][c]``: the factor of ``phi[i][c]`` in ``x`` (n scalars); needed by
        ``"structural"``.
    quad_nodes : int
        Gauss-Legendre nodes of ``"hadamard"``.
    printed_psi : bool
        The printed (psi), without ``Gamma`` in its tuning term (erratum 1).
    algebra : optional
        The algebra of the scalars: CasADi SX (``None``) or sympy (for display).

    Returns
    -------
    dict
        ``z``, ``alpha`` (n - 1), ``w``, ``tau`` (:math:`\tau_1 .. \tau_n`), ``zeta``,
        ``psi``; with a factorization also ``W``, ``M``, ``psibar``; with ``delta``
        also ``kappa0`` and ``kappa``.

    Examples
    --------
    Tracking for :math:`\dot x_1 = \theta x_1 + u` (``n = q = 1``): :math:`z_1 = x_1 - y_r`,
    :math:`\psi = w_1 \hat\theta - \dot y_r` with :math:`w_1 = x_1`.

    >>> import casadi as ca
    >>> from adaptivebook.synthesis.design import recursion
    >>> x, th, mu, yr, yr1 = (ca.SX.sym(s) for s in ("x", "th", "mu", "yr", "yr1"))
    >>> d = recursion([x], [th], mu, [ca.SX(1)], ca.SX(0.5), [[ca.SX(2)]], [[x]],
    ...               reference=[yr, yr1])
    >>> d["z"][0], d["psi"]
    (SX((x-yr)), SX(((x*th)-yr1)))
    """
    A = _SXAlgebra() if algebra is None else algebra
    n, q = len(x), len(th)
    if factorization not in (None, *FACTORIZATIONS):
        raise ValueError(f"factorization={factorization!r}: choose None or one of "
                         f"{FACTORIZATIONS}")
    if reference is not None:
        if len(reference) != n + 1:
            raise ValueError(f"reference has {len(reference)} entries: give y_r and its first "
                             f"n = {n} derivatives ({n + 1} entries)")
        if factorization is not None:
            raise ValueError(f"factorization={factorization!r} with a reference: along y_r the "
                             "w_i do not vanish at z = 0, so no W_i with w_i = W_i^T z exists "
                             "(Remark 4 needs alpha_0 = 0); pass factorization=None")
    if leak is not None and factorization is not None:
        raise ValueError("leak with a factorization: its factor in z is not built; pass "
                         "factorization=None")
    if (delta is None) != (eps_psi is None):
        raise ValueError("give both delta and eps_psi (the paper's zeta_i and kappa) or neither")
    paper = delta is not None
    if paper and damp_w is not None:
        raise ValueError("damp_w with delta: choose the paper's damping zeta_i (delta, eps_psi)"
                         " or the weight damp_w of |w_i|^2, not both")
    if paper and factorization is None:
        raise ValueError("delta, eps_psi (the paper's zeta_i, kappa) need |W_i|_F: give a "
                         f"factorization, one of {FACTORIZATIONS}")
    structural = factorization == "structural"
    if structural and Phi is None:
        raise ValueError("factorization='structural' needs Phi, the regressors' factors in x")
    factored = factorization is not None
    rate = lam if mu_rate is None else mu_rate
    zero, half = A.zero, A.half
    ieps = 1 / eps_psi if paper else None
    nodes, weights = _gauss_legendre_01(quad_nodes)

    def dot(a, b):
        out = zero
        for ai, bi in zip(a, b):
            out = out + ai * bi
        return out

    def comb(terms):
        """sum_r c_r F_r of factor vectors (lists of n scalars)."""
        out = [zero] * n
        for c, F in terms:
            out = [o + c * f for o, f in zip(out, F)]
        return out

    def had(f, m):
        """Hadamard's integral of f in x_1..m by quadrature (padded to n entries)."""
        g = A.grad(f, x[:m])
        acc = [zero] * m
        for s, wgt in zip(nodes, weights):
            acc = [a + float(wgt) * v for a, v in zip(acc, A.scaled(g, x, float(s)))]
        return acc + [zero] * (n - m)

    def unit(j):
        return [A.one if m == j else zero for m in range(n)]

    alpha_prev = zero if reference is None else reference[0]
    A_prev = [zero] * n
    alphas, zs, Zs, ws, Ws, taus, zetas, dA_th_list = [], [], [], [], [], [], [], []
    tau = [zero] * q
    T = [[zero] * n for _ in range(q)]  # factors of tau
    M = [[zero] * n for _ in range(n)]
    psi = psibar = kappa0 = None
    fro2 = zero
    for i in range(n):  # step i+1 of the paper
        z_i = x[i] - alpha_prev
        zs.append(z_i)
        dA_dx = A.grad(alpha_prev, x[:i]) if i else []
        w_i = [phi[i][c] - dot(dA_dx, [phi[j][c] for j in range(i)]) for c in range(q)]
        m2 = mu * mu
        tau = [tau[c] + m2 * z_i * w_i[c] for c in range(q)]
        if factored:
            if not structural and i > 0:
                A_prev = had(alpha_prev, i)
            Z_i = [u - a for u, a in zip(unit(i), A_prev)]
            Zs.append(Z_i)
            # x_1..i = M z_1..i: row i is e_i + sum_m A_{i-1,m} M_m
            M[i][i] = A.one
            for j in range(i):
                acc = zero
                for m in range(j, i):
                    acc = acc + A_prev[m] * M[m][j]
                M[i][j] = acc
            if structural:
                Gx = [comb([(A.one, Phi[i][c])] + [(-dA_dx[j], Phi[j][c]) for j in range(i)])
                      for c in range(q)]
            else:
                Gx = [had(w_i[c], i + 1) for c in range(q)]
            # W_i[j][c] = sum_m M[m][j] Gx[c][m]  (W_i = M^T Gx, (i+1) x q)
            W_i = [[dot([M[m][j] for m in range(j, i + 1)], Gx[c][j:i + 1]) for c in range(q)]
                   for j in range(i + 1)]
            T = [comb([(A.one, T[c]), (m2 * w_i[c], Z_i)]) for c in range(q)]
            Ws.append(W_i)
        if paper:
            fro2 = zero
            for row in W_i:
                for e in row:
                    fro2 = fro2 + e * e
            zeta_i = lam + half * ((n - i) * delta + ieps + delta * fro2)
        elif damp_w is not None:
            zeta_i = lam + damp_w * dot(w_i, w_i)
        else:
            zeta_i = lam
        ws.append(w_i)
        taus.append(list(tau))
        zetas.append(zeta_i)
        if i > 0:
            dA_dth = A.grad(alpha_prev, th)
            dA_dmu = A.grad(alpha_prev, [mu])[0]
        else:
            dA_dth, dA_dmu = [zero] * q, zero
        dA_th_list.append(dA_dth)
        # sum_{j=2}^{i-1} d alpha_{j-1}/d theta_hat Gamma mu s_j w_i (0-based j = 1..i-1)
        Gw = [dot(G[r], w_i) for r in range(q)]
        cross, crossF = zero, []
        for j in range(1, i):
            c_j = dot(dA_th_list[j], Gw) * m2
            cross = cross + c_j * zs[j]
            if factored:
                crossF.append((c_j, Zs[j]))
        drift = dot(dA_dx, x[1:i + 1])
        certainty = dot(w_i, th)
        # (d alpha/d theta_hat) Gamma, a row: r_c = sum_r dA_dth[r] G[r][c]
        dA_G = [dot(dA_dth, [G[r][c] for r in range(q)]) for c in range(q)]
        tuning_row = dA_dth if (printed_psi and i == n - 1) else dA_G
        tuning = dot(tuning_row, tau)
        # tracking's terms of D_i: the reference's and the leakage's (zero in regulation)
        extra = zero
        if reference is not None:
            extra = extra + dot(A.grad(alpha_prev, reference[:i + 1]), reference[1:i + 2])
        if leak is not None:
            extra = extra - dot(dA_dth, leak)
        z_prev = zs[i - 1] if i > 0 else zero
        if structural:
            Z_prev = Zs[i - 1] if i > 0 else [zero] * n
            mu_F = A.dvar(A_prev, mu) if i > 0 else [zero] * n
            parts = {
                "cert": comb([(th[c], Gx[c]) for c in range(q)]),
                "tuning": comb([(tuning_row[c], T[c]) for c in range(q)]),
                "cross": comb(crossF),
                "drift": comb([(dA_dx[j], unit(j + 1)) for j in range(i)]),
                "mu": [rate * mu * f for f in mu_F],
            }
        if i < n - 1:
            alpha_i = (zero - (k[i] + zeta_i) * z_i - z_prev - certainty + tuning + cross
                       + drift + dA_dmu * rate * mu)
            if reference is not None or leak is not None:
                alpha_i = alpha_i + extra
            alphas.append(alpha_i)
            if structural:
                A_prev = [-(k[i] + zeta_i) * a - b - c + d + e + f + g for a, b, c, d, e, f, g in
                          zip(Z_i, Z_prev, parts["cert"], parts["tuning"], parts["cross"],
                              parts["drift"], parts["mu"])]
            alpha_prev = alpha_i
        else:
            psi = z_prev + certainty - drift - tuning - dA_dmu * rate * mu - cross
            if reference is not None or leak is not None:
                psi = psi - extra
            if factored:
                if structural:
                    g = [a + b - c - d - e - f for a, b, c, d, e, f in
                         zip(Z_prev, parts["cert"], parts["drift"], parts["tuning"],
                             parts["mu"], parts["cross"])]
                else:
                    g = had(psi, n)
                psibar = [dot([M[m][j] for m in range(j, n)], g[j:]) for j in range(n)]
            if paper:
                kappa0 = k[n - 1] + lam + half * (delta * (fro2 + A.one) + ieps)
    out = {"z": zs, "alpha": alphas, "w": ws, "tau": taus, "zeta": zetas, "psi": psi}
    if factored:
        out.update({"W": Ws, "M": M, "psibar": psibar})
    if paper:
        out.update({"kappa0": kappa0, "kappa": kappa0 + half * eps_psi * dot(psibar, psibar)})
    return out


# ----------------------------------------------------------------------------- numbers
@dataclass
class DesignGraph:
    """The numeric design of one system: an expression graph with every constant an input.

    ``function`` maps the flat input ``[x (n), theta_hat (q), mu, k (n), lam,
    delta, eps_psi, Gamma (q*q, row-major)]`` to ``[z (n), kappa, tau_n (q)]``.
    :meth:`sx` builds the same quantities on given SX arguments, for
    composition into a controller or a whole loop.
    """

    n: int
    """The system's order (number of states)."""
    q: int
    """Number of unknown parameters (the length of ``theta_hat``)."""
    factorization: str
    """How the factors were built: one of `FACTORIZATIONS`, or ``None``."""
    quad_nodes: int
    """Gauss-Legendre nodes of the ``"hadamard"`` factorization."""
    printed_psi: bool
    """Whether (psi) is the printed one, without ``Gamma`` in its tuning term (erratum 1)."""
    function: engine.Function
    """The graph: the flat input above to ``[z (n), kappa, tau_n (q)]``."""
    build_seconds: float
    """Seconds it took to build the graph."""

    @property
    def n_in(self) -> int:
        """Length of the flat input of `function`."""
        return 2 * self.n + self.q + 4 + self.q * self.q

    def sx(self, x, th, mu, k, lam, delta, eps, G):
        """``(z, kappa, tau_n)`` as SX on the given SX arguments (lists / scalars)."""
        flat = ca.vertcat(*x, *th, mu, *k, lam, delta, eps, *[g for row in G for g in row])
        out = self.function.graph.call([flat])[0]
        n, q = self.n, self.q
        return [out[i] for i in range(n)], out[n], [out[n + 1 + c] for c in range(q)]

    def evaluate(self, x, theta_hat, mu, k, lam, delta, eps_psi, Gamma):
        """``(z, kappa, tau_n)`` at one point, as numpy arrays and a float.

        Examples
        --------
        >>> import numpy as np
        >>> from adaptivebook.synthesis.design import design_graph
        >>> import adaptivebook as ab
        >>> g = design_graph(ab.wingrock_system())
        >>> z, kappa, tau = g.evaluate([1.0, 0.0], [0.0, 0.0], 1.0, [1, 1], 0.6, 0.6, 1.0,
        ...                            1e-3 * np.eye(2))
        >>> z.tolist()
        [1.0, 2.7]
        """
        n, q = self.n, self.q
        G = np.asarray(Gamma, float).reshape(q, q)
        k = np.broadcast_to(np.asarray(k, float), (n,))
        out = self.function(np.concatenate([np.asarray(x, float), np.asarray(theta_hat, float),
                                            [mu], k, [lam, delta, eps_psi], G.ravel()]))
        return out[:n], float(out[n]), out[n + 1:]


def _check_options(factorization, quad_nodes):
    if factorization not in FACTORIZATIONS:
        raise ValueError(f"factorization={factorization!r}: choose one of {FACTORIZATIONS}")
    check_quad_nodes(quad_nodes)


def _regressor_factors(system, quad_nodes):
    """``Phi[i][c]``: Hadamard factors of every regressor entry (sympy, cached)."""
    key = ("Phi", quad_nodes)
    cache = system._cache
    if key not in cache:
        xs = list(system.states)
        cache[key] = [[hadamard(system.phi[i, c], xs, quad_nodes) for c in range(system.q)]
                      for i in range(system.n)]
    return cache[key]


#: common-subexpression elimination (casadi.cse) for graphs up to this many instructions;
#: beyond it (n >= 7) the elimination costs more time than the evaluation saves
CSE_LIMIT = 40_000


def sx_recursion(system: StrictFeedback, factorization: str = "structural", quad_nodes: int = 8,
                 printed_psi: bool = False):
    """``(inputs, quantities)``: the recursion on fresh SX symbols, every quantity as SX.

    ``inputs`` is the flat list ``[x, theta_hat, mu, k, lam, delta, eps_psi, Gamma]``
    (Gamma row-major) and ``quantities`` the dict of :func:`recursion` (``z``,
    ``alpha``, ``w``, ``W``, ``tau``, ``zeta``, ``M``, ``psi``, ``psibar``, ``kappa``),
    for checks of the factorization identities or a graph of one's own.
    """
    n, q = system.n, system.q
    x = engine.symbols("x", n)
    th = engine.symbols("theta_hat", q)
    mu = ca.SX.sym("mu")
    k = engine.symbols("k", n)
    lam, delta, eps = ca.SX.sym("lam"), ca.SX.sym("delta"), ca.SX.sym("eps_psi")
    G = [[ca.SX.sym(f"Gamma{r + 1}{c + 1}") for c in range(q)] for r in range(q)]
    mapping = dict(zip(system.states, x))
    phi = [[engine.from_sympy(system.phi[i, c], mapping) for c in range(q)] for i in range(n)]
    Phi = None
    if factorization == "structural":
        Phi = [[[engine.from_sympy(e, mapping) for e in F] for F in row]
               for row in _regressor_factors(system, quad_nodes)]
    d = recursion(x, th, mu, k, lam, G, phi, delta=delta, eps_psi=eps, factorization=factorization,
                  Phi=Phi, quad_nodes=quad_nodes, printed_psi=printed_psi)
    return [*x, *th, mu, *k, lam, delta, eps, *[g for row in G for g in row]], d


def design_graph(system: StrictFeedback, factorization: str = "structural", quad_nodes: int = 8,
                 printed_psi: bool = False) -> DesignGraph:
    """The numeric design graph of ``system`` (built once per system and options, then cached).

    Examples
    --------
    >>> from adaptivebook.synthesis.design import design_graph
    >>> import adaptivebook as ab
    >>> g = design_graph(ab.wingrock_system())
    >>> g.function.n_out
    5
    """
    _check_options(factorization, quad_nodes)
    key = ("graph", factorization, int(quad_nodes), bool(printed_psi))
    cache = system._cache
    if key in cache:
        return cache[key]
    t0 = time.perf_counter()
    n, q = system.n, system.q
    inputs, d = sx_recursion(system, factorization, quad_nodes, printed_psi)
    outputs = ca.vertcat(*d["z"], d["kappa"], *d["tau"][-1])
    if ca.Function("probe", [ca.vertcat(*inputs)], [outputs]).n_instructions() <= CSE_LIMIT:
        outputs = ca.cse(outputs)  # merge repeated subexpressions: 20-50 % fewer instructions
    fn = engine.Function(f"design_n{n}_q{q}", inputs, [outputs], compiled=False)
    graph = DesignGraph(n, q, factorization, int(quad_nodes), bool(printed_psi), fn,
                        time.perf_counter() - t0)
    cache[key] = graph
    return graph


# ----------------------------------------------------------------------------- display
#: seconds per squared graph instruction of :meth:`BacksteppingDesign.expanded`: sympy's
#: expansion costs about ``EXPAND_COST * size()**2`` (measured, integrator chains with
#: phi_i = x_i, q = 1: n = 4, 576 instructions, 1.56 s; n = 5, 2420, 29.3 s; n = 6, 12 991
#: instructions, still running after 100 s, where 20 000 was the limit)
EXPAND_COST = 5e-6
#: the longest expansion started, s: a larger design is refused at once with its estimate
EXPAND_BUDGET = 60.0
#: above this many graph instructions the expanded sympy form is not built (the budget)
EXPANDED_LIMIT = int((EXPAND_BUDGET / EXPAND_COST) ** 0.5)

_LABEL = {"alpha": r"\alpha", "zeta": r"\zeta", "tau": r"\tau", "psi": r"\psi",
          "psibar": r"\bar\psi", "kappa": r"\kappa", "z": "z", "w": "w", "W": "W", "M": "M"}


class BacksteppingDesign:
    """The quantities of Section IV for one system, for reading and checking.

    Built by :func:`derive`. :meth:`latex` shows each quantity in the paper's
    compact recursive form, for any ``n``; the attributes ``z, alpha, w, W,
    tau, zeta, M, psi, psibar, kappa`` are the fully expanded sympy
    expressions (lists indexed from 0 for step 1), built on first access and
    only for designs small enough to expand (:data:`EXPANDED_LIMIT`). They are
    in the states, ``theta_hat``, ``mu``, the entries of ``Gamma`` and the
    design constants (symbols, or the exact numbers given to :func:`derive`).
    The numbers come from :attr:`graph`, the same recursion on an expression
    graph.
    """

    _EXPANDED = ("z", "alpha", "w", "W", "tau", "zeta", "M", "psi", "psibar", "kappa")

    def __init__(self, system, constants, factorization, quad_nodes, printed_psi):
        self.system = system
        self.factorization, self.quad_nodes, self.printed_psi = (factorization, quad_nodes,
                                                                 printed_psi)
        q = system.q
        self.theta_hat = tuple(sp.symbols(f"theta_hat1:{q + 1}", real=True))
        self.mu = sp.Symbol("mu", positive=True)
        g = {}
        for i in range(q):
            for j in range(i, q):
                g[i, j] = g[j, i] = sp.Symbol(f"Gamma{i + 1}{j + 1}", real=True)
        self.Gamma = sp.Matrix(q, q, lambda i, j: g[i, j])
        self.k, self.lam, self.delta, self.eps_psi = constants
        self.graph = design_graph(system, factorization, quad_nodes, printed_psi)
        self.derive_seconds = self.graph.build_seconds
        self._expr: dict | None = None

    @property
    def n(self) -> int:
        return self.system.n

    @property
    def q(self) -> int:
        return self.system.q

    def gamma_symbols(self) -> list[sp.Symbol]:
        """The independent entries of the symmetric ``Gamma`` (upper triangle)."""
        q = self.q
        return [self.Gamma[i, j] for i in range(q) for j in range(i, q)]

    def size(self) -> int:
        """Instructions of the numeric graph of ``(z, kappa, tau_n)``: its cost per evaluation."""
        return self.graph.function.size()

    def __getattr__(self, name):
        if name in BacksteppingDesign._EXPANDED:
            return self.expanded()[name]
        raise AttributeError(name)

    def expanded(self, max_ops: int | None = None) -> dict:
        """All quantities as sympy expressions (built once; refused for large designs).

        ``max_ops``: refuse (``ValueError``, with the size) when the final gain ``kappa``
        has more operations than this (``sympy.count_ops``): past a few thousand the
        expanded form is no longer readable, and :meth:`steps` is the form to read.

        Examples
        --------
        >>> from adaptivebook.synthesis.design import derive
        >>> import adaptivebook as ab
        >>> sorted(derive(ab.wingrock_system()).expanded(max_ops=10_000))[:3]
        ['M', 'W', 'alpha']
        """
        if max_ops is not None and (isinstance(max_ops, bool) or not isinstance(max_ops, int)
                                    or max_ops < 1):
            raise ValueError(f"max_ops={max_ops!r} must be a positive whole number")
        if self._expr is None:
            size = self.size()
            if size > EXPANDED_LIMIT:
                est = EXPAND_COST * size**2
                raise ValueError(
                    f"this design's graph has {size} instructions (n = {self.n}, q = {self.q}):"
                    f" expanding it in sympy would take about {format_duration(est)} (about "
                    f"{EXPAND_COST:g} s x size^2, measured) and be unreadably large; refused "
                    f"above {EXPANDED_LIMIT} instructions (EXPAND_BUDGET = {EXPAND_BUDGET:g} s)."
                    " Use latex(name, i) for the paper's recursive form, or the numbers from "
                    f".graph (built in {self.derive_seconds:.2g} s)")
            t0 = time.perf_counter()
            xs = list(self.system.states)
            Phi = None
            if self.factorization == "structural":
                Phi = _regressor_factors(self.system, self.quad_nodes)
            phi = [[self.system.phi[i, c] for c in range(self.q)] for i in range(self.n)]
            G = [[self.Gamma[r, c] for c in range(self.q)] for r in range(self.q)]
            raw = recursion(xs, list(self.theta_hat), self.mu, list(self.k), self.lam, G, phi,
                            delta=self.delta, eps_psi=self.eps_psi,
                            factorization=self.factorization, Phi=Phi,
                            quad_nodes=self.quad_nodes, printed_psi=self.printed_psi,
                            algebra=_SympyAlgebra())
            conv = {
                "w": lambda v: [sp.Matrix(e) for e in v],
                "tau": lambda v: [sp.Matrix(e) for e in v],
                "W": lambda v: [sp.Matrix(e) for e in v],
                "M": sp.Matrix,
                "psibar": sp.Matrix,
            }
            self._expr = {key: conv.get(key, lambda v: v)(val) for key, val in raw.items()
                          if key != "kappa0"}
            self.expand_seconds = time.perf_counter() - t0
        if max_ops is not None:
            ops = int(sp.count_ops(self._expr["kappa"]))
            if ops > max_ops:
                raise ValueError(f"the expanded kappa has {ops} operations (n = {self.n}, q = "
                                 f"{self.q}), more than max_ops={max_ops}: read steps() (the "
                                 "recursive form with named signals) or raise max_ops")
        return self._expr

    def latex(self, name: str, i: int | None = None, expanded: bool = False) -> str:
        """LaTeX of a quantity: the paper's recursive form, or (``expanded=True``) sympy's.

        ``name`` is one of ``z, alpha, w, W, tau, zeta, psi, psibar, kappa``;
        ``i`` is the paper's 1-based step index for the indexed ones.

        Examples
        --------
        >>> from adaptivebook.synthesis.design import derive
        >>> import adaptivebook as ab
        >>> d = derive(ab.wingrock_system())
        >>> print(d.latex("alpha", 1))
        \\alpha_{1} = -\\left(k_{1} + \\zeta_{1}\\right) z_{1} - w_{1}^\\top \\hat\\theta
        """
        indexed = {"z": self.n, "alpha": self.n - 1, "w": self.n, "W": self.n,
                   "tau": self.n, "zeta": self.n}
        if name not in indexed and name not in ("psi", "psibar", "kappa"):
            raise ValueError(f"unknown quantity {name!r}")
        if name in indexed:
            if i is None:
                raise ValueError(f"{name} is indexed: give i = 1..{indexed[name]}")
            if not 1 <= i <= indexed[name]:
                raise ValueError(f"{name}_i exists for i = 1..{indexed[name]}, got i = {i}")
        label = _LABEL[name] + (f"_{{{i}}}" if i is not None else "")
        if expanded:
            value = self.expanded()[name]
            if isinstance(value, list):
                value = value[i - 1]
            return f"{label} = {sp.latex(value, symbol_names=self._tex_names())}"
        return f"{label} = {_recursive_tex(name, i, self.n, self.factorization)}"

    def _tex_names(self):
        names = {self.mu: r"\mu"}
        for sym, tex in ((self.lam, r"\lambda"), (self.delta, r"\delta"),
                         (self.eps_psi, r"\epsilon_{\psi}")):
            if isinstance(sym, sp.Symbol):
                names[sym] = tex
        for j, th in enumerate(self.theta_hat):
            names[th] = rf"\hat{{\theta}}_{{{j + 1}}}"
        for i_ in range(self.q):
            for j_ in range(self.q):
                names[self.Gamma[i_, j_]] = rf"\Gamma_{{{i_ + 1}{j_ + 1}}}"
        return names

    # the law in readable form ---------------------------------------------------------
    #: the last step of each theorem: (its last state, its TeX, the sign of ubar = +- kappa
    #: z_n, whether u = N(state) ubar (a Nussbaum gain) rather than state * ubar)
    _LAST_STEP = {"theorem1": ("rho_hat", r"\hat\rho", -1, False),
                  "theorem2": ("xi", r"\xi", 1, True)}

    def _check_law(self, law: str) -> tuple:
        if law not in self._LAST_STEP:
            raise ValueError(f"law={law!r}: choose 'theorem1' (u = rho_hat ubar, ubar = "
                             "-kappa z_n) or 'theorem2' (u = N(xi) ubar, ubar = kappa z_n)")
        return self._LAST_STEP[law]

    def steps(self, law: str = "theorem1") -> list:
        r"""The control law as named intermediate signals, in the order they are computed.

        A list of ``(name, lhs, rhs)``: ``lhs`` a sympy symbol (or a column of them),
        ``rhs`` a sympy expression of the states, the regressors of this system, the
        estimates, :math:`\mu`, the constants and the signals named before it. The
        partial derivatives of the virtual controls are named signals too
        (:math:`\partial\alpha_{i}/\partial x_j`, :math:`\partial\alpha_i/\partial\hat\theta`,
        :math:`\partial\alpha_i/\partial\mu`: differentiate the :math:`\alpha_i` before them,
        which the numbers do by automatic differentiation), as are :math:`\lVert W_i
        \rVert_F^2` and :math:`\lVert\bar\psi\rVert^2` of the chosen factorization
        (:attr:`expanded` has them in full). Any ``n``. ``law``: ``"theorem1"``
        (:math:`u = \hat\rho\bar u`, :math:`\bar u = -\kappa z_n`) or ``"theorem2"``
        (:math:`u = N(\xi)\bar u`, :math:`\bar u = \kappa z_n`); the last entries are the
        estimators' derivatives.

        Examples
        --------
        >>> from adaptivebook.synthesis.design import derive
        >>> import adaptivebook as ab
        >>> st = derive(ab.wingrock_system(), k=[1, 1], lam=0.6, delta=0.6, eps_psi=1).steps()
        >>> [name for name, _, _ in st][:6]
        ['z1', 'w1', 'tau1', 'zeta1', 'alpha1', 'dalpha1_dx1']
        >>> dict((n, r) for n, _, r in st)["alpha1"]
        -theta_hat1*w1_1 - theta_hat2*w1_2 + z1*(-zeta1 - 1)
        """
        state, state_tex, sign, nussbaum = self._check_law(law)
        n, q = self.n, self.q
        xs = list(self.system.states)
        th = sp.Matrix(self.theta_hat)
        mu, lam, delta, eps = self.mu, self.lam, self.delta, self.eps_psi
        G = self.Gamma
        k = self.k

        def sym(name, tex=None):
            return sp.Symbol(name, real=True) if tex is None else _TexSymbol(name, tex)

        def vec(name, tex, m):  # tex: "@" stands for the entry's index
            one = tex.replace(",@", "").replace("_{@}", "")
            return sp.Matrix([_TexSymbol(f"{name}_{c + 1}" if m > 1 else name,
                                         tex.replace("@", str(c + 1)) if m > 1 else one)
                              for c in range(m)])

        out = []
        z, w, tau, alpha, dth, dmu = [], [], [], [], [], []
        dx = {}
        tau_prev = sp.zeros(q, 1)
        for i in range(1, n + 1):
            zi = sym(f"z{i}", f"z_{{{i}}}")
            rhs = xs[0] if i == 1 else xs[i - 1] - alpha[-1]
            out.append((f"z{i}", zi, rhs))
            z.append(zi)
            phi_i = sp.Matrix([self.system.phi[i - 1, c] for c in range(q)])
            wi = sp.Matrix([_TexSymbol(f"w{i}_{c + 1}", f"w_{{{i},{c + 1}}}") for c in range(q)])
            rhs = phi_i
            for j in range(1, i):
                d = dx[(i - 1, j)]
                rhs = rhs - d * sp.Matrix([self.system.phi[j - 1, c] for c in range(q)])
            out.append((f"w{i}", wi, rhs))
            w.append(wi)
            ti = vec(f"tau{i}", rf"\tau_{{{i},@}}", q)
            out.append((f"tau{i}", ti, tau_prev + mu ** 2 * zi * wi))
            tau.append(ti)
            tau_prev = ti
            if i < n:
                Wf = sym(f"W{i}_F2", rf"\lVert W_{{{i}}} \rVert_F^2")
                zeta = sym(f"zeta{i}", rf"\zeta_{{{i}}}")
                out.append((f"zeta{i}", zeta, lam + sp.Rational(1, 2) * (
                    (n - i + 1) * delta + 1 / eps + delta * Wf)))
                known = sp.Integer(0)
                if i > 1:
                    known = (sum((dx[(i - 1, j)] * xs[j] for j in range(1, i)), sp.Integer(0))
                             + (dth[i - 2].T * G * ti)[0, 0] + dmu[i - 2] * lam * mu
                             + sum(((dth[j - 2].T * G * wi)[0, 0] * mu ** 2 * z[j - 1]
                                    for j in range(2, i)), sp.Integer(0)))
                ai = sym(f"alpha{i}", rf"\alpha_{{{i}}}")
                rhs = (-(k[i - 1] + zeta) * zi - (z[i - 2] if i > 1 else 0)
                       - (wi.T * th)[0, 0] + known)
                out.append((f"alpha{i}", ai, rhs))
                alpha.append(ai)
                for j in range(1, i + 1):
                    d = sym(f"dalpha{i}_dx{j}", rf"\frac{{\partial \alpha_{{{i}}}}}"
                                               rf"{{\partial x_{{{j}}}}}")
                    dx[(i, j)] = d
                    out.append((f"dalpha{i}_dx{j}", d, sp.Derivative(ai, xs[j - 1])))
                dt = vec(f"dalpha{i}_dtheta_hat",
                         rf"\frac{{\partial \alpha_{{{i}}}}}{{\partial \hat\theta_{{@}}}}", q)
                out.append((f"dalpha{i}_dtheta_hat", dt,
                            sp.Matrix([sp.Derivative(ai, t) for t in self.theta_hat])))
                dth.append(dt)
                dm = sym(f"dalpha{i}_dmu", rf"\frac{{\partial \alpha_{{{i}}}}}{{\partial \mu}}")
                out.append((f"dalpha{i}_dmu", dm, sp.Derivative(ai, mu)))
                dmu.append(dm)
        # the last step: psi, kappa, ubar, u and the estimators
        psi = sym("psi", r"\psi")
        rhs = (w[-1].T * th)[0, 0] + (z[-2] if n > 1 else 0)
        if n > 1:
            rhs = (rhs - sum((dx[(n - 1, j)] * xs[j] for j in range(1, n)), sp.Integer(0))
                   - (dth[n - 2].T * G * tau[-1])[0, 0] - dmu[n - 2] * lam * mu
                   - sum(((dth[j - 2].T * G * w[-1])[0, 0] * mu ** 2 * z[j - 1]
                          for j in range(2, n)), sp.Integer(0)))
        out.append(("psi", psi, rhs))
        WnF = sym(f"W{n}_F2", rf"\lVert W_{{{n}}} \rVert_F^2")
        pb = sym("psibar2", r"\lVert \bar\psi \rVert^2")
        kappa = sym("kappa", r"\kappa")
        out.append(("kappa", kappa, k[-1] + lam + sp.Rational(1, 2) * (
            delta * (WnF + 1) + 1 / eps + eps * pb)))
        ubar = sym("ubar", r"\bar u")
        u = sym("u", "u")
        last = sym(state, state_tex)
        out.append(("ubar", ubar, sign * kappa * z[-1]))
        out.append(("u", u, sp.Function("N")(last) * ubar if nussbaum else last * ubar))
        out.append(("theta_hat_dot", vec("theta_hat_dot", r"\dot{\hat\theta}_{@}", q),
                    G * tau[-1]))
        if not nussbaum:  # rho_hat' of (adaptive4.2)
            gr, sb = sp.Symbol("gamma_rho", positive=True), _TexSymbol("sgn_b",
                                                                      r"\operatorname{sgn}(b)")
            out.append(("rho_hat_dot", sym("rho_hat_dot", r"\dot{\hat\rho}"),
                        -gr * sb * mu ** 2 * z[-1] * ubar))
        else:
            out.append(("xi_dot", sym("xi_dot", r"\dot\xi"), mu ** 2 * z[-1] * ubar))
        return out

    def steps_latex(self, law: str = "theorem1") -> str:
        r""":meth:`steps` as one LaTeX ``aligned`` block, a line per named signal.

        Examples
        --------
        >>> from adaptivebook.synthesis.design import derive
        >>> import adaptivebook as ab
        >>> tex = derive(ab.scalar_system()).steps_latex()
        >>> tex.splitlines()[1]
        'z_{1} &= x \\\\'
        """
        names = self._tex_names()
        lines = []
        for _, lhs, rhs in self.steps(law):
            lt = sp.latex(lhs, symbol_names=names) if not isinstance(lhs, sp.MatrixBase) \
                else sp.latex(lhs.T, symbol_names=names) + "^\\top"
            rt = sp.latex(rhs, symbol_names=names) if not isinstance(rhs, sp.MatrixBase) \
                else sp.latex(rhs.T, symbol_names=names) + "^\\top"
            lines.append(f"{lt} &= {rt} \\\\")
        return "\\begin{aligned}\n" + "\n".join(lines) + "\n\\end{aligned}"

    def u_expanded(self, law: str = "theorem1", max_ops: int = 5000):
        r""":math:`u(x, \hat\theta, \mu, \hat\rho)` (or :math:`(\dots, \xi)`) as one sympy
        expression, when it has at most ``max_ops`` operations (``sympy.count_ops``).

        Built from :meth:`expanded` (refused for designs past :data:`EXPANDED_LIMIT`); a
        larger ``u`` is refused with its size: read :meth:`steps` instead.

        Examples
        --------
        >>> from adaptivebook.synthesis.design import derive
        >>> import adaptivebook as ab
        >>> d = derive(ab.scalar_system(), k=1, lam=1, delta=0, eps_psi=1)
        >>> d.u_expanded()
        -rho_hat*x*(theta_hat1**2*x**2 + 5)/2
        """
        state, _, sign, nussbaum = self._check_law(law)
        if isinstance(max_ops, bool) or not isinstance(max_ops, int) or max_ops < 1:
            raise ValueError(f"max_ops={max_ops!r} must be a positive whole number")
        e = self.expanded()
        zn, kappa = e["z"][-1], e["kappa"]
        last = sp.Symbol(state, real=True)
        u = (sp.Function("N")(last) if nussbaum else last) * (sign * kappa * zn)
        u = sp.factor_terms(u)
        ops = int(sp.count_ops(u))
        if ops > max_ops:
            raise ValueError(f"the expanded u has {ops} operations (n = {self.n}, q = "
                             f"{self.q}), more than max_ops={max_ops}: read steps() (the "
                             "recursive form with named signals) or raise max_ops")
        return u

    def evaluate(self, x, theta_hat, mu, Gamma):
        """``(z, kappa, tau_n)`` at one point with this design's numeric constants."""
        consts = [self.k, self.lam, self.delta, self.eps_psi]
        if any(isinstance(c, sp.Basic) and c.free_symbols for c in
               [*self.k, self.lam, self.delta, self.eps_psi]):
            raise ValueError("give k, lam, delta and eps_psi to derive() to evaluate numbers")
        k, lam, delta, eps = consts
        return self.graph.evaluate(x, theta_hat, mu, [float(v) for v in k], float(lam),
                                   float(delta), float(eps), Gamma)


class _TexSymbol(sp.Symbol):
    """A real symbol printed in LaTeX as given (a named signal of :meth:`steps`)."""

    def __new__(cls, name, tex):
        obj = super().__new__(cls, name, real=True)
        obj._tex = tex
        return obj

    def __getnewargs_ex__(self):
        return (self.name, self._tex), {}

    def _latex(self, printer):
        return self._tex


def _recursive_tex(name, i, n, factorization):
    """The paper's compact form of one quantity, as LaTeX (indices written out)."""
    TH, MU = r"\hat\theta", r"\mu"

    def dalpha(j, wrt):
        return rf"\frac{{\partial \alpha_{{{j}}}}}{{\partial {wrt}}}"

    if name == "z":
        return "x_{1}" if i == 1 else rf"x_{{{i}}} - \alpha_{{{i - 1}}}"
    if name == "w":
        if i == 1:
            return r"\phi_{1}"
        return rf"\phi_{{{i}}} - \sum_{{j=1}}^{{{i - 1}}} {dalpha(i - 1, 'x_j')} \phi_j"
    if name == "W":
        if factorization == "hadamard":
            return (rf"M_{{{i}}}^\top \int_0^1 \frac{{\partial w_{{{i}}}}}{{\partial x}}(s x)\,ds"
                    rf" \quad\text{{so that}}\quad w_{{{i}}} = W_{{{i}}}^\top z_{{1..{i}}}")
        return (rf"M_{{{i}}}^\top \Big(\Phi_{{{i}}} - \sum_{{j=1}}^{{{i - 1}}} "
                rf"{dalpha(i - 1, 'x_j')} \Phi_j\Big),\ \ \phi_j = \Phi_j^\top x,\ "
                rf"\Phi_j = \int_0^1 \frac{{\partial \phi_j}}{{\partial x}}(s x)\,ds"
                rf" \quad\text{{so that}}\quad w_{{{i}}} = W_{{{i}}}^\top z_{{1..{i}}}")
    if name == "tau":
        prev = rf"\tau_{{{i - 1}}} + " if i > 1 else ""
        return rf"{prev}\mu w_{{{i}}} s_{{{i}}}"
    if name == "zeta":
        return (rf"\lambda + \tfrac12\Big({n - i + 1}\,\delta + \tfrac{{1}}{{\epsilon_\psi}} + "
                rf"\delta \lVert W_{{{i}}} \rVert_F^2\Big)")
    if name == "alpha":
        terms = [rf"-\left(k_{{{i}}} + \zeta_{{{i}}}\right) z_{{{i}}}"]
        if i > 1:
            terms.append(rf"- z_{{{i - 1}}}")
        terms.append(rf"- w_{{{i}}}^\top \hat\theta")
        if i > 1:
            terms.append(rf"+ {dalpha(i - 1, TH)} \Gamma \tau_{{{i}}}")
            if i > 2:
                terms.append(rf"+ \sum_{{j=2}}^{{{i - 1}}} {dalpha('j-1', TH)} "
                             rf"\Gamma \mu s_j w_{{{i}}}")
            terms.append(rf"+ \sum_{{j=1}}^{{{i - 1}}} {dalpha(i - 1, 'x_j')} x_{{j+1}}")
            terms.append(rf"+ \lambda \mu {dalpha(i - 1, MU)}")
        return " ".join(terms)
    if name == "psi":
        if n == 1:
            return r"w_{1}^\top \hat\theta"
        terms = [rf"z_{{{n - 1}}} + w_{{{n}}}^\top \hat\theta",
                 rf"- \sum_{{j=1}}^{{{n - 1}}} {dalpha(n - 1, 'x_j')} x_{{j+1}}",
                 rf"- {dalpha(n - 1, TH)} \Gamma \tau_{{{n}}}",
                 rf"- \lambda \mu {dalpha(n - 1, MU)}"]
        if n > 2:
            terms.append(rf"- \sum_{{j=2}}^{{{n - 1}}} {dalpha('j-1', TH)} "
                         rf"\Gamma \mu s_j w_{{{n}}}")
        return " ".join(terms)
    if name == "psibar":
        return (r"M^\top g,\ \ \psi = g^\top x \quad\text{so that}\quad \psi = "
                r"\bar\psi^\top z")
    return (rf"k_{{{n}}} + \lambda + \tfrac12\Big(\delta\big(\lVert W_{{{n}}} \rVert_F^2 + 1\big)"
            r" + \tfrac{1}{\epsilon_\psi} + \epsilon_\psi \lVert \bar\psi \rVert^2\Big)")


def _constant(value, name, n=None):
    """A design constant for display: a symbol when None, else an exact sympy number."""
    if value is None:
        if n is None:
            return sp.Symbol(name, nonnegative=True) if name != "eps_psi" else sp.Symbol(
                name, positive=True)
        return tuple(sp.symbols(f"{name}1:{n + 1}", positive=True))
    if n is not None:
        arr = np.broadcast_to(np.asarray(value, dtype=object), (n,))
        return tuple(_constant(v, f"{name}[{j}]") for j, v in enumerate(arr))
    if isinstance(value, sp.Basic):
        return value
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a real number, got {value!r}") from None
    if not np.isfinite(v):
        raise ValueError(f"{name}={value} must be finite")
    return sp.Rational(repr(v))


def derive(system: StrictFeedback, k=None, lam=None, delta=None, eps_psi=None,
           quad_nodes: int = 8, printed_psi: bool = False,
           factorization: str = "structural") -> BacksteppingDesign:
    """The design of Section IV for ``system``, for reading, display and checking.

    Parameters
    ----------
    system : StrictFeedback
    k, lam, delta, eps_psi : optional
        Design constants for the displayed expressions; each one left as
        ``None`` stays a symbol (``k1..kn``, ``lam``, ``delta``, ``eps_psi``),
        each one given enters exactly. ``Gamma`` always stays symbolic. The
        numbers (:attr:`BacksteppingDesign.graph`) take every constant as an
        input whatever is given here.
    quad_nodes : int
        Gauss-Legendre nodes for Hadamard's integral of non-polynomial terms.
    printed_psi : bool
        Use (psi) exactly as printed, without ``Gamma`` in its tuning term
        (erratum 1 of ERRATA.md), to compare with the corrected design.
    factorization : {"structural", "hadamard"}
        How ``W_i`` and ``psibar`` are chosen (see the module docstring).

    Examples
    --------
    >>> from adaptivebook.synthesis.design import derive
    >>> from adaptivebook.model.systems import wingrock_system
    >>> d = derive(wingrock_system())
    >>> d.alpha[0]
    -x1*(delta + k1 + lam + 1/(2*eps_psi))
    >>> derive(wingrock_system(), k=[1, 1], lam=0.6, delta=0.6, eps_psi=1).alpha[0]
    -27*x1/10
    """
    _check_options(factorization, quad_nodes)
    n = system.n
    constants = (_constant(k, "k", n), _constant(lam, "lam"), _constant(delta, "delta"),
                 _constant(eps_psi, "eps_psi"))
    for name, v in (("lam", constants[1]), ("delta", constants[2])):
        if v.is_number and v < 0:
            raise ValueError(f"{name}={v} must be >= 0")
    if constants[3].is_number and constants[3] <= 0:
        raise ValueError(f"eps_psi={constants[3]} must be > 0 (the Young weight in (40))")
    for j, v in enumerate(constants[0]):
        if v.is_number and v <= 0:
            raise ValueError(f"k[{j}] = {v} must be > 0 (Theorems 1-2 need k_i > 0)")
    key = ("derive", constants, int(quad_nodes), bool(printed_psi), factorization)
    if key not in system._cache:
        system._cache[key] = BacksteppingDesign(system, constants, factorization,
                                                int(quad_nodes), bool(printed_psi))
    return system._cache[key]
