"""The second half of the browser pass of tests/test_docs_site.py: the same checks, other pages.

The pass opens each page at five widths (about 1.6 s a page); split in two
modules, xdist runs the halves on two workers side by side. The checks of
particular pages (the home page, Theory, Section V) are in the first half.
"""

from __future__ import annotations

from test_docs_site import (  # noqa: F401  (pytest collects the imported tests and fixture)
    browser_pass,
    test_equations_visible_at_400_and_1280px,
    test_every_page_in_browser,
    test_formulas_at_full_size_in_one_box,
    test_formulas_without_javascript,
    test_notebook_pages_at_1024px,
)

#: the half of the pages this module's browser pass opens (test_docs_site: half 0)
PAGE_HALF = 1
