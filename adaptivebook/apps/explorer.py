"""A live explorer of the wing-rock loops: sliders that re-simulate and redraw.

One concept: vary the constants of Theorem 1 or 2 on the Section V plant and
see at once what the run does and which of the theorem's assumptions and
guarantees hold.

:func:`run` simulates one setting (the default back end: about 0.05 s) and
:func:`assess` labels it: Assumption 1 (``delta`` covers the radius of
:math:`\\theta(t)`), Assumption 2 (Theorem 1: the controller's sign is that of
:math:`b`), and the guarantees measured on the run (sup of the scaled errors
against :math:`\\sqrt{2V(0)}` for Theorem 1, the dissipation inequality on the
scale of what the run dissipates, a fitted rate of at least :math:`\\lambda`).
:func:`draw` plots it; :func:`explore` puts sliders for ``lam``, ``delta``,
``Gamma``, ``k``, the :math:`\\theta(t)` amplitude and the sign of :math:`b`
in front of it when ipywidgets is installed (``pip install adaptivebook[lab]``)
and a front end can show them, and otherwise draws the static figure of the
starting constants (under nbval, papermill and on the docs site).

Examples
--------
>>> from adaptivebook.apps import explorer
>>> case = explorer.run("theorem2", lam=0.6, delta=0.6, gamma=1e-3, k=1.0, theta_rel=0.02,
...                     b_sign=+1, tf=4.0)
>>> for line in explorer.assess(case)[:2]:
...     print(line)
Assumption 1 holds: radius of theta(t) 0.5335 <= delta 0.6
Assumption 3 holds: b(t) has one sign (+), unknown to the controller
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field

import numpy as np

__all__ = ["Case", "run", "assess", "draw", "explore", "widgets_available", "DEFAULTS"]

DEFAULTS = dict(lam=0.6, delta=0.6, gamma=1e-3, k=1.0, theta_rel=0.02, b_sign=-1, tf=10.0)
"""The starting constants: Section V of the paper."""
X0 = (-1.0, 2.5)
KINDS = ("theorem1", "theorem2")
#: the registry's label of each kind the explorer offers (its knowledge of the law: the entry)
LABELS = dict(zip(KINDS, ("Theorem1", "Theorem2")))


@dataclass
class Case:
    """One simulated setting: the constants, the run (or why there is none), the time it took."""

    kind: str
    """One of `KINDS`."""
    constants: dict
    """The constants of this setting (the sliders' values)."""
    known_direction: bool = True
    """Theorem 1's known direction and rho_hat (from the registry), else Theorem 2's Nussbaum."""
    title: str = ""
    """The law's title (from the registry)."""
    res: object = None
    """The simulation result, or ``None`` when there is no run."""
    error: str = ""
    """Why there is no run (empty when there is one)."""
    radius: float = float("nan")
    """The radius of theta(t) about its nominal value (Assumption 1 compares it with delta)."""
    seconds: float = 0.0
    """Seconds the simulation took."""
    extra: dict = field(default_factory=dict)
    """More keyword arguments given to ``simulate``."""


def run(kind: str, lam: float, delta: float, gamma: float, k: float, theta_rel: float,
        b_sign: int, tf: float = 10.0, x0=X0) -> Case:
    """Simulate Theorem 1 or 2 on the wing rock with these constants.

    ``b_sign`` flips the plant's :math:`b(t)`; Theorem 1's controller keeps the
    paper's declared direction (negative), so with ``b_sign = +1`` Assumption 2
    is broken: the loop is built without the check and its failure is reported.

    Examples
    --------
    >>> from adaptivebook.apps.explorer import run
    >>> c = run("theorem1", 0.6, 0.6, 1e-3, 1.0, 0.02, -1, tf=3.0)
    >>> c.error, float(c.res.time[-1])
    ('', 3.0)
    """
    import adaptivebook as ab

    if kind not in KINDS:
        raise ValueError(f"kind = {kind!r}: expected one of {KINDS}")
    t0 = time.perf_counter()
    const = dict(lam=float(lam), delta=float(delta), gamma=float(gamma), k=float(k),
                 theta_rel=float(theta_rel), b_sign=int(np.sign(b_sign) or -1), tf=float(tf))
    wing = ab.wingrock_system()
    theta = ab.Switching(ab.paper.THETA_NOMINAL, relative=const["theta_rel"], omega=3.0)
    b = ab.wingrock_b(offset=2.0 * const["b_sign"], amplitude=0.2 * const["b_sign"])
    from ..laws.registry import get

    entry = get(LABELS[kind])
    case = Case(kind, const, known_direction=entry.known_direction, title=entry.title,
                radius=float(theta.radius()))
    kw = dict(lam=const["lam"], delta=const["delta"], k=[const["k"]] * 2, Gamma=const["gamma"],
              eps_psi=ab.paper.EPS_PSI)
    if entry.known_direction:
        ctrl = ab.theorem1_controller(wing, rho_hat0=-0.3, **kw)
    else:
        ctrl = ab.theorem2_controller(wing, **kw)
    plant = wing.plant(theta=theta, b=b, name="plant")
    wrong_sign = entry.known_direction and const["b_sign"] > 0
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the labels say what the warnings would
        loop = ab.closed_loop(plant, ctrl, check_assumptions=not wrong_sign)
        # the wrong-sign loop of Theorem 1 escapes within a fraction of a second: a short, cheap try
        extra = dict(tf=min(const["tf"], 1.0), max_rhs_per_segment=2000) if wrong_sign else dict(
            tf=const["tf"])
        try:
            case.res = ab.simulate(loop, x0=list(x0), **extra)
        except Exception as err:  # a run that fails is shown, not raised
            case.error = f"{type(err).__name__}: {str(err).splitlines()[0][:160]}"
    case.seconds = time.perf_counter() - t0
    return case


def assess(case: Case) -> list[str]:
    """The assumption and guarantee labels of one case, one line each.

    Examples
    --------
    >>> from adaptivebook.apps.explorer import run, assess
    >>> print("\\n".join(assess(run("theorem1", 0.6, 0.4, 1e-3, 1.0, 0.02, -1, tf=3.0))))
    ... # doctest: +ELLIPSIS
    Assumption 1 is broken: radius of theta(t) 0.5335 > delta 0.4
    Assumption 2 holds: the controller's sign of b (negative) is the plant's
    Theorem 1 does not apply: the measurements below are not guaranteed
    ...
    """
    import adaptivebook as ab

    from . import lab

    c = case.constants
    a1 = case.radius <= c["delta"]
    out = [f"Assumption 1 {'holds' if a1 else 'is broken'}: radius of theta(t) "
           f"{case.radius:.4f} {'<=' if a1 else '>'} delta {c['delta']:g}"]
    a2 = True
    if case.known_direction:
        a2 = c["b_sign"] < 0
        out.append("Assumption 2 holds: the controller's sign of b (negative) is the plant's" if a2
                   else "Assumption 2 is broken: the controller assumes b < 0, the plant has b > 0")
    else:
        out.append(f"Assumption 3 holds: b(t) has one sign ({'+' if c['b_sign'] > 0 else '-'}), "
                   "unknown to the controller")
    theorem = case.title
    applies = a1 and a2
    out.append(f"{theorem} applies: its guarantees are checked on the run" if applies else
               f"{theorem} does not apply: the measurements below are not guaranteed")
    if case.res is None:
        out.append(f"the run failed: {case.error}")
        return out
    res = case.res
    verdict = (lambda ok: ("holds" if ok else "FAILS")) if applies else (
        lambda ok: ("yes" if ok else "no") + " (measured)")
    if case.known_direction:
        s = np.sqrt(sum(np.asarray(ab.analysis.signal(res, f"s{i}"), float) ** 2 for i in (1, 2)))
        d = ab.analysis.dissipation(res)
        bound = float(np.sqrt(2 * d.V0))
        out.append(f"sup |s| <= sqrt(2 V(0)): {verdict(s.max() <= bound * (1 + 1e-9))} "
                   f"({s.max():.3g} vs {bound:.3g})")
    else:
        d = ab.analysis.dissipation(res)
    lim = lab.dissipation_limit(d)
    out.append(f"dissipation inequality: {verdict(d.margin <= lim)} (margin "
               f"{d.margin_vs_dissipated:.1e} of int sum k s^2)")
    rate = float(ab.analysis.decay_rate(res))
    out.append(f"fitted rate >= lambda: {verdict(rate >= c['lam'])} ({rate:.2f} vs {c['lam']:g})")
    xi = not case.known_direction and float(np.max(ab.analysis.signal(res, "xi")))
    if xi:
        flip = "flipped" if xi > np.pi else "kept its sign"
        out.append(f"xi(tf) = {xi:.3g}: the Nussbaum gain {flip}")
    out.append(f"|x(tf)| = {float(ab.analysis.state_norm(res)[-1]):.1e}; simulated in "
               f"{case.seconds:.2f} s on {getattr(res, 'backend', '?')}")
    return out


def draw(case: Case, fig=None):
    """Plot one case: |x(t)| with :math:`N e^{-\\lambda t}`, u(t), an adaptive state, the labels.

    Examples
    --------
    >>> import matplotlib
    >>> matplotlib.use("Agg")
    >>> from adaptivebook.apps.explorer import run, draw
    >>> fig = draw(run("theorem2", 0.6, 0.6, 1e-3, 1.0, 0.02, -1, tf=2.0))
    >>> len(fig.axes)
    3
    """
    import matplotlib.pyplot as plt

    import adaptivebook as ab

    if fig is None:
        fig = plt.figure(figsize=(11, 5.6))
    fig.clear()
    ax = fig.subplots(1, 3)
    c = case.constants
    lines = assess(case)
    if case.res is not None:
        res = case.res
        t = np.asarray(res.time, float)
        xn = ab.analysis.state_norm(res)
        ax[0].semilogy(t, xn, lw=2, label="|x(t)|")
        env = float(ab.analysis.envelope(res))
        ax[0].semilogy(t, env * np.exp(-c["lam"] * t), "k--", lw=1.5, label=r"$N e^{-\lambda t}$")
        ax[0].set(ylim=(max(1e-14, float(np.min(xn[xn > 0])) / 10) if np.any(xn > 0) else 1e-14,
                        10 * max(env, float(xn.max()))))
        ax[0].legend(loc="lower left", fontsize="small")  # |x| falls from the upper left
        ax[1].plot(t, ab.analysis.signal(res, "u"), lw=2)
        ax[1].set_yscale("symlog", linthresh=1.0)  # the spike of a flip and the tail both show
        ax[1].set(xlim=(0, min(3.0, c["tf"])))
        if case.known_direction:
            ax[2].plot(t, ab.analysis.signal(res, "rho_hat"), lw=2, label=r"$\hat\rho$")
        else:
            ax[2].plot(t, ab.analysis.signal(res, "xi"), lw=2, label=r"$\xi$")
            ax[2].axhline(np.pi, color="k", ls=":", lw=1.2, label=r"$\pi$")
        ax[2].legend(loc="best", fontsize="small")
    else:
        for a in ax:
            a.text(0.5, 0.5, "no run:\n" + case.error[:60], ha="center", va="center",
                   transform=a.transAxes, fontsize="small", wrap=True)
    last = "rho_hat(t)" if case.known_direction else "xi(t), Nussbaum argument"
    for a, title in zip(ax, ["|x(t)|", "u(t), first 3 s (symlog)", last]):
        a.set(xlabel="t [s]", title=title)
    theorem = case.title
    fig.suptitle(f"{theorem}: lambda {c['lam']:g}, delta {c['delta']:g}, Gamma {c['gamma']:.2g}, "
                 f"k {c['k']:g}, theta amplitude {c['theta_rel']:g}, b "
                 f"{'> 0' if c['b_sign'] > 0 else '< 0'}", fontsize="medium")
    fig.text(0.01, 0.01, "\n".join(lines), fontsize="x-small", family="monospace", va="bottom")
    # fixed margins (tight_layout would cost a tenth of a second per redraw)
    fig.subplots_adjust(left=0.07, right=0.98, top=0.86, wspace=0.3,
                        bottom=0.12 + 0.04 * len(lines))
    return fig


def widgets_available() -> bool:
    """Whether live sliders can be shown: ipywidgets installed and not switched off.

    ``ADAPTIVEBOOK_STATIC=1`` switches them off (the test suite and papermill runs set it).

    Examples
    --------
    >>> import os
    >>> from adaptivebook.apps.explorer import widgets_available
    >>> os.environ["ADAPTIVEBOOK_STATIC"] = "1"; widgets_available()
    False
    >>> del os.environ["ADAPTIVEBOOK_STATIC"]
    """
    if os.environ.get("ADAPTIVEBOOK_STATIC", "") not in ("", "0"):
        return False
    try:
        import ipywidgets  # noqa: F401
    except ImportError:
        return False
    return True


def explore(kind: str = "theorem1", **start):
    """Sliders for lambda, delta, Gamma, k, the theta amplitude, the sign of b (or a static figure).

    ``start`` overrides :data:`DEFAULTS` (``tf`` too). With ipywidgets (the
    ``[lab]`` extra) returns the widget box, and every change re-simulates and
    redraws (the time it took is printed under the figure); without it, draws
    the figure of the starting constants and returns it.
    """
    import matplotlib.pyplot as plt

    const = dict(DEFAULTS) | start
    if not widgets_available():
        fig = draw(run(kind, **const))
        plt.show()
        return fig
    import ipywidgets as w
    from IPython.display import display

    style = {"description_width": "9em"}
    layout = w.Layout(width="28em")
    controls = dict(
        lam=w.FloatSlider(value=const["lam"], min=0.05, max=2.0, step=0.05, description="lambda",
                          style=style, layout=layout, continuous_update=False),
        delta=w.FloatSlider(value=const["delta"], min=0.05, max=1.5, step=0.05,
                            description="delta", style=style, layout=layout,
                            continuous_update=False),
        gamma=w.FloatLogSlider(value=const["gamma"], base=10, min=-6, max=1, step=0.25,
                               description="Gamma", style=style, layout=layout,
                               continuous_update=False),
        k=w.FloatSlider(value=const["k"], min=0.1, max=5.0, step=0.1, description="k (both)",
                        style=style, layout=layout, continuous_update=False),
        theta_rel=w.FloatSlider(value=const["theta_rel"], min=0.0, max=0.05, step=0.0025,
                                readout_format=".4f", description="theta amplitude",
                                style=style, layout=layout, continuous_update=False),
        b_sign=w.ToggleButtons(options=[("b < 0", -1), ("b > 0", 1)], value=const["b_sign"],
                               description="sign of b", style=style),
    )
    out = w.Output()
    timing = w.HTML()
    fig = plt.figure(figsize=(11, 5.6))
    plt.close(fig)  # drawn into the Output below, not by the inline backend

    def redraw(*_):
        t0 = time.perf_counter()
        values = {name: ctl.value for name, ctl in controls.items()}
        case = run(kind, tf=const["tf"], **values)
        draw(case, fig)
        with out:
            out.clear_output(wait=True)
            display(fig)
        timing.value = (f"<small>simulated in {case.seconds:.2f} s, redrawn in "
                        f"{time.perf_counter() - t0:.2f} s</small>")

    for ctl in controls.values():
        ctl.observe(redraw, names="value")
    redraw()
    box = w.VBox([w.HBox([w.VBox(list(controls.values())[:3]),
                          w.VBox(list(controls.values())[3:])]), timing, out])
    display(box)
    return box
