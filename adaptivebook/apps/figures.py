"""The five figures of Section V, regenerated from simulations.

The paper's figure files are missing from its source; these builders
re-create Figs. 1-5 from :func:`adaptivebook.sim.simulator` results of the three
controllers (keys ``"AC"``, ``"Theorem1"``, ``"Theorem2"``).
"""

from __future__ import annotations

import matplotlib

matplotlib.use(matplotlib.get_backend())  # never force a GUI backend
import matplotlib.pyplot as plt  # noqa: E402

from ..evaluation.analysis import signal  # noqa: E402
from ..laws.base import law_of  # noqa: E402
from ..model.systems import plant_signals  # noqa: E402
from ..sim.simulator import loop_parts  # noqa: E402

__all__ = ["section5_figures", "save_figure", "style", "relation", "palette_png", "PROJECTOR",
           "PALETTE_COLORS", "LABELS", "STYLE", "SVG_HASHSALT"]

SVG_HASHSALT = "adaptivebook"
"""Fixed salt of matplotlib's SVG ids (clip paths, glyphs): the same figure gives the same bytes."""

LABELS = {"AC": "Controller 1 (AC, $\\lambda=0$)", "Theorem1": "Controller 2 (Theorem 1)",
          "Theorem2": "Controller 3 (Theorem 2)"}
"""Legend label of each controller of Section V, in the paper's numbering."""
STYLE = {"AC": dict(color="tab:gray", ls="--"), "Theorem1": dict(color="tab:blue"),
         "Theorem2": dict(color="tab:red", ls="-.")}
"""Line style (matplotlib keywords) of each controller of Section V."""


PROJECTOR = {
    "figure.dpi": 110, "savefig.dpi": 110,
    "font.size": 14, "axes.titlesize": 14, "axes.labelsize": 14, "figure.titlesize": 15,
    "xtick.labelsize": 14, "ytick.labelsize": 14, "legend.fontsize": 14,
    "legend.title_fontsize": 14, "lines.linewidth": 2.0, "axes.grid": True, "grid.alpha": 0.3,
    # legends: placed where they cover the fewest points, opaque enough to read over a curve
    "legend.loc": "best", "legend.framealpha": 0.85,
}
"""The rcParams of :func:`style` ``"projector"``: legible from the back of a lecture room."""
#: rcParams of :func:`style` ``"paper"``: matplotlib's defaults (for reading on a screen)
_STYLES = {"projector": PROJECTOR, "paper": {}}


def style(name: str = "projector") -> None:
    """Set matplotlib's rcParams for a notebook's figures (the values: :data:`PROJECTOR`).

    In a notebook the projector style also stores each figure as a palette PNG
    (:func:`palette_png`: the same picture, about a third of the bytes).

    ``"projector"`` (the notebooks' default): 110 dpi, 14 pt text everywhere
    (titles, labels, ticks, legends), 2 pt lines, a light grid, legends placed
    where they cover the fewest data points. ``"paper"``: matplotlib's
    defaults. The figure sizes in the notebooks are chosen for the projector
    style (about 1100 px wide for a full-width figure).

    Parameters
    ----------
    name : {"projector", "paper"}
        The style.

    Raises
    ------
    ValueError
        If ``name`` is not one of the styles.

    Examples
    --------
    >>> from adaptivebook.apps.figures import style
    >>> import matplotlib
    >>> with matplotlib.rc_context():
    ...     style("projector")
    ...     (matplotlib.rcParams["figure.dpi"], matplotlib.rcParams["font.size"])
    (110.0, 14.0)
    """
    if name not in _STYLES:
        raise ValueError(f"style name={name!r} is not one of {sorted(_STYLES)}")
    if name == "paper":
        matplotlib.rcdefaults()
    else:
        matplotlib.rcParams.update(_STYLES[name])
    _notebook_png(palette=name == "projector")


PALETTE_COLORS = 128
"""Colours of the palette PNGs a notebook stores (the same picture as RGBA, ~3x fewer bytes)."""


def _with_state(results: dict, state: str) -> dict:
    """The runs whose controller's law has the state ``state`` (e.g. ``rho_hat``, ``xi``)."""
    return {k: r for k, r in results.items() if state in law_of(r.loop.controller).states}


def palette_png(fig, colors: int = PALETTE_COLORS) -> bytes:
    """``fig`` as a PNG with a palette of ``colors`` colours (no dithering), at its own dpi.

    Line plots have few distinct colours (the lines, their anti-aliased edges,
    text, grid), so the picture is unchanged to the eye while the file is about
    three times smaller than matplotlib's RGBA PNG: the notebooks stay light
    for a classroom copy of the site even with 110 dpi figures.

    Examples
    --------
    >>> from adaptivebook.apps.figures import palette_png
    >>> import matplotlib.pyplot as plt
    >>> fig, ax = plt.subplots(figsize=(4, 3), dpi=110)
    >>> _ = ax.plot([0, 1], [1, 0])
    >>> data = palette_png(fig)
    >>> data[:8] == b"\\x89PNG\\r\\n\\x1a\\n", len(data) < 30_000
    (True, True)
    >>> plt.close(fig)
    """
    import io

    from PIL import Image

    if not 2 <= int(colors) <= 256:
        raise ValueError(f"colors={colors} must be between 2 and 256 (a PNG palette)")
    raw = io.BytesIO()
    fig.savefig(raw, format="png", dpi=fig.dpi, bbox_inches="tight",
                facecolor=fig.get_facecolor())
    image = Image.open(io.BytesIO(raw.getvalue())).convert("RGB")
    out = io.BytesIO()
    image.quantize(colors=int(colors), dither=Image.Dither.NONE).save(out, format="png",
                                                                       optimize=True)
    return out.getvalue()


def _notebook_png(palette: bool) -> None:
    """In IPython, show figures as palette PNGs (projector style) or as matplotlib's (paper)."""
    try:
        from IPython import get_ipython
    except ImportError:
        return
    ip = get_ipython()
    if ip is None or not hasattr(ip, "display_formatter"):
        return
    from matplotlib.figure import Figure

    png = ip.display_formatter.formatters["image/png"]
    if palette:
        png.for_type(Figure, palette_png)
    else:
        png.pop(Figure, None)
        try:  # put back the inline backend's own formatter
            from matplotlib_inline.backend_inline import configure_inline_support

            configure_inline_support(ip, "inline")
        except Exception:  # noqa: BLE001 - best effort outside the inline backend
            pass


def relation(a: float, b: float, tol: float = 0.0) -> str:
    """The comparison sign that is true between ``a`` and ``b``: ``"<="`` or ``">"``.

    For printed lines such as ``f"rate {r:.2f} {relation(LAM, r)} ..."``: a
    notebook never prints a literal ``"<="`` that the numbers contradict.
    ``tol`` is a relative tolerance: ``a <= b * (1 + tol)`` counts as ``"<="``
    (for ``b >= 0``). NaN compares as ``"?"`` (neither is true).

    Examples
    --------
    >>> from adaptivebook.apps.figures import relation
    >>> relation(0.5335, 0.6), relation(0.5335, 0.4), relation(1.0, float("nan"))
    ('<=', '>', '?')
    """
    a, b = float(a), float(b)
    if a != a or b != b:
        return "?"
    return "<=" if a <= b + tol * abs(b) else ">"


def save_figure(fig, path, dpi: int = 110) -> None:
    """Save ``fig`` deterministically: the same figure gives the same bytes on every run.

    SVG: no ``dc:date`` stamp (``metadata={"Date": None}``) and a fixed
    ``svg.hashsalt`` (matplotlib otherwise draws random clip-path ids). PNG:
    no software stamp. The file is written under a temporary name next to
    ``path`` and renamed into place, so it is never seen half-written.

    Examples
    --------
    >>> import matplotlib.pyplot as plt
    >>> from adaptivebook.apps.figures import save_figure
    >>> import tempfile, pathlib
    >>> fig, ax = plt.subplots()
    >>> _ = ax.plot([0, 1], [1, 0])
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> save_figure(fig, d / "a.svg"); save_figure(fig, d / "b.svg")
    >>> (d / "a.svg").read_bytes() == (d / "b.svg").read_bytes()
    True
    >>> plt.close(fig)
    """
    import os
    from pathlib import Path

    path = Path(path)
    ext = path.suffix.lstrip(".").lower()
    meta = {"Date": None} if ext == "svg" else ({"Software": None} if ext == "png" else None)
    tmp = path.with_name(f".{path.name}.part-{os.getpid()}")
    try:
        with matplotlib.rc_context({"svg.hashsalt": SVG_HASHSALT}):
            fig.savefig(tmp, dpi=dpi, format=ext, metadata=meta)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _each(results, ax, name):
    for key, res in results.items():
        if name in res.output_labels or any(s.endswith("_" + name) for s in res.state_labels):
            ax.plot(res.time, signal(res, name), label=LABELS.get(key, key), **STYLE.get(key, {}))


def section5_figures(results: dict) -> dict:
    """Figs. 1-5 of Section V as matplotlib figures, keyed by file stem.

    ``fig1_states`` (x1, x2), ``fig2_input`` (u), ``fig3_estimates``
    (theta_hat_1, theta_hat_2), ``fig4_rho_xi_N`` (rho_hat; xi; N(xi)),
    ``fig5_parameters`` (theta_1(t), theta_2(t), b(t)).

    Examples
    --------
    >>> from adaptivebook.apps.figures import section5_figures
    >>> import adaptivebook as ab
    >>> loops = ab.paper.section5_loops()
    >>> res = {k: ab.simulate(l, tf=0.5, x0=ab.paper.X0) for k, l in loops.items()}
    >>> sorted(section5_figures(res))[:2]
    ['fig1_states', 'fig2_input']
    """
    figs = {}
    fig, axs = plt.subplots(2, 1, sharex=True, figsize=(10, 7))
    labels = ["$x_1$ (roll angle, rad)", "$x_2$ (roll rate, rad/s)"]
    for ax, name, lab in zip(axs, ["x1", "x2"], labels):
        _each(results, ax, name)
        ax.set_ylabel(lab)
        ax.grid(alpha=0.3)
    axs[0].legend()
    axs[0].set_title("Fig. 1: states under the three controllers")
    axs[-1].set_xlabel("t (s)")
    figs["fig1_states"] = fig

    fig, ax = plt.subplots(figsize=(10, 4.4))
    _each(results, ax, "u")
    ax.set_ylabel("$u$")
    ax.set_xlabel("t (s)")
    ax.grid(alpha=0.3)
    ax.legend()
    ax.set_title("Fig. 2: control input")
    figs["fig2_input"] = fig

    fig, axs = plt.subplots(2, 1, sharex=True, figsize=(10, 7))
    for j, ax in enumerate(axs):
        _each(results, ax, f"theta_hat{j + 1}")
        ax.set_ylabel(f"$\\hat\\theta_{j + 1}$")
        ax.grid(alpha=0.3)
    axs[0].legend()
    axs[0].set_title("Fig. 3: parameter estimates")
    axs[-1].set_xlabel("t (s)")
    figs["fig3_estimates"] = fig

    fig, axs = plt.subplots(3, 1, sharex=True, figsize=(10, 9))
    # each panel shows the runs whose law has the state (asked of the law, not its label)
    _each(_with_state(results, "rho_hat"), axs[0], "rho_hat")
    axs[0].set_ylabel("$\\hat\\rho$")
    axs[0].legend()
    _each(_with_state(results, "xi"), axs[1], "xi")
    axs[1].set_ylabel("$\\xi$")
    _each(_with_state(results, "xi"), axs[2], "N")
    axs[2].set_ylabel("$\\mathcal{N}(\\xi)$")
    for ax in axs:
        ax.grid(alpha=0.3)
    axs[0].set_title("Fig. 4: $\\hat\\rho$ (Controllers 1-2), $\\xi$ and "
                     "$\\mathcal{N}(\\xi)$ (Controller 3)")
    axs[-1].set_xlabel("t (s)")
    figs["fig4_rho_xi_N"] = fig

    any_res = next(iter(results.values()))
    plant, _ = loop_parts(any_res.loop)
    sig = plant_signals(plant)
    tf = float(any_res.time[-1])
    tt = sig["theta"].sample_grid(0.0, tf, 4001)
    th = sig["theta"].values(tt)
    bb = sig["b"].values(tt)[0]
    fig, axs = plt.subplots(3, 1, sharex=True, figsize=(10, 9))
    for ax, y, lab in zip(axs, [th[0], th[1], bb], ["$\\theta_1(t)$", "$\\theta_2(t)$", "$b(t)$"]):
        ax.plot(tt, y, color="k", lw=1)
        ax.set_ylabel(lab)
        ax.grid(alpha=0.3)
    axs[0].set_title("Fig. 5: the time-varying parameters (unknown to the controllers)")
    axs[-1].set_xlabel("t (s)")
    figs["fig5_parameters"] = fig
    for f in figs.values():
        f.tight_layout()
    return figs
