r"""What the two compiled back ends share: a loop on a segment as expressions, true peaks.

:class:`LoopExpressions` writes a fused loop on one segment as CasADi expressions of
``t``, its states and one parameter vector (the loop's numbers, then each signal's
segment numbers); CVODES (:mod:`~adaptivebook.integration.sundials`) and the native
integrator (:mod:`~adaptivebook.integration.native`) compile them. :func:`refine_peaks`
finds the true peaks of :math:`u` and the states from the integrated total variation
between samples, with either back end's pieces.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..core import engine

__all__ = ["PEAK_RTOL", "Unavailable", "LoopExpressions", "refine_peaks", "with_refined",
           "segment_samples", "signal_name"]

PEAK_RTOL = 1e-6
"""Peaks are refined until no sample interval can hide a value this much above the maximum."""
#: sub-intervals of one refinement step
_SUB = 32
#: refinement rounds at most (32^8 ~ 1e12: from a 5 ms sample interval to ~5 fs)
_LEVELS = 8
#: intervals refined per round at most (the largest bounds first)
_MAX_CAND = 64


class Unavailable(Exception):
    """A compiled back end cannot run this loop (the message says why)."""


def signal_name(sig) -> str:
    """A signal's label, else its type's name (for messages).

    Examples
    --------
    >>> import adaptivebook as ab
    >>> from adaptivebook.integration.compiled import signal_name
    >>> signal_name(ab.signals.Constant(1.0))
    'Constant'
    """
    return getattr(sig, "label", None) or type(sig).__name__


class LoopExpressions:
    """A fused loop on one segment as expressions of ``t``, its states and one vector ``p``.

    ``p`` holds the loop's numbers (params, constants, the inputs that do not vary
    on a segment) and then each signal's segment numbers (``Signal.segment_numbers``),
    so every back end that compiles the loop takes a run's segment as one vector.
    Sets ``t``, ``x``, ``p``, ``ode`` (:math:`\\dot x`), ``dq`` (the two dissipation
    integrands), ``u``, ``tv`` (:math:`|\\dot u|` and :math:`|\\dot x_i|`, whose integrals
    bound the peaks between samples), ``nx``, ``np`` and ``u_fn``.
    """

    def __init__(self, fused, ta, tb, quad: bool):
        g = fused.fn.graph
        nx = fused.nx
        n_in = fused.fn.n_in
        self.nx, self.n_rest = nx, n_in - 1 - nx
        self.quad = quad
        t = ca.SX.sym("t")
        x = ca.SX.sym("x", nx)
        rest = ca.SX.sym("rest", self.n_rest)
        entries = [rest[j] for j in range(self.n_rest)]
        zs = []
        self.sizes = []  # numbers of each signal slot (the signals themselves vary by run)
        for start, sig in fused.signal_slots():
            nums = np.asarray(sig.segment_numbers(ta, tb), float).ravel()
            z = ca.SX.sym("z", nums.size)
            expr = sig.segment_sx(t, z)
            j0 = start - 1 - nx
            for m, e in enumerate(expr):
                entries[j0 + m] = e
            zs.append(z)
            self.sizes.append(nums.size)
        p = ca.vertcat(rest, *zs)
        self.np = p.numel()
        out = g(ca.vertcat(t, x, *entries))
        self.t, self.x, self.p = t, x, p
        self.entries = entries  # the graph's inputs after x, signals as expressions of t
        self.ode = out[:nx]
        self.dq = out[nx:nx + 2]
        u = self.u = out[nx + 2]
        du = ca.jtimes(u, ca.vertcat(t, x), ca.vertcat(1, self.ode))
        self.tv = ca.vertcat(ca.fabs(du), ca.fabs(self.ode))  # total variation of u and states
        self.nq = 2 if quad else 0
        self.nxa = nx + self.nq  # the states integrated: loop, then the two integrands
        self.u_fn = engine.Function._from_casadi(ca.Function("u", [ca.vertcat(t, x, p)], [u]))
        #: the factor on an integrated total variation that keeps the peak bound an upper
        #: bound (1 for CVODES' quadratures; the native back end sets its own)
        self.tv_safety = 1.0
        fm = self.u_fn.graph.map(_SUB + 1)
        self._ref_in = np.zeros((_SUB + 1) * (1 + nx + self.np))
        self._ref_out = np.zeros(_SUB + 1)
        self._ref_buf, self._ref_trig = fm.buffer()
        self._ref_buf.set_arg(0, memoryview(self._ref_in))
        self._ref_buf.set_res(0, memoryview(self._ref_out))
        self._ref_fm = fm

    def u_at(self, ts, xs, p) -> np.ndarray:
        """The controller's u at samples ``ts`` (states ``xs``, numbers ``p``), shape (1, T).

        ``p`` is one vector (all samples on one segment) or one column per sample.
        """
        P = p if p.ndim == 2 else np.broadcast_to(p[:, None], (p.size, ts.size))
        return self.u_fn.many(np.vstack([ts[None, :], xs, P]))

    def u_ref(self, ts, xs, p) -> np.ndarray:
        """:meth:`u_at` on the ``_SUB + 1`` points of one refinement (one mapped call)."""
        cols = self._ref_in.reshape(_SUB + 1, -1)
        cols[:, 0] = ts
        cols[:, 1:1 + self.nx] = xs.T
        cols[:, 1 + self.nx:] = p[None, :]
        self._ref_trig()
        return self._ref_out[None, :].copy()

    def numbers(self, fused, cuts) -> np.ndarray:
        """The parameter vectors of the segments between ``cuts``, one row each: the loop's
        numbers, then each signal's segment numbers.

        The graph reads every signal through its segment expression, so the signals' own
        entries of the buffer are unused here (zeros).
        """
        c = np.asarray(cuts, float)
        base = np.array(fused.fn.inbuf[1 + self.nx:], float)
        base[:fused.i_p - 1 - self.nx] = 0.0  # the signal slots: read as expressions of t
        parts = [np.broadcast_to(base, (c.size - 1, base.size))]
        # this run's signals (the design is shared by every loop of the same structure)
        for (_, sig), size in zip(fused.signal_slots(), self.sizes):
            parts.append(_segment_rows(sig, c, size))
        return np.hstack(parts)


def _segment_rows(sig, cuts, size) -> np.ndarray:
    """``sig.segment_numbers`` of each segment between ``cuts``, shape ``(segments, size)``.

    One call where the signal's own class defines ``segment_numbers_many``; a subclass
    that does not (it may have changed ``segment_numbers`` or ``__call__``, which the
    inherited one would not see) is asked segment by segment.
    """
    if "segment_numbers_many" in type(sig).__dict__:
        rows = np.asarray(sig.segment_numbers_many(cuts), float)
    else:
        rows = np.array([np.asarray(sig.segment_numbers(ta, tb), float).ravel()
                         for ta, tb in zip(cuts[:-1], cuts[1:])]).reshape(cuts.size - 1, -1)
    if rows.shape != (cuts.size - 1, size):  # pragma: no cover - the design key holds sizes
        raise Unavailable(f"{signal_name(sig)}(t) changed its number of segment values")
    return rows


def segment_samples(cuts, n_points):
    """Sample times of every segment, end to end, and how many each has: ``(tout, nout)``.

    A segment's samples are its start, the uniform grid strictly inside it and its end
    (so a jump instant is sampled twice: as one segment's end and the next one's start);
    both compiled back ends integrate to these times.

    Examples
    --------
    >>> from adaptivebook.integration.compiled import segment_samples
    >>> tout, nout = segment_samples([0.0, 0.3, 1.0], 5)
    >>> tout.tolist(), nout.tolist()
    ([0.0, 0.25, 0.3, 0.3, 0.5, 0.75, 1.0], [3, 4])
    """
    c = np.asarray(cuts, float)
    grid = np.linspace(c[0], c[-1], n_points)
    dt = (c[-1] - c[0]) / (n_points - 1)
    lo = np.searchsorted(grid, c[:-1] + 1e-12 * dt, side="right")  # first grid point inside
    hi = np.searchsorted(grid, c[1:] - 1e-12 * dt, side="left")  # past the last one inside
    nout = np.maximum(hi - lo, 0) + 2
    start = np.concatenate([[0], np.cumsum(nout)[:-1]])
    seg = np.repeat(np.arange(nout.size), nout)
    at = np.arange(seg.size) - start[seg]  # a sample's place in its segment
    tout = grid[np.clip(lo[seg] + at - 1, 0, grid.size - 1)]
    tout[start] = c[:-1]
    tout[start + nout - 1] = c[1:]
    return tout, nout


def _bounds(s, tv):
    """Upper bounds of ``|s|`` on each sample interval from its ends and total variation."""
    a = np.abs(s)
    return 0.5 * (a[..., :-1] + a[..., 1:] + tv)


def refine_peaks(d, times, states, tvs, pars, okey, opts, peak_rtol, us=None):
    """Re-integrate the sample intervals that can hide a larger |u| or |x_i| (module doc).

    ``us``: u at the samples of each segment, if the integrator gave it.
    """
    nx = d.nx
    # the tracked signals at the samples: u, then the states
    if us is None:
        sizes = [ts.size for ts in times]
        P = np.hstack([np.broadcast_to(p[:, None], (p.size, n)) for p, n in zip(pars, sizes)])
        U = d.u_at(np.concatenate(times), np.hstack([xs[:nx] for xs in states]), P)[0]
        us = np.split(U, np.cumsum(sizes)[:-1])
    vals = [np.vstack([u[None, :], xs[:nx]]) for u, xs in zip(us, states)]
    peak = np.max(np.abs(np.concatenate(vals, axis=1)), axis=1)
    # candidate intervals: (segment, start, length, state at the start)
    cand = []
    for k, (ts, xs, v, tv) in enumerate(zip(times, states, vals, tvs)):
        excess = np.max(_bounds(v, d.tv_safety * tv) / np.maximum(peak[:, None], 1e-300), axis=0)
        for j in np.flatnonzero(excess > 1 + peak_rtol):
            cand.append((excess[j], k, ts[j], ts[j + 1] - ts[j], xs[:, j]))
    cand = [c[1:] for c in sorted(cand, key=lambda c: -c[0])[:_MAX_CAND]]
    extra, nfev = [], {}
    if not cand:
        return extra, nfev
    F = d.pieces(_SUB, okey, opts)
    frac = np.arange(1, _SUB + 1) / _SUB
    for _level in range(_LEVELS):
        found = []
        done = F([(xa, a, h, pars[k], f"the refinement [{a:.9g}, {a + h:.9g}] s")
                  for k, a, h, xa in cand])
        for (k, a, h, xa), (xf, qf, n, _) in zip(cand, done):
            p = pars[k]
            nfev[k] = nfev.get(k, 0) + n
            ts = a + h * frac
            ts1 = np.concatenate([[a], ts])
            x1 = np.hstack([xa[:, None], xf])
            v = np.vstack([d.u_ref(ts1, x1[:nx], p), x1[:nx]])
            extra.append((ts[:-1], xf[:, :-1], k))  # the last point is the next sample
            tv = np.diff(np.hstack([np.zeros((qf.shape[0], 1)), qf]), axis=1)
            found.append((k, ts1, x1, v, tv, h / _SUB))
            peak = np.maximum(peak, np.max(np.abs(v), axis=1))
        cand = []
        for k, ts, xs, v, tv, hs in found:
            excess = np.max(_bounds(v, d.tv_safety * tv) / np.maximum(peak[:, None], 1e-300),
                            axis=0)
            if hs * _SUB < 1e-15 * max(1.0, abs(ts[0])):
                continue  # below the resolution of t
            for j in np.flatnonzero(excess > 1 + peak_rtol):
                cand.append((excess[j], k, ts[j], hs, xs[:, j]))
        if not cand:
            break
        # the most promising intervals first, a bounded number per round
        cand = [c[1:] for c in sorted(cand, key=lambda c: -c[0])[:_MAX_CAND]]
    return extra, nfev


def with_refined(T, XS, SO, extra):
    """The samples ``(T, XS, segment_of)`` with the refined ones of :func:`refine_peaks`.

    A refined sample sits strictly inside its segment and the segments follow each other
    in time, so the union sorted by time alone, stably (``T``'s samples first), is the
    union sorted by (segment, time): a jump instant keeps its two samples in order. A
    refined time that rounded onto its segment's end (steps below the resolution of t)
    falls back to the sort by (segment, time).
    """
    if not extra:
        return T, XS, SO
    te = np.concatenate([e[0] for e in extra])
    xe = np.concatenate([e[1] for e in extra], axis=1)
    ke = np.concatenate([np.broadcast_to(e[2], e[0].shape) for e in extra])
    tt, kk = np.concatenate([T, te]), np.concatenate([SO, ke])
    order = np.argsort(tt, kind="stable")
    if np.any(np.diff(kk[order]) < 0):  # a refined time rounded onto a jump instant
        order = np.lexsort((tt, kk))
    return tt[order], np.concatenate([XS, xe], axis=1)[:, order], kk[order]
