"""The result type every law's dissipation check returns.

:func:`adaptivebook.evaluation.analysis.dissipation` (regulation and, through it, tracking),
:func:`adaptivebook.laws.tracking.dissipation` and
:func:`adaptivebook.laws.mrac.mrac_dissipation` all return a :class:`Dissipation`:
one declared set of fields, read as attributes (``d.relative_margin``) or as
keys (``d["relative_margin"]``); a field this law does not have is an
``AttributeError`` (so ``hasattr`` works) or a ``KeyError``.

Examples
--------
>>> from adaptivebook.core.results import Dissipation
>>> import numpy as np
>>> d = Dissipation.from_D(np.array([1.0, 0.5, 0.5]), np.array([0.0, 0.0, 1e-9]),
...                        dissipated=0.5)
>>> d.margin, d.relative_margin, hasattr(d, "x")
(1e-09, 1e-09, False)
"""

from __future__ import annotations

import control as ct
import numpy as np

FIELDS = {
    "V": "V(t) along the run (the proof's Lyapunov function)",
    "D": "V(t) - V(0) - int_0^t (the proven bound of V'): never increasing when the "
         "inequality holds",
    "V0": "V(0)",
    "margin": "max_{t1 < t2} D(t2) - D(t1): 0 when the inequality holds",
    "relative_margin": "margin / V(0)",
    "dissipated": "int_0^tf of what the proof dissipates (sum k_i s_i^2 or e'Qe)",
    "margin_vs_dissipated": "margin / dissipated: the fair scale when V(0) is dominated by "
                            "the estimation error",
    "claimed": "True when the paper's (or the design's) inequality applies to this loop",
    "why_not": "why it is measured, not claimed (empty when claimed)",
}
"""Each field of a `Dissipation` -> what it means."""


class Dissipation(dict):
    """Result of a dissipation check: attributes and keys (see :data:`FIELDS`)."""

    def __getattr__(self, name):
        try:
            return self[name]
        except KeyError:
            raise AttributeError(
                f"this dissipation result has no field {name!r}; it has "
                f"{', '.join(sorted(self))}") from None

    def __dir__(self):
        return sorted(set(super().__dir__()) | set(self))

    @classmethod
    def from_D(cls, V, D, dissipated: float, **fields) -> Dissipation:
        """The common fields from ``V`` and ``D`` on the samples, plus ``fields``."""
        V, D = np.asarray(V, float), np.asarray(D, float)
        margin = float(np.max(D - np.minimum.accumulate(D))) if D.size else 0.0
        V0 = float(V[0])
        out = cls(V=V, D=D, V0=V0, margin=margin,
                  relative_margin=margin / V0 if V0 > 0 else margin,
                  dissipated=float(dissipated),
                  margin_vs_dissipated=margin / dissipated if dissipated > 0 else margin,
                  claimed=True, why_not="")
        out.update(fields)
        return out


# ----------------------------------------------------------------------------- a run
class SimulationResult(ct.TimeResponseData):
    """What :func:`adaptivebook.simulate` returns for every loop kind: a python-control
    ``TimeResponseData`` (``time``, ``outputs``, ``states``, ``to_pandas()`` ...) with the
    run's record declared below.

    Attributes
    ----------
    loop : control.InterconnectedSystem
        The loop that ran.
    sim_params, params : dict
        The params overrides given, and every param in effect.
    quadratures : dict or None
        The law's dissipation integrals along the run, by the law's names
        (``Law.quadratures``), integrated with the states.
    segments, segment_of, breakpoints : list, ndarray, list
        One dict per solver segment, each sample's segment, the restart instants.
    nfev : int
        Right-hand-side calls.
    rtol, atol, method : float, float, str
        What ran.
    backend, backend_reason : str, str
        ``"sundials"`` or ``"scipy"``, and why.
    path, path_why : str, str
        ``"fused"`` (one graph), ``"routed"`` (your plant, the law's graphs) or
        ``"generic"`` (python-control's dynamics), and why not fused.
    wall_time : float
        Seconds.
    """

    loop = sim_params = quadratures = None
    segments: list = []
    segment_of = None
    breakpoints: list = []
    nfev = 0
    rtol = atol = None
    method = backend = backend_reason = path = path_why = None
    wall_time = float("nan")
    #: the story plot (:func:`adaptivebook.evaluation.analysis.story_plot`, set when that
    #: module is imported: it reads the law, which sits above this floor)
    story_plotter = None

    @property
    def fused(self) -> bool:
        """Whether the whole loop ran as one expression graph."""
        return self.path == "fused"

    fast = fused  # 0.2's name (MRAC)

    def plot_signals(self, *args, **kwargs):
        """python-control's plot of every signal (``TimeResponseData.plot``: one linear
        panel per output).

        Examples
        --------
        >>> import matplotlib
        >>> matplotlib.use("Agg")
        >>> import adaptivebook as ab
        >>> res = ab.simulate(ab.paper.section5_loops()["AC"], tf=0.5, x0=ab.paper.X0)
        >>> type(res.plot_signals()).__name__
        'ControlPlot'
        """
        return ct.TimeResponseData.plot(self, *args, **kwargs)

    def plot(self, axes=None, title: bool = True):
        r"""The run's story: the law's error on a log axis with the :math:`e^{-\lambda t}`
        envelope it claims, ``u``, the estimates, and ``xi`` / ``mu`` where the law has them.

        The law of the run says which signals are its error (``error_signals``: the
        plant's states in regulation, ``e`` in tracking, :math:`e = x - x_m` in MRAC) and
        which rate it claims (``rate``; the envelope :math:`N e^{-\lambda t}` with
        :math:`N = \sup_t |x(t)| e^{\lambda t}` is drawn only when it claims one).
        Panels: :math:`|x|` or :math:`|e|` (log), ``u``, the law's estimates (its states:
        ``theta_hat``, ``rho_hat``, MRAC's gains), and a last panel with ``xi`` and ``mu``
        (log) when the run has them. ``plot_signals`` keeps python-control's plot of every output.

        Parameters
        ----------
        axes : sequence of matplotlib Axes, optional
            As many as the panels (3 or 4); new ones in one figure otherwise.
        title : bool
            Put the law's name and the run's horizon above the first panel.

        Returns
        -------
        list of matplotlib Axes

        Examples
        --------
        >>> import matplotlib
        >>> matplotlib.use("Agg")
        >>> import adaptivebook as ab
        >>> res = ab.simulate(ab.paper.section5_loops()["Theorem2"], tf=2.0, x0=ab.paper.X0)
        >>> axes = res.plot()
        >>> len(axes), axes[0].get_yscale(), axes[0].get_legend_handles_labels()[1][1]
        (4, 'log', 'N e^(-0.6 t)')
        """
        plotter = SimulationResult.story_plotter  # set by adaptivebook.evaluation.analysis
        if plotter is None:  # pragma: no cover - the package imports the analysis
            raise RuntimeError("import adaptivebook first: the story plot lives in "
                               "adaptivebook.evaluation.analysis")
        return plotter(self, axes, title)


# ----------------------------------------------------------------------------- measuring
def signal(res, name: str) -> np.ndarray:
    """One output (or state) of a response by its label.

    Examples
    --------
    >>> from adaptivebook.core.results import signal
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


def cumulative_integral(y, t, segment_of=None):
    r""":math:`\int_0^t y` on the samples: composite Simpson inside each segment, 4th order.

    The integrand may jump between segments (:math:`b(t)` does), so Simpson's rule
    never straddles a segment boundary. Samples closer than 1e-9 of their
    segment to the previous one are merged first (Simpson's weights blow up on
    such pairs).

    Examples
    --------
    >>> import numpy as np
    >>> from adaptivebook.core.results import cumulative_integral
    >>> t = np.linspace(0.0, 1.0, 11)
    >>> round(float(cumulative_integral(t**2, t)[-1]), 12)
    0.333333333333
    """
    from scipy.integrate import cumulative_simpson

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


def inside_segments(t, segment_of, segments):
    """Sample times nudged into the interior of their segment (for jump signals).

    Examples
    --------
    >>> import numpy as np
    >>> from adaptivebook.core.results import inside_segments
    >>> segs = [{"t0": 0.0, "t1": 1.0}, {"t0": 1.0, "t1": 2.0}]
    >>> inside_segments(np.array([1.0, 1.0]), np.array([0, 1]), segs)[1] > 1.0
    np.True_
    """
    if segment_of is None or not segments:
        return t
    t0 = np.array([s["t0"] for s in segments])[segment_of]
    t1 = np.array([s["t1"] for s in segments])[segment_of]
    eta = 1e-9 * (t1 - t0)
    return np.clip(t, t0 + eta, t1 - eta)
