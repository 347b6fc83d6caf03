"""Output folders that never lose a file: checked up front, locked, swapped in atomically.

The command line (``reproduce --out D``, ``study --out D``) and
:meth:`~adaptivebook.apps.studies.StudyResult.save` write a whole folder ``D``:

* :func:`check_target` refuses, before any work, a target that is ``''``,
  ``.``, the current folder or one of its parents, an existing file, or an
  existing non-empty folder that is not a previous output of adaptivebook
  (it holds the :data:`MARKER` file, or only files adaptivebook writes);
* :class:`Lock` (an ``flock`` next to ``D``) makes a concurrent run into the
  same ``D`` stop at once, with the other run's pid;
* :func:`swap_into_place` puts the finished temporary folder at ``D`` with one
  atomic exchange (Linux ``renameat2(RENAME_EXCHANGE)``): at every instant
  ``D`` is the old complete folder or the new one. Without that call, two
  renames with SIGINT/SIGTERM held back; a run killed between them (SIGKILL)
  leaves the old folder hidden next to ``D``, and :func:`recover` (called by
  the next run under the lock) puts it back before cleaning anything.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import json
import os
import shutil
import signal as _signal
import tempfile
from pathlib import Path

from .validation import InputError

__all__ = ["MARKER", "check_target", "Lock", "swap_into_place", "recover", "mark",
           "OutputError", "WriteError", "make_temp", "writing", "write_failure",
           "completed_since"]

MARKER = ".adaptivebook-output"
"""The file every output folder of adaptivebook carries."""


class OutputError(InputError):
    """An output target that would lose a file, or that another run is writing."""


def _is_ours(folder: Path, known) -> bool:
    if (folder / MARKER).is_file():
        return True
    names = [p.name for p in folder.iterdir()]
    return bool(names) and all(any(_match(n, k) for k in known) for n in names)


def _match(name: str, pattern: str) -> bool:
    import fnmatch

    return fnmatch.fnmatchcase(name, pattern)


def check_target(out, flag: str = "--out", known=()) -> Path:
    """The output folder ``out``, refused if writing it could lose anything (before any work).

    ``known`` are the file-name patterns a previous output holds (for folders
    written before the marker existed).

    Examples
    --------
    >>> from adaptivebook.core.outdir import check_target
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> (d / "notes.txt").write_text("mine")
    4
    >>> check_target(d)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    adaptivebook.core.outdir.OutputError: --out ... is a folder adaptivebook did not write ...
    >>> check_target(d / "new") == d / "new"
    True
    """
    if out is None or str(out).strip() == "":
        raise OutputError(f"{flag} must name a folder, got {str(out)!r}")
    out = Path(out)
    here = Path.cwd().resolve()
    full = out.resolve()
    if full == here or full in here.parents:
        raise OutputError(f"{flag} {out} is the current folder or one of its parents: the "
                          "output folder is replaced whole; name a new folder (e.g. "
                          f"{flag} results)")
    if out.is_symlink():
        raise OutputError(f"{flag} {out} is a symbolic link: name a folder")
    if out.exists() and not out.is_dir():
        raise OutputError(f"{flag} {out} is an existing file, not a folder: choose another "
                          f"{flag} or remove it (it is never replaced)")
    if out.is_dir() and any(out.iterdir()) and not _is_ours(out, known):
        raise OutputError(f"{flag} {out} is a folder adaptivebook did not write (no {MARKER} "
                          "in it): its files would be replaced; choose a new folder or empty "
                          "it")
    parent = full.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise OutputError(f"cannot create {parent} for {flag} {out}: {err.strerror}") from None
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(f"cannot write to {parent} (for {flag} {out}): permission denied "
                          "or a read-only file system")
    return out


class WriteError(OutputError):
    """A file of the output that the disk or a limit refused (the folder is as it was)."""


#: What a refused write means, by errno (the system's own text comes first).
_WRITE_REASONS = {
    "EFBIG": "a file-size limit (ulimit -f) or the file system's largest file",
    "ENOSPC": "the disk is full",
    "EDQUOT": "the disk quota is used up",
    "EROFS": "a read-only file system",
    "EACCES": "permission denied",
    "EPERM": "not permitted",
    "EIO": "an input/output error of the device",
}


def write_failure(err: OSError, path=None) -> str:
    """One line for a refused write: the path (``path`` or the error's) and the reason.

    Examples
    --------
    >>> import errno
    >>> from adaptivebook.core.outdir import write_failure
    >>> print(write_failure(OSError(errno.ENOSPC, "No space left on device"), "out/fig1.png"))
    cannot write out/fig1.png: No space left on device (the disk is full)
    """
    import errno

    where = path if path is not None else (err.filename or "the output folder")
    code = err.errno
    if code is None:  # pyarrow: "Error writing bytes ... [errno 27] File too large"
        import re

        found = re.search(r"\[errno (\d+)\]", str(err))
        code = int(found.group(1)) if found else None
    name = errno.errorcode.get(code, "") if code is not None else ""
    text = err.strerror or (os.strerror(code) if code else "") or str(err) or type(err).__name__
    if code and "[errno" in text:  # the system's own words, not the library's wrapping
        text = os.strerror(code)
    why = _WRITE_REASONS.get(name)
    return f"cannot write {where}: {text}" + (f" ({why})" if why and why not in text else "")


class writing:  # noqa: N801 - used as a statement: ``with writing(path, shown):``
    """Turn an ``OSError`` while writing ``path`` into a :class:`WriteError` naming ``shown``.

    ``shown`` is the name the user knows (``out/fig1.png``), not the hidden
    temporary folder the file is written into.
    """

    def __init__(self, path, shown=None):
        self.shown = shown if shown is not None else path

    def __enter__(self):
        return self

    def __exit__(self, kind, err, tb):
        if kind is not None and issubclass(kind, OSError) and not isinstance(err, OutputError):
            raise WriteError(write_failure(err, self.shown)) from err
        return False


def make_temp(out: Path) -> Path:
    """The hidden temporary folder next to ``out``, with a folder's usual mode.

    ``mkdtemp`` makes it private (0700); it gets the mode a new folder gets, 0777
    less the umask's bits (0755 with the usual umask), so that every output folder
    (``reproduce``, ``study``, a save) has the same mode.
    """
    full = Path(out).resolve()
    tmp = Path(tempfile.mkdtemp(dir=full.parent, prefix=f".{full.name}.tmp-"))
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o777 & ~umask)
    return tmp


def completed_since(out: Path, started: float) -> bool:
    """True if ``out`` holds an output whose marker was written at or after ``started``.

    A signal that lands after the new folder is in place must not be reported
    as "nothing written".
    """
    try:
        return (Path(out) / MARKER).stat().st_mtime >= started - 0.05 and (
            Path(out) / MARKER).is_file()
    except OSError:
        return False


def mark(folder: Path, kind: str) -> None:
    """Write the marker that makes ``folder`` a previous output of ours."""
    (Path(folder) / MARKER).write_text(json.dumps({"kind": kind}) + "\n")  # reproducible


class Lock:
    """An exclusive ``flock`` on ``.<name>.lock`` next to the output folder.

    A second run into the same folder fails at once (naming the first one's
    pid) instead of mixing its files with the first's or discarding them.
    The lock dies with its process.
    """

    def __init__(self, out: Path, what: str = "adaptivebook"):
        self.path = Path(out).resolve().parent / f".{Path(out).resolve().name}.lock"
        self.fd, self.what = None, what

    def __enter__(self):
        import fcntl

        while True:
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            except OSError as err:
                raise OutputError(f"cannot write to {self.path.parent} (for the output "
                                  f"folder): {err.strerror}") from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                try:
                    owner = os.read(fd, 64).decode(errors="replace").strip() or "?"
                finally:
                    os.close(fd)
                raise OutputError(
                    f"another {self.what} (pid {owner}) is writing to "
                    f"{self.path.parent / self.path.name[1:-5]}: wait for it, or choose "
                    "another output folder") from None
            try:  # the file may have been removed by the previous owner: lock the new one
                if os.stat(self.path).st_ino == os.fstat(fd).st_ino:
                    break
            except FileNotFoundError:
                pass
            os.close(fd)
        os.ftruncate(fd, 0)
        os.write(fd, str(os.getpid()).encode())
        self.fd = fd
        return self

    def __exit__(self, *exc):
        try:
            self.path.unlink(missing_ok=True)
        finally:
            os.close(self.fd)
        return False


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths atomically (Linux ``renameat2``); False where unsupported."""
    name = ctypes.util.find_library("c")
    try:
        libc = ctypes.CDLL(name, use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError, TypeError):
        return False
    AT_FDCWD, RENAME_EXCHANGE = -100, 2
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p,
                   ctypes.c_uint]
    rc = fn(AT_FDCWD, os.fsencode(a), AT_FDCWD, os.fsencode(b), RENAME_EXCHANGE)
    if rc == 0:
        return True
    err = ctypes.get_errno()
    import errno

    if err in (errno.EINVAL, errno.ENOSYS, errno.ENOTSUP):
        return False
    raise OSError(err, os.strerror(err), str(b))


def _hidden(out: Path, tag: str) -> list[Path]:
    full = out.resolve()
    return sorted(full.parent.glob(f".{full.name}.{tag}-*"))


def swap_into_place(tmp: Path, out: Path) -> None:
    """Put the finished folder ``tmp`` at ``out``; the previous ``out`` goes away whole.

    One atomic exchange where the system has it; else two renames with
    SIGINT and SIGTERM held back, the old folder kept hidden until the new
    one is in place (:func:`recover` restores it after a SIGKILL between).
    """
    tmp, out = Path(tmp), Path(out)
    held = {_signal.SIGINT, _signal.SIGTERM}
    old_mask = _signal.pthread_sigmask(_signal.SIG_BLOCK, held)
    old = None
    try:
        if not out.exists():
            os.rename(tmp, out)
        elif _exchange(tmp, out):
            old = tmp  # tmp now holds the previous folder
        else:
            old = Path(tempfile.mkdtemp(dir=out.resolve().parent,
                                        prefix=f".{out.resolve().name}.old-"))
            os.rmdir(old)
            os.rename(out, old)
            try:
                os.rename(tmp, out)
            except BaseException:
                os.rename(old, out)
                raise
    finally:
        _signal.pthread_sigmask(_signal.SIG_SETMASK, old_mask)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def recover(out: Path) -> None:
    """After a run killed hard: restore a hidden previous folder if ``out`` is gone, then clean.

    Call under :class:`Lock` (nobody else writes these names).
    """
    out = Path(out)
    olds = _hidden(out, "old")
    if not out.exists() and olds:
        newest = max(olds, key=lambda p: p.stat().st_mtime)
        os.rename(newest, out)
        olds.remove(newest)
    for p in olds + _hidden(out, "tmp"):
        shutil.rmtree(p, ignore_errors=True)
