"""MkDocs hook: leave out theme files this site never loads.

Material copies, into every build, source maps of its bundles (about 1.3 MB)
and the lunr.js add-ons for search in languages other than English (the Thai
and Japanese segmenters alone are 0.7 MB). The site is searched in English
only (``plugins: search: lang: en``), and the browser never asks for a source
map unless its developer tools are open. Removing them is what keeps the
whole site (copied onto classroom machines) small. If the search language is
ever changed, the lunr files are kept.

Each page's HTML also loses the indentation of its lines (Material's
templates indent deeply; the navigation alone repeats on every page): a line
break followed by spaces renders exactly as a line break, except inside
``<pre>``, ``<textarea>`` and ``<script>``, which are left as they are. That
is about 0.6 MB of the site. The figures under ``assets/`` (Section V's, as
``adaptivebook reproduce`` writes them, RGBA) get the palette re-encoding the
notebook figures get (``notebooks.compact_png``): about -0.15 MB.

Pages without math (no ``arithmatex`` element, no ``$...$``, ``\\(``,
``\\[`` outside code) do not load MathJax: its two ``<script>`` tags are
removed from them (``drop_mathjax``), so they skip 1.7 MB of JavaScript.
The browser test checks that no page shows raw math.
"""

from __future__ import annotations

import glob
import logging
import os
import re

log = logging.getLogger("mkdocs.hooks.site_size")


def _sibling(name: str):
    """Another hook of this folder as a module (hooks are loaded by path, not as a package)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        f"_hook_{name}", os.path.join(os.path.dirname(__file__), f"{name}.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _search_langs(config) -> list[str]:
    plugin = config["plugins"].get("material/search") or config["plugins"].get("search")
    langs = getattr(plugin, "config", {}).get("lang") if plugin is not None else None
    if isinstance(langs, str):
        langs = [langs]
    return list(langs or ["en"])


_KEEP = re.compile(r"(<pre\b.*?</pre>|<textarea\b.*?</textarea>|<script\b.*?</script>)",
                   re.DOTALL | re.IGNORECASE)
_INDENT = re.compile(r"\n[ \t]+")
_BLANK = re.compile(r"\n{2,}")


def dedent_html(html: str) -> str:
    r"""``html`` without line indentation outside ``<pre>``, ``<textarea>``, ``<script>``.

    >>> dedent_html("<p>\n    a\n\n   b</p><pre>\n  kept</pre>")
    '<p>\na\nb</p><pre>\n  kept</pre>'
    """
    parts = _KEEP.split(html)
    for i in range(0, len(parts), 2):  # even parts lie outside the kept elements
        parts[i] = _BLANK.sub("\n", _INDENT.sub("\n", parts[i]))
    return "".join(parts)


_MATHJAX_TAG = re.compile(
    r'<script src="[^"]*javascripts/mathjax(?:-config\.js|/startup\.js)"></script>\n?')
_CODE = re.compile(r"<(pre|code|script|style|textarea)\b.*?</\1>", re.DOTALL | re.IGNORECASE)
_MATH = re.compile(r'class="arithmatex|\$\$|\$[^\s$<][^$<]*\$|\\\(|\\\[|\\begin\{')


def has_math(html: str) -> bool:
    r"""Whether ``html`` has math for MathJax outside code and scripts.

    >>> has_math('<p>costs 5 dollars</p><pre>$x$</pre><code>\\(y\\)</code>')
    False
    >>> has_math('<p>a $x^2$ here</p>'), has_math('<div class="arithmatex">')
    (True, True)
    """
    return bool(_MATH.search(_CODE.sub("", html)))


def drop_mathjax(html: str) -> str:
    """``html`` without MathJax's ``<script>`` tags if it has no math."""
    return html if has_math(html) else _MATHJAX_TAG.sub("", html)


def on_post_page(output, page, config):
    return dedent_html(drop_mathjax(output))


_ROOT_URL = re.compile(r'\b(href|src)="/(?!/)')


def relative_404(html: str) -> str:
    """404.html with its root-absolute URLs made relative to the site's root.

    Without ``site_url`` the theme writes ``href="/theory.html"`` into
    404.html, which from a folder (file://) points at the file system's root.
    The page lies in the site's root, so ``"/x"`` becomes ``"x"``.

    >>> relative_404('<a href="/theory.html"><img src="/a.png"><a href="//host/">')
    '<a href="theory.html"><img src="a.png"><a href="//host/">'
    """
    return _ROOT_URL.sub(r'\1="', html)


def on_post_template(output_content, template_name, config):
    if template_name == "404.html":
        return dedent_html(drop_mathjax(relative_404(output_content)))
    return output_content


def on_post_build(config):
    site = config["site_dir"]
    doomed = glob.glob(os.path.join(site, "assets", "**", "*.map"), recursive=True)
    if _search_langs(config) == ["en"]:
        lunr = os.path.join(site, "assets", "javascripts", "lunr")
        doomed += [p for p in glob.glob(os.path.join(lunr, "**", "*"), recursive=True)
                   if os.path.isfile(p)]
    freed = 0
    for path in doomed:
        freed += os.path.getsize(path)
        os.remove(path)
    compact = _sibling("notebooks").compact_png
    for path in glob.glob(os.path.join(site, "assets", "**", "*.png"), recursive=True):
        with open(path, "rb") as f:
            data = f.read()
        small = compact(data)
        if len(small) < len(data):
            with open(path, "wb") as f:
                f.write(small)
            freed += len(data) - len(small)
    log.info("site_size: removed %d unused theme files, re-encoded figures (%.1f MB)",
             len(doomed), freed / 1e6)
