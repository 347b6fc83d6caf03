r"""The paper's controllers as ``control.NonlinearIOSystem`` objects.

=====================  ==========================================================  =========
factory                law                                                         paper
=====================  ==========================================================  =========
theorem1_controller    :math:`u=\hat\rho\,\bar u`, :math:`\bar u=-\kappa z_n`      Theorem 1
theorem2_controller    :math:`u=N(\xi)\bar u`, :math:`\bar u=\kappa z_n`           Theorem 2
asymptotic_controller  Theorem 1 with :math:`\lambda=0` (Chen & Astolfi)           Remark 6
example_a_controller   :math:`u=-(k+\lambda)x-\hat a x^2`                          (u3.1)
example_b_controller   ... :math:`-\tfrac{\delta}{2}(x^3+x)`                       (u)
example_c_controller   :math:`u=N(\xi)\bar u`, :math:`\bar u=(k+\lambda+\kappa)x`  (u3.3)
=====================  ==========================================================  =========

Every controller reads the plant's states by name (``x1, x2, ...``, or ``x``)
and outputs ``u`` together with signals a teacher plots: :math:`s_i = e^{\lambda t} z_i`, ``z_i``,
``kappa``, ``mu``, :math:`V_s = |s|^2 / 2` (the part of ``V`` the
controller knows: the rest needs the unknown ``ell_theta``, ``ell_b``) and
``N`` (Nussbaum gain). Its states are
the estimates ``theta_hat1`` ... ``theta_hat<q>`` and ``rho_hat`` (Theorem 1) or ``xi``
(Theorem 2). Constants that can change without re-deriving -- ``Gamma``,
``gamma_rho``, the initial estimates -- are python-control ``params`` named
``ctrl_...`` (the prefix is an argument) so that they never collide with a
plant's in an interconnection.
"""

from __future__ import annotations

import math
import warnings

import casadi as ca
import control as ct
import numpy as np

from ..core import engine
from ..core.errors import SimulationError
from ..core.params import frozen, merged_params
from ..core.validation import (
    SLOW_RATE,
    STIFF_RATE,
    InputError,
    check_flag,
    check_horizon,
    check_name,
    check_nonnegative,
    check_positive,
    check_prefix,
    check_real,
    check_vector,
    explain_failure,
)
from ..model.nussbaum import NussbaumFunction, sin_exp
from ..model.systems import StrictFeedback, plant_signals
from ..synthesis.design import FACTORIZATIONS, check_quad_nodes, design_graph
from . import regulation_claims as _claims
from .base import (
    GraphLaw,
    check_dead_zone,
    check_delta,
    check_gains,
    check_gamma,
    check_lam,
    check_mu_max,
    check_xi0,
)

__all__ = [
    "theorem1_controller",
    "theorem2_controller",
    "asymptotic_controller",
    "example_a_controller",
    "example_b_controller",
    "example_c_controller",
    "controller_info",
    "initial_state",
]


#: xi' >= 0 from xi(0) >= 0 keeps xi >= 0; the law reads N(max(xi, 0)) so that a solver's
#: trial point below 0 never breaks it, and the accepted trajectory is checked against this
#: (Definition 1: N on [0, inf))
XI_ROUND_OFF = 1e-12

#: a final gain kappa beyond this at the origin makes a loop numerically meaningless (warning):
#: the loop's fastest rate is about kappa, so it is the simulator's stiffness limit
KAPPA_WARN = STIFF_RATE

#: per Section III law: param -> (rule, reason); rules "pos", "nonneg", "real", "flag", "zero"
SECTION3_RULES = {
    "example_a": {"k": ("pos", "k > 0 in (u3.1)"), "lam": ("nonneg", "the decay rate"),
                  "gamma_a": ("pos", "adaptation gain in (u3.1)"), "a_hat0": ("real", ""),
                  "delta": ("zero", "Section III-A has a constant a: delta = 0; use "
                            "example_b_controller for a time-varying a(t)"),
                  "damping": ("flag", "")},
    "example_b": {"k": ("pos", "k > 0 in (u3.2)"), "lam": ("nonneg", "the decay rate"),
                  "gamma_a": ("pos", "adaptation gain in (u3.2)"), "a_hat0": ("real", ""),
                  "delta": ("nonneg", "the known radius of a(t), Assumption 1"),
                  "damping": ("flag", "")},
    "example_c": {"k": ("pos", "k > 0 in (u3.3.1)"), "lam": ("nonneg", "the decay rate"),
                  "gamma_a": ("pos", "adaptation gain in (u3.3.1)"), "a_hat0": ("real", ""),
                  "delta": ("nonneg", "the known radius of a(t), Assumption 1"),
                  "xi0": ("nonneg", "Definition 1: N is defined on [0, inf)")},
}


def _apply_rule(rule: str, v, key: str, why: str) -> float:
    if rule == "pos":
        return check_positive(v, key, why)
    if rule == "nonneg":
        return check_nonnegative(v, key, why)
    if rule == "real":
        return check_real(v, key)
    if rule == "flag":
        return _flag(v, key)
    if check_real(v, key) != 0:  # "zero"
        raise InputError(f"{key}={v} must be 0 ({why})")
    return 0.0


def _flag(value, name: str) -> float:
    """A switch as the 1.0/0.0 a graph input holds; the rule is validation.check_flag's."""
    try:
        return 1.0 if check_flag(value, name) else 0.0
    except InputError:
        raise ValueError(f"{name}={value!r} must be True/False (or 1/0)") from None


# ----------------------------------------------------------------------------- the law core
class _Law(GraphLaw):
    """A controller's law as expression graphs, rebuilt from its description.

    ``kind`` is one of ``theorem1``, ``theorem2`` (Section IV) or ``example_a``,
    ``example_b``, ``example_c`` (Section III). The graphs take the time, the
    controller's inputs (the plant states), its states and the vector of its
    design constants (the params :attr:`pnames`, in order), so any constant can
    change through python-control ``params`` without rebuilding anything.

    Two graphs: ``step`` gives ``[u, xc' ..., sum k_i s_i^2, xi', N]`` (the
    solver's right-hand side and the integrands of the dissipation inequality),
    ``out`` gives the controller's outputs. A pickle holds the description
    (system, kind, options) only; the graphs are rebuilt (and cached per
    process) on loading.
    """

    _TITLES = {"theorem1": "Theorem 1", "theorem2": "Theorem 2",
               "example_a": "the law of Section III-A", "example_b": "the law of Section III-B",
               "example_c": "the law of Section III-C"}

    @property
    def title(self) -> str:
        return self._TITLES.get(self.kind, f"the {self.kind} law")

    def assumed_direction(self, consts: dict) -> int:
        return self.direction if self.kind == "theorem1" else 0

    #: Gauss-Legendre nodes of the factorization of non-polynomial regressors (the
    #: default of pickles made before it was a parameter)
    quad_nodes = 8

    def __init__(self, kind, prefix, system=None, direction=0, nussbaum=None,
                 factorization="structural", printed_psi=False, allow_lambda_zero=False,
                 quad_nodes=8):
        self.kind, self.prefix, self.system = kind, check_prefix(prefix), system
        self.quad_nodes = check_quad_nodes(quad_nodes)
        self.direction, self.nussbaum = int(direction), nussbaum
        self.factorization = factorization
        self.printed_psi = check_flag(printed_psi, "printed_psi")
        self.allow_lambda_zero = bool(allow_lambda_zero)
        self.backstepping = kind in ("theorem1", "theorem2")
        self.n = system.n if self.backstepping else 1
        self.q = system.q if self.backstepping else 1
        n, q = self.n, self.q
        if self.backstepping:
            self.pnames = [("k", n), ("lam", 1), ("delta", 1), ("eps_psi", 1), ("Gamma", q * q)]
            if kind == "theorem1":
                self.pnames.append(("gamma_rho", 1))
            # the remedies of docs/limitations.md (defaults: the paper's design, unchanged)
            self.pnames += [("mu_max", 1), ("dead_zone", 1)]
            self.states = [f"theta_hat{j + 1}" for j in range(q)]
            self.states.append("rho_hat" if kind == "theorem1" else "xi")
            extra = ["rho_hat"] if kind == "theorem1" else ["xi", "N"]
            self.outputs = (["u"] + [f"s{i + 1}" for i in range(n)]
                            + [f"z{i + 1}" for i in range(n)] + ["kappa", "mu", "V_s"] + extra)
            self.inputs = system.state_names
        else:
            self.pnames = [("k", 1), ("lam", 1), ("delta", 1), ("gamma_a", 1)]
            if kind != "example_c":
                self.pnames.append(("damping", 1))
            self.states = ["a_hat"] if kind != "example_c" else ["a_hat", "xi"]
            self.outputs = (["u", "s", "mu"] if kind != "example_c"
                            else ["u", "s", "mu", "kappa", "N"])
            self.inputs = ["x"]
        self.nstates = len(self.states)
        self.vector_params = ("k",) if self.backstepping else ()
        self._init_runtime()

    # the constants given at construction (the effective ones: constants(params)) ----------
    @property
    def k(self):
        return self.defaults["k"]

    @property
    def lam(self):
        return self.defaults["lam"]

    @property
    def delta(self):
        return self.defaults["delta"]

    # params (schema, cache and pickling: adaptivebook.laws.base.Law) ---------------------------
    def check_param(self, name: str, value):
        """A design constant's value, validated as the constructor does; a flat array."""
        p = self.prefix + name
        n, q = self.n, self.q
        rule = SECTION3_RULES.get(self.kind, {}).get(name)
        if rule is not None:  # a Section III law: its rule, the one source of it
            return np.array([_apply_rule(rule[0], value, p, rule[1])])
        if name == "k":
            if self.backstepping:
                return np.asarray(check_gains(value, n, p))
            return np.array([check_positive(value, p, "k > 0 in (u3.1)-(u3.3.1)")])
        if name == "lam":
            zero_ok = self.allow_lambda_zero or not self.backstepping
            return np.array([check_lam(value, zero_ok, p)])
        if name == "delta":
            return np.array([check_delta(value, p)])
        if name == "eps_psi":
            return np.array([check_positive(value, p, "Young weight epsilon_psi in (u4.2)")])
        if name == "Gamma":
            return check_gamma(value, q, p).ravel()
        if name == "gamma_rho":
            return np.array([check_positive(value, p, "adaptation gain of (adaptive4.2)")])
        if name == "gamma_a":
            return np.array([check_positive(value, p, "adaptation gain of Section III")])
        if name == "damping":
            return np.array([_flag(value, p)])
        if name == "mu_max":
            return np.array([check_mu_max(value, p)])
        if name == "dead_zone":
            return np.array([check_dead_zone(value, p)])
        raise KeyError(name)  # pragma: no cover

    def _build_graphs(self):
        return _law_graphs(self)

    def check_state(self, xc) -> None:
        """A full-loop ``x0``'s controller part gets the checks ``rho_hat0`` / ``xi0`` get."""
        last = float(np.asarray(xc, float)[-1])
        if self.kind == "theorem1" and (last == 0 or np.sign(last) != self.direction):
            raise InputError(
                f"x0 sets rho_hat(0) = {last:g} (the last controller state): it must be nonzero "
                f"with the sign of the control direction {self.direction} (Theorem 1: "
                "sgn(rho_hat(0)) = sgn(b), Assumption 2)")
        if self.nussbaum is not None and not last >= 0:
            raise InputError(f"x0 sets xi(0) = {last:g} (the last controller state): it must be "
                             ">= 0 (Definition 1: N is defined on [0, inf))")

    def sx(self, t, x, xc, p):
        """``(step, out)`` outputs as SX on SX arguments (for fusing into a loop graph)."""
        flat = ca.vertcat(t, *x, *xc, p)
        step, out = self.graphs
        return step.graph.call([flat])[0], out.graph.call([flat])[0]

    def default_tolerances(self, backend: str):
        """The native back end's tolerances for the backstepping laws
        (:data:`BACKSTEPPING_NATIVE_TOLERANCES`); the back end's own for the rest.

        Examples
        --------
        >>> import adaptivebook as ab
        >>> from adaptivebook.laws.base import law_of
        >>> law = law_of(ab.paper.section5_loops(which=("Theorem2",))["Theorem2"].controller)
        >>> law.default_tolerances("native"), law.default_tolerances("sundials")
        ((3e-10, 1e-18), None)
        """
        if backend == "native" and self.backstepping:
            return BACKSTEPPING_NATIVE_TOLERANCES
        return None

    def stiffness(self, params: dict, x0=None):
        r"""The final gain :math:`\kappa` at the origin and at ``x0`` (the larger), and why.

        The last state is driven by :math:`b u = -b\hat\rho\kappa z_n` (Theorem 1) or
        :math:`b\mathcal N(\xi)\kappa z_n`, so the loop's fastest rate is of the order of
        :math:`\kappa` (measured on the wing rock: the spectral radius of the loop's
        Jacobian is 0.6 :math:`\kappa` at the origin and about :math:`\kappa^{5/4}` at
        :math:`x(0)`); :math:`\kappa` grows like :math:`k_i^{2n}` with the paper's damping,
        and fast with :math:`|x|` for nonlinear regressors.
        """
        if not self.backstepping:
            return None, ""
        try:  # a run asks twice (its work estimate, its horizon): computed once
            key = (tuple((k, (np.asarray(v).tobytes(), np.shape(v))
                          if isinstance(v, (list, tuple, np.ndarray)) else v)
                         for k, v in sorted(params.items())),
                   None if x0 is None else np.asarray(x0, float).tobytes())
            hash(key)
        except TypeError:
            return self._stiffness(params, x0)
        memo = self.__dict__.setdefault("_stiffness_memo", {})
        if key not in memo:
            if len(memo) > 64:
                memo.clear()
            # kappa at the origin depends on the params alone (a study's runs share it)
            at_origin = self.__dict__.setdefault("_kappa0_memo", {})
            if key[0] not in at_origin:
                if len(at_origin) > 64:
                    at_origin.clear()
                at_origin[key[0]] = self.reference_kappa(params)
            memo[key] = self._stiffness(params, x0, at_origin[key[0]])
        return memo[key]

    def _stiffness(self, params: dict, x0=None, at0=None):
        c = self.constants(params)
        k = np.atleast_1d(np.asarray(c["k"], float))
        src = (f"from k = {np.unique(k).tolist()}, lambda = {float(c['lam']):g}, delta = "
               f"{float(c['delta']):g}, eps_psi = {float(c['eps_psi']):g}, n = {self.n}")
        at0 = self.reference_kappa(params) if at0 is None else at0
        rate, why = at0, f"the final gain kappa = {at0:.3g} at the origin, {src}"
        x = None if x0 is None else np.asarray(x0, float).ravel()[:self.n]
        if x is not None and x.size == self.n and np.any(x):
            atx = self.kappa_at(params, x)
            if math.isfinite(atx) and atx > at0:
                rate, why = atx, (f"the final gain kappa = {atx:.3g} at x0 = {x.tolist()} "
                                  f"({at0:.3g} at the origin), {src}")
            elif not math.isfinite(atx):
                rate, why = math.inf, f"the final gain kappa overflows at x0 = {x.tolist()}, {src}"
        return rate, why

    def kappa_at(self, params: dict, x) -> float:
        """``kappa`` at the state ``x`` (``theta_hat = theta_hat0``, ``mu = 1``)."""
        c = self.constants(params)
        th0 = np.broadcast_to(np.asarray(params[self.prefix + "theta_hat0"], float), (self.q,))
        g = design_graph(self.system, self.factorization, self.quad_nodes, self.printed_psi)
        with np.errstate(all="ignore"):
            return float(g.evaluate(np.asarray(x, float), th0, 1.0, c["k"], c["lam"],
                                    c["delta"], c["eps_psi"], c["Gamma"])[1])

    def reference_kappa(self, params: dict) -> float:
        """``kappa`` at the origin (x = 0, theta_hat = theta_hat0, mu = 1) under ``params``."""
        c = self.constants(params)
        th0 = np.broadcast_to(np.asarray(params[self.prefix + "theta_hat0"], float), (self.q,))
        g = design_graph(self.system, self.factorization, self.quad_nodes, self.printed_psi)
        with np.errstate(all="ignore"):
            return float(g.evaluate(np.zeros(self.n), th0, 1.0, c["k"], c["lam"], c["delta"],
                                    c["eps_psi"], c["Gamma"])[1])

    def diagnose(self, t, xc, x, params) -> str:
        """Which quantity of the law is not finite at this point, and why."""
        lam = self.constants(params)["lam"]
        tm = min(t, self.freeze_time(params))  # mu = e^(lambda min(t, T))
        if not math.isfinite(math.exp(min(lam * tm, 800.0))) or lam * tm > 709.7:
            return (f"mu = e^(lambda t) overflows a double at t = {t:.6g} s (lambda = {lam:g}: "
                    f"the last representable time is {709.78 / lam:.1f} s)")
        if self.nussbaum is not None:
            xi = float(xc[-1])
            N = self.nussbaum.expr.subs(self.nussbaum.expr.free_symbols.pop(), max(xi, 0.0))
            if xi <= self.nussbaum.xi_max and abs(float(N)) > 1e300:
                return (f"N(xi) = {float(N):.3g} at xi = {xi:.6g} is at the edge of float64, so "
                        "u = N(xi) ubar overflows")
            if xi > self.nussbaum.xi_max:
                return (f"the Nussbaum gain N(xi) = {self.nussbaum.name} overflows at "
                        f"xi = {xi:.6g} (> {self.nussbaum.xi_max:.4g}): xi grows while the "
                        "loop is not yet stabilized (too little gain, noise or saturation "
                        "amplified by mu = e^(lambda t))")
        y = self.outfcn(t, xc, x, params)
        bad = [nm for nm, v in zip(self.outputs, y) if not math.isfinite(v)]
        if bad:
            return (f"controller outputs {bad} are not finite at t = {t:.6g} s: the design's "
                    "gain kappa (or mu) overflowed - see the gain-growth table in the docs")
        return ""

    # the run: initial state, plant and params checks (the contract of laws.base.Law) -----
    def initial_state(self, params: dict) -> np.ndarray:
        """The controller's initial state from ``params`` (``theta_hat0``, ``rho_hat0``/``xi0``)."""
        p = self.prefix
        if self.backstepping:
            th0 = check_vector(params[p + "theta_hat0"], self.q, p + "theta_hat0")
            if self.kind == "theorem1":
                rho0 = check_real(params[p + "rho_hat0"], p + "rho_hat0")
                if rho0 == 0 or np.sign(rho0) != self.direction:
                    raise InputError(
                        f"{p}rho_hat0={rho0} must have the sign of the control direction "
                        f"{self.direction} (Theorem 1, Assumption 2)")
                return np.append(th0, rho0)
            return np.append(th0, check_xi0(params[p + "xi0"], p + "xi0"))
        out = [check_real(params[p + "a_hat0"], p + "a_hat0")]
        if self.kind == "example_c":
            out.append(check_xi0(params[p + "xi0"], p + "xi0"))
        return np.array(out)

    def check_plant(self, b, t0: float = 0.0, tf: float = 20.0) -> None:
        r"""III-A and III-B assume :math:`\dot x = u + a x^2` (:math:`b = 1`); refuse another."""
        if self.kind not in ("example_a", "example_b") or b is None:
            return
        vals = b.values(b.sample_grid(t0, tf))[0]
        if not np.allclose(vals, 1.0, rtol=0, atol=1e-12):
            lo, hi = float(vals.min()), float(vals.max())
            shown = f"{lo:g}" if lo == hi else f"between {lo:g} and {hi:g}"
            raise InputError(
                f"{self.kind}_controller is {self.title} for x' = u + a x^2 (b = 1), but this "
                f"plant's b(t) is {shown}: the decay rate lambda is not guaranteed; use "
                "example_c_controller (unknown b(t), Section III-C)")

    def param_hint(self, bare: str) -> str:
        """A hint for an unknown param ``<prefix><bare>`` of this law ("" if none)."""
        if bare == "gamma_rho" and self.nussbaum is not None:
            return ("; gamma_rho is the adaptation gain of rho_hat (Theorem 1): a Nussbaum "
                    "controller has no rho_hat")
        return super().param_hint(bare)

    def check_trajectory(self, loop, T, XS) -> None:
        r""":math:`\xi \ge 0` on the accepted samples (Nussbaum laws; :data:`XI_ROUND_OFF`)."""
        if self.nussbaum is None:
            return
        i = next(j for j, s in enumerate(loop.state_labels) if s.endswith("xi"))
        j = int(np.argmin(XS[i]))
        if XS[i, j] < -XI_ROUND_OFF:
            raise SimulationError(
                f"xi fell to {XS[i, j]:.3g} at t={T[j]:.9g} s although xi' = mu s_n ubar >= 0 "
                "exactly: the solver's error, not the design (tighten atol/rtol, or the "
                "horizon is past the usable limit where mu = e^(lambda t) amplifies "
                "round-off)", t=float(T[j]), signal="xi")

    def horizon(self, params: dict, t0: float, tf: float, x0, rtol: float, atol: float,
                loop=None, X0=None):
        r"""Warn past the usable horizon of :math:`\mu = e^{\lambda t}` (``check_horizon``)."""
        lam = self.constants(params)["lam"]
        t_freeze = self.freeze_time(params)  # mu stops growing at T = ln(mu_max)/lambda
        h = dict(lam=lam, scale=float(np.max(np.abs(x0))) if np.size(x0) else 1.0,
                 rtol=rtol, atol=atol)
        check_horizon(lam, min(tf, t_freeze), t0, rtol, atol, h["scale"], action="warn")
        rate, src = self.stiffness(params, x0)
        stiff = "" if rate is None or not rate > STIFF_RATE else (
            f"; the loop's fastest rate at the start is about {rate:.3g} 1/s ({src}): past "
            f"{STIFF_RATE:.0e} 1/s no tolerance of double precision resolves it (start nearer "
            "the origin, or lower k or delta, or raise eps_psi)")

        if not stiff and rate is not None and rate > 0:  # a failure names the gain too
            stiff = f"; the loop's fastest rate at the start is about {rate:.3g} 1/s ({src})" + (
                ": start nearer the origin, or lower k or delta, or raise eps_psi"
                if rate > SLOW_RATE else "")

        def why(t):
            if t is None:
                return stiff
            msg = explain_failure(min(t, t_freeze), **h)
            return (f"; {msg}" if msg else "") + stiff
        return why

    def why_not_claimed(self, res) -> list:
        """The base's reasons, and Section III-B's: its nonlinear damping switched off while
        :math:`a(t)` varies (the proof of (u) needs the damping against the variation)."""
        why = super().why_not_claimed(res)
        c = self.constants(merged_params(res.loop, res.loop.controller, res.sim_params))
        theta = plant_signals(res.loop.plant).get("theta")
        t0, tf = float(res.time[0]), float(res.time[-1])
        if self.printed_psi:
            why.append("the controller keeps the paper's printed (psi) (printed_psi=True), "
                       "which breaks the Lyapunov inequality when Gamma is not the identity "
                       "(ERRATA.md, erratum 1)")
        if "damping" in c and not c["damping"] and theta is not None and theta.radius(
                t0=t0, tf=tf) > 0:
            why.append("the law's nonlinear damping is off (damping=False) while a(t) varies: "
                       "the proof of Section III-B needs it")
        return why

    # the claims: V, the dissipation inequality, the figures of merit ---------------------
    quadratures = ("int_k_s2", "int_bN1_xi_dot")

    def lyapunov(self, res, l_theta=None, l_b=None) -> np.ndarray:
        return _claims.lyapunov(self, res, l_theta, l_b)

    def V_of(self, params: dict, half_s2, XC, l_theta, l_b=None) -> np.ndarray:
        """:func:`~adaptivebook.laws.regulation_claims.V_of` for this law."""
        return _claims.V_of(self, params, half_s2, XC, l_theta, l_b)

    def dissipation(self, res, l_theta=None, l_b=None):
        return _claims.dissipation(self, res, l_theta, l_b)

    def summary_terms(self, res) -> dict:
        return _claims.summary_terms(self, res)


#: ``(rtol, atol)`` of the native back end for Theorems 1 and 2 and the lambda = 0 baseline
#: when ``simulate`` is given none: at least as accurate as CVODES' defaults on the final
#: states (median and largest error) and the dissipation identity of every backstepping loop
#: of benchmarks/bench_backends.py (Section V's three, n = 3; RESULTS.md (k)), 11 % faster
#: than the native default 1e-10, which the exact tracking and Section III loops need
BACKSTEPPING_NATIVE_TOLERANCES = (3e-10, 1e-18)


#: |z|^2 below this reads as this (|z| = 1e-150) in the dead zone's factor: no 0/0 and a
#: finite derivative at z = 0; it changes f only for a dead zone narrower than 1e-150
DEAD_ZONE_TINY = 1e-300


def dead_zone_factor(z, d0):
    r"""The dead zone's factor :math:`f = \max(0, 1 - d_0/|z|)` as SX (1 when :math:`d_0 = 0`).

    :math:`|z|` is the Euclidean norm of the unscaled error coordinates. ``f`` is
    continuous, 0 inside the ball :math:`|z| \le d_0`, and tends to 1 far from it.
    Both branches of the ``if_else`` are finite for every ``z`` and :math:`d_0 \ge 0`
    (CasADi evaluates both): the norm reads :math:`|z|^2` as at least
    :data:`DEAD_ZONE_TINY` and the denominator is at least ``d0`` (``1`` when
    :math:`d_0 = 0`), so neither ``f`` nor its derivative is ever :math:`0/0`.

    Examples
    --------
    >>> from adaptivebook.laws.regulation import dead_zone_factor
    >>> import casadi as ca
    >>> z = [ca.SX(0.3), ca.SX(0.4)]
    >>> float(ca.evalf(dead_zone_factor(z, 0.1))), float(ca.evalf(dead_zone_factor(z, 0.0)))
    (0.8, 1.0)
    >>> float(ca.evalf(dead_zone_factor([ca.SX(0), ca.SX(0)], 0.1)))
    0.0
    """
    z2 = sum((zi * zi for zi in z), ca.SX(0))
    nz = ca.sqrt(ca.fmax(z2, DEAD_ZONE_TINY))
    inside = ca.fmax(0, nz - d0) / (ca.fmax(nz, d0) + (d0 <= 0))
    return ca.if_else(d0 > 0, inside, 1)


def _law_graphs(core: _Law):
    """The ``step`` and ``out`` Functions of one law (cached per process by description)."""
    key = (core.kind, core.direction, core.nussbaum.key() if core.nussbaum else None,
           core.factorization, core.printed_psi, core.quad_nodes)  # by content, not name
    cache = core.system._cache if core.system is not None else _SCALAR_CACHE
    if key in cache:
        return cache[key]
    ni, ns = len(core.inputs), core.nstates
    t = ca.SX.sym("t")
    x = engine.symbols("x", ni)
    xc = engine.symbols("xc", ns)
    p = ca.SX.sym("p", core.n_p)
    consts, j = {}, 0
    for name, size in core.pnames:
        consts[name] = [p[j + m] for m in range(size)]
        j += size
    lam = consts["lam"][0]
    if core.backstepping:
        # mu = e^(lambda min(t, T)), T = ln(mu_max)/lambda (the param slot holds T): mu' =
        # lambda(t) mu with lambda(t) = lambda before T and 0 after. The recursion takes
        # lambda(t) where it differentiates mu (d alpha/d mu lambda(t) mu), and keeps
        # lambda in the damping zeta_i, kappa: it is given gains k_i + (lambda - lambda(t))
        # and rate lambda(t), so k_i + zeta_i = k_i + lambda + ... on both sides of T (see
        # docs/limitations.md: V jumps at T only through d alpha/d mu). T = inf (the
        # default): lambda(t) = lambda and k_i + 0, the paper's design exactly
        T_freeze = consts["mu_max"][0]
        mu = ca.exp(lam * ca.fmin(t, T_freeze))
        lam_t = lam * (t < T_freeze)
        k_design = [kk + (lam - lam_t) for kk in consts["k"]]
    else:
        mu = ca.exp(lam * t)
    mu2 = mu * mu
    N = ca.SX(0)

    def nussbaum_of(xi):
        from ..model.nussbaum import XI  # the symbol of every Nussbaum expression

        return engine.from_sympy(core.nussbaum.expr, {XI: ca.fmax(xi, 0)})

    if core.backstepping:
        q = core.q
        G = [[consts["Gamma"][r * q + c] for c in range(q)] for r in range(q)]
        graph = design_graph(core.system, core.factorization, core.quad_nodes, core.printed_psi)
        z, kappa, tau = graph.sx(x, xc[:q], mu, k_design, lam_t, consts["delta"][0],
                                 consts["eps_psi"][0], G)
        f = dead_zone_factor(z, consts["dead_zone"][0])
        dth = [f * sum((G[r][c] * tau[c] for c in range(q)), ca.SX(0)) for r in range(q)]
        last = xc[q]
        if core.kind == "theorem1":
            ubar = -kappa * z[-1]
            u = last * ubar
            dlast = f * (-consts["gamma_rho"][0] * core.direction * mu2 * z[-1] * ubar)
            xi_dot = ca.SX(0)
            extra = [last]
        else:
            ubar = kappa * z[-1]
            N = nussbaum_of(last)
            u = N * ubar
            dlast = f * (mu2 * z[-1] * ubar)  # = f kappa s_n^2 >= 0 (f >= 0)
            xi_dot = dlast
            extra = [last, N]
        ks2 = mu2 * sum((kk * zi * zi for kk, zi in zip(consts["k"], z)), ca.SX(0))
        s = [mu * zi for zi in z]
        V_s = 0.5 * sum((si * si for si in s), ca.SX(0))
        step_out = [u, *dth, dlast, ks2, xi_dot, N]
        outs = [u, *s, *z, kappa, mu, V_s, *extra]
    else:
        xv, a_hat = x[0], xc[0]
        k, delta, gamma_a = consts["k"][0], consts["delta"][0], consts["gamma_a"][0]
        da = gamma_a * mu2 * xv**3  # a_hat' = gamma_a mu s x^2
        if core.kind == "example_c":
            kappa = 0.5 * ((a_hat * xv) ** 2 + 1) + 0.5 * delta * (xv**2 + 1)
            ubar = (k + lam + kappa) * xv
            N = nussbaum_of(xc[1])
            u = N * ubar
            dxi = mu2 * xv * ubar
            step_out = [u, da, dxi, k * mu2 * xv * xv, dxi, N]
            outs = [u, mu * xv, mu, kappa, N]
        else:
            d = delta * consts["damping"][0]
            u = -(k + lam) * xv - a_hat * xv**2 - 0.5 * d * (xv**3 + xv)
            step_out = [u, da, k * mu2 * xv * xv, ca.SX(0), ca.SX(0)]
            outs = [u, mu * xv, mu]
    inputs = [t, *x, *xc, p]
    name = f"{core.kind}_n{ni}"
    fns = (engine.Function(name + "_step", inputs, step_out),
           engine.Function(name + "_out", inputs, outs))
    cache[key] = fns
    return fns


_SCALAR_CACHE: dict = {}


def _make_sys(core: _Law, params: dict, name: str) -> ct.NonlinearIOSystem:
    name = check_name(name, "name", "the controller's name in the loop")
    for pname, _ in core.pnames:  # every constant checked as a param, once, here
        core.check_param(pname, params[core.prefix + pname])
    core.defaults = core.constants(params)
    if core.backstepping:
        kappa = core.reference_kappa(params)
        if not kappa < KAPPA_WARN:
            warnings.warn(
                f"{name}: the final gain kappa is {kappa:.3g} at the origin (n = {core.n}, "
                f"delta = {core.delta:g}): the paper's nonlinear damping compounds with n, and a "
                f"loop with gains beyond {KAPPA_WARN:.0e} is numerically meaningless (stiffness "
                "past what double precision and the solver tolerances resolve). Smaller delta, "
                "larger eps_psi or smaller k reduce it; see the gain-growth table in the docs",
                RuntimeWarning, stacklevel=3)
    sys = ct.nlsys(core.updfcn, core.outfcn, inputs=core.inputs, outputs=core.outputs,
                   states=core.states, name=name, params=frozen(params))
    sys._adaptivebook = {"role": "controller", "core": core, "kind": core.kind,
                         "prefix": core.prefix, "nussbaum": core.nussbaum}
    return sys


def _check_design(system, lam, delta, k, eps_psi, Gamma, allow_zero: bool):
    """The checks Theorems 1 and 2 share: lambda, delta, k_i, epsilon_psi, Gamma."""
    if not isinstance(system, StrictFeedback):
        raise TypeError("system must be an adaptivebook.StrictFeedback (the class (1))")
    return (check_lam(lam, allow_zero=allow_zero), check_gains(k, system.n),
            check_delta(delta),
            check_positive(eps_psi, "eps_psi", "Young weight epsilon_psi in (u4.2)"),
            check_gamma(Gamma, system.q))


def _check_factorization(factorization):
    if factorization not in FACTORIZATIONS:
        raise ValueError(f"factorization={factorization!r}: choose one of {FACTORIZATIONS}")
    return factorization


def _theorem1(system, lam, delta, k, Gamma, rho_hat0, eps_psi, gamma_rho, theta_hat0,
              direction, name, prefix, printed_psi, factorization, allow_lambda_zero,
              mu_max=math.inf, dead_zone=0.0, quad_nodes=8):
    lam, kk, delta, eps_psi, G = _check_design(system, lam, delta, k, eps_psi, Gamma,
                                               allow_zero=allow_lambda_zero)
    q = system.q
    gamma_rho = check_positive(gamma_rho, "gamma_rho", "adaptation gain of (adaptive4.2)")
    rho0 = check_real(rho_hat0, "rho_hat0")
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
    th0 = check_vector(theta_hat0, q, "theta_hat0")
    core = _Law("theorem1", prefix, system, direction=direction,
                factorization=_check_factorization(factorization), printed_psi=printed_psi,
                allow_lambda_zero=allow_lambda_zero, quad_nodes=quad_nodes)
    params = {prefix + "k": np.array(kk), prefix + "lam": lam, prefix + "delta": delta,
              prefix + "eps_psi": eps_psi, prefix + "Gamma": G, prefix + "gamma_rho": gamma_rho,
              prefix + "theta_hat0": th0, prefix + "rho_hat0": rho0}
    params.update(_remedy_params(prefix, mu_max, dead_zone))
    return _make_sys(core, params, name)


def _remedy_params(prefix, mu_max, dead_zone) -> dict:
    """The two remedies' params, validated (docs/limitations.md)."""
    return {prefix + "mu_max": check_mu_max(mu_max, "mu_max"),
            prefix + "dead_zone": check_dead_zone(dead_zone, "dead_zone")}



def theorem1_controller(system: StrictFeedback, lam: float, delta: float, k, Gamma,
                        rho_hat0: float, eps_psi: float = 1.0, gamma_rho: float = 1.0,
                        theta_hat0=0.0, direction: int | None = None, name: str = "ctrl",
                        prefix: str = "ctrl_", printed_psi: bool = False,
                        factorization: str = "structural", mu_max: float = math.inf,
                        dead_zone: float = 0.0, quad_nodes: int = 8):
    r"""Theorem 1: known control direction, adaptive estimate :math:`\hat\rho` of :math:`1/\ell_b`.

    :math:`\bar u = -\kappa z_n`, :math:`u = \hat\rho\,\bar u` (u4.1 (32)),
    :math:`\dot{\hat\theta} = \Gamma\tau_n` (adaptive4.1 (34)) and
    :math:`\dot{\hat\rho} = -\gamma_\rho\operatorname{sgn}(b)\,\mu s_n\bar u`
    (adaptive4.2 (33)).

    Every constant (``k``, ``lam``, ``delta``, ``eps_psi``, ``Gamma``,
    ``gamma_rho``) and the initial estimates are python-control params named
    ``<prefix><name>``: change them through ``params=`` without rebuilding.

    Parameters
    ----------
    system : StrictFeedback
        The system class (1) the design is derived for.
    lam : float
        :math:`\lambda > 0`: the states decay at least like :math:`e^{-\lambda t}`.
    delta : float
        Known radius of the variation of :math:`\theta(t)` (Assumption 1).
    k : float or sequence of float
        :math:`k_1, \dots, k_n > 0`.
    Gamma : float, vector or matrix
        Adaptation gain, symmetric positive definite.
    rho_hat0 : float
        :math:`\hat\rho(0)`; its sign must be the control direction sgn(b).
    eps_psi : float
        Young weight :math:`\epsilon_\psi > 0` in (u4.2) and (40); the paper does not state it.
    gamma_rho : float
        Adaptation gain of (adaptive4.2); the paper does not state it.
    theta_hat0 : float or sequence
        :math:`\hat\theta(0)`.
    direction : {None, +1, -1}
        The known control direction sgn(b); ``None`` (the default) takes sgn(rho_hat0).
    name : str
        The system's name in interconnections.
    prefix : str
        Prefix of its params, ``"ctrl_"`` by default.
    printed_psi : bool
        Build (psi) as printed, without ``Gamma`` (erratum 1), for comparison only.
    factorization : {"structural", "hadamard"}
        The choice of ``W_i`` and ``psibar`` (see :mod:`adaptivebook.synthesis.design`).
    mu_max : float
        Freeze the scaling at ``mu_max >= 1``: :math:`\mu = e^{\lambda \min(t, T)}`
        with :math:`T = \ln(\mu_\max)/\lambda`, and the recursion sees ``lambda`` before
        ``T`` and 0 after (:math:`\dot\mu = \lambda(t) \mu`). Each side of ``T`` is a valid
        design (its dissipation inequality holds), but :math:`z_2, \dots, z_n` and ``V``
        jump at ``T``; the :math:`e^{-\lambda t}` decay is given up after ``T``, and
        with it the finite float64 horizon. ``inf`` (the default): the paper's
        scaling. See the docs page "Limitations and remedies".
    dead_zone : float
        :math:`d_0 \ge 0`: every adaptation law (:math:`\dot{\hat\theta}`, :math:`\dot{\hat\rho}`,
        :math:`\dot\xi`) is multiplied by :math:`f = \max(0, 1 - d_0/|z|)` (:math:`|z|` of the
        unscaled ``z``): adaptation stops in the ball :math:`|z| \le d_0`, so noise of
        that size no longer drives the estimates. The dissipation inequality
        is then NOT claimed (the parameter-error terms no longer cancel inside
        the zone). ``0`` (the default): no dead zone, :math:`f = 1` exactly.
    quad_nodes : int
        Gauss-Legendre nodes (1..64) of the factorization :math:`\phi_i = \Phi_i^\top x` of a
        regressor that sympy cannot factor exactly (polynomials and quotients such as
        ``x1*cos(x1)`` are exact; ``tanh(x3)`` is not): the quadrature's error grows like
        :math:`|x|^{2m+1}` (bound in :func:`adaptivebook.synthesis.design.hadamard`; measure
        it with :func:`~adaptivebook.synthesis.design.factorization_error`), so raise it for
        runs through large states.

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
    >>> frozen = ab.theorem1_controller(ab.wingrock_system(), lam=0.6, delta=0.6, k=[1, 1],
    ...                                 Gamma=1e-3, rho_hat0=-0.3, mu_max=100.0, dead_zone=1e-3)
    >>> frozen.params["ctrl_mu_max"], frozen.params["ctrl_dead_zone"]
    (100.0, 0.001)
    """
    return _theorem1(system, lam, delta, k, Gamma, rho_hat0, eps_psi, gamma_rho, theta_hat0,
                     direction, name, prefix, printed_psi, factorization, False, mu_max,
                     dead_zone, quad_nodes)


def asymptotic_controller(system: StrictFeedback, delta: float, k, Gamma, rho_hat0: float,
                          eps_psi: float = 1.0, gamma_rho: float = 1.0, theta_hat0=0.0,
                          direction: int | None = None, name: str = "ctrl",
                          prefix: str = "ctrl_", factorization: str = "structural",
                          mu_max: float = math.inf, dead_zone: float = 0.0,
                          quad_nodes: int = 8):
    r"""Controller 1 of Section V: Theorem 1 with :math:`\lambda = 0`.

    The paper's remark after Theorem 1 states that with :math:`\lambda = 0` it is
    the congelation-of-variables controller of Chen & Astolfi (asymptotic,
    not exponential). Parameters as in :func:`theorem1_controller`
    (``mu_max`` has no effect with :math:`\lambda = 0`: :math:`\mu = 1` throughout).

    Examples
    --------
    >>> import adaptivebook as ab
    >>> ctrl = ab.asymptotic_controller(ab.wingrock_system(), delta=0.6, k=1, Gamma=1e-3,
    ...                                 rho_hat0=-0.3)
    >>> ctrl.params["ctrl_rho_hat0"], ctrl.params["ctrl_lam"]
    (-0.3, 0.0)
    """
    return _theorem1(system, 0.0, delta, k, Gamma, rho_hat0, eps_psi, gamma_rho, theta_hat0,
                     direction, name, prefix, False, factorization, True, mu_max, dead_zone,
                     quad_nodes)


def theorem2_controller(system: StrictFeedback, lam: float, delta: float, k, Gamma,
                        nussbaum: NussbaumFunction = sin_exp, eps_psi: float = 1.0,
                        theta_hat0=0.0, xi0: float = 0.0, name: str = "ctrl",
                        prefix: str = "ctrl_", allow_non_enhanced: bool = False,
                        printed_psi: bool = False, factorization: str = "structural",
                        mu_max: float = math.inf, dead_zone: float = 0.0,
                        quad_nodes: int = 8):
    r"""Theorem 2: unknown control direction and magnitude, Nussbaum gain ``N(xi)``.

    :math:`\bar u = \kappa z_n`, :math:`\dot\xi = \mu s_n\bar u = \kappa s_n^2 \ge 0`,
    :math:`u = N(\xi)\,\bar u` (u5.1 (46)). Parameters as in :func:`theorem1_controller`
    (including the remedies ``mu_max`` and ``dead_zone``, and ``quad_nodes``; with the dead zone
    :math:`\dot\xi = f \kappa s_n^2` stays :math:`\ge 0`), plus the enhanced Nussbaum
    function and :math:`\xi(0) \ge 0`.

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
        raise TypeError("nussbaum must be an adaptivebook.model.nussbaum.NussbaumFunction")
    allow_non_enhanced = check_flag(allow_non_enhanced, "allow_non_enhanced")
    if not nussbaum.enhanced and not allow_non_enhanced:
        raise ValueError(
            f"{nussbaum.name} is not an enhanced Nussbaum function (Definition 1), so Lemma 1 "
            "does not apply; pass allow_non_enhanced=True to try it anyway"
        )
    xi0 = check_xi0(xi0)
    th0 = check_vector(theta_hat0, q, "theta_hat0")
    core = _Law("theorem2", prefix, system, nussbaum=nussbaum,
                factorization=_check_factorization(factorization), printed_psi=printed_psi,
                quad_nodes=quad_nodes)
    params = {prefix + "k": np.array(kk), prefix + "lam": lam, prefix + "delta": delta,
              prefix + "eps_psi": eps_psi, prefix + "Gamma": G,
              prefix + "theta_hat0": th0, prefix + "xi0": xi0}
    params.update(_remedy_params(prefix, mu_max, dead_zone))
    return _make_sys(core, params, name)


# ----------------------------------------------------------------------------- Section III
def example_a_controller(lam: float, k: float = 1.0, gamma_a: float = 1.0, a_hat0: float = 0.0,
                         name: str = "ctrl", prefix: str = "ctrl_"):
    r"""Section III-A (u3.1): adaptive scaling for :math:`\dot x = u + a x^2`, ``a`` constant.

    :math:`u = -(k+\lambda) x - \hat a x^2`, :math:`\dot{\hat a} = \gamma_a \mu s x^2`;
    :math:`\dot V = -k s^2` (dV3.1.1).
    ``lam = 0`` is the classical adaptive law (Remark 3).

    Examples
    --------
    >>> from adaptivebook.laws.regulation import example_a_controller
    >>> ctrl = example_a_controller(lam=1.0)
    >>> ctrl.output_labels
    ['u', 's', 'mu']
    """
    return _certainty_equivalence_law("example_a", lam, 0.0, k, gamma_a, a_hat0, False, name,
                                      prefix, "(u3.1)")


def example_b_controller(lam: float, delta: float, k: float = 1.0, gamma_a: float = 1.0,
                         a_hat0: float = 0.0, damping: bool = True, name: str = "ctrl",
                         prefix: str = "ctrl_"):
    r"""Section III-B (u): congelation of variables for :math:`\dot x = u + a(t) x^2`.

    :math:`u = -(k+\lambda) x - \hat a x^2 - \delta/2 (x^3 + x)`: the last term, sized by
    the known radius :math:`\delta \ge |a(t) - \ell_a|`, dominates
    :math:`\mu \Delta_a s x^2 = \Delta_a s^2 x`. ``damping=False`` leaves it out
    (to watch the argument fail; it is the param ``ctrl_damping`` = 1 or 0).

    Examples
    --------
    >>> from adaptivebook.laws.regulation import example_b_controller
    >>> example_b_controller(lam=1.0, delta=0.5).params["ctrl_delta"]
    0.5
    """
    return _certainty_equivalence_law("example_b", lam, delta, k, gamma_a, a_hat0, damping,
                                      name, prefix, "(u3.2)")


def _certainty_equivalence_law(kind, lam, delta, k, gamma_a, a_hat0, damping, name, prefix,
                               eq):
    """(u3.1) and (u): with ``delta = 0`` the congelation law is the classical one (Remark 3)."""
    lam = check_lam(lam, allow_zero=True)
    k = check_positive(k, "k", f"k > 0 in {eq}")
    delta = check_delta(delta)
    p = prefix
    params = {p + "gamma_a": check_positive(gamma_a, "gamma_a", f"adaptation gain in {eq}"),
              p + "a_hat0": check_real(a_hat0, "a_hat0"), p + "k": k, p + "lam": lam,
              p + "delta": delta, p + "damping": _flag(damping, "damping")}
    return _make_sys(_Law(kind, prefix), params, name)


def example_c_controller(lam: float, delta: float, k: float = 1.0, gamma_a: float = 1.0,
                         nussbaum: NussbaumFunction = sin_exp, a_hat0: float = 0.0,
                         xi0: float = 0.0, name: str = "ctrl", prefix: str = "ctrl_",
                         allow_non_enhanced: bool = False):
    r"""Section III-C (u3.3), (u3.3.1): unknown :math:`b(t)` for :math:`\dot x = b(t) u + a(t) x^2`.

    :math:`u = N(\xi) \bar u`, :math:`\bar u = (k + \lambda + \kappa) x` with
    :math:`\kappa = ((\hat a x)^2 + 1)/2 + \delta (x^2 + 1)/2 > 0`, and
    :math:`\dot\xi = \mu s \bar u = (k + \lambda + \kappa) s^2 \ge 0` as Lemma 1 requires.

    Examples
    --------
    >>> from adaptivebook.laws.regulation import example_c_controller
    >>> example_c_controller(lam=1.0, delta=0.5).state_labels
    ['a_hat', 'xi']
    """
    lam = check_lam(lam, allow_zero=True)
    k = check_positive(k, "k", "k > 0 in (u3.3.1)")
    delta = check_delta(delta)
    if not isinstance(nussbaum, NussbaumFunction):
        raise TypeError("nussbaum must be an adaptivebook.model.nussbaum.NussbaumFunction")
    allow_non_enhanced = check_flag(allow_non_enhanced, "allow_non_enhanced")
    if not nussbaum.enhanced and not allow_non_enhanced:
        raise ValueError(f"{nussbaum.name} is not an enhanced Nussbaum function (Definition 1)")
    xi0 = check_xi0(xi0)
    p = prefix
    params = {p + "gamma_a": check_positive(gamma_a, "gamma_a", "adaptation gain in (u3.3.1)"),
              p + "a_hat0": check_real(a_hat0, "a_hat0"), p + "xi0": xi0, p + "k": k,
              p + "lam": lam, p + "delta": delta}
    return _make_sys(_Law("example_c", prefix, nussbaum=nussbaum), params, name)


# ----------------------------------------------------------------------------- helpers
def controller_info(sys) -> dict:
    """What adaptivebook knows about a controller it built (empty dict otherwise)."""
    info = getattr(sys, "_adaptivebook", {})
    return info if info.get("role") == "controller" else {}


def initial_state(sys, params: dict | None = None) -> np.ndarray:
    """The controller's initial state from its params (``theta_hat0``, ``rho_hat0``/``xi0``).

    Examples
    --------
    >>> from adaptivebook.laws.regulation import example_a_controller
    >>> from adaptivebook.laws.regulation import initial_state
    >>> initial_state(example_a_controller(lam=1.0, a_hat0=0.5)).tolist()
    [0.5]
    """
    info = controller_info(sys)
    if not info:
        raise ValueError(f"{sys.name} is not an adaptivebook controller")
    merged = dict(sys.params)
    if params:
        merged.update({k: v for k, v in params.items() if k in merged})
    return info["core"].initial_state(merged)
