"""MkDocs hook of the teacher build: the pages of ``teacher/`` join the site.

Only ``mkdocs-teacher.yml`` lists this hook; the default build (``mkdocs.yml``,
the student site) never sees ``teacher/``, which lies outside ``docs_dir``.
Build the teacher site on purpose with::

    mkdocs build -f mkdocs-teacher.yml      # into site-teacher/

Every ``teacher/*.md`` and ``teacher/*.ipynb`` (the teacher copy of notebook 09
with its solutions, the keys of the notebooks' "try this" prompts) becomes a
page under ``teacher/`` and a "For teachers" section at the end of the
navigation.
"""

from __future__ import annotations

from pathlib import Path

from mkdocs.structure.files import File

ROOT = Path(__file__).resolve().parents[2]
TEACHER = ROOT / "teacher"
SECTION = "For teachers"


def teacher_sources() -> list[Path]:
    """The teacher pages, Markdown first, in name order."""
    return sorted(TEACHER.glob("*.md")) + sorted(TEACHER.glob("*.ipynb"))


def on_files(files, config):
    """Add the teacher pages (notebooks wrapped like mkdocs-jupyter wraps its own)."""
    for path in teacher_sources():
        f = File(f"teacher/{path.name}", src_dir=str(ROOT), dest_dir=config["site_dir"],
                 use_directory_urls=config["use_directory_urls"])
        if path.suffix == ".ipynb":
            from mkdocs_jupyter.plugin import NotebookFile

            f = NotebookFile(f, **config)
        files.append(f)
    return files


def on_nav(nav, config, files):
    """Append the "For teachers" section with one page per teacher file."""
    from mkdocs.structure.nav import Section
    from mkdocs.structure.pages import Page

    pages = []
    for f in files:
        if f.src_uri.startswith("teacher/"):
            pages.append(f.page or Page(None, f, config))
    if pages:
        nav.items.append(Section(SECTION, pages))
        nav.pages.extend(pages)
    return nav
