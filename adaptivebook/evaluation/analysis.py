r"""Measuring the paper's claims on a simulated run.

* :func:`lyapunov` -- :math:`V(t)` of the proofs, (V1) for Theorem 1 and (V2)
  for Theorem 2, with chosen congealed constants :math:`\ell_\theta`, :math:`\ell_b`;
* :func:`dissipation` -- the dissipation inequality in integrated form,

  - Theorem 1 / baseline:
    :math:`V(t_2)-V(t_1)\le-\int_{t_1}^{t_2}\sum_i k_is_i^2\,dt`
  - Theorem 2:
    :math:`V(t_2)-V(t_1)\le\int_{t_1}^{t_2}\bigl[(bN(\xi)+1)\dot\xi-\sum_i k_is_i^2\bigr]dt`

  and its largest violation over all :math:`t_1 < t_2` (the *dissipation
  margin*, reported relative to :math:`V(0)`);
* :func:`envelope` -- :math:`\sup_t\lVert x(t)\rVert e^{\lambda t}`, finite when the states
  decay at least like :math:`e^{-\lambda t}`;
* :func:`decay_rate` -- the fitted exponential rate of :math:`\lVert x(t)\rVert`;
* :func:`summary` -- all figures of merit of one run.
"""

from __future__ import annotations

import warnings

import numpy as np
from scipy.integrate import cumulative_simpson

from ..core.params import merged_params
from ..core.results import Dissipation
from ..core.validation import InputError, check_real, check_real_array
from ..laws.base import law_of
from ..laws.regulation import controller_info
from ..loop.connect import Loop
from ..model.systems import plant_signals
from ..sim.simulator import loop_blocks, loop_parts

__all__ = ["lyapunov", "dissipation", "envelope", "decay_rate", "state_norm", "summary",
           "signal", "residual", "Dissipation"]


def signal(res, name: str) -> np.ndarray:
    """One output (or state) of a response by its label.

    Examples
    --------
    >>> from adaptivebook.evaluation.analysis import signal
    >>> import adaptivebook as ab
    >>> res = ab.simulate(ab.paper.section5_loops()["AC"], tf=0.5, x0=ab.paper.X0)
    >>> signal(res, "x1")[0]
    np.float64(-1.0)
    """
    if name in res.output_labels:  # .y and .x are never squeezed (a SISO response is 1-D)
        return np.asarray(res.y)[list(res.output_labels).index(name)]
    labels = list(res.state_labels)
    for cand in (name, *(lab for lab in labels if lab.endswith("_" + name))):
        if cand in labels:
            return np.asarray(res.x)[labels.index(cand)]
    raise KeyError(f"no output or state named {name!r}; outputs are {list(res.output_labels)}")


def _loop_kind(res) -> str | None:
    """``"regulation"``, ``"tracking"``, ``"mrac"`` or ``None`` (not adaptivebook's)."""
    loop = getattr(res, "loop", None)
    return loop.kind if isinstance(loop, Loop) else None


def _not_ours(res, what: str) -> ValueError:
    return ValueError(
        f"{what} needs a run of adaptivebook.sim.simulator on a loop of adaptivebook.closed_loop; "
        f"this response ({getattr(res, 'sysname', None) or type(res).__name__}) is not one. "
        "state_norm, envelope, decay_rate and residual work on any response with "
        f"labels=[...] naming its signals (outputs: {list(getattr(res, 'output_labels', []))})")


def _parts(res, what: str = "this analysis"):
    if _loop_kind(res) != "regulation":
        raise _not_ours(res, what)
    plant, ctrl = loop_parts(res.loop)
    info = controller_info(ctrl)
    if not info:
        raise ValueError(f"{what} needs an adaptivebook controller; '{ctrl.name}' is not one")
    return plant, ctrl, info


def _ctrl_params(res, ctrl):
    """The controller's params in effect in the run ``res``."""
    return merged_params(res.loop, ctrl, getattr(res, "sim_params", None))


def _s_matrix(res, info):
    """(k, lam, s) with s of shape (n, T) for any adaptivebook controller."""
    kind = info["kind"]
    core = info["core"]
    consts = core.constants(_ctrl_params(res, loop_parts(res.loop)[1]))
    if kind in ("theorem1", "theorem2"):
        s = np.vstack([signal(res, f"s{i + 1}") for i in range(core.n)])
        return np.asarray(consts["k"]), consts["lam"], s
    return None, consts["lam"], signal(res, "s")[None, :]


def lyapunov(res, l_theta=None, l_b=None) -> np.ndarray:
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
    if _loop_kind(res) == "tracking":
        from ..laws import tracking

        return tracking.lyapunov(res, l_theta=l_theta, l_b=l_b)
    if _loop_kind(res) == "mrac":
        from ..laws import mrac

        return mrac.mrac_lyapunov(res, theta_l=l_theta, b_l=l_b)
    plant, ctrl, info = _parts(res, "lyapunov")
    kind = info["kind"]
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
    q = len(theta.nominal) if theta is not None else np.atleast_1d(l_theta).size
    l_theta = theta.nominal if l_theta is None else check_real_array(
        np.atleast_1d(l_theta), "l_theta", shape=(q,))
    params = _ctrl_params(res, ctrl)
    _, _, s = _s_matrix(res, info)
    V = 0.5 * np.sum(s**2, axis=0)
    if kind in ("theorem1", "theorem2"):
        core = info["core"]
        G = np.asarray(params[core.prefix + "Gamma"], float)
        G = G * np.eye(core.q) if G.ndim == 0 else (np.diag(G) if G.ndim == 1 else G)
        th = np.vstack([signal(res, f"theta_hat{j + 1}") for j in range(core.q)])
        err = l_theta[:, None] - th
        V = V + 0.5 * np.einsum("it,ij,jt->t", err, np.linalg.inv(G), err)
        if kind == "theorem1":
            lb = b.closest_to_zero(0.0, tf) if l_b is None else _check_l_b(l_b, b, tf)
            gr = float(params[core.prefix + "gamma_rho"])
            rho = signal(res, "rho_hat")
            V = V + abs(lb) / (2 * gr) * (1 / lb - rho) ** 2
    else:
        p = info["prefix"]
        a_hat = signal(res, "a_hat")
        V = V + (l_theta[0] - a_hat) ** 2 / (2 * params[p + "gamma_a"])
    return V


def _check_l_b(l_b, b, tf) -> float:
    """``ell_b``: a congealed value of b(t), so nonzero with b's sign (V1 divides by it)."""
    v = check_real(l_b, "l_b", "the congealed ell_b of (V1)")
    direction = b.sign(0.0, tf) if b is not None else 0
    if v == 0 or (direction and np.sign(v) != direction):
        raise InputError(
            f"l_b={l_b} must be nonzero with the sign of b(t) ({direction:+d}): ell_b is a "
            "congealed value of b(t) and (V1) contains 1/ell_b (Assumption 2)")
    return v


def _cumulative_integral(y, t, segment_of=None):
    """``int_0^t y`` on the samples: composite Simpson inside each segment, 4th order.

    The integrand may jump between segments (``b(t)`` does), so Simpson's rule
    never straddles a segment boundary. Samples closer than 1e-9 of their
    segment to the previous one are merged first (Simpson's weights blow up on
    such pairs).
    """
    seg = np.zeros(t.size, dtype=int) if segment_of is None else np.asarray(segment_of)
    out = np.zeros(t.size)
    offset = 0.0
    for k in np.unique(seg):
        idx = np.flatnonzero(seg == k)
        tk, yk = t[idx], y[idx]
        keep = np.ones(idx.size, dtype=bool)
        last, tol = tk[0], 1e-9 * max(tk[-1] - tk[0], 1e-300)
        for i in range(1, idx.size):
            if tk[i] - last > tol:
                last = tk[i]
            else:
                keep[i] = False
        part = np.zeros(idx.size)
        if keep.sum() >= 2:
            part[keep] = cumulative_simpson(yk[keep], x=tk[keep], initial=0.0)
        fill = np.maximum.accumulate(np.where(keep, np.arange(idx.size), 0))
        out[idx] = offset + part[fill]
        offset = out[idx[-1]]
    return out


def _inside(t, segment_of, segments):
    """Sample times nudged into the interior of their segment (for jump signals)."""
    if segment_of is None or not segments:
        return t
    t0 = np.array([s["t0"] for s in segments])[segment_of]
    t1 = np.array([s["t1"] for s in segments])[segment_of]
    eta = 1e-9 * (t1 - t0)
    return np.clip(t, t0 + eta, t1 - eta)


def dissipation(res, l_theta=None, l_b=None) -> Dissipation:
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
    >>> from adaptivebook.evaluation.analysis import dissipation
    >>> import adaptivebook as ab
    >>> res = ab.simulate(ab.paper.section5_loops()["Theorem1"], tf=2.0, x0=ab.paper.X0)
    >>> bool(dissipation(res).relative_margin <= 1e-6)
    True
    """
    if _loop_kind(res) == "tracking":
        from ..laws import tracking

        return tracking.dissipation(res, l_theta=l_theta, l_b=l_b)
    if _loop_kind(res) == "mrac":
        from ..laws import mrac

        if l_theta is not None or l_b is not None:
            raise InputError("dissipation of an MRAC run: its V and L are built on the "
                             "constants the run used (simulate_mrac(..., theta_l=, b_l=)); "
                             "pass them there, not here")
        return mrac.mrac_dissipation(res)
    plant, ctrl, info = _parts(res, "dissipation")
    t = np.asarray(res.time, float)
    V = lyapunov(res, l_theta=l_theta, l_b=l_b)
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
        tin = _inside(t, getattr(res, "segment_of", None), getattr(res, "segments", None))
        bt = b.values(tin)[0]
        N = signal(res, "N")
        if kind == "theorem2":
            xi_dot = signal(res, "kappa") * s[-1] ** 2
            if rem["dead_zone"] > 0:  # the law's xi' = f kappa s_n^2
                xi_dot = xi_dot * _dead_zone_factor(res, info, rem["dead_zone"])
        else:
            params = _ctrl_params(res, ctrl)
            p = info["prefix"]
            xi_dot = (params[p + "k"] + params[p + "lam"] + signal(res, "kappa")) * s[0] ** 2
        r = r + (bt * N + 1) * xi_dot
        out["xi_dot_min"] = float(xi_dot.min())
    quad = getattr(res, "quadratures", None)
    if quad is not None:  # integrated by the solver along with the loop
        integral = -quad["int_k_s2"]
        if kind in ("theorem2", "example_c"):
            integral = integral + quad["int_bN1_xi_dot"]
    else:
        integral = _cumulative_integral(r, t, getattr(res, "segment_of", None))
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
        _cumulative_integral(-r if kind not in ("theorem2", "example_c") else
                             np.sum(k[:, None] * s**2, axis=0), t,
                             getattr(res, "segment_of", None))[-1])
    out.update(margin=margin, relative_margin=margin / float(V[0]) if V[0] > 0 else margin,
               margin_vs_dissipated=margin / dissipated if dissipated > 0 else margin,
               dissipated=dissipated, V=V, D=D, time=t, V0=float(V[0]))
    blk = loop_blocks(res.loop)
    names = [b.name for b in blk["actuator"] + blk["sensor"]]
    out["claimed"], out["why_not"] = True, ""
    why = []
    if names:
        why.append(
            f"the loop has blocks {names} between plant and controller: the proofs assume "
            "the plant receives the computed u and the controller reads the true x, so the "
            "inequality is measured here, not claimed")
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
    sensors = loop_blocks(res.loop)["sensor"]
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


def _default_labels(res) -> list[str]:
    kind = _loop_kind(res)
    if kind == "regulation":
        return list(loop_parts(res.loop)[0].output_labels)
    if kind == "tracking":
        return ["e"]
    raise _not_ours(res, "the default signals (the plant's states)")


def state_norm(res, labels=None) -> np.ndarray:
    r""":math:`|x(t)|` (Euclidean) of the plant states, or of the signals ``labels``.

    For a regulation loop the default is the plant's states; for a tracking
    loop (:mod:`adaptivebook.laws.tracking`) the tracking error :math:`e = x_1 - y_r`.
    Any other response (e.g. ``control.input_output_response`` of a loop of
    your own) needs ``labels``.

    Examples
    --------
    >>> from adaptivebook.evaluation.analysis import state_norm
    >>> import adaptivebook as ab
    >>> res = ab.simulate(ab.paper.section5_loops()["AC"], tf=0.5, x0=ab.paper.X0)
    >>> bool(state_norm(res)[0] == state_norm(res, ["x1", "x2"])[0])
    True
    """
    if labels is None:
        labels = _default_labels(res)
    elif isinstance(labels, str) or not len(labels):
        raise InputError(f"labels={labels!r} must be a non-empty list of signal names")
    X = np.vstack([signal(res, s) for s in labels])
    scale = np.max(np.abs(X), axis=0)  # scaled: the squares of |x| < 1e-154 do not underflow
    safe = np.where(scale > 0, scale, 1.0)
    return np.where(scale > 0, safe * np.sqrt(np.sum((X / safe) ** 2, axis=0)), 0.0)


def _lam(res, lam):
    if lam is not None:
        return check_real(lam, "lam")
    kind = _loop_kind(res)
    if kind == "tracking":
        ctrl = res.loop.controller
        return law_of(ctrl).constants(merged_params(res.loop, ctrl, res.sim_params))["lam"]
    if kind is None:
        raise ValueError("give lam: this response was not built by adaptivebook, so its "
                         "controller's lambda is unknown")
    _, _, info = _parts(res)
    return _s_matrix(res, info)[1]


#: below this, |x| is at the edge of float64 (subnormal numbers from 2.2e-308 on): always
#: round-off, whatever the tolerances
ROUND_OFF_TINY = 1e-290


def _noise_floor(res, floor=None):
    """``(level, why)``: the |x| below which samples are noise, and a sentence saying so.

    The larger of the solver's noise (``1000 atol`` unless ``floor`` is given)
    and the edge of float64 (:data:`ROUND_OFF_TINY`).
    """
    if floor is None:
        atol = float(np.min(getattr(res, "atol", 1e-14)))
        solver = (1e3 * atol, f"the solver's noise 1000 atol = {1e3 * atol:.3g}")
    else:
        solver = (float(floor), f"floor = {float(floor):g}")
    return max([solver, (ROUND_OFF_TINY, f"the edge of float64 ({ROUND_OFF_TINY:g})")],
               key=lambda lv: lv[0])


def _norm_without_underflow(res, labels=None) -> np.ndarray:
    """:func:`state_norm` without squaring: ``hypot`` keeps ``|x| = 1e-300`` (the squares
    underflow to 0 below 1.5e-154, so ``state_norm`` reads such a state as exactly 0)."""
    if labels is None:
        labels = _default_labels(res)
    elif isinstance(labels, str) or not len(labels):
        raise InputError(f"labels={labels!r} must be a non-empty list of signal names")
    X = np.abs(np.vstack([signal(res, s) for s in labels]))
    return np.hypot.reduce(X, axis=0) if X.shape[0] > 1 else X[0]


def envelope(res, lam: float | None = None, labels=None) -> float:
    r""":math:`\sup_t |x(t)| e^{\lambda t}`: the constant ``N`` of :math:`|x| \le N e^{-\lambda t}`.

    ``lam`` defaults to the controller's own lambda; ``labels`` as in
    :func:`state_norm` (a tracking run: the error ``e``). Samples on the noise
    floor (:math:`|x|` below ``1000 atol`` of the run, or at the edge of float64) are
    left out: multiplied by :math:`e^{\lambda t}` their
    noise would be reported as the envelope. When one of them would have set
    the supremum, a :class:`~adaptivebook.core.validation.NoiseFloorWarning`
    says so, with both values.
    """
    from ..core.validation import NoiseFloorWarning

    lam = _lam(res, lam)
    t = np.asarray(res.time, float)
    xn = _norm_without_underflow(res, labels)
    with np.errstate(over="ignore"):
        scaled = xn * np.exp(lam * t)
    level, why = _noise_floor(res)
    above = xn > level
    if not above.any():
        return float(np.max(scaled))
    kept = float(np.max(scaled[above]))
    full = float(np.max(scaled))
    if full > kept:
        i = int(np.argmax(np.where(above, -np.inf, scaled)))
        warnings.warn(
            f"envelope: the samples with |x| below {why} are noise, not the decay; one of "
            f"them, |x| = {xn[i]:.3g} at t = {t[i]:.6g} s, would give sup |x| e^(lambda t) = "
            f"{full:.4g}; left out, the envelope is {kept:.4g} (over the samples above the "
            "floor)", NoiseFloorWarning, stacklevel=2)
    return kept


def residual(res, t_start: float | None = None, labels=None) -> float:
    r""":math:`\sup_{t \ge t_{\mathrm{start}}} |x(t)|`: the size of the set the run ends in.

    The measure of practical tracking and of runs with noise, where the
    error settles in a residual set instead of going to zero. ``t_start``
    defaults to half the horizon; ``labels`` as in :func:`state_norm`.

    Examples
    --------
    >>> from adaptivebook.evaluation.analysis import residual
    >>> import adaptivebook as ab
    >>> res = ab.simulate(ab.paper.section5_loops()["AC"], tf=4.0, x0=ab.paper.X0)
    >>> bool(residual(res) < 0.02)
    True
    """
    t = np.asarray(res.time, float)
    t_start = 0.5 * (t[0] + t[-1]) if t_start is None else check_real(t_start, "t_start")
    m = t >= t_start
    if not m.any():
        raise InputError(f"t_start={t_start} is after the end of the run ({t[-1]:g} s)")
    return float(np.max(state_norm(res, labels)[m]))


def _flat_tail(tm, lm):
    """The time from which ln|x| holds one value (to 1e-9) to the end, over at least 5 samples
    and 2 % of the window, or None: a clamped or saturated floor."""
    same = np.abs(lm - lm[-1]) <= 1e-9
    if same[-1] and same.size >= 5:
        start = same.size - int(np.argmin(same[::-1])) if not same.all() else 0
        n = same.size - start
        if n >= 5 and tm[-1] - tm[start] >= 0.02 * (tm[-1] - tm[0]):
            return float(tm[start])
    return None


def decay_rate(res, t_start: float | None = None, floor: float | None = None,
               labels=None) -> float:
    r"""Least-squares exponential rate ``r`` of :math:`|x(t)| \sim C e^{-r t}`.

    The fit uses the samples where :math:`|x|` is above the noise ``floor``
    (default ``1000 atol`` of the run: below it the tail is solver noise),
    from ``t_start`` (default: half of the last time above the floor) on.

    The noise floor is never fitted silently:

    * samples at the edge of float64 (:math:`|x| \le 10^{-290}`) are cut whatever
      ``floor`` says; when that shortens the window, a
      :class:`~adaptivebook.core.validation.NoiseFloorWarning` says so;
    * a ``floor`` below the solver's noise (``1000 atol``) that lets samples
      under it into the fit is warned about;
    * when the window reaches a floor (:math:`|x|` stops decaying: the rate on its
      second half is below a quarter of the rate on its first half, the rate is
      not positive, or :math:`|x|` changes by less than a factor 10 over it), a
      ``NoiseFloorWarning`` gives both rates, the level :math:`|x|` stays at, and the
      remedy (``floor=`` above it).

    Raises :class:`~adaptivebook.core.validation.FitError` (a ``ValueError``)
    when too few samples are left above the floor.
    """
    from ..core.validation import FitError, NoiseFloorWarning

    t = np.asarray(res.time, float)
    xn = _norm_without_underflow(res, labels)
    if floor is not None:
        floor = check_real(floor, "floor")
        if floor < 0:
            raise InputError(f"floor={floor} must be >= 0 (the noise level of |x|)")
    if t_start is not None:
        t_start = check_real(t_start, "t_start")
    atol = float(np.min(getattr(res, "atol", 1e-14)))
    asked = 1e3 * atol if floor is None else floor
    level, why = _noise_floor(res, floor)
    above = np.flatnonzero(xn > level)
    if above.size < 3:
        raise FitError(f"too few samples with |x| > {level:g} ({why}) to fit a decay rate")
    t_end = t[above[-1]]
    t_start_eff = t_end / 2 if t_start is None else t_start
    m = (t >= t_start_eff) & (t <= t_end) & (xn > level)
    if m.sum() < 3:
        raise FitError(f"too few samples in [{t_start_eff:g}, {t_end:g}] s with |x| > "
                       f"{level:g} ({why}) to fit a decay rate")
    notes = []
    wide = np.flatnonzero(xn > asked)
    if level > asked and wide.size and t[wide[-1]] > t_end:  # cut at the edge of float64
        notes.append(f"the samples after t = {t_end:.6g} s are below {why}: round-off, not the "
                     f"decay, so the window is cut there (floor={asked:g} would have fitted up "
                     f"to {t[wide[-1]]:.6g} s)")
    tm, lm, xm = t[m], np.log(xn[m]), xn[m]
    if floor is not None and floor < 1e3 * atol and np.any(xm <= 1e3 * atol):
        notes.append(f"floor={floor:g} is below the solver's noise 1000 atol = {1e3 * atol:.3g}:"
                     f" {int(np.sum(xm <= 1e3 * atol))} of the {xm.size} fitted samples are "
                     "below it, where |x| is the solver's error, not the decay")
    slope = np.polyfit(tm, lm, 1)[0]
    rate = float(-slope)
    if tm.size >= 8 and tm[-1] > tm[0]:
        mid = 0.5 * (tm[0] + tm[-1])
        first, second = tm <= mid, tm >= mid
        if first.sum() >= 3 and second.sum() >= 3:
            r1 = float(-np.polyfit(tm[first], lm[first], 1)[0])
            r2 = float(-np.polyfit(tm[second], lm[second], 1)[0])
            lvl = float(np.exp(np.median(lm[second])))
            tail, r_tail = "second half", r2  # a floor held in the tail: _flat_tail below
            if rate <= 0:
                notes.append(
                    f"the fit window [{tm[0]:.6g}, {tm[-1]:.6g}] s is on a noise floor: |x| "
                    f"does not decay there (fitted rate {rate:.4g} 1/s; {r1:.4g} on its first "
                    f"half, {r2:.4g} on its second) but stays near {lvl:.3g}. The decay, if "
                    f"any, ended before: give floor= above {lvl:.3g} (or an earlier t_start) "
                    "to fit it")
            elif r1 > 0 and r_tail < 0.25 * r1:
                notes.append(
                    f"the fit window [{tm[0]:.6g}, {tm[-1]:.6g}] s reaches a noise floor: |x| "
                    f"decays at {r1:.4g} 1/s on its first half but {r_tail:.4g} 1/s on its "
                    f"{tail}, where it stays near {lvl:.3g}; the fitted {rate:.4g} mixes the decay "
                    f"with the floor. Give floor= above {lvl:.3g} (or a t_start) to fit the "
                    "decay alone")
            elif _flat_tail(tm, lm) is not None:
                t_flat = _flat_tail(tm, lm)
                notes.append(
                    f"|x| stays at {xm[-1]:.3g} from t = {t_flat:.6g} s to the end of the fit "
                    f"window [{tm[0]:.6g}, {tm[-1]:.6g}] s: no decay holds a value, so that "
                    f"tail is a floor, and the fitted {rate:.4g} includes it. Give floor= above "
                    f"{xm[-1]:.3g} to fit the decay alone")
            else:
                resid = lm - np.polyval(np.polyfit(tm, lm, 1), tm)
                drop = rate * (tm[-1] - tm[0])
                if drop < 3.0 * float(np.std(resid)):
                    notes.append(
                        f"the fit window [{tm[0]:.6g}, {tm[-1]:.6g}] s looks like a noise floor:"
                        f" the fitted decay ({rate:.4g} 1/s, a factor {np.exp(drop):.3g} over "
                        f"the window) is smaller than the scatter of ln|x| around it (std "
                        f"{np.std(resid):.3g}); |x| stays near {lvl:.3g}. Give floor= above it "
                        "(or an earlier t_start) to fit the decay")
    if notes:
        warnings.warn("decay_rate: " + "; ".join(notes), NoiseFloorWarning, stacklevel=2)
    return rate


def _at(res, values, when):
    t = np.asarray(res.time, float)
    return float(np.interp(when, t, values))


def summary(res, times=(1.0, 2.0, 5.0, 10.0), l_theta=None, l_b=None) -> dict:
    """Figures of merit of one run (the entries of ``summary.json``).

    Keys: ``state_norm`` ({"1": |x(1)|, ...}), ``max_abs_u``,
    ``theta_hat_final``, ``rho_hat_final`` or ``xi_final``/``xi_min``,
    ``dissipation_margin`` (relative to V(0)), ``decay_rate``, ``envelope``,
    ``max_abs_theta_hat``.
    """
    plant, ctrl, info = _parts(res)
    times = [check_real(w, "times") for w in np.atleast_1d(times)]
    xn = state_norm(res)
    tf = float(res.time[-1])
    out = {"state_norm": {f"{w:g}": _at(res, xn, w) for w in times if w <= tf + 1e-12}}
    out["max_abs_u"] = float(np.max(np.abs(signal(res, "u"))))
    if info["kind"] in ("theorem1", "theorem2"):
        th = [signal(res, f"theta_hat{j + 1}") for j in range(info["core"].q)]
    else:
        th = [signal(res, "a_hat")]
    out["theta_hat_final"] = [float(v[-1]) for v in th]
    out["max_abs_theta_hat"] = float(max(np.max(np.abs(v)) for v in th))
    if info["kind"] == "theorem1":
        out["rho_hat_final"] = float(signal(res, "rho_hat")[-1])
    if info["kind"] in ("theorem2", "example_c"):
        xi = signal(res, "xi")
        out["xi_final"] = float(xi[-1])
        out["xi_min"] = float(xi.min())
    out["dissipation_margin"] = dissipation(res, l_theta=l_theta, l_b=l_b)["relative_margin"]
    out["decay_rate"] = decay_rate(res)
    out["envelope"] = envelope(res)
    return out
