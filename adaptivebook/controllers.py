"""The paper's controllers as ``control.NonlinearIOSystem`` objects.

=====================  ==================================================  =========
factory                law                                                 paper
=====================  ==================================================  =========
theorem1_controller    ``u = rho_hat ubar``, ``ubar = -kappa z_n``         Theorem 1
theorem2_controller    ``u = N(xi) ubar``, ``ubar = kappa z_n``            Theorem 2
asymptotic_controller  Theorem 1 with ``lambda = 0`` (Chen & Astolfi)      Remark 5
example_a_controller   ``u = -(k+lam) x - a_hat x^2``                      (u3.1)
example_b_controller   ... ``- delta/2 (x^3 + x)``                         (u)
example_c_controller   ``u = N(xi) ubar``, ``ubar = (k+lam+kappa) x``      (u3.3)
=====================  ==================================================  =========

Every controller reads the plant's states by name (``x1, x2, ...``, or ``x``)
and outputs ``u`` together with signals a teacher plots: ``s_i = e^(lam t)
z_i``, ``z_i``, ``kappa``, ``mu``, ``V_s = |s|^2 / 2`` (the part of ``V`` the
controller knows: the rest needs the unknown ``ell_theta``, ``ell_b``) and
``N`` (Nussbaum gain). Its states are
the estimates ``theta_hat1..q`` and ``rho_hat`` (Theorem 1) or ``xi``
(Theorem 2). Constants that can change without re-deriving -- ``Gamma``,
``gamma_rho``, the initial estimates -- are python-control ``params`` named
``ctrl_...`` (the prefix is an argument) so that they never collide with a
plant's in an interconnection.
"""

from __future__ import annotations

import math

import control as ct
import numpy as np

from .design import derive
from .nussbaum import NussbaumFunction, sin_exp
from .systems import StrictFeedback, scalar_system

__all__ = [
    "theorem1_controller",
    "theorem2_controller",
    "asymptotic_controller",
    "example_a_controller",
    "example_b_controller",
    "example_c_controller",
    "controller_info",
    "initial_state",
    "dissipation_rates",
]


# ----------------------------------------------------------------------------- validation
def _positive(value, name: str, why: str) -> float:
    v = _finite(value, name)
    if not v > 0:
        raise ValueError(f"{name}={value} must be > 0 ({why})")
    return v


def _finite(value, name: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a real number, got {value!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"{name}={value} must be finite")
    return v


def _check_lam(lam, allow_zero: bool) -> float:
    v = _finite(lam, "lam")
    if v < 0:
        raise ValueError(f"lam={lam} must be >= 0: lambda is the decay rate of e^(-lambda t)")
    if v == 0 and not allow_zero:
        raise ValueError(
            "lam=0 gives no exponential scaling (s_i = e^(lambda t) z_i needs lambda > 0 in "
            "Theorems 1 and 2); use asymptotic_controller for the lambda = 0 baseline"
        )
    return v


def _check_gains(k, n: int) -> list[float]:
    arr = np.atleast_1d(np.asarray(k, dtype=float))
    if arr.size == 1:
        arr = np.full(n, arr[0])
    if arr.size != n:
        raise ValueError(f"k must have n = {n} entries (one gain per step), got {arr.size}")
    for i, v in enumerate(arr):
        if not math.isfinite(v) or v <= 0:
            raise ValueError(
                f"k[{i}] = k_{i + 1} = {v} must be > 0 and finite (Theorems 1-2 need k_i > 0)")
    return arr.tolist()


def _check_delta(delta) -> float:
    v = _finite(delta, "delta")
    if v < 0:
        raise ValueError(
            f"delta={delta} must be >= 0: it is the known radius of the variation of theta(t) "
            "(Assumption 1)"
        )
    return v


def _check_gamma_matrix(Gamma, q: int, name: str = "Gamma") -> np.ndarray:
    G = np.asarray(Gamma, dtype=float)
    if not np.all(np.isfinite(G)):
        raise ValueError(f"{name} must be finite")
    if G.ndim == 0:
        G = G * np.eye(q)
    elif G.ndim == 1:
        if G.size != q:
            raise ValueError(f"{name} as a vector must have q = {q} entries (the diagonal)")
        G = np.diag(G)
    if G.shape != (q, q):
        raise ValueError(f"{name} must be a scalar or a {q}x{q} matrix, got shape {G.shape}")
    if not np.all(np.isfinite(G)):
        raise ValueError(f"{name} must be finite")
    if not np.allclose(G, G.T, rtol=0, atol=1e-12 * max(1.0, np.abs(G).max())):
        raise ValueError(f"{name} must be symmetric (Gamma = Gamma^T > 0 in (adaptive4.1))")
    if np.linalg.eigvalsh(G).min() <= 0:
        raise ValueError(f"{name} must be positive definite (Gamma = Gamma^T > 0 in (adaptive4.1))")
    return G


def _check_vector(value, size: int, name: str) -> np.ndarray:
    arr = np.atleast_1d(np.asarray(value, dtype=float)).ravel()
    if arr.size == 1 and size > 1:
        arr = np.full(size, arr[0])
    if arr.size != size:
        raise ValueError(f"{name} must have {size} entries, got {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    return arr


#: xi' >= 0 from xi(0) >= 0 keeps xi >= 0; a solver's round-off below 0 by less than
#: this is read as 0, anything more negative is an error (Definition 1: N on [0, inf))
XI_ROUND_OFF = 1e-12


def _round_off_to_zero(xi: float) -> float:
    return 0.0 if -XI_ROUND_OFF < xi < 0.0 else xi


# ----------------------------------------------------------------------------- backstepping
class _Backstepping:
    """Shared numeric core of Theorems 1 and 2 for one system and set of constants."""

    def __init__(self, system: StrictFeedback, kind: str, lam: float, delta: float, k, eps_psi,
                 prefix: str, direction: int = 0, nussbaum: NussbaumFunction | None = None,
                 printed_psi: bool = False):
        self.system, self.kind, self.prefix = system, kind, prefix
        self.lam, self.delta, self.k, self.eps_psi = lam, delta, k, eps_psi
        self.direction, self.nussbaum = direction, nussbaum
        self.design = derive(system, k=k, lam=lam, delta=delta, eps_psi=eps_psi,
                             printed_psi=printed_psi)
        self.numeric = self.design.numeric()
        self.n, self.q = system.n, system.q
        self._pkey = None
        self._last = (None, None, None, None, None)

    # params ---------------------------------------------------------------
    def parse(self, params: dict):
        p = self.prefix
        key = (id(params), id(params.get(p + "Gamma")), id(params.get(p + "gamma_rho")))
        if key == self._pkey:
            return self._pvals
        G = _check_gamma_matrix(params[p + "Gamma"], self.q, p + "Gamma")
        consts = [G[i, j] for i in range(self.q) for j in range(i, self.q)]
        gamma_rho = _positive(params.get(p + "gamma_rho", 1.0), p + "gamma_rho",
                              "adaptation gain of (adaptive4.2)")
        self._pvals = (G, consts, gamma_rho)
        self._G_rows = G.tolist()
        self._pkey = key
        return self._pvals

    # evaluation -------------------------------------------------------------
    def evaluate(self, t, xc, x, params):
        """All signals at one instant: a dict, cached for the latest call."""
        G, consts, gamma_rho = self.parse(params)
        if self._last[0] == t and self._last[4] == self._pkey and np.array_equal(
                self._last[1], xc) and np.array_equal(self._last[2], x):
            return self._last[3]
        q = self.q
        mu = math.exp(self.lam * t)
        z, kappa, tau = self.numeric.evaluate(x, xc[:q], mu, consts)
        u, d_last, N = self._law(kappa, z[-1], mu * mu, xc[q], gamma_rho, self._N)
        out = {"z": z, "mu": mu, "kappa": kappa, "u": u,
               "dxc": np.append(G @ np.asarray(tau, dtype=float), d_last),
               "extra": [xc[q]] if self.kind == "theorem1" else [xc[q], N]}
        self._last = (t, np.array(xc, dtype=float), np.array(x, dtype=float), out, self._pkey)
        return out

    def step(self, t, xc, x, params):
        """``(u, dxc, sum k_i s_i^2, xi', N)`` in one pass: the same equations as
        :meth:`evaluate`, without its bookkeeping (the simulator's fast path)."""
        G, consts, gamma_rho = self.parse(params)
        q, n = self.q, self.n
        mu = math.exp(self.lam * t)
        mu2 = mu * mu
        if self.numeric.step_fn is not None:
            zn, kappa, ks2, *dxc = self.numeric.step_fn(x, xc[:q], mu, consts)
        else:
            z, kappa, tau = self.numeric.evaluate(x, xc[:q], mu, consts)
            zn = z[n - 1]
            dxc = [sum(g * t_ for g, t_ in zip(row, tau)) for row in self._G_rows]
            ks2 = mu2 * sum(k * zi * zi for k, zi in zip(self.k, z))
        u, d_last, N = self._law(kappa, zn, mu2, xc[q], gamma_rho, self._N)
        dxc.append(d_last)
        return u, dxc, ks2, (d_last if self.kind == "theorem2" else 0.0), N

    def _law(self, kappa, zn, mu2, last, gamma_rho, N_of):
        """The last step, on floats or arrays: ``(u, last state's derivative, N)``.

        Theorem 1: ``ubar = -kappa z_n``, ``u = rho_hat ubar``,
        ``rho_hat' = -gamma_rho sgn(b) mu s_n ubar`` (adaptive4.2).
        Theorem 2: ``ubar = kappa z_n``, ``u = N(xi) ubar``, ``xi' = mu s_n ubar`` (u5.1).
        """
        if self.kind == "theorem1":
            ubar = -kappa * zn
            return last * ubar, -gamma_rho * self.direction * mu2 * zn * ubar, 0.0
        ubar = kappa * zn
        N = N_of(last)
        return N * ubar, mu2 * zn * ubar, N

    def _N(self, xi):
        return self.nussbaum(_round_off_to_zero(xi))

    def _N_many(self, xi):
        return self.nussbaum.many(np.where((xi < 0.0) & (xi > -XI_ROUND_OFF), 0.0, xi))

    def outputs_many(self, T, XC, X, params):
        """:meth:`outfcn` on many samples at once: ``XC`` (nstates, len(T)), ``X`` (n, len(T))."""
        G, consts, gamma_rho = self.parse(params)
        q = self.q
        MU = np.exp(self.lam * np.asarray(T, float))
        Z, kappa, _ = self.numeric.evaluate_many(X, XC[:q], MU, consts)
        u, _, N = self._law(kappa, Z[-1], MU * MU, XC[q], gamma_rho, self._N_many)
        extra = [XC[q]] if self.kind == "theorem1" else [XC[q], N]
        S = MU * Z
        return np.vstack([u, S, Z, kappa, MU, 0.5 * np.sum(S * S, axis=0), *extra])

    def updfcn(self, t, xc, x, params):
        """Estimator dynamics: theta_hat' = Gamma tau_n and rho_hat' (adaptive4.2) or xi'."""
        return self.evaluate(t, xc, x, params)["dxc"]

    def outfcn(self, t, xc, x, params):
        """Outputs: u, s_1..s_n, z_1..z_n, kappa, mu, V_s = |s|^2/2, and rho_hat or (xi, N)."""
        out = self.evaluate(t, xc, x, params)
        z = np.asarray(out["z"], dtype=float)
        s = out["mu"] * z
        return np.concatenate([[out["u"]], s, z, [out["kappa"], out["mu"], 0.5 * s @ s],
                               out["extra"]])


def _make_backstepping_sys(core: _Backstepping, params: dict, name: str) -> ct.NonlinearIOSystem:
    n, q = core.n, core.q
    states = [f"theta_hat{j + 1}" for j in range(q)]
    states.append("rho_hat" if core.kind == "theorem1" else "xi")
    extra = ["rho_hat"] if core.kind == "theorem1" else ["xi", "N"]
    outputs = (["u"] + [f"s{i + 1}" for i in range(n)] + [f"z{i + 1}" for i in range(n)]
               + ["kappa", "mu", "V_s"] + extra)
    sys = ct.nlsys(core.updfcn, core.outfcn, inputs=core.system.state_names, outputs=outputs,
                   states=states, name=name, params=params)
    sys._adaptivebook = {"role": "controller", "core": core, "kind": core.kind}
    return sys


def _check_design(system, lam, delta, k, eps_psi, Gamma, allow_zero: bool):
    """The checks Theorems 1 and 2 share: lambda, delta, k_i, epsilon_psi, Gamma."""
    return (_check_lam(lam, allow_zero=allow_zero), _check_gains(k, system.n),
            _check_delta(delta),
            _positive(eps_psi, "eps_psi", "Young weight epsilon_psi in (u4.2)"),
            _check_gamma_matrix(Gamma, system.q))


def theorem1_controller(system: StrictFeedback, lam: float, delta: float, k, Gamma,
                        rho_hat0: float, eps_psi: float = 1.0, gamma_rho: float = 1.0,
                        theta_hat0=0.0, direction: int | None = None, name: str = "ctrl",
                        prefix: str = "ctrl_", printed_psi: bool = False,
                        _allow_lambda_zero: bool = False):
    """Theorem 1: known control direction, adaptive estimate ``rho_hat`` of ``1/ell_b``.

    Parameters
    ----------
    system : StrictFeedback
        The system class (1) the design is derived for.
    lam : float
        ``lambda > 0``: the states decay at least like ``e^(-lambda t)``.
    delta : float
        Known radius of the variation of ``theta(t)`` (Assumption 1).
    k : float or sequence of float
        ``k_1..k_n > 0``.
    Gamma : float, vector or matrix
        Adaptation gain, symmetric positive definite (a param).
    rho_hat0 : float
        ``rho_hat(0)``; its sign must be the control direction sgn(b).
    eps_psi : float
        Young weight ``epsilon_psi > 0`` in (u4.2) and (40); the paper does not state it.
    gamma_rho : float
        Adaptation gain of (adaptive4.2) (a param); the paper does not state it.
    theta_hat0 : float or sequence
        ``theta_hat(0)`` (a param).
    direction : {+1, -1}, optional
        The known control direction sgn(b); defaults to sgn(rho_hat0).
    name, prefix : str
        System name and the prefix of its params.
    printed_psi : bool
        Build (psi) as printed, without ``Gamma`` (erratum 1), for comparison only.

    Returns
    -------
    control.NonlinearIOSystem

    Examples
    --------
    >>> import adaptivebook as ab
    >>> ctrl = ab.theorem1_controller(ab.wingrock_system(), lam=0.6, delta=0.6, k=[1, 1],
    ...                               Gamma=1e-3, rho_hat0=-0.3)
    >>> ctrl.input_labels, ctrl.output_labels[:3]
    (['x1', 'x2'], ['u', 's1', 's2'])
    """
    lam, kk, delta, eps_psi, G = _check_design(system, lam, delta, k, eps_psi, Gamma,
                                               allow_zero=_allow_lambda_zero)
    q = system.q
    gamma_rho = _positive(gamma_rho, "gamma_rho", "adaptation gain of (adaptive4.2)")
    rho0 = _finite(rho_hat0, "rho_hat0")
    if rho0 == 0:
        raise ValueError("rho_hat0 must be nonzero with the sign of b (Theorem 1: "
                         "rho_hat(0) > 0 for b > 0, rho_hat(0) < 0 for b < 0)")
    if direction is None:
        direction = int(np.sign(rho0))
    if direction not in (1, -1):
        raise ValueError(f"direction={direction} must be +1 or -1 (the known sgn(b), Assumption 2)")
    if np.sign(rho0) != direction:
        raise ValueError(
            f"rho_hat0={rho0} has the wrong sign for direction={direction}: Theorem 1 needs "
            "sgn(rho_hat(0)) = sgn(b) so that Delta_b rho_hat >= 0 (Assumption 2)"
        )
    th0 = _check_vector(theta_hat0, q, "theta_hat0")
    core = _Backstepping(system, "theorem1", lam, delta, kk, eps_psi, prefix, direction=direction,
                         printed_psi=printed_psi)
    params = {prefix + "Gamma": G, prefix + "gamma_rho": gamma_rho,
              prefix + "theta_hat0": th0, prefix + "rho_hat0": rho0}
    return _make_backstepping_sys(core, params, name)


def asymptotic_controller(system: StrictFeedback, delta: float, k, Gamma, rho_hat0: float,
                          eps_psi: float = 1.0, gamma_rho: float = 1.0, theta_hat0=0.0,
                          direction: int | None = None, name: str = "ctrl",
                          prefix: str = "ctrl_"):
    """Controller 1 of Section V: Theorem 1 with ``lambda = 0``.

    The paper's remark after Theorem 1 states that with ``lambda = 0`` it is
    the congelation-of-variables controller of Chen & Astolfi (asymptotic,
    not exponential). Parameters as in :func:`theorem1_controller`.

    Examples
    --------
    >>> import adaptivebook as ab
    >>> ctrl = ab.asymptotic_controller(ab.wingrock_system(), delta=0.6, k=1, Gamma=1e-3,
    ...                                 rho_hat0=-0.3)
    >>> ctrl.params["ctrl_rho_hat0"]
    -0.3
    """
    return theorem1_controller(system, 0.0, delta, k, Gamma, rho_hat0, eps_psi=eps_psi,
                               gamma_rho=gamma_rho, theta_hat0=theta_hat0, direction=direction,
                               name=name, prefix=prefix, _allow_lambda_zero=True)


def theorem2_controller(system: StrictFeedback, lam: float, delta: float, k, Gamma,
                        nussbaum: NussbaumFunction = sin_exp, eps_psi: float = 1.0,
                        theta_hat0=0.0, xi0: float = 0.0, name: str = "ctrl",
                        prefix: str = "ctrl_", allow_non_enhanced: bool = False,
                        printed_psi: bool = False):
    """Theorem 2: unknown control direction and magnitude, Nussbaum gain ``N(xi)``.

    ``ubar = kappa z_n``, ``xi' = mu s_n ubar = kappa s_n^2 >= 0``,
    ``u = N(xi) ubar`` (u5.1). Parameters as in :func:`theorem1_controller`,
    plus the enhanced Nussbaum function and ``xi(0) >= 0``.

    Examples
    --------
    >>> import adaptivebook as ab
    >>> ctrl = ab.theorem2_controller(ab.wingrock_system(), lam=0.6, delta=0.6, k=[1, 1],
    ...                               Gamma=1e-3)
    >>> ctrl.state_labels
    ['theta_hat1', 'theta_hat2', 'xi']
    """
    lam, kk, delta, eps_psi, G = _check_design(system, lam, delta, k, eps_psi, Gamma,
                                               allow_zero=False)
    q = system.q
    if not isinstance(nussbaum, NussbaumFunction):
        raise TypeError("nussbaum must be an adaptivebook.nussbaum.NussbaumFunction")
    if not nussbaum.enhanced and not allow_non_enhanced:
        raise ValueError(
            f"{nussbaum.name} is not an enhanced Nussbaum function (Definition 1), so Lemma 1 "
            "does not apply; pass allow_non_enhanced=True to try it anyway"
        )
    xi0 = _finite(xi0, "xi0")
    if xi0 < 0:
        raise ValueError(f"xi0={xi0} must be >= 0: N(xi) is defined on [0, inf) (Definition 1)")
    th0 = _check_vector(theta_hat0, q, "theta_hat0")
    core = _Backstepping(system, "theorem2", lam, delta, kk, eps_psi, prefix, nussbaum=nussbaum,
                         printed_psi=printed_psi)
    params = {prefix + "Gamma": G, prefix + "theta_hat0": th0, prefix + "xi0": xi0}
    return _make_backstepping_sys(core, params, name)


# ----------------------------------------------------------------------------- Section III
def _scalar_sys(updfcn, outfcn, states, outputs, params, name, kind, prefix, nussbaum=None,
                lam=0.0):
    sys = ct.nlsys(updfcn, outfcn, inputs=["x"], outputs=outputs, states=states, name=name,
                   params=params)
    sys._adaptivebook = {"role": "controller", "kind": kind, "lam": lam, "nussbaum": nussbaum,
                         "system": scalar_system(), "prefix": prefix, "sys": sys}
    return sys


def example_a_controller(lam: float, k: float = 1.0, gamma_a: float = 1.0, a_hat0: float = 0.0,
                         name: str = "ctrl", prefix: str = "ctrl_"):
    """Section III-A (u3.1): ``u = -(k+lam) x - a_hat x^2``, ``a_hat' = gamma_a mu s x^2``.

    For ``x' = u + a x^2`` with constant unknown ``a``; ``V' = -k s^2`` (dV3.1.1).
    ``lam = 0`` is the classical adaptive law (Remark 4).

    Examples
    --------
    >>> ctrl = example_a_controller(lam=1.0)
    >>> ctrl.output_labels
    ['u', 's', 'mu']
    """
    return _certainty_equivalence_law("example_a", lam, 0.0, k, gamma_a, a_hat0, False, name,
                                      prefix, "(u3.1)")


def example_b_controller(lam: float, delta: float, k: float = 1.0, gamma_a: float = 1.0,
                         a_hat0: float = 0.0, damping: bool = True, name: str = "ctrl",
                         prefix: str = "ctrl_"):
    """Section III-B (u): congelation of variables for ``x' = u + a(t) x^2``.

    ``u = -(k+lam) x - a_hat x^2 - delta/2 (x^3 + x)``: the last term, sized by
    the known radius ``delta >= |a(t) - ell_a|``, dominates
    ``mu Delta_a s x^2 = Delta_a s^2 x``. ``damping=False`` leaves it out
    (to watch the argument fail; it is the param ``ctrl_damping`` = 1 or 0).

    Examples
    --------
    >>> example_b_controller(lam=1.0, delta=0.5).params["ctrl_delta"]
    0.5
    """
    return _certainty_equivalence_law("example_b", lam, delta, k, gamma_a, a_hat0, damping,
                                      name, prefix, "(u3.2)")


def _certainty_equivalence_law(kind, lam, delta, k, gamma_a, a_hat0, damping, name, prefix,
                               eq):
    """(u3.1) and (u): with ``delta = 0`` the congelation law is the classical one (Remark 4)."""
    lam = _check_lam(lam, allow_zero=True)
    k = _positive(k, "k", f"k > 0 in {eq}")
    delta = _check_delta(delta)
    p = prefix
    params = {p + "gamma_a": _positive(gamma_a, "gamma_a", f"adaptation gain in {eq}"),
              p + "a_hat0": _finite(a_hat0, "a_hat0"), p + "k": k, p + "lam": lam,
              p + "delta": delta, p + "damping": 1.0 if damping else 0.0}

    def updfcn(t, xc, u, params):
        """a_hat' = gamma_a mu s x^2 = gamma_a e^(2 lam t) x^3."""
        x = u[0]
        mu = math.exp(params[p + "lam"] * t)
        return [params[p + "gamma_a"] * mu * mu * x**3]

    def outfcn(t, xc, u, params):
        """u = -(k+lam) x - a_hat x^2 - delta/2 (x^3 + x); also s = mu x and mu."""
        x, a_hat = u[0], xc[0]
        mu = math.exp(params[p + "lam"] * t)
        d = params[p + "delta"] * params[p + "damping"]
        u_ = -(params[p + "k"] + params[p + "lam"]) * x - a_hat * x**2 - 0.5 * d * (x**3 + x)
        return [u_, mu * x, mu]

    return _scalar_sys(updfcn, outfcn, ["a_hat"], ["u", "s", "mu"], params, name, kind,
                       prefix, lam=lam)


def example_c_controller(lam: float, delta: float, k: float = 1.0, gamma_a: float = 1.0,
                         nussbaum: NussbaumFunction = sin_exp, a_hat0: float = 0.0,
                         xi0: float = 0.0, name: str = "ctrl", prefix: str = "ctrl_",
                         allow_non_enhanced: bool = False):
    """Section III-C (u3.3), (u3.3.1): unknown ``b(t)`` for ``x' = b(t) u + a(t) x^2``.

    ``u = N(xi) ubar``, ``ubar = (k + lam + kappa) x`` with
    ``kappa = ((a_hat x)^2 + 1)/2 + delta (x^2 + 1)/2 > 0``, and
    ``xi' = mu s ubar = (k + lam + kappa) s^2 >= 0`` as Lemma 1 requires.

    Examples
    --------
    >>> example_c_controller(lam=1.0, delta=0.5).state_labels
    ['a_hat', 'xi']
    """
    lam = _check_lam(lam, allow_zero=True)
    k = _positive(k, "k", "k > 0 in (u3.3.1)")
    delta = _check_delta(delta)
    if not nussbaum.enhanced and not allow_non_enhanced:
        raise ValueError(f"{nussbaum.name} is not an enhanced Nussbaum function (Definition 1)")
    xi0 = _finite(xi0, "xi0")
    if xi0 < 0:
        raise ValueError(f"xi0={xi0} must be >= 0 (Definition 1: N is defined on [0, inf))")
    p = prefix
    params = {p + "gamma_a": _positive(gamma_a, "gamma_a", "adaptation gain in (u3.3.1)"),
              p + "a_hat0": _finite(a_hat0, "a_hat0"), p + "xi0": xi0, p + "k": k,
              p + "lam": lam, p + "delta": delta}

    def gains(t, xc, x, params):
        mu = math.exp(params[p + "lam"] * t)
        a_hat = xc[0]
        d = params[p + "delta"]
        kappa = 0.5 * ((a_hat * x) ** 2 + 1) + 0.5 * d * (x**2 + 1)
        ubar = (params[p + "k"] + params[p + "lam"] + kappa) * x
        return mu, kappa, ubar

    def updfcn(t, xc, u, params):
        """a_hat' = gamma_a mu s x^2, xi' = mu s ubar."""
        x = u[0]
        mu, _, ubar = gains(t, xc, x, params)
        return [params[p + "gamma_a"] * mu * mu * x**3, mu * mu * x * ubar]

    def outfcn(t, xc, u, params):
        """u = N(xi) ubar; also s, mu, kappa, N."""
        x = u[0]
        mu, kappa, ubar = gains(t, xc, x, params)
        N = nussbaum(_round_off_to_zero(xc[1]))
        return [N * ubar, mu * x, mu, kappa, N]

    return _scalar_sys(updfcn, outfcn, ["a_hat", "xi"], ["u", "s", "mu", "kappa", "N"], params,
                       name, "example_c", prefix, nussbaum=nussbaum, lam=lam)


# ----------------------------------------------------------------------------- helpers
def controller_info(sys) -> dict:
    """What adaptivebook knows about a controller it built (empty dict otherwise)."""
    info = getattr(sys, "_adaptivebook", {})
    return info if info.get("role") == "controller" else {}


def dissipation_rates(sys, yc, params: dict):
    """``(k s^2, xi', N)`` of a Section III controller from its outputs ``yc``.

    The integrands of the dissipation inequality: ``V' <= -k s^2`` (III-A/B)
    or ``V' <= (b N + 1) xi' - k s^2`` (III-C); ``xi' = N = 0`` without a
    Nussbaum gain. Theorems 1-2 return theirs from ``_Backstepping.step``.
    """
    info = controller_info(sys)
    p = info["prefix"]
    k, s = params[p + "k"], yc[1]
    if info["kind"] == "example_c":
        return k * s * s, float((k + params[p + "lam"] + yc[3]) * s * s), float(yc[4])
    return k * s * s, 0.0, 0.0


def initial_state(sys, params: dict | None = None) -> np.ndarray:
    """The controller's initial state from its params (``theta_hat0``, ``rho_hat0``/``xi0``).

    Examples
    --------
    >>> initial_state(example_a_controller(lam=1.0, a_hat0=0.5)).tolist()
    [0.5]
    """
    info = controller_info(sys)
    if not info:
        raise ValueError(f"{sys.name} is not an adaptivebook controller")
    merged = dict(sys.params)
    if params:
        merged.update({k: v for k, v in params.items() if k in merged})
    kind = info["kind"]
    if kind in ("theorem1", "theorem2"):
        core = info["core"]
        p = core.prefix
        th0 = _check_vector(merged[p + "theta_hat0"], core.q, p + "theta_hat0")
        if kind == "theorem1":
            rho0 = _finite(merged[p + "rho_hat0"], p + "rho_hat0")
            if rho0 == 0 or np.sign(rho0) != core.direction:
                raise ValueError(
                    f"{p}rho_hat0={rho0} must have the sign of the control direction "
                    f"{core.direction} (Theorem 1, Assumption 2)")
            return np.append(th0, rho0)
        xi0 = _finite(merged[p + "xi0"], p + "xi0")
        if xi0 < 0:
            raise ValueError(f"{p}xi0={xi0} must be >= 0 (Definition 1)")
        return np.append(th0, xi0)
    p = info["prefix"]
    out = [_finite(merged[p + "a_hat0"], p + "a_hat0")]
    if kind == "example_c":
        out.append(_finite(merged[p + "xi0"], p + "xi0"))
    return np.array(out)
