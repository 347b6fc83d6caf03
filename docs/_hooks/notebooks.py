"""MkDocs hook: notebook pages that are light, accessible and tidy.

mkdocs-jupyter renders ``notebooks/*.ipynb`` (through the ``docs/notebooks``
symlink) with nbconvert. Left alone, every notebook page carries ~595 KB of
the same inline CSS, its figures as base64 ``data:`` URIs, nbconvert's
placeholder alt text "No description has been provided for this image", the
nbval markers and the warnings-filter boilerplate. This hook wraps
``mkdocs_jupyter.convert.nb2html`` / ``nb2md`` (the plugin looks them up on the
module at call time) and post-processes the rendered page. The notebooks on
disk are never modified; the downloadable ``.ipynb`` is the stored file.

The contract with the notebook authors is in ``docs/_hooks/README.md``:

* cells tagged ``remove_cell`` are not on the site at all (mkdocs.yml sets
  mkdocs-jupyter's ``remove_tag_config``; this hook removes them too, so the
  page's table of contents does not list their headings);
* cells tagged ``hide_input`` show only their outputs (``remove_tag_config``);
* the lines ``# NBVAL_CHECK_OUTPUT``, ``# NBVAL_IGNORE_OUTPUT``,
  ``# NBVAL_SKIP`` (and ``# NBVAL_RAISES_EXCEPTION``) are dropped from the
  displayed source, as are ``%matplotlib inline``, ``import warnings``, the
  ``for _cat in (...): warnings.filterwarnings(...)`` block and trailing
  ``# noqa: ...`` comments;
* the alt text of the image outputs of a code cell is, in order, the list
  ``cell.metadata["adaptivebook"]["alt"]``; without it, the titles the cell's
  source passes to ``set_title`` / ``suptitle`` / ``title``; failing that
  "Figure N of <notebook title>". Never nbconvert's placeholder.

Each page then gets: its figures as files ``<notebook>_files/fig-NN.<ext>``
next to the page (drawn again at twice the stored resolution, see below),
one shared stylesheet ``assets/notebook-<hash>.css`` instead
of the inline ``<style>`` blocks, and a download link to its ``.ipynb``.

Figures at 2x. The stored figures are drawn at the notebooks' 110 dpi (about
1100 px for a full-width figure): on a projector at 150 % or a 2x screen
they are soft. The build runs each notebook once more (``hires_figures``: a
copy, with nbclient, in a fresh kernel, its stored outputs untouched) with
matplotlib's figures drawn at twice their dpi, same size in inches, so the
same picture with twice the pixels; each figure is then written as a lossless
WebP of a 32-colour palette (at 2x the anti-aliasing shades of a line plot
need no more; measured against the stored 1x PNG: 1.2 times its bytes, where
a 2x PNG is 2.4 times and an SVG 2.4 times) and shown at the stored figure's
size (``width``/``height`` of the 1x figure). The results of today's
notebooks are committed (``docs/_hooks/figures-2x``, keyed by the notebook's
code: ``FIGURE_SEED``), so a build on a clean machine runs no notebook; a
notebook whose code changed runs again into a cache outside the work tree
(``$ADAPTIVEBOOK_FIGURE_CACHE`` or ``~/.cache/adaptivebook/site-figures``),
and ``python docs/_hooks/notebooks.py --seed`` writes the seed again.
A figure whose re-run does not match the stored one (other count or size in
inches) keeps its stored 1x image (tests/test_docs_site.py fails on it).
``ADAPTIVEBOOK_SITE_FIGURES=stored`` skips the re-runs (the stored 1x figures;
for a quick local build).
"""

from __future__ import annotations

import base64
import glob
import hashlib
import html
import json
import logging
import os
import posixpath
import re
import tempfile

log = logging.getLogger("mkdocs.hooks.notebooks")

REMOVE_TAG = "remove_cell"
HIDE_INPUT_TAG = "hide_input"
PLACEHOLDER_ALT = "No description has been provided for this image"
_IMG_SCHEME = "adaptivebook-nbimg:"
_MARKER = re.compile(r"^\s*#\s*NBVAL_(CHECK_OUTPUT|IGNORE_OUTPUT|SKIP|RAISES_EXCEPTION)\b.*$")
_NOQA = re.compile(r"\s+#\s*noqa(:\s*[A-Z0-9, ]+)?\s*$")
_TITLE_CALL = re.compile(
    r"""\.(?:set_title|suptitle|title)\(\s*(?:f|r|rf|fr)?(["'])(?P<t>(?:(?!\1).)+)\1""")
_STYLE = re.compile(r"<style[^>]*>(.*?)</style>", re.DOTALL)
_MIME_EXT = {"image/png": "png", "image/jpeg": "jpg", "image/gif": "gif"}

# abs_src_path -> {"images": [(name, bytes, alt)], "title": str}
_STATE: dict[str, dict] = {}
_CSS: dict[str, str] = {}  # file name in site/assets -> CSS text
_CLASSES: set[str] = set()  # every class used on a notebook page
_DOWNLOADS: dict[str, str] = {}  # site path of the .ipynb copy -> source notebook
_RENAMED: dict[str, str] = {}  # "<notebook>_files/fig-NN.png" -> the .webp written instead


# --------------------------------------------------------------------------- 2x figures

HIRES_SCALE = 2
HIRES_COLORS = 32
# Run first in the copy: figures are formatted as PNG at HIRES_SCALE times
# their dpi. The formatter is registered again before every cell and after
# every cell's code, before the inline backend shows the cell's figures: a
# notebook's style() call, or the inline backend when a cell draws the first
# figure, registers its own formatter during the cell (notebook 11's first
# figure came out at 1x with the first hook alone).
_HIRES_PREAMBLE = """\
def _adaptivebook_hires(scale={scale}):
    import io
    from IPython import get_ipython
    from matplotlib.figure import Figure
    ip = get_ipython()
    def png(fig):
        out = io.BytesIO()
        fig.savefig(out, format="png", dpi=scale * fig.dpi, bbox_inches="tight",
                    facecolor=fig.get_facecolor())
        return out.getvalue()
    def before(*args):
        ip.display_formatter.formatters["image/png"].for_type(Figure, png)
    ip.events.register("pre_run_cell", before)
    ip.events.register("post_execute", before)  # before the backend's flush_figures
_adaptivebook_hires()
del _adaptivebook_hires
"""


def _figure_cache() -> str:
    return os.environ.get("ADAPTIVEBOOK_FIGURE_CACHE") or os.path.join(
        os.path.expanduser("~"), ".cache", "adaptivebook", "site-figures")


#: the 2x figures of the committed notebooks, committed beside this hook (read only, 1.6
#: MB): a clean machine builds the site without running every notebook again (the re-runs
#: took 4-7 min of a 2-core CI run's CPU, and pushed it past 15 minutes). A notebook whose
#: code changed is re-run into the cache above; ``python docs/_hooks/notebooks.py --seed``
#: writes the seed again (tests/test_docs_config.py fails while it is stale).
FIGURE_SEED = os.path.join(os.path.dirname(os.path.abspath(__file__)), "figures-2x")


def _figure_folder(key: str) -> str:
    """Where the 2x figures of the notebook with :func:`hires_key` ``key`` are (or go)."""
    seeded = os.path.join(FIGURE_SEED, key)
    if os.path.isfile(os.path.join(seeded, "index.json")):
        return seeded
    return os.path.join(_figure_cache(), key)


def _image_outputs(cell: dict) -> list[bytes]:
    out = []
    for o in cell.get("outputs", []) if cell.get("cell_type") == "code" else []:
        data = o.get("data") or {}
        if "image/png" in data:
            payload = data["image/png"]
            out.append(base64.b64decode("".join(payload) if isinstance(payload, list) else payload))
    return out


def hires_key(nb: dict) -> str:
    """The cache key of a notebook's 2x figures: its code, the preamble, the encoding."""
    h = hashlib.sha256()
    h.update(f"{_HIRES_PREAMBLE}|{HIRES_SCALE}|{HIRES_COLORS}|webp-lossless".encode())
    for cell in nb.get("cells", []):
        if cell.get("cell_type") == "code":
            h.update(b"\0" + "".join(cell.get("source", [])).encode())
    return h.hexdigest()[:20]


def webp_palette(png: bytes, colors: int = HIRES_COLORS) -> bytes:
    """A PNG as a lossless WebP of a ``colors``-colour palette (no dithering)."""
    import io

    from PIL import Image

    img = Image.open(io.BytesIO(png)).convert("RGB")
    img = img.quantize(colors=colors, dither=Image.Dither.NONE).convert("RGB")
    out = io.BytesIO()
    img.save(out, format="WEBP", lossless=True, quality=100, method=6)
    return out.getvalue()


def _png_size(data: bytes) -> tuple[int, int]:
    import io

    from PIL import Image

    return Image.open(io.BytesIO(data)).size


def _run_hires(nb_path: str, nb: dict) -> list[list[bytes]]:
    """The 2x PNGs of each cell of ``nb`` (run as a copy in a fresh kernel)."""
    import nbclient
    import nbformat

    copy = nbformat.reads(json.dumps(nb), as_version=4)
    for cell in copy.cells:
        if cell.get("cell_type") == "code":
            cell["outputs"] = []
    copy.cells.insert(0, nbformat.v4.new_code_cell(_HIRES_PREAMBLE.format(scale=HIRES_SCALE)))
    client = nbclient.NotebookClient(
        copy, timeout=900, kernel_name="python3", allow_errors=True,
        resources={"metadata": {"path": os.path.dirname(os.path.abspath(nb_path))}})
    client.execute()
    return [_image_outputs(cell) for cell in copy.cells[1:]]


def _about(got: int, want: int) -> bool:
    """Whether a re-run figure's side ``got`` is the wanted ``want`` px, within 1 %.

    >>> _about(1933, 2 * 964), _about(1502, 2 * 1502)
    (True, False)
    """
    return abs(got - want) <= max(4, 0.01 * want)


def hires_figures(nb_path: str, nb: dict) -> dict[tuple[int, int], bytes]:
    """{(cell index, image index in the cell): 2x WebP} for the figures that match.

    A figure matches when the re-run cell has as many images as the stored
    one and each is HIRES_SCALE times the stored image's size (within 1 %:
    ``bbox_inches="tight"`` measures the text at each dpi, 5 px apart at 2x
    for notebook 01's first figure). Cached by :func:`hires_key`.
    """
    if os.environ.get("ADAPTIVEBOOK_SITE_FIGURES", "").lower() == "stored":
        return {}
    stored = [_image_outputs(c) for c in nb.get("cells", [])]
    if not any(stored):
        return {}
    folder = _figure_folder(hires_key(nb))
    index = os.path.join(folder, "index.json")
    if not os.path.isfile(index):
        import time

        t0 = time.monotonic()
        try:
            runs = _run_hires(nb_path, nb)
        except Exception as exc:  # noqa: BLE001 - the stored figures stay
            log.info("notebook %s: no 2x figures (%s: %s)", os.path.basename(nb_path),
                     type(exc).__name__, exc)
            return {}
        os.makedirs(folder, exist_ok=True)
        names = {}
        for i, images in enumerate(runs):
            for k, png in enumerate(images):
                name = f"c{i:03d}-{k}.webp"
                part = os.path.join(folder, f"{name}.part-{os.getpid()}")
                with open(part, "wb") as f:  # atomic: a build beside this one (another
                    f.write(webp_palette(png))  # test's) may be reading the same cache
                os.replace(part, os.path.join(folder, name))
                names[f"{i},{k}"] = [name, *_png_size(png)]
        tmp = index + f".part-{os.getpid()}"
        with open(tmp, "w", encoding="utf-8") as f:
            json.dump(names, f)
        os.replace(tmp, index)
        log.info("notebook %s: figures drawn at %dx in %.0f s", os.path.basename(nb_path),
                 HIRES_SCALE, time.monotonic() - t0)
    with open(index, encoding="utf-8") as f:
        names = json.load(f)
    out = {}
    for i, images in enumerate(stored):
        for k, png in enumerate(images):
            entry = names.get(f"{i},{k}")
            count = sum(1 for key in names if key.startswith(f"{i},"))
            w, h = _png_size(png)
            if (entry is None or count != len(images)
                    or not _about(entry[1], HIRES_SCALE * w)
                    or not _about(entry[2], HIRES_SCALE * h)):
                log.info("notebook %s: cell %d figure %d keeps its stored 1x image (the re-run "
                         "does not match it)", os.path.basename(nb_path), i, k + 1)
                continue
            with open(os.path.join(folder, entry[0]), "rb") as f:
                out[(i, k)] = f.read()
    return out


# --------------------------------------------------------------------------- source


def display_source(src: str) -> str:
    """The code cell source as shown on the site (markers and boilerplate dropped)."""
    out: list[str] = []
    lines = src.splitlines()
    i = 0
    while i < len(lines):
        line = lines[i]
        stripped = line.strip()
        if _MARKER.match(line) or stripped in ("%matplotlib inline", "import warnings"):
            i += 1
            continue
        if re.match(r"for _cat in .*:\s*$", stripped):  # warnings-filter loop and its body
            j = i + 1
            while j < len(lines) and (not lines[j].strip() or lines[j][:1] in " \t"):
                j += 1
            body = "\n".join(lines[i + 1:j])
            if "filterwarnings" in body:
                i = j
                continue
        out.append(_NOQA.sub("", line))
        i += 1
    # collapse blank lines left at the start and runs of blank lines
    text = "\n".join(out).strip("\n")
    return re.sub(r"\n{3,}", "\n\n", text)


def _title_of(nb: dict, fallback: str) -> str:
    for cell in nb.get("cells", []):
        if cell.get("cell_type") == "markdown":
            m = re.search(r"^#\s+(.+)$", "".join(cell.get("source", [])), re.MULTILINE)
            if m:
                return re.sub(r"[`*_$\\]", "", m.group(1)).strip()
    return fallback


def _plain(text: str) -> str:
    """A title string as readable alt text (TeX markup and f-string fields dropped)."""
    text = re.sub(r"\{[^{}]*\}", "...", text)
    text = re.sub(r"\\(mathrm|mathbf|operatorname|text)\b", "", text)
    text = text.replace("\\", "").replace("$", "").replace("\\n", " ")
    return re.sub(r"\s+", " ", text).strip()


def _alts(cell: dict, n_images: int, title: str, first_index: int) -> list[str]:
    meta = (cell.get("metadata") or {}).get("adaptivebook") or {}
    given = [str(a).strip() for a in meta.get("alt", []) if str(a).strip()]
    titles = [_plain(m.group("t")) for m in _TITLE_CALL.finditer("".join(cell.get("source", [])))]
    titles = [t for t in titles if t]
    out = []
    for k in range(n_images):
        if k < len(given):
            out.append(given[k])
        elif n_images == 1 and titles:
            out.append("Figure: " + "; ".join(titles))
        elif k < len(titles) and len(titles) == n_images:
            out.append("Figure: " + titles[k])
        else:
            label = f"Figure {first_index + k} of {title}"
            out.append(label + (" (" + "; ".join(titles) + ")" if titles else ""))
    return out


def clean_notebook(nb: dict, name: str) -> tuple[dict, list[tuple[str, bytes, str]]]:
    """The notebook as the site shows it, and its images (file name, bytes, alt)."""
    title = _title_of(nb, name)
    images: list[tuple[str, bytes, str]] = []
    cells = []
    for cell in nb.get("cells", []):
        tags = (cell.get("metadata") or {}).get("tags") or []
        if REMOVE_TAG in tags:
            continue
        if cell.get("cell_type") == "code":
            cell = dict(cell)
            cell["source"] = display_source("".join(cell.get("source", [])))
            outputs = []
            image_outputs = [o for o in cell.get("outputs", [])
                             if any(m in (o.get("data") or {}) for m in _MIME_EXT)]
            alts = _alts(cell, len(image_outputs), title, len(images) + 1)
            k = 0
            for out in cell.get("outputs", []):
                data = out.get("data") or {}
                mime = next((m for m in _MIME_EXT if m in data), None)
                if mime is not None:
                    out = json.loads(json.dumps(out))
                    payload = data[mime]
                    payload = "".join(payload) if isinstance(payload, list) else payload
                    fname = f"fig-{len(images) + 1:02d}.{_MIME_EXT[mime]}"
                    raw = base64.b64decode(payload)
                    if mime == "image/png":
                        raw = compact_png(raw)
                    images.append((fname, raw, alts[k]))
                    k += 1
                    # nbconvert's template uses output.metadata.filenames as the src
                    out.setdefault("metadata", {}).setdefault("filenames", {})[mime] = (
                        _IMG_SCHEME + fname)
                    # an image output with an SVG alternative would render the SVG inline
                    for other in ("image/svg+xml",):
                        out["data"].pop(other, None)
                outputs.append(out)
            cell["outputs"] = outputs
        cells.append(cell)
    nb = dict(nb, cells=cells)
    return nb, images


def compact_png(data: bytes) -> bytes:
    """A plot's PNG with a 256-colour adaptive palette, when that is smaller.

    Line plots use a few dozen colours plus anti-aliasing shades: the palette
    version is indistinguishable on screen and about half the bytes. Returns the
    input unchanged when Pillow is missing or the palette version is not smaller.
    """
    try:
        from PIL import Image
    except ImportError:  # pragma: no cover - Pillow comes with matplotlib
        return data
    import io

    try:
        img = Image.open(io.BytesIO(data))
        img.load()
    except Exception:  # not an image Pillow can read: keep the bytes as they are
        return data
    if img.mode not in ("RGB", "RGBA"):
        return data
    pal = img.convert("RGB").quantize(colors=256, method=Image.Quantize.MEDIANCUT, dither=0)
    out = io.BytesIO()
    pal.save(out, "PNG", optimize=True)
    return out.getvalue() if out.tell() < len(data) else data


def download_copy(nb: dict) -> dict:
    """The notebook offered for download: as stored, minus its image outputs.

    Text outputs stay (to compare numbers with a run); the figures are on the
    page and are drawn again when the notebook runs. This keeps the copied
    site small (the figures as base64 are most of a notebook's bytes). The
    cells' ``execution`` metadata (the kernel's timestamps of the last run,
    which Jupyter rewrites on the next one) is left out too: 32 KB of the
    site's 0.43 MB of notebook copies.
    """
    nb = json.loads(json.dumps(nb))
    for cell in nb.get("cells", []):
        (cell.get("metadata") or {}).pop("execution", None)
        if cell.get("cell_type") == "code":
            cell["outputs"] = [o for o in cell.get("outputs", [])
                               if not any(m in (o.get("data") or {}) for m in _MIME_EXT)]
    return nb


def exclude_from_search(html_text: str, openers: tuple[str, ...]) -> str:
    """Wrap the content of each ``<div`` starting with an opener in ``<nb-skip>``.

    Material's search parser honours ``data-search-exclude`` but compares
    elements by tag name, so on a ``div`` the exclusion ends at the first
    nested ``</div>``. A wrapper with a tag of its own (``nb-skip``, styled
    ``display: contents``) is excluded as a whole.
    """
    out, i = [], 0
    rx = re.compile("|".join(re.escape(o) for o in openers))
    tags = re.compile(r"<div\b|</div>")
    while True:
        m = rx.search(html_text, i)
        if not m:
            out.append(html_text[i:])
            return "".join(out)
        start = html_text.index(">", m.start()) + 1
        depth, pos = 1, start
        while depth:
            t = tags.search(html_text, pos)
            if t is None:  # unbalanced: leave the rest alone
                out.append(html_text[i:])
                return "".join(out)
            depth += 1 if t.group(0) == "<div" else -1
            pos = t.end()
        end = pos - len("</div>")
        out += [html_text[i:start], "<nb-skip data-search-exclude>", html_text[start:end],
                "</nb-skip>"]
        i = end


# --------------------------------------------------------------------------- CSS

_CLASS = re.compile(r"\.(-?[_a-zA-Z][\w-]*)")


def _split_top(text: str, sep: str) -> list[str]:
    parts, depth, cur = [], 0, []
    for ch in text:
        if ch in "([":
            depth += 1
        elif ch in ")]":
            depth -= 1
        if ch == sep and depth == 0:
            parts.append("".join(cur))
            cur = []
        else:
            cur.append(ch)
    parts.append("".join(cur))
    return parts


def prune_css(css: str, used: set[str]) -> str:
    """``css`` without the rules whose selectors name a class no page uses.

    nbconvert's JupyterLab stylesheet (~575 KB) styles the whole JupyterLab
    application; a rendered notebook uses a few dozen of its classes. A
    selector is kept if every class it names is in ``used``; rules without
    classes (``:root`` variables, element rules), ``@font-face`` and
    ``@keyframes`` are kept as they are. Selectors with ``:root`` after
    another part (``.jupyter-wrapper :root``, 80 KB of icons) never match and
    go; of identical rules only the last is kept.
    """
    css = re.sub(r"/\*.*?\*/", "", css, flags=re.DOTALL)
    out: list[str] = []
    i, n = 0, len(css)
    while i < n:
        j = css.find("{", i)
        if j < 0:
            break
        head = css[i:j].strip()
        depth, k = 1, j + 1
        while k < n and depth:
            if css[k] == "{":
                depth += 1
            elif css[k] == "}":
                depth -= 1
            k += 1
        body = css[j + 1:k - 1]
        i = k
        if head.startswith("@"):
            if head.startswith(("@media", "@supports", "@layer")):
                inner = prune_css(body, used)
                if inner.strip():
                    out.append(f"{head}{{{inner}}}")
            else:
                out.append(f"{head}{{{body}}}")
            continue
        keep = [sel.strip() for sel in _split_top(head, ",")
                if sel.strip() and set(_CLASS.findall(sel)) <= used
                and not re.search(r"\S\s*:root\b", sel)]  # ".x :root" never matches
        if keep:
            out.append(",".join(keep) + "{" + body.strip() + "}")
    # an exact repeat of a rule: the earlier copy changes nothing
    last = {rule: k for k, rule in enumerate(out)}
    return "\n".join(rule for k, rule in enumerate(out) if last[rule] == k)


# --------------------------------------------------------------------------- wrapping


def _with_clean_copy(fn, nb_path, *args, toc=False, **kwargs):
    if not str(nb_path).endswith(".ipynb"):
        return fn(nb_path, *args, **kwargs)
    with open(nb_path, encoding="utf-8") as f:
        nb = json.load(f)
    name = os.path.splitext(os.path.basename(nb_path))[0]
    clean, images = clean_notebook(nb, name)
    if toc:  # nb2md deletes every backtick span, also inside headings
        for cell in clean["cells"]:
            if cell.get("cell_type") == "markdown":
                cell["source"] = headings_without_code("".join(cell.get("source", [])))
    _STATE[os.path.abspath(nb_path)] = {"images": images, "title": _title_of(nb, name),
                                        "hires": _hires_by_name(nb_path, nb)}
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, os.path.basename(nb_path))
        with open(path, "w", encoding="utf-8") as f:
            json.dump(clean, f)
        return fn(path, *args, **kwargs)


def _hires_by_name(nb_path, nb: dict) -> dict[str, bytes]:
    """{figure file name as clean_notebook names it: 2x WebP} (see hires_figures)."""
    hires = hires_figures(nb_path, nb)
    out, n = {}, 0
    for i, cell in enumerate(nb.get("cells", [])):
        tags = (cell.get("metadata") or {}).get("tags") or []
        if REMOVE_TAG in tags or cell.get("cell_type") != "code":
            continue
        k = 0
        for o in cell.get("outputs", []):
            data = o.get("data") or {}
            mime = next((m for m in _MIME_EXT if m in data), None)
            if mime is None:
                continue
            n += 1
            if mime == "image/png":
                if (i, k) in hires:
                    out[f"fig-{n:02d}.png"] = hires[(i, k)]
                k += 1
    return out


def headings_without_code(markdown: str) -> str:
    """Inline code in headings as plain text.

    The plugin builds the page's table of contents from nb2md's Markdown,
    which deletes every backtick span, so a heading "Case (`B_NEG`)" would
    get an anchor without "b_neg" while the page's heading id has it: the
    table of contents would point nowhere. Applied to the Markdown cells of
    the copy nb2md converts.
    """
    return re.sub(r"^(#{1,6} .*)$", lambda m: m.group(1).replace("`", ""), markdown,
                  flags=re.MULTILINE)


def _install() -> None:
    from mkdocs_jupyter import convert

    if getattr(convert, "_adaptivebook_wrapped", False):
        return
    nb2html, nb2md = convert.nb2html, convert.nb2md
    convert.nb2html = lambda p, *a, **k: _with_clean_copy(nb2html, p, *a, **k)
    convert.nb2md = lambda p, *a, **k: _with_clean_copy(nb2md, p, *a, toc=True, **k)
    convert._adaptivebook_wrapped = True


def on_config(config):
    _install()
    _STATE.clear()
    _CSS.clear()
    _CLASSES.clear()
    _DOWNLOADS.clear()
    _RENAMED.clear()
    return config


# --------------------------------------------------------------------------- pages


def _is_notebook(page) -> bool:
    return bool(page.file.abs_src_path) and page.file.abs_src_path.endswith(".ipynb")


def on_page_content(html_text, page, config, files):  # noqa: ARG001 (mkdocs hook signature)
    if not _is_notebook(page):
        return html_text
    state = _STATE.get(os.path.abspath(page.file.abs_src_path), {"images": [], "title": ""})
    stem = os.path.splitext(os.path.basename(page.file.abs_src_path))[0]
    page_dir = posixpath.dirname(page.file.dest_uri)

    # 1. figures -> files next to the page, with their alt text
    out_dir = os.path.join(config["site_dir"], *page_dir.split("/"), f"{stem}_files")
    hires = state.get("hires", {})
    for fname, data, alt in state["images"]:
        os.makedirs(out_dir, exist_ok=True)
        size = ""
        if fname.endswith(".png"):  # shown at the stored figure's size, in CSS px
            try:
                size = ' width="{}" height="{}"'.format(*_png_size(data))
            except Exception:  # noqa: BLE001 - not an image Pillow reads: no size
                size = ""
        name = fname
        if fname in hires:  # the same figure at 2x, as WebP
            name, data = fname[:-len(".png")] + ".webp", hires[fname]
            _RENAMED[f"{stem}_files/{fname}"] = f"{stem}_files/{name}"
        with open(os.path.join(out_dir, name), "wb") as f:
            f.write(data)
        src = f"{stem}_files/{name}"
        rx = re.compile(r"<img\b([^>]*?)\bsrc=\"" + re.escape(_IMG_SCHEME + fname) + r"\"([^>]*)>")

        def repl(m, src=src, alt=alt, size=size):
            attrs = re.sub(r'\s*\b(alt|width|height)="[^"]*"', "", m.group(1) + m.group(2))
            # the figure links to itself: full size on a phone or a projector
            return (f'<a class="nb-figure" href="{src}" title="Full-size figure">'
                    f'<img src="{src}" alt="{html.escape(alt, quote=True)}"{size} '
                    f'loading="lazy"{attrs}></a>')

        html_text, n = rx.subn(repl, html_text)
        if n != 1:
            log.warning("notebook %s: figure %s found %d times in the page", stem, fname, n)

    # 2. the inline CSS -> one shared stylesheet
    css = "\n".join(m.group(1) for m in _STYLE.finditer(html_text))
    html_text = _STYLE.sub("", html_text)
    if css.strip():
        name = f"notebook-{hashlib.sha256(css.encode()).hexdigest()[:10]}.css"
        _CSS[name] = css
        depth = page_dir.count("/") + 1 if page_dir else 0
        href = "../" * depth + "assets/" + name
        html_text = f'<link rel="stylesheet" href="{href}">\n' + html_text

    # 3. download link (mkdocs-jupyter copies the .ipynb next to the page;
    #    on_post_build replaces that copy by download_copy())
    nb_name = os.path.basename(page.file.abs_src_path)
    _DOWNLOADS[posixpath.join(page_dir, nb_name)] = page.file.abs_src_path
    link = (f'<p class="nb-download"><a href="{nb_name}" download>'
            f"Download this notebook ({nb_name})</a> to run and change it "
            "(the figures are drawn when it runs).</p>\n")

    # 4. scripts nbconvert's template adds for JupyterLab features the site
    #    does not use: MathJax 2 configuration, an empty MathJax loader
    #    (custom_mathjax_url), the Mermaid loader (it would import from a CDN)
    html_text = re.sub(r'<script type="text/x-mathjax-config">.*?</script>', "", html_text,
                       flags=re.DOTALL)
    html_text = re.sub(r'<script src="data:text/javascript,">\s*</script>', "", html_text)
    html_text = re.sub(r'<script type="module">(?:(?!</script>).)*?jp-Mermaid.*?</script>', "",
                       html_text, flags=re.DOTALL)
    # pygments wraps every token in a span; names ("n", most of them),
    # builtins and whitespace have no rule of their own in the notebook
    # stylesheet (they take the block's colour), so their spans go
    styled = set(re.findall(r"\.highlight-ipynb \.([a-z0-9]+)\b", css))
    html_text = re.sub(r'<span class="([a-z0-9]+)">([^<]*)</span>',
                       lambda m: m.group(0) if m.group(1) in styled else m.group(2),
                       html_text)

    # 5. the copy button of each code cell: nbconvert's template repeats the
    #    source escaped in a hidden div and the icon's SVG paths per cell.
    #    The button copies the <pre> itself; the icon is one <symbol>.
    html_text = re.sub(
        r'<div class="highlight-ipynb([^"]*)"><pre>(.*?)</pre></div>\s*'
        r'<div class="clipboard-copy-txt" id="(cell-\d+)">[^<]*</div>',
        r'<div class="highlight-ipynb\1"><pre id="\3">\2</pre></div>', html_text,
        flags=re.DOTALL)
    icon = re.search(r'<svg aria-hidden="true" class="clipboard-copy-icon"[^>]*>(.*?)</svg>',
                     html_text, re.DOTALL)
    if icon:
        symbol = (f'<svg hidden aria-hidden="true"><symbol id="nb-copy-icon" '
                  f'viewBox="0 0 16 16">{icon.group(1)}</symbol></svg>\n')
        html_text = re.sub(r'<svg aria-hidden="true" class="clipboard-copy-icon"[^>]*>.*?</svg>',
                           '<svg aria-hidden="true" class="clipboard-copy-icon" width="20" '
                           'height="20"><use href="#nb-copy-icon"></use></svg>',
                           html_text, flags=re.DOTALL)
        html_text = symbol + html_text

    # 6. search: code cells and outputs stay out of the search index (the
    #    notebooks' code was most of it; names are looked up on the API pages)
    html_text = exclude_from_search(html_text, (
        '<div class="jp-CodeMirrorEditor',  # code (and its hidden copy for the copy button)
        '<div class="jp-OutputArea jp-Cell-outputArea"',  # outputs
    ))
    for attr in re.findall(r'class="([^"]*)"', html_text):
        _CLASSES.update(attr.split())
    html_text = html_text.replace('<div class="jupyter-wrapper">',
                                  link + '<div class="jupyter-wrapper nb-page">', 1)
    if PLACEHOLDER_ALT in html_text:
        log.warning("notebook %s: an image kept nbconvert's placeholder alt text", stem)
    return html_text


def point_to_renamed(html_text: str, renamed: dict[str, str]) -> str:
    """Links and images of other pages (the gallery's thumbnails) follow a figure's new name.

    >>> point_to_renamed('<img src="notebooks/a_files/fig-01.png">',
    ...                  {"a_files/fig-01.png": "a_files/fig-01.webp"})
    '<img src="notebooks/a_files/fig-01.webp">'
    """
    if not renamed:
        return html_text
    rx = re.compile(r'(?<=["/])(' + "|".join(re.escape(k) for k in renamed) + r')(?=["#?])')
    return rx.sub(lambda m: renamed[m.group(1)], html_text)


def on_post_build(config):
    if _RENAMED:
        for path in glob.glob(os.path.join(config["site_dir"], "**", "*.html"), recursive=True):
            with open(path, encoding="utf-8") as f:
                text = f.read()
            new = point_to_renamed(text, _RENAMED)
            if new != text:
                with open(path, "w", encoding="utf-8") as f:
                    f.write(new)
    assets = os.path.join(config["site_dir"], "assets")
    os.makedirs(assets, exist_ok=True)
    used = _CLASSES | {"nb-page", "jupyter-wrapper"}
    for name, css in _CSS.items():
        with open(os.path.join(assets, name), "w", encoding="utf-8") as f:
            f.write(prune_css(css, used))
    for rel, src in _DOWNLOADS.items():
        with open(src, encoding="utf-8") as f:
            nb = json.load(f)
        with open(os.path.join(config["site_dir"], *rel.split("/")), "w", encoding="utf-8") as f:
            json.dump(download_copy(nb), f, ensure_ascii=False, separators=(",", ":"))
            f.write("\n")


# --------------------------------------------------------------------------- the seed

def site_notebooks() -> list[str]:
    """The notebooks the two builds render: ``notebooks/*.ipynb`` and ``teacher/*.ipynb``."""
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    return sorted(glob.glob(os.path.join(root, "notebooks", "*.ipynb"))
                  + glob.glob(os.path.join(root, "teacher", "*.ipynb")))


def seed_keys() -> dict[str, str]:
    """{:func:`hires_key`: notebook path} of every site notebook that has figures."""
    out = {}
    for path in site_notebooks():
        with open(path, encoding="utf-8") as f:
            nb = json.load(f)
        if any(_image_outputs(c) for c in nb.get("cells", [])):
            out[hires_key(nb)] = path
    return out


def write_seed() -> None:
    """:data:`FIGURE_SEED` again: exactly the 2x figures of today's site notebooks (each
    re-run only where neither the seed nor the cache has it)."""
    import shutil

    new = FIGURE_SEED + f".new-{os.getpid()}"
    os.makedirs(new)
    try:
        for key, path in seed_keys().items():
            with open(path, encoding="utf-8") as f:
                hires_figures(path, json.load(f))  # into the cache unless it is there
            src = _figure_folder(key)
            if not os.path.isfile(os.path.join(src, "index.json")):
                raise RuntimeError(f"{os.path.basename(path)}: its 2x re-run failed (see above)")
            shutil.copytree(src, os.path.join(new, key),
                            ignore=shutil.ignore_patterns("*.part-*"))
            print(f"{key}  {os.path.relpath(path)}")
        old = FIGURE_SEED + f".old-{os.getpid()}"
        if os.path.isdir(FIGURE_SEED):
            os.replace(FIGURE_SEED, old)
        os.replace(new, FIGURE_SEED)
        shutil.rmtree(old, ignore_errors=True)
    finally:
        shutil.rmtree(new, ignore_errors=True)


if __name__ == "__main__":
    import sys

    if sys.argv[1:] != ["--seed"]:
        sys.exit("usage: python docs/_hooks/notebooks.py --seed  (writes docs/_hooks/figures-2x)")
    logging.basicConfig(level=logging.INFO)
    write_seed()
