"""Fault injection of ``adaptivebook study --out D`` and ``reproduce --out D`` (issue 17).

Each trial starts from a complete previous output ``D``, launches the command,
sends SIGINT, SIGTERM or SIGKILL at a random moment, and then records:

* ``D`` complete: the previous or a new complete output (marker and main file
  readable), or ``D missing`` / ``D partial``;
* hidden ``.D.tmp-*`` / ``.D.old-*`` folders left behind (a rerun's
  ``outdir.recover`` restores or removes them; that is checked too);
* worker processes of the killed command still alive 3 s later.

Two more kinds of trial (issue 27): ``LIMIT`` runs the command under a
file-size limit (``ulimit -f``) that the output cannot fit (it must say so in
one line naming the path, exit 1, and leave ``D`` as it was); ``LATE`` sends
SIGINT or SIGTERM right after the new folder is in place (it must exit 0, or
say that the output is complete, never "nothing written"), and records the
folder's mode (the same for ``study`` and ``reproduce``).

Not a test (it times nothing, but it takes minutes): ``python
benchmarks/fault_inject_outputs.py [trials] [study|reproduce] [INT|TERM|KILL|LIMIT|LATE]``;
prints one line per trial and the counts.
"""

from __future__ import annotations

import collections
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

STUDY = ["study", "--runs", "6", "--tf", "2", "--workers", "2", "--quiet"]
REPRODUCE = ["reproduce", "--tf", "1", "--quiet"]


def children(pid):
    out = []
    for p in Path("/proc").iterdir():
        if p.name.isdigit():
            try:
                fields = (p / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                out.append(int(p.name))
    return out


def same_command(out: Path):
    """Processes whose command line names ``out`` (the command and its workers)."""
    found = []
    for p in Path("/proc").iterdir():
        if p.name.isdigit():
            try:
                cmd = (p / "cmdline").read_bytes().split(b"\0")
            except OSError:
                continue
            if os.fsencode(str(out)) in cmd and alive(int(p.name)):
                found.append(int(p.name))
    return found


def alive(pid):
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def complete(d: Path, main_file: str) -> str:
    if not d.exists():
        return "missing"
    if (d / ".adaptivebook-output").is_file() and (d / main_file).is_file():
        return "complete"
    return "partial"


def _default_sigint():
    # a background shell starts its jobs with SIGINT ignored, and Python then installs no
    # KeyboardInterrupt handler: give the command the disposition a terminal gives it
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def trial(base: Path, args, main_file, rng, env, signals):
    d = base / "D"
    sig = rng.choice(signals)
    delay = rng.uniform(0.5, 24.0)
    proc = subprocess.Popen([sys.executable, "-m", "adaptivebook", *args, "--out", str(d)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env,
                            preexec_fn=_default_sigint)
    t0 = time.monotonic()
    kids = set()
    while time.monotonic() - t0 < delay and proc.poll() is None:
        kids |= set(children(proc.pid))
        time.sleep(0.05)
    finished_first = proc.poll() is not None
    if not finished_first:
        kids |= set(children(proc.pid))
        proc.send_signal(sig)
    rc = proc.wait()
    time.sleep(3.0)
    left = sorted(set(k for k in kids if alive(k)) | set(same_command(d)))
    state = complete(d, main_file)
    hidden = sorted(p.name for p in base.iterdir() if p.name.startswith(".D."))
    hidden = [h for h in hidden if not h.endswith(".lock")]
    # a rerun's recovery under the lock (what the next run does first)
    from adaptivebook.core import outdir

    with outdir.Lock(d):
        outdir.recover(d)
    after = complete(d, main_file)
    rest = sorted(p.name for p in base.iterdir() if p.name.startswith(".D."))
    for k in left:  # do not leave them for the next trial
        try:
            os.kill(k, signal.SIGKILL)
        except OSError:
            pass
    return dict(signal=signal.Signals(sig).name, delay=round(delay, 2),
                finished_first=finished_first, rc=rc, state=state, hidden=len(hidden),
                workers_left=len(left), after_recover=after, rest=len(rest))


def limit_trial(base: Path, args, main_file, rng, env):
    """A file-size limit (``ulimit -f``) the output cannot fit: one line naming the path."""
    import resource

    d = base / "D"
    size = rng.choice([4, 20, 60, 200]) * 1024

    def limit():
        _default_sigint()
        resource.setrlimit(resource.RLIMIT_FSIZE, (size, size))

    before = complete(d, main_file)
    proc = subprocess.run([sys.executable, "-m", "adaptivebook", *args, "--out", str(d)],
                          capture_output=True, text=True, env=env, preexec_fn=limit)
    lines = proc.stderr.strip().splitlines()
    one_line = (len(lines) == 1 and lines[0].startswith("error: cannot write ")
                and str(d) in lines[0] and "Traceback" not in proc.stderr)
    return dict(kind="limit", limit_kib=size // 1024, rc=proc.returncode, one_line=one_line,
                state=complete(d, main_file), before=before,
                said=lines[-1][:160] if lines else "")


def late_trial(base: Path, args, main_file, rng, env):
    """A signal right after the new folder is in place: exit 0, or say the output is complete."""
    d = base / "D"
    sig = rng.choice([signal.SIGINT, signal.SIGTERM])
    loud = [a for a in args if a != "--quiet"]  # the table is printed after the swap
    t0 = time.time()
    proc = subprocess.Popen([sys.executable, "-m", "adaptivebook", *loud, "--out", str(d)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env,
                            preexec_fn=_default_sigint, text=True)
    marker = d / ".adaptivebook-output"
    while proc.poll() is None:
        try:
            if marker.stat().st_mtime >= t0:
                break
        except OSError:
            pass
        time.sleep(0.005)
    sent = proc.poll() is None
    if sent:
        time.sleep(rng.uniform(0.0, 0.05))
        proc.send_signal(sig)
    out, err = proc.communicate()
    said_complete = "output was complete" in err
    wrong = "nothing written" in err
    return dict(kind="late", signal=signal.Signals(sig).name, sent=sent, rc=proc.returncode,
                said_complete=said_complete, said_nothing_written=wrong,
                state=complete(d, main_file), mode=oct(d.stat().st_mode & 0o777)
                if d.exists() else None)


def main(trials=20, which="study", only=None):
    signals = [signal.SIGINT, signal.SIGTERM, signal.SIGKILL]
    if only and only not in ("LIMIT", "LATE"):
        signals = [getattr(signal, f"SIG{only}")]
    rng = random.Random(17)
    args, main_file = (STUDY, "runs.parquet") if which == "study" else (REPRODUCE,
                                                                          "summary.json")
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[1]))
    counts = collections.Counter()
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp)
        first = subprocess.run([sys.executable, "-m", "adaptivebook", *args, "--out",
                                str(base / "D")], env=env, capture_output=True, text=True)
        assert first.returncode == 0, first.stderr[-2000:]
        for i in range(trials):
            if only == "LIMIT":
                r = limit_trial(base, args, main_file, rng, env)
                print(i, r, flush=True)
                counts[f"limit: rc {r['rc']}, one line {r['one_line']}, D {r['state']} "
                       f"(was {r['before']})"] += 1
                continue
            if only == "LATE":
                r = late_trial(base, args, main_file, rng, env)
                print(i, r, flush=True)
                ok = r["rc"] == 0 and not r["said_nothing_written"]
                counts[f"late {r['signal']} (sent {r['sent']}): exit 0 and no 'nothing "
                       f"written' {ok}, said complete {r['said_complete']}, D {r['state']}, "
                       f"mode {r['mode']}"] += 1
                continue
            r = trial(base, args, main_file, rng, env, signals)
            print(i, r, flush=True)
            landed = "finished before the signal" if r["finished_first"] else r["signal"]
            counts[f"{landed}: D {r['state']}"] += 1
            counts[f"hidden folders left: {r['hidden'] > 0}"] += 1
            counts[f"workers left alive: {r['workers_left'] > 0}"] += 1
            counts[f"after recover: D {r['after_recover']}, hidden left {r['rest'] > 0}"] += 1
    for k, v in sorted(counts.items()):
        print(f"{v:4d}  {k}")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 20,
         sys.argv[2] if len(sys.argv) > 2 else "study",
         sys.argv[3] if len(sys.argv) > 3 else None)
