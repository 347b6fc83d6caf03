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
is about 0.6 MB of the site; the inline ``<svg>`` icons lose their ``xmlns``
(``drop_svg_namespace``; HTML does not need it: 27 KB). The figures under
``assets/`` (Section V's, as ``adaptivebook reproduce`` writes them, RGBA)
get the palette re-encoding the notebook figures get
(``notebooks.compact_png``): about -0.15 MB.

The search index is shipped once. The search plugin writes
``search/search_index.json`` (which the theme fetches over http) and the
offline plugin copies it into ``search/search_index.js`` (a script, which the
theme loads from file://, where a fetch is refused): two copies of the same
0.6 MB. The theme's loader (``bundle.*.min.js``) is changed to load the script
over http as well (``load_index_as_script``) and the JSON copy is removed.
The index is loaded on the search box's first use (focus or input), not by
every page (``_LAZY``). This runs after the offline plugin (``event_priority``); if
the theme's loader is not found as expected, the build warns (a failure under
``--strict``) and both copies stay.
"""

from __future__ import annotations

import glob
import json
import logging
import os
import re

from mkdocs.plugins import event_priority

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


_SVG_NS = ' xmlns="http://www.w3.org/2000/svg"'


def drop_svg_namespace(html: str) -> str:
    """``html`` without the ``xmlns`` of its inline ``<svg>`` icons.

    The HTML parser puts an ``<svg>`` element in the SVG namespace by itself
    (the attribute only matters in a standalone ``.svg`` file or in XHTML);
    the theme writes it on each of a page's dozen icons: 27 KB of the site.
    ``<pre>``, ``<textarea>`` and ``<script>`` are left as they are.

    >>> drop_svg_namespace('<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 24 24">'
    ...                    '<pre><svg xmlns="http://www.w3.org/2000/svg"></pre>')
    '<svg viewBox="0 0 24 24"><pre><svg xmlns="http://www.w3.org/2000/svg"></pre>'
    """
    parts = _KEEP.split(html)
    for i in range(0, len(parts), 2):
        parts[i] = parts[i].replace("<svg" + _SVG_NS, "<svg")
    return "".join(parts)


def on_post_page(output, page, config):
    return drop_svg_namespace(dedent_html(output))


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


def page_404(html: str, root: str = "/") -> str:
    """404.html that works at any depth over http and from a folder.

    A static host serves 404.html at the missing page's own address
    (``/a/b/missing``), where the page's relative URLs point into ``/a/b/``:
    no stylesheet, a logo to the wrong page. Over http(s) a ``<base>`` set to
    the site's root (``root``: the path of ``site_url``, else ``/``) makes them
    resolve from there; from a folder (``file://``, the page opened where it
    lies) they stay relative. The theme's own idea of the root (``"base"`` in
    its configuration, ``__md_scope``) becomes relative too, so the search
    worker and index are found next to the page (two file:// errors before).

    >>> out = page_404('<head><script>__md_scope=new URL("/",location)</script>'
    ...                '<script id="__config">{"base": "/", "search": "/w.js"}</script>'
    ...                '<a href="/x.html">')
    >>> 'new URL((location.protocol==="file:"?".":"/"),location)' in out
    True
    >>> '"base": "."' in out, 'href="x.html"' in out
    (True, True)
    >>> '"search": "w.js"' in out
    True
    >>> out.startswith('<head><script>if(location.protocol!=="file:")document.write(')
    True
    """
    html = relative_404(html)
    js_root = json.dumps(root)
    at_root = f'(location.protocol==="file:"?".":{js_root})'
    html = html.replace('__md_scope=new URL("/",location)',
                        f"__md_scope=new URL({at_root},location)")
    html = html.replace('"base": "/"', '"base": "."')
    html = re.sub(r'"search": "/(?!/)', '"search": "', html)
    # the theme reads its configuration (#__config) when its bundle runs: from a
    # server, the root and the search worker as absolute paths
    fix = ('<script>(function(){if(location.protocol==="file:")return;'
           'var e=document.getElementById("__config"),c=JSON.parse(e.textContent);'
           f'c.base={js_root};c.search={js_root}+c.search;e.textContent=JSON.stringify(c)}})()'
           "</script>")
    html = re.sub(r'(<script id="__config"[^>]*>.*?</script>)', lambda m: m.group(1) + fix, html,
                  count=1, flags=re.DOTALL)
    base = ('<script>if(location.protocol!=="file:")document.write('
            f"'<base href=\\\"{root}\\\">')</script>")
    return html.replace("<head>", "<head>" + base, 1)


def on_post_template(output_content, template_name, config):
    if template_name == "404.html":
        import urllib.parse

        root = urllib.parse.urlsplit(config.get("site_url") or "").path or "/"
        return drop_svg_namespace(dedent_html(page_404(output_content, root)))
    return output_content


# The theme's choice of index: the script from file://, the JSON otherwise.
_INDEX_CHOICE = re.compile(
    r'return location\.protocol==="file:"\?'
    r'(\w+\(`\$\{new URL\("search/search_index\.js",\w+\.base\)\}`\)\.pipe\(\w+\(\(\)=>__index\),'
    r'\w+\(1\)\)):')

# The index as an observable that subscribes to the theme's (which inserts the
# script) only when the reader first focuses or types into the search box.
_LAZY = ('(function(o){{return new o.constructor(function(s){{var u,'
         'g=function(){{u||(u=o.subscribe(s))}},'
         'q=document.querySelector("[data-md-component=search-query]");'
         'q&&document.activeElement!==q?(q.addEventListener("focus",g,{{once:!0}}),'
         'q.addEventListener("input",g,{{once:!0}})):g();'
         'return function(){{u&&u.unsubscribe()}}}})}})({index})')


def load_index_as_script(bundle: str) -> tuple[str, int]:
    """The theme's bundle: the index always as a script, loaded on the search box's first use.

    Every page fetched the 0.68 MB index whether or not its reader searched;
    now the script is inserted when the search box first gets the focus (a
    click on it, the search icon, or the theme's keyboard shortcut) or input.

    >>> js = ('function ks(){return location.protocol==="file:"?'
    ...       '_t(`${new URL("search/search_index.js",Or.base)}`).pipe(m(()=>__index),Z(1)):'
    ...       'ze(new URL("search/search_index.json",Or.base))}')
    >>> out, n = load_index_as_script(js)
    >>> n, out.startswith('function ks(){return true?(function(o){return new o.constructor(')
    (1, True)
    >>> '.pipe(m(()=>__index),Z(1)))' in out
    True
    >>> out.endswith(':ze(new URL("search/search_index.json",Or.base))}')
    True
    """
    return _INDEX_CHOICE.subn(lambda m: "return true?" + _LAZY.format(index=m.group(1)) + ":",
                              bundle)


def _single_search_index(site: str) -> int:
    """Remove search_index.json once the theme loads search_index.js everywhere; bytes freed."""
    json_index = os.path.join(site, "search", "search_index.json")
    if not (os.path.isfile(json_index)
            and os.path.isfile(os.path.join(site, "search", "search_index.js"))):
        return 0
    bundles = glob.glob(os.path.join(site, "assets", "javascripts", "bundle.*.min.js"))
    changed = []
    for path in bundles:
        with open(path, encoding="utf-8") as f:
            text, n = load_index_as_script(f.read())
        if n == 1:
            changed.append((path, text))
    if len(bundles) != 1 or len(changed) != 1:
        log.warning("site_size: the theme's search index loader was not found (%d bundles); "
                    "search_index.json and search_index.js both stay", len(bundles))
        return 0
    path, text = changed[0]
    with open(path, "w", encoding="utf-8") as f:
        f.write(text)
    freed = os.path.getsize(json_index)
    os.remove(json_index)
    return freed


@event_priority(-200)  # after the offline plugin (-100) has written search_index.js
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
    index_freed = _single_search_index(site)
    compact = _sibling("notebooks").compact_png
    for path in glob.glob(os.path.join(site, "assets", "**", "*.png"), recursive=True):
        with open(path, "rb") as f:
            data = f.read()
        small = compact(data)
        if len(small) < len(data):
            with open(path, "wb") as f:
                f.write(small)
            freed += len(data) - len(small)
    log.info("site_size: removed %d unused theme files, re-encoded figures (%.1f MB); "
             "search index once (-%.2f MB)", len(doomed), freed / 1e6, index_freed / 1e6)
