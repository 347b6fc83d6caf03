r"""Plain model-reference adaptive control (direct MRAC, Lyapunov rule), for comparison.

This is the classical design the paper's methods are usually compared with
(MATLAB's wing-rock example uses one of this kind): a reference model

.. math::

    \dot x_m = A_m x_m + B_m r, \qquad A_m \text{ Hurwitz, companion form}, \quad
    B_m = [0, \dots, 0, b_m]^\top,

and, for a *matched* plant of the class (1) (:math:`\phi_i = 0` for :math:`i < n`, so
the unknowns enter with the input: :math:`\dot x_n = \theta^\top \phi(x) + b u`), the law

.. math::

    u = k_x^\top x + k_r r - w^\top \phi(x)

with the three gain vectors adapted by the Lyapunov rule. The matching
conditions :math:`A_c + e_n b k_x^{*\top} = A_m`, :math:`b k_r^* = b_m`,
:math:`b w^* = \theta` give the ideal gains :math:`k_x^* = a_m / b`
(:math:`a_m^\top` the last row of :math:`A_m`), :math:`k_r^* = b_m / b`,
:math:`w^* = \theta / b`. With :math:`e = x - x_m`, :math:`s = e_n^\top P e` and
:math:`A_m^\top P + P A_m = -Q`,

.. math::

    V = e^\top P e + |b| \left(\tilde k_x^\top \Gamma_x^{-1} \tilde k_x
        + \tilde k_r^2 / \gamma_r + \tilde w^\top \Gamma_w^{-1} \tilde w\right)

(:math:`\tilde k = k - k^*`) and the updates

.. math::

    \dot k_x = -\operatorname{sgn}(b) \Gamma_x x s, \quad
    \dot k_r = -\operatorname{sgn}(b) \gamma_r r s, \quad
    \dot w = \operatorname{sgn}(b) \Gamma_w \phi(x) s

give :math:`\dot V = -e^\top Q e` exactly, **if** :math:`\theta` and :math:`b` are
constant and :math:`\operatorname{sgn}(b)` is known. With :math:`V` built on constant
values :math:`\ell_\theta`, :math:`\ell_b` (the ideal gains of those, and :math:`|\ell_b|`
in place of :math:`|b|`) and a plant whose :math:`\theta(t)`, :math:`b(t)` differ from
them, the identity becomes (:func:`lyapunov_rate`)

.. math::

    \begin{aligned}
    \dot V &= -e^\top Q e + L, \qquad
        L = 2 s \left((b - \operatorname{sgn}(b) |\ell_b|) \Delta + d\right),\\
    \Delta &= \tilde k_x^\top x + \tilde k_r r - \tilde w^\top \phi,\\
    d &= (b / \ell_b - 1)(a_m^\top x + b_m r) + (\theta - (b / \ell_b) \ell_\theta)^\top \phi,
    \end{aligned}

where :math:`\operatorname{sgn}(b)` is the sign the law assumes (``direction``), so
:math:`b - \operatorname{sgn}(b) |\ell_b| = b - \ell_b` when :math:`\ell_b` has that sign;
and nothing in the law dominates :math:`L`: no rate, no bound on the estimates.

**Why the direct form** :math:`u = k_x^\top x + k_r r - w^\top \phi` rather than an
estimate of :math:`1/b` multiplying a certainty-equivalence law: the unknown
*controller* parameters :math:`k_x^*, k_r^*, w^*` enter :math:`u` linearly, so the
Lyapunov rule needs only :math:`\operatorname{sgn}(b)` and never divides by an
estimate (no singularity at :math:`\hat b = 0`, no projection); it is also the form
of the MRAC block in MATLAB's example. The price: :math:`n + 1 + q` estimates instead
of :math:`q + 1`.

Blocks: :func:`mrac_reference_model` (``ct.ss``, input ``r``, outputs
``xm1..xmn`` and ``rm``, the command the model sees), :func:`mrac_controller`
(a ``NonlinearIOSystem`` with inputs ``x1..xn, xm1..xmn, r``), :func:`mrac_loop`
(interconnection by signal name with a command) and :func:`simulate_mrac`
(the loop as one graph, or python-control's ``dynamics``, restarting at every jump
of :math:`\theta(t)`, :math:`b(t)` and of the command).

The law and its Lyapunov terms are written once, as expression graphs
(:func:`_law_graphs`: :math:`u`, the updates, the controller's outputs, :math:`V`,
:math:`e^\top Q e`, :math:`L`): the controller's python-control update and output
functions, the fused loop graph, the quadratures of either path and
:func:`mrac_lyapunov`, :func:`mrac_dissipation`, :func:`lyapunov_rate` evaluate them.
"""

from __future__ import annotations

import casadi as ca
import control as ct
import numpy as np
from scipy.linalg import solve_continuous_lyapunov

from ..core import engine
from ..core.errors import SimulationError
from ..core.params import frozen, merged_params
from ..core.results import Dissipation, signal
from ..core.validation import (
    InputError,
    InputTypeError,
    check_positive,
    check_real,
    check_real_array,
    check_spd,
    check_vector,
)
from ..loop.connect import Loop, connect, loop_of
from ..model.systems import StrictFeedback, plant_signals
from .base import GraphLaw, law_of

__all__ = [
    "companion_model",
    "mrac_reference_model",
    "mrac_controller",
    "ideal_gains",
    "mrac_loop",
    "lyapunov_rate",
    "mrac_lyapunov",
    "mrac_dissipation",
    "MRACLoop",
    "MRACSimulationError",
]


# ----------------------------------------------------------------------------- matrices
def companion_model(n: int, bandwidth: float = 2.0):
    r"""``(Am, Bm)`` of :math:`\dot x_m = A_m x_m + B_m r` with
    :math:`X_{m1}(s) = \omega^n / (s + \omega)^n \, R(s)`.

    The companion form (:math:`x_{m,i+1} = \dot x_{m,i}`) with all poles at
    :math:`-\omega` (``-bandwidth``) and unit DC gain.

    Examples
    --------
    >>> from adaptivebook.laws.mrac import companion_model
    >>> Am, Bm = companion_model(2, 2.0)
    >>> Am.tolist(), Bm.ravel().tolist()
    ([[0.0, 1.0], [-4.0, -4.0]], [0.0, 4.0])
    """
    if isinstance(n, bool) or int(n) != n or n < 1:
        raise InputError(f"n={n} must be a positive integer (the plant's order)")
    n = int(n)
    w = check_positive(bandwidth, "bandwidth", "the model's poles are all at -bandwidth")
    coeffs = np.poly(np.full(n, -w))
    Am = np.zeros((n, n))
    Am[:-1, 1:] = np.eye(n - 1)
    Am[-1, :] = -coeffs[1:][::-1]
    Bm = np.zeros((n, 1))
    Bm[-1, 0] = w**n
    return Am, Bm


def _check_Am(Am, n: int, name: str) -> np.ndarray:
    A = check_real_array(Am, name)
    if A.ndim == 0 and n == 1:
        A = A.reshape(1, 1)
    if A.shape != (n, n):
        raise InputError(f"{name} has shape {A.shape}, expected ({n}, {n}) (the plant's order)")
    shift = np.zeros((n - 1, n))
    shift[:, 1:] = np.eye(n - 1)
    if n > 1 and not np.array_equal(A[:-1], shift):
        raise InputError(f"{name} must be in companion form (rows 1..n-1 = [0 I]): the matching "
                         "condition Ac + e_n b kx*' = Am lets the feedback change only the "
                         "last row of the plant's chain of integrators")
    if not np.all(np.linalg.eigvals(A).real < 0):
        raise InputError(f"{name} must be Hurwitz (eigenvalues {np.linalg.eigvals(A).tolist()}):"
                         " the reference model must be stable and Am' P + P Am = -Q needs it")
    return A


def _check_direction(value, name: str) -> int:
    if isinstance(value, (bool, np.bool_)) or value not in (1, -1):
        raise InputError(f"{name}={value!r} must be +1 or -1: plain MRAC assumes the sign of b "
                         "known and constant (the Lyapunov rule multiplies by sgn(b))")
    return int(value)


def _matched(system) -> None:
    if not isinstance(system, StrictFeedback):
        raise InputTypeError("system must be an adaptivebook.StrictFeedback (the class (1))")
    n = system.n
    if n > 1 and any(e != 0 for e in system.phi[:n - 1, :]):
        raise InputError("plain MRAC needs matched uncertainty: phi_i = 0 for i < n (the "
                         "unknowns must enter with the input, x_n' = theta' phi(x) + b u); "
                         f"this system has phi = {system.phi.tolist()}")


# ----------------------------------------------------------------------------- reference model
class _ReferenceSS(ct.StateSpace):
    """A ``control.StateSpace`` that pickles (python-control's own holds two lambdas)."""

    def __reduce__(self):
        return (_rebuild_reference, (np.asarray(self.A), np.asarray(self.B), np.asarray(self.C),
                                     np.asarray(self.D), list(self.input_labels),
                                     list(self.output_labels), list(self.state_labels),
                                     self.name, dict(getattr(self, "_adaptivebook", {}))))


def _rebuild_reference(A, B, C, D, inputs, outputs, states, name, info):
    sys = _ReferenceSS(A, B, C, D, inputs=inputs, outputs=outputs, states=states, name=name)
    sys._adaptivebook = info
    return sys


def mrac_reference_model(n: int, bandwidth: float = 2.0, smooth: bool = False,
                         name: str = "refm"):
    r"""The MRAC reference model :math:`\dot x_m = A_m x_m + B_m r_m` as a ``control.StateSpace``.

    Input ``r`` (the pilot's command); outputs ``xm1..xmn`` and ``rm``, the
    command the model is driven by, which the controller's input ``r`` takes.
    ``smooth=False``: ``rm = r`` (MATLAB's arrangement: the square wave drives
    ``xm`` directly). ``smooth=True``: a first-order prefilter
    :math:`\dot r_m = \omega (r - r_m)` (:math:`\omega` = ``bandwidth``) comes first, so
    ``xm1`` is the output of :math:`\omega^{n+1}/(s + \omega)^{n+1}`, the reference
    :func:`~adaptivebook.model.references.reference_model` gives the tracking designs (the
    same :math:`y_r` from zero initial states).
    In both cases :math:`\dot x_m = A_m x_m + B_m r_m` holds exactly with
    ``(Am, Bm) = companion_model(n, bandwidth)``.

    Examples
    --------
    >>> from adaptivebook.laws.mrac import mrac_reference_model
    >>> ref = mrac_reference_model(2, 2.0)
    >>> ref.input_labels, ref.output_labels
    (['r'], ['xm1', 'xm2', 'rm'])
    >>> round(float(ref.dcgain()[0, 0]), 12)
    1.0
    """
    Am, Bm = companion_model(n, bandwidth)
    n = Am.shape[0]
    w = float(bandwidth)
    xm = [f"xm{i + 1}" for i in range(n)]
    if smooth:
        A = np.zeros((n + 1, n + 1))
        A[:n, :n], A[:n, n] = Am, Bm[:, 0]
        A[n, n] = -w
        B = np.zeros((n + 1, 1))
        B[n, 0] = w
        C, D = np.eye(n + 1), np.zeros((n + 1, 1))
        states = xm + ["rm"]
    else:
        A, B = Am, Bm
        C = np.vstack([np.eye(n), np.zeros((1, n))])
        D = np.zeros((n + 1, 1))
        D[n, 0] = 1.0
        states = list(xm)
    return _rebuild_reference(A, B, C, D, ["r"], xm + ["rm"], states, name,
                              {"role": "mrac_reference", "Am": Am, "Bm": Bm, "n": n,
                               "bandwidth": w, "smooth": bool(smooth)})


# ----------------------------------------------------------------------------- the law
_PNAMES = ("Am", "Q", "gamma_x", "gamma_r", "gamma_w", "direction", "kx0", "kr0", "w0")


class _MRACLaw(GraphLaw):
    r"""The MRAC law as expression graphs (picklable), params checked on change.

    Four graphs, written once in :func:`_law_graphs`: :attr:`graphs` on
    ``[t, x, xm, r, kx, kr, w, p]`` (``p``: :meth:`pvector`, i.e.
    :math:`P, Q, \Gamma_x, \gamma_r, \Gamma_w, \operatorname{sgn}(b)`), ``step`` (``u``, then
    the estimates' derivatives) and ``out`` (the controller's outputs), and
    :attr:`lyapunov_graphs` on ``[..., p, theta, b, ell]`` (``ell``: the constants of
    :math:`V` from :class:`_Pieces`), ``lyap`` (``V``, ``e' Q e``, ``L``) and ``dV``
    (:math:`\partial V / \partial (x, x_m, k)`). python-control's update and output
    functions (:class:`~adaptivebook.laws.base.GraphLaw`), the fused loop graph, the
    generic path's quadratures and :func:`mrac_lyapunov`, :func:`mrac_dissipation`,
    :func:`lyapunov_rate` all evaluate these.
    """

    def __init__(self, system: StrictFeedback, prefix: str):
        self.system, self.prefix = system, prefix
        self.n, self.q = system.n, system.q
        n, q = self.n, self.q
        self.xm_names = [f"xm{i + 1}" for i in range(n)]
        self.inputs = system.state_names + self.xm_names + ["r"]
        self.states = [f"kx{i + 1}" for i in range(n)] + ["kr"] + [f"w{j + 1}" for j in range(q)]
        self.nstates = len(self.states)
        self.outputs = (["u"] + [f"e{i + 1}" for i in range(n)] + ["V_e"] + self.states)
        sizes = {"Am": n * n, "Q": n * n, "gamma_x": n * n, "gamma_w": q * q, "kx0": n, "w0": q}
        self.pnames = [(name, sizes.get(name, 1)) for name in _PNAMES]
        self._init_runtime()

    @property
    def n_p(self) -> int:
        """Length of the graphs' constant vector :meth:`pvector` (not the params' sizes)."""
        return 3 * self.n * self.n + self.q * self.q + 2

    @property
    def n_ell(self) -> int:
        """Length of ``ell``, the constants of :math:`V` and :math:`L` (:class:`_Pieces`)."""
        m = self.n + 1 + self.q
        return m + m * m + self.q + 1 + self.n + 1

    # params (schema, cache and pickling: adaptivebook.laws.base.Law) ---------------------------
    def check_param(self, name, value):
        p, n, q = self.prefix + name, self.n, self.q
        if name == "Am":
            return _check_Am(value, n, p)
        if name == "Q":
            return check_spd(value, n, p, "Q = Q' > 0 makes V' = -e' Q e negative definite")
        if name == "gamma_x":
            return check_spd(value, n, p, "adaptation gain Gx = Gx' > 0 of kx")
        if name == "gamma_w":
            return check_spd(value, q, p, "adaptation gain Gw = Gw' > 0 of w")
        if name == "gamma_r":
            return check_positive(value, p, "adaptation gain of kr")
        if name == "direction":
            return _check_direction(value, p)
        if name == "kx0":
            return check_vector(value, n, p)
        if name == "w0":
            return check_vector(value, q, p)
        if name == "kr0":
            return check_real(value, p)
        raise KeyError(name)  # pragma: no cover

    def _present(self, name, value):
        return value  # matrices, vectors and floats as checked

    title = "MRAC"

    def assumed_direction(self, consts: dict) -> int:
        return int(consts["direction"])

    def build_loop(self, plant, controller, reference, *, command=None, name="mrac_loop",
                   actuator=(), sensor=(), check_assumptions=True):
        """The loop :func:`~adaptivebook.sim.simulator.closed_loop` builds for this law."""
        if list(actuator) or list(sensor):
            raise InputError("an MRAC loop takes no actuator or sensor blocks (its law and "
                             "Lyapunov function V = e' P e + ... assume u reaches the plant)")
        if command is None:
            raise InputError("an MRAC loop needs command= (the reference model's input r(t))")
        return mrac_loop(plant, controller, reference, command, name=name,
                         check_assumptions=check_assumptions)

    # the run (the contract of laws.base.Law) ----------------------------------------------
    run_title = "MRAC simulation"

    def initial_state(self, params: dict) -> np.ndarray:
        """``kx0, kr0, w0`` under ``params``."""
        c = self.constants(params)
        return np.concatenate([c["kx0"], [c["kr0"]], c["w0"]])

    def claim_numbers(self, loop, params: dict, options: dict) -> np.ndarray:
        """``ell``: the constants :math:`V` and :math:`L` are built on (``theta_l``, ``b_l``)."""
        return _Pieces(loop, params, options.get("theta_l"), options.get("b_l")).ell

    def quadrature_sx(self, t, step, inputs, xc, p, truth: dict, c) -> list:
        """:math:`e^\top Q e` and :math:`L` (the law's graph ``lyap``) with the true
        :math:`\theta`, :math:`b`."""
        flat = ca.vertcat(t, *inputs, *xc, p, *truth["theta"], truth["b"], c)
        terms = self.lyapunov_graphs[0].graph.call([flat])[0]
        return [terms[1], terms[2]]

    def quadrature_fn(self, loop, params: dict, options: dict):
        """``q(t, X)``: the same two integrands on python-control's route (the generic path)."""
        pc = _Pieces(loop, params, options.get("theta_l"), options.get("b_l"))
        sig, cmd = loop.signal, loop.command

        def r_of_t(t):
            if sig is not None:
                return float(np.asarray(sig(t)).ravel()[0])
            return float(cmd.output(t, [], [])[cmd.output_labels.index("r")])

        return lambda t, X: pc.integrands(t, X, pc.rm(X, t, r_of_t))

    def result_extras(self, loop, params: dict, claims: dict) -> dict:
        """``ell``: the ``(theta_l, b_l)`` the run's ``V`` and ``L`` are built on."""
        return {"ell": _ells(loop, claims.get("theta_l"), claims.get("b_l"))}

    # the claims (the contract of laws.base.Law) -------------------------------------------
    family = "mrac"
    quadratures = ("int_eQe", "int_L")

    def lyapunov(self, res, l_theta=None, l_b=None) -> np.ndarray:
        return mrac_lyapunov(res, theta_l=l_theta, b_l=l_b)

    def dissipation(self, res, l_theta=None, l_b=None):
        if l_theta is not None or l_b is not None:
            raise InputError("dissipation of an MRAC run: its V and L are built on the "
                             "constants the run used (simulate(..., theta_l=, b_l=)); "
                             "pass them there, not here")
        return mrac_dissipation(res)

    def error_signals(self, loop) -> list:
        """The model-following error :math:`e = x - x_m`."""
        return [f"e{i + 1}" for i in range(self.n)]

    def rate(self, params: dict) -> float:
        raise self.not_claimed("exponential rate", "MRAC proves e -> 0 with V' = -e'Qe + L, "
                               "not a decay like e^(-lambda t); give lam= to measure against one")

    def summary_terms(self, res) -> dict:
        est = {name: signal(res, name) for name in self.states}
        return {"estimates_final": {k: float(v[-1]) for k, v in est.items()},
                "max_abs_estimate": float(max(np.max(np.abs(v)) for v in est.values()))}

    def _derived(self, c: dict) -> dict:
        """``P``, the solution of ``Am' P + P Am = -Q``."""
        P = solve_continuous_lyapunov(c["Am"].T, -c["Q"])
        return {"P": 0.5 * (P + P.T)}

    def _vector(self, checked, c):
        """The graphs' constants: ``P, Q, Gx`` (row-major), ``gr``, ``Gw``, ``sgn(b)``."""
        return np.concatenate([c["P"].ravel(), c["Q"].ravel(), c["gamma_x"].ravel(),
                               [c["gamma_r"]], c["gamma_w"].ravel(), [c["direction"]]])

    def _build_graphs(self):
        return _law_graphs(self)[:2]

    @property
    def lyapunov_graphs(self):
        r"""``(lyap, dV)``: :math:`V, e^\top Q e, L` and :math:`\nabla V` (the system's cache)."""
        return _law_graphs(self)[2:]


def _matrix(v, i, rows, cols):
    """``rows x cols`` matrix stored row-major from ``v[i]`` on, and the next index."""
    return ca.reshape(v[i:i + rows * cols], cols, rows).T, i + rows * cols


def _law_graphs(law: _MRACLaw):
    r"""``(step, out, lyap, dV)`` of the MRAC law (cached per process on the system).

    The law's equations, once: with :math:`e = x - x_m`, :math:`s = e_n^\top P e`,

    .. math::

        u = k_x^\top x + k_r r - w^\top \phi(x), \quad
        \dot k_x = -\operatorname{sgn}(b) \Gamma_x x s, \quad
        \dot k_r = -\operatorname{sgn}(b) \gamma_r r s, \quad
        \dot w = \operatorname{sgn}(b) \Gamma_w \phi s,

    and the Lyapunov terms of the module docstring, :math:`V`, :math:`e^\top Q e` and
    :math:`L` (``dV`` is the gradient of :math:`V` by automatic differentiation).
    """
    key = ("mrac_law", 1)
    cache = law.system._cache
    if key in cache:
        return cache[key]
    n, q = law.n, law.q
    m = n + 1 + q
    t, r, b = ca.SX.sym("t"), ca.SX.sym("r"), ca.SX.sym("b")
    xs, xms, ks = engine.symbols("x", n), engine.symbols("xm", n), engine.symbols("k", m)
    ths = engine.symbols("theta", q)
    p, ell = ca.SX.sym("p", law.n_p), ca.SX.sym("ell", law.n_ell)
    P, i = _matrix(p, 0, n, n)
    Q, i = _matrix(p, i, n, n)
    Gx, i = _matrix(p, i, n, n)
    gr = p[i]
    Gw, i = _matrix(p, i + 1, q, q)
    sg = p[i]
    star = ell[:m]
    W, i = _matrix(ell, m, m, m)
    th_l, b_l, am, bm = ell[i:i + q], ell[i + q], ell[i + q + 1:i + q + 1 + n], ell[-1]
    x, xm, k, th = ca.vertcat(*xs), ca.vertcat(*xms), ca.vertcat(*ks), ca.vertcat(*ths)
    phi = _phi_sx(law.system, xs)
    e = x - xm
    s = ca.dot(P[:, n - 1], e)
    u = ca.dot(k[:n], x) + k[n] * r - ca.dot(k[n + 1:], phi)
    dk = ca.vertcat(-sg * s * ca.mtimes(Gx, x), -sg * s * gr * r, sg * s * ca.mtimes(Gw, phi))
    Ve = ca.dot(e, ca.mtimes(P, e))
    kt = k - star
    V = Ve + ca.dot(kt, ca.mtimes(W, kt))
    eQe = ca.dot(e, ca.mtimes(Q, e))
    delta = ca.dot(kt[:n], x) + kt[n] * r - ca.dot(kt[n + 1:], phi)
    d = (b / b_l - 1) * (ca.dot(am, x) + bm * r) + ca.dot(th - (b / b_l) * th_l, phi)
    L = 2 * s * ((b - sg * ca.fabs(b_l)) * delta + d)
    law_in = [t, x, xm, r, k, p]
    lyap_in = [*law_in, th, b, ell]
    fns = (engine.Function("mrac_step", law_in, [u, dk]),
           engine.Function("mrac_out", law_in, [u, e, Ve, k]),
           engine.Function("mrac_lyapunov", lyap_in, [V, eQe, L]),
           engine.Function("mrac_dV", lyap_in, [ca.gradient(V, ca.vertcat(x, xm, k))]))
    cache[key] = fns
    return fns


def mrac_controller(system: StrictFeedback, direction: int, bandwidth: float = 2.0, Am=None,
                    Q=1.0, gamma_x=1.0, gamma_r: float = 1.0, gamma_w=1.0, kx0=0.0,
                    kr0: float = 0.0, w0=0.0, name: str = "mrac", prefix: str = "mrac_"):
    r"""Direct MRAC with the Lyapunov rule, for a matched plant of the class (1).

    :math:`u = k_x^\top x + k_r r - w^\top \phi(x)`; with :math:`e = x - x_m` and
    :math:`s = e_n^\top P e`, :math:`\dot k_x = -\operatorname{sgn}(b) \Gamma_x x s`,
    :math:`\dot k_r = -\operatorname{sgn}(b) \gamma_r r s`,
    :math:`\dot w = \operatorname{sgn}(b) \Gamma_w \phi s` (derivation in the module
    docstring). Assumes: :math:`\theta` and :math:`b` constant, :math:`\operatorname{sgn}(b)`
    known, matched uncertainty (:math:`\phi_i = 0` for :math:`i < n`).

    Parameters
    ----------
    system : StrictFeedback
        A matched system; ``phi`` is its last regressor row.
    direction : {1, -1}
        The known :math:`\operatorname{sgn}(b)`.
    bandwidth : float
        ``Am = companion_model(n, bandwidth)[0]`` unless ``Am`` is given.
    Am : array_like, optional
        The reference model's matrix (companion form, Hurwitz); must be the
        one of the reference model in the loop (:func:`mrac_loop` checks).
    Q : float, vector or matrix
        :math:`Q = Q^\top > 0` of :math:`A_m^\top P + P A_m = -Q`.
    gamma_x, gamma_w : float, vector or matrix
        Adaptation gains :math:`\Gamma_x` (n x n) and :math:`\Gamma_w` (q x q), symmetric
        positive definite.
    gamma_r : float
        Adaptation gain :math:`\gamma_r > 0` of ``kr``.
    kx0, kr0, w0 : float or sequence
        Initial estimates (the states' initial values in :func:`simulate_mrac`).
    name, prefix : str
        The system's name and the prefix of its params (``mrac_gamma_x`` ...).

    Returns
    -------
    control.NonlinearIOSystem
        Inputs ``x1..xn, xm1..xmn, r``; outputs ``u``, ``e1..en``,
        ``V_e`` (:math:`e^\top P e`) and the estimates ``kx1..kxn, kr, w1..wq`` (also its states).

    Examples
    --------
    >>> from adaptivebook.laws.mrac import mrac_controller
    >>> import adaptivebook as ab
    >>> c = mrac_controller(ab.wingrock_system(), direction=-1, gamma_w=10.0)
    >>> c.input_labels, c.state_labels
    (['x1', 'x2', 'xm1', 'xm2', 'r'], ['kx1', 'kx2', 'kr', 'w1', 'w2'])
    >>> c.params["mrac_gamma_w"].tolist()
    [[10.0, 0.0], [0.0, 10.0]]
    """
    _matched(system)
    law = _MRACLaw(system, prefix)
    if Am is None:
        Am = companion_model(system.n, bandwidth)[0]
    raw = {"Am": Am, "Q": Q, "gamma_x": gamma_x, "gamma_r": gamma_r, "gamma_w": gamma_w,
           "direction": direction, "kx0": kx0, "kr0": kr0, "w0": w0}
    params = {prefix + k: law.check_param(k, v) for k, v in raw.items()}
    sys = ct.nlsys(law.updfcn, law.outfcn, inputs=law.inputs, outputs=law.outputs,
                   states=law.states, name=name, params=frozen(params))
    sys._adaptivebook = {"role": "mrac_controller", "law": law, "prefix": prefix}
    return sys


def _law(ctrl) -> _MRACLaw:
    info = getattr(ctrl, "_adaptivebook", {})
    if info.get("role") != "mrac_controller":
        raise InputError(f"{getattr(ctrl, 'name', ctrl)!r} is not a controller of "
                         "adaptivebook.laws.mrac.mrac_controller")
    return info["law"]


def ideal_gains(controller, theta, b, params: dict | None = None) -> dict:
    r"""The matching gains :math:`k_x^* = a_m/b`, :math:`k_r^* = b_m/b`, :math:`w^* = \theta/b`.

    :math:`a_m^\top` is the last row of the controller's ``Am`` and :math:`b_m` is ``-Am[-1, 0]``
    (unit DC gain, as :func:`companion_model` builds it).

    Examples
    --------
    >>> from adaptivebook.laws.mrac import ideal_gains, mrac_controller
    >>> import adaptivebook as ab
    >>> g = ideal_gains(mrac_controller(ab.wingrock_system(), direction=-1), [-26.0, 0.5], -2.0)
    >>> g["kx"].tolist(), g["kr"], g["w"].tolist()
    ([2.0, 2.0], -2.0, [13.0, -0.25])
    """
    law = _law(controller)
    c = law.constants({**controller.params, **(params or {})})
    b = check_real(b, "b")
    if b == 0:
        raise InputError("b=0: the plant is not controllable (MRAC needs b != 0)")
    th = check_vector(theta, law.q, "theta")
    am = c["Am"][-1]
    bm = -c["Am"][-1, 0]
    return {"kx": am / b, "kr": float(bm / b), "w": th / b}


# ----------------------------------------------------------------------------- loops
class _CommandOutput:
    """``r(t)`` as a picklable output function."""

    def __init__(self, signal):
        self.signal = signal

    def __call__(self, t, x, u, params):
        return np.array([float(np.asarray(self.signal(t)).ravel()[0])])


def mrac_loop(plant, controller, reference, command, name: str = "mrac_loop",
              check_assumptions: bool = True):
    """Interconnect plant, MRAC, reference model and command by signal name.

    ``controller.x_i <- plant.x_i``, ``controller.xm_i <- reference.xm_i``,
    ``controller.r <- reference.rm``, ``reference.r <- command.r``,
    ``plant.u <- controller.u``.

    Parameters
    ----------
    plant : control.NonlinearIOSystem
        Input ``u``, outputs named like the controller's state inputs.
    controller : control.NonlinearIOSystem
        From :func:`mrac_controller`.
    reference : control.InputOutputSystem
        Input ``r``, outputs ``xm1..xmn`` and ``rm`` (:func:`mrac_reference_model`;
        its ``Am`` must be the controller's).
    command : callable or control.InputOutputSystem
        :math:`r(t)`: a callable of time, ideally with ``breakpoints(t0, tf)``
        (:class:`~adaptivebook.model.references.SquareWave`, an :mod:`adaptivebook.model.signals`
        signal), wrapped in a ``ct.nlsys`` with output ``r``; or such a system.
    check_assumptions : bool
        Refuse a :math:`b(t)` that changes sign or has the sign opposite to the
        controller's ``direction`` (Assumption 2), as
        :func:`~adaptivebook.sim.simulator.closed_loop` does.

    Returns
    -------
    control.InterconnectedSystem
        No external input; outputs: the plant's, the controller's, the
        reference's, then ``r``.

    Examples
    --------
    >>> from adaptivebook.laws.mrac import mrac_controller, mrac_loop
    >>> from adaptivebook.laws.mrac import mrac_reference_model
    >>> import adaptivebook as ab
    >>> from adaptivebook.model.references import SquareWave
    >>> wing = ab.wingrock_system()
    >>> loop = mrac_loop(wing.plant(theta=ab.paper.THETA_NOMINAL, b=-2.0),
    ...                  mrac_controller(wing, direction=-1), mrac_reference_model(2),
    ...                  SquareWave(0.2, 10.0))
    >>> loop.ninputs, loop.output_labels[:4]
    (0, ['x1', 'x2', 'u', 'e1'])
    """
    law = _law(controller)
    states = law.system.state_names
    miss = [s for s in states if s not in plant.output_labels]
    if miss or list(plant.input_labels) != ["u"]:
        raise InputError(f"the plant must have the input 'u' and the outputs {states}")
    needed = law.xm_names + ["rm"]
    missing = [s for s in needed if s not in reference.output_labels]
    if missing or list(reference.input_labels) != ["r"]:
        raise InputError(f"the reference '{reference.name}' must have the input r and the "
                         f"outputs {needed} (missing {missing})")
    sig = plant_signals(plant)
    if sig and check_assumptions:  # b(t) of one sign, and of the law's direction, first 20 s
        law.check_signals(sig.get("theta"), sig.get("b"), law.constants({**controller.params}),
                          where="the first")
    rinfo = getattr(reference, "_adaptivebook", {})
    if rinfo.get("role") == "mrac_reference":
        Am_c = law.constants({**controller.params})["Am"]
        if not np.allclose(rinfo["Am"], Am_c, rtol=1e-12, atol=0):
            raise InputError(f"{law.prefix}Am = {Am_c.tolist()} differs from the reference "
                             f"model's Am = {rinfo['Am'].tolist()}: the Lyapunov argument "
                             "(e' = Am e + ...) needs the same Am in both")
    if isinstance(command, ct.InputOutputSystem):
        cmd = command
        if cmd.ninputs or "r" not in cmd.output_labels:
            raise InputError("command must be a system with the output r and no input")
    elif callable(command):
        cmd = ct.nlsys(None, _CommandOutput(command), inputs=0, outputs=["r"], name="cmd")
        cmd._adaptivebook = {"role": "command", "signal": command}
    else:
        raise InputTypeError(f"command must be a callable r(t) or a system, got {command!r}")
    blocks = [plant, controller, reference, cmd]
    conns = [[f"{controller.name}.{s}", f"{plant.name}.{s}"] for s in states]
    conns += [[f"{controller.name}.{s}", f"{reference.name}.{s}"] for s in law.xm_names]
    conns += [[f"{controller.name}.r", f"{reference.name}.rm"],
              [f"{reference.name}.r", f"{cmd.name}.r"],
              [f"{plant.name}.u", f"{controller.name}.u"]]
    return connect("mrac", blocks, conns, name=name, plant=plant, controller=controller,
                   reference=reference, command=cmd, check_assumptions=check_assumptions,
                   rebuild=(mrac_loop, {"plant": plant, "controller": controller,
                                        "reference": reference, "command": command,
                                        "check_assumptions": False}))


MRACLoop = Loop
"""0.2's name of the one loop class (:class:`~adaptivebook.loop.connect.Loop`)."""


def _parts(loop) -> dict:
    loop = loop_of(loop)
    if not isinstance(law_of(loop.controller), _MRACLaw):
        raise ValueError(f"{loop.name!r} is a {loop.kind} loop, not a MRAC loop")
    return loop.parts()


def _layout(loop) -> dict:
    """Offsets of each block's states in the loop state (python-control's order)."""
    info = _parts(loop)
    off, j = {}, 0
    for sys in loop.syslist:
        off[sys.name] = (j, j + sys.nstates)
        j += sys.nstates
    return {k: off[info[k].name] for k in ("plant", "controller", "reference")}


def _ells(loop, theta_l, b_l):
    sig = plant_signals(_parts(loop)["plant"])
    if theta_l is None:
        if "theta" not in sig:
            raise InputError("give theta_l: the plant does not carry theta(t)")
        theta_l = np.asarray(sig["theta"].nominal, float)
    if b_l is None:
        if "b" not in sig:
            raise InputError("give b_l: the plant does not carry b(t)")
        b_l = float(np.asarray(sig["b"].nominal).ravel()[0])
    b_l = check_real(b_l, "b_l")
    if b_l == 0:
        raise InputError("b_l must be nonzero (the ideal gains divide by it)")
    q = _law(_parts(loop)["controller"]).q
    theta_l = check_real_array(np.atleast_1d(theta_l), "theta_l", shape=(q,))
    return theta_l.ravel(), b_l


class _Pieces:
    """The constants V, V' and L need, from the loop's parameters (the formulas: the law's
    graphs ``lyap`` and ``dV``)."""

    def __init__(self, loop, params, theta_l, b_l):
        info = _parts(loop)
        self.ctrl = info["controller"]
        self.law = _law(self.ctrl)
        self.params = merged_params(loop, self.ctrl, params)
        self.c = self.law.constants(self.params)
        self.pvec = self.law.pvector(self.params)
        self.lay = _layout(loop)
        self.theta_l, self.b_l = _ells(loop, theta_l, b_l)
        g = ideal_gains(self.ctrl, self.theta_l, self.b_l, self.params)
        self.star = np.concatenate([g["kx"], [g["kr"]], g["w"]])
        c, n, q = self.c, self.law.n, self.law.q
        W = np.zeros((n + 1 + q, n + 1 + q))  # |b_l| blockdiag(Gx^-1, 1/gr, Gw^-1)
        W[:n, :n] = np.linalg.inv(c["gamma_x"])
        W[n, n] = 1.0 / c["gamma_r"]
        W[n + 1:, n + 1:] = np.linalg.inv(c["gamma_w"])
        self.W = abs(self.b_l) * W
        self.am, self.bm = c["Am"][-1], -c["Am"][-1, 0]
        self.ell = np.concatenate([self.star, self.W.ravel(), self.theta_l, [self.b_l],
                                   self.am, [self.bm]])
        sig = plant_signals(info["plant"])
        self.theta_sig, self.b_sig = sig.get("theta"), sig.get("b")
        self.lyap = self.law.lyapunov_graphs[0].fresh()

    def split(self, X):
        (p0, p1), (c0, c1), (r0, r1) = (self.lay[k] for k in ("plant", "controller",
                                                               "reference"))
        n = self.law.n
        return X[p0:p1], X[r0:r0 + n], X[c0:c1]

    def rm(self, X, t, r_of_t):
        """The command the model sees: its state ``rm`` (smooth) or ``r(t)``."""
        r0, r1 = self.lay["reference"]
        if r1 - r0 > self.law.n:
            return X[r1 - 1]
        return r_of_t(t)

    def _signals(self, T, signals: bool):
        """theta(t) (q, len(T)) and b(t) (len(T)); the constants of V where only V is asked."""
        if not signals:  # V does not depend on theta, b
            return (np.broadcast_to(self.theta_l[:, None], (self.law.q, T.size)),
                    np.full(T.size, self.b_l))
        if self.theta_sig is None or self.b_sig is None:
            raise InputError("the leftover L needs the plant's theta(t) and b(t): the plant is "
                             "not one of adaptivebook's (StrictFeedback.plant)")
        th = [np.asarray(self.theta_sig(t), float).ravel() for t in T]
        return (np.column_stack(th) if th else np.zeros((self.law.q, 0)),
                np.array([float(self.b_sig.value(t)) for t in T]))

    def columns(self, T, XS, R, signals: bool = True) -> np.ndarray:
        """The inputs of the graphs ``lyap``, ``dV`` at samples ``(T, XS)`` (loop states),
        ``R`` the command ``r`` (used when the model has no state ``rm``)."""
        T = np.atleast_1d(np.asarray(T, float))
        x, xm, k = self.split(XS)
        r0, r1 = self.lay["reference"]
        rm = XS[r1 - 1] if r1 - r0 > self.law.n else np.broadcast_to(R, T.shape)
        th, b = self._signals(T, signals)
        const = np.broadcast_to(self.pvec[:, None], (self.pvec.size, T.size))
        ell = np.broadcast_to(self.ell[:, None], (self.ell.size, T.size))
        return np.vstack([T[None], x, xm, rm[None], k, const, th, b[None], ell])

    def terms(self, T, XS, R, signals: bool = True) -> np.ndarray:
        """``[V, e' Q e, L]`` (3, len(T)) at samples (``signals=False``: V only is right)."""
        return self.lyap.many(self.columns(T, XS, R, signals))

    def integrands(self, t, X, r) -> np.ndarray:
        """``[e' Q e, L]`` at one loop state (the generic path's quadratures)."""
        self.lyap.inbuf[:] = self.columns(t, X[:, None], r)[:, 0]
        self.lyap.trigger()
        return self.lyap.outbuf[1:3].copy()


def lyapunov_rate(loop, t: float, X, params: dict | None = None, theta_l=None,
                  b_l=None) -> dict:
    r""":math:`\dot V` at one loop state, two ways: :math:`\nabla V \cdot f` and
    :math:`-e^\top Q e + L`.

    :math:`f` is the interconnection's own ``dynamics`` (the plant with its true
    :math:`\theta(t)`, :math:`b(t)`), :math:`V` is built on ``theta_l``, ``b_l`` (default:
    the nominal values of the plant's signals) and ``L`` is the leftover of
    the module docstring (zero when the plant's parameters equal them).
    Returns ``Vdot``, ``minus_eQe``, ``L`` and ``V`` (a dict).

    Examples
    --------
    >>> from adaptivebook.laws.mrac import lyapunov_rate, mrac_controller
    >>> from adaptivebook.laws.mrac import mrac_loop, mrac_reference_model
    >>> import adaptivebook as ab
    >>> from adaptivebook.model.references import SquareWave
    >>> wing = ab.wingrock_system()
    >>> loop = mrac_loop(wing.plant(theta=ab.paper.THETA_NOMINAL, b=-2.0),
    ...                  mrac_controller(wing, direction=-1), mrac_reference_model(2),
    ...                  SquareWave(0.2, 10.0))
    >>> d = lyapunov_rate(loop, 1.0, [0.1, -0.2, 0.3, 0.1, 0.2, 0.5, 1.0, -1.0, 0.0])
    >>> bool(abs(d["Vdot"] - d["minus_eQe"]) < 1e-9 * max(1.0, abs(d["Vdot"]))), d["L"]
    (True, 0.0)
    """
    pc = _Pieces(loop, params, theta_l, b_l)
    X = np.asarray(X, float).ravel()
    if X.size != loop.nstates:
        raise InputError(f"X has {X.size} entries, the loop has {loop.nstates} states "
                         f"{loop.state_labels}")
    f = np.asarray(loop.dynamics(t, X, [], params), float)
    sig = loop.signal
    r = pc.rm(X, t, lambda tt: float(np.asarray(sig(tt)).ravel()[0]))
    col = pc.columns(t, X[:, None], r)
    V, eQe, L = pc.lyap.many(col)[:, 0]
    grad = pc.law.lyapunov_graphs[1].many(col)[:, 0]  # dV/d(x, xm, k)
    Vdot = float(grad @ np.concatenate(pc.split(f)))
    return {"Vdot": Vdot, "minus_eQe": -float(eQe), "L": float(L), "V": float(V)}


# ----------------------------------------------------------------------------- simulation
def _phi_sx(system, x):
    """``phi_n(x)`` (the last regressor row) as expression graphs."""
    mapping = dict(zip(system.states, x))
    return ca.vertcat(*[engine.from_sympy(system.phi[system.n - 1, j], mapping)
                        for j in range(system.q)])


class MRACSimulationError(SimulationError):
    """An MRAC simulation failed; ``t`` is when (a :class:`~adaptivebook.SimulationError`)."""

    def __init__(self, message, t=None, signal=None):
        super().__init__(message, t=t, signal=signal)


_MRACLaw.simulation_error = MRACSimulationError


def mrac_lyapunov(res, theta_l=None, b_l=None) -> np.ndarray:
    r"""The Lyapunov function along a run,

    .. math::

        V(t) = e^\top P e + |\ell_b| \left(\tilde k_x^\top \Gamma_x^{-1} \tilde k_x
               + \tilde k_r^2/\gamma_r + \tilde w^\top \Gamma_w^{-1} \tilde w\right)

    (:math:`\ell_b` = ``b_l``, :math:`\tilde k = k - k^*` with the ideal gains of
    ``theta_l``, ``b_l``).

    ``theta_l``, ``b_l`` default to those of the run (``res.ell``).

    Examples
    --------
    >>> import numpy as np
    >>> from adaptivebook.laws.mrac import mrac_controller, mrac_loop, mrac_lyapunov
    >>> from adaptivebook.laws.mrac import mrac_reference_model, simulate_mrac
    >>> import adaptivebook as ab
    >>> from adaptivebook.model.references import SquareWave
    >>> wing = ab.wingrock_system()
    >>> loop = mrac_loop(wing.plant(theta=ab.paper.THETA_NOMINAL, b=-2.0),
    ...                  mrac_controller(wing, direction=-1, gamma_w=5.0),
    ...                  mrac_reference_model(2), SquareWave(0.2, 10.0))
    >>> V = mrac_lyapunov(simulate_mrac(loop, tf=2.0, x0=[0.1, 0.0]))
    >>> bool(np.all(np.diff(V) <= 1e-9 * V[0]) and V[-1] < V[0])  # constant theta, b
    True
    """
    th, b = res.ell if theta_l is None and b_l is None else (theta_l, b_l)
    pc = _Pieces(res.loop, res.sim_params, th, b)
    return pc.terms(res.time, res.states, 0.0, signals=False)[0]


def mrac_dissipation(res) -> Dissipation:
    r""":math:`D(t) = V(t) - V(0) + \int_0^t e^\top Q e - \int_0^t L`, zero along every run
    (to solver accuracy).

    With constant :math:`\theta`, :math:`b` equal to ``res.ell``, :math:`L = 0` and
    :math:`V(t) - V(0) = -\int_0^t e^\top Q e \le 0`. Returns ``V``, ``D``, ``V0``,
    ``relative`` (:math:`\max |D| / V(0)`) and ``L_max`` (:math:`\max |L|` over the
    samples: the integrand at each sampled state, so exactly 0 with constant parameters
    equal to ``res.ell``, whatever the integrator's round-off in the quadrature
    ``res.quadratures["int_L"]``).
    """
    q = getattr(res, "quadratures", None)
    if q is None:
        raise InputError("mrac_dissipation needs the run's quadratures int e'Qe and int L: "
                         "simulate with quadratures=True (the default)")
    pc = _Pieces(res.loop, res.sim_params, *res.ell)
    V, _, L = pc.terms(res.time, res.states, res.outputs[res.output_labels.index("r")])
    D = V - V[0] + q["int_eQe"] - q["int_L"]
    L_max = float(np.max(np.abs(L))) if L.size else 0.0
    return Dissipation.from_D(V, D, dissipated=float(q["int_eQe"][-1]),
                              relative=float(np.max(np.abs(D)) / V[0]), L_max=L_max,
                              int_L=q["int_L"], int_eQe=q["int_eQe"],
                              time=np.asarray(res.time, float))
