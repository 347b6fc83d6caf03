"""Griffe extension: render the few reStructuredText habits of the docstrings.

mkdocstrings renders docstrings as Markdown (numpy sections are parsed by
griffe). The library's docstrings also use some reStructuredText, which would
show up verbatim on the API pages. This extension rewrites, before parsing:

* roles ``:class:`~pkg.mod.Name```, ``:func:``, ``:meth:``, ``:mod:``,
  ``:data:``, ``:attr:``, ``:exc:``, ``:obj:`` -> inline code (``~`` keeps the
  last component, as in Sphinx);
* ``:math:`...``` -> ``$...$``; a ``.. math::`` block -> ``$$ ... $$``;
* ``.. note::`` / ``.. warning::`` -> Markdown admonitions;
* simple tables (columns framed by ``===== =====`` lines) -> Markdown tables.

It also leaves out the undocumented attributes of classes: instance state
set in ``__init__`` (``self.amplitude = _real(amplitude, "amplitude")``)
would otherwise be listed with its implementation line as its "value" (132
such entries, 0.16 MB of API pages and their search entries). Module-level
constants, documented attributes and the fields of dataclasses stay.

The docstrings themselves are not touched (they are the library's files).
"""

from __future__ import annotations

import re
import textwrap

from griffe import Extension

_ROLE = re.compile(r":(?:py:)?(?:class|func|meth|mod|data|attr|exc|obj|const):`(~?)([^`]+)`")
_MATH_ROLE = re.compile(r":math:`([^`]+)`")
_BORDER = re.compile(r"^(\s*)(=+)((?:\s+=+)+)\s*$")
_DIRECTIVE = re.compile(r"^(\s*)\.\.\s+(math|note|warning|seealso)::\s*(.*)$")


def _role(match: re.Match) -> str:
    tilde, target = match.group(1), match.group(2).strip()
    if "<" in target and target.endswith(">"):  # :func:`text <target>`
        target = target.split("<", 1)[0].strip()
    elif tilde:
        target = target.rsplit(".", 1)[-1]
    return f"`{target}`"


def _spans(border: str) -> list[tuple[int, int]]:
    return [(m.start(), m.end()) for m in re.finditer(r"=+", border)]


def _cells(line: str, spans: list[tuple[int, int]]) -> list[str]:
    cells = []
    for k, (a, _) in enumerate(spans):
        b = spans[k + 1][0] if k + 1 < len(spans) else len(line)
        cells.append(line[a:b].strip().replace("|", r"\|"))
    return cells


def _tables(lines: list[str]) -> list[str]:
    out: list[str] = []
    i = 0
    while i < len(lines):
        m = _BORDER.match(lines[i])
        if not m:
            out.append(lines[i])
            i += 1
            continue
        # A simple table: border, header rows, border, body rows, border.
        spans = _spans(lines[i])
        borders = [i]
        j = i + 1
        while j < len(lines) and len(borders) < 3:
            if _BORDER.match(lines[j]):
                borders.append(j)
            elif not lines[j].strip() and len(borders) < 2:
                break
            j += 1
        if len(borders) < 3:  # not a table after all
            out.append(lines[i])
            i += 1
            continue
        indent = m.group(1)
        header = [_cells(ln, spans) for ln in lines[borders[0] + 1: borders[1]]]
        body = [_cells(ln, spans) for ln in lines[borders[1] + 1: borders[2]] if ln.strip()]
        cols = zip(*header, strict=True)
        head = [" ".join(c for c in col if c) for col in cols] if header else []
        rows: list[list[str]] = []
        for cells in body:  # continuation lines (empty first cell) join the row above
            if rows and not cells[0]:
                rows[-1] = [f"{a} {b}".strip() for a, b in zip(rows[-1], cells, strict=True)]
            else:
                rows.append(cells)
        out.append("")
        out.append(indent + "| " + " | ".join(head) + " |")
        out.append(indent + "|" + " --- |" * len(spans))
        out += [indent + "| " + " | ".join(r) + " |" for r in rows]
        out.append("")
        i = borders[2] + 1
    return out


def _directives(lines: list[str]) -> list[str]:
    out: list[str] = []
    i = 0
    while i < len(lines):
        m = _DIRECTIVE.match(lines[i])
        if not m:
            out.append(lines[i])
            i += 1
            continue
        indent, kind, arg = m.groups()
        j = i + 1
        block: list[str] = []
        while j < len(lines) and (not lines[j].strip() or
                                  len(lines[j]) - len(lines[j].lstrip()) > len(indent)):
            block.append(lines[j])
            j += 1
        while block and not block[-1].strip():
            block.pop()
        body = textwrap.dedent("\n".join(block)).strip("\n").splitlines()
        if kind == "math":
            out += [indent + "$$", *(indent + ln for ln in ([arg] if arg else []) + body),
                    indent + "$$", ""]
        else:
            title = {"note": "note", "warning": "warning", "seealso": "info"}[kind]
            out.append(indent + f"!!! {title}")
            text = ([arg] if arg else []) + body
            out += [indent + "    " + ln if ln.strip() else "" for ln in text]
            out.append("")
        i = j
    return out


def rst_to_markdown(text: str) -> str:
    """The docstring ``text`` with the RST constructs above turned into Markdown."""
    # Tables first: a simple table's columns are where its borders put them
    # in the text as written, before the roles below shorten the cells.
    text = "\n".join(_tables(text.splitlines()))
    text = _MATH_ROLE.sub(lambda m: f"${m.group(1)}$", text)
    text = _ROLE.sub(_role, text)
    return "\n".join(_directives(text.splitlines()))


class RstToMarkdown(Extension):
    """Rewrite docstrings as they are loaded (see the module docstring)."""

    def on_instance(self, *, obj, **kwargs) -> None:  # griffe hook
        if obj.docstring is not None:
            obj.docstring.value = rst_to_markdown(obj.docstring.value)

    def on_package(self, *, pkg, **kwargs) -> None:  # griffe hook: the package is loaded
        for cls in _classes(pkg):
            if "dataclass" in cls.labels:  # its fields are its __init__ parameters
                continue
            for name, member in list(cls.members.items()):
                if not member.is_alias and member.is_attribute and member.docstring is None:
                    del cls.members[name]


def _classes(obj):
    """Every class defined in a module tree (aliases, i.e. imported names, skipped)."""
    for sub in [*obj.modules.values(), *obj.classes.values()]:
        if sub.is_alias:
            continue
        if sub.is_class:
            yield sub
        yield from _classes(sub)
