"""``adaptivebook reproduce``: regenerate Section V (Figs. 1-5, a table, summary.json)."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

__all__ = ["main", "reproduce"]


def reproduce(out: str | Path = "reproduce", tf: float | None = None, quiet: bool = False) -> dict:
    """Simulate the three Section V controllers with the paper's settings and write the results.

    Writes ``fig1_states``, ``fig2_input``, ``fig3_estimates``,
    ``fig4_rho_xi_N``, ``fig5_parameters`` (PNG and SVG) and ``summary.json``
    to ``out``; returns the summary dict.

    Examples
    --------
    >>> import tempfile
    >>> summary = reproduce(tempfile.mkdtemp(), tf=1.0, quiet=True)
    >>> sorted(summary)
    ['AC', 'Theorem1', 'Theorem2']
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from . import analysis, paper
    from .figures import section5_figures
    from .simulate import simulate

    tf = paper.TF if tf is None else float(tf)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)

    def say(msg, end="\n"):
        if not quiet:
            print(msg, end=end, file=sys.stderr, flush=True)

    say(f"Section V, wing rock, horizon {tf:g} s (epsilon_psi = {paper.EPS_PSI:g}, "
        f"gamma_rho = {paper.GAMMA_RHO:g}: not stated in the paper)")
    t0 = time.perf_counter()
    loops = paper.section5_loops()
    say(f"  designs derived and compiled in {time.perf_counter() - t0:.2f} s")
    results, summary = {}, {}
    for i, (key, loop) in enumerate(loops.items(), start=1):
        say(f"[{i}/{len(loops)}] {key}")
        results[key] = res = simulate(loop, tf=tf, x0=paper.X0, progress=not quiet)
        summary[key] = analysis.summary(res)
        say(f"      {res.nfev} right-hand-side calls, {res.wall_time:.2f} s")
    figs = section5_figures(results)
    for stem, fig in figs.items():
        for ext in ("png", "svg"):
            fig.savefig(out / f"{stem}.{ext}", dpi=110)
        plt.close(fig)
    keep = ["state_norm", "max_abs_u", "theta_hat_final", "rho_hat_final", "xi_final", "xi_min",
            "dissipation_margin", "decay_rate", "envelope", "max_abs_theta_hat"]
    summary = {k: {f: v[f] for f in keep if f in v} for k, v in summary.items()}
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    if not quiet:
        print(format_table(summary))
        print(f"\nwrote {len(figs)} figures (PNG, SVG) and summary.json to {out}/")
    return summary


def format_table(summary: dict) -> str:
    """A plain-text table of the figures of merit."""
    times = list(next(iter(summary.values()))["state_norm"])
    head = ["controller"] + [f"|x({t})|" for t in times] + ["max|u|", "decay rate", "margin",
                                                            "rho_hat/xi (final)"]
    rows = []
    for key, s in summary.items():
        last = s.get("rho_hat_final", s.get("xi_final"))
        rows.append([key] + [f"{s['state_norm'][t]:.3e}" for t in times]
                    + [f"{s['max_abs_u']:.4g}", f"{s['decay_rate']:.3f}",
                       f"{s['dissipation_margin']:.1e}", f"{last:.4f}"])
    widths = [max(len(r[i]) for r in [head] + rows) for i in range(len(head))]
    line = lambda r: "  ".join(c.rjust(w) for c, w in zip(r, widths))  # noqa: E731
    return "\n".join([line(head), line(["-" * w for w in widths])] + [line(r) for r in rows])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="adaptivebook", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    rep = sub.add_parser("reproduce", help="regenerate Section V: figures, table, summary.json")
    rep.add_argument("--out", default="reproduce", help="output directory (default: reproduce)")
    rep.add_argument("--tf", type=float, default=None, help="horizon in s (default: 10)")
    rep.add_argument("--quiet", action="store_true", help="no progress or table")
    from . import studies

    studies.add_parser(sub)  # adaptivebook study (issue 10)
    from . import exercises

    exercises.add_parser(sub)  # adaptivebook exercises --student DIR (issue 8)
    args = parser.parse_args(argv)
    if args.command == "study":
        return studies.run(args)
    if args.command == "exercises":
        return exercises.run(args)
    if args.command == "reproduce":
        reproduce(args.out, tf=args.tf, quiet=args.quiet)
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
