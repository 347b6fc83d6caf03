"""Fast checks of the docs configuration (no build, no browser).

They guard the settings the browser test relies on, so a change that would
only show up in CI's browser (a CDN script, web fonts, executing notebooks)
fails here first, on any machine.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

yaml = pytest.importorskip("yaml")

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
NOTEBOOKS = [
    "01_introduction.ipynb",
    "02_scaling_constant_parameter.ipynb",
    "03_congelation_time_varying.ipynb",
    "04_nussbaum_unknown_gain.ipynb",
    "05_theorem1_backstepping.ipynb",
    "06_theorem2_nussbaum.ipynb",
    "07_section5_wing_rock.ipynb",
    "08_beyond_the_paper.ipynb",
    "09_exercises.ipynb",
]
MODULES = ["signals", "nussbaum", "systems", "design", "controllers", "simulate",
           "analysis", "paper", "figures", "cli"]


class _Loader(yaml.SafeLoader):
    """SafeLoader that tolerates mkdocs' !ENV / !relative / python tags."""


_Loader.add_multi_constructor("!", lambda loader, suffix, node: None)
_Loader.add_multi_constructor("tag:yaml.org,2002:python/", lambda loader, suffix, node: None)


@pytest.fixture(scope="module")
def config():
    return yaml.load((ROOT / "mkdocs.yml").read_text(encoding="utf-8"), Loader=_Loader)


def _plugin(config, name):
    for p in config["plugins"]:
        if isinstance(p, dict) and name in p:
            return p[name] or {}
        if p == name:
            return {}
    raise AssertionError(f"plugin {name} is not configured")


def _nav_files(nav):
    for item in nav:
        if isinstance(item, str):
            yield item
        elif isinstance(item, dict):
            for value in item.values():
                if isinstance(value, str):
                    yield value
                else:
                    yield from _nav_files(value)


def test_notebooks_come_from_a_relative_symlink():
    link = DOCS / "notebooks"
    assert link.is_symlink(), "docs/notebooks must be a symlink, not a copy"
    assert os.readlink(link) == "../notebooks"
    assert link.resolve() == (ROOT / "notebooks").resolve()


def test_nav_lists_every_notebook_and_page(config):
    nav = list(_nav_files(config["nav"]))
    assert [f for f in nav if f.startswith("notebooks/")] == [f"notebooks/{n}" for n in NOTEBOOKS]
    for m in MODULES:
        assert f"reference/{m}.md" in nav
        text = (DOCS / "reference" / f"{m}.md").read_text(encoding="utf-8")
        assert f"::: adaptivebook.{m}" in text
    for f in nav:
        if not f.startswith("notebooks/"):
            assert (DOCS / f).is_file(), f"nav entry {f} has no file"


def test_every_stored_notebook_is_in_the_nav(config):
    stored = sorted(p.name for p in (ROOT / "notebooks").glob("*.ipynb"))
    nav = {Path(f).name for f in _nav_files(config["nav"])}
    assert not set(stored) - nav, f"notebooks missing from the nav: {set(stored) - nav}"


def test_notebooks_render_as_stored(config):
    jup = _plugin(config, "mkdocs-jupyter")
    assert jup.get("execute") is False
    assert jup.get("allow_errors") is False  # the plugin's default is True
    assert jup.get("include_source") is True
    assert not jup.get("include_requirejs")
    assert not str(jup.get("custom_mathjax_url", "")).startswith("http")


def test_nothing_loads_from_outside(config):
    theme = config["theme"]
    assert theme.get("font") is False, "theme.font must be false (no web fonts)"
    assert "navigation.instant" not in theme.get("features", [])
    assert "repo_url" not in config, "repo_url makes the theme fetch repository facts"
    for key in ("extra_javascript", "extra_css"):
        for item in config.get(key, []):
            path = item if isinstance(item, str) else item.get("path", "")
            assert not re.match(r"^[a-z]+:|^//", path), f"{key}: {path} is not local"
            assert (DOCS / path).is_file(), f"{key}: {path} does not exist"
    js = [i if isinstance(i, str) else i["path"] for i in config["extra_javascript"]]
    assert js.index("javascripts/mathjax-config.js") < js.index("javascripts/tex-mml-svg.js")
    assert "analytics" not in (config.get("extra") or {})


def test_markdown_pages_reference_no_outside_resources():
    bad = []
    for md in DOCS.rglob("*.md"):
        if "notebooks" in md.relative_to(DOCS).parts:
            continue
        text = md.read_text(encoding="utf-8")
        bad += [f"{md.relative_to(ROOT)}: {m}" for m in
                re.findall(r"""(?:src|href)=["'](?:https?:)?//[^"']+|!\[[^\]]*\]\((?:https?:)?//[^)]+""",
                           text)]
        tags = re.findall(r"<(?:script|iframe|link)\b", text)
        bad += [f"{md.relative_to(ROOT)}: {m}" for m in tags]
    assert not bad, "outside resources in pages:\n" + "\n".join(bad)


def test_mathjax_is_vendored_and_configured():
    js = DOCS / "javascripts" / "tex-mml-svg.js"
    assert js.stat().st_size > 1_000_000, "docs/javascripts/tex-mml-svg.js is missing or truncated"
    assert '"3.2.2"' in js.read_text(encoding="utf-8", errors="replace"), "not MathJax 3.2.2"
    cfg = (DOCS / "javascripts" / "mathjax-config.js").read_text(encoding="utf-8")
    for delim in (r'["$", "$"]', r'["$$", "$$"]', r'["\\(", "\\)"]', r'["\\[", "\\]"]'):
        assert delim in cfg, f"MathJax config lacks the delimiter {delim}"
    assert "processHtmlClass" not in cfg, "MathJax must process the whole page, not one class"


def test_errata_page_includes_the_library_file():
    text = (DOCS / "errata.md").read_text(encoding="utf-8")
    assert re.search(r'^--8<-- "ERRATA\.md(:[0-9:]*)?"$', text, re.MULTILINE)
    assert "epsilon_psi" in text or r"\epsilon_\psi" in text
    assert "adaptivebook reproduce --out DIR" in text


def test_home_page_has_the_quick_start_commands():
    """The home page shows the README's two Quick start commands, verbatim."""
    text = (DOCS / "index.md").read_text(encoding="utf-8")
    readme = (DOCS.parent / "README.md").read_text(encoding="utf-8")
    block = readme.split("## Quick start", 1)[1].split("```bash", 1)[1].split("```", 1)[0]
    commands = [line for line in block.strip().splitlines() if line.strip()]
    assert len(commands) == 2
    assert "adaptivebook reproduce" in commands[0] and "pytest" in commands[1]
    for command in commands:
        assert command in text
    assert "assets/section5/fig1_states.png" in text


def _load_hook(name):
    import importlib.util

    spec = importlib.util.spec_from_file_location(name, DOCS / "_hooks" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_rst_docstrings_become_markdown():
    pytest.importorskip("griffe")
    conv = _load_hook("griffe_rst").rst_to_markdown
    text = conv(
        "See :class:`~adaptivebook.systems.StrictFeedback` and :func:`derive`.\n"
        "\n"
        "=====  ==========\n"
        "name   meaning\n"
        "=====  ==========\n"
        "``z``  error\n"
        "       coordinates\n"
        "``s``  scaled\n"
        "=====  ==========\n"
        "\n"
        "Gain :math:`k_i > 0`.\n"
        "\n"
        ".. math::\n"
        "\n"
        "   V = s^2 / 2\n"
    )
    assert "`StrictFeedback`" in text and "`derive`" in text and ":class:" not in text
    assert "| name | meaning |" in text
    assert "| ``z`` | error coordinates |" in text
    assert "| ``s`` | scaled |" in text
    assert "$k_i > 0$" in text
    assert "$$\nV = s^2 / 2\n$$" in text
    assert "=====" not in text


def test_optional_include_hook(tmp_path):
    hook = _load_hook("optional_snippets")
    page = ("A\n<!-- optional-include: RESULTS.md -->\nto be filled\n"
            "<!-- end-optional-include -->\nB\n")
    cfg = {"config_file_path": str(tmp_path / "mkdocs.yml")}
    assert "to be filled" in hook.on_page_markdown(page, None, cfg, None)
    (tmp_path / "RESULTS.md").write_text("numbers\n")
    out = hook.on_page_markdown(page, None, cfg, None)
    assert '--8<-- "RESULTS.md"' in out and "to be filled" not in out


def test_notebook_markdown_uses_dollar_math():
    r"""nbconvert's Markdown turns ``\(x\)`` into ``(x)`` before MathJax sees it.

    So notebook math must use ``$...$`` / ``$$...$$``; the browser test cannot
    see the loss (the text just reads "(x)").
    """
    import json

    bad = []
    for nb in sorted((ROOT / "notebooks").glob("*.ipynb")):
        cells = json.loads(nb.read_text(encoding="utf-8")).get("cells", [])
        for i, cell in enumerate(cells):
            if cell.get("cell_type") == "markdown":
                src = "".join(cell.get("source", []))
                if re.search(r"\\\(|\\\[", src):
                    bad.append(f"{nb.name} cell {i}")
    assert not bad, "use $...$ instead of \\( \\) or \\[ \\] in: " + ", ".join(bad)
