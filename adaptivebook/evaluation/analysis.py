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
* :func:`summary` -- all figures of merit of one run;
* :func:`linearize` -- the loop's Jacobian along the run, at any time of it, as a
  python-control ``StateSpace``.
"""

from __future__ import annotations

import copy
import warnings

import control as ct
import numpy as np

from ..core.params import merged_params
from ..core.results import Dissipation, SimulationResult, signal
from ..core.validation import InputError, check_real
from ..laws.base import law_of
from ..loop.connect import Loop

__all__ = ["lyapunov", "dissipation", "envelope", "decay_rate", "state_norm", "exact_norm",
           "summary", "signal", "residual", "Dissipation", "linearize", "story_plot"]


def _not_ours(res, what: str) -> ValueError:
    return ValueError(
        f"{what} needs a run of adaptivebook.simulate on a loop of adaptivebook.closed_loop; "
        f"this response ({getattr(res, 'sysname', None) or type(res).__name__}) is not one. "
        "state_norm, envelope, decay_rate and residual work on any response with "
        f"labels=[...] naming its signals (outputs: {list(getattr(res, 'output_labels', []))})")


def law_of_run(res, what: str = "this analysis"):
    """The :class:`~adaptivebook.laws.base.Law` that closed the loop of ``res`` (any kind).

    Raises a ``ValueError`` that says what works instead when ``res`` is not a run of
    a loop adaptivebook built (e.g. ``ct.input_output_response`` of a loop of your own).

    Examples
    --------
    >>> import adaptivebook as ab
    >>> res = ab.simulate(ab.paper.section5_loops()["Theorem2"], tf=0.2, x0=ab.paper.X0)
    >>> ab.analysis.law_of_run(res).title
    'Theorem 2'
    """
    loop = getattr(res, "loop", None)
    law = law_of(loop.controller) if isinstance(loop, Loop) else None
    if law is None:
        raise _not_ours(res, what)
    return law


def _run_params(res):
    """The controller's params in effect in the run ``res``."""
    return merged_params(res.loop, res.loop.controller, getattr(res, "sim_params", None))


def lyapunov(res, l_theta=None, l_b=None) -> np.ndarray:
    r""":math:`V(t)` of the proof of the law that ran, along the run ``res`` (any loop kind).

    (V1) for Theorem 1 and the baseline, (V2) for Theorem 2, the scalar :math:`V`
    of Section III, the tracking designs' and MRAC's :math:`V`: each law declares its
    own (:meth:`adaptivebook.laws.base.Law.lyapunov`).

    Parameters
    ----------
    res : control.TimeResponseData
        From :func:`~adaptivebook.sim.simulator.simulate`.
    l_theta : array_like, optional
        Congealed :math:`\ell_\theta`; default the nominal value of :math:`\theta(t)`.
    l_b : float, optional
        Congealed :math:`\ell_b` (laws that estimate :math:`1/b`); default the value of
        :math:`b(t)` closest to zero, the choice that makes
        :math:`\Delta_b \hat\rho \ge 0` in the proof.

    Examples
    --------
    >>> import adaptivebook as ab
    >>> res = ab.simulate(ab.paper.section5_loops()["Theorem1"], tf=1.0, x0=ab.paper.X0)
    >>> V = ab.analysis.lyapunov(res)
    >>> bool(V[-1] <= V[0])
    True
    """
    return law_of_run(res, "lyapunov").lyapunov(res, l_theta=l_theta, l_b=l_b)


def dissipation(res, l_theta=None, l_b=None) -> Dissipation:
    r"""The integrated dissipation inequality of the law that ran, measured (any loop kind).

    :math:`D(t) = V(t) - V(0) - \int_0^t r(\tau)\,d\tau` with :math:`r` the proof's bound
    of :math:`\dot V` (e.g. :math:`-\sum_i k_i s_i^2` for Theorem 1,
    :math:`(b\mathcal N + 1)\dot\xi - \sum_i k_i s_i^2` for Theorem 2). The inequality
    holds for all :math:`t_1 < t_2` exactly when :math:`D` never increases; the
    *margin* is its largest increase (0 when it holds). The integral comes from the
    quadrature states :func:`~adaptivebook.sim.simulator.simulate` solves along with
    the loop (``res.quadratures``), or else from a composite Simpson sum.

    Returns
    -------
    Dissipation
        ``margin``, ``relative_margin`` (:math:`/V(0)`), ``margin_vs_dissipated``,
        ``dissipated``, ``V``, ``D``, ``V0``, ``claimed`` and ``why_not`` (see
        :data:`adaptivebook.core.results.FIELDS`), plus the law's own fields
        (e.g. ``xi_dot_min``; with ``mu_max`` the margins on each side of the freezing
        time, see :func:`adaptivebook.laws.regulation_claims.dissipation`).

    Examples
    --------
    >>> from adaptivebook.evaluation.analysis import dissipation
    >>> import adaptivebook as ab
    >>> res = ab.simulate(ab.paper.section5_loops()["Theorem1"], tf=2.0, x0=ab.paper.X0)
    >>> bool(dissipation(res).relative_margin <= 1e-6)
    True
    """
    return law_of_run(res, "dissipation").dissipation(res, l_theta=l_theta, l_b=l_b)


def _default_labels(res) -> list[str]:
    return law_of_run(res, "the default signals (the plant's states)").error_signals(res.loop)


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
    if not isinstance(getattr(res, "loop", None), Loop):
        raise ValueError("give lam: this response was not built by adaptivebook, so its "
                         "controller's lambda is unknown")
    return law_of_run(res).rate(_run_params(res))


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


def exact_norm(res, labels=None) -> np.ndarray:
    r""":math:`|x(t)|` as :func:`state_norm` gives it, without squaring: what :func:`envelope`
    and :func:`decay_rate` read.

    ``hypot`` keeps :math:`|x| = 10^{-300}` (the squares underflow to 0 below
    :math:`1.5 \cdot 10^{-154}`, so :func:`state_norm` reads such a state as exactly 0).
    Pass it as their ``norm=`` to compute it once for both; ``labels`` as in
    :func:`state_norm`.

    Examples
    --------
    >>> import adaptivebook as ab
    >>> from adaptivebook.evaluation.analysis import decay_rate, envelope, exact_norm
    >>> res = ab.simulate(ab.paper.section5_loops()["Theorem1"], tf=2.0, x0=ab.paper.X0)
    >>> xn = exact_norm(res)
    >>> decay_rate(res, norm=xn) == decay_rate(res), envelope(res, norm=xn) == envelope(res)
    (True, True)
    """
    return _norm_without_underflow(res, labels)


def _given_norm(res, norm, labels) -> np.ndarray:
    """``norm=`` of :func:`envelope` and :func:`decay_rate`, checked; else computed."""
    if norm is None:
        return _norm_without_underflow(res, labels)
    if labels is not None:
        raise InputError("give labels= or norm=, not both: norm= is |x(t)| already "
                         "(exact_norm(res, labels))")
    xn = np.asarray(norm, float)
    if xn.shape != np.shape(res.time):
        raise InputError(f"norm= has shape {xn.shape}, the run has {np.size(res.time)} samples: "
                         "it is exact_norm(res) of this run")
    return xn


def envelope(res, lam: float | None = None, labels=None, *, norm=None) -> float:
    r""":math:`\sup_t |x(t)| e^{\lambda t}`: the constant ``N`` of :math:`|x| \le N e^{-\lambda t}`.

    ``lam`` defaults to the controller's own lambda; ``labels`` as in
    :func:`state_norm` (a tracking run: the error ``e``). Samples on the noise
    floor (:math:`|x|` below ``1000 atol`` of the run, or at the edge of float64) are
    left out: multiplied by :math:`e^{\lambda t}` their
    noise would be reported as the envelope. When one of them would have set
    the supremum, a :class:`~adaptivebook.core.validation.NoiseFloorWarning`
    says so, with both values. ``norm``: :func:`exact_norm` of ``res``, when you have it.
    """
    lam = _lam(res, lam)
    return _envelope(res, np.asarray(res.time, float), _given_norm(res, norm, labels), lam)


def _envelope(res, t, xn, lam) -> float:
    """:func:`envelope` of the norms ``xn`` (:func:`_norm_without_underflow`) on ``t``."""
    from ..core.validation import NoiseFloorWarning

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
            "floor)", NoiseFloorWarning, stacklevel=3)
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


def _line(t, y) -> tuple[float, float]:
    """``(slope, intercept)`` of the least-squares line through ``(t, y)``, in closed form.

    Centred on the means (what ``np.polyfit(t, y, 1)`` computes through an SVD, 7x
    slower on 2,000 samples; the two agree to round-off).
    """
    from ..core.validation import FitError

    tm, ym = float(np.mean(t)), float(np.mean(y))
    dt = t - tm
    spread = float(np.dot(dt, dt))
    if not spread > 0:  # every sample at one instant (a jump's repeated samples): no line
        raise FitError(f"the {t.size} samples to fit all sit at t = {tm:.9g} s: a rate needs "
                       "samples that span time (an earlier t_start)")
    slope = float(np.dot(dt, y - ym) / spread)
    return slope, ym - slope * tm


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
               labels=None, *, norm=None) -> float:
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
    when too few samples are left above the floor. ``norm``: :func:`exact_norm` of
    ``res``, when you have it (instead of ``labels``).
    """
    return _decay_rate(res, np.asarray(res.time, float), _given_norm(res, norm, labels),
                       t_start, floor)


def _decay_rate(res, t, xn, t_start=None, floor=None) -> float:
    """:func:`decay_rate` of the norms ``xn`` (:func:`_norm_without_underflow`) on ``t``."""
    from ..core.validation import FitError, NoiseFloorWarning

    if floor is not None:
        floor = check_real(floor, "floor")
        if floor < 0:
            raise InputError(f"floor={floor} must be >= 0 (the noise level of |x|)")
    if t_start is not None:
        t_start = check_real(t_start, "t_start")
    atol = float(np.min(getattr(res, "atol", 1e-14)))
    asked = 1e3 * atol if floor is None else floor
    level, why = _noise_floor(res, floor)
    kept = xn > level
    above = np.flatnonzero(kept)
    if above.size < 3:
        raise FitError(f"too few samples with |x| > {level:g} ({why}) to fit a decay rate")
    t_end = t[above[-1]]
    t_start_eff = t_end / 2 if t_start is None else t_start
    m = (t >= t_start_eff) & (t <= t_end) & kept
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
    slope, intercept = _line(tm, lm)
    rate = -slope
    if tm.size >= 8 and tm[-1] > tm[0]:
        mid = 0.5 * (tm[0] + tm[-1])
        first, second = tm <= mid, tm >= mid
        if first.sum() >= 3 and second.sum() >= 3:
            r1 = -_line(tm[first], lm[first])[0]
            r2 = -_line(tm[second], lm[second])[0]
            tail, r_tail = "second half", r2  # a floor held in the tail: _flat_tail below

            def near():  # the level |x| stays near on the second half (for the notes)
                return float(np.exp(np.median(lm[second])))

            if rate <= 0:
                lvl = near()
                notes.append(
                    f"the fit window [{tm[0]:.6g}, {tm[-1]:.6g}] s is on a noise floor: |x| "
                    f"does not decay there (fitted rate {rate:.4g} 1/s; {r1:.4g} on its first "
                    f"half, {r2:.4g} on its second) but stays near {lvl:.3g}. The decay, if "
                    f"any, ended before: give floor= above {lvl:.3g} (or an earlier t_start) "
                    "to fit it")
            elif r1 > 0 and r_tail < 0.25 * r1:
                lvl = near()
                notes.append(
                    f"the fit window [{tm[0]:.6g}, {tm[-1]:.6g}] s reaches a noise floor: |x| "
                    f"decays at {r1:.4g} 1/s on its first half but {r_tail:.4g} 1/s on its "
                    f"{tail}, where it stays near {lvl:.3g}; the fitted {rate:.4g} mixes the decay "
                    f"with the floor. Give floor= above {lvl:.3g} (or a t_start) to fit the "
                    "decay alone")
            elif (t_flat := _flat_tail(tm, lm)) is not None:
                notes.append(
                    f"|x| stays at {xm[-1]:.3g} from t = {t_flat:.6g} s to the end of the fit "
                    f"window [{tm[0]:.6g}, {tm[-1]:.6g}] s: no decay holds a value, so that "
                    f"tail is a floor, and the fitted {rate:.4g} includes it. Give floor= above "
                    f"{xm[-1]:.3g} to fit the decay alone")
            else:
                resid = lm - (slope * tm + intercept)
                drop = rate * (tm[-1] - tm[0])
                if drop < 3.0 * float(np.std(resid)):
                    lvl = near()
                    notes.append(
                        f"the fit window [{tm[0]:.6g}, {tm[-1]:.6g}] s looks like a noise floor:"
                        f" the fitted decay ({rate:.4g} 1/s, a factor {np.exp(drop):.3g} over "
                        f"the window) is smaller than the scatter of ln|x| around it (std "
                        f"{np.std(resid):.3g}); |x| stays near {lvl:.3g}. Give floor= above it "
                        "(or an earlier t_start) to fit the decay")
    if notes:
        warnings.warn("decay_rate: " + "; ".join(notes), NoiseFloorWarning, stacklevel=3)
    return rate


def _at(res, values, when):
    t = np.asarray(res.time, float)
    return float(np.interp(when, t, values))


def summary(res, times=(1.0, 2.0, 5.0, 10.0), l_theta=None, l_b=None) -> dict:
    """Figures of merit of one run (the entries of ``summary.json``).

    Keys: ``state_norm`` ({"1": |x(1)|, ...} of the law's error signals), ``max_abs_u``,
    the law's own (``theta_hat_final``, ``max_abs_theta_hat``, ``rho_hat_final`` or
    ``xi_final``/``xi_min`` ...), ``dissipation_margin`` (relative to V(0)),
    ``decay_rate``, ``envelope`` (``None`` with ``envelope_why`` for a law that
    claims no exponential rate; likewise ``dissipation_why``). Any loop kind.

    Examples
    --------
    >>> import adaptivebook as ab
    >>> res = ab.simulate(ab.paper.section5_loops()["Theorem2"], tf=2.0, x0=ab.paper.X0)
    >>> s = ab.analysis.summary(res, times=(1.0, 2.0))
    >>> sorted(s["state_norm"]), "xi_final" in s
    (['1', '2'], True)
    """
    law = law_of_run(res, "summary")
    times = [check_real(w, "times") for w in np.atleast_1d(times)]
    xn = state_norm(res)
    tf = float(res.time[-1])
    out = {"state_norm": {f"{w:g}": _at(res, xn, w) for w in times if w <= tf + 1e-12}}
    out["max_abs_u"] = float(np.max(np.abs(signal(res, "u"))))
    out.update(law.summary_terms(res))
    try:
        out["dissipation_margin"] = dissipation(res, l_theta=l_theta,
                                                l_b=l_b)["relative_margin"]
    except InputError as err:  # a law that claims no dissipation inequality: said
        out["dissipation_margin"] = None
        out["dissipation_why"] = str(err)
    out["decay_rate"] = decay_rate(res)
    try:
        out["envelope"] = envelope(res)
    except InputError as err:  # a law that claims no rate (MRAC): said, not guessed
        out["envelope"] = None
        out["envelope_why"] = str(err)
    return out


def _state_at(res, t: float):
    """``(X, segment)``: the loop's state at ``t``, interpolated inside one solver segment
    (at a jump instant, the segment that starts there)."""
    T = np.asarray(res.time, float)
    XS = np.asarray(res.states, float)
    seg_of = getattr(res, "segment_of", None)
    segs = getattr(res, "segments", None) or []
    if seg_of is None or not segs:
        return np.array([np.interp(t, T, row) for row in XS]), (float(T[0]), float(T[-1]))
    seg_of = np.asarray(seg_of)
    k = max((j for j, sg in enumerate(segs) if sg["t0"] <= t), default=0)
    if t >= segs[-1]["t1"]:
        k = len(segs) - 1
    idx = np.flatnonzero(seg_of == k)
    return (np.array([np.interp(t, T[idx], XS[i, idx]) for i in range(XS.shape[0])]),
            (float(segs[k]["t0"]), float(segs[k]["t1"])))


def _disturbed(loop):
    """The loop with one input ``d`` added to the plant's input ``u`` (after the actuator
    blocks): ``u_plant = u + d``. python-control's interconnection adds an external input to
    an internally connected one, so the copy shares every system of the loop."""
    sysd = copy.copy(loop)
    col = np.zeros((loop.connect_map.shape[0], 1))
    j = loop.input_offset[loop.syslist.index(loop.plant)]
    col[j + loop.plant.input_labels.index("u"), 0] = 1.0
    sysd.input_map = col
    sysd.ninputs = 1
    sysd.input_index = {"d": 0}
    return sysd


def linearize(res, t, eps: float = 1e-6):
    r"""The loop's linearization at time ``t`` of a run: ``A, B, C, D`` as a ``StateSpace``.

    Along the run's trajectory :math:`X(t)` (interpolated inside the solver segment that
    holds ``t``),

    .. math::

        \delta\dot X = A(t)\,\delta X + B(t)\, d, \qquad \delta y = C(t)\,\delta X + D(t)\, d,

    with :math:`A = \partial f/\partial X`, ``d`` a disturbance added to the plant's input
    (:math:`u_{\mathrm{plant}} = u + d`), and ``y`` the loop's outputs. ``A`` is exact
    (automatic differentiation of the loop's graph) when the run took the fused path,
    else central differences of python-control's ``dynamics``; ``B``, ``C``, ``D`` are
    central differences with relative step ``eps``. The plant's :math:`\theta(t)`,
    :math:`b(t)` and every signal are taken at ``t`` as the run saw them (at a jump instant,
    their value on the segment that holds ``t``). Any loop kind (regulation,
    tracking, MRAC).

    Parameters
    ----------
    res : SimulationResult
        A run of :func:`adaptivebook.simulate` on a loop adaptivebook built.
    t : float
        A time of the run, ``res.time[0] <= t <= res.time[-1]``.
    eps : float
        Relative step of the central differences (``0 < eps < 1``).

    Returns
    -------
    control.StateSpace
        States: the loop's states; input ``d``; outputs: the loop's outputs. Its
        ``poles()`` are the eigenvalues of :math:`A(t)`.

    Examples
    --------
    >>> import adaptivebook as ab
    >>> res = ab.simulate(ab.paper.section5_loops()["Theorem1"], tf=1.0, x0=ab.paper.X0)
    >>> lin = ab.analysis.linearize(res, 0.5)
    >>> lin.A.shape, lin.input_labels, round(float(lin.B[1, 0]), 4)  # b(0.5) of the plant
    ((5, 5), ['d'], -1.8245)
    >>> bool(max(p.real for p in lin.poles()) < 1e-12)  # no unstable mode at t = 0.5
    True
    """
    law_of_run(res, "linearize")
    t = check_real(t, "t")
    t0, tf = float(res.time[0]), float(res.time[-1])
    if not t0 <= t <= tf:
        raise InputError(f"t={t:g} is outside the run [{t0:g}, {tf:g}] s")
    eps = check_real(eps, "eps")
    if not 0 < eps < 1:
        raise InputError(f"eps={eps:g} must be in (0, 1): the relative step of the central "
                         "differences")
    loop = res.loop
    params = dict(getattr(res, "sim_params", None) or {})
    X, (ta, tb) = _state_at(res, t)
    sysd = _disturbed(loop)
    nx, ny = X.size, loop.noutputs
    eta = 1e-9 * (tb - ta)  # the signals as the run saw them: inside the segment of t
    ts = min(max(t, ta + eta), tb - eta)

    def f(Xv, d):
        return np.asarray(sysd.dynamics(ts, Xv, [d], params), float)

    def g(Xv, d):
        return np.asarray(sysd.output(ts, Xv, [d], params), float)

    A = np.empty((nx, nx))
    C = np.empty((ny, nx))
    for j in range(nx):
        h = eps * max(1.0, abs(X[j]))
        Xp, Xm = X.copy(), X.copy()
        Xp[j] += h
        Xm[j] -= h
        A[:, j] = (f(Xp, 0.0) - f(Xm, 0.0)) / (2 * h)
        C[:, j] = (g(Xp, 0.0) - g(Xm, 0.0)) / (2 * h)
    u_scale = 1.0
    if "u" in loop.output_labels:
        u_scale = max(1.0, abs(float(np.interp(t, res.time, signal(res, "u")))))
    h = eps * u_scale
    B = ((f(X, h) - f(X, -h)) / (2 * h))[:, None]
    D = ((g(X, h) - g(X, -h)) / (2 * h))[:, None]
    if getattr(res, "path", None) == "fused":  # exact: the loop graph's own Jacobian
        from ..sim.fused import FusedLoop

        fl = FusedLoop(loop, params, quadratures=False)
        fl.start_segment(ta, tb)
        A = fl.jac(ts, X)[:nx, :nx]
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(B))):
        raise InputError(f"the loop's Jacobian is not finite at t={t:g} s (a gain overflows "
                         "there)")
    return ct.ss(A, B, C, D, states=list(loop.state_labels), inputs=["d"],
                 outputs=list(loop.output_labels), name=f"{loop.name}_linearized")


# ----------------------------------------------------------------------------- the story plot
def story_plot(res, axes=None, title: bool = True):
    """:meth:`~adaptivebook.core.results.SimulationResult.plot`: the run's story, the law
    asked (its error signals, its rate, its states); no loop kind is compared.

    Examples
    --------
    >>> import matplotlib
    >>> matplotlib.use("Agg")
    >>> import adaptivebook as ab
    >>> res = ab.simulate(ab.paper.section5_loops()["Theorem1"], tf=1.0, x0=ab.paper.X0)
    >>> [ax.get_ylabel() for ax in ab.analysis.story_plot(res)][:3]
    ['error', 'u', 'estimates']
    """
    import matplotlib.pyplot as plt

    loop = res.loop
    law = law_of(loop.controller) if loop is not None else None
    if law is None:
        raise InputError("plot: this response is not a run of a loop adaptivebook built; "
                         "use plot_signals() (python-control's plot)")
    t = np.asarray(res.time, float)
    labels = law.error_signals(loop)
    err = state_norm(res, labels)
    states = list(getattr(law, "states", []))  # the law's estimates (and xi)
    estimates = [s for s in states if s != "xi"]
    last = [s for s in ("xi", "mu") if s in res.output_labels or s in states]
    n_panels = 3 + bool(last)
    if axes is None:
        fig, axes = plt.subplots(n_panels, 1, sharex=True, figsize=(7, 2.2 * n_panels))
        axes = list(np.atleast_1d(axes))
    else:
        axes = list(axes)
        if len(axes) < n_panels:
            raise InputError(f"axes: this run's story has {n_panels} panels, got "
                             f"{len(axes)} axes")
    ax = axes[0]
    name = "|" + ", ".join(labels) + "|" if len(labels) <= 3 else "|x|"
    pos = err > 0
    ax.semilogy(t[pos], err[pos], label=name)
    try:
        lam = law.rate(_run_params(res))
        N = envelope(res, lam, labels)
        if lam > 0 and np.isfinite(N) and N > 0:
            ax.semilogy(t, N * np.exp(-lam * (t - t[0])), "k--", lw=1,
                        label=f"N e^(-{lam:g} t)")
    except InputError:  # the law claims no rate: no envelope drawn
        pass
    ax.legend(loc="upper right", fontsize="small")
    ax.set_ylabel("error")
    if title:
        ax.set_title(f"{law.title}: {res.sysname}, [{t[0]:g}, {t[-1]:g}] s")
    axes[1].plot(t, signal(res, "u"), lw=1)
    axes[1].set_ylabel("u")
    for s in estimates:
        axes[2].plot(t, signal(res, s), lw=1, label=s)
    if estimates:
        axes[2].legend(loc="best", fontsize="small")
    axes[2].set_ylabel("estimates")
    if last:
        ax = axes[3]
        if "xi" in last:
            ax.plot(t, signal(res, "xi"), "C0", lw=1, label="xi")
            ax.set_ylabel("xi")
        if "mu" in last:  # on its own axis (log) beside xi, or alone
            ax2 = ax.twinx() if "xi" in last else ax
            ax2.semilogy(t, signal(res, "mu"), "C1", lw=1, label="mu")
            ax2.set_ylabel("mu (log)")
    axes[n_panels - 1].set_xlabel("t (s)")
    return axes[:n_panels]


SimulationResult.story_plotter = staticmethod(story_plot)
