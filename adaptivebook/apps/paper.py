r"""Section V of the paper: the wing-rock settings, in one place.

Every number comes from Section V or from ``shared/paper/README.md``; the two
constants the paper does not state are ``EPS_PSI = 1`` and ``GAMMA_RHO = 1``.
Controller 1 is Theorem 1 with :math:`\lambda = 0` (the paper's remark after
Theorem 1 states that this is Chen & Astolfi's congelation controller).
"""

from __future__ import annotations

import numpy as np

from ..laws.regulation import asymptotic_controller, theorem1_controller, theorem2_controller
from ..model.nussbaum import sin_exp
from ..model.signals import Switching, wingrock_b
from ..model.systems import wingrock_system
from ..sim.simulator import closed_loop

__all__ = ["THETA_NOMINAL", "THETA", "B", "DELTA", "K", "LAM", "GAMMA", "X0", "RHO_HAT0",
           "XI0", "EPS_PSI", "GAMMA_RHO", "TF", "CONTROLLERS", "section5_loops"]

THETA_NOMINAL = np.array([-26.6667, 0.67485])
"""Nominal wind-tunnel values at 30 deg angle of attack."""
THETA = Switching(THETA_NOMINAL, relative=0.02, omega=3.0)
r"""The Section V parameter :math:`\theta_i(t) = \theta_i (1 + 0.02 \operatorname{sgn}(\sin 3t))`.
"""
B = wingrock_b()
r"""The Section V control gain :math:`b(t) = -2 + 0.2 \operatorname{sgn}(\sin 3t) \cos t`."""
DELTA = 0.6
"""The bound delta of Assumption 1 (Section V)."""
K = (1.0, 1.0)
"""The gains k_1, k_2 (Section V)."""
LAM = 0.6
"""The rate lambda (Section V)."""
GAMMA = 0.001
"""The adaptation gain Gamma (Section V)."""
X0 = (-1.0, 2.5)
"""The initial state x(0) (Section V)."""
RHO_HAT0 = -0.3
"""The initial estimate rho_hat(0) of Theorem 1's law (Section V)."""
XI0 = 0.0
"""The initial xi(0) of Theorem 2's Nussbaum law (Section V)."""
EPS_PSI = 1.0
"""The Young weight eps_psi of the laws: not stated in the paper (the project's choice)."""
GAMMA_RHO = 1.0
"""The laws' adaptation gain gamma_rho: not stated in the paper (the project's choice)."""
TF = 10.0
"""The horizon of the Section V runs, s."""
CONTROLLERS = ("AC", "Theorem1", "Theorem2")
"""The ``summary.json`` keys, in the paper's order (Controllers 1, 2, 3)."""


def section5_loops(b=None, theta=None, eps_psi: float = EPS_PSI, gamma_rho: float = GAMMA_RHO,
                   lam: float = LAM, which=CONTROLLERS) -> dict:
    r"""The three closed loops of Section V, keyed ``"AC"``, ``"Theorem1"``, ``"Theorem2"``.

    ``b``, ``theta``, ``eps_psi``, ``gamma_rho`` and ``lam`` override the paper's
    settings; ``which`` selects controllers (e.g. ``("Theorem2",)`` with a
    positive ``b``, which Theorem 1 with :math:`\hat\rho(0) < 0` must refuse).

    Examples
    --------
    >>> from adaptivebook.apps.paper import section5_loops
    >>> loops = section5_loops()
    >>> sorted(loops)
    ['AC', 'Theorem1', 'Theorem2']
    """
    wing = wingrock_system()
    theta = THETA if theta is None else theta
    b = B if b is None else b
    common = dict(delta=DELTA, k=K, Gamma=GAMMA, eps_psi=eps_psi)
    ctrls = {
        "AC": lambda: asymptotic_controller(wing, rho_hat0=RHO_HAT0, gamma_rho=gamma_rho,
                                            **common),
        "Theorem1": lambda: theorem1_controller(wing, lam=lam, rho_hat0=RHO_HAT0,
                                                gamma_rho=gamma_rho, **common),
        "Theorem2": lambda: theorem2_controller(wing, lam=lam, nussbaum=sin_exp, xi0=XI0,
                                                **common),
    }
    loops = {}
    for key in which:
        ctrl = ctrls[key]()
        plant = wing.plant(theta=theta, b=b, name="plant")
        loops[key] = closed_loop(plant, ctrl, name=key)
    return loops
