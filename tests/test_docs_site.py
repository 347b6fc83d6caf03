"""The documentation site: strict build, then every page checked in a real browser.

The site is built with ``mkdocs build --strict`` into a temporary directory,
served from 127.0.0.1 on a free port (http.server in a thread), and every page
is opened in headless Chromium (Debian's /usr/bin/chromium and
/usr/bin/chromedriver, driven by selenium). For each page the test checks:

* no raw ``$...$``, ``$$``, ``\\(``, ``\\[`` math left in the visible text once
  MathJax has finished (``MathJax.startup.promise``), and no MathJax error;
* every ``<img>`` loaded (``naturalWidth > 0``);
* no SEVERE entry in the browser console log (JavaScript errors, failed loads);
* no request to an address outside localhost (performance log and the
  Performance resource-timing entries: only 127.0.0.1/localhost, data:, blob:
  and about: are allowed);
* every internal link (same host) answers HTTP 200 from the local server, and
  its ``#fragment``, if any, exists on the target page.

A screenshot of the Section V notebook page is saved to
tests/artifacts/section5.png. Without Chromium, chromedriver or selenium the
browser test is skipped, except under CI=true, where that is a failure.
"""

from __future__ import annotations

import functools
import http.server
import json
import os
import re
import shutil
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.parse
import urllib.request
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
ARTIFACTS = ROOT / "tests" / "artifacts"
CHROMIUM = "/usr/bin/chromium"
CHROMEDRIVER = "/usr/bin/chromedriver"
IN_CI = os.environ.get("CI", "").lower() == "true"
SECTION5_PAGE = "notebooks/07_section5_wing_rock/"

ALLOWED_SCHEMES = ("data:", "blob:", "about:", "chrome-error:")
LOCAL_HOSTS = {"127.0.0.1", "localhost"}


def _missing(what: str):
    """Skip (outside CI) or fail (CI=true) because a browser piece is missing."""
    msg = f"docs browser test needs {what}"
    if IN_CI:
        pytest.fail(msg + " (CI=true: a missing browser is a failure)")
    pytest.skip(msg + " (install: apt-get install -y chromium chromium-driver; "
                "pip install -e '.[docs]')")


# --------------------------------------------------------------------------- build


@pytest.fixture(scope="module")
def built_site(tmp_path_factory):
    """Run ``mkdocs build --strict`` into a temporary directory; return (dir, log)."""
    try:
        import mkdocs  # noqa: F401
    except ImportError:
        _missing("mkdocs (the docs extra)")
    site = tmp_path_factory.mktemp("site")
    cmd = [sys.executable, "-m", "mkdocs", "build", "--strict", "--clean",
           "--config-file", str(ROOT / "mkdocs.yml"), "--site-dir", str(site)]
    t0 = time.monotonic()
    env = dict(os.environ, NO_MKDOCS_2_WARNING="1")  # the theme's end-of-life banner
    proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    log = proc.stdout + proc.stderr
    if proc.returncode != 0:
        pytest.fail(f"mkdocs build --strict failed (exit {proc.returncode}):\n{log}")
    print(f"mkdocs build --strict: {time.monotonic() - t0:.1f} s")
    return site, log


def test_build_strict_has_no_warnings(built_site):
    _, log = built_site
    bad = [ln for ln in log.splitlines() if re.match(r"\s*(WARNING|ERROR)\b", ln)]
    assert not bad, "mkdocs printed warnings:\n" + "\n".join(bad)


def _pages(site: Path) -> list[str]:
    """Every HTML page of the built site, as a URL path relative to the root."""
    out = []
    for p in sorted(site.rglob("*.html")):
        rel = p.relative_to(site).as_posix()
        out.append(rel[: -len("index.html")] if rel.endswith("index.html") else rel)
    return out


# --------------------------------------------------------------------------- server


class _QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args):  # keep pytest output clean
        pass


@pytest.fixture(scope="module")
def server(built_site):
    site, _ = built_site
    handler = functools.partial(_QuietHandler, directory=str(site))
    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=httpd.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{httpd.server_address[1]}/"
    finally:
        httpd.shutdown()
        httpd.server_close()
        thread.join(5)


# --------------------------------------------------------------------------- browser


@pytest.fixture(scope="module")
def driver(tmp_path_factory):
    try:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service
    except ImportError:
        _missing("selenium (the docs extra)")
    for exe in (CHROMIUM, CHROMEDRIVER):
        if not (os.path.isfile(exe) and os.access(exe, os.X_OK)):
            _missing(exe)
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
        _missing(f"a working Chromium/chromedriver ({type(exc).__name__}: {exc})")
    drv.set_page_load_timeout(60)
    drv.set_script_timeout(60)
    try:
        yield drv
    finally:
        drv.quit()
        shutil.rmtree(profile, ignore_errors=True)


# Visible text outside code, scripts and typeset math.
_VISIBLE_TEXT_JS = r"""
const skip = 'script,style,noscript,textarea,pre,code,mjx-container,mjx-assistive-mml,svg';
const walker = document.createTreeWalker(document.body, NodeFilter.SHOW_TEXT);
const parts = [];
let node;
while ((node = walker.nextNode())) {
  const el = node.parentElement;
  if (!el || el.closest(skip)) continue;
  if (el.checkVisibility && !el.checkVisibility({visibilityProperty: true})) continue;
  parts.push(node.nodeValue);
}
return parts.join(' ');
"""

_WAIT_MATHJAX_JS = r"""
const done = arguments[arguments.length - 1];
if (!window.MathJax || !MathJax.startup || !MathJax.startup.promise) {
  done('MathJax is not loaded on this page');
  return;
}
MathJax.startup.promise.then(() => done('ok'), (e) => done('MathJax failed: ' + e));
"""

_WAIT_IMAGES_JS = r"""
const done = arguments[arguments.length - 1];
window.scrollTo(0, document.body.scrollHeight);
const imgs = Array.from(document.images);
for (const img of imgs) { img.loading = 'eager'; }
const t0 = Date.now();
(function poll() {
  if (imgs.every((i) => i.complete) || Date.now() - t0 > 15000) {
    window.scrollTo(0, 0);
    done(imgs.map((i) => ({src: i.currentSrc || i.src, complete: i.complete,
                           w: i.naturalWidth})));
  } else { setTimeout(poll, 50); }
})();
"""

_RAW_MATH = [
    (re.compile(r"\$\$"), "$$"),
    (re.compile(r"\$[^$\s][^$]*?\$"), "$...$"),
    (re.compile(r"\\\(|\\\)"), r"\( \)"),
    (re.compile(r"\\\[|\\\]"), r"\[ \]"),
    (re.compile(r"\\begin\{"), r"\begin{"),
]


def _raw_math(text: str) -> list[str]:
    found = []
    for rx, label in _RAW_MATH:
        for m in rx.finditer(text):
            a, b = max(0, m.start() - 40), min(len(text), m.end() + 40)
            found.append(f"{label}: ...{text[a:b]!r}...")
    return found[:5]


def _is_local(url: str) -> bool:
    if url.startswith(ALLOWED_SCHEMES):
        return True
    parts = urllib.parse.urlsplit(url)
    return parts.scheme in ("http", "https", "ws", "wss") and parts.hostname in LOCAL_HOSTS


def _requested_urls(drv) -> list[str]:
    """Requests the page made: DevTools performance log plus resource timing."""
    urls = []
    for entry in drv.get_log("performance"):
        try:
            msg = json.loads(entry["message"])["message"]
        except (KeyError, ValueError):
            continue
        if msg.get("method") == "Network.requestWillBeSent":
            urls.append(msg["params"]["request"]["url"])
        elif msg.get("method") == "Network.webSocketCreated":
            urls.append(msg["params"]["url"])
    urls += drv.execute_script(
        "return performance.getEntriesByType('resource').map(e => e.name)"
        ".concat(performance.getEntriesByType('navigation').map(e => e.name));")
    return urls


def _ids_of(html: str) -> set[str]:
    return set(re.findall(r"""\b(?:id|name)=["']([^"']+)["']""", html))


def _fetch(url: str) -> tuple[int, str]:
    try:
        with urllib.request.urlopen(url, timeout=20) as r:
            body = r.read()
            ctype = r.headers.get("Content-Type", "")
            return r.status, body.decode("utf-8", "replace") if "html" in ctype else ""
    except urllib.error.HTTPError as e:
        return e.code, ""


def test_every_page_in_browser(built_site, server, driver):
    site, _ = built_site
    pages = _pages(site)
    assert "" in pages, "the site has no index page"
    assert SECTION5_PAGE in pages, f"the Section V notebook page {SECTION5_PAGE} is missing"
    host = urllib.parse.urlsplit(server).netloc
    problems: dict[str, list[str]] = {}
    links: dict[str, dict[str, str]] = {}  # target (no fragment) -> {fragment: source page}
    t0 = time.monotonic()

    driver.get("about:blank")
    driver.get_log("browser")
    driver.get_log("performance")

    for page in pages:
        url = server + page
        bad: list[str] = []
        driver.get(url)
        status = driver.execute_async_script(_WAIT_MATHJAX_JS)
        if status != "ok":
            bad.append(status)
        errors = driver.execute_script(
            "return document.querySelectorAll("
            "'mjx-merror, [data-mml-node=\"merror\"]').length")
        if errors:
            bad.append(f"{errors} MathJax error(s) (e.g. an undefined TeX macro)")
        for snippet in _raw_math(driver.execute_script(_VISIBLE_TEXT_JS)):
            bad.append(f"raw math left unrendered: {snippet}")
        for img in driver.execute_async_script(_WAIT_IMAGES_JS):
            if not img["complete"] or img["w"] <= 0:
                bad.append(f"image not loaded: {img['src'][:120]}")
        for entry in driver.get_log("browser"):
            if entry.get("level") == "SEVERE":
                bad.append(f"console error: {entry.get('message', '')[:300]}")
        for req in _requested_urls(driver):
            if not _is_local(req):
                bad.append(f"request outside localhost: {req[:200]}")
        for href in driver.execute_script(
                "return Array.from(document.querySelectorAll('a[href]')).map(a => a.href)"):
            parts = urllib.parse.urlsplit(href)
            if parts.scheme in ("http", "https") and parts.netloc == host:
                target = urllib.parse.urlunsplit(parts._replace(fragment=""))
                links.setdefault(target, {}).setdefault(
                    urllib.parse.unquote(parts.fragment), page or "index")
        if page == SECTION5_PAGE:
            ARTIFACTS.mkdir(parents=True, exist_ok=True)
            height = driver.execute_script("return document.body.scrollHeight")
            driver.set_window_size(1280, max(1000, min(int(height), 12000)))
            driver.save_screenshot(str(ARTIFACTS / "section5.png"))
            driver.set_window_size(1280, 1000)
        if bad:
            problems[page or "index"] = bad

    for target, fragments in sorted(links.items()):
        code, html = _fetch(target)
        if code != 200:
            source = next(iter(fragments.values()))
            problems.setdefault(f"links on {source}", []).append(f"{target} -> HTTP {code}")
            continue
        ids = _ids_of(html) if html else set()
        for fragment, source in fragments.items():
            if fragment and html and fragment not in ids:
                problems.setdefault(f"links on {source}", []).append(
                    f"{target}#{fragment}: no such anchor")

    print(f"browser check: {len(pages)} pages, {len(links)} internal links, "
          f"{time.monotonic() - t0:.1f} s")
    assert not problems, "site problems:\n" + "\n".join(
        f"[{page}]\n  " + "\n  ".join(items) for page, items in problems.items())
    assert (ARTIFACTS / "section5.png").stat().st_size > 10_000
