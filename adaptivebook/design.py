"""Symbolic recursive backstepping of Section IV, and the numeric code made from it.

For a :class:`~adaptivebook.systems.StrictFeedback` system this module derives,
with sympy and for any ``n`` and ``q``, every quantity Theorems 1 and 2 need:

=================  ===========================================================
symbol             meaning (equation of the paper)
=================  ===========================================================
``z_i``            error coordinates ``x_i - alpha_{i-1}`` (error variables)
``mu``             ``e^(lambda t)``; ``s_i = mu z_i`` (exponential scaling)
``w_i``            ``phi_i - sum_j d alpha_{i-1}/d x_j phi_j`` (new regressors)
``W_i``            ``w_i = W_i^T z_1..i`` (Remark 2, eq. (23))
``tau_i``          tuning functions ``tau_{i-1} + mu w_i s_i`` (taui)
``zeta_i``         damping gains (zeta)
``alpha_i``        virtual controls (u4.1)
``psi, psibar``    the uncancelled last-step term (psi) and ``psi = psibar^T z``
``kappa``          the final gain (u4.2): ``ubar = -kappa z_n`` (Thm 1), ``+kappa z_n`` (Thm 2)
=================  ===========================================================

The design constants ``k_i, lambda, delta, epsilon_psi`` and the entries of
``Gamma`` stay *symbols*: the derivation is done once per system and a
student can change any gain through python-control ``params`` without
re-deriving.

Factorizations (W_i, psibar). ``f(x) = g(x)^T x`` comes from Hadamard's
lemma, ``g_j = int_0^1 df/dx_j(t x) dt``: exact, monomial by monomial, for
polynomial ``f``; for other smooth ``f`` (``sin x``...) the integral is
approximated by Gauss-Legendre quadrature with ``quad_nodes`` nodes (error
below 1e-15 for ``|x t| < 3`` with 8 nodes). Then ``x = M z`` with ``M`` unit
lower triangular (``x_i = z_i + alpha_{i-1}``, itself factorized), so
``f = (M^T g)^T z``. The choice is not unique for ``n >= 2``; every valid one
keeps the proof, but ``kappa`` and the trajectories depend on it.

Erratum (see ERRATA.md): the printed (psi) has ``d alpha_{n-1}/d theta_hat
tau_n``; the Lyapunov argument needs ``d alpha_{n-1}/d theta_hat Gamma
tau_n`` because ``theta_hat' = Gamma tau_n``. This module uses the latter.
"""

from __future__ import annotations

import math
import time

import numpy as np
import sympy as sp

from .systems import StrictFeedback

__all__ = ["BacksteppingDesign", "derive", "hadamard", "codegen"]


def _gauss_legendre_01(m: int):
    nodes, weights = np.polynomial.legendre.leggauss(m)
    return (nodes + 1) / 2, weights / 2


def hadamard(f: sp.Expr, xs, quad_nodes: int = 8) -> list[sp.Expr]:
    """``g`` with ``f = sum_j g_j x_j`` for ``f`` vanishing at ``x = 0``.

    Exact for polynomials in ``xs`` (coefficients may hold any other
    symbols); Gauss-Legendre quadrature of Hadamard's integral otherwise.

    Examples
    --------
    >>> import sympy as sp
    >>> x, y = sp.symbols("x y")
    >>> hadamard(x**2 + 3*x*y, [x, y])
    [x + 3*y/2, 3*x/2]
    """
    xs = list(xs)
    f = sp.sympify(f)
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
        return [sp.expand(gj) if gj.is_polynomial(*xs) else gj for gj in g]
    nodes, weights = _gauss_legendre_01(quad_nodes)
    g = []
    for xj in xs:
        d = sp.diff(f, xj)
        terms = [
            sp.Float(wk) * d.xreplace({x: sp.Float(tk) * x for x in xs})
            for tk, wk in zip(nodes, weights)
        ]
        g.append(sp.Add(*terms))
    return g


_LAZY = ("z", "alpha", "w", "W", "tau", "zeta", "M", "psi", "psibar", "kappa0")


class BacksteppingDesign:
    """All symbolic quantities of Section IV for one system.

    Built by :func:`derive`. Lists are indexed from 0 for step 1; every
    expression is in the states ``x``, ``theta_hat``, ``mu``, the entries of
    ``Gamma`` and (when left symbolic) ``k``, ``lam``, ``delta``, ``eps_psi``.
    Attributes (sympy, converted on first access): ``z``, ``alpha``, ``w``,
    ``W``, ``tau``, ``zeta``, ``M`` (``x = M z``), ``psi``, ``psibar``,
    ``kappa``.
    """

    def __init__(self, system, theta_hat, mu, k, lam, delta, eps_psi, Gamma, alg, raw,
                 polynomial):
        self.system, self.theta_hat, self.mu = system, theta_hat, mu
        self.k, self.lam, self.delta, self.eps_psi, self.Gamma = k, lam, delta, eps_psi, Gamma
        self._alg, self._raw, self.polynomial = alg, raw, polynomial
        self._expr: dict = {}
        self.derive_seconds = 0.0
        self.codegen_seconds = 0.0
        self._numeric = None

    def __getattr__(self, name):
        if name in _LAZY or name == "kappa":
            return self._get(name)
        raise AttributeError(name)

    def _get(self, name):
        if name not in self._expr:
            if name == "kappa":
                psibar = self._get("psibar")
                self._expr[name] = self._get("kappa0") + sp.Rational(1, 2) * self.eps_psi * sum(
                    e**2 for e in psibar)
            else:
                self._expr[name] = _convert(self._alg.to_expr, self._raw[name], _KINDS[name])
        return self._expr[name]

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
        """Number of polynomial terms (or expression operations) of psibar and kappa."""
        raw = [self._raw["kappa0"], *self._raw["psibar"]]
        if self.polynomial:
            return sum(len(e) for e in raw if hasattr(e, "terms"))
        return sum(sp.count_ops(e) for e in raw)

    def latex(self, name: str, i: int | None = None) -> str:
        """LaTeX of a derived quantity, e.g. ``latex("alpha", 1)`` for alpha_1.

        ``name`` is one of ``z, alpha, w, W, tau, zeta, psi, psibar, kappa``;
        ``i`` is the paper's 1-based step index for the indexed ones.
        """
        value = self._get(name)
        label = {"alpha": r"\alpha", "zeta": r"\zeta", "tau": r"\tau", "psi": r"\psi",
                 "psibar": r"\bar\psi", "kappa": r"\kappa"}.get(name, name)
        if isinstance(value, list):
            if i is None:
                raise ValueError(f"{name} is indexed: give i = 1..{len(value)}")
            value = value[i - 1]
            label = f"{label}_{{{i}}}"
        names = {self.mu: r"\mu"}
        for sym, tex in ((self.lam, r"\lambda"), (self.delta, r"\delta"),
                         (self.eps_psi, r"\epsilon_{\psi}")):
            if isinstance(sym, sp.Symbol):
                names[sym] = tex
        for j, th in enumerate(self.theta_hat):
            names[th] = rf"\hat{{\theta}}_{{{j + 1}}}"
        for (i_, j_), g in np.ndenumerate(np.array(self.Gamma.tolist(), dtype=object)):
            names[g] = rf"\Gamma_{{{i_ + 1}{j_ + 1}}}"
        return f"{label} = {sp.latex(value, symbol_names=names)}"

    def numeric(self):
        """The generated numeric evaluator (built on first use)."""
        if self._numeric is None:
            t0 = time.perf_counter()
            self._numeric = _NumericDesign(self)
            self.codegen_seconds = time.perf_counter() - t0
        return self._numeric


_KINDS = {"z": "scalars", "alpha": "scalars", "zeta": "scalars", "w": "vectors",
          "tau": "vectors", "W": "matrices", "M": "matrix", "psi": "scalar",
          "kappa0": "scalar", "psibar": "vector"}


def _convert(E, raw, kind):
    if kind == "scalar":
        return E(raw)
    if kind == "scalars":
        return [E(e) for e in raw]
    if kind == "vector":
        return sp.Matrix([E(e) for e in raw])
    if kind == "vectors":
        return [sp.Matrix([E(e) for e in v]) for v in raw]
    if kind == "matrix":
        return sp.Matrix([[E(e) for e in row] for row in raw])
    return [sp.Matrix([[E(e) for e in row] for row in m]) for m in raw]


class _ExprAlgebra:
    """sympy expressions: works for any smooth regressor."""

    def __init__(self, quad_nodes):
        self.quad_nodes = quad_nodes

    def var(self, s):
        return s

    def const(self, r):
        return sp.sympify(r)

    def diff(self, e, s):
        return sp.diff(e, s)

    def hadamard(self, e, xs):
        return hadamard(e, xs, self.quad_nodes)

    def to_expr(self, e):
        return sp.sympify(e)


class _PolyAlgebra:
    """Sparse polynomials over QQ (``sympy.ring``): the fast path for polynomial regressors.

    Every quantity of the design is a polynomial in x, theta_hat, mu, Gamma
    (and in the constants when they are symbolic, with ``1/eps_psi`` as its own
    generator), so the recursion never leaves the ring.
    """

    def __init__(self, symbols, eps_inv=None, eps=None):
        self.R, *gens = sp.ring(list(symbols), sp.QQ)
        self.gen = dict(zip(symbols, gens))
        self.index = {s: i for i, s in enumerate(symbols)}
        self.eps_inv, self.eps = eps_inv, eps

    def var(self, s):
        return self.gen[s]

    def const(self, r):
        return self.R(sp.Rational(r))

    def diff(self, e, s):
        return e.diff(self.gen[s])

    def hadamard(self, e, xs):
        idx = [self.index[x] for x in xs]
        acc = [{} for _ in xs]
        for monom, coeff in e.terms():
            d = sum(monom[i] for i in idx)
            if d == 0:
                raise ValueError("cannot factor a term that does not vanish at x = 0")
            for j, i in enumerate(idx):
                if monom[i]:
                    m = list(monom)
                    m[i] -= 1
                    m = tuple(m)
                    acc[j][m] = acc[j].get(m, 0) + coeff * monom[i] / d
        return [self.R({m: c for m, c in a.items() if c}) for a in acc]

    def to_expr(self, e):
        ex = e.as_expr()
        if self.eps_inv is not None:
            ex = ex.xreplace({self.eps_inv: 1 / self.eps})
        return ex


def _exact(value, name):
    if isinstance(value, sp.Basic):
        return value
    v = float(value)
    if not np.isfinite(v):
        raise ValueError(f"{name}={value} must be finite")
    return sp.Rational(repr(v))


def derive(system: StrictFeedback, k=None, lam=None, delta=None, eps_psi=None,
           quad_nodes: int = 8, printed_psi: bool = False) -> BacksteppingDesign:
    """Derive the recursive design of Section IV for ``system`` (cached).

    Parameters
    ----------
    system : StrictFeedback
    k, lam, delta, eps_psi : optional
        Design constants. Left as ``None`` they stay symbols (for display);
        given as numbers they enter exactly (as rationals), which keeps the
        expressions small (the controllers do this). ``Gamma`` always stays
        symbolic.
    quad_nodes : int
        Gauss-Legendre nodes for non-polynomial factorizations.
    printed_psi : bool
        Use (psi) exactly as printed, without ``Gamma`` in its tuning term
        (erratum 1 of ERRATA.md), to compare with the corrected design.

    Examples
    --------
    >>> from adaptivebook.systems import wingrock_system
    >>> d = derive(wingrock_system())
    >>> d.alpha[0]
    -delta*x1 - k1*x1 - lam*x1 - x1/(2*eps_psi)
    >>> derive(wingrock_system(), k=[1, 1], lam=0.6, delta=0.6, eps_psi=1).alpha[0]
    -27*x1/10
    """
    n, q = system.n, system.q
    numeric = k is not None
    if numeric:
        kv = tuple(_exact(v, f"k[{i}]") for i, v in enumerate(np.broadcast_to(
            np.asarray(k, dtype=object), (n,))))
        key = ("design", quad_nodes, kv, _exact(lam, "lam"), _exact(delta, "delta"),
               _exact(eps_psi, "eps_psi"))
    else:
        key = ("design", quad_nodes)
    key = key + (bool(printed_psi),)
    if key in system._design_cache:
        return system._design_cache[key]
    t0 = time.perf_counter()
    xs = list(system.states)
    th_s = list(sp.symbols(f"theta_hat1:{q + 1}", real=True))
    mu_s = sp.Symbol("mu", positive=True)
    g_s = {}
    for i in range(q):
        for j in range(i, q):
            g_s[i, j] = g_s[j, i] = sp.Symbol(f"Gamma{i + 1}{j + 1}", real=True)
    g_list = [g_s[i, j] for i in range(q) for j in range(i, q)]
    eps_sym = sp.Symbol("eps_psi", positive=True)
    if numeric:
        k_s = list(key[2])
        lam_s, delta_s, eps_s = key[3], key[4], key[5]
        if eps_s <= 0:
            raise ValueError(f"eps_psi={eps_s} must be > 0 (the Young weight in (40))")
        extra = []
    else:
        k_s = list(sp.symbols(f"k1:{n + 1}", positive=True))
        lam_s = sp.Symbol("lam", nonnegative=True)
        delta_s = sp.Symbol("delta", nonnegative=True)
        eps_s = eps_sym
        extra = k_s + [lam_s, delta_s, eps_s]
    polynomial = all(sp.sympify(e).is_polynomial(*xs) for e in system.phi)
    if polynomial:
        eps_inv = sp.Symbol("eps_psi_inv", positive=True)
        alg = _PolyAlgebra(xs + th_s + [mu_s] + g_list + extra + ([] if numeric else [eps_inv]),
                           eps_inv=None if numeric else eps_inv, eps=eps_sym)
    else:
        alg = _ExprAlgebra(quad_nodes)
    V = alg.var
    C = alg.const
    x = [V(s) for s in xs]
    th = [V(s) for s in th_s]
    mu = V(mu_s)
    G = [[V(g_s[i, j]) for j in range(q)] for i in range(q)]
    if numeric:
        kk = [C(v) for v in k_s]
        lam_, delta_, ieps = C(lam_s), C(delta_s), C(1 / eps_s)
    else:
        kk = [V(s) for s in k_s]
        lam_, delta_ = V(lam_s), V(delta_s)
        ieps = V(eps_inv) if polynomial else 1 / eps_s
    half = C(sp.Rational(1, 2))
    zero = C(0)
    phi = [[_to_alg(alg, system.phi[i, c]) for c in range(q)] for i in range(n)]

    def dot(a, b):
        return sum((ai * bi for ai, bi in zip(a, b)), zero)

    def matvec(A, v):
        return [dot(row, v) for row in A]

    alpha_prev = zero
    alphas, zs, ws, Ws, taus, zetas = [], [], [], [], [], []
    tau = [zero] * q
    M = [[zero] * n for _ in range(n)]
    psi = psibar = kappa0 = None
    for i in range(n):  # step i+1 of the paper
        z_i = x[i] - alpha_prev
        zs.append(z_i)
        # x_1..i = M z_1..i: row i is [A^T M_(i-1), 1] with alpha_(i-1) = A^T x_1..i-1
        M[i][i] = C(1)
        if i > 0:
            A = alg.hadamard(alpha_prev, xs[:i])
            for j in range(i):
                M[i][j] = sum((A[m] * M[m][j] for m in range(j, i)), zero)
        dA_dx = [alg.diff(alpha_prev, xs[j]) for j in range(i)] if i else []
        w_i = [phi[i][c] - sum((dA_dx[j] * phi[j][c] for j in range(i)), zero)
               for c in range(q)]
        Gx = [alg.hadamard(w_i[c], xs[: i + 1]) for c in range(q)]  # Gx[c][j]
        # W_i[j][c] = sum_m M[m][j] Gx[c][m]  (W_i = M^T Gx, i x q)
        W_i = [[sum((M[m][j] * Gx[c][m] for m in range(j, i + 1)), zero) for c in range(q)]
               for j in range(i + 1)]
        tau = [tau[c] + mu * mu * z_i * w_i[c] for c in range(q)]
        fro2 = sum((e * e for row in W_i for e in row), zero)
        zeta_i = lam_ + half * (C(n - i) * delta_ + ieps + delta_ * fro2)
        ws.append(w_i)
        Ws.append(W_i)
        taus.append(list(tau))
        zetas.append(zeta_i)
        if i > 0:
            dA_dth = [alg.diff(alpha_prev, s) for s in th_s]
            dA_dmu = alg.diff(alpha_prev, mu_s)
        else:
            dA_dth, dA_dmu = [zero] * q, zero
        # sum_{j=2}^{i-1} d alpha_{j-1}/d theta_hat Gamma mu s_j w_i (0-based j = 1..i-1)
        Gw = matvec(G, w_i)
        cross = zero
        for j in range(1, i):
            dAj = [alg.diff(alphas[j - 1], s) for s in th_s]
            cross += dot(dAj, Gw) * mu * mu * zs[j]
        drift = sum((dA_dx[j] * x[j + 1] for j in range(i)), zero)
        certainty = dot(w_i, th)
        tuning = dot(dA_dth, matvec(G, tau))
        z_prev = zs[i - 1] if i > 0 else zero
        if i < n - 1:
            alpha_i = (zero - (kk[i] + zeta_i) * z_i - z_prev - certainty + tuning + cross
                       + drift + dA_dmu * lam_ * mu)
            alphas.append(alpha_i)
            alpha_prev = alpha_i
        else:
            # (psi) with the erratum: d alpha_{n-1}/d theta_hat Gamma tau_n
            if printed_psi:  # as printed: d alpha_{n-1}/d theta_hat tau_n (no Gamma)
                tuning = dot(dA_dth, tau)
            psi = z_prev + certainty - drift - tuning - dA_dmu * lam_ * mu - cross
            g = alg.hadamard(psi, xs)
            psibar = [sum((M[m][j] * g[m] for m in range(j, n)), zero) for j in range(n)]
            kappa0 = kk[n - 1] + lam_ + half * (delta_ * (fro2 + C(1)) + ieps)
    raw = {
        "z": zs, "alpha": alphas, "w": ws, "W": Ws, "tau": taus, "zeta": zetas,
        "M": M, "psi": psi, "psibar": psibar, "kappa0": kappa0,
    }
    d = BacksteppingDesign(
        system, tuple(th_s), mu_s, tuple(k_s), lam_s, delta_s, eps_s if numeric else eps_sym,
        sp.Matrix(q, q, lambda i, j: g_s[i, j]), alg, raw, polynomial,
    )
    d.derive_seconds = time.perf_counter() - t0
    system._design_cache[key] = d
    return d


def _to_alg(alg, e):
    e = sp.sympify(e)
    if isinstance(alg, _PolyAlgebra):
        return alg.R(e) if e.free_symbols else alg.const(e)
    return e


class _NumericDesign:
    """Generated numeric code that evaluates the design at one instant.

    ``evaluate(x, theta_hat, mu, consts)`` returns ``(z, kappa, tau_n)``,
    where ``consts`` holds the values of :attr:`const_symbols` (the entries of
    ``Gamma``, upper triangle, and any design constant left symbolic).

    Small designs become straight-line Python with common subexpressions
    (fastest per call); large polynomial ones (thousands of terms, e.g.
    n = 3 with quadratic regressors) are evaluated from their monomial
    tables with numpy, which needs no code generation at all.
    """

    #: above this many polynomial terms the numpy monomial evaluator is used
    LARGE = 600
    #: straight-line code for one controller step (python backend, numeric constants)
    step_fn = None

    def __init__(self, d: BacksteppingDesign):
        n, q = d.n, d.q
        self.n, self.q = n, q
        args = list(d.system.states) + list(d.theta_hat) + [d.mu]
        consts = [c for c in list(d.k) + [d.lam, d.delta, d.eps_psi] if isinstance(c, sp.Symbol)]
        consts += d.gamma_symbols()
        self.const_symbols = consts
        if isinstance(d.eps_psi, sp.Symbol):
            self._eps_index = consts.index(d.eps_psi)
            self._eps = None
        else:
            self._eps_index, self._eps = None, float(d.eps_psi)
        raw = d._raw
        outs = list(raw["z"]) + [raw["kappa0"]] + list(raw["psibar"]) + list(raw["tau"][-1])
        self.backend = "python"
        if d.polynomial and isinstance(d.k[0], sp.Basic) and not isinstance(d.k[0], sp.Symbol) \
                and sum(len(e) for e in outs) > self.LARGE:
            self.backend = "numpy"
            self._tables = _monomial_tables(d._alg, outs, args + consts)
            self.fn = self._eval_tables
        else:
            exprs = [d._alg.to_expr(e) for e in outs]
            groups = [list(d.system.states), list(d.theta_hat), d.mu, consts]
            self.fn = codegen(exprs, groups, name="design_eval")
            if not isinstance(d.k[0], sp.Symbol):
                # one call for a whole controller step: z_n, kappa, mu^2 sum k_i z_i^2,
                # Gamma tau_n (theta_hat')
                z = [d._alg.to_expr(e) for e in raw["z"]]
                ks2 = d.mu**2 * sum(k * zi**2 for k, zi in zip(d.k, z))
                dtheta = list(d.Gamma * sp.Matrix(exprs[2 * n + 1:]))
                self.step_fn = codegen([z[-1], d.kappa, ks2, *dtheta], groups, name="design_step")

    def _eval_tables(self, x, th, mu, c):
        v = np.concatenate([np.asarray(x, float), np.asarray(th, float), [mu],
                            np.asarray(c, float)])
        E, coef, out_idx, n_out, maxdeg = self._tables
        powers = v[:, None] ** np.arange(maxdeg + 1)[None, :]
        mono = np.prod(powers[np.arange(v.size)[None, :], E], axis=1)
        return np.bincount(out_idx, weights=coef * mono, minlength=n_out)

    def evaluate_many(self, X, TH, MU, consts):
        """:meth:`evaluate` on many samples: ``X`` (n, T), ``TH`` (q, T), ``MU`` (T,)."""
        n, q = self.n, self.q
        T = MU.size
        if self.backend == "python":
            out = [np.broadcast_to(np.asarray(v, float), (T,))
                   for v in self.fn.vectorized(list(X), list(TH), MU, consts)]
        else:
            out = list(np.array([self.fn(X[:, j], TH[:, j], MU[j], consts)
                                 for j in range(T)]).T)
        eps = self._eps if self._eps is not None else consts[self._eps_index]
        psibar = out[n + 1 : 2 * n + 1]
        kappa = out[n] + 0.5 * eps * sum(p * p for p in psibar)
        return np.array(out[:n]), kappa, np.array(out[2 * n + 1 : 2 * n + 1 + q])

    def evaluate(self, x, theta_hat, mu, consts):
        out = self.fn(x, theta_hat, mu, consts)
        n, q = self.n, self.q
        eps = self._eps if self._eps is not None else consts[self._eps_index]
        psibar = out[n + 1 : 2 * n + 1]
        kappa = out[n] + 0.5 * eps * sum(p * p for p in psibar)
        return out[:n], kappa, out[2 * n + 1 : 2 * n + 1 + q]


def _monomial_tables(alg, polys, symbols):
    """Exponent matrix, coefficients and output index of ring polynomials."""
    ring_syms = list(alg.R.symbols)
    col = [symbols.index(s) for s in ring_syms]
    rows, coefs, idx = [], [], []
    for k, p in enumerate(polys):
        for monom, c in p.terms():
            e = [0] * len(symbols)
            for j, m in enumerate(monom):
                e[col[j]] = m
            rows.append(e)
            coefs.append(float(c))
            idx.append(k)
    E = np.array(rows, dtype=np.intp).reshape(-1, len(symbols))
    return E, np.array(coefs), np.array(idx, dtype=np.intp), len(polys), int(E.max(initial=0))


def _printer_class():
    from sympy.printing.pycode import PythonCodePrinter

    class FlatPrinter(PythonCodePrinter):
        """Prints long sums as ``sum((...))``: flat code the compiler can take."""

        def _print_Add(self, expr, order=None):
            terms = expr.args
            if len(terms) <= 40:
                return super()._print_Add(expr, order)
            return "sum((" + ", ".join(self._print(t) for t in terms) + ",))"

    return FlatPrinter


def _FlatPrinter(settings):
    return _printer_class()(settings)


def codegen(outputs, groups, name: str = "generated"):
    """Compile expressions into a fast straight-line Python function.

    ``groups`` lists the function's arguments: a sequence of symbols becomes
    one argument unpacked from a sequence, a single symbol a scalar argument.
    Common subexpressions are named ``_cN`` and the arguments ``_aG_J``,
    never ``xN``, which avoids the sympy 1.14 ``lambdify(cse=True)`` name
    collision with states called x0, x1...

    Examples
    --------
    >>> import sympy as sp
    >>> x0, x1, m = sp.symbols("x0 x1 m")
    >>> f = codegen([x0 * x1 + m, (x0 * x1) ** 2], [[x0, x1], m])
    >>> f([2.0, 3.0], 1.0)
    [7.0, 36.0]
    """
    safe, header, params = {}, [], []
    for g, group in enumerate(groups):
        if isinstance(group, sp.Symbol):
            safe[group] = sp.Symbol(f"_a{g}")
            params.append(f"_a{g}")
            continue
        names = []
        for j, sym in enumerate(group):
            safe[sym] = sp.Symbol(f"_a{g}_{j}")
            names.append(f"_a{g}_{j}")
        params.append(f"_g{g}")
        if names:
            header.append(f"    {', '.join(names)}, = _g{g}")
    exprs = [_float_coefficients(sp.sympify(e).xreplace(safe)) for e in outputs]
    repl, reduced = sp.cse(exprs, symbols=sp.numbered_symbols("_c"), optimizations="basic")
    printer = _FlatPrinter({"fully_qualified_modules": False, "standard": "python3"})
    lines = [f"def {name}({', '.join(params)}):"] + header
    for sym, e in repl:
        lines.append(f"    {sym} = {printer.doprint(e)}")
    lines.append("    return [" + ", ".join(printer.doprint(e) for e in reduced) + "]")
    src = "\n".join(lines)
    code = compile(src, f"<adaptivebook generated {name}>", "exec")
    namespace: dict = {k: getattr(math, k) for k in dir(math) if not k.startswith("_")}
    exec(code, namespace)
    fn = namespace[name]
    # the same code on numpy arrays: one call evaluates many samples
    vec_ns: dict = {k: getattr(np, k) for k in dir(math)
                    if hasattr(np, k) and not k.startswith("_")}
    vec_ns["sum"] = _array_sum
    exec(code, vec_ns)
    fn.vectorized = vec_ns[name]
    fn.source = src
    return fn


def _float_coefficients(e):
    """Exact rationals (huge ones come from float constants) as float literals.

    ``Rational(repr(0.5413683636879225))`` has a 16-digit denominator and its
    powers in ``kappa`` reach hundreds of digits, beyond what a float division
    of the printed integers can take.
    """
    big = {r: sp.Float(r, 17) for r in e.atoms(sp.Rational)
           if r.q != 1 or abs(r.p) > 2**53}
    return e.xreplace(big) if big else e


def _array_sum(terms):
    out = 0
    for t in terms:
        out = out + t
    return out
