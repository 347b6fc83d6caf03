r"""What every controller's law shares: its params schema, a value-keyed cache, pickling.

Regulation (:mod:`adaptivebook.laws.regulation`: Theorem 1, Theorem 2, the
:math:`\lambda = 0` baseline, Section III), tracking (:mod:`adaptivebook.laws.tracking`)
and MRAC (:mod:`adaptivebook.laws.mrac`) are three kinds of one :class:`Law`. A law
declares

* ``prefix`` and ``pnames``, its design constants ``[(name, size), ...]``: the
  python-control params ``<prefix><name>`` of the controller;
* ``check_param(name, value)``: one constant validated, naming the parameter and
  the assumption it serves;
* optionally ``vector_params`` (constants kept as arrays), ``_derived(c)`` (what
  follows from the constants, e.g. MRAC's ``P``), ``_vector(checked, c)`` (the
  flat vector its graphs read) and ``_build_graphs()``.

The base turns python-control ``params`` into ``constants(params)`` and
``pvector(params)``, computed once per distinct *value* of the params (never
keyed by ``id()``), and pickles the description only (graphs and cache are
rebuilt on first use in the receiving process).

Examples
--------
>>> from adaptivebook.laws.base import Law
>>> import adaptivebook as ab
>>> ctrl = ab.theorem2_controller(ab.wingrock_system(), lam=0.6, delta=0.6, k=1, Gamma=1e-3)
>>> law = ab.controller_info(ctrl)["core"]
>>> isinstance(law, Law), law.constants(ctrl.params)["lam"]
(True, 0.6)
"""

from __future__ import annotations

import hashlib
import math
import warnings

import casadi as ca
import numpy as np

from ..core.errors import SimulationError
from ..core.params import ParamsCache, merged_params
from ..core.validation import (
    InputError,
    InputTypeError,
    check_assumptions_over,
    check_no_coercion,
    check_nonnegative,
    check_real,
    check_spd,
)
from ..model.systems import plant_signals


def law_of(controller):
    """The :class:`Law` of a controller adaptivebook built (any kind), or ``None``.

    Examples
    --------
    >>> from adaptivebook.laws.base import law_of
    >>> import adaptivebook as ab
    >>> ctrl = ab.tracking.exact_tracking_controller(ab.scalar_system(), lam=0.5, k=1,
    ...                                              Gamma=1.0, rho_hat0=1.0)
    >>> law_of(ctrl).kind, law_of(ab.scalar_system().plant(theta=1.0, b=1.0))
    ('exact', None)
    """
    info = getattr(controller, "_adaptivebook", None) or {}
    law = info.get("core", info.get("law"))
    return law if isinstance(law, Law) else None


# ----------------------------------------------------------------------------- the schema
# The design constants the regulation and tracking laws share, each checked once here
# with the assumption of the paper it serves (validation holds the generic checks).
def check_lam(lam, allow_zero: bool, name: str = "lam") -> float:
    r""":math:`\lambda \ge 0` (:math:`> 0` for Theorems 1, 2): the rate of :math:`e^{-\lambda t}`"""
    v = check_real(lam, name)
    if v < 0:
        raise InputError(f"{name}={lam} must be >= 0: lambda is the decay rate of "
                         "e^(-lambda t)")
    if v == 0 and not allow_zero:
        raise InputError(
            f"{name}=0 gives no exponential scaling (s_i = e^(lambda t) z_i needs lambda > 0 in "
            "Theorems 1 and 2); use asymptotic_controller for the lambda = 0 baseline")
    return v


def check_gains(k, n: int, name: str = "k") -> list[float]:
    r""":math:`k_1, \dots, k_n > 0` (a single number is used for every step)."""
    check_no_coercion(k, name, f"a positive number or {n} of them")
    if np.ndim(k) > 1:
        raise InputError(f"{name} must be a number or a flat list of n = {n} gains k_1..k_n, "
                         f"got shape {np.shape(k)}")
    try:
        arr = np.atleast_1d(np.asarray(k, dtype=float)).ravel()
    except (TypeError, ValueError):
        raise InputTypeError(f"{name} must be a positive number or {n} of them, got {k!r}") \
            from None
    if arr.size == 1:
        arr = np.full(n, arr[0])
    if arr.size != n:
        raise InputError(f"{name} must have n = {n} entries (one gain per step), got "
                         f"{arr.size}")
    for i, v in enumerate(arr):
        if not math.isfinite(v) or v <= 0:
            raise InputError(f"{name}[{i}] = k_{i + 1} = {v} must be > 0 and finite "
                             "(Theorems 1-2 need k_i > 0)")
    return arr.tolist()


def check_delta(delta, name: str = "delta") -> float:
    r"""``delta >= 0``: the known radius of the variation of :math:`\theta(t)` (Assumption 1)."""
    return check_nonnegative(delta, name, "it is the known radius of the variation of "
                                          "theta(t), Assumption 1")


def check_mu_max(value, name: str = "mu_max", finite: bool = False) -> float:
    """``mu_max >= 1`` (``inf``: never frozen, unless ``finite``); NaN refused."""
    check_no_coercion(value, name, "a real number >= 1 (or inf)")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputTypeError(f"{name} must be a real number >= 1 (or inf), got {value!r}") \
            from None
    if not v >= 1:  # also NaN
        raise InputError(
            f"{name}={value} must be >= 1 (inf: never frozen): mu = e^(lambda t) starts at "
            "mu(0) = 1 and grows (mu' = lambda mu, lambda >= 0), so the scaling can only be "
            "frozen at a value mu_max >= 1 it reaches")
    if finite and not math.isfinite(v):
        raise InputError(f"{name}=inf: practical tracking needs a finite mu_max, because mu "
                         "multiplies the leftover of the time-varying theta(t), b(t) "
                         "(the residual bound grows like mu^2)")
    return v


def check_dead_zone(value, name: str = "dead_zone") -> float:
    """``dead_zone >= 0`` and finite: the radius of the ball where adaptation stops."""
    v = check_real(value, name)
    if v < 0:
        raise InputError(
            f"{name}={value} must be >= 0: it is the radius d0 of the ball |z| <= d0 in which "
            "the adaptation stops, the factor max(0, 1 - d0/|z|) must stay in [0, 1] "
            "(a negative d0 would amplify theta_hat', rho_hat' and xi' without bound at z = 0)")
    return v


def check_xi0(value, name: str = "xi0") -> float:
    r""":math:`\xi(0) \ge 0`, finite: the Nussbaum argument starts where ``N`` is defined."""
    v = check_real(value, name)
    if v < 0:
        raise InputError(f"{name}={value} must be >= 0 (Definition 1): the enhanced Nussbaum "
                         "function is defined on [0, inf), and xi' = kappa s_n^2 >= 0 keeps "
                         "xi >= xi(0)")
    return v


def check_gamma(Gamma, q: int, name: str = "Gamma") -> np.ndarray:
    r""":math:`\Gamma = \Gamma^\top > 0` as a ``q x q`` matrix (a scalar or a diagonal accepted)."""
    return check_spd(Gamma, q, name, "Gamma = Gamma^T > 0 in (adaptive4.1)")


def freeze_time(lam: float, mu_max: float) -> float:
    r""":math:`T = \ln(\mu_\max)/\lambda`: from then on ``mu`` is constant (``inf``: never).

    Examples
    --------
    >>> from adaptivebook.laws.base import freeze_time
    >>> round(freeze_time(0.5, 100.0), 4), freeze_time(0.0, 10.0)
    (9.2103, inf)
    """
    if lam == 0 or not math.isfinite(mu_max):
        return math.inf
    return math.log(mu_max) / lam


def _no_reason(t) -> str:
    return ""


def _keep(res, name: str, law, value):
    """Keep ``value`` on the run ``res`` for ``law`` (a result that takes no attributes keeps
    nothing); returns ``value``."""
    try:
        setattr(res, name, (law, value))
    except AttributeError:
        pass
    return value


def _kept(res, name: str, law):
    """What :func:`_keep` kept on ``res`` under ``name`` for this ``law``, else ``None``."""
    got = getattr(res, name, None)
    return got[1] if got is not None and got[0] is law else None


class Law:
    """Base of every controller's law: the contract the rest of the package asks.

    Code outside :mod:`adaptivebook.laws` never compares a law's label: it asks the
    law. What a law declares (defaults here are those of a law that claims nothing):

    ========================  ==================================================
    schema                    ``prefix``, ``pnames``, :meth:`check_param`
    states and signals        ``states``, ``inputs``, ``outputs``, ``nstates``
    assumptions               :meth:`assumed_direction`, ``assumes_constant``,
                              :meth:`check_signals`, :meth:`check_plant`
    the run                   :meth:`initial_state`, :meth:`check_state`,
                              :meth:`breakpoints`, :meth:`flip_expected`,
                              :meth:`check_trajectory`
    Lyapunov terms            ``quadratures``, :meth:`lyapunov`, :meth:`dissipation`,
                              :meth:`error_signals`, :meth:`rate`,
                              :meth:`summary_terms`
    hints                     :meth:`param_hint`, :meth:`diagnose`
    ========================  ==================================================
    """

    prefix: str = "ctrl_"
    pnames: list = []
    vector_params: tuple = ()  # constants presented as arrays even when of size 1
    matrix_params: tuple = ("Gamma",)  # presented as q x q

    #: the law's name in messages
    title: str = "the law"
    #: which loop the law closes: "regulation" (to zero), "tracking", "mrac" (data, not a switch)
    family: str = "regulation"
    #: whether the law assumes constant theta and b (exact designs: no congelation)
    assumes_constant: bool = False
    #: names of the quadratures the fused loop integrates with the states (res.quadratures)
    quadratures: tuple = ()

    def _init_runtime(self):
        self._graphs = None
        self._pcache = ParamsCache()  # keyed by value
        self._content = None  # content_key, once the graphs exist

    # the run ---------------------------------------------------------------------------
    def initial_state(self, params: dict) -> np.ndarray:
        """The controller's initial state under ``params`` (none by default)."""
        return np.zeros(0)

    def check_state(self, xc) -> None:
        """A full-loop ``x0``'s controller part, checked as the initial-state params are."""

    def check_plant(self, b, t0: float = 0.0, tf: float = 20.0) -> None:
        """Refuse a plant outside the law's class (none by default)."""

    def check_trajectory(self, loop, T, XS) -> None:
        """Checks of an accepted trajectory the law knows exactly (none by default)."""

    def param_hint(self, bare: str) -> str:
        """A hint for an unknown param ``<prefix><bare>`` ("" when none)."""
        if bare in ("lam", "k", "delta", "eps_psi"):
            return (f"; {bare} is fixed in this controller's design: build a new controller "
                    f"with {bare}=...")
        return ""

    def diagnose(self, t, xc, x, params) -> str:
        """Which quantity of the law is not finite at this point, and why ("" unknown)."""
        return ""

    def default_tolerances(self, backend: str):
        """``(rtol, atol)`` this law runs with on ``backend`` when ``simulate`` is given none
        (tighter where the back end's own defaults, ``integration.sundials.DEFAULT_TOLERANCES``,
        do not meet its claims; looser where they exceed them); ``None``: the back end's.
        Each back end a run tries (a fallback too) takes the law's own for it.

        A tolerance given to ``simulate`` always wins; ``res.rtol``/``res.atol`` say which ran.

        Examples
        --------
        >>> import adaptivebook as ab
        >>> ctrl = ab.theorem2_controller(ab.wingrock_system(), lam=0.6, delta=0.6, k=1,
        ...                               Gamma=1e-3)
        >>> ab.controller_info(ctrl)["core"].default_tolerances("sundials") is None
        True
        """
        return None

    def stiffness(self, params: dict, x0=None):
        """``(rate, why)``: the loop's fastest rate this law brings (1/s) and where it comes
        from, before the run (``(None, "")``: no estimate)."""
        return None, ""

    # the claims --------------------------------------------------------------------------
    def mismatch(self, loop) -> str:
        """Why the law's proof does not cover this loop's plant ("" when it does).

        A law designed for one strict-feedback system and closed around a plant of another
        (other regressors, another number of unknown parameters) runs, but its Lyapunov
        argument is about the system it was designed for.
        """
        mine = getattr(self, "system", None)
        theirs = plant_signals(loop.plant).get("system") if loop.plant is not None else None
        if mine is None or theirs is None or mine == theirs:
            return ""
        return (f"the controller was designed for the system {mine.name!r} (n = {mine.n}, "
                f"q = {mine.q}, regressors {mine.phi.tolist()}) but the plant is "
                f"{theirs.name!r} (n = {theirs.n}, q = {theirs.q}, regressors "
                f"{theirs.phi.tolist()}): the proof is about the former")

    # the claims --------------------------------------------------------------------------
    def reasons_not_claimed(self, res) -> list:
        """:meth:`why_not_claimed` of a run, computed once per run and law (the certificate
        and ``dissipation`` both ask it).

        Examples
        --------
        >>> import adaptivebook as ab
        >>> from adaptivebook.laws.base import law_of
        >>> loop = ab.paper.section5_loops(which=("Theorem2",))["Theorem2"]
        >>> res = ab.simulate(loop, tf=0.5, x0=ab.paper.X0)
        >>> law_of(loop.controller).reasons_not_claimed(res)
        []
        """
        got = _kept(res, "_reasons_not_claimed", self)
        if got is None:
            got = _keep(res, "_reasons_not_claimed", self, tuple(self.why_not_claimed(res)))
        return list(got)

    def why_not_claimed(self, res) -> list:
        """Why the law's inequality is measured on this run, not claimed (empty: claimed).

        The proof assumes the plant it was designed for, receiving the computed ``u``
        and read without blocks, and the assumptions on :math:`\theta(t)`, :math:`b(t)`
        over the run's horizon (Assumption 1: within ``delta``; constant for a law that
        assumes it).
        """
        loop, why = res.loop, []
        mismatch = self.mismatch(loop)
        if mismatch:
            why.append(mismatch)
        names = [blk.name for blk in (*loop.actuator, *loop.sensor)]
        if names:
            why.append(f"the loop has blocks {names} between plant and controller: the proofs "
                       "assume the plant receives the computed u and the controller reads the "
                       "true x")
        sig = plant_signals(loop.plant)
        theta, b = sig.get("theta"), sig.get("b")
        t0, tf = float(res.time[0]), float(res.time[-1])
        consts = self.constants(merged_params(loop, loop.controller, res.sim_params))
        delta = 0.0 if self.assumes_constant else consts.get("delta")
        if theta is not None and delta is not None:
            r = theta.radius(t0=t0, tf=tf)
            if r > float(delta) * (1 + 1e-12):
                bound = ("0 (the law assumes a constant theta)" if self.assumes_constant
                         else f"delta = {float(delta):g} (Assumption 1)")
                why.append(f"theta(t) varies by {r:.4g} over [{t0:g}, {tf:g}] s, more than "
                           f"{bound}")
        if b is not None:  # Assumptions 2-3: b of one sign, the law's when it assumes one
            sgn, want = b.sign(t0, tf), self.assumed_direction(consts)
            if sgn == 0:
                why.append(f"b(t) changes sign or vanishes over [{t0:g}, {tf:g}] s "
                           "(Assumptions 2-3)")
            elif want and sgn != want:
                why.append(f"sgn b(t) = {sgn:+d} but the law assumes {want:+d} (Assumption 2)")
        if self.assumes_constant and b is not None and b.radius(t0=t0, tf=tf) > 0:
            why.append(f"b(t) varies by {b.radius(t0=t0, tf=tf):.4g} over [{t0:g}, {tf:g}] s "
                       "but the law assumes a constant b")
        return why

    #: a claimed identity failing by more than this fraction of how much its terms move
    #: (the total variation of V, what the run dissipates) is not round-off of the back
    #: end's tolerances: the run did not converge
    CERTIFICATE_TOL = 1e-4

    def certificate_ratio(self, res) -> float:
        """The identity's error over how much its terms move (:meth:`certify`'s number;
        ``nan`` when the law claims no identity on this run).

        Examples
        --------
        >>> import adaptivebook as ab
        >>> from adaptivebook.laws.base import law_of
        >>> loop = ab.paper.section5_loops(which=("Theorem1",))["Theorem1"]
        >>> res = ab.simulate(loop, tf=1.0, x0=ab.paper.X0)
        >>> bool(law_of(loop.controller).certificate_ratio(res) < 1e-9)
        True
        """
        got = self._identity(res)
        return float("nan") if got is None else float(got[0].margin) / got[2]

    def _identity(self, res):
        """``(dissipation, V, scale)`` of a run whose identity the law claims, else None.

        ``scale`` is how much the identity's terms move: the total variation of V (1e6
        V(0) in a Nussbaum transient; about the dissipated integral in Section V, where
        V(0) = 3.6e5 is all estimation error) and what the run dissipates; the float
        resolution of V is the floor.
        """
        if not self.quadratures or getattr(res, "quadratures", None) is None:
            return None
        try:
            if self.reasons_not_claimed(res):
                return None
            with warnings.catch_warnings(record=True) as said:  # kept from the caller
                warnings.simplefilter("always")
                d = self.dissipation(res)
        except InputError:  # the law claims no identity on this run
            return None
        if not d.get("claimed", True):
            return None
        if not said:  # for certified_dissipation: the same numbers, nothing left unsaid
            _keep(res, "_certificate_dissipation", self, d)
        V = np.asarray(d.V, float)
        scale = max(float(np.sum(np.abs(np.diff(V)))), float(d.dissipated),
                    64 * np.finfo(float).eps * float(np.max(np.abs(V))), np.finfo(float).tiny)
        return d, V, scale

    def certified_dissipation(self, res):
        """The :meth:`dissipation` of ``res`` at the default congealed constants that the
        run's certificate computed (without a warning); ``None`` when it computed none.

        Examples
        --------
        >>> import adaptivebook as ab
        >>> from adaptivebook.laws.base import law_of
        >>> loop = ab.paper.section5_loops(which=("Theorem2",))["Theorem2"]
        >>> res = ab.simulate(loop, tf=1.0, x0=ab.paper.X0)
        >>> law = law_of(loop.controller)
        >>> law.certified_dissipation(res).margin == law.dissipation(res).margin
        True
        """
        return _kept(res, "_certificate_dissipation", self)

    def certify(self, res) -> str:
        r"""The run's own certificate: ``""`` when its claimed identity holds to the back end's
        tolerances (or the law claims none on this run), else why the run did not converge.

        Every run of a law with quadratures integrated its dissipation identity; a solver
        that returned normally but left the identity broken by more than
        :attr:`CERTIFICATE_TOL` of how much its terms move has not converged (a CVODES
        run of an n = 3 loop with a gain of 5e5 at x0 returned a margin of 509 V(0)).
        """
        got = self._identity(res)
        if got is None:
            return ""
        d, V, scale = got
        # loose tolerances asked for explain proportionally more: rtol, and atol per unit of
        # the states' scale (atol 1e-4 on III-A from x0 = 2 broke the identity by 1.6e-4)
        states = np.abs(np.asarray(res.states, float))
        size = float(np.max(states)) if states.size and np.all(np.isfinite(states)) else 0.0
        tol = max(self.CERTIFICATE_TOL, 100.0 * float(np.max(getattr(res, "rtol", 0.0))),
                  100.0 * float(np.max(getattr(res, "atol", 0.0))) / max(size, 1e-300))
        # a margin at the round-off of V itself is no failure, whatever the terms moved (a
        # run from x0 = 0 moves V by 2e-12 while V = 3.2 is resolved to 7e-16)
        floor = 64 * np.finfo(float).eps * float(np.max(np.abs(V)))
        if math.isfinite(d.margin) and d.margin <= max(tol * scale, floor):
            return ""
        return (f"the run's own dissipation identity fails by {d.margin:.3g} "
                f"({d.margin / scale:.3g} of how much the identity's terms move, "
                f"{scale:.3g}), where the "
                f"tolerances explain at most {tol:g} of it: the solver returned, but the run "
                "did not converge")

    def not_claimed(self, what: str, why: str = "") -> InputError:
        """The error of a claim this law does not make, naming the law and why."""
        return InputError(f"{what}: {self.title} claims no {what}" + (f" ({why})" if why
                                                                         else ""))

    def lyapunov(self, res, l_theta=None, l_b=None) -> np.ndarray:
        """:math:`V(t)` of the law's proof along the run ``res``."""
        raise self.not_claimed("Lyapunov function")

    def dissipation(self, res, l_theta=None, l_b=None):
        """The law's dissipation inequality measured on ``res`` (a ``Dissipation``)."""
        raise self.not_claimed("dissipation inequality")

    def error_signals(self, loop) -> list:
        """The signals whose norm the law drives to zero (default: the plant's outputs)."""
        return list(loop.plant.output_labels)

    def rate(self, params: dict) -> float:
        r"""The exponential rate the law claims, :math:`\lambda` (its constant ``lam``)."""
        names = [name for name, _ in self.pnames]
        if "lam" not in names:
            raise self.not_claimed("exponential rate", "give lam= to measure against one")
        return float(self.constants(params)["lam"])

    def summary_terms(self, res) -> dict:
        """The law's own entries of ``analysis.summary`` (its estimates' final values)."""
        return {}

    def claim_numbers(self, loop, params: dict, options: dict) -> np.ndarray:
        """Numbers the law's quadratures need beyond its constants (none by default)."""
        return np.zeros(0)

    def quadrature_fn(self, loop, params: dict, options: dict):
        """``q(t, X)``: the quadratures' integrands on python-control's route (``None``: the
        generic path integrates none, and the analysis falls back to sums over samples)."""
        return None

    #: the error a failed run of this law raises (a subclass of SimulationError)
    simulation_error = SimulationError
    #: the title of a run's response
    run_title = "Simulation"

    def horizon(self, params: dict, t0: float, tf: float, x0, rtol: float, atol: float,
                loop=None, X0=None):
        """Warn before a run past the law's usable horizon; return ``why(t)``, the sentence a
        failure at ``t`` gets appended ("" when the law has no horizon). ``loop`` and ``X0``
        (the loop's initial state) let a law estimate along the run, before it."""
        return _no_reason

    def result_extras(self, loop, params: dict, claims: dict) -> dict:
        """Attributes of the run's result this law adds (``claims``: ``theta_l``, ``b_l``)."""
        given = [k for k, v in claims.items() if v is not None]
        if given:
            raise InputError(f"{given} have no role for {self.title}: its V is built on the "
                             "nominal values (pass them to analysis.lyapunov/dissipation)")
        return {}

    # assumptions on the plant's signals ----------------------------------------------
    def assumed_direction(self, consts: dict) -> int:
        r"""The sign of :math:`b(t)` the law assumes (Assumption 2); 0 when it needs none."""
        return 0

    def check_signals(self, theta, b, consts: dict, t0: float = 0.0, tf: float = 20.0, *,
                      where: str = "the simulated", stacklevel: int = 4) -> None:
        r"""Assumptions 1-3 for this law over ``[t0, tf]``: :math:`b(t)` of one sign (and of the
        law's direction when it assumes one), :math:`\theta(t)` within ``delta`` (constant for
        a law that assumes it) and :math:`b(t)` constant for such a law (warnings)."""
        delta = 0.0 if self.assumes_constant else consts.get("delta")
        check_assumptions_over(theta, b, delta, self.assumed_direction(consts), t0, tf,
                               who=self.title, constant_b=self.assumes_constant,
                               where=where, stacklevel=stacklevel)

    def flip_expected(self, params: dict, b, t0: float = 0.0) -> str:
        r"""Why the run starts with its Nussbaum gain of the wrong sign (``""``: it does not).

        :math:`u = \mathcal N(\xi)\bar u` drives :math:`s_n` by
        :math:`b\,\mathcal N(\xi)\,\kappa\, s_n`, stabilizing when :math:`b\,\mathcal N(\xi) < 0`;
        as :math:`\xi` only grows, :math:`b(t_0)\,\mathcal N(\xi_0^+) > 0` means :math:`\xi`
        must travel past a sign change of :math:`\mathcal N` first (the flip transient).
        ``simulate``'s
        ``backend="auto"`` then takes scipy: on such runs LSODA's switch between Adams
        and BDF needed 3-6x fewer calls than CVODES' BDF and was 1.4-2.8x faster
        (benchmarks/RESULTS.md). Laws without a Nussbaum gain return ``""``.
        """
        N = getattr(self, "nussbaum", None)
        if N is None or b is None or not hasattr(b, "value"):
            return ""
        xi0 = float(params.get(self.prefix + "xi0", 0.0))
        n0 = N(xi0) or N(xi0 + 1e-6)  # xi' >= 0: the sign just above xi0
        b0 = float(b.value(t0))
        if b0 * n0 > 0:
            return (f"the Nussbaum gain must flip: b({t0:g}) = {b0:.3g} and N(xi0) = {n0:.3g} "
                    "have the same sign, and on such runs LSODA needs 3-6x fewer calls "
                    "than CVODES")
        return ""

    # pickling: the description only --------------------------------------------------
    def __getstate__(self):
        state = dict(self.__dict__)
        for key in ("_graphs", "_pcache", "_content", "_stiffness_memo", "_kappa0_memo"):
            state.pop(key, None)
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        self._init_runtime()

    # params ----------------------------------------------------------------------------
    @property
    def n_p(self) -> int:
        """Length of the constant vector the graphs read."""
        return sum(size for _, size in self.pnames)

    def check_param(self, name: str, value):  # pragma: no cover - every law defines it
        """One design constant validated, naming the parameter and the assumption it serves."""
        raise NotImplementedError

    def _values(self, params: dict) -> list:
        try:
            return [params[self.prefix + name] for name, _ in self.pnames]
        except KeyError as err:
            raise InputError(f"params lack {err.args[0]!r}: this controller's constants are "
                             f"{[self.prefix + n for n, _ in self.pnames]}") from None

    def _present(self, name: str, value):
        """How ``constants`` shows one checked constant: float, array or q x q matrix."""
        v = np.asarray(value)
        if name in self.matrix_params:
            return v.reshape(self.q, self.q)
        if name in self.vector_params or v.size != 1:
            return v
        return float(v.ravel()[0])

    def _derived(self, c: dict) -> dict:
        """Quantities that follow from the constants (none by default)."""
        return {}

    def _vector(self, checked: dict, c: dict):
        """The flat constant vector of the graphs (the checked values in ``pnames`` order).

        ``mu_max`` enters as the freezing time ``T = ln(mu_max)/lambda`` the graphs read.
        """
        vec = np.concatenate([np.ravel(checked[name]) for name, _ in self.pnames])
        names = [name for name, _ in self.pnames]
        if "mu_max" in names:
            j = sum(size for _, size in self.pnames[:names.index("mu_max")])
            vec[j] = freeze_time(c["lam"], c["mu_max"])
        return vec

    def _build(self, values):
        checked = {name: self.check_param(name, v) for (name, _), v in zip(self.pnames, values)}
        c = {name: self._present(name, v) for name, v in checked.items()}
        c.update(self._derived(c))
        return self._vector(checked, c), c

    def constants(self, params: dict) -> dict:
        """The effective design constants under ``params``, by name (validated, cached)."""
        values = self._values(params)
        return dict(self._pcache.get(values, lambda: self._build(values))[1])

    def pvector(self, params: dict) -> np.ndarray:
        """The graphs' constant vector from python-control ``params`` (validated, cached)."""
        values = self._values(params)
        return self._pcache.get(values, lambda: self._build(values))[0]

    # the remedy mu_max: the instant mu freezes -----------------------------------------
    def freeze_time(self, params: dict) -> float:
        r""":math:`T = \ln(\mu_\max)/\lambda` under ``params`` (never: ``inf``, or no ``mu_max``).

        Examples
        --------
        >>> import adaptivebook as ab
        >>> c = ab.theorem2_controller(ab.wingrock_system(), lam=0.5, delta=0.6, k=1,
        ...                            Gamma=1e-3, mu_max=100.0)
        >>> core = ab.controller_info(c)["core"]
        >>> round(core.freeze_time(c.params), 4)
        9.2103
        """
        if "mu_max" not in [name for name, _ in self.pnames]:
            return math.inf
        c = self.constants(params)
        return freeze_time(c["lam"], c["mu_max"])

    def breakpoints(self, params: dict, t0: float, tf: float) -> list[float]:
        r"""The instants in ``(t0, tf)`` where the law jumps: ``[T]`` when mu freezes there.

        At ``T`` the rate :math:`\lambda(t)` that the recursion sees drops from
        ``lambda`` to 0, so ``alpha_i``, ``z_i`` (:math:`i \ge 2`) and ``u`` jump
        while the states stay continuous: a solver should restart there.

        Examples
        --------
        >>> import math
        >>> import adaptivebook as ab
        >>> c = ab.theorem1_controller(ab.wingrock_system(), lam=0.5, delta=0.6, k=1,
        ...                            Gamma=1e-3, rho_hat0=-0.3, mu_max=math.e)
        >>> ab.controller_info(c)["core"].breakpoints(c.params, 0.0, 5.0)
        [2.0]
        """
        T = self.freeze_time(params)
        return [T] if t0 < T < tf else []

    # graphs ----------------------------------------------------------------------------
    @property
    def graphs(self):
        """The law's expression graphs, built on first use (and after unpickling)."""
        if self._graphs is None:
            self._graphs = self._build_graphs()
        return self._graphs

    def _build_graphs(self):  # pragma: no cover - laws with graphs define it
        raise NotImplementedError(f"{type(self).__name__} has no expression graphs")


class GraphLaw(Law):
    """A law evaluated as two expression graphs on ``[t, inputs, states, constants]``.

    ``graphs = (step, out)``: ``step`` gives ``u`` and then the states'
    derivatives (the estimators' dynamics follow ``u``), ``out`` the controller's
    outputs. The update and output functions python-control calls, and the evaluation on
    many samples, are the same for every such law.
    """

    def _fill(self, t, xc, u, params):
        f = self.graphs[0].inbuf
        ni, ns = len(self.inputs), self.nstates
        f[0] = t
        f[1:1 + ni] = u
        f[1 + ni:1 + ni + ns] = xc
        f[1 + ni + ns:] = self.pvector(params)

    def updfcn(self, t, xc, u, params):
        """The estimators' dynamics (python-control's update function)."""
        step = self.graphs[0]
        self._fill(t, xc, u, params)
        step.trigger()
        return step.outbuf[1:1 + self.nstates].copy()

    def outfcn(self, t, xc, u, params):
        """The controller's outputs, ``u`` first (python-control's output function)."""
        step, out = self.graphs
        self._fill(t, xc, u, params)
        out.inbuf[:] = step.inbuf
        out.trigger()
        return out.outbuf.copy()

    def graph_sx(self, t, inputs, xc, p):
        """``(step, out)`` as SX on SX arguments: the law inside a loop's graph.

        ``inputs`` the controller's inputs in order, ``xc`` its states (a list or an SX
        column), ``p`` its constant vector.
        """
        xc = list(ca.vertsplit(xc)) if isinstance(xc, ca.SX) else list(xc)
        flat = ca.vertcat(t, *inputs, *xc, p)
        step, out = self.graphs
        return step.graph.call([flat])[0], out.graph.call([flat])[0]

    def quadrature_sx(self, t, step, inputs, xc, p, truth: dict, c) -> list:
        r"""The two integrands of the dissipation identity, from the step's outputs.

        The step gives :math:`[u, \dot x_c, r, \dot\xi, \mathcal N]`: the quadratures are :math:`r`
        (what the proof dissipates) and :math:`(b\,\mathcal N + 1)\,\dot\xi`, with the
        plant's true ``b`` (``truth["b"]``; ``truth["theta"]`` and the plant's states
        ``truth["x"]`` too). ``c`` holds :meth:`claim_numbers`.
        """
        nc = self.nstates
        return [step[1 + nc], (truth["b"] * step[3 + nc] + 1) * step[2 + nc]]

    def content_key(self) -> str:
        """A hash of the law's graphs: what it computes, whatever it is called."""
        key = getattr(self, "_content", None)
        if key is None:
            h = hashlib.sha1()
            for fn in self.graphs:
                h.update(fn.graph.serialize().encode())
            key = self._content = h.hexdigest()[:20]
        return key

    def outputs_many(self, T, XC, U, params, fn=None):
        """:meth:`outfcn` on many samples: ``XC`` (nstates, len(T)), ``U`` (ninputs, len(T)).

        ``fn`` is the outputs Function to use (one with its own buffers, see
        :meth:`adaptivebook.core.engine.Function.fresh`); default the shared one.
        """
        T = np.atleast_1d(np.asarray(T, float))
        P = np.broadcast_to(self.pvector(params)[:, None], (self.n_p, T.size))
        return (fn or self.graphs[1]).many(np.vstack([T[None, :], U, XC, P]))
