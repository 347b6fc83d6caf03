"""V and V' of a tracking design at any point, by automatic differentiation (shared test helper).

Used by tests/test_tracking.py and tests/test_tracking_nussbaum.py to check the
proofs' identities pointwise: ``V = V_s + V_theta + V_rho`` (``V_rho`` only for
the designs with ``rho_hat``), and ``V'`` along the loop of plant (1), the
controller and a reference whose derivatives are the next inputs.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from adaptivebook import tracking as tr


def vdot_function(ctrl, system, l_theta, l_b=None):
    """``(f, constants, outputs)``; ``f(t, x, y_r.., xc, theta, b)`` gives
    ``[V, V', V_theta, V_rho, s_1^2..s_n^2, mu, xi', N]`` (``xi'``, ``N`` zero without
    a Nussbaum gain) and ``outputs(args)`` the controller's outputs by name."""
    core = tr._core(ctrl)
    n, q = system.n, system.q
    t = ca.SX.sym("t")
    x = [ca.SX.sym(f"x{i}") for i in range(n)]
    y = [ca.SX.sym(f"y{k}") for k in range(n + 1)]
    xc = [ca.SX.sym(f"c{j}") for j in range(core.nstates)]
    th = [ca.SX.sym(f"th{j}") for j in range(q)]
    b = ca.SX.sym("b")
    p = ca.DM(core.pvector(ctrl.params))
    step, out = core.sx(t, x, y, xc, p)
    dxc = [step[1 + j] for j in range(core.nstates)]
    dx = system.sx_dynamics(x, th, b, step[0])
    c = core.constants(ctrl.params)
    Gi = np.linalg.inv(c["Gamma"])
    dth = [float(l_theta[j]) - xc[j] for j in range(q)]
    V_theta = 0.5 * sum(float(Gi[i, j]) * dth[i] * dth[j] for i in range(q) for j in range(q))
    V_rho = 0
    if core.nussbaum is None:
        V_rho = abs(l_b) / (2 * c["gamma_rho"]) * (1 / l_b - xc[q]) ** 2
    V = out[core.outputs.index("V_s")] + V_theta + V_rho
    grad = lambda e, v: ca.gradient(e, ca.vertcat(*v))  # noqa: E731
    Vdot = (ca.gradient(V, t) + ca.dot(grad(V, x), ca.vertcat(*dx))
            + ca.dot(grad(V, xc), ca.vertcat(*dxc))
            + ca.dot(grad(V, y[:n]), ca.vertcat(*y[1:])))
    s2 = [out[core.outputs.index(f"s{i + 1}")] ** 2 for i in range(n)]
    nuss = core.nussbaum is not None
    args = ca.vertcat(t, *x, *y, *xc, *th, b)
    f = ca.Function("vdot", [args], [ca.vertcat(
        V, Vdot, V_theta, V_rho, *s2, out[core.outputs.index("mu")],
        step[2 + core.nstates] if nuss else 0, out[core.outputs.index("N")] if nuss else 0)])
    g = ca.Function("out", [args], [out])
    return f, c, (lambda a: dict(zip(core.outputs, np.asarray(g(a)).ravel())))
