"""The documentation site: strict build, then every page checked in a real browser.

The build (once for the whole test run, also under xdist), the local server
and the browser are fixtures of tests/conftest.py. The browser checks that do
not open every page (phone navigation, ``file://``, search, JavaScript off in
the browser, paint times, contrast, 404) are in tests/test_docs_site_browser.py,
so that xdist runs them beside this file's pass over every page.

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

Further checks (issue 8, item 4: a phone, a projector, a folder):

* every displayed equation is at least 10 px wide, at 1280 px (every page) and
  at 400 px (every page with displayed math): Material's narrow-screen rule
  once squeezed MathJax's SVG to 1 px;
* from ``file://`` (no server): every navigation link names an existing
  ``.html`` file (not a directory), pages render their math and figures, and
  the search box finds a word;
* notebook pages at 1024 px: no code cell scrolls sideways, no printed output
  line is wrapped (no "1.2 / 08e-12"), the page itself never scrolls sideways;
* notebook pages' HTML: under 300 KB each, no inline ``<style>``, no base64
  figures, every image with real alt text (never nbconvert's placeholder), a
  download link to an existing ``.ipynb``; the whole site under 8 MB;
* API pages: no private ``_name`` parameter in a signature, defaults as in the
  code (``prefix='ctrl_'``, ``direction=None``), docstring math typeset.

Formulas at every width (issue 20, item 1), over http (every page with math)
and from ``file://`` (the heaviest pages), at 360, 400, 1280 and 1920 px:

* no formula (inline or displayed) rendered below 95 % of its natural size
  (the rendered font size of MathJax's CommonHTML output, times any scaling
  of its box, against the size MathJax gave it: its container's font-size
  relative to the surrounding text): the theme once scaled MathJax's SVG
  output to 20 %;
* no page wider than the viewport (MathJax's hidden MathML copy and long
  inline formulas once made pages scroll sideways);
* every displayed formula in exactly one scroll box when it is wider than
  its column (never two nested ones, never none), and no formula in a box
  that scrolls vertically (a 1 px overflow once put scroll bars beside the
  notebooks' printed formulas).

No page loads MathJax: every formula is typeset when the site is built
(docs/_hooks/math_render.py). Issue 29, item 1:

* with JavaScript off, at 360 and 1280 px, every page shows no raw TeX and
  the same number of typeset formulas as with JavaScript on;
* the three heaviest pages (Errata, Tracking, Limitations) at 360 px with a
  4x slower CPU (DevTools' Emulation.setCPUThrottlingRate): the first
  contentful and largest contentful paint are printed, and the formulas are
  there at the first paint (no typesetting after it).
"""

from __future__ import annotations

import http.server
import json
import os
import re
import sys
import time
import urllib.error
import urllib.parse
import urllib.request
from html.parser import HTMLParser
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
ARTIFACTS = ROOT / "tests" / "artifacts"
CHROMIUM = "/usr/bin/chromium"
CHROMEDRIVER = "/usr/bin/chromedriver"
IN_CI = os.environ.get("CI", "").lower() == "true"
SECTION5_PAGE = "notebooks/07_section5_wing_rock.html"
PLACEHOLDER_ALT = "No description has been provided for this image"
MIN_EQUATION_PX = 10
FORMULA_WIDTHS = (360, 400, 1280, 1920)  # phone, small phone, desktop, projector
MIN_FORMULA_SCALE = 0.95
HEAVIEST_PAGE = "theory-tracking.html"
FILE_FORMULA_PAGES = ("theory.html", HEAVIEST_PAGE, "theory-tracking-nussbaum.html",
                      "errata.html", "equations.html", "notebooks/05_theorem1_backstepping.html")
# bytes of HTML per notebook page. 300 KB while pages carried TeX for MathJax to typeset in
# the browser; the formulas typeset at build time (CommonHTML + the hidden MathML copy) made
# notebook 05 434 KB (it has 300 formulas), and the browser no longer loads 0.9 MB of MathJax.
MAX_NOTEBOOK_PAGE = 500_000
# bytes, the whole site (copied onto classroom machines). Back to 8 MB (it was raised to
# 9 MB at 8.62 MB): the search index is shipped once (-0.60 MB), MathJax writes CommonHTML
# instead of SVG (-0.59 MB of font), while the notebook figures are 2x WebP (+0.2 MB).
# Issue 29: formulas typeset when the site is built add 4.0 MB of HTML (4,222 formulas as
# CommonHTML with their MathML) and remove MathJax's JavaScript (0.6 MB); every page's
# transfer is smaller (no MathJax), the folder is larger; plus the examples bundle
# (downloads/adaptivebook-examples.zip, 1.17 MB: the notebooks with their figures).
# Issues 25 and 28 added pages, not weight per page: four API pages (laws.registry,
# laws.regulation_claims, sim.fused, apps.lab: 0.45 MB typeset), the how-to "Write your own
# law" (0.14 MB), four handouts, the explorer's static figures in notebooks 05-07; measured
# 14.25 MB in all (12.96 MB without the examples bundle). Issues 26, 27, 29 and 30 added
# pages again, not weight per page (the heaviest notebook page is unchanged, 432 KB): the
# how-to "Your own plant, signals and reference", the API sections of integration.native,
# integration.compiled and laws.export, a docstring for 150 public objects; the search
# index grew from 678 to 811 KB with them; measured 14.59 MB in all.
MAX_SITE = 15_000_000
HEAVY_PAGES = ("errata.html", "theory-tracking.html", "limitations.html")
HIRES = 2  # notebook figures: pixels per CSS px (docs/_hooks/notebooks.py, hires_figures)

ALLOWED_SCHEMES = ("data:", "blob:", "about:", "chrome-error:")
LOCAL_HOSTS = {"127.0.0.1", "localhost"}


# --------------------------------------------------------------------------- build
# built_site, server and driver: tests/conftest.py (one build for the whole test run)


def test_build_strict_has_no_warnings(built_site):
    _, log = built_site
    if log is None:
        pytest.skip("ADAPTIVEBOOK_SITE_DIR: a site built elsewhere is checked")
    bad = [ln for ln in log.splitlines() if re.match(r"\s*(WARNING|ERROR)\b", ln)]
    assert not bad, "mkdocs printed warnings:\n" + "\n".join(bad)


def _pages(site: Path) -> list[str]:
    """Every HTML page of the built site, as a URL path relative to the root."""
    return [p.relative_to(site).as_posix() for p in sorted(site.rglob("*.html"))]


#: the pages whose own checks are in this module's half of the browser pass
ANCHOR_PAGES = ("index.html", "theory.html", SECTION5_PAGE)
#: this module's half of the browser pass (tests/test_docs_site_pages.py opens half 1, so that
#: the two halves, about 60 s each, run on two xdist workers side by side)
PAGE_HALF = 0


def _half(pages: list[str], half: int) -> list[str]:
    """Every other page (the anchor pages in half 0): the share of one half of the pass."""
    rest = [p for p in pages if p not in ANCHOR_PAGES]
    return ([p for p in ANCHOR_PAGES if p in pages] if half == 0 else []) + rest[half::2]


def _notebook_pages(site: Path) -> list[str]:
    return [p for p in _pages(site) if p.startswith("notebooks/")]


# --------------------------------------------------------------------------- server


class _QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args):  # keep pytest output clean
        pass


# --------------------------------------------------------------------------- browser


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

# Formulas are typeset when the site is built (docs/_hooks/math_render.py): a page
# has typeset math ("ok"), no math ("none"), or, wrongly, MathJax of its own.
_WAIT_MATHJAX_JS = r"""
const done = arguments[arguments.length - 1];
if (window.MathJax || document.querySelector('script[src*="mathjax"]')) {
  done('the page loads MathJax (formulas are typeset when the site is built)');
  return;
}
done(document.querySelector('mjx-container') ? 'ok' : 'none');
"""

# Formulas at this width: scale against natural size, page width, scroll boxes.
_FORMULA_JS = r"""
const minScale = arguments[0];
const out = {formulas: 0, displayed: 0, min: null, problems: []};
const W = document.documentElement.clientWidth;
const page = document.scrollingElement.scrollWidth;
if (page > W + 1) out.problems.push('the page is ' + page + ' px wide in a ' + W + ' px viewport');
const label = (c) => ((c.closest('.arithmatex') || c).textContent || '').slice(0, 50);
for (const c of document.querySelectorAll('mjx-container')) {
  out.formulas++;
  // MathJax's CommonHTML output: the formula is text in MathJax's fonts, at the
  // size MathJax chose (the container's inline font-size, a percentage of the
  // surrounding text that matches its x-height). Its rendered size: the
  // computed font size of mjx-math, times any scaling of it or an ancestor
  // (CSS transform, zoom).
  const math = c.querySelector(':scope > mjx-math');
  if (!math || c.getAttribute('jax') !== 'CHTML') {
    out.problems.push('a formula without CommonHTML output: ' + label(c)); continue;
  }
  const pct = /^([\d.]+)%$/.exec(c.style.fontSize || '100%');
  const natural = parseFloat(getComputedStyle(c.parentElement).fontSize) * parseFloat(pct[1]) / 100;
  const box = math.getBoundingClientRect();
  let boxScale = 1;
  for (let e = math; e && e !== document.documentElement; e = e.parentElement) {
    const cs = getComputedStyle(e);
    const m = /^matrix\(([-\d.e]+), ([-\d.e]+)/.exec(cs.transform);
    if (m) boxScale *= Math.hypot(parseFloat(m[1]), parseFloat(m[2]));
    if (cs.zoom && cs.zoom !== 'normal') boxScale *= parseFloat(cs.zoom) || 1;
  }
  const scale = parseFloat(getComputedStyle(math).fontSize) * boxScale / natural;
  if (out.min === null || scale < out.min) out.min = scale;
  if (scale < minScale) {
    out.problems.push('rendered at ' + Math.round(scale * 100) + ' % of its size: ' + label(c));
  }
  const article = c.closest('.md-content');  // the sidebars scroll by design
  for (let e = c; article && e && e !== article; e = e.parentElement) {
    const oy = getComputedStyle(e).overflowY;
    if ((oy === 'auto' || oy === 'scroll') && e.scrollHeight > e.clientHeight + 1) {
      out.problems.push('in a box that scrolls vertically (' + e.tagName.toLowerCase() + '.'
                        + String(e.className).split(' ')[0] + '): ' + label(c));
      break;
    }
  }
  if (c.getAttribute('display') !== 'true') continue;
  out.displayed++;
  const boxes = [];
  for (let e = c; e && e !== document.body; e = e.parentElement) {
    const ox = getComputedStyle(e).overflowX;
    if ((ox === 'auto' || ox === 'scroll') && e.scrollWidth > e.clientWidth + 1) boxes.push(e);
  }
  const wide = box.width > c.parentElement.clientWidth + 1;
  if (boxes.length > 1) {
    out.problems.push(boxes.length + ' nested scroll boxes around: ' + label(c));
  } else if (wide && boxes.length === 0) {
    out.problems.push('wider than its column and in no scroll box: ' + label(c));
  }
  for (const b of boxes) {
    if (b.getBoundingClientRect().right > W + 1) {
      out.problems.push('its scroll box reaches beyond the viewport: ' + label(c));
    }
  }
}
return out;
"""


def _formulas_at(drv, widths, where: str) -> tuple[list[str], dict[int, float]]:
    """Measure the loaded page's formulas at each width; (problems, min scale per width)."""
    problems, scales = [], {}
    for width in widths:
        res = _formulas_once(drv, width)
        if res["min"] is not None:
            scales[width] = res["min"]
        problems += [f"[{where}] {width} px: {p}" for p in res["problems"][:8]]
    return problems, scales


def _formulas_once(drv, width: int) -> dict:
    """The loaded page at ``width`` px, once math-fit.js has re-measured: _FORMULA_JS's result.

    A page measured wider than the viewport is measured again (up to 1.5 s later): a CI
    run once caught errata.html 1327 px wide at 1280 px in the middle of a reflow after
    the resize from 400 px, an HTML identical to one measured at 1265 px; an overflow that
    is real is still there on the last measurement.
    """
    _width_settled(drv, width)
    res = drv.execute_script(_FORMULA_JS, MIN_FORMULA_SCALE)
    for _ in range(5):
        if not any("px wide in a" in p for p in res["problems"]):
            break
        time.sleep(0.3)
        res = drv.execute_script(_FORMULA_JS, MIN_FORMULA_SCALE)
    return res


# A resize listener of the test's own: the time of the last resize event, to
# tell a math-fit.js measurement after it (its performance mark) from one before.
_WATCH_RESIZE_JS = r"""
if (!window.__abWatch) {
  window.__abWatch = true;
  window.__abResize = null;
  window.addEventListener('resize', () => { window.__abResize = performance.now(); });
}
return performance.getEntriesByName('math-fit-done').length > 0;
"""
_FIT_AFTER_RESIZE_JS = r"""
const last = window.__abResize;
return last === null || performance.getEntriesByName('math-fit-done').some(
  (m) => m.startTime > last);
"""


def _width_settled(drv, width: int, height: int = 1000) -> None:
    """``_set_width``, then wait until math-fit.js has measured the inline formulas again.

    The page's resize handler re-measures 100 ms after the last resize event and
    leaves a performance mark ("math-fit-done"); a page without the script
    gets a fixed 0.3 s.
    """
    fits = drv.execute_script(_WATCH_RESIZE_JS)
    _set_width(drv, width, height)
    if not fits:
        time.sleep(0.3)
        return
    t0 = time.monotonic()
    while not drv.execute_script(_FIT_AFTER_RESIZE_JS):
        if time.monotonic() - t0 > 10:
            raise AssertionError(f"math-fit.js did not measure again at {width} px")
        time.sleep(0.03)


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
                           w: i.naturalWidth, alt: i.getAttribute('alt')})));
  } else { setTimeout(poll, 50); }
})();
"""

# Displayed equations narrower than the minimum (the SVG is what is seen).
_NARROW_EQUATIONS_JS = r"""
const min = arguments[0];
const out = [];
for (const c of document.querySelectorAll('mjx-container[display="true"]')) {
  const math = c.querySelector('mjx-math');
  const w = (math || c).getBoundingClientRect().width;
  if (w < min) {
    const tex = (c.closest('.arithmatex') || c.parentElement || c).textContent || '';
    out.push({w: Math.round(w * 10) / 10, near: tex.slice(0, 60)});
  }
}
return {count: document.querySelectorAll('mjx-container[display="true"]').length, narrow: out};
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


def _set_width(drv, width: int, height: int = 1000) -> None:
    """Make the page's viewport ``width`` CSS px wide and wait until it is."""
    drv.set_window_size(width, height)
    t0 = time.monotonic()
    while time.monotonic() - t0 < 5:
        inner = drv.execute_script("return window.innerWidth")
        if abs(inner - width) <= 2:
            return
        time.sleep(0.05)
    raise AssertionError(f"could not make the viewport {width} px wide ({inner})")


_NOTEBOOK_LAYOUT_JS = r"""
const out = {code: [], wrapped: [], page: null, cells: 0, outputs: 0};
const doc = document.scrollingElement;
if (doc.scrollWidth > window.innerWidth + 1) {
  const wide = [];
  for (const el of document.querySelectorAll('.md-content *')) {
    const r = el.getBoundingClientRect();
    const inBox = el.closest('pre, .jp-OutputArea-output');
    if (r.right > window.innerWidth + 1 && r.width > 0 && !inBox) {
      wide.push(el.tagName.toLowerCase() + '.' + String(el.className).split(' ')[0]);
    }
  }
  out.page = doc.scrollWidth + ' px; e.g. ' + wide.slice(0, 3).join(', ');
}
for (const pre of document.querySelectorAll('.jp-InputArea pre')) {
  out.cells += 1;
  if (pre.scrollWidth > pre.clientWidth + 1) {
    out.code.push({over: pre.scrollWidth - pre.clientWidth,
                   line: pre.textContent.split('\n').sort((a, b) => b.length - a.length)[0]});
  }
}
for (const pre of document.querySelectorAll('.jp-OutputArea-output pre')) {
  out.outputs += 1;
  const text = pre.textContent.replace(/\n$/, '');
  if (!text) continue;
  const lines = text.split('\n').length;
  const lh = parseFloat(getComputedStyle(pre).lineHeight);
  const h = pre.clientHeight - parseFloat(getComputedStyle(pre).paddingTop)
            - parseFloat(getComputedStyle(pre).paddingBottom);
  if (lh > 0 && Math.round(h / lh) > lines) {
    out.wrapped.push({lines: lines, rendered: Math.round(h / lh), text: text.slice(0, 60)});
  }
}
return out;
"""


def _notebook_layout(driver, page: str, result: dict) -> None:
    """A notebook page at 1024 px: code cells that scroll, printed lines that wrap."""
    res = driver.execute_script(_NOTEBOOK_LAYOUT_JS)
    if res["page"]:  # measure again once the layout has settled
        time.sleep(0.5)
        res = driver.execute_script(_NOTEBOOK_LAYOUT_JS)
    result["cells"] += res["cells"]
    lay = result["layout"]
    if res["cells"] == 0:
        lay.append(f"[{page}] no code cells found (selector changed?)")
    if res["page"]:
        lay.append(f"[{page}] the page scrolls sideways ({res['page']})")
    lay += [f"[{page}] code scrolls {c['over']} px: {c['line'][:90]!r}" for c in res["code"]]
    lay += [f"[{page}] output of {w['lines']} line(s) rendered on {w['rendered']}: "
            f"{w['text']!r}" for w in res["wrapped"]]


@pytest.fixture(scope="module")
def browser_pass(request, built_site, server, driver):
    """Open every page of this module's half (:func:`_half`) once over http and measure it.

    Each page is loaded at 1280 px (formulas there, images loaded), then the
    window is set to 1920, 1024 (notebook pages: code cells and outputs
    measured), 400 (displayed equations measured) and 360 px, the formulas
    measured at each width but 1024: no reload is needed, the typeset
    formulas do not depend on the width.
    """
    site, _ = built_site
    half = request.module.PAGE_HALF
    pages = _half(_pages(site), half)
    host = urllib.parse.urlsplit(server).netloc
    result = {"pages": pages, "half": half, "problems": {}, "narrow": [], "layout": [],
              "equations": {}, "cells": 0, "links": 0, "formulas": [], "scales": {},
              "no_mathjax": [], "containers": {}}
    problems = result["problems"]
    links: dict[str, dict[str, str]] = {}  # target (no fragment) -> {fragment: source page}
    t0 = time.monotonic()

    _set_width(driver, 1280)
    driver.get("about:blank")
    driver.get_log("browser")
    driver.get_log("performance")

    for page in pages:
        url = server + page
        bad: list[str] = []
        driver.get(url)
        status = driver.execute_async_script(_WAIT_MATHJAX_JS)
        if status == "none":
            result["no_mathjax"].append(page)
        elif status != "ok":
            bad.append(status)
        result["containers"][page] = driver.execute_script(
            "return document.querySelectorAll('mjx-container').length")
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
            if not (img.get("alt") or "").strip() or img.get("alt") == PLACEHOLDER_ALT:
                bad.append(f"image without real alt text ({img.get('alt')!r}): {img['src'][:80]}")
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
                    urllib.parse.unquote(parts.fragment), page)
        if page == SECTION5_PAGE:
            ARTIFACTS.mkdir(parents=True, exist_ok=True)
            height = driver.execute_script("return document.body.scrollHeight")
            driver.set_window_size(1280, max(1000, min(int(height), 12000)))
            driver.save_screenshot(str(ARTIFACTS / "section5.png"))
            _set_width(driver, 1280)
        # displayed equations at 1280 px and at 400 px (where there are any); every
        # formula at natural size, in one scroll box, no page too wide, at each of
        # FORMULA_WIDTHS; notebook pages at 1024 px. One load, widths in the order
        # 1280 (as loaded), 1920, 1024, 400, 360: one resize each.
        eqs = driver.execute_script(_NARROW_EQUATIONS_JS, MIN_EQUATION_PX)
        result["equations"][(page, 1280)] = eqs["count"]
        result["narrow"] += [f"[{page}] {eq['w']} px wide at 1280 px: {eq['near']!r}"
                             for eq in eqs["narrow"]]
        has_displayed = eqs["count"] > 0
        for width in (1280, 1920, 1024, 400, 360):
            if width == 1024:
                if page.startswith("notebooks/"):
                    _set_width(driver, 1024)
                    _notebook_layout(driver, page, result)
                continue
            if width == 400 and has_displayed:
                _width_settled(driver, 400)
                eqs = driver.execute_script(_NARROW_EQUATIONS_JS, MIN_EQUATION_PX)
                result["narrow"] += [f"[{page}] {eq['w']} px wide at 400 px: {eq['near']!r}"
                                     for eq in eqs["narrow"]]
            if width == 400:
                result["equations"][(page, 400)] = eqs["count"]
            if status != "ok":
                continue
            res = _formulas_once(driver, width)
            if res["min"] is not None:
                result["scales"][width] = min(res["min"], result["scales"].get(width, 9.0))
            result["formulas"] += [f"[{page}] {width} px: {p}" for p in res["problems"][:8]]
        _set_width(driver, 1280)
        if bad:
            problems[page] = bad

    for target, fragments in sorted(links.items()):
        source = next(iter(fragments.values()))
        if urllib.parse.urlsplit(target).path.endswith("/"):
            problems.setdefault(f"links on {source}", []).append(
                f"{target} names a directory (from file:// that is a directory listing)")
            continue
        code, html = _fetch(target)
        if code != 200:
            problems.setdefault(f"links on {source}", []).append(f"{target} -> HTTP {code}")
            continue
        ids = _ids_of(html) if html else set()
        for fragment, src in fragments.items():
            if fragment and html and fragment not in ids:
                problems.setdefault(f"links on {src}", []).append(
                    f"{target}#{fragment}: no such anchor")
    result["links"] = len(links)
    print(f"browser pass: {len(pages)} pages, {len(links)} internal links, "
          f"{time.monotonic() - t0:.1f} s")
    return result


def test_every_page_in_browser(built_site, browser_pass):
    pages = browser_pass["pages"]
    halves = _half(_pages(built_site[0]), 0) + _half(_pages(built_site[0]), 1)
    assert sorted(halves) == _pages(built_site[0]), "the two halves miss or repeat a page"
    if browser_pass["half"] == 0:
        assert "index.html" in pages, "the site has no index page"
        assert SECTION5_PAGE in pages, f"the Section V notebook page {SECTION5_PAGE} is missing"
    problems = browser_pass["problems"]
    assert not problems, "site problems:\n" + "\n".join(
        f"[{page}]\n  " + "\n  ".join(items) for page, items in problems.items())
    if browser_pass["half"] == 0:
        assert (ARTIFACTS / "section5.png").stat().st_size > 10_000


def test_equations_visible_at_400_and_1280px(browser_pass):
    """Every displayed equation is at least 10 px wide on a phone and on a desktop.

    Below ~720 px Material's rule for ``div.arithmatex`` used to squeeze
    MathJax's SVG to 1 px (docs/stylesheets/extra.css undoes it).
    """
    counts = browser_pass["equations"]
    n400 = sum(v for (_, w), v in counts.items() if w == 400)
    n1280 = sum(v for (_, w), v in counts.items() if w == 1280)
    print(f"displayed equations: {n1280} at 1280 px, {n400} at 400 px")
    if browser_pass["half"] == 0:
        assert counts.get(("theory.html", 400), 0) >= 20, (
            "the Theory page lost its displayed math?")
    assert n400 == n1280
    narrow = browser_pass["narrow"]
    assert not narrow, (f"{len(narrow)} displayed equation(s) narrower than "
                        f"{MIN_EQUATION_PX} px:\n" + "\n".join(narrow))


def test_formulas_at_full_size_in_one_box(browser_pass):
    """At 360, 400, 1280 and 1920 px: every formula at >= 95 % of its size, one scroll box.

    Also: no page wider than the viewport; pages without MathJax are pages
    without math (their raw-math check is in test_every_page_in_browser).
    """
    scales = browser_pass["scales"]
    print("smallest formula scale per width: " + ", ".join(
        f"{w} px {scales[w]:.3f}" for w in sorted(scales)))
    print(f"pages without MathJax: {len(browser_pass['no_mathjax'])} "
          f"({', '.join(browser_pass['no_mathjax'])})")
    assert sorted(scales) == sorted(FORMULA_WIDTHS), "formulas were not measured at every width"
    assert "index.html" not in browser_pass["no_mathjax"], "the home page has math"
    found = browser_pass["formulas"]
    assert not found, f"{len(found)} formula problem(s):\n" + "\n".join(found[:60])


def test_notebook_pages_at_1024px(browser_pass):
    """At 1024 px: no code cell scrolls sideways, no printed output line wraps."""
    print(f"1024 px: {browser_pass['cells']} code cells")
    assert browser_pass["cells"] > 50
    layout = browser_pass["layout"]
    assert not layout, "notebook pages at 1024 px:\n" + "\n".join(layout)


def test_notebook_pages_are_light_and_described(built_site):
    """Page weight, shared CSS, figures as files with real alt text, a download link."""
    site, _ = built_site
    problems = []
    sizes = {}
    for page in _notebook_pages(site):
        path = site / page
        html = path.read_text(encoding="utf-8")
        sizes[page] = path.stat().st_size
        if sizes[page] > MAX_NOTEBOOK_PAGE:
            problems.append(f"{page}: {sizes[page]} bytes of HTML (> {MAX_NOTEBOOK_PAGE})")
        if re.search(r"<style\b", html):
            problems.append(f"{page}: inline <style> (the notebook CSS must be shared)")
        if "data:image/" in html:
            problems.append(f"{page}: a base64 image in the HTML")
        if PLACEHOLDER_ALT in html:
            problems.append(f"{page}: nbconvert's placeholder alt text")
        for img in re.findall(r"<img\b[^>]*>", html):
            alt = re.search(r'\balt="([^"]*)"', img)
            if not alt or not alt.group(1).strip():
                problems.append(f"{page}: image without alt text: {img[:100]}")
            src = re.search(r'\bsrc="([^"]+)"', img).group(1)
            if not (path.parent / urllib.parse.unquote(src)).is_file():
                problems.append(f"{page}: image {src} is not in the site")
        for href in re.findall(r'<link rel="stylesheet" href="([^"]+)"', html):
            if not (path.parent / href).is_file():
                problems.append(f"{page}: stylesheet {href} is not in the site")
        link = re.search(r'<a href="([^"]+\.ipynb)" download>', html)
        if not link:
            problems.append(f"{page}: no download link to its .ipynb")
        elif not (path.parent / link.group(1)).is_file():
            problems.append(f"{page}: download link {link.group(1)} is not in the site")
        for marker in ("NBVAL_CHECK_OUTPUT", "NBVAL_IGNORE_OUTPUT", "NBVAL_SKIP",
                       "filterwarnings"):
            if marker in html:
                problems.append(f"{page}: {marker} is shown")
    total = sum(p.stat().st_size for p in site.rglob("*") if p.is_file())
    biggest = sorted(((p.stat().st_size, p.relative_to(site).as_posix())
                      for p in site.rglob("*") if p.is_file()), reverse=True)[:5]
    print("five biggest files: " + ", ".join(f"{name} {size}" for size, name in biggest))
    print("notebook pages (bytes): " + ", ".join(f"{Path(k).stem[:2]} {v}"
                                                  for k, v in sizes.items()))
    print(f"whole site: {total} bytes")
    if total > MAX_SITE:
        problems.append(f"the site is {total} bytes (> {MAX_SITE})")
    assert not problems, "notebook pages:\n" + "\n".join(problems)


# --------------------------------------------------------------------------- API pages


def test_notebook_figures_at_2x(built_site):
    """Every notebook figure has twice the pixels of its displayed size and links to itself.

    The page shows a figure at the stored (110 dpi) figure's size in CSS px
    (``width``/``height``); the file behind it has HIRES times as many pixels
    in each direction (within 1 %: matplotlib's tight bounding box), as
    WebP, the format docs/_hooks/notebooks.py writes them in.
    """
    from PIL import Image

    site, _ = built_site
    problems, n, sizes = [], 0, {"webp": 0, "png": 0}
    for page in _notebook_pages(site):
        path = site / page
        html = path.read_text(encoding="utf-8")
        for a, img in re.findall(r'(<a class="nb-figure"[^>]*>)(<img\b[^>]*>)', html):
            n += 1
            src = re.search(r'\bsrc="([^"]+)"', img).group(1)
            href = re.search(r'\bhref="([^"]+)"', a).group(1)
            w = re.search(r'\bwidth="(\d+)"', img)
            h = re.search(r'\bheight="(\d+)"', img)
            file = path.parent / urllib.parse.unquote(src)
            if href != src:
                problems.append(f"{page}: {src} links to {href}, not to itself")
            if not (w and h and file.is_file()):
                problems.append(f"{page}: {src} without width/height or missing")
                continue
            ext = file.suffix.lstrip(".")
            sizes[ext] = sizes.get(ext, 0) + file.stat().st_size
            with Image.open(file) as im:
                pw, ph = im.size
            for got, css in ((pw, int(w.group(1))), (ph, int(h.group(1)))):
                if abs(got - HIRES * css) > max(4, 0.01 * HIRES * css):
                    problems.append(f"{page}: {src} is {pw}x{ph} px for {w.group(1)}x"
                                    f"{h.group(1)} CSS px (not {HIRES}x)")
                    break
    print(f"notebook figures: {n}, bytes by format: {sizes}")
    assert n > 30, f"only {n} notebook figures found (selector changed?)"
    assert not problems, "notebook figures:\n" + "\n".join(problems)


def test_api_pages_tell_the_truth(built_site):
    """Signatures without private arguments, the code's defaults, typeset docstring math."""
    site, _ = built_site
    problems = []
    for page in sorted((site / "reference").glob("*.html")):
        html = page.read_text(encoding="utf-8")
        for sig in re.findall(r'<div class="doc-signature[^"]*">(.*?)</div>', html, re.DOTALL):
            text = re.sub(r"<[^>]+>", "", sig)
            for name in re.findall(r"[(,]\s*(_\w+)\s*[:=]", text):
                problems.append(f"{page.name}: private argument {name} in a public signature")
    ctrl = (site / "reference" / "controllers.html").read_text(encoding="utf-8")
    text = re.sub(r"\s+", " ", re.sub(r"<[^>]+>", " ", ctrl)).replace("&#39;", "'")
    text = text.replace("&quot;", '"')
    for bad in ("prefix 'ctrl' ", "= 'ctrl' ", "'ctrl' |"):
        if bad in text:
            problems.append(f"controllers: a default shown as {bad!r} (the code says 'ctrl_')")
    rows = re.findall(r"<tr class=\"doc-section-item\">(.*?)</tr>", ctrl, re.DOTALL)
    for row in rows:
        cells = [re.sub(r"\s+", " ", re.sub(r"<[^>]+>", "", c)).strip().replace("&#39;", "'")
                 for c in re.findall(r"<td>(.*?)</td>", row, re.DOTALL)]
        if cells and cells[0] == "prefix" and cells[-1] != "'ctrl_'":
            problems.append(f"controllers: prefix default shown as {cells[-1]!r}")
        if cells and cells[0] == "direction" and cells[-1] not in ("None", "required"):
            problems.append(f"controllers: direction default shown as {cells[-1]!r}")
    if 'arithmatex' not in "".join(p.read_text(encoding="utf-8")
                                   for p in (site / "reference").glob("*.html")):
        problems.append("no typeset math on any API page")
    assert not problems, "API pages:\n" + "\n".join(problems)


# --------------------------------------------------------------------------- search entries


def _search_index(site: Path) -> dict:
    text = (site / "search" / "search_index.js").read_text(encoding="utf-8")
    return json.loads(text[text.index("{"):text.rindex("}") + 1])


def test_search_entries_in_plain_text(built_site):
    """Titles and texts without TeX or pilcrows; a notebook's snippet is its first paragraph."""
    site, _ = built_site
    docs = _search_index(site)["docs"]
    tex = re.compile(r"\\\(|\\\[|\$[^$\s][^$]*\$|\\(?:frac|lambda|mathcal|dot|hat)\b")
    problems = []
    for e in docs:
        text = re.sub(r"<code>.*?</code>", "", e["text"], flags=re.DOTALL)
        if tex.search(e["title"]) or tex.search(text):
            problems.append(f"TeX in {e['location']}: {e['title'][:60]!r}")
        if "¶" in e["title"]:
            problems.append(f"a pilcrow in the title of {e['location']}")
        if (e["location"].startswith("notebooks/") and "#" not in e["location"]
                and e["text"].lstrip().startswith("<p>Download this notebook")):
            problems.append(f"{e['location']}: the snippet is the download line")
    print(f"search index: {len(docs)} entries, {len(problems)} problem(s)")
    assert len(docs) > 300
    assert not problems, "\n".join(problems[:40])


# --------------------------------------------------------------------------- page rules


def test_version_one_h1_and_bundle(built_site):
    """Every page names the version in its footer and has one H1; the bundle is complete."""
    import zipfile

    import tomllib

    site, _ = built_site
    version = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))[
        "project"]["version"]
    problems = []
    for page in _pages(site):
        html = (site / page).read_text(encoding="utf-8")
        if page != "404.html" and len(re.findall(r"<h1\b", html)) != 1:
            problems.append(f"{page}: {len(re.findall(r'<h1', html))} H1")
        footer = html[html.rfind("<footer"):]
        if f"adaptivebook {version}" not in footer:
            problems.append(f"{page}: no version in the footer")
    bundle = site / "downloads" / "adaptivebook-examples.zip"
    assert bundle.is_file(), "no examples bundle"
    names = set(zipfile.ZipFile(bundle).namelist())
    top = f"adaptivebook-{version}-examples/"
    for nb in (ROOT / "notebooks").glob("*.ipynb"):
        if top + "notebooks/" + nb.name not in names:
            problems.append(f"the bundle lacks {nb.name}")
    for page in (ROOT / "docs" / "howto").glob("*.md"):
        if "```python" in page.read_text(encoding="utf-8") and (
                top + f"howto/{page.stem}.py" not in names):
            problems.append(f"the bundle lacks howto/{page.stem}.py")
    print(f"bundle: {len(names)} files, {bundle.stat().st_size} bytes")
    assert not problems, "\n".join(problems[:40])


# --------------------------------------------------------------------------- copy texts

_COPY_BLOCK = re.compile(r'<div class="highlight" data-copy="([^"]*)"><pre>(.*?)</pre>', re.DOTALL)
_COPY_RUNNER = r"""
import json, sys, traceback
blocks = json.load(open(sys.argv[1], encoding="utf-8"))
ns = {"__name__": "__main__"}
bad = []
for i, (code, raises) in enumerate(blocks, start=1):
    try:
        exec(compile(code, f"<copy text {i}>", "exec"), ns)
    except BaseException as exc:
        if raises and type(exc).__name__ == raises:
            continue
        bad.append(f"copy text {i} raised {type(exc).__name__}: {exc}"[:400] + "\n" + code[:300])
    else:
        if raises:
            bad.append(f"copy text {i} did not raise {raises} as the page shows\n" + code[:300])
print(json.dumps(bad))
"""


def copy_texts(page_html: str) -> list[tuple[str, str | None]]:
    """The copy button's text of each console example, and the exception it shows (or None)."""
    import html as html_lib

    out = []
    for attr, pre in _COPY_BLOCK.findall(page_html):
        shown = re.search(r'<span class="gr">([\w.]+)', pre)
        raises = shown.group(1).rsplit(".", 1)[-1] if shown and 'class="gt"' in pre else None
        out.append((html_lib.unescape(attr), raises))
    return out


def test_exercises_api_page_shows_no_answers(built_site):
    """No docstring examples (some pass a reference answer) and no QUESTIONS table (issue 29)."""
    site, _ = built_site
    html = (site / "reference" / "exercises.html").read_text(encoding="utf-8")
    assert "check_ex1" in html, "the checkers are documented"
    assert 'class="gp"' not in html, "a console example (>>>) on the exercises API page"
    assert 'id="adaptivebook.apps.exercises.QUESTIONS"' not in html, "QUESTIONS is documented"


# --------------------------------------------------------------------------- JavaScript off
# With JavaScript off a page is its HTML: what a reader sees is the parsed file (no
# script changes it), so every page is checked here from the built HTML, without a
# browser; tests/test_docs_site_browser.py opens a sample of pages (every kind of
# page, the heaviest) with JavaScript off at 360 and 1280 px and finds the same.

_SKIP_TEXT = {"script", "style", "noscript", "textarea", "pre", "code", "mjx-container",
              "mjx-assistive-mml", "svg"}  # as _VISIBLE_TEXT_JS
_VOID = {"area", "base", "br", "col", "embed", "hr", "img", "input", "link", "meta", "param",
         "source", "track", "wbr"}


class _PageText(HTMLParser):
    """The text of a page's body outside code, scripts and typeset math; its formulas."""

    def __init__(self):
        super().__init__(convert_charrefs=True)
        self.stack: list[str] = []
        self.skipping = 0
        self.parts: list[str] = []
        self.formulas = 0

    def handle_starttag(self, tag, attrs):
        if tag == "mjx-container":
            self.formulas += 1
        if tag in _VOID:
            return
        self.stack.append(tag)
        self.skipping += tag in _SKIP_TEXT

    def handle_startendtag(self, tag, attrs):
        if tag == "mjx-container":
            self.formulas += 1

    def handle_endtag(self, tag):
        if tag not in self.stack:
            return
        while self.stack:
            top = self.stack.pop()
            self.skipping -= top in _SKIP_TEXT
            if top == tag:
                break

    def handle_data(self, data):
        if not self.skipping and "body" in self.stack:
            self.parts.append(data)


def page_without_javascript(html: str) -> tuple[str, int]:
    """(text outside code and math, number of typeset formulas) of a page's HTML.

    All of the body's text, also what the theme's CSS hides at some width:
    stricter than the browser's visible text.
    """
    parser = _PageText()
    parser.feed(html)
    parser.close()
    return " ".join(parser.parts), parser.formulas


def _without_javascript_problems(page: str, html: str, js_on: int | None) -> list[str]:
    text, n = page_without_javascript(html)
    out = [f"[{page}] JavaScript off: raw math {snippet}" for snippet in _raw_math(text)]
    if js_on is not None and n != js_on:
        out.append(f"[{page}] {n} formulas with JavaScript off (in the HTML), {js_on} with it on")
    return out


def test_formulas_without_javascript(built_site, browser_pass):
    """JavaScript off: no raw TeX on any page, every formula there (issue 29, item 1).

    Every page's HTML, against the formulas the browser found with JavaScript
    on (browser_pass); the browser with JavaScript off, at 360 and 1280 px:
    tests/test_docs_site_browser.py::test_formulas_without_javascript_in_browser.
    """
    site, _ = built_site
    if browser_pass["half"] == 0:
        # the check fails on a broken page: a real page with a raw formula, one formula less
        probe = (site / "theory.html").read_text(encoding="utf-8")
        on = browser_pass["containers"]["theory.html"]
        broken = probe.replace("</article>", r"<p>where \(\theta(t)\) is bounded</p></article>",
                               1)
        assert any("raw math" in p for p in _without_javascript_problems("x", broken, on))
        fewer = re.sub(r"<mjx-container\b.*?</mjx-container>", "", probe, count=1,
                       flags=re.DOTALL)
        assert any("formulas with JavaScript off" in p
                   for p in _without_javascript_problems("x", fewer, on))

    problems, shown = [], 0
    pages = browser_pass["pages"]
    for page in pages:
        html = (site / page).read_text(encoding="utf-8")
        on = browser_pass["containers"][page]
        problems += _without_javascript_problems(page, html, on)
        shown += page_without_javascript(html)[1]
    print(f"JavaScript off: {shown} formulas in the HTML of {len(pages)} pages, "
          f"{len(problems)} problem(s)")
    assert shown > 1000, "no formulas found with JavaScript off (selector changed?)"
    assert not problems, "\n".join(problems[:40])


def test_api_docstring_list_is_what_the_pages_show(built_site):
    """benchmarks/api_docstrings.py (tests/test_api_docstrings.py) walks what the pages render.

    Every object heading on the built pages is an object of its list, and every
    object of its list has a heading, except the pages' root modules (shown
    without one): so its check of docstrings covers exactly the API pages.
    """
    pytest.importorskip("griffe")
    sys.path.insert(0, str(ROOT / "benchmarks"))
    import api_docstrings

    site, _ = built_site
    listed = dict(api_docstrings.documented_objects())
    by_target = {obj.path for obj in listed.values()} | set(listed)
    roots = {path for path, _ in api_docstrings.directives()}
    shown = set()
    for page in _pages(site):
        shown |= set(re.findall(r'id="(adaptivebook[\w.]*)" class="doc doc-heading"',
                                (site / page).read_text(encoding="utf-8")))
    pkg = next(iter(listed.values())).package
    unlisted = []
    for path in sorted(shown):
        obj = pkg[path.split(".", 1)[1]] if "." in path else pkg
        obj = obj.final_target if obj.is_alias else obj
        if path not in by_target and obj.path not in by_target:
            unlisted.append(path)
    headless = sorted(p for p in listed if p not in shown and p not in roots)
    print(f"API pages: {len(shown)} headings, {len(listed)} objects listed")
    assert len(shown) > 400, "no object headings found on the API pages (markup changed?)"
    assert not unlisted, "on the pages, not in benchmarks/api_docstrings.py's list:\n" + "\n".join(
        unlisted)
    assert not headless, "listed, not on the pages:\n" + "\n".join(headless)
