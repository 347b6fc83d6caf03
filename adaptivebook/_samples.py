"""Sample times of one solver segment, and the true peak of a signal inside it.

:func:`sample_times` keeps **every** solver step and adds dense-output and
grid points only where they are not a near-duplicate of a kept sample; the
rule depends on the solver's steps alone (not on the segment's length, hence
not on ``tf``). :func:`refine_peak` locates the maximum of ``|value|`` on the
solver steps around the largest sample, on the solver's dense output, so that
a reported peak does not depend on ``dense_per_step``.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize_scalar

__all__ = ["sample_times", "refine_peak", "NEAR"]

NEAR = 1e-6
"""A dense or grid point closer than ``NEAR`` times its solver step to another sample is dropped."""


def sample_times(steps, extra, near: float = NEAR) -> np.ndarray:
    """The sorted sample times of a segment: all of ``steps``, plus ``extra`` not near them.

    An extra point is dropped when it lies within ``near * h`` of a solver step
    or of the previous extra point of the same step (``h`` the length of the
    step containing it). Solver steps are never dropped, however close.

    Examples
    --------
    >>> sample_times([0.0, 1e-9, 2e-9, 1.0], [0.5e-9, 2e-9 + 1e-16, 0.5]).tolist()
    [0.0, 5e-10, 1e-09, 2e-09, 0.5, 1.0]
    """
    steps = np.asarray(steps, float)
    extra = np.unique(np.asarray(extra, float))
    extra = extra[(extra > steps[0]) & (extra < steps[-1])]
    if extra.size == 0 or steps.size < 2:
        return steps.copy()
    i = np.clip(np.searchsorted(steps, extra, side="right") - 1, 0, steps.size - 2)
    lo, hi = steps[i], steps[i + 1]
    tol = near * (hi - lo)
    keep = (extra - lo > tol) & (hi - extra > tol)
    extra, i, tol = extra[keep], i[keep], tol[keep]
    if extra.size > 1:
        close = np.concatenate([[False], (np.diff(extra) <= tol[1:]) & (np.diff(i) == 0)])
        extra = extra[~close]
    return np.union1d(steps, extra)


def refine_peak(sol, steps, ts, Xs, value, grid: int = 16):
    """The time and state of the largest ``|value|`` near the largest sample, or ``None``.

    ``value(T, XS)`` gives the signal at the samples (``XS`` one column per
    time). The search covers the solver step holding the largest sample and
    its two neighbours, on ``sol.sol`` (the solver's dense output): a grid of
    ``grid`` points per step, then a bounded Brent search from the best one.
    Returns ``None`` when no point beats the samples.

    Examples
    --------
    >>> from scipy.integrate import solve_ivp
    >>> sol = solve_ivp(lambda t, x: [np.cos(t)], (0, 3), [0.0], dense_output=True)
    >>> ts = sol.t
    >>> t, x = refine_peak(sol, sol.t, ts, sol.y, lambda T, X: X[0])
    >>> bool(abs(t - np.pi / 2) < 1e-3)
    True
    """
    steps = np.asarray(steps, float)
    if steps.size < 2 or ts.size == 0:
        return None
    v = np.abs(np.asarray(value(ts, Xs), float))
    if not np.all(np.isfinite(v)):
        return None
    j = int(np.argmax(v))
    best_v, best_t = v[j], None
    k = int(np.clip(np.searchsorted(steps, ts[j], side="right") - 1, 0, steps.size - 2))
    for m in range(max(k - 1, 0), min(k + 1, steps.size - 2) + 1):
        a, b = steps[m], steps[m + 1]
        tg = a + (b - a) * np.arange(1, grid) / grid
        vg = np.abs(np.asarray(value(tg, sol.sol(tg)), float))
        if not np.all(np.isfinite(vg)):
            continue
        g = int(np.argmax(vg))
        lo, hi = (g / grid if g else 0.0), ((g + 2) / grid if g + 1 < tg.size else 1.0)

        interp = sol.sol.interpolants[m] if len(sol.sol.interpolants) > m else sol.sol

        def minus(s, a=a, h=b - a, interp=interp):  # in the step's own variable (relative)
            t = a + s * h
            return -abs(float(value(np.array([t]), np.asarray(interp(t)).reshape(-1, 1))[0]))

        # xatol 1e-8 of the step: at a smooth maximum the value is then exact to ~1e-16
        r = minimize_scalar(minus, bounds=(lo, hi), method="bounded", options={"xatol": 1e-8})
        cand = [(vg[g], tg[g])]
        if np.isfinite(r.fun):
            cand.append((-r.fun, a + float(r.x) * (b - a)))
        for val, t in cand:
            if val > best_v:
                best_v, best_t = val, t
    if best_t is None:
        return None
    return best_t, sol.sol(best_t)
