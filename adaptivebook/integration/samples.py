"""Sample times of one solver segment, and the true peak of a signal inside it.

:func:`sample_times` keeps **every** solver step and adds dense-output and
grid points only where they are not a near-duplicate of a kept sample; the
rule depends on the solver's steps alone (not on the segment's length, hence
not on ``tf``). :func:`refine_peak` locates the largest magnitude of ``value`` between
the samples around the largest one, on the solver's dense output, so that
a reported peak does not depend on ``dense_per_step``.
"""

from __future__ import annotations

import numpy as np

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
    >>> from adaptivebook.integration.samples import sample_times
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


def refine_peak(sol, steps, ts, Xs, value, zoom: int = 15, rounds: int = 3):
    """The time and state of the largest magnitude of ``value`` near the largest sample, or None.

    ``value(T, XS)`` gives the signal at the samples (``XS`` one column per
    time). The search zooms on the solver's dense output, between the two
    samples around the largest one: each of ``rounds`` rounds evaluates
    ``zoom + 1`` points (one call of ``value`` on at most 16 points) and keeps
    the two cells around the best, so the bracket shrinks ``zoom / 2``-fold
    (to about 1e-3 of the sample spacing by default); the vertex of the
    parabola through the best point and its neighbours is then tried too. At
    a smooth maximum the value is then exact to about 1e-13 of the peak; at a
    kink the bracket still holds it. Returns ``None`` when no point beats the
    samples.

    Examples
    --------
    >>> import numpy as np
    >>> from scipy.integrate import solve_ivp
    >>> from adaptivebook.integration.samples import refine_peak
    >>> sol = solve_ivp(lambda t, x: [np.cos(t)], (0, 3), [0.0], dense_output=True)
    >>> t, x = refine_peak(sol, sol.t, sol.t, sol.y, lambda T, X: X[0])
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
    lo, hi = ts[max(j - 1, 0)], ts[min(j + 1, ts.size - 1)]
    ints = getattr(sol.sol, "interpolants", None)

    def at(tz):
        m = np.clip(np.searchsorted(steps, tz, side="right") - 1, 0, steps.size - 2)
        one = ints is not None and m[0] == m[-1] and len(ints) > m[0]
        XZ = np.asarray(ints[m[0]](tz) if one else sol.sol(tz)).reshape(-1, tz.size)
        vz = np.abs(np.asarray(value(tz, XZ), float))
        vz[~np.isfinite(vz)] = -np.inf
        return vz

    for _ in range(rounds):
        if not hi > lo:
            break
        tz = np.linspace(lo, hi, zoom + 1)
        vz = at(tz)
        i = int(np.argmax(vz))
        if vz[i] > best_v:
            best_v, best_t = vz[i], tz[i]
        lo, hi = tz[max(i - 1, 0)], tz[min(i + 1, zoom)]
    if best_t is not None and 0 < i < zoom:  # the parabola's vertex through i - 1, i, i + 1
        y0, y1, y2 = vz[i - 1:i + 2]
        d = y0 - 2 * y1 + y2
        if d < 0:
            tv = tz[i] + 0.5 * (tz[1] - tz[0]) * (y0 - y2) / d
            if lo < tv < hi:
                vv = at(np.array([tv]))[0]
                if vv > best_v:
                    best_v, best_t = vv, tv
    if best_t is None:
        return None
    return best_t, sol.sol(best_t)
