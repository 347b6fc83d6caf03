"""MkDocs hook: the version on every page, one H1 a page, the examples bundle.

* **Version**: the footer of every page names the version the site describes
  (``project.version`` of pyproject.toml, which ``adaptivebook.__version__``
  repeats): the theme shows ``copyright`` in the footer.
* **One H1 a page**: a file included into a page (benchmarks/RESULTS.md into
  Benchmarks) brings its own ``# title``; every H1 after a page's first
  becomes an H2 (``one_h1``).
* **Bundle**: ``downloads/adaptivebook-examples.zip``, in a folder named for
  the version: every notebook as stored (with its outputs, figures
  included), every how-to page's Python blocks as one script
  (``howto/<page>.py``, as tests/test_docs_howto.py runs them) and a README.
  The Tutorials and How-to pages link to it.
"""

from __future__ import annotations

import io
import logging
import re
import zipfile
from pathlib import Path

log = logging.getLogger("mkdocs.hooks.page_rules")

ROOT = Path(__file__).resolve().parents[2]
BUNDLE = "downloads/adaptivebook-examples.zip"
_FENCE = re.compile(r"^```python\n(.*?)^```", re.DOTALL | re.MULTILINE)


def project_version(pyproject: Path = ROOT / "pyproject.toml") -> str:
    """``project.version`` of pyproject.toml."""
    import tomllib

    with open(pyproject, "rb") as f:
        return tomllib.load(f)["project"]["version"]


def on_config(config):
    version = project_version()
    config["extra"]["version_text"] = version
    text = f"adaptivebook {version}"
    config["copyright"] = f"{text} · {config['copyright']}" if config.get("copyright") else text
    return config


def one_h1(html: str) -> str:
    """Every ``<h1>`` after the first as ``<h2>``.

    >>> one_h1('<h1 id="a">A</h1><p>x</p><h1 id="b">B</h1>')
    '<h1 id="a">A</h1><p>x</p><h2 id="b">B</h2>'
    """
    parts = re.split(r"(<h1\b[^>]*>.*?</h1>)", html, flags=re.DOTALL)
    seen = False
    for i, part in enumerate(parts):
        if part.startswith("<h1"):
            if seen:
                parts[i] = "<h2" + part[3:-5] + "</h2>"
            seen = True
    return "".join(parts)


def on_page_content(html, page, config, files):  # noqa: ARG001
    return one_h1(html)


def howto_script(markdown: str, name: str) -> str:
    """The Python blocks of a how-to page, in order, as one script.

    >>> print(howto_script("t\\n```python\\nx = 1\\n```\\n```python\\nprint(x)\\n```\\n", "p.md"))
    # p.md, block 1
    x = 1
    <BLANKLINE>
    # p.md, block 2
    print(x)
    <BLANKLINE>
    """
    return "\n".join(f"# {name}, block {i}\n{code}"
                     for i, code in enumerate(_FENCE.findall(markdown), start=1))


def bundle(version: str) -> bytes:
    """The zip of notebooks and how-to scripts, in the folder adaptivebook-VERSION-examples/."""
    top = f"adaptivebook-{version}-examples"
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED, compresslevel=9) as z:
        names = []
        for nb in sorted((ROOT / "notebooks").glob("*.ipynb")):
            z.write(nb, f"{top}/notebooks/{nb.name}")
            names.append(nb.name)
        scripts = []
        for page in sorted((ROOT / "docs" / "howto").glob("*.md")):
            script = howto_script(page.read_text(encoding="utf-8"), page.name)
            if script:
                z.writestr(f"{top}/howto/{page.stem}.py", script)
                scripts.append(f"{page.stem}.py")
        z.writestr(f"{top}/README.txt", (
            f"adaptivebook {version}: the tutorial notebooks (as stored, with their outputs) "
            "and the how-to pages as scripts.\n\n"
            f"Install adaptivebook {version} (in its repository: python3 -m pip install -e "
            "'.[dev]')\n"
            "Run a notebook: jupyter lab notebooks/\n"
            "Run a how-to: python3 howto/studies.py\n\n"
            f"notebooks/: {', '.join(names)}\nhowto/: {', '.join(scripts)}\n"))
    return buf.getvalue()


def on_post_build(config):
    data = bundle(project_version())
    out = Path(config["site_dir"]) / BUNDLE
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_bytes(data)
    log.info("page_rules: %s (%.2f MB)", BUNDLE, len(data) / 1e6)
