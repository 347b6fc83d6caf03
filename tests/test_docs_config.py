"""Fast checks of the docs configuration (no build, no browser).

They guard the settings the browser test relies on, so a change that would
only show up in CI's browser (a CDN script, web fonts, executing notebooks)
fails here first, on any machine.
"""

from __future__ import annotations

import html
import json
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
    "09_exercises_student.ipynb",
]
from adaptivebook import MOVED  # noqa: E402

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
    listed = [f for f in nav if f.startswith("notebooks/")]
    assert len(listed) == len(set(listed)), "a notebook is listed twice in the nav"
    assert {f"notebooks/{n}" for n in NOTEBOOKS} <= set(listed)
    stored = {f"notebooks/{p.name}" for p in (ROOT / "notebooks").glob("*.ipynb")}
    assert set(listed) == stored, f"nav and notebooks/ differ: {set(listed) ^ stored}"
    for m in MODULES:  # the 0.2 page names stay, each on its module's new path
        assert f"reference/{m}.md" in nav
        text = (DOCS / "reference" / f"{m}.md").read_text(encoding="utf-8")
        assert f"::: adaptivebook.{MOVED[m]}" in text
    for f in nav:
        if not f.startswith("notebooks/"):
            assert (DOCS / f).is_file(), f"nav entry {f} has no file"


def test_every_module_of_every_floor_has_an_api_page():
    pages = " ".join(p.read_text(encoding="utf-8") for p in (DOCS / "reference").glob("*.md"))
    pkg = ROOT / "adaptivebook"
    missing = [f"adaptivebook.{p.parent.name}.{p.stem}" for p in sorted(pkg.glob("*/*.py"))
               if p.stem != "__init__"
               and f"::: adaptivebook.{p.parent.name}.{p.stem}" not in pages]
    assert not missing, f"modules without an API page: {missing}"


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
    # the authors' tags (docs/_hooks/README.md)
    tags = jup.get("remove_tag_config") or {}
    assert tags.get("remove_cell_tags") == ["remove_cell"]
    assert tags.get("remove_input_tags") == ["hide_input"]
    assert "docs/_hooks/notebooks.py" in config["hooks"]


def test_site_works_from_a_folder(config):
    """file://: page links name .html files, search has its script index, no outside polyfill."""
    assert config.get("use_directory_urls") is False
    names = [p if isinstance(p, str) else next(iter(p)) for p in config["plugins"]]
    assert "offline" in names and names.index("search") < names.index("offline")
    polyfills = (config.get("extra") or {}).get("polyfills") or []
    assert polyfills, "without a local polyfill the offline plugin adds one from unpkg.com"
    for item in polyfills:
        assert "iframe-worker" in item and not re.match(r"^[a-z]+:|^//", item)
        assert (DOCS / item).is_file()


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
    js = [i if isinstance(i, str) else i["path"] for i in config.get("extra_javascript", [])]
    assert not [p for p in js if "mathjax" in p], "formulas are typeset at build time: no MathJax"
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


def test_mathjax_is_vendored_for_the_build():
    """MathJax 3.2.2 runs at build time (docs/_hooks/mathjax, not on the site); fonts ship."""
    mj = DOCS / "_hooks" / "mathjax"
    hook = _load_hook("math_render")
    for name in ("startup",) + hook.COMPONENTS + ("output/chtml/fonts/tex",):
        path = mj / (name.replace("[tex]/", "input/tex/extensions/") + ".js")
        assert path.is_file() and path.stat().st_size > 1000, f"{path} is missing or truncated"
    assert '"3.2.2"' in (mj / "startup.js").read_text(encoding="utf-8"), "not MathJax 3.2.2"
    assert (mj / "LICENSE.txt").is_file(), "MathJax's licence must come with it"
    assert "ui/menu" not in hook.COMPONENTS
    fonts = sorted(p.name for p in (DOCS / "assets" / "mathjax" / "fonts").glob("*.woff"))
    assert "MathJax_Main-Regular.woff" in fonts and "MathJax_Math-Italic.woff" in fonts, fonts
    assert not (DOCS / "javascripts" / "mathjax").exists() or not any(
        (DOCS / "javascripts" / "mathjax").rglob("*.js")), "no MathJax JavaScript on the site"


def test_build_time_math_as_the_browser_found_it():
    """Delimiters, escapes, braces, code and ignore classes, errors: as MathJax in a page."""
    hook = _load_hook("math_render")
    r = hook.Renderer()
    page = ('<html><head><title>$a$</title></head><body>'
            '<p>Costs \\$5; $x^2$ and \\(y\\)</p><pre>$z$</pre><code>$w$</code>'
            '<div class="tex2jax_ignore"><div>$v$</div></div><p>$$\\frac{1}{2}$$ and &lt;'
            ' $a&lt;b$</p></body></html>')
    out, n = r.page(page, "test")
    assert n == 4, out
    assert "<title>$a$</title>" in out and "<pre>$z$</pre>" in out and "<code>$w$</code>" in out
    assert "<div>$v$</div>" in out and "Costs $5;" in out and "and &lt; <mjx-container" in out
    assert len(re.findall(r'<mjx-container[^>]*display="true"', out)) == 1 and "<math" in out
    assert not r.problems
    r.page("<body><p>$\\nosuch$</p></body>", "bad.md")
    assert r.problems and "bad.md" in r.problems[0] and "nosuch" in r.problems[0]


def test_narrow_screen_math_rule():
    """Material's narrow-screen `width: min-content` on div.arithmatex > * is undone."""
    css = (DOCS / "stylesheets" / "extra.css").read_text(encoding="utf-8")
    css = re.sub(r"/\*.*?\*/", "", css, flags=re.DOTALL)
    m = re.search(r"@media screen and \(max-width: 44\.984375em\)\s*\{(.*?)\}\s*\}", css, re.DOTALL)
    assert m, "extra.css lacks the narrow-screen block matching Material's breakpoint"
    assert re.search(r"div\.arithmatex\s*>\s*\*\s*\{[^}]*width:\s*auto", m.group(1))
    assert re.search(r"div\.arithmatex\s*\{[^}]*overflow-x:\s*auto", css)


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
        "See :class:`~adaptivebook.model.systems.StrictFeedback` and :func:`derive`.\n"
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



def _nb(cells):
    return {"cells": cells, "metadata": {}, "nbformat": 4, "nbformat_minor": 5}


def _png(n=1):
    import base64

    return base64.b64encode(b"\x89PNG fake %d" % n).decode()


def test_notebook_hook_display_source():
    hook = _load_hook("notebooks")
    src = ("%matplotlib inline\nimport warnings\n\n"
           "for _cat in (DeprecationWarning, FutureWarning):\n"
           '    warnings.filterwarnings("error", category=_cat)\n'
           "import numpy as np  # noqa: E402\n"
           "# NBVAL_CHECK_OUTPUT\nprint(np.pi)  # NBVAL_SKIP stays: not a whole line\n"
           "    # NBVAL_IGNORE_OUTPUT\n")
    out = hook.display_source(src)
    assert out == "import numpy as np\nprint(np.pi)  # NBVAL_SKIP stays: not a whole line"
    # a loop named _cat that does something else is kept
    keep = "for _cat in cats:\n    print(_cat)"
    assert hook.display_source(keep) == keep


def test_notebook_hook_cells_and_alt_text():
    hook = _load_hook("notebooks")
    nb = _nb([
        {"cell_type": "markdown", "metadata": {}, "source": "# 07 · The wing rock\n"},
        {"cell_type": "code", "source": "x = 1",
         "metadata": {"tags": ["remove_cell"],
                      "execution": {"iopub.status.idle": "2026-12-18T17:21:02.387141Z"}},
         "outputs": [{"output_type": "display_data", "data": {"image/png": _png(0)}}]},
        {"cell_type": "code", "metadata": {"adaptivebook": {"alt": ["States x1, x2"]}},
         "source": "# NBVAL_CHECK_OUTPUT\nplt.plot(t, x)",
         "outputs": [{"output_type": "display_data", "metadata": {},
                      "data": {"image/png": _png(1), "text/plain": "<Figure>"}},
                     {"output_type": "display_data", "metadata": {},
                      "data": {"image/png": _png(2)}}]},
        {"cell_type": "code", "metadata": {},
         "source": 'ax.set_title("Lyapunov function $V$ below its budget")',
         "outputs": [{"output_type": "display_data", "metadata": {},
                      "data": {"image/png": _png(3)}}]},
    ])
    clean, images = hook.clean_notebook(nb, "07_section5")
    assert len(clean["cells"]) == 3, "the remove_cell cell must be gone"
    assert clean["cells"][1]["source"] == "plt.plot(t, x)"
    alts = [alt for _, _, alt in images]
    assert alts[0] == "States x1, x2"  # given by the cell's metadata
    assert alts[1] == "Figure 2 of 07 · The wing rock"  # metadata list too short: fallback
    assert alts[2] == "Figure: Lyapunov function V below its budget"  # from set_title
    assert [name for name, _, _ in images] == ["fig-01.png", "fig-02.png", "fig-03.png"]
    assert images[0][1].startswith(b"\x89PNG fake 1")
    assert hook.PLACEHOLDER_ALT not in " ".join(alts)
    # the template will use the placeholder file name as src; no base64 left
    out = clean["cells"][1]["outputs"][0]
    assert out["metadata"]["filenames"]["image/png"].endswith("fig-01.png")
    # the download copy keeps text outputs, drops images and run timestamps, keeps every cell
    dl = hook.download_copy(nb)
    assert len(dl["cells"]) == 4
    assert dl["cells"][1]["metadata"] == {"tags": ["remove_cell"]}
    assert "execution" in nb["cells"][1]["metadata"], "the stored notebook is not changed"
    assert all("image/png" not in o.get("data", {}) for c in dl["cells"][1:]
               for o in c["outputs"])


def test_notebook_hook_toc_and_css():
    hook = _load_hook("notebooks")
    md = "## 2. The case (`B_NEG`)\ntext with `code`\n"
    assert hook.headings_without_code(md) == "## 2. The case (B_NEG)\ntext with `code`\n"
    css = (".jupyter-wrapper .jp-Cell{color:red}.jupyter-wrapper .bp3-button{x:y}"
           ":root{--a:1}@media (max-width:10px){.jupyter-wrapper .bp3-x{a:b}"
           ".jupyter-wrapper .jp-Cell, .jupyter-wrapper .bp3-y{c:d}}")
    out = hook.prune_css(css, {"jupyter-wrapper", "jp-Cell"})
    assert ".jp-Cell{color:red}" in out and ":root{--a:1}" in out
    assert "bp3" not in out and ".jupyter-wrapper .jp-Cell{c:d}" in out
    # a descendant :root never matches; an exact repeat keeps its last copy
    out = hook.prune_css(".jupyter-wrapper :root{--icon:1}.a{x:1}.b{x:2}.a{x:1}", {"a", "b"})
    assert out == ".b{x:2}\n.a{x:1}"


def test_hooks_readme_states_the_contract():
    text = (DOCS / "_hooks" / "README.md").read_text(encoding="utf-8")
    for needle in ("remove_cell", "hide_input", "NBVAL_CHECK_OUTPUT", '"adaptivebook"', '"alt"',
                   "set_title", "Figure N of"):
        assert needle in text, f"docs/_hooks/README.md does not mention {needle}"


def test_notebook_tags_on_the_rendered_page(config, tmp_path):
    """mkdocs-jupyter with the site's remove_tag_config and the hook: tags do what README says."""
    pytest.importorskip("mkdocs_jupyter")
    import json

    hook = _load_hook("notebooks")
    hook.on_config(None)  # wraps mkdocs_jupyter.convert.nb2html / nb2md
    from mkdocs_jupyter import convert

    cells = [
        {"cell_type": "markdown", "metadata": {}, "source": "# Tags\n"},
        {"cell_type": "code", "metadata": {"tags": ["remove_cell"]}, "execution_count": 1,
         "source": "secret_setup = 1", "outputs": []},
        {"cell_type": "code", "metadata": {"tags": ["hide_input"]}, "execution_count": 2,
         "source": "print('only the output')",
         "outputs": [{"output_type": "stream", "name": "stdout", "text": "visible output\n"}]},
        {"cell_type": "code", "metadata": {}, "execution_count": 3,
         "source": "# NBVAL_CHECK_OUTPUT\nshown_code = 2", "outputs": []},
    ]
    nb = dict(_nb(cells), metadata={"kernelspec": {"name": "python3", "language": "python",
                                                   "display_name": "Python 3"}})
    path = tmp_path / "tags.ipynb"
    path.write_text(json.dumps(nb), encoding="utf-8")
    jup = _plugin(config, "mkdocs-jupyter")
    html = convert.nb2html(str(path), remove_tag_config=jup["remove_tag_config"],
                           custom_mathjax_url="data:text/javascript,")
    text = re.sub(r"<[^>]+>", "", html)
    assert "secret_setup" not in text
    assert "visible output" in text and "only the output" not in text
    assert "shown_code" in text and "NBVAL_CHECK_OUTPUT" not in text


def test_site_description_is_a_valid_attribute(config):
    """The theme writes site_description into <meta content="..."> unescaped."""
    text = config["site_description"]
    assert '"' not in text and "<" not in text, f"site_description breaks the meta tag: {text}"


def test_tracking_page_nussbaum_numbers():
    """The first lobe of sin(xi) exp(xi^2): zero at pi, its peak value and place as stated."""
    import math

    from scipy.optimize import brentq

    def nussbaum(x):
        return math.sin(x) * math.exp(x * x)

    peak = brentq(lambda x: math.cos(x) + 2 * x * math.sin(x), 2.0, 3.1)  # N'(x) = 0
    text = (DOCS / "theory-tracking.md").read_text(encoding="utf-8")
    assert abs(nussbaum(math.pi)) < 1e-9
    assert f"{peak:.3f}" in text, f"the lobe peaks at xi = {peak:.4f}"
    mantissa = f"{nussbaum(peak) / 1e3:.2f}"
    assert f"${mantissa}\\cdot10^3$" in text, f"the lobe peaks at N = {nussbaum(peak):.1f}"
    assert "e^{\\pi^2}" not in text, "|N| does not reach e^(pi^2) at pi: N(pi) = 0"


def _has_figure(notebook: Path) -> bool:
    nb = json.loads(notebook.read_text(encoding="utf-8"))
    return any("image/png" in out.get("data", {}) or "image/svg+xml" in out.get("data", {})
               for cell in nb["cells"] if cell["cell_type"] == "code"
               for out in cell.get("outputs", []))


def test_a_way_in(config):
    """Home page, gallery, changelog and citation: present, linked, and the same version."""
    version = re.search(r'^version = "([^"]+)"',
                        (ROOT / "pyproject.toml").read_text(encoding="utf-8"), re.M).group(1)
    nav = list(_nav_files(config["nav"]))
    for page in ("start.md", "gallery.md", "changelog.md", "cite.md", "limitations.md",
                 "theory-tracking.md"):
        assert page in nav, f"{page} is not in the navigation"
    home = (DOCS / "index.md").read_text(encoding="utf-8")
    for link in ("start.md", "tutorials/index.md", "theory-tracking.md", "limitations.md",
                 "gallery.md", "changelog.md", "cite.md"):
        assert f"]({link})" in home, f"the home page does not link {link}"
    assert f"version {version}" in home, f"the home page does not give the version {version}"
    for extra in ("dev", "docs", "dask"):
        assert f'".[{extra}]"' in home, f"the home page does not show the {extra} extra"
    cff = yaml.safe_load((ROOT / "CITATION.cff").read_text(encoding="utf-8"))
    assert cff["cff-version"] == "1.2.0" and str(cff["version"]) == version
    assert cff["title"] and cff["authors"] and cff["preferred-citation"]["authors"]
    assert '--8<-- "CITATION.cff"' in (DOCS / "cite.md").read_text(encoding="utf-8")
    assert '--8<-- "CHANGELOG.md"' in (DOCS / "changelog.md").read_text(encoding="utf-8")
    assert f"## {version} " in (ROOT / "CHANGELOG.md").read_text(encoding="utf-8")
    gallery = (DOCS / "gallery.md").read_text(encoding="utf-8")
    wanted = [p for p in nav if p.startswith(("notebooks/", "howto/")) and
              not p.endswith("index.md")]
    assert len(wanted) >= 19
    for page in wanted:
        if page.startswith("notebooks/") and not _has_figure(ROOT / page):
            # a notebook that draws nothing (the student copy of the exercises) gets a card
            # without a picture
            assert f"]({page})" in gallery, f"the gallery does not link {page}"
            continue
        card = re.search(r"\[<img src=\"([^\"]+)\" alt=\"([^\"]+)\"[^>]*>\]\(" + re.escape(page)
                         + r"\)", gallery)
        assert card, f"the gallery has no picture linking to {page}"
        stem = card.group(1).split("_files/")[0].split("/")[-1]
        assert (ROOT / "notebooks" / f"{stem}.ipynb").is_file(), card.group(1)


@pytest.mark.parametrize("name", ["site_size", "copy_examples", "notebooks", "math_render",
                                  "search_text", "page_rules"])
def test_hook_examples(name):
    """The hooks' docstring examples (has_math, relative_404, copy_text, ...) hold."""
    import doctest

    result = doctest.testmod(_load_hook(name), verbose=False)
    assert result.attempted >= 2, f"{name}: no examples found"
    assert result.failed == 0, f"{name}: {result.failed} example(s) failed"


def test_hires_figure_helpers(tmp_path, monkeypatch):
    """2x figures: the cache key follows the code only; a WebP of the same pixels; names follow."""
    import io

    from PIL import Image

    hook = _load_hook("notebooks")
    nb = _nb([{"cell_type": "markdown", "metadata": {}, "source": "# T\n"},
              {"cell_type": "code", "metadata": {}, "execution_count": 1,
               "source": "x = 1", "outputs": [{"output_type": "display_data", "metadata": {},
                                              "data": {"image/png": _png()}}]}])
    key = hook.hires_key(nb)
    prose = json.loads(json.dumps(nb))
    prose["cells"][0]["source"] = "# Another title\n"
    prose["cells"][1]["outputs"] = []
    assert hook.hires_key(prose) == key, "text and outputs do not change the figures"
    code = json.loads(json.dumps(nb))
    code["cells"][1]["source"] = "x = 2"
    assert hook.hires_key(code) != key, "a change of code runs the notebook again"
    img = Image.new("RGB", (40, 20), "white")
    img.putpixel((3, 4), (31, 119, 180))
    raw = io.BytesIO()
    img.save(raw, "PNG")
    webp = Image.open(io.BytesIO(hook.webp_palette(raw.getvalue())))
    assert webp.format == "WEBP" and webp.size == (40, 20)
    assert webp.convert("RGB").getpixel((3, 4)) == (31, 119, 180), "lossless"
    assert hook._about(1933, 2 * 964) and not hook._about(1502, 2 * 1502)
    monkeypatch.setenv("ADAPTIVEBOOK_SITE_FIGURES", "stored")
    assert hook.hires_figures(str(tmp_path / "x.ipynb"), nb) == {}


def test_copy_text_keeps_continuations_and_drops_tracebacks():
    hook = _load_hook("copy_examples")
    code = ('<code><span class="gp">&gt;&gt;&gt; </span><span class="k">for</span> i '
            '<span class="ow">in</span> (1, 2):\n'
            '<span class="gp">... </span>    print(i)\n'
            '<span class="go">1</span>\n'
            '<span class="gt">Traceback (most recent call last):</span>\n'
            '<span class="gr">ValueError</span>: bad\n</code>')
    assert hook.copy_text(code) == "for i in (1, 2):\n    print(i)"
    page = f'<div class="highlight"><pre><span></span>{code}</pre></div>'
    out = hook.add_copy_text(page)
    assert 'data-copy="for i in (1, 2):&#10;    print(i)"' in out
    # the page-size hook strips indentation after raw line breaks outside <pre>: the
    # copy text keeps its indentation through it (23 console examples lost it)
    small = _load_hook("site_size").dedent_html(out)
    copied = html.unescape(re.search(r'data-copy="([^"]*)"', small).group(1))
    assert copied == "for i in (1, 2):\n    print(i)", copied
    assert hook.add_copy_text('<div class="highlight"><pre><code>x</code></pre></div>') == (
        '<div class="highlight"><pre><code>x</code></pre></div>')


def test_the_figure_seed_is_exactly_todays_notebooks():
    """docs/_hooks/figures-2x holds the 2x figures of every site notebook with figures, and
    nothing else: a notebook whose code changed without ``python docs/_hooks/notebooks.py
    --seed`` would be re-run by every clean build (minutes of CI), a stale entry is weight."""
    nb = _load_hook("notebooks")
    want = nb.seed_keys()
    assert len(want) >= 10, f"only {len(want)} site notebooks with figures found"
    seed = Path(nb.FIGURE_SEED)
    have = {p.name for p in seed.iterdir()} if seed.is_dir() else set()
    missing = {want[k] for k in set(want) - have}
    assert not missing, (f"no 2x figures committed for {sorted(missing)} (code changed): run "
                         "python docs/_hooks/notebooks.py --seed and commit docs/_hooks/figures-2x")
    stale = sorted(have - set(want))
    assert not stale, (f"stale entries in docs/_hooks/figures-2x: {stale} "
                       "(python docs/_hooks/notebooks.py --seed removes them)")
    for key in want:  # each entry complete: its index names files that are there
        folder = seed / key
        index = json.loads((folder / "index.json").read_text(encoding="utf-8"))
        assert index and all((folder / entry[0]).is_file() for entry in index.values()), key
