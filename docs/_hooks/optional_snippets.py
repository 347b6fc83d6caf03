"""MkDocs hook: include a repository file only if it exists.

A page may contain a block

    <!-- optional-include: benchmarks/RESULTS.md -->
    Fallback Markdown shown while the file does not exist.
    <!-- end-optional-include -->

If the file (a path relative to the repository root, where mkdocs.yml lives)
exists, the block becomes a pymdownx.snippets line, so the file is included at
build time (one source, nothing copied). Otherwise the fallback text stays.
Files that must exist (ERRATA.md) use a plain snippet line instead, which
fails the build when the file is missing (check_paths: true).
"""

from __future__ import annotations

import os
import re

_BLOCK = re.compile(
    r"<!--\s*optional-include:\s*(?P<path>[^\s>]+)\s*-->\n"
    r"(?P<fallback>.*?)"
    r"<!--\s*end-optional-include\s*-->",
    re.DOTALL,
)


def on_page_markdown(markdown, page, config, files):  # noqa: ARG001 (mkdocs hook signature)
    root = os.path.dirname(os.path.abspath(config["config_file_path"]))

    def replace(match: re.Match) -> str:
        rel = match.group("path")
        if os.path.isfile(os.path.join(root, rel)):
            return f'--8<-- "{rel}"\n'
        return match.group("fallback")

    return _BLOCK.sub(replace, markdown)
