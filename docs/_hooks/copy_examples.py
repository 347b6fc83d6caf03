"""MkDocs hook: the copy button of a Python console example copies code only.

Material's copy button copies a code block's text, or, if the block sits in
an element with a ``data-copy`` attribute, that attribute. The API pages'
Examples are console sessions (``>>> `` and ``... `` prompts, printed
output, tracebacks): pasted as shown they do not run. For every highlighted
block that has a prompt (Pygments' ``gp`` class) this hook writes the
statements alone, without prompts, into ``data-copy`` on the block's
``<div class="highlight">``. The browser test checks what is copied.

Line breaks in the attribute are written ``&#10;``: docs/_hooks/site_size.py
removes the indentation after every raw line break outside ``<pre>`` (an
attribute lies outside it), which took the indentation of ``...`` lines and
made the copy raise IndentationError. The browser decodes ``&#10;`` into the
same line break.
"""

from __future__ import annotations

import html
import re

_BLOCK = re.compile(r'<div class="highlight"><pre>(.*?)</pre></div>', re.DOTALL)
_PROMPT = re.compile(r'^<span class="gp">(?:&gt;&gt;&gt;|\.\.\.)(?: |\u00a0)?</span>')
_TAG = re.compile(r"<[^>]+>")


def copy_text(code_html: str) -> str | None:
    """The statements of a highlighted console session, or None if it has no prompt.

    >>> copy_text('<code><span class="gp">&gt;&gt;&gt; </span><span class="n">x</span> = 1\\n'
    ...           '<span class="gp">... </span>y\\n<span class="go">out</span>\\n</code>')
    'x = 1\\ny'
    >>> copy_text('<code>plain</code>') is None
    True
    """
    if 'class="gp"' not in code_html:
        return None
    kept = []
    for line in code_html.split("\n"):
        line = re.sub(r"^(?:<span></span>)?<code>", "", line)
        m = _PROMPT.match(line)
        if m:
            kept.append(html.unescape(_TAG.sub("", line[m.end():])))
    return "\n".join(kept).rstrip()


def add_copy_text(page_html: str) -> str:
    def repl(m: re.Match) -> str:
        text = copy_text(m.group(1))
        if text is None:
            return m.group(0)
        attr = html.escape(text, quote=True).replace("\n", "&#10;")
        return f'<div class="highlight" data-copy="{attr}"><pre>{m.group(1)}</pre></div>'

    return _BLOCK.sub(repl, page_html)


def on_page_content(html_text, page, config, files):  # noqa: ARG001 (mkdocs hook signature)
    return add_copy_text(html_text)
