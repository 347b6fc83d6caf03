"""The numeric layer: expression graphs with automatic differentiation (CasADi SX).

Everything adaptivebook evaluates at every solver step - a plant's right-hand
side, a controller's law, their fused loop and its Jacobian - is an
expression graph built once and evaluated as a :class:`Function`:

* ``sympy`` regressors become graphs with :func:`from_sympy`;
* derivatives come from automatic differentiation (``casadi.gradient``,
  ``casadi.jacobian``), never from symbolic expansion, so a design grows
  with the size of its graph, not with the number of its polynomial terms;
* a :class:`Function` has one flat input vector and one flat output vector,
  evaluated through CasADi's buffers (no per-call conversion) or, on many
  samples at once, through ``Function.map``;
* it pickles and copies (the graph is serialized, not the generated code);
* with ``compiled=True`` (or the environment variable
  ``ADAPTIVEBOOK_COMPILE=1``) it is turned into C, compiled with the system's
  C compiler and cached on disk per graph; without a compiler everything still
  works, interpreted.

This module sits below ``systems`` and ``design`` and imports neither.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import shutil
import signal
import stat
import subprocess
import sys
import tempfile
import threading
import warnings
from collections.abc import Sequence
from pathlib import Path

import casadi as ca
import numpy as np
import sympy as sp

__all__ = ["Function", "from_sympy", "symbols", "compiler", "compiler_command", "cache_dir",
           "compile_library", "compile_seconds"]

SX = ca.SX


def symbols(name: str, n: int) -> list:
    """``n`` scalar SX symbols ``name1..name<n>`` (a list, indexable like the paper's).

    Examples
    --------
    >>> from adaptivebook.core.engine import symbols
    >>> [str(s) for s in symbols("x", 2)]
    ['x1', 'x2']
    """
    return [SX.sym(f"{name}{i + 1}") for i in range(n)]


_UNARY = {
    sp.sin: ca.sin, sp.cos: ca.cos, sp.tan: ca.tan, sp.exp: ca.exp, sp.log: ca.log,
    sp.sinh: ca.sinh, sp.cosh: ca.cosh, sp.tanh: ca.tanh, sp.asin: ca.asin,
    sp.acos: ca.acos, sp.atan: ca.atan, sp.asinh: ca.asinh, sp.atanh: ca.atanh,
    sp.erf: ca.erf,
}


def from_sympy(expr, mapping: dict):
    """The SX graph of a sympy expression, with ``mapping`` from sympy symbols to SX.

    Raises
    ------
    ValueError
        For a function without a smooth graph counterpart (the design
        differentiates every regressor).

    Examples
    --------
    >>> import casadi as ca
    >>> import numpy as np
    >>> from adaptivebook.core.engine import SX, from_sympy
    >>> import sympy as sp
    >>> x = sp.Symbol("x")
    >>> X = SX.sym("x")
    >>> g = from_sympy(sp.sin(x) * x**2 + 1, {x: X})
    >>> float(ca.Function("g", [X], [g])(0.5)) == float(np.sin(0.5) * 0.25 + 1)
    True
    """
    cache: dict = {}

    def conv(e):
        if e in cache:
            return cache[e]
        if e in mapping:
            out = mapping[e]
        elif e.is_Number:
            if not e.is_real:
                raise ValueError(f"{e} is not a real number")
            out = SX(float(e))
        elif e.is_Symbol:
            raise ValueError(f"symbol {e} is neither a state nor a design variable")
        elif e.is_Add:
            out = 0
            for a in e.args:
                out = out + conv(a)
        elif e.is_Mul:
            out = 1
            for a in e.args:
                out = out * conv(a)
        elif e.is_Pow:
            base, ex = e.args
            if ex.is_Integer:
                out = conv(base) ** int(ex)
            else:
                out = conv(base) ** conv(ex)
        elif e.func in _UNARY:
            out = _UNARY[e.func](conv(e.args[0]))
        else:
            raise ValueError(f"{e.func.__name__} in {e} has no smooth numeric counterpart")
        cache[e] = out
        return out

    return conv(sp.sympify(expr, strict=True))  # strict: text is never evaluated


def content_hash(*items) -> str:
    """A short hash of numbers, strings and CasADi Functions: a cache key by content.

    Examples
    --------
    >>> import numpy as np
    >>> from adaptivebook.core.engine import content_hash
    >>> content_hash(np.eye(2), "a") == content_hash(np.eye(2), "a") != content_hash("a")
    True
    """
    h = hashlib.sha1()
    for item in items:
        if isinstance(item, ca.Function):
            h.update(item.serialize().encode())
        elif isinstance(item, np.ndarray):
            h.update(str(item.dtype).encode() + str(item.shape).encode() + item.tobytes())
        else:
            h.update(repr(item).encode())
        h.update(b"|")
    return h.hexdigest()[:20]


def compiler() -> str | None:
    """The C compiler used for compiled functions, as a command line, or None.

    ``$CC``, ``gcc``, ``cc`` or ``clang`` on the ``PATH``; else the clang inside the
    ``ziglang`` wheel (``pip install "adaptivebook[compiler]"``: a machine without a C
    toolchain then gets the compiled back ends too), see :func:`compiler_command`.

    Examples
    --------
    >>> from adaptivebook.core import engine
    >>> engine.compiler() is None or isinstance(engine.compiler(), str)
    True
    """
    cmd = compiler_command()
    return None if cmd is None else " ".join(cmd)


def compiler_command() -> list[str] | None:
    """The compiler's command line before its flags (``[path]``, or zig's
    ``[zig, "cc", "-mcpu=baseline"]``), or None when there is none.

    zig's clang builds for the baseline CPU of its architecture (on x86-64: no FMA, no
    AVX): the native back end's numbers were then gcc's to the last bit (x86-64,
    Section V's Theorem 2; where FMA is part of the baseline, as on arm64, each compiler
    contracts in its own way), and a cache shared between machines holds no instruction that
    one of them lacks.

    Examples
    --------
    >>> from adaptivebook.core import engine
    >>> cmd = engine.compiler_command()
    >>> cmd is None or engine.compiler() == " ".join(cmd)
    True
    """
    key = (os.environ.get("CC"), os.environ.get("PATH"))
    if key not in _COMPILERS:
        _COMPILERS.clear()
        found = next((shutil.which(cc) for cc in (key[0], "gcc", "cc", "clang")
                      if cc and shutil.which(cc)), None)
        _COMPILERS[key] = [found] if found else _zig_command()
    got = _COMPILERS[key]
    return None if got is None else list(got)


#: the compiler found for ``($CC, $PATH)``, so that a run does not search the PATH
_COMPILERS: dict = {}

#: where a compiler is looked for, and how to get one without a C toolchain
NO_COMPILER_HINT = ('$CC, gcc, cc, clang, or the ziglang wheel: pip install '
                    '"adaptivebook[compiler]"')

#: seconds zig spends once, on its first shared library, building its C runtime into its
#: own cache (6.7 s measured, ziglang 0.17.1 on the project's machine)
ZIG_FIRST_BUILD = 7.0


def _zig_command() -> list[str] | None:
    """zig's C compiler from the ``ziglang`` wheel, or None when it is not installed."""
    import importlib.util

    try:
        spec = importlib.util.find_spec("ziglang")
    except (ImportError, ValueError):
        return None
    if spec is None or not spec.origin:
        return None
    exe = Path(spec.origin).with_name("zig.exe" if os.name == "nt" else "zig")
    return [str(exe), "cc", "-mcpu=baseline"] if exe.is_file() else None


def _zig_default_cache() -> str:
    """The folder zig keeps its own cache in (its C runtime, built on first use)."""
    d = os.environ.get("ZIG_GLOBAL_CACHE_DIR")
    if d:
        return d
    if os.name == "nt":
        return os.path.join(os.environ.get("LOCALAPPDATA", ""), "zig")
    if sys.platform == "darwin":
        return os.path.join(os.path.expanduser("~"), "Library", "Caches", "zig")
    return os.path.join(os.environ.get("XDG_CACHE_HOME")
                        or os.path.join(os.path.expanduser("~"), ".cache"), "zig")


def _writable(d: str) -> bool:
    """Whether a file can be made in folder ``d`` (made if missing)."""
    try:
        os.makedirs(d, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=d, prefix=".adaptivebook-probe-"):
            return True
    except OSError:
        return False


def _zig_cache() -> str:
    """zig's cache folder: its own where it can write there, else one inside
    :func:`cache_dir` (zig 0.17 spins forever on a cache folder it cannot create)."""
    d = _zig_default_cache()
    if _writable(d):
        return d
    return str(cache_dir() / "zig")



def cache_dir() -> Path:
    """Where compiled functions are kept (``$ADAPTIVEBOOK_CACHE`` or ``~/.cache/adaptivebook``)."""
    base = os.environ.get("ADAPTIVEBOOK_CACHE") or os.path.join(
        os.path.expanduser("~"), ".cache", "adaptivebook")
    return Path(base)


def env_flag(name: str, default: bool = False) -> bool:
    """A boolean environment switch: ``1/true/yes/on`` or ``0/false/no/off`` (any case).

    Unset or empty gives ``default``; any other value is refused (a typo must
    not turn a switch on).

    Examples
    --------
    >>> from adaptivebook.core.engine import env_flag
    >>> import os
    >>> os.environ["AB_DOCTEST_FLAG"] = "off"
    >>> env_flag("AB_DOCTEST_FLAG", default=True)
    False
    """
    raw = os.environ.get(name, "").strip().lower()
    if raw == "":
        return default
    if raw in ("1", "true", "yes", "on"):
        return True
    if raw in ("0", "false", "no", "off"):
        return False
    from .validation import InputError

    raise InputError(f"${name}={os.environ[name]!r} is not a boolean: use 1/true/yes/on or "
                     "0/false/no/off")


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _read_regular(path: Path, limit: int = 1 << 30) -> bytes | None:
    """The bytes of ``path`` if it is a regular file, else None (a FIFO is never waited on)."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError:
        return None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode) or st.st_size > limit:
            return None
        with os.fdopen(fd, "rb", closefd=False) as fh:
            return fh.read()
    except OSError:
        return None
    finally:
        os.close(fd)


def _verified(so: Path, manifest: Path, source_hash: str) -> bytes | None:
    """The bytes of ``so`` if its manifest names this source and the bytes match, else None.

    Either file that is not a regular file (a FIFO, a folder, a device) counts
    as missing: it is replaced by the next build, never opened for reading.
    """
    raw = _read_regular(manifest, limit=1 << 16)
    data = _read_regular(so) if raw is not None else None
    if data is None:
        return None
    try:
        info = json.loads(raw.decode())
    except (UnicodeDecodeError, ValueError):
        return None
    if not isinstance(info, dict) or info.get("source") != source_hash:
        return None
    return data if info.get("binary") == _sha256(data) else None


def _load(name: str, data: bytes) -> ca.Function:
    """Load verified library bytes from a private copy (the cached file may change meanwhile)."""
    return private_copy(name, data, lambda path: ca.external(name, path))


def probe_inputs(f: ca.Function) -> list:
    """Deterministic inputs in (0.2, 0.9), the same for the graph and its library."""
    out = []
    for i in range(f.n_in()):
        k = f.nnz_in(i)
        vals = 0.2 + 0.7 * ((np.arange(k) * 0.6180339887 + 0.1 * (i + 1)) % 1.0)
        out.append(ca.DM(f.sparsity_in(i), vals))
    return out


def _works(f: ca.Function, data: bytes) -> tuple[ca.Function | None, str]:
    """``(library, "")`` if the bytes load and give the graph's values at one point.

    A compiler that exits 0 but writes something else (junk, a library of
    another graph) fails here, before the cache trusts it.
    """
    try:
        lib = _load(f.name(), data)
        args = probe_inputs(f)
        got, want = lib.call(args), f.call(args)
    except Exception as err:  # noqa: BLE001 - casadi raises RuntimeError; anything is "no"
        return None, f"it does not load ({str(err).strip().splitlines()[0][:120]})"
    for k, (a, b) in enumerate(zip(got, want)):
        a, b = np.asarray(a, float).ravel(), np.asarray(b, float).ravel()
        if a.shape != b.shape or not np.allclose(a, b, rtol=1e-9, atol=1e-12, equal_nan=True):
            return None, f"its output {k} differs from the graph's at a test point"
    return lib, ""


#: Signals whose default action ends the process: during a compile each one
#: first ends the compiler's whole process group (cc1, as, ld), then acts as before.
_FATAL = tuple(getattr(signal, n) for n in ("SIGTERM", "SIGHUP", "SIGQUIT", "SIGUSR1",
                                            "SIGUSR2", "SIGALRM", "SIGXCPU")
               if hasattr(signal, n))


class _Interrupted(BaseException):
    def __init__(self, signum):
        super().__init__(signum)
        self.signum = signum


@contextlib.contextmanager
def _signals_caught(state: dict):
    """In the main thread, catch the fatal signals that still have their default action
    (and SIGINT while it raises KeyboardInterrupt); restored on exit.

    While ``state["spawning"]`` a signal is only noted (``state["pending"]``): the
    compiler may already exist then without its pid being known, so it is ended
    once the pid is. Afterwards a signal raises (``KeyboardInterrupt`` for SIGINT,
    :class:`_Interrupted` for the others) so that the process group is ended.
    """
    saved = {}

    def caught(signum, frame):
        if state.get("spawning"):
            state.setdefault("pending", signum)
            return
        if signum == signal.SIGINT:
            raise KeyboardInterrupt
        raise _Interrupted(signum)

    if threading.current_thread() is threading.main_thread():
        for sig in (*_FATAL, signal.SIGINT):
            with contextlib.suppress(ValueError, OSError):
                old = signal.getsignal(sig)
                if old == signal.SIG_DFL or (sig == signal.SIGINT
                                             and old is signal.default_int_handler):
                    saved[sig] = signal.signal(sig, caught)
    try:
        yield
    finally:
        for sig, old in saved.items():
            signal.signal(sig, old)


def _end_group(proc) -> None:
    with contextlib.suppress(OSError):
        os.killpg(proc.pid, signal.SIGKILL)
    with contextlib.suppress(BaseException):
        proc.wait()


def _redeliver(signum: int):
    """Act on a signal as if it had never been caught (its default action)."""
    if signum == signal.SIGINT:
        raise KeyboardInterrupt
    signal.signal(signum, signal.SIG_DFL)
    os.kill(os.getpid(), signum)
    raise KeyboardInterrupt(f"signal {signum} during a C compile")  # pragma: no cover


#: measured seconds of ``gcc -O1`` per instruction of the generated graph, and its fixed
#: start-up (the design graphs of integrator chains, n = 3, 4, 5, 6: 188 instructions
#: 0.73 s, 670 0.99 s, 3052 2.86 s, 16 836 21.9 s; load average about 5 on 2 cores):
#: ``COMPILE_START + COMPILE_COST * N``, the slope of the two largest (it over-estimates the
#: middle sizes, so a compile is announced early rather than late)
COMPILE_COST = 1.3e-3
COMPILE_START = 0.5
#: a compile expected to take longer than this (s) is announced on stderr, with progress
COMPILE_ANNOUNCE = 3.0
#: seconds between two progress lines of an announced compile
COMPILE_PROGRESS = 10.0
#: a compile is stopped (and the graph runs interpreted, or the next back end) after
#: max(COMPILE_TIMEOUT_MIN, COMPILE_TIMEOUT_FACTOR x its expected time) seconds
COMPILE_TIMEOUT_MIN = 300.0
COMPILE_TIMEOUT_FACTOR = 20.0


def compile_seconds(n_instructions: int) -> float:
    """The expected wall time of one C compile of a graph of ``n_instructions`` (s).

    Examples
    --------
    >>> from adaptivebook.core.engine import compile_seconds
    >>> round(compile_seconds(16836), 1)
    22.4
    """
    return COMPILE_START + COMPILE_COST * max(int(n_instructions), 0)


def _say(text: str) -> None:
    import sys

    print(text, file=sys.stderr, flush=True)


def _run_compiler(cmd: list, announce: str = "", env=None, timeout: float = math.inf) -> int:
    """Run the compiler in a process group of its own; any interruption ends the group.

    A ``KeyboardInterrupt`` (a notebook's "interrupt kernel"), any other
    exception, or a fatal signal (SIGTERM ...) kills the group before it goes
    on: no ``cc1`` is left running. A fatal signal is then delivered again with
    its default action, so the process ends as it would have. A signal that
    lands while the compiler is being started is held until its pid is known.
    A compiler still running after ``timeout`` seconds is ended the same way and
    :class:`CompileTimeout` is raised.
    """
    import time

    state = {"spawning": True}
    with _signals_caught(state):
        proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL, start_new_session=True, env=env)
        state["spawning"] = False
        try:
            if "pending" in state:
                raise _Interrupted(state["pending"])
            t0 = time.perf_counter()
            if announce:
                _say(announce)
            while True:
                left = timeout - (time.perf_counter() - t0)
                if left <= 0:
                    raise CompileTimeout(f"it did not finish within {timeout:.0f} s and was "
                                         "stopped")
                try:
                    code = proc.wait(timeout=min(COMPILE_PROGRESS, left) if announce else
                                     (None if math.isinf(left) else left))
                except subprocess.TimeoutExpired:
                    if announce and time.perf_counter() - t0 < timeout:
                        _say(f"adaptivebook: still compiling, {time.perf_counter() - t0:.0f} s "
                             "(Ctrl-C ends the compiler; ADAPTIVEBOOK_COMPILE=0 skips "
                             "compiling)")
                    continue
                if announce:
                    _say(f"adaptivebook: compiled in {time.perf_counter() - t0:.1f} s")
                return code
        except BaseException as err:
            _end_group(proc)
            if not isinstance(err, _Interrupted):
                raise
            signum = err.signum
    _redeliver(signum)


class CompileTimeout(RuntimeError):
    """A C compile that ran past its time limit (its process group was ended)."""


def compile_library(f: ca.Function, *extra: ca.Function) -> ca.Function | None:
    """``f`` compiled to C, with ``extra`` functions in the same library; None on failure.

    CasADi finds a derivative of an external function by its name in the same
    library (``jac_<name>``), so ``extra`` carries it (the CVODES back end passes
    the DAE's Jacobian this way). Cached on disk as :func:`_compile` is.
    """
    return _compile(f, extra)


def _compile(f: ca.Function, extra: tuple = ()) -> ca.Function | None:
    """``f`` as generated C compiled into a shared library, cached by content; None on failure.

    The C source is CasADi's code generation of ``f`` (and ``extra``); the
    library is built, verified and cached by :func:`build_cached`.
    """
    gen = ca.CodeGenerator(f"{f.name()}.c", {"with_header": False})
    gen.add(f)
    for g in extra:
        gen.add(g)
    size = int(f.n_instructions()) + sum(int(g.n_instructions()) for g in extra)
    return build_cached(f.name(), gen.dump(), lambda data: _works(f, data), size=size)


def build_cached(name: str, source: str, check, flags=("-O1",), size: int = 0,
                 explain: bool = False):
    """The object ``check`` makes of the library compiled from ``source``; None on failure.

    The cache keeps ``NAME_KEY.so`` and ``NAME_KEY.json``: the SHA-256 of the
    C source (and the compiler flags) and of the library. A library is loaded
    only when both match (a damaged or swapped file is rebuilt, never loaded);
    a cache that cannot be written (a file in its place, read-only) gives None
    with a warning. A new library is loaded and called once by ``check(bytes)``
    (``(object, "")`` or ``(None, why)``) before its manifest is written: a
    compiler that exits 0 but writes junk gives None with a warning and leaves
    no manifest (a cached library that no longer loads is rebuilt). The
    compiler runs in a process group of its own, ended whole if the compile is
    interrupted. ``explain=True`` returns ``(object or None, why)`` instead and warns
    of nothing (the caller reports the reason).
    """
    why = []

    def fail(msg, warn=True):
        if explain:
            why.append(msg)
        elif warn:
            warnings.warn(msg, RuntimeWarning, stacklevel=5)

    lib = _build_cached(name, source, check, tuple(flags), size, fail)
    return (lib, why[0] if why else "") if explain else lib


def _build_cached(name, source, check, flags, size, fail):
    cmd = compiler_command()
    if cmd is None:
        fail(f"no C compiler was found ({NO_COMPILER_HINT})", warn=False)
        return None
    cc = " ".join(cmd)
    zig = len(cmd) > 1  # zig's clang: its first shared library builds its C runtime
    cname = f"{name}.c"
    source_hash = _sha256((source if flags == ("-O1",) else
                           source + "\n/* flags: " + " ".join(flags) + " */").encode())
    d = cache_dir()
    so = d / f"{name}_{source_hash[:24]}.so"
    manifest = so.with_suffix(".json")
    data = _verified(so, manifest, source_hash)
    if data is not None:
        lib, _ = check(data)
        if lib is not None:
            return lib
    lib = None
    try:
        d.mkdir(parents=True, exist_ok=True)
        _remove_abandoned_builds(d)
        with tempfile.TemporaryDirectory(dir=d, prefix=_build_prefix()) as tmp:
            (Path(tmp) / cname).write_text(source)
            tmp_so = Path(tmp) / so.name
            # zig runs with a cache folder it can write; its C runtime is built there once
            zig_cache = _zig_cache() if zig else None
            first = (ZIG_FIRST_BUILD if zig and not os.path.isdir(os.path.join(zig_cache, "o"))
                     else 0.0)
            est = compile_seconds(size) + first
            announce = "" if est <= COMPILE_ANNOUNCE else (
                f"adaptivebook: compiling {name!r} to C ({size} instructions: about "
                f"{est:.0f} s with {Path(cmd[0]).name} {' '.join([*cmd[1:], *flags])}, "
                f"measured {COMPILE_COST:g} s per instruction at -O1"
                + (f", and {first:.0f} s once for zig's C runtime" if first else "")
                + "); it is cached for later runs. To "
                "skip compiling, set the environment variable ADAPTIVEBOOK_COMPILE=0 (the "
                "graph then runs interpreted) or ADAPTIVEBOOK_NATIVE=0 (the native back end)")
            try:
                code = _run_compiler([*cmd, *flags, "-fPIC", "-shared", str(Path(tmp) / cname),
                                      "-o", str(tmp_so), "-lm"], announce,
                                     env={**os.environ, "ZIG_GLOBAL_CACHE_DIR": zig_cache}
                                     if zig else None,
                                     timeout=max(COMPILE_TIMEOUT_MIN, COMPILE_TIMEOUT_FACTOR * est))
            except CompileTimeout as err:
                fail(f"the C compiler {cc} did not build {name!r}: {err}", warn=False)
                return None
            if code != 0:
                fail(f"the C compiler {cc} failed on {name!r} (exit code {code})", warn=False)
                return None
            data = _read_regular(tmp_so)
            lib, why = check(data) if data is not None else (None, "it is missing")
            if lib is None:
                fail(f"the C compiler {cc} exited 0 but its library for {name!r} is not "
                     f"usable ({why}); using the interpreted graph, and caching nothing "
                     "(check $CC)")
                return None
            tmp_json = Path(tmp) / manifest.name
            tmp_json.write_text(json.dumps({"source": source_hash,
                                            "binary": _sha256(data)}))
            # atomic: a concurrent compile never sees half a file; a reader that sees
            # a library and a manifest of two different builds rebuilds its own
            os.replace(tmp_so, so)
            os.replace(tmp_json, manifest)
    except OSError as err:
        if lib is not None:  # built and checked; only the cache could not keep it
            return lib
        fail(f"compiled-code cache {d} is not usable ({err}); using the interpreted graph "
             "(set $ADAPTIVEBOOK_CACHE to a writable folder)")
        return None
    return lib


def _build_prefix(pid: int | None = None) -> str:
    """The name start of a build's temporary folder: this host and process, so that a
    later build can tell an abandoned folder (its process is gone) from a running one."""
    host = "".join(c if c.isalnum() else "-" for c in os.uname().nodename)[:40] if hasattr(
        os, "uname") else "host"
    return f".build-{host}-{os.getpid() if pid is None else pid}-"


def _remove_abandoned_builds(d: Path) -> int:
    """Remove the temporary build folders of this host's processes that no longer run.

    A compile killed by SIGKILL (or SIGTERM without a handler) never reaches the
    ``TemporaryDirectory`` clean-up; its folder would stay in the cache forever. Folders
    of other hosts (a shared cache) and of running processes are left alone. Returns
    how many were removed.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from adaptivebook.core.engine import _build_prefix, _remove_abandoned_builds
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> (d / (_build_prefix(pid=2**22 + 7) + "x")).mkdir()  # no such process
    >>> (d / (_build_prefix() + "y")).mkdir()  # this one: running
    >>> _remove_abandoned_builds(d), sorted(p.name[-1] for p in d.iterdir())
    (1, ['y'])
    """
    mine = _build_prefix(pid=0)[:-2]  # ".build-HOST-"
    removed = 0
    for p in d.glob(".build-*"):
        rest = p.name[len(mine):] if p.name.startswith(mine) else ""
        pid = rest.split("-", 1)[0]
        if not pid.isdigit() or not p.is_dir():
            continue
        try:
            os.kill(int(pid), 0)
            continue  # the process runs (or is not ours to signal): its build may go on
        except ProcessLookupError:
            pass
        except (PermissionError, OSError):
            continue
        shutil.rmtree(p, ignore_errors=True)
        removed += not p.exists()
    return removed


def private_copy(name: str, data: bytes, load):
    """``load(path)`` of verified library bytes written to a private file, removed after.

    The cached file may change meanwhile; a loaded library stays mapped.
    """
    fd, path = tempfile.mkstemp(suffix=".so", prefix=f"{name}_")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        return load(path)
    finally:
        with contextlib.suppress(OSError):
            os.unlink(path)


class Function:
    """An expression graph with one flat input and one flat output, fast to call.

    Parameters
    ----------
    name : str
        Its name (in generated code and in messages).
    inputs : sequence of SX
        Scalar or vector symbols, concatenated into the flat input in order.
    outputs : sequence of SX
        Expressions, concatenated into the flat output in order.
    compiled : bool or None
        Compile to C (cached on disk); ``None`` reads ``$ADAPTIVEBOOK_COMPILE``.
        Falls back to the interpreted graph without a working compiler.

    Examples
    --------
    >>> import numpy as np
    >>> from adaptivebook.core.engine import Function, symbols
    >>> x = symbols("x", 2)
    >>> f = Function("f", [x[0], x[1]], [x[0] * x[1], x[0] + 1])
    >>> f([2.0, 3.0]).tolist()
    [6.0, 3.0]
    >>> f.many(np.array([[1.0, 2.0], [3.0, 4.0]])).tolist()
    [[3.0, 8.0], [2.0, 3.0]]
    """

    def __init__(self, name: str, inputs: Sequence, outputs: Sequence, compiled=None):
        inp = ca.vertcat(*[ca.vec(SX(i)) for i in inputs]) if inputs else SX(0, 1)
        out = ca.vertcat(*[ca.vec(SX(o)) for o in outputs]) if outputs else SX(0, 1)
        self._setup(ca.Function(name, [inp], [out]), compiled)

    @classmethod
    def _from_casadi(cls, f: ca.Function, compiled=None) -> Function:
        self = cls.__new__(cls)
        self._setup(f, compiled)
        return self

    def fresh(self) -> Function:
        """The same graph (and compiled code) with buffers of its own.

        A Function's buffers are shared by its callers: one Function per thread
        (or per simultaneous simulation) keeps concurrent evaluations apart.
        """
        other = Function.__new__(Function)
        other.graph, other.compiled = self.graph, self.compiled
        other._bind(self._run, self._fmaps)
        return other

    def _setup(self, f: ca.Function, compiled):
        self.graph = f
        if compiled is None:
            compiled = env_flag("ADAPTIVEBOOK_COMPILE")
        self.compiled = False
        run = f
        if compiled:
            c = _compile(f)
            if c is not None:
                run, self.compiled = c, True
        self._bind(run)

    def _bind(self, run: ca.Function, fmaps=None):
        self._run = run
        self._fmaps = {} if fmaps is None else fmaps  # mapped graphs, shared by fresh copies
        f = run
        self.n_in, self.n_out = f.nnz_in(0), f.nnz_out(0)
        self._in = np.zeros(self.n_in)
        self._out = np.zeros(self.n_out)
        self._buf, self._trigger = run.buffer()
        self._buf.set_arg(0, memoryview(self._in))
        self._buf.set_res(0, memoryview(self._out))
        self._maps = {}

    @property
    def name(self) -> str:
        return self.graph.name()

    def size(self) -> int:
        """Number of instructions of the graph (its cost per evaluation)."""
        return int(self.graph.n_instructions())

    def __call__(self, values) -> np.ndarray:
        """Evaluate at one point; returns a new array of the flat output."""
        self._in[:] = values
        self._trigger()
        return self._out.copy()

    def call_into(self, values) -> np.ndarray:
        """Evaluate at one point into the shared output array (valid until the next call)."""
        self._in[:] = values
        self._trigger()
        return self._out

    @property
    def inbuf(self) -> np.ndarray:
        """The input buffer: fill it, then :meth:`trigger` (the fastest path)."""
        return self._in

    @property
    def outbuf(self) -> np.ndarray:
        return self._out

    def trigger(self) -> None:
        """Evaluate the graph on the input buffer (:attr:`inbuf`) into the output buffer."""
        self._trigger()

    #: columns per mapped call in :meth:`many` (one mapped Function reused for any T)
    CHUNK = 512
    #: up to this many columns :meth:`many` uses a small mapped Function (a chunk costs ~0.13 ms)
    FEW = 16

    def _mapped(self, C: int):
        """A ``C``-column map of the Function with its own buffers (built on first use)."""
        if self._maps.get(C) is None:  # called through buffers (no DM copies)
            fm = self._fmaps.get(C)
            if fm is None:  # the mapped graph is immutable: built once for all copies
                fm = self._fmaps[C] = self._run.map(C)
            xin, xout = np.zeros(C * self.n_in), np.zeros(C * self.n_out)
            buf, trig = fm.buffer()
            buf.set_arg(0, memoryview(xin))
            buf.set_res(0, memoryview(xout))
            self._maps[C] = (fm, buf, trig, xin.reshape(C, self.n_in), xout.reshape(C, self.n_out))
        return self._maps[C]

    def many(self, values: np.ndarray) -> np.ndarray:
        """Evaluate on many points: ``values`` of shape ``(n_in, T)`` -> ``(n_out, T)``."""
        values = np.asarray(values, dtype=float)
        T = values.shape[1]
        out = np.empty((self.n_out, T))
        C = self.FEW if T <= self.FEW else self.CHUNK
        _, _, trig, xin, xout = self._mapped(C)
        for a in range(0, T, C):
            b = min(a + C, T)
            xin[:b - a] = values[:, a:b].T
            if b - a < C:
                xin[b - a:] = values[:, b - 1]
            trig()
            out[:, a:b] = xout[:b - a].T
        return out

    def jacobian(self, name: str | None = None, compiled=None) -> Function:
        """The Jacobian of the flat output with respect to the flat input (dense, row-major)."""
        x = self.graph.sx_in(0)
        y = self.graph.call([x])[0]
        J = ca.densify(ca.jacobian(y, x))
        f = ca.Function(name or self.name + "_jac", [x], [ca.vec(J.T)])
        return Function._from_casadi(f, self.compiled if compiled is None else compiled)

    def __reduce__(self):
        return (_restore, (self.graph.serialize(), self.compiled))

    def __copy__(self):
        return self

    def __deepcopy__(self, memo):
        return _restore(self.graph.serialize(), self.compiled)

    def __repr__(self) -> str:
        kind = "compiled" if self.compiled else "interpreted"
        return (f"Function({self.name!r}: {self.n_in} inputs -> {self.n_out} outputs, "
                f"{self.size()} instructions, {kind})")


def _restore(serialized: str, compiled: bool) -> Function:
    return Function._from_casadi(ca.Function.deserialize(serialized), compiled)
