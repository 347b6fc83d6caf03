"""The documentation site in Chromium, beside tests/test_docs_site.py (issue 29).

The browser checks that need no pass over every page: the phone navigation and
the copy button, the site from ``file://``, search, JavaScript off (a sample of
pages; every page's HTML is checked in tests/test_docs_site.py), the heaviest
pages' paint times with a 4x slower CPU, contrast in both palettes, the 404
page. Their own file, so that xdist (``--dist loadfile``) runs them on one
worker while tests/test_docs_site.py's pass over every page runs on another;
both read the one built site (tests/conftest.py: ``built_site``).
"""

from __future__ import annotations

import functools
import http.server
import os
import threading
import time
import urllib.parse
from pathlib import Path

from test_docs_site import (
    _VISIBLE_TEXT_JS,
    _WAIT_IMAGES_JS,
    _WAIT_MATHJAX_JS,
    FILE_FORMULA_PAGES,
    FORMULA_WIDTHS,
    HEAVY_PAGES,
    SECTION5_PAGE,
    _formulas_at,
    _pages,
    _QuietHandler,
    _raw_math,
    _set_width,
    page_without_javascript,
)

_NAV_TARGETS_JS = r"""
return Array.from(document.querySelectorAll(
    '.md-nav--primary .md-nav__container > label.md-nav__link')).map((el) => {
  const r = el.getBoundingClientRect();
  return {for: el.getAttribute('for'), w: r.width, h: r.height};
});
"""

# What the copy button of each console example copies: as the theme does,
# the data-copy attribute of the closest element that has one, else the
# code's innerText while the code carries data-md-copying.
_COPIED_JS = r"""
return Array.from(document.querySelectorAll('pre > code')).filter(
    (c) => c.querySelector('.gp')).map((c) => {
  c.setAttribute('data-md-copying', '');
  const holder = c.closest('[data-copy]');
  const text = holder ? holder.getAttribute('data-copy') : c.innerText;
  c.removeAttribute('data-md-copying');
  return {text: text,
          outputs: Array.from(c.querySelectorAll('.go, .gt, .gr')).map((o) => o.textContent)};
});
"""


def test_phone_navigation_and_copy_button(server, driver):
    """At 360 px the drawer's section toggles are >= 44 px targets; copying drops prompts."""
    problems = []
    _set_width(driver, 360)
    driver.get(server + "index.html")
    targets = driver.execute_script(_NAV_TARGETS_JS)
    assert targets, "no section toggles found in the navigation drawer (selector changed?)"
    for t in targets:
        if t["w"] < 44 or t["h"] < 44:
            problems.append(f"section toggle {t['for']}: {t['w']:.0f} x {t['h']:.0f} px at 360 px")
    print("section toggles at 360 px: " + ", ".join(f"{t['w']:.0f}x{t['h']:.0f}" for t in targets))
    _set_width(driver, 1280)
    n_blocks = 0
    for page in ("reference/signals.html", "reference/tracking.html"):
        driver.get(server + page)
        for block in driver.execute_script(_COPIED_JS):
            n_blocks += 1
            lines = block["text"].splitlines()
            if any(ln.startswith((">>>", "...")) for ln in lines):
                problems.append(f"[{page}] the copy button copies prompts: {block['text'][:80]!r}")
            for out in block["outputs"]:
                if out.strip() and out.strip() in lines:
                    problems.append(f"[{page}] the copy button copies output {out.strip()[:60]!r}")
    assert n_blocks >= 5, f"only {n_blocks} console examples found on the API pages"
    assert not problems, "\n".join(problems)


# --------------------------------------------------------------------------- file://


def test_site_from_a_folder(built_site, driver):
    """Opened from file:// (no server): nav links name pages, math renders, search works."""
    site, _ = built_site
    base = site.resolve().as_uri() + "/"
    problems = []
    driver.get(base + "index.html")
    assert driver.execute_async_script(_WAIT_MATHJAX_JS) == "ok"
    hrefs = driver.execute_script(
        "return Array.from(document.querySelectorAll('nav.md-nav--primary a.md-nav__link[href]'))"
        ".map(a => a.href)")
    targets = sorted({h.split("#", 1)[0] for h in hrefs if h.startswith("file:")})
    assert len(targets) >= 20, f"only {len(targets)} navigation links from file://"
    for t in targets:
        path = Path(urllib.parse.unquote(urllib.parse.urlsplit(t).path))
        if not path.is_file():
            kind = "a directory" if path.is_dir() else "missing"
            problems.append(f"nav link {t} is {kind}, not a page")
    # two pages: Markdown math (Theory), notebook math and figures (Section V)
    driver.get_log("browser")
    for page in ("theory.html", SECTION5_PAGE):
        driver.get(base + page)
        status = driver.execute_async_script(_WAIT_MATHJAX_JS)
        if status != "ok":
            problems.append(f"[{page}] {status}")
        if driver.execute_script("return document.querySelectorAll('mjx-container').length") == 0:
            problems.append(f"[{page}] no typeset math from file://")
        for img in driver.execute_async_script(_WAIT_IMAGES_JS):
            if not img["complete"] or img["w"] <= 0:
                problems.append(f"[{page}] image not loaded from file://: {img['src'][:100]}")
        for entry in driver.get_log("browser"):
            if entry.get("level") == "SEVERE":
                problems.append(f"[{page}] console error: {entry.get('message', '')[:200]}")
    # formulas from file:// at every width (no server: relative font and
    # script paths, the same CSS)
    for page in FILE_FORMULA_PAGES:
        driver.get(base + page)
        status = driver.execute_async_script(_WAIT_MATHJAX_JS)
        if status != "ok":
            problems.append(f"[{page}] {status}")
            continue
        found, scales = _formulas_at(driver, FORMULA_WIDTHS, "file://" + page)
        problems += found
        print(f"file://{page}: smallest formula scale " + ", ".join(
            f"{w} px {v:.3f}" for w, v in sorted(scales.items())))
    _set_width(driver, 1280)
    problems += _search_problems(driver, base, "file://")
    assert not problems, "site from file://:\n" + "\n".join(problems)


def _search_problems(driver, base: str, where: str) -> list[str]:
    """Type a word into the search box of the home page; [] if results appear."""
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import WebDriverWait

    driver.get(base + "index.html")
    box = driver.find_element(By.CSS_SELECTOR, "input.md-search__input")
    driver.execute_script("document.querySelector('label.md-search__icon, "
                          "label[for=__search]').click()")
    box.send_keys("Nussbaum")
    try:
        WebDriverWait(driver, 20).until(lambda d: d.execute_script(
            "return document.querySelectorAll('.md-search-result__item').length") > 0)
    except Exception:
        meta = driver.execute_script(
            "const m = document.querySelector('.md-search-result__meta');"
            "return m ? m.textContent : 'no result list'")
        return [f"search from {where} found nothing for 'Nussbaum' ({meta.strip()})"]
    return []


def test_search_over_http_with_one_index(built_site, server, driver):
    """The search index is shipped once (search_index.js) and search works over http too."""
    site, _ = built_site
    assert (site / "search" / "search_index.js").is_file()
    assert not (site / "search" / "search_index.json").exists(), (
        "the search index is shipped twice (docs/_hooks/site_size.py: _single_search_index)")
    _set_width(driver, 1280)
    problems = _search_problems(driver, server, "http")
    assert not problems, "\n".join(problems)


# --------------------------------------------------------------------------- JavaScript off


def _js_off_sample(site: Path) -> tuple[list[str], dict[str, int]]:
    """(pages, formulas in each page's HTML): one page of every kind (the top level and
    each folder: its page with the most formulas), the heaviest pages, home and 404."""
    counts = {p: page_without_javascript((site / p).read_text(encoding="utf-8"))[1]
              for p in _pages(site)}
    kinds: dict[str, str] = {}
    for page, n in counts.items():
        kind = page.rsplit("/", 1)[0] if "/" in page else ""
        if kind not in kinds or n > counts[kinds[kind]]:
            kinds[kind] = page
    return sorted({*kinds.values(), *HEAVY_PAGES, "index.html", "404.html"}), counts


def test_formulas_without_javascript_in_browser(built_site, server, driver):
    """JavaScript off, 360 and 1280 px, in Chromium: no raw TeX, every formula there.

    A sample of pages (every kind, the heaviest); every page's HTML is checked
    by tests/test_docs_site.py::test_formulas_without_javascript, and this shows
    the browser sees what that check reads: the same formulas, no raw TeX.
    """
    site, _ = built_site
    pages, counts = _js_off_sample(site)
    problems, shown = [], 0
    driver.execute_cdp_cmd("Emulation.setScriptExecutionDisabled", {"value": True})
    try:
        for width in (360, 1280):
            driver.set_window_size(width, 900)
            for page in pages:
                driver.get(server + page)
                for snippet in _raw_math(driver.execute_script(_VISIBLE_TEXT_JS)):
                    problems.append(f"[{page}] {width} px, JavaScript off: raw math {snippet}")
                n = driver.execute_script(
                    "return document.querySelectorAll('mjx-container').length")
                if n != counts[page]:
                    problems.append(f"[{page}] {width} px: {n} formulas with JavaScript off, "
                                    f"{counts[page]} in its HTML")
                shown += n
    finally:
        driver.execute_cdp_cmd("Emulation.setScriptExecutionDisabled", {"value": False})
        _set_width(driver, 1280)
    print(f"JavaScript off: {len(pages)} pages ({', '.join(pages)}), {shown} formulas shown "
          f"at 360 + 1280 px, {len(problems)} problem(s)")
    assert shown > 1000, "no formulas found with JavaScript off (selector changed?)"
    assert not problems, "\n".join(problems[:40])


_PAINT_JS = r"""
const done = arguments[arguments.length - 1];
let lcp = 0;
new PerformanceObserver((list) => {
  for (const e of list.getEntries()) lcp = Math.max(lcp, e.startTime);
}).observe({type: 'largest-contentful-paint', buffered: true});
setTimeout(() => {
  const fcp = performance.getEntriesByName('first-contentful-paint')[0];
  done({fcp: fcp ? fcp.startTime : null, lcp: lcp,
        formulas: document.querySelectorAll('mjx-container').length,
        scripts: Array.from(document.scripts).map((s) => s.src).filter((s) => s)});
}, 300);
"""


def test_heaviest_pages_paint_with_a_slow_cpu(server, driver):
    """Errata, Tracking, Limitations at 360 px, CPU 4x slower: paint times printed.

    With MathJax in the browser these pages showed blank gaps for 13-31 s
    while it typeset (issue 29). Now the formulas are in the HTML: nothing is
    typeset after the first paint, and no script of the page is MathJax.
    """
    problems = []
    _set_width(driver, 360, 800)
    driver.execute_cdp_cmd("Emulation.setCPUThrottlingRate", {"rate": 4})
    try:
        for page in HEAVY_PAGES:
            driver.get(server + page)
            r = driver.execute_async_script(_PAINT_JS)
            print(f"{page} at 360 px, 4x CPU: first contentful paint {r['fcp']:.0f} ms, "
                  f"largest contentful paint {r['lcp']:.0f} ms, {r['formulas']} formulas "
                  f"(load average {os.getloadavg()[0]:.1f})")
            if r["formulas"] < 100:
                problems.append(f"{page}: only {r['formulas']} typeset formulas")
            problems += [f"{page} loads {src}" for src in r["scripts"] if "mathjax" in src]
    finally:
        driver.execute_cdp_cmd("Emulation.setCPUThrottlingRate", {"rate": 1})
        _set_width(driver, 1280)
    assert not problems, "\n".join(problems)


def test_symbols_first_for_their_names(server, driver):
    """Searching lambda, delta, kappa or xi: the first hit is the Symbols page."""
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import WebDriverWait

    problems = []
    _set_width(driver, 1280)
    for word in ("lambda", "delta", "kappa", "xi"):
        driver.get(server + "index.html")
        driver.execute_script("document.querySelector('label.md-search__icon, "
                              "label[for=__search]').click()")
        box = driver.find_element(By.CSS_SELECTOR, "input.md-search__input")
        box.send_keys(word)
        WebDriverWait(driver, 20).until(lambda d: d.execute_script(
            "return document.querySelectorAll('.md-search-result__item').length") > 0)
        first = driver.execute_script(
            "const a = document.querySelector('.md-search-result__item a');"
            "return a ? a.href : null")
        if not first or "symbols.html" not in first:
            problems.append(f"search {word!r}: first hit {first}")
    assert not problems, "\n".join(problems)


# --------------------------------------------------------------------------- contrast

# Every visible text node of the content: its colour against the background it
# is drawn on (semi-transparent layers blended), WCAG's contrast ratio; the
# kinds of element below 4.5:1 with their worst ratio.
_CONTRAST_JS = r"""
const scheme = arguments[0];
function parse(c) {
  const m = c.match(/rgba?\(([^)]+)\)/);
  if (!m) return null;
  const p = m[1].split(',').map(parseFloat);
  return [p[0], p[1], p[2], p.length > 3 ? p[3] : 1];
}
function lum(c) {
  const f = (v) => { v /= 255; return v <= 0.03928 ? v / 12.92 : ((v + 0.055) / 1.055) ** 2.4; };
  return 0.2126 * f(c[0]) + 0.7152 * f(c[1]) + 0.0722 * f(c[2]);
}
const blend = (c, under) => [0, 1, 2].map((k) => c[k] * c[3] + under[k] * (1 - c[3]));
function bgOf(el) {
  const layers = [];
  for (let e = el; e; e = e.parentElement) {
    const c = parse(getComputedStyle(e).backgroundColor);
    if (c && c[3] > 0) { layers.push(c); if (c[3] >= 1) break; }
  }
  let bg = scheme === 'slate' ? [0, 0, 0] : [255, 255, 255];
  for (let i = layers.length - 1; i >= 0; i--) bg = blend(layers[i], bg);
  return bg;
}
const worst = {};
const root = document.querySelector('.md-content') || document.body;
const walker = document.createTreeWalker(root, NodeFilter.SHOW_TEXT);
let n;
while ((n = walker.nextNode())) {
  if (!n.nodeValue.trim()) continue;
  const el = n.parentElement;
  if (!el || el.closest('mjx-container, svg, .md-search')) continue;
  if (!el.checkVisibility({opacityProperty: true, visibilityProperty: true})) continue;
  const cs = getComputedStyle(el);
  const fg0 = parse(cs.color);
  if (!fg0) continue;
  const bg = bgOf(el);
  const L1 = lum(blend(fg0, bg)), L2 = lum(bg);
  const r = (Math.max(L1, L2) + 0.05) / (Math.min(L1, L2) + 0.05);
  const key = el.tagName.toLowerCase() + '.' + (String(el.className).split(' ')[0] || '')
    + (el.closest('a') ? ' (link)' : '') + (el.closest('code') ? ' (code)' : '');
  if (!(key in worst) || r < worst[key][0]) {
    worst[key] = [Math.round(r * 100) / 100, n.nodeValue.trim().slice(0, 20), cs.color,
                  bg.map(Math.round).join(',')];
  }
}
return Object.entries(worst).filter(([k, v]) => v[0] < 4.5);
"""
CONTRAST_PAGES = ("index.html", "errata.html", "howto/studies.html", "reference/signals.html",
                  "notebooks/04_nussbaum_unknown_gain.html", SECTION5_PAGE)


def test_contrast_in_both_palettes(server, driver):
    """Text and code at least 4.5:1 in the light and the dark palette (issue 29, item 5).

    One load per page: the light palette measured, then the dark one set on the
    same page (the attribute the palette toggle sets) and measured.
    """
    problems = []
    _set_width(driver, 1280)
    for page in CONTRAST_PAGES:
        driver.get(server + page)
        for scheme in ("default", "slate"):
            driver.execute_script(
                "document.body.setAttribute('data-md-color-scheme', arguments[0])", scheme)
            time.sleep(0.6)  # the theme's colour transitions
            for kind, (ratio, text, fg, bg) in driver.execute_script(_CONTRAST_JS, scheme):
                problems.append(f"[{page}, {scheme}] {kind} {ratio}:1 ({fg} on rgb({bg})): "
                                f"{text!r}")
    assert not problems, "\n".join(problems)


# --------------------------------------------------------------------------- 404


class _Host404Handler(_QuietHandler):
    """Serves 404.html (status 404) for any missing path, as static hosts do."""

    def send_head(self):
        path = Path(self.translate_path(self.path))
        if path.exists():
            return super().send_head()
        body = (Path(self.directory) / "404.html").read_bytes()
        self.send_response(404)
        self.send_header("Content-Type", "text/html; charset=utf-8")
        self.send_header("Content-Length", str(len(body)))
        self.end_headers()
        import io

        return io.BytesIO(body)


_404_JS = r"""
const sheets = Array.from(document.styleSheets).filter((s) => {
  try { return s.cssRules.length > 0; } catch (e) { return false; } });
const logo = document.querySelector('a.md-logo, a.md-header__button.md-logo');
return {sheets: sheets.length, logo: logo ? logo.href : null,
        bg: getComputedStyle(document.querySelector('.md-header')).backgroundColor};
"""


def test_404_at_any_depth_and_from_a_folder(built_site, driver):
    """The 404 page styled, its logo to the home page, no console error (issue 29, item 5)."""
    site, _ = built_site
    handler = functools.partial(_Host404Handler, directory=str(site))
    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=httpd.serve_forever, daemon=True)
    thread.start()
    base = f"http://127.0.0.1:{httpd.server_address[1]}/"
    problems = []
    try:
        for where in ("missing.html", "a/missing.html", "a/b/c/missing/", "notebooks/x.html"):
            driver.get("about:blank")
            driver.get_log("browser")
            driver.get(base + where)
            r = driver.execute_script(_404_JS)
            if r["sheets"] < 2 or r["bg"] in ("rgba(0, 0, 0, 0)", "transparent"):
                problems.append(f"/{where}: the 404 page has no stylesheet ({r})")
            if r["logo"] != base + "index.html":
                problems.append(f"/{where}: the logo goes to {r['logo']}")
            for e in driver.get_log("browser"):
                msg = e.get("message", "")
                if e.get("level") == "SEVERE" and "status of 404" not in msg:
                    problems.append(f"/{where}: console error {msg[:200]}")
    finally:
        httpd.shutdown()
        httpd.server_close()
        thread.join(5)
    driver.get("about:blank")
    driver.get_log("browser")
    driver.get((site / "404.html").resolve().as_uri())
    time.sleep(0.5)
    r = driver.execute_script(_404_JS)
    # (file:// style sheets hide their rules from scripts: the header's colour tells)
    if r["bg"] in ("rgba(0, 0, 0, 0)", "transparent") or not (r["logo"] or "").endswith(
            "/index.html"):
        problems.append(f"file:// 404.html: {r}")
    problems += [f"file:// 404.html: console error {e.get('message', '')[:200]}"
                 for e in driver.get_log("browser") if e.get("level") == "SEVERE"]
    assert not problems, "\n".join(problems)


def test_search_index_loaded_on_first_use(server, driver):
    """No page fetches the search index until its search box is used (issue 29, item 5)."""
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import WebDriverWait

    loaded = ("return performance.getEntriesByType('resource')"
              ".some((e) => e.name.includes('search_index'))")
    _set_width(driver, 1280)
    driver.get(server + "theory.html")
    time.sleep(1.5)
    assert not driver.execute_script(loaded), "the index was fetched before any search"
    driver.execute_script("document.querySelector('label.md-search__icon, "
                          "label[for=__search]').click()")
    driver.find_element(By.CSS_SELECTOR, "input.md-search__input").send_keys("congelation")
    WebDriverWait(driver, 20).until(lambda d: d.execute_script(
        "return document.querySelectorAll('.md-search-result__item').length") > 0)
    assert driver.execute_script(loaded), "results without the index?"
