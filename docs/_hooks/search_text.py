r"""MkDocs hook: search entries in plain text.

The search plugin stores each section's title and text as the page has them:
TeX for MathJax (``\(\dot x=u+ax^2\)``, ``$\mathcal N$``), the heading's
permalink mark (notebook titles ended in a pilcrow) and, for a notebook, the
"Download this notebook" line as the text of its first entry, which the
search box shows as its snippet. After the plugin has written
``search/search_index.json`` and before the offline plugin copies it into
``search_index.js`` (``event_priority``), every title and text gets its math
as readable text (``tex_to_text``: Greek letters and operators as Unicode
characters, ``\frac{a}{b}`` as a/b, accents as combining marks), titles lose
the pilcrow, and a notebook's first entry starts with its first paragraph.
"""

from __future__ import annotations

import json
import logging
import os
import re
import unicodedata

from mkdocs.plugins import event_priority

log = logging.getLogger("mkdocs.hooks.search_text")

_SYMBOLS = {
    "alpha": "α", "beta": "β", "gamma": "γ", "delta": "δ", "epsilon": "ε", "varepsilon": "ε",
    "zeta": "ζ", "eta": "η", "theta": "θ", "vartheta": "ϑ", "iota": "ι", "kappa": "κ",
    "lambda": "λ", "mu": "μ", "nu": "ν", "xi": "ξ", "pi": "π", "rho": "ρ", "sigma": "σ",
    "tau": "τ", "upsilon": "υ", "phi": "φ", "varphi": "φ", "chi": "χ", "psi": "ψ",
    "omega": "ω", "Gamma": "Γ", "Delta": "Δ", "Theta": "Θ", "Lambda": "Λ", "Xi": "Ξ",
    "Pi": "Π", "Sigma": "Σ", "Phi": "Φ", "Psi": "Ψ", "Omega": "Ω",
    "le": "≤", "leq": "≤", "ge": "≥", "geq": "≥", "ne": "≠", "neq": "≠", "approx": "≈",
    "to": "→", "rightarrow": "→", "Rightarrow": "⇒", "mapsto": "↦", "infty": "∞",
    "cdot": "·", "times": "×", "pm": "±", "mp": "∓", "partial": "∂", "nabla": "∇",
    "in": "∈", "notin": "∉", "subset": "⊂", "sum": "Σ", "prod": "∏", "int": "∫",
    "sqrt": "√", "top": "ᵀ", "ldots": "…", "dots": "…", "cdots": "⋯", "lvert": "|",
    "rvert": "|", "lVert": "‖", "rVert": "‖", "vert": "|", "Vert": "‖", "langle": "⟨",
    "rangle": "⟩", "sim": "∼", "equiv": "≡", "forall": "∀", "exists": "∃", "quad": " ",
    "qquad": " ", "sgn": "sgn", "sin": "sin", "cos": "cos", "exp": "exp", "ln": "ln",
    "log": "log", "max": "max", "min": "min", "sup": "sup", "inf": "inf", "lim": "lim",
    "det": "det", "circ": "∘", "ell": "ℓ", "star": "⋆", "colon": ":",
}
_ACCENTS = {"dot": "\u0307", "ddot": "\u0308", "hat": "\u0302", "widehat": "\u0302",
            "tilde": "\u0303", "widetilde": "\u0303", "bar": "\u0304", "overline": "\u0305",
            "underline": "\u0332", "vec": "\u20d7"}
_DROP = ("left", "right", "big", "Big", "bigl", "bigr", "Bigl", "Bigr", "bigg", "Bigg",
         "biggl", "biggr", "Biggl", "Biggr", "displaystyle", "textstyle", "!", "limits",
         "nolimits")
_WRAP = ("mathrm", "mathbf", "mathit", "mathsf", "mathcal", "mathbb", "mathtt", "text",
         "textrm", "textbf", "textit", "operatorname", "boldsymbol", "bm", "mbox")
_GROUP = r"(\{(?:[^{}]|\{[^{}]*\})*\}|\\[a-zA-Z]+|[^\s{}\\])"


def _ungroup(g: str) -> str:
    return g[1:-1] if g.startswith("{") and g.endswith("}") else g


def tex_to_text(tex: str) -> str:
    r"""A TeX formula as readable plain text.

    >>> tex_to_text(r"\dot x=u+ax^2")
    'ẋ=u+ax^2'
    >>> tex_to_text(r"\mu(t)=e^{\lambda t},\ \hat\theta\le\frac{1}{2}\delta_{\Delta_\theta}")
    'μ(t)=e^(λ t), θ̂≤1/2 δ_(Δ_θ)'
    >>> tex_to_text(r"\mathcal N(\xi)\in\mathbb R")
    'N(ξ)∈R'
    """
    s = re.sub(r"\\([a-zA-Z]+)",
               lambda m: _SYMBOLS[m.group(1)] if m.group(1) in _SYMBOLS else m.group(0), tex)
    s = re.sub(r"\\[ ,;:]", " ", s)
    for _ in range(4):  # nested constructs, innermost first
        s = re.sub(r"\\[td]?frac\s*" + _GROUP + r"\s*" + _GROUP,
                   lambda m: f"{_ungroup(m.group(1))}/{_ungroup(m.group(2))} ", s)
        s = re.sub(r"\\(" + "|".join(_WRAP) + r")\s*" + _GROUP,
                   lambda m: _ungroup(m.group(2)), s)
        s = re.sub(r"\\(" + "|".join(_ACCENTS) + r")(?![a-zA-Z])\s*" + _GROUP,
                   lambda m: _ungroup(m.group(2)) + _ACCENTS[m.group(1)], s)
    s = re.sub(r"\\(" + "|".join(re.escape(d) for d in _DROP) + r")(?![a-zA-Z])", "", s)
    s = re.sub(r"\\([a-zA-Z]+)", lambda m: m.group(1), s)
    s = re.sub(r"\\([{}|_$%&#])", r"\1", s)
    s = re.sub(r"([_^])\{([^{}]*)\}",
               lambda m: m.group(1) + (m.group(2) if len(m.group(2)) == 1 else f"({m.group(2)})"),
               s)
    s = s.replace("{", "").replace("}", "").replace("&", " ").replace("\\\\", "; ")
    s = re.sub(r"\s+", " ", s).strip()
    # no space left beside an operator or a bracket; accents on their letter
    s = re.sub(r" ?([=≤≥≠≈→⇒∈·×±,)\]|]) ?",
               lambda m: m.group(1) + (" " if m.group(1) == "," else ""), s)
    s = re.sub(r"([(\[]) ", r"\1", s)
    return unicodedata.normalize("NFC", s).strip()


_MATH = re.compile(r"\\\((.+?)\\\)|\\\[(.+?)\\\]|\$\$(.+?)\$\$|(?<![\\$])\$([^$]+?)\$",
                   re.DOTALL)


def plain_text(text: str) -> str:
    r"""``text`` with every delimited formula as readable text.

    >>> plain_text(r"Section III-A: \(\dot x=u+ax^2\) and $\mathcal N$")
    'Section III-A: ẋ=u+ax^2 and N'
    """
    return _MATH.sub(lambda m: tex_to_text(next(g for g in m.groups() if g is not None)), text)


_DOWNLOAD = re.compile(r"^\s*<p>\s*Download this notebook.*?</p>\s*", re.DOTALL)


def clean_entry(entry: dict) -> dict:
    """One search entry with plain-text title and text, no pilcrow, no download line."""
    title = re.sub(r"\s*¶\s*$", "", entry.get("title", ""))
    entry["title"] = plain_text(title)
    entry["text"] = plain_text(entry.get("text", ""))
    return entry


def first_paragraphs(docs: list[dict]) -> list[dict]:
    """A notebook's top entry starts with the first paragraph under its title.

    The top entry (no ``#``) of a notebook holds the download line and text
    outside any section; its snippet should be the notebook's own first
    paragraph, which the search plugin files under the title's entry.

    >>> docs = [{"location": "notebooks/a.html", "title": "A",
    ...          "text": "<p>Download this notebook (a.ipynb).</p> <p>later</p>"},
    ...         {"location": "notebooks/a.html#a", "title": "A",
    ...          "text": "<p>You will learn x.</p><p>more</p>"}]
    >>> first_paragraphs(docs)[0]["text"]
    '<p>You will learn x.</p> <p>later</p>'
    """
    by_page: dict[str, list[dict]] = {}
    for e in docs:
        by_page.setdefault(e.get("location", "").split("#")[0], []).append(e)
    for page, entries in by_page.items():
        if not page.startswith("notebooks/"):
            continue
        top = next((e for e in entries if "#" not in e["location"]), None)
        first = next((e for e in entries if "#" in e["location"]), None)
        if top is None:
            continue
        rest = _DOWNLOAD.sub("", top.get("text", ""))
        para = re.match(r"\s*(<p>.*?</p>)", first.get("text", ""), re.DOTALL) if first else None
        top["text"] = (para.group(1) + " " + rest).strip() if para else rest
    return docs


@event_priority(-50)  # after the search plugin wrote the index, before the offline plugin
def on_post_build(config):
    path = os.path.join(config["site_dir"], "search", "search_index.json")
    if not os.path.isfile(path):
        log.warning("search_text: %s not found; search entries keep their TeX", path)
        return
    with open(path, encoding="utf-8") as f:
        index = json.load(f)
    index["docs"] = [clean_entry(e) for e in first_paragraphs(index.get("docs", []))]
    with open(path, "w", encoding="utf-8") as f:
        json.dump(index, f, ensure_ascii=False, separators=(",", ":"))
    log.info("search_text: %d search entries in plain text", len(index["docs"]))
