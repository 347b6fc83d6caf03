r"""MkDocs hook: every formula typeset when the site is built, by MathJax itself.

The pages used to carry their TeX (``\(...\)`` from pymdownx.arithmatex,
``$...$`` in the notebooks' Markdown cells) and a 0.97 MB MathJax that
typeset it in the reader's browser: raw TeX with JavaScript off, and blank
gaps of 13-31 s on a phone while it worked. Now MathJax 3.2.2 (the same
components the site shipped: TeX input with ams, newcommand, configmacros;
CommonHTML output; the hidden MathML copy for screen readers) runs once, at
build time, in an embedded V8 (the ``mini-racer`` wheel: no Node.js), and the
pages get its HTML output. The browser needs no JavaScript for math: one
stylesheet (``assets/mathjax/mathjax.css``, written at the end of the build
with the rules of every character the site uses) and MathJax's web fonts
(``assets/mathjax/fonts``, only the files some formula uses).

Math is found as MathJax found it in the browser (``find_math``): ``$...$``,
``\(...\)`` inline, ``$$...$$``, ``\[...\]`` and ``\begin{env}...\end{env}``
displayed, braces balanced, ``\$`` an escaped dollar, never inside ``pre``,
``code``, ``script``, ``style``, ``textarea`` or an element of class
``tex2jax_ignore`` / ``mathjax_ignore``; math does not span an element
boundary. A formula MathJax cannot typeset (an unknown macro, a missing
brace) or that needs a font the site does not ship is a build warning, so
``mkdocs build --strict`` fails instead of a page showing an error.

MathJax's JavaScript lives in ``docs/_hooks/mathjax/`` (not on the site);
``adaptors/liteDOM.js`` is its DOM for a JavaScript engine without a browser.
The CommonHTML output measured in a browser has two things a DOM without
layout cannot know: the height of a numbered equation's row (``NaNem``,
dropped: the browser sizes the row) and the width of text in no MathJax font
(an estimate, dropped: the browser sizes it).
"""

from __future__ import annotations

import html as html_lib
import json
import logging
import os
import re
from pathlib import Path
from typing import NamedTuple

from mkdocs.plugins import event_priority

log = logging.getLogger("mkdocs.hooks.math_render")

HERE = Path(__file__).resolve().parent
MATHJAX_DIR = HERE / "mathjax"
FONT_DIR = HERE.parent / "assets" / "mathjax" / "fonts"
CSS_PATH = "assets/mathjax/mathjax.css"  # in the site, beside fonts/
FIT_JS = "javascripts/math-fit.js"
SCALE = 1.195

# The components, in the order the loader asks for them.
COMPONENTS = ("adaptors/liteDOM", "core", "input/tex-base", "[tex]/ams", "[tex]/newcommand",
              "[tex]/configmacros", "output/chtml", "a11y/assistive-mml")

# The site's TeX configuration (it was docs/javascripts/mathjax-config.js).
TEX_CONFIG = {
    "packages": ["base", "ams", "newcommand", "configmacros"],
    "tags": "ams",
    "macros": {
        "boldsymbol": ["\\mathbf{#1}", 1],
        "bm": ["\\mathbf{#1}", 1],
        "sgn": "\\operatorname{sgn}",
    },
}
SKIP_TAGS = ("script", "noscript", "style", "textarea", "pre", "code", "annotation",
             "annotation-xml", "mjx-container", "svg", "math")
IGNORE_CLASS = re.compile(r"(?:^|\s)(?:tex2jax_ignore|mathjax_ignore)(?:\s|$)")


# --------------------------------------------------------------------------- finding math


class Math(NamedTuple):
    """One formula found in a text: its TeX, whether displayed, its delimiters."""

    tex: str
    display: bool
    open: str
    close: str


_INLINE = {"$": "$", "\\(": "\\)"}
_DISPLAY = {"$$": "$$", "\\[": "\\]"}
_START = re.compile(r"\$\$|\\\[|\\\(|\$|\\begin\s*\{([^}]*)\}|\\([\\$])")


def _find_close(text: str, i: int, close: str) -> int | None:
    """Index of ``close`` at brace depth 0 from ``i`` (control sequences skipped), or None."""
    depth = 0
    n = len(text)
    while i < n:
        if text.startswith(close, i) and depth == 0:
            return i
        c = text[i]
        if c == "\\":
            i += 2
            continue
        if c == "{":
            depth += 1
        elif c == "}" and depth:
            depth -= 1
        i += 1
    return None


def find_math(text: str, unclosed: list[str] | None = None) -> list[str | Math]:
    r"""``text`` split into plain text and formulas, as MathJax's TeX finder splits it.

    >>> for piece in find_math(r"costs \$5, so $x^2$ and \(y\) and $$z$$"):
    ...     print(repr(piece))
    'costs $5, so '
    Math(tex='x^2', display=False, open='$', close='$')
    ' and '
    Math(tex='y', display=False, open='\\(', close='\\)')
    ' and '
    Math(tex='z', display=True, open='$$', close='$$')
    >>> find_math("a $b{c$d}$ e")  # the close delimiter counts only outside braces
    ['a ', Math(tex='b{c$d}', display=False, open='$', close='$'), ' e']
    >>> left = []
    >>> find_math("values of $|x| are small", left)  # unclosed: left as text, and noted
    ['values of $|x| are small']
    >>> left
    ['$|x| are small']
    >>> find_math(r"\begin{aligned}a&=b\end{aligned}")[0].tex
    '\\begin{aligned}a&=b\\end{aligned}'
    """
    out: list[str | Math] = []
    plain: list[str] = []
    pos = 0
    i = 0
    while True:
        m = _START.search(text, i)
        if m is None:
            break
        token = m.group(0)
        if m.group(2) is not None:  # \$ or \\ outside math: the character itself
            plain.append(text[pos:m.start()] + m.group(2))
            pos = i = m.end()
            continue
        if m.group(1) is not None:  # \begin{env} ... \end{env}
            end = re.compile(r"\\end\s*\{" + re.escape(m.group(1)) + r"\}")
            j, depth = m.end(), 0
            found = None
            while j < len(text):
                e = end.match(text, j)
                if e and depth == 0:
                    found = e
                    break
                c = text[j]
                if c == "\\":
                    j += 2
                    continue
                depth += c == "{"
                depth -= c == "}" and depth > 0
                j += 1
            if found is None:
                if unclosed is not None:
                    unclosed.append(text[m.start():m.start() + 60])
                i = m.end()
                continue
            math = Math(text[m.start():found.end()], True, "", "")
            stop = found.end()
        else:
            display = token in _DISPLAY
            close = (_DISPLAY if display else _INLINE)[token]
            j = _find_close(text, m.end(), close)
            if j is None:
                if unclosed is not None:
                    unclosed.append(text[m.start():m.start() + 60])
                i = m.end()
                continue
            math = Math(text[m.end():j], display, token, close)
            stop = j + len(close)
        plain.append(text[pos:m.start()])
        if "".join(plain):
            out.append("".join(plain))
        plain = []
        out.append(math)
        pos = i = stop
    plain.append(text[pos:])
    if "".join(plain):
        out.append("".join(plain))
    return out


# --------------------------------------------------------------------------- the sources

_FENCE = re.compile(r"^(```|~~~).*?^\1[ \t]*$", re.DOTALL | re.MULTILINE)
_CODE_SPAN = re.compile(r"(`+)(?!`).+?(?<!`)\1(?!`)", re.DOTALL)
_AUTODOC = re.compile(r"^::: .*(?:\n[ \t]+.*)*", re.MULTILINE)  # mkdocstrings and options
_SNIPPET = re.compile(r"""^\s*--8<--\s+["']([^"']+)["']""", re.MULTILINE)


def unbalanced_math(text: str) -> list[str]:
    r"""The unbalanced math delimiters of one Markdown text (a page or a notebook cell).

    Code (fenced blocks, backtick spans) and ``\$`` do not count. Per
    paragraph (blank-line separated; a ``$$`` display may span blank lines
    only if the whole text pairs): an odd number of ``$$`` or of single
    ``$``, or unequal ``\(``/``\)`` and ``\[``/``\]``. Each problem quotes
    the paragraph's start.

    >>> unbalanced_math("so values of $|x|\nbelow about $10^{-12}$ are noise")
    ['an odd number (3) of $ in: so values of $|x| below about $10^{-12}$ are noise']
    >>> unbalanced_math("costs \\$5, `a $ b`, $x$ and $$y$$\n\n```\n$\n```")
    []
    >>> unbalanced_math(r"\(x")
    ['1 \\( but 0 \\) in: \\(x']
    """
    text = _AUTODOC.sub("", _FENCE.sub("", text))
    text = _CODE_SPAN.sub("", text)
    text = text.replace("\\\\", "").replace("\\$", "")
    problems = []
    paragraphs = re.split(r"\n[ \t]*\n", text)
    if text.count("$$") % 2 == 0:
        # displays may hold blank lines: pair $$ over the whole text, then check the rest
        rest = re.sub(r"\$\$.*?\$\$", " ", text, flags=re.DOTALL)
        paragraphs = re.split(r"\n[ \t]*\n", rest)
    for para in paragraphs:
        quote = " ".join(para.split())[:90]
        doubles = para.count("$$")
        if doubles % 2:
            problems.append(f"an odd number ({doubles}) of $$ in: {quote}")
        singles = para.replace("$$", "").count("$")
        if singles % 2:
            problems.append(f"an odd number ({singles}) of $ in: {quote}")
        for a, b in (("\\(", "\\)"), ("\\[", "\\]")):
            if para.count(a) != para.count(b):
                problems.append(f"{para.count(a)} {a} but {para.count(b)} {b} in: {quote}")
    return problems


def _notebook_problems(docs_dir: Path) -> list[str]:
    """Unbalanced delimiters in the Markdown cells of every notebook of the site."""
    problems = []
    for nb_path in sorted((docs_dir / "notebooks").glob("*.ipynb")):
        cells = json.loads(nb_path.read_text(encoding="utf-8")).get("cells", [])
        for i, cell in enumerate(cells):
            if cell.get("cell_type") != "markdown":
                continue
            source = cell.get("source", "")
            source = "".join(source) if isinstance(source, list) else source
            problems += [f"notebooks/{nb_path.name}, cell {i}: {p}"
                         for p in unbalanced_math(source)]
    return problems


def on_pre_build(config):
    for problem in _notebook_problems(Path(config["docs_dir"])):
        log.warning("math_render: unbalanced math delimiters: %s", problem)


def on_page_markdown(markdown, page, config, files):  # noqa: ARG001
    if page.file.src_uri.endswith(".ipynb"):
        return markdown
    texts = [(page.file.src_uri, markdown)]
    for name in _SNIPPET.findall(markdown):  # files included by pymdownx.snippets
        path = Path(config["config_file_path"]).parent / name
        if path.is_file():
            texts.append((f"{page.file.src_uri} (included {name})",
                          path.read_text(encoding="utf-8")))
    for where, text in texts:
        for problem in unbalanced_math(_SNIPPET.sub("", text)):
            log.warning("math_render: unbalanced math delimiters: %s: %s", where, problem)
    return markdown


# --------------------------------------------------------------------------- MathJax


class MathJax:
    """MathJax 3 in an embedded V8, writing CommonHTML.

    >>> mj = MathJax()
    >>> out = mj.render("x^2", display=False)
    >>> out.startswith('<mjx-container class="MathJax" jax="CHTML"'), "<math" in out
    (True, True)
    >>> mj.error_of(mj.render(r"\\nosuchmacro", display=False))
    'Undefined control sequence \\\\nosuchmacro'
    """

    def __init__(self, font_url: str = "fonts"):
        try:
            from py_mini_racer import MiniRacer
        except ImportError as exc:  # pragma: no cover - the docs extra installs it
            raise RuntimeError("math_render: the docs extra's mini-racer is not installed "
                               "(pip install -e '.[docs]')") from exc
        sources = {}
        for name in COMPONENTS + ("output/chtml/fonts/tex",):  # chtml asks for its font
            rel = name.replace("[tex]", "input/tex/extensions") + ".js"
            sources["./" + rel] = (MATHJAX_DIR / rel).read_text(encoding="utf-8")
        self.ctx = MiniRacer()
        self.ctx.eval("var __sources = " + json.dumps(sources) + ";")
        config = {
            "tex": TEX_CONFIG,
            # In the browser MathJax scaled every formula to the x-height of the
            # text around it: 119.5 % for the site's system font stack on every
            # page (measured in Chromium, theory-tracking, notebook 04, an API
            # page). Without a layout engine it cannot measure: the same scale.
            "chtml": {"fontURL": font_url, "scale": SCALE, "matchFontHeight": False},
            "loader": {"paths": {"mathjax": "."}, "load": list(COMPONENTS)},
            "startup": {"typeset": False},
        }
        self.ctx.eval("var MathJax = " + json.dumps(config) + ";"
                      # the loader asks for each component by path: run its source
                      "MathJax.loader.require = function (path) {"
                      "  if (!(path in __sources)) throw new Error('no component ' + path);"
                      "  (0, eval)(__sources[path]); };")
        self.ctx.eval((MATHJAX_DIR / "startup.js").read_text(encoding="utf-8"))
        status = self.ctx.eval(
            "MathJax.startup.promise.then(() => 'ok', (e) => 'failed: ' + e.message)")
        status = status.get(timeout=60) if hasattr(status, "get") else status
        if status != "ok":
            raise RuntimeError(f"math_render: MathJax did not start ({status})")

    def reset(self) -> None:
        """Forget equation numbers and labels (each page starts afresh, as in the browser)."""
        self.ctx.eval("MathJax.texReset()")

    def render(self, tex: str, display: bool) -> str:
        """The CommonHTML (with its hidden MathML copy) of one formula."""
        out = self.ctx.eval(
            "MathJax.startup.adaptor.outerHTML(MathJax.tex2chtml("
            + json.dumps(tex) + ", {display: " + ("true" if display else "false") + "}))")
        return _tidy(out)

    @staticmethod
    def error_of(rendered: str) -> str | None:
        """MathJax's error message if ``rendered`` is an error, else None."""
        m = re.search(r'data-mjx-error="([^"]*)"', rendered)
        if m:
            return html_lib.unescape(m.group(1))
        return "error" if "<mjx-merror" in rendered else None

    def stylesheet(self) -> str:
        """The CSS for every character typeset so far (and MathJax's fixed rules)."""
        return self.ctx.eval("MathJax.startup.adaptor.textContent(MathJax.chtmlStylesheet())")


_NAN_STYLE = re.compile(r'\s*style="(?:[\w-]+: NaNem;\s*)+"')
_NAN_DECL = re.compile(r"\s*[\w-]+: NaNem;")
_UTEXT_WIDTH = re.compile(r'(<mjx-utext\b[^>]*?) style="width: [\d.]+px;"')


def _tidy(out: str) -> str:
    """CommonHTML without the sizes a DOM without layout cannot know (see the module).

    Also without two attributes an HTML page does not need (0.26 MB of the site):
    the MathML namespace (the HTML parser gives ``<math>`` its namespace) and
    ``unselectable="on"`` (for Internet Explorer; the stylesheet's
    ``user-select: none`` does it).
    """
    out = out.replace(' xmlns="http://www.w3.org/1998/Math/MathML"', "")
    out = out.replace(' unselectable="on"', "")
    out = _NAN_STYLE.sub("", out)
    out = _NAN_DECL.sub("", out)
    return _UTEXT_WIDTH.sub(r"\1", out)


# --------------------------------------------------------------------------- pages

_TAG = re.compile(r"<(/?)([a-zA-Z][\w:-]*)([^>]*)>|<!--.*?-->", re.DOTALL)
_VOID = {"area", "base", "br", "col", "embed", "hr", "img", "input", "link", "meta",
         "source", "track", "wbr"}
_CLASS = re.compile(r'\bclass\s*=\s*(?:"([^"]*)"|\'([^\']*)\')')


def _texts(page_html: str):
    """(start, end) of each text run of ``page_html``'s body where math may be found."""
    stack: list[str] = []  # open elements that stop math (skipped tags, ignore classes)
    body = re.search(r"<body\b", page_html)
    pos = body.start() if body else 0
    for m in _TAG.finditer(page_html, pos):
        if m.start() > pos and not stack:
            yield pos, m.start()
        pos = m.end()
        if m.group(2) is None:  # a comment
            continue
        closing, name, attrs = m.group(1), m.group(2).lower(), m.group(3)
        if closing:
            if stack and stack[-1] == name:
                stack.pop()
            continue
        if name in _VOID or attrs.rstrip().endswith("/"):
            continue
        cls = _CLASS.search(attrs)
        ignored = cls and IGNORE_CLASS.search(cls.group(1) or cls.group(2) or "")
        if stack:
            if name == stack[-1]:
                stack.append(name)  # nested element of the same name inside a skipped one
        elif name in SKIP_TAGS or ignored:
            stack.append(name)
    if pos < len(page_html) and not stack:
        yield pos, len(page_html)


class Renderer:
    """Typesets pages; remembers the problems and the fonts the formulas use."""

    def __init__(self):
        self.mathjax = MathJax()
        self.problems: list[str] = []
        self.formulas = 0
        self.cache: dict[tuple[str, bool], str] = {}

    def typeset(self, tex: str, display: bool, where: str) -> str:
        key = (tex, display)
        if key not in self.cache:
            out = self.mathjax.render(tex, display)
            err = MathJax.error_of(out)
            if err:
                self.problems.append(f"{where}: MathJax cannot typeset {tex[:80]!r}: {err}")
            self.cache[key] = out
        self.formulas += 1
        return self.cache[key]

    def page(self, page_html: str, where: str) -> tuple[str, int]:
        """``page_html`` with every formula typeset; (html, formulas on it)."""
        self.mathjax.reset()
        parts, last, count = [], 0, 0
        for a, b in _texts(page_html):
            raw = page_html[a:b]
            if not any(s in raw for s in ("$", "\\(", "\\[", "\\begin")):
                continue
            left: list[str] = []
            pieces = find_math(html_lib.unescape(raw), left)
            self.problems += [f"{where}: an unclosed math delimiter: {t!r}" for t in left]
            if not any(isinstance(p, Math) for p in pieces):
                continue
            parts.append(page_html[last:a])
            for p in pieces:
                if isinstance(p, Math):
                    # equation numbers need the page's own state: no cache across tags
                    if "\\tag" in p.tex or "\\label" in p.tex:
                        out = _tidy(self.mathjax.render(p.tex, p.display))
                        self.formulas += 1
                    else:
                        out = self.typeset(p.tex, p.display, where)
                    parts.append(out)
                    count += 1
                else:
                    parts.append(html_lib.escape(p, quote=False))
            last = b
        parts.append(page_html[last:])
        return "".join(parts), count


_RENDERER: Renderer | None = None


def _renderer() -> Renderer:
    global _RENDERER
    if _RENDERER is None:
        _RENDERER = Renderer()
    return _RENDERER


def _head_links(depth: int) -> str:
    up = "../" * depth
    return (f'<link rel="stylesheet" href="{up}{CSS_PATH}">'
            f'<script src="{up}{FIT_JS}" defer></script>')


def on_startup(command, dirty):  # noqa: ARG001 (mkdocs hook signature)
    global _RENDERER
    _RENDERER = None  # a new build (mkdocs serve) starts with a new MathJax


@event_priority(50)  # before site_size's post_page (which removes indentation)
def on_post_page(output, page, config):  # noqa: ARG001
    r = _renderer()
    out, count = r.page(output, page.file.src_uri)
    if count:
        out = out.replace("</head>", _head_links(page.url.count("/")) + "</head>", 1)
    return out


_FONT_FACE = re.compile(r"@font-face\s*/\*[^*]*\*/\s*\{[^}]*\}|@font-face\s*\{[^}]*\}")
_FAMILY = re.compile(r"font-family:\s*(MJXTEX[\w-]*)")
_FONT_URL = re.compile(r'url\("?fonts/([^")]+)"?\)')


def used_fonts(css: str, rendered: str) -> dict[str, str]:
    r"""Font family -> file of every MathJax font class that ``rendered`` uses.

    >>> css = ('.TEX-B {font-family: MJXZERO, MJXTEX-B}\n'
    ...        '@font-face {font-family: MJXTEX-B; src: url("fonts/MathJax_Main-Bold.woff")}\n'
    ...        '@font-face {font-family: MJXTEX; src: url("fonts/MathJax_Main-Regular.woff")}')
    >>> used_fonts(css, '<mjx-c class="mjx-c1D400 TEX-B"></mjx-c>')
    {'MJXTEX-B': 'MathJax_Main-Bold.woff', 'MJXTEX': 'MathJax_Main-Regular.woff'}
    """
    files = {}
    for face in _FONT_FACE.findall(css):
        fam, url = _FAMILY.search(face), _FONT_URL.search(face)
        if fam and url:
            files[fam.group(1)] = url.group(1)
    used = {"MJXTEX"}  # the default family of every character without a class
    for cls in set(re.findall(r"\bTEX-[A-Z0-9]+\b", rendered)):
        m = re.search(r"\." + cls + r"\s*\{[^}]*font-family:\s*MJXZERO,\s*(MJXTEX[\w-]*)", css)
        if m:
            used.add(m.group(1))
    return {fam: files[fam] for fam in sorted(used, key=lambda f: (f != "MJXTEX-B", f))
            if fam in files}


def on_post_build(config):
    r = _RENDERER
    if r is None or not r.formulas:
        return
    for problem in r.problems:
        log.warning("math_render: %s", problem)
    css = r.mathjax.stylesheet()
    rendered = "".join(r.cache.values())
    fonts = used_fonts(css, rendered) | {"MJXZERO": "MathJax_Zero.woff"}
    missing = sorted(f for f in set(fonts.values()) if not (FONT_DIR / f).is_file())
    for f in missing:
        log.warning("math_render: a formula needs the font %s, which docs/assets/mathjax/fonts "
                    "does not have (copy it from MathJax 3.2.2's es5/output/chtml/fonts/woff-v2)",
                    f)
    # @font-face only for the fonts some formula uses; unused font files left out
    keep = set(fonts.values())
    css = _FONT_FACE.sub(lambda m: m.group(0) if any(f in m.group(0) for f in keep) else "", css)
    site_fonts = Path(config["site_dir"]) / "assets" / "mathjax" / "fonts"
    for path in site_fonts.glob("*.woff"):
        if path.name not in keep:
            path.unlink()
    out = Path(config["site_dir"]) / CSS_PATH
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(css, encoding="utf-8")
    log.info("math_render: %d formulas typeset at build time (%d distinct); %s %.0f KB, "
             "%d font files", r.formulas, len(r.cache), CSS_PATH, len(css) / 1e3, len(keep))
    if os.environ.get("ADAPTIVEBOOK_MATH_REPORT"):
        Path(os.environ["ADAPTIVEBOOK_MATH_REPORT"]).write_text(
            json.dumps({"formulas": r.formulas, "distinct": len(r.cache),
                        "problems": r.problems}), encoding="utf-8")
