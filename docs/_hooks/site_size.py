"""MkDocs hook: leave out theme files this site never loads.

Material copies, into every build, source maps of its bundles (about 1.3 MB)
and the lunr.js add-ons for search in languages other than English (the Thai
and Japanese segmenters alone are 0.7 MB). The site is searched in English
only (``plugins: search: lang: en``), and the browser never asks for a source
map unless its developer tools are open. Removing them is what keeps the
whole site (copied onto classroom machines) small. If the search language is
ever changed, the lunr files are kept.
"""

from __future__ import annotations

import glob
import logging
import os

log = logging.getLogger("mkdocs.hooks.site_size")


def _search_langs(config) -> list[str]:
    plugin = config["plugins"].get("material/search") or config["plugins"].get("search")
    langs = getattr(plugin, "config", {}).get("lang") if plugin is not None else None
    if isinstance(langs, str):
        langs = [langs]
    return list(langs or ["en"])


def on_post_build(config):
    site = config["site_dir"]
    doomed = glob.glob(os.path.join(site, "assets", "**", "*.map"), recursive=True)
    if _search_langs(config) == ["en"]:
        lunr = os.path.join(site, "assets", "javascripts", "lunr")
        doomed += [p for p in glob.glob(os.path.join(lunr, "**", "*"), recursive=True)
                   if os.path.isfile(p)]
    freed = 0
    for path in doomed:
        freed += os.path.getsize(path)
        os.remove(path)
    log.info("site_size: removed %d unused theme files (%.1f MB)", len(doomed), freed / 1e6)
