r"""Output tracking of :math:`y_r(t)`: exact where the mathematics allows it, practical where not.

The paper regulates the states of (1) to zero. Here the output :math:`y = x_1`
follows a reference :math:`y_r(t)` whose first ``n`` derivatives are known
(derivation and proofs: the docs page "Tracking"). The error coordinates are

.. math::

    z_1 = x_1 - y_r, \quad
    z_i = x_i - \alpha_{i-1}(x_1, \dots, x_{i-1}, \hat\theta, \mu, y_r, \dots, y_r^{(i-1)}),

:math:`s_i = \mu z_i` with :math:`\mu = e^{\lambda \min(t, T)}` (:math:`T = \ln(\mu_\max)/\lambda`
freezes the scaling; ``mu_max = inf`` never does), and every virtual control
gains the reference terms :math:`\sum_k \partial\alpha_{i-1}/\partial y_r^{(k)}\, y_r^{(k+1)}`.

======================================  ===============================================
factory                                 last step; what it guarantees
======================================  ===============================================
exact_tracking_controller               :math:`u = \hat\rho \bar u`,
                                        :math:`\bar u = -(k_n+\lambda) z_n - \psi`;
                                        constant ``theta, b``:
                                        :math:`\dot V = -\sum c_i s_i^2`
nussbaum_tracking_controller            :math:`u = N(\xi) \bar u`,
                                        :math:`\bar u = (k_n+\lambda) z_n + \psi`;
                                        constant ``theta, b``:
                                        :math:`\dot V = \dots + (bN+1) \dot\xi`
practical_tracking_controller           :math:`\bar u = -\kappa z_n`, congelation,
                                        damping, leakage; :math:`\theta(t), b(t)`:
                                        a residual set (bound below)
practical_nussbaum_tracking_controller  :math:`u = N(\xi) \kappa z_n`,
                                        :math:`\dot\xi = \kappa s_n^2 \ge 0`, leakage on
                                        theta_hat only; :math:`\theta(t), b(t)` of
                                        unknown sign: bounds below (finite horizon)
======================================  ===============================================

Each controller is a ``control.NonlinearIOSystem`` with inputs ``x1..xn``
(the plant's state names), ``yr, yr_d1, ..., yr_d<n>``, output ``u`` first,
then ``e`` (= ``z_1``), ``s_i``, ``z_i``, ``mu``, :math:`V_s = |s|^2/2` and the
adaptive state. Its law is two CasADi expression graphs (derivatives by
automatic differentiation); every constant is a param ``ctrl_...``.

References: :func:`reference_model` (a stable linear filter of order
``n + 1`` from a command ``r``, exact derivatives from its states) and
:func:`sine_reference` (a sum of sines, no input). :func:`tracking_loop`
interconnects plant, controller and reference (and a command) by signal
name; :func:`simulate_tracking` integrates such a loop, restarting at every
jump of the plant's parameters, of the command and at the freezing time ``T``.
"""

from __future__ import annotations

import math
import warnings

import casadi as ca
import control as ct
import numpy as np

from ..core import engine
from ..core.errors import SimulationError
from ..core.params import frozen
from ..core.params import merged_params as _merged
from ..core.results import Dissipation, signal
from ..core.validation import (
    HorizonWarning,
    InputError,
    check_positive,
    check_real,
    check_real_array,
    check_vector,
    user_stacklevel,
)
from ..loop.connect import Loop, connect, loop_of
from ..model import blocks as _blocks
from ..model.nussbaum import XI, NussbaumFunction, sin_exp
from ..model.references import (
    SquareWave,
    command_system,
    reference_model,
    reference_names,
    sine_reference,
)
from ..model.systems import StrictFeedback, plant_signals
from ..synthesis.design import recursion
from .base import (
    GraphLaw,
    check_dead_zone,
    check_delta,
    check_gains,
    check_gamma,
    check_lam,
    check_mu_max,
    check_xi0,
    law_of,
)
from .regulation import dead_zone_factor

__all__ = [
    "exact_tracking_controller",
    "nussbaum_tracking_controller",
    "practical_tracking_controller",
    "practical_nussbaum_tracking_controller",
    "practical_nussbaum_bound",
    "reference_model",
    "sine_reference",
    "SquareWave",
    "tracking_loop",
    "lyapunov",
    "dissipation",
    "practical_bound",
    "reference_names",
    "adaptation_rate",
]


# ----------------------------------------------------------------------------- the law
_KINDS = ("exact", "nussbaum", "practical", "practical_nussbaum")
_NUSSBAUM_KINDS = ("nussbaum", "practical_nussbaum")  # last state xi, u = N(xi) ubar
_PRACTICAL_KINDS = ("practical", "practical_nussbaum")  # damping, leakage, finite mu_max


#: ``{back end: (rtol, atol)}`` of the exact Nussbaum tracking design when ``simulate`` is
#: given none. Its identity is checked relative to V(0), and a wrong first direction of
#: N(xi) moves V by 2600 V(0) (sin(xi) exp(xi^2), b = +1.5): at the back ends' global
#: defaults the scalar loop kept it to 9.0e-6 (scipy, 1e-9/1e-14) and 2.7e-6 (CVODES,
#: 1e-11/1e-18) where the checks ask 1e-6. Measured on the 12 loops of
#: benchmarks/bench_default_tolerances.py (n = 1, 2, 3; b = +-1.5; SinExp and SquareCos):
#: worst 3.7e-8 on scipy and 3.4e-7 on CVODES at these; CVODES at 1e-12/1e-18 and below
#: exceeds its step budget on two n = 3 loops (CV_TOO_MUCH_WORK), hence atol 1e-14 there
NUSSBAUM_TOLERANCES = {"scipy": (3e-11, 1e-16), "sundials": (5e-13, 1e-14)}


class _TrackingLaw(GraphLaw):
    """A tracking controller's law: two graphs on ``[t, x, y_r.., states, p]``.

    ``step`` gives ``[u, states', r_diss, xi', N]`` (``r_diss = sum_i (k_i +
    lambda - lambda(t)) s_i^2``, the dissipation rate of the proof), ``out``
    the outputs. The constant vector ``p`` is built from the params by
    :meth:`pvector` (``mu_max`` enters as the freezing time ``T``).
    """

    @property
    def title(self) -> str:
        return f"the {self.kind.replace('_', ' ')} tracking law"

    @property
    def assumes_constant(self) -> bool:  # exact designs: constant theta and b, no damping
        return self.kind not in _PRACTICAL_KINDS

    def assumed_direction(self, consts: dict) -> int:
        return 0 if self.kind in _NUSSBAUM_KINDS else self.direction

    def __init__(self, kind, system, prefix, direction=1, nussbaum=None):
        self.kind, self.system, self.prefix = kind, system, prefix
        self.direction, self.nussbaum = int(direction), nussbaum
        n, q = system.n, system.q
        self.n, self.q = n, q
        nuss, pract = kind in _NUSSBAUM_KINDS, kind in _PRACTICAL_KINDS
        self.pnames = [("k", n), ("lam", 1), ("mu_max", 1), ("Gamma", q * q)]
        if not nuss:
            self.pnames.append(("gamma_rho", 1))
        if kind == "practical":
            self.pnames += [("delta", 1), ("eps_w", 1), ("eps_psi", 1), ("sigma", 1),
                            ("sigma_rho", 1), ("theta_hat0", q), ("rho_hat0", 1)]
        if kind == "practical_nussbaum":  # no rho_hat: the leakage acts on theta_hat only
            self.pnames += [("delta", 1), ("eps_w", 1), ("eps_psi", 1), ("sigma", 1),
                            ("theta_hat0", q), ("dead_zone", 1)]
        last = "xi" if nuss else "rho_hat"
        self.states = [f"theta_hat{j + 1}" for j in range(q)] + [last]
        self.nstates = len(self.states)
        self.ref_inputs = reference_names(n)
        self.inputs = system.state_names + self.ref_inputs
        self.outputs = (["u", "e"] + [f"s{i + 1}" for i in range(n)]
                        + [f"z{i + 1}" for i in range(n)] + ["mu", "V_s", last]
                        + (["N"] if nuss else [])
                        + (["kappa"] if pract else []) + ["psi"]
                        + [f"w{i + 1}_{c + 1}" for i in range(n) for c in range(q)])
        self.vector_params = ("k", "theta_hat0")
        self._init_runtime()

    # params (schema, cache and pickling: adaptivebook.laws.base.Law) ---------------------------
    def check_param(self, name, value):
        p, n, q = self.prefix + name, self.n, self.q
        if name == "k":
            return np.asarray(check_gains(value, n, p))
        if name == "lam":
            return np.array([check_lam(value, True, p)])
        if name == "mu_max":
            return np.array([check_mu_max(value, p, self.kind in _PRACTICAL_KINDS)])
        if name == "Gamma":
            return check_gamma(value, q, p).ravel()
        if name == "gamma_rho":
            return np.array([check_positive(value, p, "adaptation gain of rho_hat")])
        if name == "delta":
            return np.array([check_delta(value, p)])
        if name in ("eps_w", "eps_psi"):
            return np.array([check_positive(value, p, "Young weight of the nonlinear damping")])
        if name in ("sigma", "sigma_rho"):
            return np.array([check_positive(
                value, p, "leakage rate: without it the estimates may drift under the leftover "
                "of theta(t), b(t) and no bound holds")])
        if name == "dead_zone":
            return np.array([check_dead_zone(value, p)])
        if name == "xi0":  # not a graph constant: the initial state of the Nussbaum argument
            return np.array([check_xi0(value, p)])
        if name == "theta_hat0":
            return check_vector(value, q, p)
        if name == "rho_hat0":
            v = check_real(value, p)
            if v == 0 or not math.isfinite(v) or np.sign(v) != self.direction:
                raise ValueError(f"{p}={value} must be finite, nonzero and of the sign of b "
                                 f"(direction {self.direction}, Assumption 2)")
            return np.array([v])
        raise KeyError(name)  # pragma: no cover

    def _build_graphs(self):
        return _tracking_graphs(self)

    def build_loop(self, plant, controller, reference, **kw):
        """The loop :func:`~adaptivebook.sim.simulator.closed_loop` builds for this law."""
        return tracking_loop(plant, controller, reference, **kw)

    def sx(self, t, x, y, xc, p):
        flat = ca.vertcat(t, *x, *y, *xc, p)
        step, out = self.graphs
        return step.graph.call([flat])[0], out.graph.call([flat])[0]

    # the run (the contract of laws.base.Law) ----------------------------------------------
    run_title = "Tracking simulation"

    def initial_state(self, params: dict) -> np.ndarray:
        """``theta_hat0`` and ``rho_hat0`` (or ``xi0``) under ``params``."""
        return _state0(self, params)

    def horizon(self, params: dict, t0: float, tf: float, x0, rtol: float, atol: float,
                loop=None, X0=None):
        """Warn before exact tracking stiffens: its adaptation rate along the reference
        (:func:`adaptation_rate`) past :data:`STIFF_ADAPTATION`; return ``why(t)``."""
        return _stiffening(self, self.constants(params), self.freeze_time(params), tf,
                           params=params, loop=loop, X0=X0, t0=t0)

    def default_tolerances(self, backend: str):
        """The exact Nussbaum design's own defaults (:data:`NUSSBAUM_TOLERANCES`); the back
        end's for the others.

        Examples
        --------
        >>> import adaptivebook as ab
        >>> from adaptivebook.laws.tracking import nussbaum_tracking_controller
        >>> from adaptivebook.laws.base import law_of
        >>> ctrl = nussbaum_tracking_controller(ab.scalar_system(), lam=0.5, k=1, Gamma=1.0)
        >>> law_of(ctrl).default_tolerances("scipy")
        (3e-11, 1e-16)
        """
        return NUSSBAUM_TOLERANCES.get(backend) if self.kind == "nussbaum" else None

    def diagnose(self, t, xc, x, params) -> str:
        if self.nussbaum is not None and abs(float(xc[-1])) > self.nussbaum.xi_max:
            return (f"the Nussbaum gain N(xi) overflows at xi = {float(xc[-1]):.4g} "
                    f"(|xi| > {self.nussbaum.xi_max:.4g})")
        return ""

    # the claims (the contract of laws.base.Law) -------------------------------------------
    family = "tracking"
    quadratures = ("int_rate", "int_bN1_xi_dot")

    def lyapunov(self, res, l_theta=None, l_b=None) -> np.ndarray:
        return lyapunov(res, l_theta=l_theta, l_b=l_b)

    def dissipation(self, res, l_theta=None, l_b=None) -> Dissipation:
        return dissipation(res, l_theta=l_theta, l_b=l_b)

    def error_signals(self, loop) -> list:
        """The tracking error :math:`e = x_1 - y_r`."""
        return ["e"]

    def summary_terms(self, res) -> dict:
        th = [signal(res, f"theta_hat{j + 1}") for j in range(self.q)]
        last = self.states[-1]
        return {"theta_hat_final": [float(v[-1]) for v in th],
                "max_abs_theta_hat": float(max(np.max(np.abs(v)) for v in th)),
                f"{last}_final": float(signal(res, last)[-1])}


_GRAPHS: dict = {}


def _tracking_graphs(core: _TrackingLaw):
    system = core.system
    key = ("tracking", core.kind, core.direction,
           core.nussbaum.key() if core.nussbaum is not None else None)  # by content
    cache = system._cache
    if key in cache:
        return cache[key]
    n, q = core.n, core.q
    t = ca.SX.sym("t")
    x = engine.symbols("x", n)
    y = [ca.SX.sym(s) for s in core.ref_inputs]
    xc = engine.symbols("xc", core.nstates)
    p = ca.SX.sym("p", core.n_p)
    c, j = {}, 0
    for name, size in core.pnames:
        c[name] = [p[j + m] for m in range(size)]
        j += size
    lam, T = c["lam"][0], c["mu_max"][0]  # mu_max's slot holds T = ln(mu_max)/lam
    G = [[c["Gamma"][r * q + cc] for cc in range(q)] for r in range(q)]
    mu_s, lamt_s = ca.SX.sym("mu"), ca.SX.sym("lamt")
    practical = core.kind in _PRACTICAL_KINDS
    th = xc[:q]
    damp_w = leak = None  # exact designs: no damping, no leakage
    if practical:  # damping d |w_i|^2, d = delta eps_w / 2; leakage sigma (theta_hat - theta_hat0)
        damp_w = 0.5 * c["delta"][0] * c["eps_w"][0]
        leak = [c["sigma"][0] * (th[r] - c["theta_hat0"][r]) for r in range(q)]
    mapping = dict(zip(system.states, x))
    phi = [[engine.from_sympy(system.phi[i, cc], mapping) for cc in range(q)] for i in range(n)]
    # Section IV's recursion with alpha_0 = y_r, mu' = lamt mu, the damping and the leakage
    d = recursion(x, th, mu_s, c["k"], lam, G, phi, reference=y, mu_rate=lamt_s, leak=leak,
                  damp_w=damp_w)
    z, psi, w_n, tau_n = d["z"], d["psi"], d["w"][-1], d["tau"][-1]
    kn = c["k"][-1]
    last = xc[q]
    m2 = mu_s * mu_s
    N = ca.SX(0)
    if core.kind == "exact":
        ubar = -(kn + lam) * z[-1] - psi
        u = last * ubar
        dlast = -c["gamma_rho"][0] * core.direction * m2 * z[-1] * ubar
        xi_dot = ca.SX(0)
    elif core.kind == "nussbaum":
        ubar = (kn + lam) * z[-1] + psi
        N = engine.from_sympy(core.nussbaum.expr, {XI: last})
        u = N * ubar
        dlast = m2 * z[-1] * ubar
        xi_dot = dlast
    kappa = None
    if practical:
        wn2 = sum((wc * wc for wc in w_n), ca.SX(0))
        kappa = kn + lam + damp_w * wn2 + 0.5 * c["eps_psi"][0] * psi * psi
    if core.kind == "practical":
        ubar = -kappa * z[-1]
        u = last * ubar
        dlast = (-c["gamma_rho"][0] * core.direction * m2 * z[-1] * ubar
                 - c["sigma_rho"][0] * (last - c["rho_hat0"][0]))
        xi_dot = ca.SX(0)
    elif core.kind == "practical_nussbaum":
        # Theorem 2's last step with the tracking recursion: xi' = mu s_n ubar = kappa s_n^2
        # >= 0 (no leakage on xi), so the enhanced-Nussbaum argument of Lemma 1 still applies
        # (a dead zone d0 > 0 multiplies xi' by f = max(0, 1 - d0/|z|) >= 0: still >= 0)
        ubar = kappa * z[-1]
        N = engine.from_sympy(core.nussbaum.expr, {XI: last})
        u = N * ubar
        dlast = dead_zone_factor(z, c["dead_zone"][0]) * m2 * z[-1] * ubar
        xi_dot = dlast
    dth = [sum((G[r][cc] * tau_n[cc] for cc in range(q)), ca.SX(0)) for r in range(q)]
    if leak is not None:
        dth = [dth[r] - leak[r] for r in range(q)]
    rate = sum(((kk + lam - lamt_s) * m2 * zi * zi for kk, zi in zip(c["k"], z)), ca.SX(0))
    s = [mu_s * zi for zi in z]
    V_s = 0.5 * sum((si * si for si in s), ca.SX(0))
    step = [u, *dth, dlast, rate, xi_dot, N]
    outs = ([u, z[0], *s, *z, mu_s, V_s, last] + ([N] if core.kind in _NUSSBAUM_KINDS else [])
            + ([kappa] if kappa is not None else []) + [psi]
            + [d["w"][i][cc] for i in range(n) for cc in range(q)])
    # mu = e^(lambda min(t, T)), mu' = lambda(t) mu with lambda(t) = lambda before T, 0 after
    mu = ca.exp(lam * ca.fmin(t, T))
    lamt = lam * (t < T)
    subst = ca.substitute([ca.vertcat(*step), ca.vertcat(*outs)], [mu_s, lamt_s], [mu, lamt])
    inputs = [t, *x, *y, *xc, p]
    name = f"tracking_{core.kind}_n{n}_q{q}"
    fns = (engine.Function(name + "_step", inputs, [subst[0]]),
           engine.Function(name + "_out", inputs, [subst[1]]))
    cache[key] = fns
    return fns


def _make(core: _TrackingLaw, params: dict, name: str):
    for pname, _ in core.pnames:
        core.check_param(pname, params[core.prefix + pname])
    sys = ct.nlsys(core.updfcn, core.outfcn, inputs=core.inputs, outputs=core.outputs,
                   states=core.states, name=name, params=frozen(params))
    sys._adaptivebook = {"role": "tracking_controller", "core": core, "kind": core.kind,
                         "prefix": core.prefix, "nussbaum": core.nussbaum}
    return sys


def _common(system, lam, k, Gamma, mu_max, prefix, practical=False):
    if not isinstance(system, StrictFeedback):
        raise TypeError("system must be an adaptivebook.StrictFeedback (the class (1))")
    lam = check_lam(lam, True, "lam")
    kk = check_gains(k, system.n)
    G = check_gamma(Gamma, system.q)
    mu_max = check_mu_max(mu_max, "mu_max", practical)
    return {prefix + "k": np.array(kk), prefix + "lam": lam, prefix + "mu_max": mu_max,
            prefix + "Gamma": G}


def _direction(rho_hat0, direction):
    rho0 = check_real(rho_hat0, "rho_hat0")
    if rho0 == 0 or not math.isfinite(rho0):
        raise ValueError("rho_hat0 must be finite and nonzero with the sign of b "
                         "(Assumption 2: the control direction is known)")
    if direction is None:
        direction = int(np.sign(rho0))
    if direction not in (1, -1):
        raise ValueError(f"direction={direction} must be +1 or -1 (the known sgn(b), "
                         "Assumption 2)")
    if np.sign(rho0) != direction:
        raise ValueError(f"rho_hat0={rho0} has the wrong sign for direction={direction} "
                         "(Assumption 2)")
    return rho0, direction


def exact_tracking_controller(system: StrictFeedback, lam: float, k, Gamma, rho_hat0: float,
                              gamma_rho: float = 1.0, theta_hat0=0.0, mu_max: float = math.inf,
                              direction: int | None = None, name: str = "ctrl",
                              prefix: str = "ctrl_"):
    r"""Exact tracking for constant ``theta`` and ``b`` of known sign (certainty equivalence).

    :math:`\bar u = -(k_n + \lambda) z_n - \psi`, :math:`u = \hat\rho \bar u`,
    :math:`\dot{\hat\theta} = \Gamma \tau_n`,
    :math:`\dot{\hat\rho} = -\gamma_\rho \operatorname{sgn}(b) \mu s_n \bar u`.
    For constant ``theta`` and ``b`` the Lyapunov function
    :math:`V=|s|^2/2+\tilde\theta^\top\Gamma^{-1}\tilde\theta/2+|b|(1/b-\hat\rho)^2/(2\gamma_\rho)`
    satisfies :math:`\dot V = -\sum_i (k_i + \lambda - \lambda(t)) s_i^2` exactly, so
    :math:`|y - y_r| \le \sqrt{2 V(0)} e^{-\lambda t}` while mu grows.

    Parameters
    ----------
    system : StrictFeedback
    lam : float
        :math:`\lambda \ge 0`, the guaranteed decay rate (0: classical adaptive tracking).
    k : float or sequence
        :math:`k_i > 0`.
    Gamma : float, vector or matrix
        Adaptation gain, symmetric positive definite.
    rho_hat0 : float
        :math:`\hat\rho(0)`, of the sign of ``b`` (the known direction).
    gamma_rho : float
        Adaptation gain of ``rho_hat``.
    theta_hat0 : float or sequence
        :math:`\hat\theta(0)`.
    mu_max : float
        Freeze ``mu`` when it reaches ``mu_max`` (``inf``: never).
    direction : {None, 1, -1}
        :math:`\operatorname{sgn}(b)`; ``None`` takes the sign of ``rho_hat0``.
    name, prefix : str
        The system's name and the prefix of its params.

    Examples
    --------
    >>> from adaptivebook.laws.tracking import exact_tracking_controller
    >>> import adaptivebook as ab
    >>> c = exact_tracking_controller(ab.wingrock_system(), lam=0.5, k=1, Gamma=0.1,
    ...                               rho_hat0=-0.5)
    >>> c.input_labels
    ['x1', 'x2', 'yr', 'yr_d1', 'yr_d2']
    """
    params = _common(system, lam, k, Gamma, mu_max, prefix)
    rho0, direction = _direction(rho_hat0, direction)
    params.update({prefix + "gamma_rho": check_positive(gamma_rho, "gamma_rho", "adaptation gain"),
                   prefix + "theta_hat0": check_vector(theta_hat0, system.q, "theta_hat0"),
                   prefix + "rho_hat0": rho0})
    return _make(_TrackingLaw("exact", system, prefix, direction), params, name)


def nussbaum_tracking_controller(system: StrictFeedback, lam: float, k, Gamma,
                                 nussbaum: NussbaumFunction = sin_exp, theta_hat0=0.0,
                                 xi0: float = 0.0, mu_max: float = math.inf,
                                 name: str = "ctrl", prefix: str = "ctrl_"):
    r"""Exact tracking for constant ``theta`` and a constant ``b`` of unknown sign.

    :math:`\bar u = (k_n + \lambda) z_n + \psi`, :math:`\dot\xi = \mu s_n \bar u`,
    :math:`u = N(\xi) \bar u`. With
    :math:`V = |s|^2/2 + \tilde\theta^\top \Gamma^{-1} \tilde\theta/2`,
    :math:`\dot V = -\sum_i (k_i + \lambda - \lambda(t)) s_i^2 + (b N(\xi) + 1) \dot\xi`.
    Here :math:`\dot\xi` has no sign (``psi`` does not vanish on the reference), so
    the argument is the classical Nussbaum one for a constant ``b``:
    :math:`\int (b N + 1) \dot\xi = b (\mathcal{N}(\xi) - \mathcal{N}(\xi_0)) + \xi - \xi_0` depends
    on
    :math:`\xi(t)` alone, and ``N`` must be a Nussbaum function on the whole real
    line (:math:`\sin(\xi) e^{\xi^2}` and :math:`\xi^2 \cos(\xi)` are). Parameters as in
    :func:`exact_tracking_controller`.

    Examples
    --------
    >>> from adaptivebook.laws.tracking import nussbaum_tracking_controller
    >>> import adaptivebook as ab
    >>> nussbaum_tracking_controller(ab.scalar_system(), lam=0.5, k=1, Gamma=1.0).state_labels
    ['theta_hat1', 'xi']
    """
    params = _common(system, lam, k, Gamma, mu_max, prefix)
    if not isinstance(nussbaum, NussbaumFunction):
        raise TypeError("nussbaum must be an adaptivebook.model.nussbaum.NussbaumFunction")
    xi0 = check_xi0(xi0)
    params.update({prefix + "theta_hat0": check_vector(theta_hat0, system.q, "theta_hat0"),
                   prefix + "xi0": xi0})
    return _make(_TrackingLaw("nussbaum", system, prefix, 0, nussbaum), params, name)


def practical_tracking_controller(system: StrictFeedback, lam: float, delta: float, k, Gamma,
                                  rho_hat0: float, mu_max: float, eps_w: float = 1.0,
                                  eps_psi: float = 1.0, sigma: float = 0.1,
                                  sigma_rho: float = 0.1, gamma_rho: float = 1.0,
                                  theta_hat0=0.0, direction: int | None = None,
                                  name: str = "ctrl", prefix: str = "ctrl_"):
    r"""Practical tracking for time-varying :math:`\theta(t)`, :math:`b(t)` (congelation).

    Every term that a time-varying :math:`\theta(t)` or :math:`b(t)` leaves is dominated
    by nonlinear damping instead of cancelled: ``alpha_i`` gains
    :math:`-(\delta \epsilon_w/2) |w_i|^2 z_i`, and the last step is
    :math:`\bar u = -\kappa z_n` with
    :math:`\kappa = k_n + \lambda + (\delta \epsilon_w/2) |w_n|^2 + (\epsilon_\psi/2) \psi^2`
    (:math:`b(t) u` may not cancel ``psi``: it would be multiplied by the unknown
    ``Delta_b``), :math:`u = \hat\rho \bar u`. The updates leak towards their
    initial values, :math:`\dot{\hat\theta} = \Gamma \tau_n - \sigma (\hat\theta - \hat\theta_0)`,
    :math:`\dot{\hat\rho} = -\gamma_\rho \operatorname{sgn}(b) \mu s_n \bar u -
    \sigma_\rho (\hat\rho - \hat\rho_0)`, and ``mu`` is frozen at ``mu_max``. Then
    :math:`\dot V \le -c V + R` with :math:`c = \min(2 k_\min, \sigma, \sigma_\rho)` and
    :math:`R = \mu_\max^2 (n \delta/(2 \epsilon_w) + 1/(2 \epsilon_\psi)) + R_\sigma`
    (:func:`practical_bound`), so the error enters the ball of radius
    :math:`\sqrt{2 R/c}/\mu_\max` exponentially. The parameters not listed below are those
    of :func:`exact_tracking_controller`.

    Parameters
    ----------
    delta : float
        Known radius :math:`|\theta(t) - \ell_\theta| \le \delta` (Assumption 1).
    mu_max : float
        Finite bound at which :math:`\mu = e^{\lambda t}` is frozen.
    eps_w, eps_psi : float
        Young weights of the damping terms (larger: smaller residual, larger gains).
    sigma, sigma_rho : float
        Leakage rates of the two update laws (> 0).

    Examples
    --------
    >>> from adaptivebook.laws.tracking import practical_tracking_controller
    >>> import adaptivebook as ab
    >>> c = practical_tracking_controller(ab.wingrock_system(), lam=0.5, delta=0.6, k=1,
    ...                                   Gamma=0.01, rho_hat0=-0.3, mu_max=20.0)
    >>> c.params["ctrl_mu_max"], c.params["ctrl_sigma"]
    (20.0, 0.1)
    """
    params = _common(system, lam, k, Gamma, mu_max, prefix, practical=True)
    rho0, direction = _direction(rho_hat0, direction)
    params.update({
        prefix + "gamma_rho": check_positive(gamma_rho, "gamma_rho", "adaptation gain"),
        prefix + "delta": check_delta(delta),
        prefix + "eps_w": check_positive(eps_w, "eps_w", "Young weight of the damping"),
        prefix + "eps_psi": check_positive(eps_psi, "eps_psi", "Young weight of the damping"),
        prefix + "sigma": check_positive(sigma, "sigma", "leakage rate"),
        prefix + "sigma_rho": check_positive(sigma_rho, "sigma_rho", "leakage rate"),
        prefix + "theta_hat0": check_vector(theta_hat0, system.q, "theta_hat0"),
        prefix + "rho_hat0": rho0})
    return _make(_TrackingLaw("practical", system, prefix, direction), params, name)


def practical_nussbaum_tracking_controller(system: StrictFeedback, lam: float, delta: float, k,
                                           Gamma, mu_max: float,
                                           nussbaum: NussbaumFunction = sin_exp,
                                           eps_w: float = 1.0, eps_psi: float = 1.0,
                                           sigma: float = 0.1, theta_hat0=0.0,
                                           xi0: float = 0.0, allow_non_enhanced: bool = False,
                                           dead_zone: float = 0.0, name: str = "ctrl",
                                           prefix: str = "ctrl_"):
    r"""Practical tracking for time-varying :math:`\theta(t)`, :math:`b(t)` of unknown sign.

    The recursion of :func:`practical_tracking_controller` (congelation of
    variables, nonlinear damping :math:`-(\delta \epsilon_w/2) |w_i|^2 z_i`, frozen
    ``mu``) with Theorem 2's last step:
    :math:`\bar u = \kappa z_n`,
    :math:`\kappa = k_n + \lambda + (\delta \epsilon_w/2) |w_n|^2 + (\epsilon_\psi/2) \psi^2`,
    :math:`\dot\xi = \mu s_n \bar u = \kappa s_n^2 \ge 0`, :math:`u = N(\xi) \bar u`, and
    :math:`\dot{\hat\theta} = \Gamma \tau_n - \sigma (\hat\theta - \hat\theta_0)`; ``xi`` has no
    leakage, so it never decreases. With
    :math:`V = |s|^2/2 + \tilde\theta^\top \Gamma^{-1} \tilde\theta/2` the proof gives
    :math:`\dot V \le -c V + R + (b(t) N(\xi) + 1) \dot\xi`, :math:`c = \min(2 k_\min, \sigma)`,
    and

    .. math::

        R = \mu_\max^2 \left(\frac{n \delta}{2 \epsilon_w} + \frac{1}{2 \epsilon_\psi}\right)
            + \frac{\sigma}{2} |\ell_\theta - \hat\theta_0|^2_{\Gamma^{-1}},

    and from it (docs page "Tracking", section 6; :func:`practical_nussbaum_bound`):

    * at every ``t``, :math:`V(t) \le R/c + (V(0) - R/c) e^{-c t} + P(\xi(t))`, where
      ``P`` is the Nussbaum function's wrong-direction integral from ``xi0`` to
      :math:`\xi(t)` (weighted by :math:`\max |b|`): a bound in terms of the controller's
      own state ``xi``;
    * on every finite horizon ``[0, t_f]``, ``xi`` stays below a computable
      :math:`\xi^*(V(0) + R t_f)` (the argument of Lemma 1 with :math:`c_0 = V(0) + R t_f`;
      needs an *enhanced* Nussbaum function), so every signal is bounded there.

    Uniform boundedness of ``xi`` on ``[0, inf)`` is **not** proven (the
    leftover of :math:`\theta(t)`, :math:`b(t)` keeps :math:`s_n \ne 0`, so ``xi`` creeps up
    slowly); it is measured. ``dead_zone`` slows the creep (measured, not
    proven; it gives up the finite-horizon bound).

    Parameters
    ----------
    system : StrictFeedback
    lam : float
        :math:`\lambda \ge 0`, the rate of :math:`\mu = e^{\lambda t}` until it is frozen.
    delta : float
        Known radius :math:`|\theta(t) - \ell_\theta| \le \delta` (Assumption 1).
    k : float or sequence
        :math:`k_i > 0`.
    Gamma : float, vector or matrix
        Adaptation gain of ``theta_hat``, symmetric positive definite.
    mu_max : float
        Finite bound at which ``mu`` is frozen.
    nussbaum : NussbaumFunction
        An enhanced Nussbaum function (Definition 1); the paper's :math:`\sin(\xi) \exp(\xi^2)`
        by default.
    eps_w, eps_psi : float
        Young weights of the damping terms (larger: smaller residual, larger gains).
    sigma : float
        Leakage rate of ``theta_hat`` (> 0).
    theta_hat0 : float or sequence
        :math:`\hat\theta(0)` and the centre of the leakage.
    xi0 : float
        :math:`\xi(0) \ge 0`.
    allow_non_enhanced : bool
        Accept a Nussbaum function that is not enhanced (the finite-horizon
        bound on ``xi`` is then not proven for a time-varying :math:`|b(t)|`).
    dead_zone : float
        :math:`d_0 \ge 0`: :math:`\dot\xi = f \kappa s_n^2` with :math:`f = \max(0, 1 - d_0/|z|)`,
        so ``xi`` stops in the ball :math:`|z| \le d_0` (``theta_hat`` keeps adapting).
        The bound :math:`V(t) \le R/c + (V(0) - R/c) e^{-c t} + J(t)` still holds with
        ``J`` driven by :math:`\kappa s_n^2` instead of :math:`\dot\xi`; the finite-horizon
        bound on ``xi`` does not. ``0`` (the default): :math:`f = 1` exactly.
    name, prefix : str
        The system's name and the prefix of its params.

    Examples
    --------
    >>> from adaptivebook.laws.tracking import practical_nussbaum_tracking_controller
    >>> import adaptivebook as ab
    >>> c = practical_nussbaum_tracking_controller(ab.wingrock_system(), lam=0.5, delta=0.6,
    ...                                            k=1, Gamma=0.01, mu_max=10.0)
    >>> c.state_labels, c.params["ctrl_sigma"], c.params["ctrl_xi0"]
    (['theta_hat1', 'theta_hat2', 'xi'], 0.1, 0.0)
    """
    params = _common(system, lam, k, Gamma, mu_max, prefix, practical=True)
    if not isinstance(nussbaum, NussbaumFunction):
        raise TypeError("nussbaum must be an adaptivebook.model.nussbaum.NussbaumFunction")
    if not nussbaum.enhanced and not allow_non_enhanced:
        raise ValueError(
            f"nussbaum={nussbaum.name} is not an enhanced Nussbaum function (Definition 1): "
            "with a time-varying |b(t)| (Assumption 3) the argument of Lemma 1 that bounds xi "
            "needs one; pass allow_non_enhanced=True to try it anyway")
    core = _TrackingLaw("practical_nussbaum", system, prefix, 0, nussbaum)
    params.update({
        prefix + "delta": check_delta(delta),
        prefix + "eps_w": check_positive(eps_w, "eps_w", "Young weight of the damping"),
        prefix + "eps_psi": check_positive(eps_psi, "eps_psi", "Young weight of the damping"),
        prefix + "sigma": check_positive(sigma, "sigma", "leakage rate of theta_hat: without it "
                               "theta_hat may drift under the leftover of theta(t)"),
        prefix + "theta_hat0": check_vector(theta_hat0, system.q, "theta_hat0"),
        prefix + "dead_zone": check_dead_zone(dead_zone, "dead_zone")})
    xi0 = check_xi0(xi0)
    params[prefix + "xi0"] = xi0
    return _make(core, params, name)


def _core(ctrl) -> _TrackingLaw:
    info = getattr(ctrl, "_adaptivebook", {})
    if info.get("role") != "tracking_controller":
        raise ValueError(f"{getattr(ctrl, 'name', ctrl)!r} is not a tracking controller of "
                         "adaptivebook.laws.tracking")
    return info["core"]


def _state0(core, params) -> np.ndarray:
    p = core.prefix
    th0 = check_vector(params[p + "theta_hat0"], core.q, p + "theta_hat0")
    if core.nussbaum is not None:
        return np.append(th0, check_xi0(params[p + "xi0"], p + "xi0"))
    return np.append(th0, core.check_param("rho_hat0", params[p + "rho_hat0"]))


def _nussbaum_integrals(N, sign, b_lo, b_hi, xi0, xi_end, h=1e-4):
    """On a grid from ``xi0``: ``int g`` and ``int g^+`` with ``g = b_hi s^+ - b_lo s^- + 1``.

    ``s = sgn(b) N(xi)``; ``b(t) N(xi) + 1 <= g(xi)`` for every ``|b(t)|`` in
    ``[b_lo, b_hi]``. Trapezoidal rule, step ``h``; entries past the float64
    range of ``N`` are left out.
    """
    xi_end = min(float(xi_end), float(N.xi_max))
    m = max(2, int(math.ceil((xi_end - xi0) / h)) + 1)
    grid = np.linspace(xi0, max(xi_end, xi0 + h), m)
    with np.errstate(over="ignore", invalid="ignore"):
        s = sign * N.many(grid[grid <= N.xi_max])
        grid = grid[:s.size]
        g = b_hi * np.maximum(s, 0.0) - b_lo * np.maximum(-s, 0.0) + 1.0
        dx = np.diff(grid)
        G = np.concatenate([[0.0], np.cumsum(0.5 * (g[1:] + g[:-1]) * dx)])
        gp = np.maximum(g, 0.0)
        P = np.concatenate([[0.0], np.cumsum(0.5 * (gp[1:] + gp[:-1]) * dx)])
    return grid, G, P


def practical_nussbaum_bound(res, l_theta=None, b_range=None, horizon: float | None = None
                             ) -> dict:
    r"""The proven bounds of :func:`practical_nussbaum_tracking_controller` along a run.

    With :math:`c = \min(2 k_\min, \sigma)`,

    .. math::

        R = \mu_\max^2 \left(\frac{n \delta}{2 \epsilon_w} + \frac{1}{2 \epsilon_\psi}\right)
            + \frac{\sigma}{2} |\ell_\theta - \hat\theta_0|^2_{\Gamma^{-1}},

    :math:`b_{\mathrm{lo}} \le |b(t)| \le b_{\mathrm{hi}}` and
    :math:`g(\xi) = b_{\mathrm{hi}} s^+ - b_{\mathrm{lo}} s^- + 1`,
    :math:`s = \operatorname{sgn}(b) N(\xi)` (so :math:`b(t) N(\xi) + 1 \le g(\xi)`):

    * (N1) :math:`V(t) \le R/c + (V(0) - R/c) e^{-c t} + J(t)` at every ``t``, with
      :math:`J(t) = \int_0^t e^{-c (t - \tau)} g^+(\xi) \dot\xi \, d\tau \le P(\xi(t))`,
      :math:`P(\xi) = \int_{\xi_0}^{\xi} g^+` (the wrong-direction lobes of ``N``
      weighted by ``b_hi``, plus :math:`1 - b_{\mathrm{lo}} |N|` where the gain is too small),
      and :math:`|e(t)| \le \sqrt{2 V_{\mathrm{bound}}(t)} / \mu(t)`. ``J`` is computed from the
      run's :math:`\xi(t)` as an upper Riemann-Stieltjes sum (a bound, not an estimate);
      with a dead zone, ``J`` is driven by :math:`g^+(\xi) \kappa s_n^2` (the part outside
      :math:`\dot\xi` by the trapezoidal rule on the samples) and (N2) is not claimed
      (:math:`\xi^* = V_{\mathrm{horizon}} = \infty`);
    * (N2) on ``[0, t_f]`` (:math:`t_f = \mathrm{horizon}`, default the run's end),
      :math:`\xi(t) \le \xi^*`, the first ``xi`` where
      :math:`F(\xi) = V(0) + R t_f + \int_{\xi_0}^{\xi} g` turns negative, and
      :math:`V(t) \le V_{\mathrm{horizon}} = \min(\max F, R/c + \max(V(0) - R/c, 0) + P(\xi^*))`.

    ``ell_theta`` defaults to the nominal ``theta``; ``b_range = (b_lo, b_hi)``
    to the extremes of :math:`|b(t)|` sampled over the run (the simulator knows
    :math:`b(t)`; the controller does not). Returns those with the measured
    ``V``, :math:`|e|`, ``xi``, ``J``, ``P`` and
    :math:`\mathrm{radius} = \sqrt{2 (R/c + J(t_f))}/\mu_\max`,
    the error's bound at the end of the run once :math:`e^{-c t}` has died out
    (:math:`\sqrt{2 R/c}/\mu_\max`, the known-sign radius, when ``xi`` has stopped in a
    lobe where :math:`b N(\xi) \le -1`).
    """
    info = _parts(res.loop)
    core = _core(info["controller"])
    if core.kind != "practical_nussbaum":
        raise ValueError("practical_nussbaum_bound is for practical_nussbaum_tracking_controller")
    p = _merged(res.loop, info["controller"], res.sim_params)
    c = core.constants(p)
    t = res.time
    tf = float(t[-1]) if horizon is None else check_positive(horizon, "horizon", "a finite horizon")
    b_sig = plant_signals(info["plant"]).get("b")
    if b_range is None:
        if b_sig is None:
            raise ValueError("give b_range=(b_lo, b_hi): the plant does not carry b(t)")
        vals = b_sig.values(b_sig.sample_grid(0.0, tf))[0]
        if not (np.all(vals > 0) or np.all(vals < 0)):
            raise ValueError("b(t) changes sign: Assumption 3 (a fixed unknown direction) fails")
        sign, b_lo, b_hi = int(np.sign(vals[0])), float(np.abs(vals).min()), float(
            np.abs(vals).max())
    else:
        b_lo, b_hi = (float(v) for v in b_range)
        sign = int(np.sign(b_sig.value(0.0))) if b_sig is not None else 1
        if not 0 < b_lo <= b_hi:
            raise ValueError(f"b_range={b_range} must be 0 < b_lo <= b_hi (Assumption 3)")
    l_theta, _ = _ells(res, l_theta, None, need_b=False)
    V = lyapunov(res, l_theta)  # (the Nussbaum design's V has no ell_b term)
    d0 = l_theta - c["theta_hat0"]
    Gi = np.linalg.inv(c["Gamma"])
    R_sigma = 0.5 * c["sigma"] * float(d0 @ Gi @ d0)
    R_mu = core.n * c["delta"] / (2 * c["eps_w"]) + 1 / (2 * c["eps_psi"])
    R = c["mu_max"] ** 2 * R_mu + R_sigma
    rate = min(2 * float(np.min(c["k"])), c["sigma"])
    xi = _sig_state(res, "xi")
    xi0 = float(xi[0])
    N = core.nussbaum
    # (N2): Lemma 1's argument with c0 = V(0) + R t_f, lobe by lobe until F < 0
    c0 = float(V[0]) + R * tf
    xi_star, F_max, end = math.inf, math.inf, xi0
    while end < N.xi_max:
        end = min(end + 2 * math.pi, N.xi_max)
        grid, G, P = _nussbaum_integrals(N, sign, b_lo, b_hi, xi0, end)
        F = c0 + G
        neg = np.nonzero(F < 0)[0]
        if neg.size:
            j = int(neg[0])
            xi_star, F_max = float(grid[j]), float(np.max(F[:j + 1]))
            break
    grid, G, P = _nussbaum_integrals(N, sign, b_lo, b_hi, xi0,
                                     max(float(xi.max()), min(xi_star, N.xi_max)))
    P_t = np.interp(xi, grid, P)
    # J(t_k) <= sum_j e^(-c (t_k - t_(j+1))) (P(xi(t_(j+1))) - P(xi(t_j))): the weight
    # e^(-c (t - tau)) increases with tau, so its value at the right end bounds each piece
    dP = np.maximum(np.diff(P_t), 0.0)
    d0 = c["dead_zone"]
    if d0 > 0:  # the part of kappa s_n^2 the dead zone keeps out of xi' (trapezoidal rule)
        n = core.n
        z = np.vstack([_sig(res, f"z{i + 1}") for i in range(n)])
        f = np.maximum(0.0, 1.0 - d0 / np.maximum(np.linalg.norm(z, axis=0), 1e-150))
        sg = sign * N.many(np.maximum(xi, 0.0))
        gp = np.maximum(b_hi * np.maximum(sg, 0.0) - b_lo * np.maximum(-sg, 0.0) + 1.0, 0.0)
        h = gp * (1.0 - f) * _sig(res, "kappa") * _sig(res, f"s{n}") ** 2
        dP = dP + 0.5 * (h[1:] + h[:-1]) * np.diff(t)
        xi_star = F_max = math.inf  # (N2) needs xi' = kappa s_n^2: not claimed
    decay = np.exp(-rate * np.diff(t))
    J = np.zeros_like(P_t)
    for j in range(dP.size):
        J[j + 1] = decay[j] * J[j] + dP[j]
    V_bound = R / rate + (V[0] - R / rate) * np.exp(-rate * t) + J
    P_star = float(np.interp(xi_star, grid, P)) if math.isfinite(xi_star) else math.inf
    V_horizon = min(F_max, R / rate + max(float(V[0]) - R / rate, 0.0) + P_star)
    mu = _sig(res, "mu")
    return {"c": rate, "R": R, "R_mu": R_mu, "R_sigma": R_sigma, "b_lo": b_lo, "b_hi": b_hi,
            "sign": sign, "V": V, "V_bound": V_bound, "e_bound": np.sqrt(2 * V_bound) / mu,
            "e": np.abs(_sig(res, "e")), "xi": xi, "P": P_t, "J": J, "xi_star": xi_star,
            "V_horizon": V_horizon, "horizon": tf,
            "radius": math.sqrt(2 * (R / rate + J[-1])) / c["mu_max"]}


# ----------------------------------------------------------------------------- loops
def tracking_loop(plant, controller, reference, command=None, name: str = "tracking", *,
                  actuator=(), sensor=(), check_assumptions: bool = True):
    r"""Interconnect plant, tracking controller and reference (and a command) by signal name.

    Parameters
    ----------
    plant : control.NonlinearIOSystem
        Input ``u``, outputs named like the controller's state inputs
        (a plant from :meth:`~adaptivebook.model.systems.StrictFeedback.plant`).
    controller : control.NonlinearIOSystem
        From this module.
    reference : control.InputOutputSystem
        Any system with outputs ``yr, yr_d1, ..., yr_d<n>``; if it has the
        input ``r``, ``command`` gives it.
    command : signal or control.InputOutputSystem, optional
        :math:`r(t)`: a callable of time with ``breakpoints(t0, tf)`` (such as
        :class:`SquareWave`, or any :mod:`adaptivebook.model.signals` signal), or a
        system with output ``r`` and no input.
    actuator, sensor : list of systems, optional
        Blocks between the controller's ``u`` and the plant, and between the
        plant's states and the controller (:mod:`adaptivebook.model.blocks`; as in
        :func:`~adaptivebook.sim.simulator.closed_loop`).
    check_assumptions : bool
        Check the law's assumptions on the plant's :math:`\theta(t)`, :math:`b(t)` (as
        :func:`~adaptivebook.sim.simulator.closed_loop` does).

    Returns
    -------
    control.InterconnectedSystem
        No external input; outputs: the plant's, then the controller's, then
        the reference's (and ``r``).

    Examples
    --------
    >>> from adaptivebook.laws.tracking import exact_tracking_controller
    >>> from adaptivebook.laws.tracking import sine_reference, tracking_loop
    >>> import adaptivebook as ab
    >>> sys = ab.scalar_system()
    >>> loop = tracking_loop(sys.plant(theta=1.0, b=1.0), exact_tracking_controller(
    ...     sys, lam=0.5, k=1, Gamma=1.0, rho_hat0=1.0), sine_reference(1, [0.5], [1.0]))
    >>> loop.ninputs, loop.output_labels[:3]
    (0, ['x', 'u', 'e'])
    """
    core = _core(controller)
    needed = core.ref_inputs
    if isinstance(reference, ct.LTI):  # a control.tf / SISO ss of yours: y_r and derivatives
        from ..model.references import as_reference

        reference = as_reference(reference, core.n)
    missing = [s for s in needed if s not in reference.output_labels]
    if missing:
        raise ValueError(f"the reference '{reference.name}' lacks the outputs {missing}: a "
                         f"tracking controller of order n = {core.n} needs y_r and its first "
                         f"n derivatives {needed}")
    states = core.system.state_names
    miss = [s for s in states if s not in plant.output_labels]
    if miss or plant.input_labels != ["u"]:
        raise ValueError(f"the plant must have the input 'u' and the outputs {states}")
    actuator, sensor = _blocks.check_chains(actuator, sensor, list(states))
    sig = plant_signals(plant)
    if sig and check_assumptions:  # the law's assumptions on theta(t), b(t), first 20 s
        core.check_signals(sig.get("theta"), sig.get("b"), core.constants(controller.params),
                           where="the first")
    blocks = [plant, controller, reference, *actuator, *sensor]
    conns = _blocks.chain_connections(plant, controller, states, actuator, sensor)
    conns += [[f"{controller.name}.{s}", f"{reference.name}.{s}"] for s in needed]
    cmd = None
    if "r" in reference.input_labels:
        if command is None:
            raise ValueError(f"the reference '{reference.name}' has the input r: give command=")
        cmd = command if isinstance(command, ct.InputOutputSystem) else command_system(command)
        if cmd.ninputs or "r" not in cmd.output_labels:
            raise ValueError("command must be a system with the output r and no input")
        blocks.append(cmd)
        conns.append([f"{reference.name}.r", f"{cmd.name}.r"])
    elif reference.ninputs:
        raise ValueError(f"the reference '{reference.name}' has inputs "
                         f"{reference.input_labels}: only a command r is supported")
    elif command is not None:
        raise InputError(f"command= was given, but the reference '{reference.name}' has no "
                         "input r, so nothing would read it: give a reference model with the "
                         "input r (reference_model) or leave command out")
    rebuild = {"plant": plant, "controller": controller, "reference": reference,
               "command": cmd, "actuator": list(actuator), "sensor": list(sensor),
               "check_assumptions": False}
    return connect("tracking", blocks, conns, name=name, plant=plant, controller=controller,
                   reference=reference, command=cmd, actuator=actuator, sensor=sensor,
                   check_assumptions=check_assumptions, rebuild=(tracking_loop, rebuild))


#: 0.2's name of the one loop class (:class:`~adaptivebook.loop.connect.Loop`)
TrackingLoop = Loop


def _parts(loop) -> dict:
    loop = loop_of(loop)
    if not isinstance(law_of(loop.controller), _TrackingLaw):
        raise ValueError(f"{loop.name!r} is a {loop.kind} loop, not a tracking loop")
    return loop.parts()


class TrackingSimulationError(SimulationError):
    """A tracking simulation failed; ``t`` is when (a :class:`SimulationError`)."""

    def __init__(self, message, t=None, signal=None):
        super().__init__(message, t=t, signal=signal)


#: Gamma_max mu^2 past which an exact tracking law with mu unfrozen may stiffen (its
#: adaptation gain grows as Gamma mu^2 |w(y_r)|^2). Measured onsets, where the right-hand-
#: side calls start to grow 10x per unit of lambda t: scalar plant, Gamma = 1, lambda = 0.3,
#: y_r = 0.5 sin t: lambda t = 6 (Gamma mu^2 = 1.6e5; 7e3 calls to 5.9, 1.7e5 to 7.5, 8.9e5
#: to 12); wing rock, Gamma = 1e-3, lambda = 0.6, y_r = 0.2 sin t: lambda t = 10-12
#: (4.5e3 calls to 10, 5e4 to 12). 1e5 says it at lambda t = 5.8 and 9.2 for these two.
#: (The estimate without the loop: the reference's regressors taken as 1.)
STIFF_GAIN = 1e5

#: the adaptation rate (1/s) along the reference past which an exact tracking run stiffens
#: (:func:`adaptation_rate` ``r(t)``, predicted before the run). At the measured onsets of
#: the two loops of :data:`STIFF_GAIN` the prediction is r = 2.2e4 (scalar plant, lambda t =
#: 6) and 2.8e7 (wing rock, lambda t = 10, where the rho_hat term dominates); 1e4, below the
#: smaller, warns at lambda t = 5.5 and 6.2 there (early for the wing rock). Checked, not
#: fitted, on the researcher plant of issue 30 (tests/test_horizon.py): warned at 4.2 s and
#: 7.0 s, failing from 7.5 s and 12 s.
STIFF_ADAPTATION = 1e4


def _reference_outputs(loop, X0, T):
    """``y_r, ..., y_r^(n)`` of the loop's reference on the times ``T`` (rows), computed
    from the reference (and its command) alone, before the run."""
    ref, cmd = loop.reference, loop.command

    def command(t):
        return (np.asarray(cmd.output(t, np.zeros(cmd.nstates), np.zeros(0)), float)
                [cmd.output_labels.index("r")] if cmd is not None else 0.0)

    def u_of(t):
        return np.array([command(t)]) if "r" in ref.input_labels else np.zeros(ref.ninputs)

    if not ref.nstates:
        return np.column_stack([np.asarray(ref.output(t, np.zeros(0), u_of(t)), float)
                                for t in T])
    a = loop.state_offset[loop.syslist.index(ref)]
    xr0 = np.asarray(X0, float)[a:a + ref.nstates]
    U = np.column_stack([u_of(t) for t in T]) if ref.ninputs else np.zeros((0, T.size))
    if isinstance(ref, ct.StateSpace):  # exact on the grid for a command held between points
        from scipy.linalg import expm

        A, B = np.asarray(ref.A, float), np.asarray(ref.B, float)
        C, D = np.asarray(ref.C, float), np.asarray(ref.D, float)
        nx, nu = A.shape[0], B.shape[1]
        M = np.zeros((nx + nu, nx + nu))
        M[:nx, :nx], M[:nx, nx:] = A, B
        E = expm(M * float(T[1] - T[0]))
        Ad, Bd = E[:nx, :nx], E[:nx, nx:]
        X = np.empty((nx, T.size))
        X[:, 0] = xr0
        for j in range(1, T.size):
            X[:, j] = Ad @ X[:, j - 1] + Bd @ U[:, j - 1]
        return C @ X + D @ U
    from scipy.integrate import solve_ivp

    sol = solve_ivp(lambda t, x: np.asarray(ref.dynamics(t, x, u_of(t)), float),
                    (float(T[0]), float(T[-1])), xr0, t_eval=T, rtol=1e-8, atol=1e-10,
                    max_step=float(T[1] - T[0]) * 4)
    if not sol.success or sol.y.shape[1] != T.size:
        raise ValueError(sol.message)
    return np.column_stack([np.asarray(ref.output(t, x, u_of(t)), float)
                            for t, x in zip(T, sol.y.T)])


def adaptation_rate(core, params: dict, loop, X0, t0: float, tf: float, samples=None):
    r"""``(T, r)``: the exact tracking law's adaptation rate along the reference, before the run.

    The estimator closes a loop with the tracking error: in :math:`s = \mu z`,
    :math:`\dot s = -K s + \dots + \mu W^\top\tilde\theta + \dots`,
    :math:`\dot{\tilde\theta} = -\Gamma \tau_n = -\Gamma \mu W s` (and, through
    :math:`\dot{\hat\rho} = -\gamma_\rho \operatorname{sgn}(b) \mu s_n \bar u`, the same with
    :math:`|b| \gamma_\rho \bar u^2`), so its rate is

    .. math::

        r(t) = \mu(t)^2 \bigl(\lambda_\max(\Gamma)\, \lVert W(t) \rVert^2
               + \gamma_\rho \bar u(t)^2 / |\hat\rho_0|\bigr),

    with :math:`W` the ``n x q`` matrix of the regressors :math:`w_i` and :math:`|b|` read as
    :math:`1/|\hat\rho_0|`. Along a reference :math:`w_i` and :math:`\bar u` do not vanish, so
    :math:`r` grows like :math:`\mu^2 = e^{2 \lambda t}` times what the reference asks of
    the regressors. It is evaluated on the state that tracks exactly (:math:`z = 0`:
    :math:`x_1 = y_r`, :math:`x_{i+1} = \alpha_i`) with the estimates at their initial
    values, on ``samples`` times of :math:`[t_0, t_f]` (default 20 per second, 101..801).
    (The Jacobian's fastest eigenvalue along a run of the researcher plant of issue 30 was
    0.2-0.5 of the first term.)

    Examples
    --------
    >>> import adaptivebook as ab
    >>> from adaptivebook.laws import tracking as tr
    >>> sys = ab.scalar_system()
    >>> ctrl = tr.exact_tracking_controller(sys, lam=0.3, k=1, Gamma=1.0, rho_hat0=1.0)
    >>> loop = tr.tracking_loop(sys.plant(theta=1.0, b=1.0), ctrl,
    ...                         tr.sine_reference(1, [0.5], [1.0]))
    >>> T, r = tr.adaptation_rate(tr._core(ctrl), ctrl.params, loop, [0.2, 0, 1.0], 0, 20)
    >>> bool(r[-1] > 100 * r[0])  # mu^2 = e^(2 lambda t) along the reference
    True
    """
    if samples is None:  # 20 per second, 101..801: about 30 ms before a run
        samples = int(min(max(20 * (float(tf) - float(t0)), 101), 801))
    T = np.linspace(float(t0), float(tf), int(samples))
    c = core.constants(params)
    Yr = _reference_outputs(loop, X0, T)
    n, q = core.n, core.q
    xc0 = core.initial_state(params)
    XC = np.repeat(xc0[:, None], T.size, axis=1)
    X = np.zeros((n, T.size))
    X[0] = Yr[0]
    outs = core.outputs
    iz = [outs.index(f"z{i + 1}") for i in range(n)]
    out = core.graphs[1].fresh()  # point by point: a mapped graph costs more to build
    pvec = core.pvector(params)

    def outputs(U):
        rows = np.vstack([T[None, :], U, XC, np.repeat(pvec[:, None], T.size, axis=1)])
        return np.column_stack([out(rows[:, j]) for j in range(T.size)])

    for i in range(1, n):  # z_(i+1) = x_(i+1) - alpha_i(x_1..x_i): alpha_i does not read x_(i+1)
        Y = outputs(np.vstack([X, Yr]))
        X[i] = X[i] - Y[iz[i]]
    Y = outputs(np.vstack([X, Yr]))
    W = np.stack([Y[outs.index(f"w{i + 1}_{cc + 1}")] for i in range(n) for cc in range(q)])
    W = W.reshape(n, q, T.size).transpose(2, 0, 1)
    norm2 = np.linalg.norm(W, ord=2, axis=(1, 2)) ** 2
    g = float(np.max(np.linalg.eigvalsh(np.atleast_2d(c["Gamma"]))))
    mu = Y[outs.index("mu")]
    r = g * norm2
    if core.kind == "exact":  # rho_hat: u = rho_hat ubar, |b| ~ 1/|rho_hat0|
        rho0 = float(xc0[-1])
        ubar = Y[outs.index("u")] / rho0
        r = r + float(c["gamma_rho"]) * ubar ** 2 / abs(rho0)
    return T, mu ** 2 * r


def _mu_max_that_keeps(core, params, loop, X0, t0, tf, mu_at):
    """The largest of a few round ``mu_max`` (below ``mu_at``) whose frozen run keeps
    :func:`adaptation_rate` below :data:`STIFF_ADAPTATION` (``None``: none of them)."""
    for mm in (1e4, 3e3, 1e3, 300.0, 100.0, 30.0, 10.0, 5.0, 2.0):
        if mm >= mu_at:
            continue
        trial = dict(params)
        trial[core.prefix + "mu_max"] = mm
        with np.errstate(all="ignore"):
            _, r = adaptation_rate(core, trial, loop, X0, t0, tf)
        if np.all(np.isfinite(r)) and float(np.max(r)) <= STIFF_ADAPTATION:
            return mm
    return None


def _stiffening(core, consts, T_f, tf, params=None, loop=None, X0=None, t0=0.0):
    """Warn before a run of an exact law whose adaptation rate along the reference passes
    :data:`STIFF_ADAPTATION` (:func:`adaptation_rate`; without the loop: ``Gamma_max mu^2``
    past :data:`STIFF_GAIN`); the ``why(t)`` that failure messages then add."""
    lam = float(consts["lam"])
    g = float(np.max(np.linalg.eigvalsh(np.atleast_2d(consts["Gamma"]))))
    if core.kind in _PRACTICAL_KINDS or lam == 0 or g <= 0:
        return lambda t: ""
    rate = None
    if loop is not None and X0 is not None and getattr(loop, "reference", None) is not None:
        try:
            with np.errstate(all="ignore"):
                T, r = adaptation_rate(core, params, loop, X0, t0, min(tf, T_f)
                                       if math.isfinite(T_f) else tf)
            rate = (T, r) if np.all(np.isfinite(r)) else None
        except Exception:  # noqa: BLE001 - an estimate: the run itself reports its errors
            rate = None
    if rate is not None:
        T, r = rate
        over = np.flatnonzero(r > STIFF_ADAPTATION)
        if not over.size:
            return lambda t: ""
        t_s = float(T[over[0]])
        mm = _mu_max_that_keeps(core, params, loop, X0, t0, tf, mu_at=math.exp(lam * t_s))
        fix = (f"mu_max={mm:g} keeps the rate below {STIFF_ADAPTATION:.0e} 1/s along this "
               "reference" if mm else "no mu_max >= 2 keeps the rate below "
               f"{STIFF_ADAPTATION:.0e} 1/s along this reference: lower Gamma or gamma_rho")
        msg = (f"exact tracking with mu = e^(lambda t) unfrozen: the adaptation rate "
               f"mu^2 (Gamma_max |W|^2 + gamma_rho ubar^2/|rho_hat0|) along the reference "
               f"grows as e^(2 lambda t) and passes {STIFF_ADAPTATION:.0e} 1/s at t = "
               f"{t_s:.3g} s (lambda t = {lam * t_s:.3g}; {float(r.max()):.3g} 1/s by "
               f"t = {float(T[-1]):g} s), where the right-hand-side calls start to grow about "
               f"10x per unit of lambda t and the run may exhaust its budget; freeze mu with "
               f"mu_max ({fix})")
    else:
        t_s = max(math.log(STIFF_GAIN / g), 0.0) / (2 * lam)
        msg = (f"exact tracking with mu = e^(lambda t) unfrozen: the adaptation gain grows "
               f"as Gamma mu^2 |w(y_r)|^2 (w does not vanish along a reference) and the loop "
               f"may stiffen past Gamma_max mu^2 = {STIFF_GAIN:.0e}, t = {t_s:.4g} s here "
               f"(lambda t = {lam * t_s:.3g}; measured onsets at lambda t = 6 and 10-12, with "
               f"right-hand-side calls then growing about 10x per unit of lambda t); freeze "
               f"mu with mu_max (e.g. mu_max={math.exp(lam * t_s):.3g} freezes it at "
               f"{t_s:.4g} s)")
    if min(tf, T_f) > t_s:
        warnings.warn(f"tf={tf:g}: {msg}", HorizonWarning, stacklevel=user_stacklevel())
    return lambda t: f"; {msg}" if t is not None and min(t, T_f) > t_s else ""


# ----------------------------------------------------------------------------- analysis
def _sig(res, name):
    return res.outputs[res.output_labels.index(name)]


def _ells(res, l_theta, l_b, need_b=True):
    info = _parts(res.loop)
    sig = plant_signals(info["plant"])
    th, b = sig.get("theta"), sig.get("b")
    if l_theta is None:
        if th is None:
            raise ValueError("give l_theta: the plant does not carry theta(t)")
        l_theta = np.asarray(getattr(th, "nominal", th(0.0)), float)
    if l_b is None and need_b:
        if b is None:
            raise ValueError("give l_b: the plant does not carry b(t)")
        l_b = b.closest_to_zero(0.0, float(res.time[-1]))
    q = _core(info["controller"]).q
    l_theta = check_real_array(np.atleast_1d(l_theta), "l_theta", shape=(q,))
    if need_b:
        l_b = check_real(l_b, "l_b", "the congealed ell_b of the proof's V")
        if l_b == 0:
            raise InputError("l_b=0: ell_b is a congealed value of b(t), nonzero (V contains "
                             "1/ell_b; Assumption 2)")
    return l_theta, (float(l_b) if need_b else None)


def lyapunov(res, l_theta=None, l_b=None) -> np.ndarray:
    r""":math:`V(t)` of the tracking proof along a run (the simulator knows ``ell_theta``,
    ``ell_b``).

    :math:`V = |s|^2/2 + (\ell_\theta - \hat\theta)^\top \Gamma^{-1} (\ell_\theta - \hat\theta)/2`
    plus :math:`|\ell_b| (1/\ell_b - \hat\rho)^2 / (2 \gamma_\rho)` for the known-sign
    designs. By default ``ell_theta`` is the nominal ``theta`` and ``ell_b``
    the value of :math:`b(t)` closest to zero (constant parameters: the values).
    """
    info = _parts(res.loop)
    core = _core(info["controller"])
    if l_b is not None and core.nussbaum is not None:
        raise InputError(f"l_b={l_b!r} has no role for the {core.kind} tracking design: its V "
                         "has no 1/b term (the Nussbaum gain N(xi) takes its place); leave "
                         "l_b out")
    c = core.constants(_merged(res.loop, info["controller"], res.sim_params))
    l_theta, l_b = _ells(res, l_theta, l_b, need_b=core.nussbaum is None)
    q = core.q
    th_hat = np.vstack([_sig_state(res, f"theta_hat{j + 1}") for j in range(q)])
    dth = l_theta[:, None] - th_hat
    Gi = np.linalg.inv(c["Gamma"])
    V = _sig(res, "V_s") + 0.5 * np.einsum("it,ij,jt->t", dth, Gi, dth)
    if core.nussbaum is None:  # the known-sign designs carry rho_hat
        rho = _sig(res, "rho_hat")
        V = V + abs(l_b) / (2 * c["gamma_rho"]) * (1 / l_b - rho) ** 2
    return V


def _sig_state(res, name):
    ctrl = _parts(res.loop)["controller"]
    return res.states[res.state_labels.index(f"{ctrl.name}_{name}")]


def dissipation(res, l_theta=None, l_b=None) -> Dissipation:
    r"""The exact designs' dissipation identity, checked along a run.

    .. math::

        D(t) = V(t) - V(0) + \int_0^t \sum_i (k_i + \lambda - \lambda(t)) s_i^2
               - \int_0^t (b N(\xi) + 1) \dot\xi

    is zero for constant ``theta`` and ``b`` (the last integral only for the
    Nussbaum design). Returns a
    :class:`~adaptivebook.core.results.Dissipation`: the common fields (``margin``,
    ``relative_margin``, ``margin_vs_dissipated`` ...) and ``relative`` =
    :math:`\max |D| / V(0)` (an identity: ``D`` must stay at zero, both ways).

    Raises
    ------
    InputError
        For the practical designs, which claim no such identity (their bound is
        :func:`practical_bound` / :func:`practical_nussbaum_bound`), and for a
        run without quadratures (not the fast path; ``res.path_why`` says why).
    """
    core = _core(_parts(res.loop)["controller"])
    if core.kind in _PRACTICAL_KINDS:
        raise InputError(
            f"dissipation: the {core.kind} tracking design claims no dissipation identity "
            "(its damping, leakage and frozen mu leave a residual); its proven bound is "
            "practical_bound(res) / practical_nussbaum_bound(res)")
    if res.quadratures is None:
        raise InputError("dissipation: this run has no quadratures (they ride along on the "
                         "fused path only, and this run took the "
                         f"{getattr(res, 'path', 'generic')} path: "
                         f"{getattr(res, 'path_why', '') or 'quadratures=False'})")
    V = lyapunov(res, l_theta, l_b)
    D = V - V[0] + res.quadratures["int_rate"] - res.quadratures["int_bN1_xi_dot"]
    out = Dissipation.from_D(V, D, dissipated=float(res.quadratures["int_rate"][-1]),
                             relative=float(np.max(np.abs(D)) / V[0]),
                             time=np.asarray(res.time, float))
    why = core.reasons_not_claimed(res)
    if why:  # e.g. theta(t) varies while the exact design assumes it constant (issue 30)
        out["claimed"], out["why_not"] = False, "; ".join(why)
        warnings.warn(f"dissipation: {out['why_not']}: the identity is measured here, not "
                      "claimed", UserWarning, stacklevel=2)
    return out


def practical_bound(res, l_theta=None, l_b=None) -> dict:
    r"""The proven bounds of the practical design along a run.

    With :math:`c = \min(2 k_\min, \sigma, \sigma_\rho)` and

    .. math::

        R = \mu_\max^2 \left(\frac{n \delta}{2 \epsilon_w} + \frac{1}{2 \epsilon_\psi}\right)
            + \frac{\sigma}{2} |\ell_\theta - \hat\theta_0|^2_{\Gamma^{-1}}
            + \frac{\sigma_\rho |\ell_b|}{2 \gamma_\rho} (1/\ell_b - \hat\rho_0)^2,

    the proof gives :math:`V(t) \le V(0) e^{-c t} + R/c\,(1 - e^{-c t})`
    and :math:`|e(t)| \le \sqrt{2 V_{\mathrm{bound}}(t)} / \mu(t)`; the residual radius is
    :math:`\sqrt{2 R/c}/\mu_\max`. Returns those with the measured ``V`` and :math:`|e|`.
    """
    info = _parts(res.loop)
    core = _core(info["controller"])
    if core.kind != "practical":
        raise ValueError("practical_bound is for practical_tracking_controller")
    c = core.constants(_merged(res.loop, info["controller"], res.sim_params))
    l_theta, l_b = _ells(res, l_theta, l_b, need_b=core.nussbaum is None)
    d0 = l_theta - c["theta_hat0"]
    Gi = np.linalg.inv(c["Gamma"])
    R_sigma = (0.5 * c["sigma"] * float(d0 @ Gi @ d0)
               + c["sigma_rho"] * abs(l_b) / (2 * c["gamma_rho"]) * (1 / l_b - c["rho_hat0"])**2)
    R_mu = core.n * c["delta"] / (2 * c["eps_w"]) + 1 / (2 * c["eps_psi"])
    R = c["mu_max"] ** 2 * R_mu + R_sigma
    rate = min(2 * float(np.min(c["k"])), c["sigma"], c["sigma_rho"])
    V = lyapunov(res, l_theta, l_b)
    t = res.time
    V_bound = V[0] * np.exp(-rate * t) + R / rate * (1 - np.exp(-rate * t))
    mu = _sig(res, "mu")
    return {"c": rate, "R": R, "R_mu": R_mu, "R_sigma": R_sigma, "V": V, "V_bound": V_bound,
            "e_bound": np.sqrt(2 * V_bound) / mu, "e": np.abs(_sig(res, "e")),
            "radius": math.sqrt(2 * R / rate) / c["mu_max"]}
