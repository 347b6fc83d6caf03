r"""The claims of the regulation laws, measured on a run: :math:`V`, the dissipation inequality.

What :class:`~adaptivebook.laws.regulation._Law` answers when
:func:`adaptivebook.evaluation.analysis.lyapunov`, ``dissipation`` and ``summary`` ask it:

* (V1) for Theorem 1 and the :math:`\lambda = 0` baseline, (V2) for Theorem 2, and the
  scalar :math:`V` of Section III, with chosen congealed constants :math:`\ell_\theta`,
  :math:`\ell_b`;
* the dissipation inequality in integrated form, Theorem 1 / baseline:
  :math:`V(t_2)-V(t_1)\le-\int_{t_1}^{t_2}\sum_i k_is_i^2\,dt`; Theorem 2:
  :math:`V(t_2)-V(t_1)\le\int_{t_1}^{t_2}\bigl[(bN(\xi)+1)\dot\xi-\sum_i k_is_i^2\bigr]dt`.

Examples
--------
>>> import adaptivebook as ab
>>> res = ab.simulate(ab.paper.section5_loops()["Theorem1"], tf=1.0, x0=ab.paper.X0)
>>> law = ab.controller_info(res.loop.controller)["core"]
>>> bool(law.dissipation(res).relative_margin <= 1e-6)
True
"""

from __future__ import annotations

import warnings

import numpy as np

from ..core.params import merged_params
from ..core.results import Dissipation, cumulative_integral, inside_segments, signal
from ..core.validation import InputError, check_real, check_real_array
from ..model.systems import plant_signals


def _ctrl_params(res, ctrl):
    """The controller's params in effect in the run ``res``."""
    return merged_params(res.loop, ctrl, getattr(res, "sim_params", None))


def _s_matrix(res, info):
    """(k, lam, s) with s of shape (n, T) for any adaptivebook controller."""
    kind = info["kind"]
    core = info["core"]
    consts = core.constants(_ctrl_params(res, res.loop.controller))
    if kind in ("theorem1", "theorem2"):
        s = np.vstack([signal(res, f"s{i + 1}") for i in range(core.n)])
        return np.asarray(consts["k"]), consts["lam"], s
    return None, consts["lam"], signal(res, "s")[None, :]


def lyapunov(core, res, l_theta=None, l_b=None) -> np.ndarray:
    r""":math:`V(t)` along the run: (V1) for Theorem 1 / the baseline, (V2) for Theorem 2.

    .. math::

        V = |s|^2/2 + (\ell_\theta - \hat\theta)^\top \Gamma^{-1} (\ell_\theta - \hat\theta)/2
            \ \left[+\ |\ell_b|/(2 \gamma_\rho)\,(1/\ell_b - \hat\rho)^2\right]

    (the bracket for Theorem 1); for the scalar laws of Section III the
    estimate term is :math:`(\ell_a - \hat a)^2 / (2 \gamma_a)`.

    Parameters
    ----------
    res : control.TimeResponseData
        From :func:`~adaptivebook.sim.simulator.simulate`.
    l_theta : array_like, optional
        Congealed ``ell_theta``; default the nominal value of :math:`\theta(t)`.
    l_b : float, optional
        Congealed ``ell_b`` (Theorem 1); default the value of :math:`b(t)` closest
        to zero, the choice that makes :math:`\Delta_b \hat\rho \ge 0` in the proof.
    """
    plant, ctrl = res.loop.plant, res.loop.controller
    kind = core.kind
    if l_b is not None and kind != "theorem1":
        raise InputError(
            f"l_b={l_b!r} has no role for this controller ({kind}): its V has no 1/b term "
            "(Theorem 2 and Section III-C estimate no 1/b, the Nussbaum gain N(xi) takes its "
            "place; Section III-A/B know b); leave l_b out")
    sig = plant_signals(plant) or {}
    theta, b = sig.get("theta"), sig.get("b")
    needs_b = kind == "theorem1" and l_b is None
    if (l_theta is None and theta is None) or (needs_b and b is None):
        missing = [name for name, bad in (("l_theta", l_theta is None and theta is None),
                                          ("l_b", needs_b and b is None)) if bad]
        raise InputError(
            f"lyapunov: plant '{plant.name}' carries no theta(t), b(t) (a plant of your own), "
            f"so the congealed constants cannot default to their nominal values: pass "
            f"{' and '.join(missing)} (see the how-to 'Your own plant')")
    tf = float(res.time[-1])
    q = core.q if core.backstepping else 1  # the entries the controller estimates
    if l_theta is None:
        if theta.nominal.size != q:
            raise InputError(
                f"lyapunov: the plant's theta(t) has {theta.nominal.size} entries but the "
                f"controller estimates {q} (it was designed for another system): pass "
                f"l_theta= with {q} entries")
        l_theta = theta.nominal
    else:
        l_theta = check_real_array(np.atleast_1d(l_theta), "l_theta", shape=(q,))
    params = _ctrl_params(res, ctrl)
    _, _, s = _s_matrix(res, {"core": core, "kind": kind})
    lb = None
    if "rho_hat" in core.states:
        lb = b.closest_to_zero(0.0, tf) if l_b is None else _check_l_b(l_b, b, tf)
    XC = np.vstack([signal(res, name) for name in core.states])
    return V_of(core, params, 0.5 * np.sum(s**2, axis=0), XC, l_theta, lb)


def V_of(core, params: dict, half_s2, XC, l_theta, l_b=None) -> np.ndarray:
    r"""(V1), (V2) or Section III's :math:`V` from :math:`|s|^2/2`, the controller's states
    ``XC`` (one row per state, in the law's order) and the congealed constants.

    The one formula behind :func:`lyapunov` (along a run) and the bound a study computes
    from the initial conditions alone.

    Examples
    --------
    >>> import numpy as np, adaptivebook as ab
    >>> c = ab.theorem1_controller(ab.wingrock_system(), lam=0.6, delta=0.6, k=1, Gamma=1e-3,
    ...                            rho_hat0=-0.3)
    >>> law = ab.controller_info(c)["core"]
    >>> V = law.V_of(c.params, 0.5, np.array([[0.0], [0.0], [-0.5]]), np.array([1.0, 0.0]),
    ...              -2.0)
    >>> float(V[0]) == 0.5 + 0.5 / 1e-3 + 2.0 / 2 * (1 / -2.0 + 0.5) ** 2
    True
    """
    XC = np.atleast_2d(np.asarray(XC, float))
    l_theta = np.atleast_1d(np.asarray(l_theta, float))
    V = np.asarray(half_s2, float)
    if core.backstepping:
        G = np.asarray(params[core.prefix + "Gamma"], float)
        G = G * np.eye(core.q) if G.ndim == 0 else (np.diag(G) if G.ndim == 1 else G)
        err = l_theta[:, None] - XC[:core.q]
        V = V + 0.5 * np.einsum("it,ij,jt->t", err, np.linalg.inv(G), err)
        if "rho_hat" in core.states:
            gr = float(params[core.prefix + "gamma_rho"])
            V = V + abs(l_b) / (2 * gr) * (1 / l_b - XC[core.q]) ** 2
    else:
        V = V + (l_theta[0] - XC[0]) ** 2 / (2 * params[core.prefix + "gamma_a"])
    return np.atleast_1d(V)


def _check_l_b(l_b, b, tf) -> float:
    """``ell_b``: a congealed value of b(t), so nonzero with b's sign (V1 divides by it)."""
    v = check_real(l_b, "l_b", "the congealed ell_b of (V1)")
    direction = b.sign(0.0, tf) if b is not None else 0
    if v == 0 or (direction and np.sign(v) != direction):
        raise InputError(
            f"l_b={l_b} must be nonzero with the sign of b(t) ({direction:+d}): ell_b is a "
            "congealed value of b(t) and (V1) contains 1/ell_b (Assumption 2)")
    return v


def dissipation(core, res, l_theta=None, l_b=None) -> Dissipation:
    r"""The integrated dissipation inequality of the proofs, measured.

    :math:`D(t) = V(t) - V(0) - \int_0^t r(\tau)\,d\tau` with
    :math:`r = -\sum_i k_i s_i^2` (Theorem 1, baseline, Section III-A/B) or
    :math:`r = (b\mathcal N + 1)\dot\xi - \sum_i k_i s_i^2` (Theorem 2, Section III-C).
    The inequality holds for all :math:`t_1 < t_2` exactly when :math:`D` never
    increases; the *margin* is its largest increase
    :math:`\max_{t_1 < t_2} D(t_2) - D(t_1)` (0 when it holds). The integral comes from
    the two quadrature states :func:`~adaptivebook.sim.simulator.simulate` solves
    along with the loop (``res.quadratures``), or else from a composite
    Simpson sum over the samples.

    Returns
    -------
    Dissipation
        ``margin`` (absolute), ``relative_margin`` (:math:`\mathrm{margin}/V(0)`),
        ``margin_vs_dissipated`` (:math:`\mathrm{margin} / \int \sum k_i s_i^2`: a stricter
        scale when :math:`V(0)` is dominated by the estimation error, as in
        Section V where ``Gamma = 0.001``), ``dissipated``, ``V``, ``D``,
        ``time``, ``V0``, ``xi_dot_min`` (Theorem 2 / III-C), ``claimed``
        (``False`` with the reason in ``why_not`` and a ``UserWarning`` when
        the loop holds blocks or the controller a dead zone).

        With the scaling frozen at :math:`T = \ln(\mu_\max)/\lambda` inside the run
        (``ctrl_mu_max`` finite), the margins are over the intervals that do
        not straddle ``T`` (each side is a valid design) and the jump of
        ``V`` at ``T`` is reported: ``freeze_time``, ``margin_before``,
        ``margin_after``, ``V_jump`` (:math:`V(T^+) - V(T^-)`), ``relative_V_jump``
        (:math:`/ V(0)`), ``V_s_before_jump``, ``V_jump_vs_V_s``,
        ``margin_straddling`` (the margin with ``T`` inside an interval) and
        ``jump_at_sample`` (``False``: the state at ``T`` was interpolated).

    Notes
    -----
    With ``ctrl_dead_zone > 0`` the integrand uses the law's :math:`\dot\xi = f \kappa s_n^2` and
    the result is measured, not claimed: the parameter-error terms
    of :math:`\dot V` cancel only with the factor ``f`` in front (docs page
    "Limitations and remedies").

    Examples
    --------
    >>> import adaptivebook as ab
    >>> loop = ab.paper.section5_loops()["Theorem2"]
    >>> res = ab.simulate(loop, tf=2.0, x0=ab.paper.X0)
    >>> d = ab.controller_info(loop.controller)["core"].dissipation(res)  # what analysis asks
    >>> bool(d.margin_vs_dissipated <= 1e-6 and d.xi_dot_min >= 0)
    True
    """
    plant, ctrl = res.loop.plant, res.loop.controller
    info = {"core": core, "kind": core.kind, "prefix": core.prefix}
    t = np.asarray(res.time, float)
    V = lyapunov(core, res, l_theta=l_theta, l_b=l_b)
    rem = _remedies(info, _ctrl_params(res, ctrl))
    k, lam, s = _s_matrix(res, info)
    kind = info["kind"]
    if k is None:
        params = _ctrl_params(res, ctrl)
        p = info["prefix"]
        k = np.array([params[p + "k"]])
    r = -np.sum(k[:, None] * s**2, axis=0)
    out = Dissipation()
    if kind in ("theorem2", "example_c"):
        b = (plant_signals(plant) or {}).get("b")
        if b is None:
            raise InputError(
                f"dissipation: the Nussbaum inequality integrates (b(t) N(xi) + 1) xi', and "
                f"plant '{plant.name}' carries no b(t) (a plant of your own): build it with "
                "StrictFeedback.plant(theta, b) so that b(t) is known to the check")
        if kind == "theorem2":
            xi_dot = signal(res, "kappa") * s[-1] ** 2
            if rem["dead_zone"] > 0:  # the law's xi' = f kappa s_n^2
                xi_dot = xi_dot * _dead_zone_factor(res, info, rem["dead_zone"])
        else:
            params = _ctrl_params(res, ctrl)
            p = info["prefix"]
            xi_dot = (params[p + "k"] + params[p + "lam"] + signal(res, "kappa")) * s[0] ** 2
        out["xi_dot_min"] = float(xi_dot.min())
    quad = getattr(res, "quadratures", None)
    if quad is None and kind in ("theorem2", "example_c"):  # r on the samples: b(t) there
        tin = inside_segments(t, getattr(res, "segment_of", None), getattr(res, "segments", None))
        r = r + (b.values(tin)[0] * signal(res, "N") + 1) * xi_dot
    if quad is not None:  # integrated by the solver along with the loop
        integral = -quad["int_k_s2"]
        if kind in ("theorem2", "example_c"):
            integral = integral + quad["int_bN1_xi_dot"]
    else:
        integral = cumulative_integral(r, t, getattr(res, "segment_of", None))
    D = V - V[0] - integral
    running_min = np.minimum.accumulate(D)
    margin = float(np.max(D - running_min))
    T = rem["freeze_time"]
    if t[0] < T < t[-1]:  # mu frozen at T: the inequality on each side, and the jump of V
        piece = _frozen_pieces(res, ctrl, info, t, V, integral, D, T)
        piece["margin_straddling"] = margin  # over all t1 < t2, T between them included
        margin = max(piece["margin_before"], piece["margin_after"])
        out.update(piece)
    dissipated = float(quad["int_k_s2"][-1]) if quad is not None else float(
        cumulative_integral(-r if kind not in ("theorem2", "example_c") else
                             np.sum(k[:, None] * s**2, axis=0), t,
                             getattr(res, "segment_of", None))[-1])
    out.update(margin=margin, relative_margin=margin / float(V[0]) if V[0] > 0 else margin,
               margin_vs_dissipated=margin / dissipated if dissipated > 0 else margin,
               dissipated=dissipated, V=V, D=D, time=t, V0=float(V[0]))
    out["claimed"], out["why_not"] = True, ""
    why = [f"{w}, so the inequality is measured here, not claimed"
           for w in core.reasons_not_claimed(res)]
    if rem["dead_zone"] > 0:
        why.append(
            f"the controller has a dead zone (dead_zone = {rem['dead_zone']:g}): the adaptation "
            "laws are multiplied by f = max(0, 1 - d0/|z|) < 1, so the parameter-error terms "
            "of V' no longer cancel (inside the zone not at all), and no dissipation "
            "inequality is proven; it is measured here, not claimed")
    if why:
        out["claimed"] = False
        out["why_not"] = "; ".join(why)
        warnings.warn(f"dissipation: {out['why_not']}", UserWarning, stacklevel=2)
    return out


def _remedies(info, params) -> dict:
    """``freeze_time`` (``T = ln(mu_max)/lambda``, inf: never) and ``dead_zone`` of a law."""
    core = info["core"]
    names = [name for name, _ in getattr(core, "pnames", [])]
    if "mu_max" not in names:  # Section III laws have neither remedy
        return {"freeze_time": np.inf, "dead_zone": 0.0}
    c = core.constants(params)
    return {"freeze_time": core.freeze_time(params), "dead_zone": float(c["dead_zone"])}


def _dead_zone_factor(res, info, d0) -> np.ndarray:
    """``f = max(0, 1 - d0/|z|)`` on the samples (``|z|`` from the controller's ``z_i``)."""
    Z = np.vstack([signal(res, f"z{i + 1}") for i in range(info["core"].n)])
    nz = np.linalg.norm(Z, axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(nz > d0, 1.0 - d0 / np.where(nz > 0, nz, 1.0), 0.0)


def _controller_inputs(res, ctrl) -> np.ndarray:
    """What the controller read on every sample: the last sensor block's outputs, else x."""
    sensors = res.loop.sensor
    rows = []
    for label in ctrl.input_labels:
        cands = [f"{b.name}_{label}" for b in reversed(sensors)] + [label]
        for cand in cands:
            if cand in res.output_labels:
                rows.append(signal(res, cand))
                break
        else:
            rows.append(signal(res, label))
    return np.vstack(rows)


def _frozen_pieces(res, ctrl, info, t, V, integral, D, T) -> dict:
    """The dissipation inequality on ``[0, T)`` and ``[T, tf]``, and the jump of ``V`` at T.

    Each side of the freezing time ``T`` is a valid design (``mu' = lambda(t)
    mu`` with ``lambda(t)`` piecewise constant), so the inequality holds on
    every interval that does not straddle ``T``. At ``T`` the states are
    continuous but ``z_2..z_n`` jump (they depend on ``lambda(t)`` through
    ``alpha_1..alpha_{n-1}``), so ``V`` jumps by ``(|s(T+)|^2 - |s(T-)|^2)/2``,
    evaluated from the controller's law at the state at ``T`` (the sample at
    ``T`` the solver's restart provides; interpolated between the two
    neighbouring samples otherwise).
    """
    core = info["core"]
    params = _ctrl_params(res, ctrl)
    XC = np.vstack([signal(res, name) for name in core.states])
    XI = _controller_inputs(res, ctrl)
    at = np.flatnonzero(np.abs(t - T) <= 1e-12 * max(1.0, T))
    if at.size:
        xc, xin, Iq = XC[:, at[0]], XI[:, at[0]], float(integral[at[0]])
        exact = True
    else:
        j = int(np.searchsorted(t, T))
        w = (T - t[j - 1]) / (t[j] - t[j - 1])

        def lin(a):
            return (1 - w) * a[..., j - 1] + w * a[..., j]

        xc, xin, Iq = lin(XC), lin(XI), float(lin(np.asarray(integral)))
        exact = False
    Tm = np.nextafter(T, -np.inf)
    Y = core.outputs_many(np.array([Tm, T]), np.column_stack([xc, xc]),
                          np.column_stack([xin, xin]), params)
    iv = core.outputs.index("V_s")
    jump = float(Y[iv, 1] - Y[iv, 0])
    before, after = t < T, t >= T
    V_right = V[after][0]
    V_left = V_right - jump if exact else float(lin(V)) - jump
    D_left = V_left - V[0] - Iq
    Db = np.append(D[before], D_left)
    Da = D[after]
    m_b = float(np.max(Db - np.minimum.accumulate(Db)))
    m_a = float(np.max(Da - np.minimum.accumulate(Da))) if Da.size else 0.0
    V0 = float(V[0]) if V[0] > 0 else 1.0
    Vs_left = float(Y[iv, 0])
    return {"freeze_time": float(T), "V_jump": jump, "relative_V_jump": jump / V0,
            "V_s_before_jump": Vs_left,
            "V_jump_vs_V_s": jump / Vs_left if Vs_left > 0 else float(np.sign(jump) * np.inf),
            "margin_before": m_b, "margin_after": m_a, "jump_at_sample": exact}


def summary_terms(core, res) -> dict:
    """The law's own entries of :func:`~adaptivebook.evaluation.analysis.summary`."""
    if core.backstepping:
        th = [signal(res, f"theta_hat{j + 1}") for j in range(core.q)]
    else:
        th = [signal(res, "a_hat")]
    out = {"theta_hat_final": [float(v[-1]) for v in th],
           "max_abs_theta_hat": float(max(np.max(np.abs(v)) for v in th))}
    if "rho_hat" in core.states:
        out["rho_hat_final"] = float(signal(res, "rho_hat")[-1])
    if "xi" in core.states:
        xi = signal(res, "xi")
        out["xi_final"] = float(xi[-1])
        out["xi_min"] = float(xi.min())
    return out
