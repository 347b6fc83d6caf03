import os

import matplotlib

matplotlib.use("Agg")
os.environ.setdefault("MPLBACKEND", "Agg")


# --------------------------------------------------------------------------- docs site
# The built site and the browser, shared by tests/test_docs_site*.py and
# tests/test_docs_copy_texts.py. The site is built once per test run, also under
# xdist: the first worker that asks builds it into the run's shared temporary
# directory (under a file lock), the others wait for it and read the same folder
# (without xdist this took one build per test file; on a machine with no figure
# cache a build re-runs every notebook for the 2x figures, ~4 min of CPU).

import functools  # noqa: E402
import http.server  # noqa: E402
import json  # noqa: E402
import shutil  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import threading  # noqa: E402
import time  # noqa: E402
from contextlib import contextmanager  # noqa: E402
from pathlib import Path  # noqa: E402

import pytest  # noqa: E402

try:
    import fcntl  # noqa: E402
except ImportError:  # not POSIX: each xdist worker builds the site for itself
    fcntl = None

DOCS_ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = "/usr/bin/chromium"
CHROMEDRIVER = "/usr/bin/chromedriver"
IN_CI = os.environ.get("CI", "").lower() == "true"


def docs_missing(what: str):
    """Skip (outside CI) or fail (CI=true) because a piece of the docs tests is missing."""
    msg = f"docs browser test needs {what}"
    if IN_CI:
        pytest.fail(msg + " (CI=true: a missing browser is a failure)")
    pytest.skip(msg + " (install: apt-get install -y chromium chromium-driver; "
                "pip install -e '.[docs]')")


@contextmanager
def _exclusive(lock: Path):
    """Hold an exclusive lock on ``lock`` (a file) across processes (POSIX; else no lock)."""
    if fcntl is None:
        yield
        return
    with open(lock, "w") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


@pytest.fixture(scope="session")
def built_site(tmp_path_factory):
    """Run ``mkdocs build --strict`` once for the test run; return (dir, log).

    With ``ADAPTIVEBOOK_SITE_DIR`` set, that already built site is checked
    instead (no build; the strict-build test is then skipped).
    """
    prebuilt = os.environ.get("ADAPTIVEBOOK_SITE_DIR")
    if prebuilt:
        return Path(prebuilt), None
    try:
        import mkdocs  # noqa: F401
    except ImportError:
        docs_missing("mkdocs (the docs extra)")
    base = tmp_path_factory.getbasetemp()
    shared = base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base  # pytest-N/
    if fcntl is None:
        shared = base  # no lock, no sharing
    site, record = shared / "docs-site", shared / "docs-site.json"
    with _exclusive(shared / "docs-site.lock"):
        if not record.exists():
            cmd = [sys.executable, "-m", "mkdocs", "build", "--strict", "--clean",
                   "--config-file", str(DOCS_ROOT / "mkdocs.yml"), "--site-dir", str(site)]
            t0 = time.monotonic()
            env = dict(os.environ, NO_MKDOCS_2_WARNING="1")  # the theme's end-of-life banner
            proc = subprocess.run(cmd, cwd=DOCS_ROOT, env=env, capture_output=True, text=True,
                                  timeout=900)
            record.write_text(json.dumps({
                "returncode": proc.returncode, "log": proc.stdout + proc.stderr,
                "seconds": time.monotonic() - t0,
                "by": os.environ.get("PYTEST_XDIST_WORKER", "main")}), encoding="utf-8")
        info = json.loads(record.read_text(encoding="utf-8"))
    if info["returncode"] != 0:
        pytest.fail(f"mkdocs build --strict failed (exit {info['returncode']}):\n{info['log']}")
    print(f"mkdocs build --strict: {info['seconds']:.1f} s (built by {info['by']})")
    return site, info["log"]


class QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args):  # keep pytest output clean
        pass


@pytest.fixture(scope="module")
def server(built_site):
    """The built site over http from 127.0.0.1 (a free port, a thread)."""
    site, _ = built_site
    handler = functools.partial(QuietHandler, directory=str(site))
    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=httpd.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{httpd.server_address[1]}/"
    finally:
        httpd.shutdown()
        httpd.server_close()
        thread.join(5)


@pytest.fixture(scope="module")
def driver(tmp_path_factory):
    """Headless Chromium (selenium), one per test file, reused by its tests."""
    try:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service
    except ImportError:
        docs_missing("selenium (the docs extra)")
    for exe in (CHROMIUM, CHROMEDRIVER):
        if not (os.path.isfile(exe) and os.access(exe, os.X_OK)):
            docs_missing(exe)
    profile = tmp_path_factory.mktemp("chromium-profile")
    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for arg in ("--headless", "--no-sandbox", "--disable-gpu",
                "--disable-background-networking", "--disable-quic", "--no-first-run",
                "--disable-component-update", "--disable-sync",
                "--disable-dev-shm-usage", "--window-size=1280,1000",
                f"--user-data-dir={profile}"):
        opts.add_argument(arg)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL", "performance": "ALL"})
    try:
        drv = webdriver.Chrome(service=Service(executable_path=CHROMEDRIVER), options=opts)
    except Exception as exc:  # a broken install is "missing" too
        docs_missing(f"a working Chromium/chromedriver ({type(exc).__name__}: {exc})")
    drv.set_page_load_timeout(60)
    drv.set_script_timeout(60)
    try:
        yield drv
    finally:
        drv.quit()
        shutil.rmtree(profile, ignore_errors=True)


# --------------------------------------------------------------------------- docs site: order
# Under ``-n auto --dist loadfile`` each test file is a unit of work, and xdist gives each
# worker two units at the start (the first and third to one, the second and fourth to the
# other), then the next one in line whenever it is down to one. xdist would sort the units
# by their number of tests, which put the site's files (few tests, minutes each) at the end
# of the run: the long pole (a full run, 2026-12-24: the site build began 11 min in).
# pyproject's addopts turn that off (--no-loadscope-reorder) and the order is set here:
# worker 1 builds the site and opens every page (test_docs_site.py), then a short file;
# worker 2 runs the notebooks' parameter runs (minutes, no site) while the site is built,
# then the other browser checks (test_docs_site_browser.py); then the copy texts and every
# other file by number of tests (xdist's order). Without xdist it is only an order.
_SITE_FIRST = "tests/test_docs_site.py"
_WHILE_BUILDING = "tests/test_notebook_parameters.py"
_SITE_LATER = ("tests/test_docs_site_browser.py", "tests/test_docs_copy_texts.py")


def pytest_collection_modifyitems(session, config, items):
    files: dict[str, list] = {}
    for item in items:
        files.setdefault(item.nodeid.split("::", 1)[0], []).append(item)
    if _SITE_FIRST not in files:
        return
    first = files.pop(_SITE_FIRST)
    later = [files.pop(name) for name in _SITE_LATER if name in files]
    rest = sorted(files.values(), key=len, reverse=True)  # stable: ties keep their order
    cover = files.pop(_WHILE_BUILDING, None) if _WHILE_BUILDING in files else None
    rest = [g for g in rest if g is not cover]
    if cover is None and rest:
        cover = rest.pop(0)
    short = [rest.pop(min(range(len(rest)), key=lambda i: len(rest[i])))] if rest else []
    order = [first] + ([cover] if cover else []) + short + later + rest
    items[:] = [item for group in order for item in group]
