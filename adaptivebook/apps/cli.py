"""``adaptivebook reproduce``: regenerate Section V (Figs. 1-5, a table, summary.json)."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

__all__ = ["main", "reproduce", "ReproduceError", "check_tf", "check_out", "format_table"]


class ReproduceError(Exception):
    """A problem with ``reproduce``'s arguments or output folder, said in one line."""


#: shortest horizon whose summary means something: |x(1)| and a decay-rate fit over the
#: second half of the run (--tf 1e-9 fits the initial transient: "negative decay rates")
TF_MIN = 1.0


def check_tf(tf) -> float:
    """The horizon of ``reproduce``: finite, at least :data:`TF_MIN`, within the usable horizon.

    Examples
    --------
    >>> from adaptivebook.apps.cli import check_tf
    >>> check_tf(0)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    adaptivebook.apps.cli.ReproduceError: --tf 0 must be >= 1 s (the summary reports |x(1)| ...
    """
    from ..core.validation import HorizonError, InputError, check_horizon, check_real
    from . import paper

    if tf is None:
        return paper.TF
    try:
        v = check_real(tf, "--tf")
    except InputError:
        raise ReproduceError(f"--tf {tf} must be a finite number of seconds") from None
    if v < TF_MIN:
        raise ReproduceError(f"--tf {tf:g} must be >= {TF_MIN:g} s (the summary reports |x(1)| "
                             "and fits a decay rate over the second half of the run)")
    try:
        check_horizon(paper.LAM, v, scale=float(np.max(np.abs(paper.X0))), what="--tf")
    except HorizonError as err:
        raise ReproduceError(str(err).replace("--tf=", "--tf ")) from None
    return v


#: Files a previous ``reproduce`` output holds (for folders written before the marker).
REPRODUCE_FILES = ("summary.json", "fig[0-9]_*.png", "fig[0-9]_*.svg")


def check_out(out) -> Path:
    """The output folder, checked up front (:func:`adaptivebook.core.outdir.check_target`).

    Refused: ``''``, ``.``, the current folder or a parent, an existing file, an
    existing non-empty folder that is not a previous output of adaptivebook,
    an unwritable parent.
    """
    from ..core.outdir import OutputError, check_target

    try:
        return check_target(out, "--out", known=REPRODUCE_FILES)
    except OutputError as err:
        raise ReproduceError(str(err)) from None


def reproduce(out: str | Path = "reproduce", tf: float | None = None, quiet: bool = False) -> dict:
    """Simulate the three Section V controllers with the paper's settings and write the results.

    Writes ``fig1_states``, ``fig2_input``, ``fig3_estimates``,
    ``fig4_rho_xi_N``, ``fig5_parameters`` (PNG and SVG) and ``summary.json``
    to ``out``; returns the summary dict (per controller, ``"status"`` is
    ``"ok"`` or ``"failed"`` with the ``"error"``).

    The arguments are checked before any work (:class:`ReproduceError`). The
    files are written into a temporary folder next to ``out`` and renamed into
    place at the end: an interrupted run leaves the previous ``out`` as it
    was, a re-run replaces it whole, and a lock keeps two runs from mixing.
    A controller that fails leaves its status in ``summary.json`` beside the
    others' results. SVG and PNG files are byte-identical from run to run.

    Examples
    --------
    >>> from adaptivebook.apps.cli import reproduce
    >>> import tempfile
    >>> summary = reproduce(tempfile.mkdtemp(), tf=1.0, quiet=True)
    >>> sorted(summary), summary["Theorem2"]["status"]
    (['AC', 'Theorem1', 'Theorem2'], 'ok')
    """
    import shutil

    tf = check_tf(tf)
    out = check_out(out)

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..evaluation import analysis
    from ..sim.simulator import simulate
    from . import paper
    from .figures import save_figure, section5_figures

    def say(msg, end="\n"):
        if not quiet:
            print(msg, end=end, file=sys.stderr, flush=True)

    from ..core.outdir import Lock, make_temp, mark, recover, swap_into_place
    from .studies import term_as_interrupt

    with term_as_interrupt(), Lock(out, "adaptivebook reproduce"):  # SIGTERM unwinds too
        recover(out)  # a previous run killed between two renames: its old folder back
        try:
            tmp = make_temp(out)  # the mode of any folder (0755 with the usual umask)
        except OSError as err:
            raise ReproduceError(f"cannot write next to {out}: {err.strerror}") from None
        try:
            summary = _run(tmp, tf, quiet, say, analysis, paper, section5_figures, save_figure, plt,
                           simulate, shown=out)
            mark(tmp, "reproduce")
            swap_into_place(tmp, out)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
    if not quiet:
        print(format_table(summary))
        failed = [k for k, v in summary.items() if v["status"] != "ok"]
        print(f"\nwrote {sum(1 for _ in out.glob('fig*.png'))} figures (PNG, SVG) and "
              f"summary.json to {out}/" + (f" ({', '.join(failed)} failed)" if failed else ""))
    return summary


_KEEP = ["state_norm", "max_abs_u", "theta_hat_final", "rho_hat_final", "xi_final", "xi_min",
         "dissipation_margin", "decay_rate", "envelope", "max_abs_theta_hat"]


def _run(tmp, tf, quiet, say, analysis, paper, section5_figures, save_figure, plt,
         simulate, shown=None) -> dict:
    from ..core.outdir import writing

    shown = Path(shown) if shown is not None else tmp
    say(f"Section V, wing rock, horizon {tf:g} s (epsilon_psi = {paper.EPS_PSI:g}, "
        f"gamma_rho = {paper.GAMMA_RHO:g}: not stated in the paper)")
    t0 = time.perf_counter()
    loops = paper.section5_loops()
    say(f"  designs derived and compiled in {time.perf_counter() - t0:.2f} s")
    results, summary = {}, {}
    for i, (key, loop) in enumerate(loops.items(), start=1):
        say(f"[{i}/{len(loops)}] {key}")
        try:
            res = simulate(loop, tf=tf, x0=paper.X0, progress=not quiet)
            full = analysis.summary(res)
        except Exception as err:  # one failed controller must not lose the others
            say(f"\n      failed: {type(err).__name__}: {err}")
            summary[key] = {"status": "failed", "error": f"{type(err).__name__}: {err}"}
            continue
        results[key] = res
        summary[key] = {"status": "ok", **{f: full[f] for f in _KEEP if f in full}}
        say(f"      {res.nfev} right-hand-side calls, {res.wall_time:.2f} s")
    if results:
        figs = section5_figures(results)
        for stem, fig in figs.items():
            for ext in ("png", "svg"):
                with writing(tmp / f"{stem}.{ext}", shown / f"{stem}.{ext}"):
                    save_figure(fig, tmp / f"{stem}.{ext}", dpi=110)
            plt.close(fig)
    with writing(tmp / "summary.json", shown / "summary.json"):
        (tmp / "summary.json").write_text(json.dumps(summary, indent=2))
    return summary


def format_table(summary: dict) -> str:
    """A plain-text table of the figures of merit (a failed controller gets its error)."""
    ok = {k: s for k, s in summary.items() if s.get("status", "ok") == "ok"}
    times = list(next(iter(ok.values()))["state_norm"]) if ok else []
    head = ["controller"] + [f"|x({t})|" for t in times] + ["max|u|", "decay rate", "margin",
                                                            "rho_hat/xi (final)"]
    rows = []
    for key, s in ok.items():
        last = s.get("rho_hat_final", s.get("xi_final"))
        rows.append([key] + [f"{s['state_norm'][t]:.3e}" for t in times]
                    + [f"{s['max_abs_u']:.4g}", f"{s['decay_rate']:.3f}",
                       f"{s['dissipation_margin']:.1e}", f"{last:.4f}"])
    widths = [max(len(r[i]) for r in [head] + rows) for i in range(len(head))]
    line = lambda r: "  ".join(c.rjust(w) for c, w in zip(r, widths))  # noqa: E731
    lines = [line(head), line(["-" * w for w in widths])] + [line(r) for r in rows]
    for key, s in summary.items():
        if key not in ok:
            lines.append(f"{key.rjust(widths[0])}  failed: {s.get('error', '?')}")
    return "\n".join(lines)


def _tf_arg(text: str):
    """``--tf`` as given (checked by :func:`check_tf`, which says why in one line)."""
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None


def main(argv=None) -> int:
    """The ``adaptivebook`` command; its exit code.

    From its first line to its last, SIGTERM unwinds like Ctrl-C (in the main
    thread). An interruption says whether the output folder is as it was or
    already complete (then the exit code is 0); a write the disk or a limit
    refuses (``ulimit -f``, a full disk) is one line naming the path and the
    reason, exit code 1. Run as the process's own command (``argv`` None),
    SIGINT and SIGTERM are held back once it has its exit code (the
    interpreter's shutdown would otherwise end a finished run with -15).
    """
    import signal
    import threading

    from ..core.outdir import completed_since

    started = time.time()
    seen: list = []  # the --out of a command that writes a folder
    main_thread = threading.current_thread() is threading.main_thread()

    def term(signum, frame):
        raise SystemExit(_TERM_CODE)

    previous = signal.signal(signal.SIGTERM, term) if main_thread else None
    code = 1
    try:
        code = _main(argv, seen.append)
    except (KeyboardInterrupt, SystemExit) as err:
        if isinstance(err, SystemExit) and err.code != _TERM_CODE:
            code = err.code if isinstance(err.code, int) else 1
            raise  # argparse's --help and usage errors
        code = 130 if isinstance(err, KeyboardInterrupt) else _TERM_CODE
        if not seen:
            print("\ninterrupted", file=sys.stderr)
        elif completed_since(seen[-1], started):
            print(f"\ninterrupted after the output was complete: {seen[-1]}/ is written in "
                  "full", file=sys.stderr)
            code = 0
        else:
            print(f"\ninterrupted: nothing written ({seen[-1]} is as it was)", file=sys.stderr)
    finally:
        if main_thread and argv is None:  # the process's own command: it ends after this
            _hold_signals_to_the_end()
        elif main_thread:
            signal.signal(signal.SIGTERM, previous)
    return code


def _hold_signals_to_the_end() -> None:
    """SIGINT and SIGTERM ignored from now on: the work is done and the exit code known.

    The interpreter's shutdown (a few hundred ms with matplotlib and CasADi
    loaded) runs with Python's signal handlers reset to the default action: a
    signal there would end a complete run with -15 or -2. Ignored (a disposition
    of the whole process, which the shutdown keeps), it changes nothing.
    """
    import signal

    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, signal.SIG_IGN)


#: The exit code of SIGTERM turned into ``SystemExit`` (:func:`studies.term_as_interrupt`).
_TERM_CODE = 128 + 15


def _main(argv, seen) -> int:
    from ..core.outdir import WriteError, write_failure

    parser = argparse.ArgumentParser(prog="adaptivebook", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    rep = sub.add_parser("reproduce", help="regenerate Section V: figures, table, summary.json")
    rep.add_argument("--out", default="reproduce", help="output directory (default: reproduce)")
    rep.add_argument("--tf", type=_tf_arg, default=None,
                     help="horizon in s (default: 10; from 1 s up to the usable horizon)")
    rep.add_argument("--quiet", action="store_true", help="no progress or table")
    from . import studies

    studies.add_parser(sub)  # adaptivebook study (issue 10)
    from . import exercises

    exercises.add_parser(sub)  # adaptivebook exercises --student DIR (issue 8)
    from . import classroom

    classroom.add_parser(sub)  # adaptivebook lab handout DIR | grade SUBMITTED (issue 28)
    args = parser.parse_args(argv)
    if args.command in ("study", "reproduce"):
        seen(args.out)
    if args.command == "lab":
        return classroom.run(args)
    if args.command == "study":
        try:
            return studies.run(args)
        except OSError as err:  # pyarrow, PIL: "File too large" under ulimit -f, a full disk
            print(f"error: {write_failure(err, err.filename or f'into {args.out}/')}; nothing "
                  f"written ({args.out} is as it was)", file=sys.stderr)
            return 1
    if args.command == "exercises":
        return exercises.run(args)
    if args.command == "reproduce":
        from ..core.validation import InputError

        try:
            summary = reproduce(args.out, tf=args.tf, quiet=args.quiet)
        except WriteError as err:
            print(f"error: {err}; nothing written ({args.out} is as it was)", file=sys.stderr)
            return 1
        except (ReproduceError, InputError) as err:
            print(f"error: {err}", file=sys.stderr)
            return 2
        except OSError as err:
            print(f"error: {write_failure(err, err.filename or f'into {args.out}/')}",
                  file=sys.stderr)
            return 1
        failed = [k for k, v in summary.items() if v["status"] != "ok"]
        if failed:
            print(f"error: {', '.join(failed)} failed (see summary.json in {args.out})",
                  file=sys.stderr)
            return 1
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
