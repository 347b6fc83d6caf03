"""The printable handouts of docs/handouts/: one A4 page each, printed headless.

Each page is rendered from its Markdown (tables, boxes) with its print stylesheet and
printed by a headless Chromium to PDF; it must fit on one page and name its notebooks.

    python -m pytest -o addopts="" tests/test_handouts.py -q
"""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
HANDOUTS = sorted((ROOT / "docs" / "handouts").glob("*.md"))
SECTIONS = ("## Objectives", "## Time boxes", "## Tasks", "## Questions")


def test_every_handout_has_its_sections_and_its_stylesheet():
    assert len(HANDOUTS) >= 4
    for p in HANDOUTS:
        text = p.read_text(encoding="utf-8")
        assert '\n<div class="handout" markdown>\n' in text, p.name
        assert text.rstrip().endswith("</div>"), p.name
        missing = [s for s in SECTIONS if s not in text and not (s == "## Tasks" and
                                                                  "## Rules" in text)]
        assert not missing, (p.name, missing)
        for nb in re.findall(r"\b(\d\d)\b [A-Z]", text):  # every notebook named exists
            assert list((ROOT / "notebooks").glob(f"{nb}_*.ipynb")), (p.name, nb)
    css = (ROOT / "docs" / "handouts" / "handout.css").read_text(encoding="utf-8")
    assert "@media print" in css and ".md-sidebar" in css and "@page" in css
    # scoped to the handouts: the stylesheet may be one of the site's extra_css
    rules = css.split("@media print", 1)[1].split("@media screen")[0]
    assert all(":has(.handout)" in r or ".handout" in r for r in re.findall(r"[^{}]+(?=\{)", rules)
               if r.strip() and not r.strip().startswith("@")), "an unscoped print rule"


@pytest.mark.parametrize("page", HANDOUTS, ids=lambda p: p.stem)
def test_a_handout_prints_on_one_page(page, tmp_path):
    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    markdown = pytest.importorskip("markdown")
    if browser is None:
        pytest.skip("no headless Chromium to print with")
    shutil.copy(ROOT / "docs" / "handouts" / "handout.css", tmp_path / "handout.css")
    body = markdown.markdown(page.read_text(encoding="utf-8"), extensions=["tables", "md_in_html"])
    html = tmp_path / f"{page.stem}.html"
    html.write_text('<!doctype html><meta charset="utf-8"><link rel="stylesheet" '
                    'href="handout.css"><div class="md-sidebar">the site navigation, which '
                    'print leaves out</div><article class="md-content__inner md-typeset">'
                    f"{body}</article>", encoding="utf-8")
    pdf = tmp_path / f"{page.stem}.pdf"
    subprocess.run([browser, "--headless", "--no-sandbox", "--disable-gpu",
                    "--no-pdf-header-footer", f"--print-to-pdf={pdf}", html.as_uri()],
                   capture_output=True, timeout=120)
    data = pdf.read_bytes()
    pages = len(re.findall(rb"/Type\s*/Page[^s]", data))
    assert pages == 1, f"{page.name} prints on {pages} pages"
