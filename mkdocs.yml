site_name: adaptivebook
# No straight double quotes here: the theme writes this into the pages'
# <meta name="description" content="..."> without escaping them.
site_description: >-
  A teaching toolbox for “Adaptive Control with Global Exponential Stability for
  Parameter-Varying Nonlinear Systems under Unknown Control Gains” (Ye, Wu, Zhao, Song).
site_author: adaptivebook contributors
# No repo_url / edit_uri: the theme would show a widget that fetches
# repository statistics from an outside host. The site must work offline.

docs_dir: docs
strict: true
# Pages are name.html, not name/ : a copy of site/ opened from the file system
# (file://, no server) follows every link to a page instead of a directory
# listing. The offline plugin below also sets this; it is stated here so the
# link style does not depend on a plugin being enabled.
use_directory_urls: false

validation:
  nav:
    omitted_files: warn
    not_found: warn
    absolute_links: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn

exclude_docs: |
  /_hooks/
  /notebooks/*.py
  /notebooks/*.md
  /notebooks/**/*.csv
  /notebooks/**/*.json

theme:
  name: material
  # Web fonts off: no request to an outside font service. The theme falls back
  # to the system font stacks.
  font: false
  language: en
  features:
    # navigation.instant is deliberately OFF: each page is loaded whole (the
    # math-fit script and the search's first use need no page swapping).
    - navigation.sections
    - navigation.top
    - navigation.footer
    - navigation.indexes
    - navigation.prune  # only the open branch of the navigation in each page (-0.5 MB of site)
    - toc.follow
    - toc.integrate  # the page contents in the left navigation only (not twice: -0.12 MB of site)
    - content.code.copy
    - search.highlight
  # Light and dark, following the reader's system setting, with a toggle
  # (the choice is kept in the browser's local storage; nothing is fetched).
  palette:
    - media: "(prefers-color-scheme: light)"
      scheme: default
      primary: indigo
      accent: indigo
      toggle:
        icon: material/weather-night
        name: Dark mode
    - media: "(prefers-color-scheme: dark)"
      scheme: slate
      primary: indigo
      accent: indigo
      toggle:
        icon: material/weather-sunny
        name: Light mode

hooks:
  - docs/_hooks/optional_snippets.py
  # Notebook pages: shared CSS, figures as files with alt text, download link,
  # nbval markers and boilerplate hidden (contract: docs/_hooks/README.md).
  - docs/_hooks/notebooks.py
  # Every formula typeset when the site is built (MathJax 3.2.2 in an embedded
  # V8, CommonHTML): pages read the same with JavaScript off and carry no
  # MathJax; one stylesheet and MathJax's fonts (assets/mathjax/).
  - docs/_hooks/math_render.py
  # Drop theme files a local English site never loads (source maps, lunr
  # segmenters for Thai/Japanese, other languages' stemmers).
  - docs/_hooks/site_size.py
  # The copy button of a Python console example copies the statements only
  # (no >>> prompts, no output): data-copy on the block.
  - docs/_hooks/copy_examples.py
  # Search entries in plain text: math as readable text, no pilcrows, a
  # notebook's first paragraph as its snippet.
  - docs/_hooks/search_text.py
  # The version in every page's footer, one H1 a page, the examples bundle
  # (downloads/adaptivebook-examples.zip).
  - docs/_hooks/page_rules.py

plugins:
  - search:
      lang: en
  # Search from file:// : the index is written as search/search_index.js, a
  # script (docs/_hooks/site_size.py then removes search_index.json and lets
  # the theme load the script over http too: the index is shipped once).
  # The plugin would add a polyfill from an outside host for the search
  # worker; extra.polyfills below names the site's own file instead (the
  # plugin only adds its URL when no polyfill name contains "iframe-worker").
  - offline
  - mkdocs-jupyter:
      # Render the notebooks exactly as stored (outputs included); never run them here.
      execute: false
      allow_errors: false
      include_source: true
      # Short nav titles; the notebook keeps its own H1 on the page.
      ignore_h1_titles: true
      include: ["*.ipynb"]
      include_requirejs: false
      # Notebook pages carry their own <script src=MATHJAX_URL>; the site's
      # formulas are typeset when it is built (docs/_hooks/math_render.py), so
      # give the notebook template an empty inline script instead of a CDN URL.
      custom_mathjax_url: "data:text/javascript,"
      # No cache directory in the work tree.
      cache: false
      # No "In [7]:" prompts: execution counts mean nothing on a page, and the
      # prompt column takes width from the code.
      no_prompt: true
      # Authors' tags (docs/_hooks/README.md): the plugin takes one tag each.
      remove_tag_config:
        remove_cell_tags: [remove_cell]
        remove_input_tags: [hide_input]
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            extensions:
              - docs/_hooks/griffe_rst.py:RstToMarkdown
            docstring_style: numpy
            docstring_section_style: table
            show_root_heading: true
            show_root_full_path: true
            show_source: false
            show_signature_annotations: true
            separate_signature: true
            signature_crossrefs: true
            members_order: source
            merge_init_into_class: true
            show_if_no_docstring: true
            filters: ["!^_"]
            show_symbol_type_heading: true
            show_symbol_type_toc: true
            heading_level: 2

markdown_extensions:
  - abbr
  - admonition
  - attr_list
  - def_list
  - footnotes
  - md_in_html
  - tables
  - toc:
      permalink: true
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.details
  - pymdownx.highlight:
      anchor_linenums: false  # no per-line anchors in code blocks: -0.15 MB of site
  - pymdownx.inlinehilite
  - pymdownx.superfences
  - pymdownx.snippets:
      # "--8<-- 'ERRATA.md'" resolves from the repository root, so files the
      # library keeps at the root are included, not copied.
      base_path: ["."]
      check_paths: true
      restrict_base_path: true
  - pymdownx.tabbed:
      alternate_style: true

extra_css:
  - stylesheets/extra.css
  - handouts/handout.css

extra:
  generator: false
  # Runs Material's search worker in a same-origin iframe when the site is
  # opened from file:// (Chromium refuses `new Worker(file:...)`). Written for
  # this site; no request leaves the machine.
  polyfills:
    - javascripts/iframe-worker-shim.js

nav:
  - Home: index.md
  - Start here: start.md
  - Gallery: gallery.md
  - Teaching a 90-minute lab:
      - teaching.md
      - "Handout · Lab 1, scaling, congelation, Nussbaum": handouts/lab1-scaling.md
      - "Handout · Lab 2, Theorems 1 and 2": handouts/lab2-theorems.md
      - "Handout · Lab 3, the graded exercises": handouts/lab3-exercises.md
      - "Handout · Lab 4, beyond the paper": handouts/lab4-limits.md
  - Theory: theory.md
  - Tracking: theory-tracking.md
  - "Tracking, unknown sign of b": theory-tracking-nussbaum.md
  - Limitations and remedies: limitations.md
  - Equation map: equations.md
  - Symbols: symbols.md
  - Tutorials:
      - tutorials/index.md
      - "1 · Introduction": notebooks/01_introduction.ipynb
      - "1b · Warm-up, classical adaptive backstepping": notebooks/01b_classical_adaptive_backstepping.ipynb
      - "2 · Scaling, constant parameter": notebooks/02_scaling_constant_parameter.ipynb
      - "3 · Congelation, time-varying parameter": notebooks/03_congelation_time_varying.ipynb
      - "4 · Nussbaum, unknown gain": notebooks/04_nussbaum_unknown_gain.ipynb
      - "5 · Theorem 1 backstepping": notebooks/05_theorem1_backstepping.ipynb
      - "6 · Theorem 2 Nussbaum": notebooks/06_theorem2_nussbaum.ipynb
      - "7 · Section V wing rock": notebooks/07_section5_wing_rock.ipynb
      - "8 · Beyond the paper": notebooks/08_beyond_the_paper.ipynb
      - "9 · Exercises": notebooks/09_exercises_student.ipynb
      - "10 · Beyond n = 3": notebooks/10_higher_order.ipynb
      - "11 · Tracking": notebooks/11_tracking.ipynb
      - "12 · Where exponential scaling breaks": notebooks/12_limits.ipynb
      - "A1 · Appendix to 5, Theorem 1 verification": notebooks/A1_theorem1_verification.ipynb
      - "A2 · Appendix to 7, solver tolerances": notebooks/A2_section5_tolerances.ipynb
  - How-to:
      - howto/index.md
      - Your own plant, signals and reference: howto/own-plant.md
      - Write your own law: howto/own-law.md
      - Change design constants: howto/params.md
      - Pick a solver: howto/solver.md
      - Check the Lyapunov inequality: howto/lyapunov.md
      - Run a parameter study: howto/studies.md
      - Add a saturation, a disturbance or noise: howto/blocks.md
  - API reference:
      - reference/index.md
      - "core: engine, validation, params, results, errors":
        - adaptivebook.core.engine: reference/engine.md
        - adaptivebook.core.validation: reference/validation.md
        - adaptivebook.core.params: reference/params.md
        - adaptivebook.core.results: reference/results.md
        - adaptivebook.core.errors: reference/errors.md
        - adaptivebook.core.expressions: reference/expressions.md
        - adaptivebook.core.outdir: reference/outdir.md
      - "model: signals, nussbaum, systems, blocks":
        - adaptivebook.model.signals: reference/signals.md
        - adaptivebook.model.nussbaum: reference/nussbaum.md
        - adaptivebook.model.systems: reference/systems.md
        - adaptivebook.model.blocks: reference/blocks.md
        - adaptivebook.model.references: reference/references.md
      - "synthesis: design": reference/design.md
      - "integration: back ends, samples, sundials": reference/integration.md
      - "loop: the one loop class": reference/loop.md
      - "laws: base, regulation, tracking, mrac":
        - adaptivebook.laws.base: reference/law.md
        - adaptivebook.laws.regulation: reference/controllers.md
        - adaptivebook.laws.tracking: reference/tracking.md
        - adaptivebook.laws.mrac: reference/mrac.md
        - adaptivebook.laws.regulation_claims: reference/regulation_claims.md
        - adaptivebook.laws.registry: reference/registry.md
      - sim:
        - "adaptivebook.sim.simulator: closed_loop, simulate": reference/simulate.md
        - adaptivebook.sim.fused: reference/fused.md
      - "evaluation: analysis": reference/analysis.md
      - "apps: paper, figures, studies, exercises, cli":
        - adaptivebook.apps.paper: reference/paper.md
        - adaptivebook.apps.figures: reference/figures.md
        - adaptivebook.apps.studies: reference/studies.md
        - adaptivebook.apps.exercises: reference/exercises.md
        - adaptivebook.apps.cli: reference/cli.md
        - "adaptivebook.apps.lab, explorer, classroom, answer_keys": reference/lab.md
  - Errata and reproducibility: errata.md
  - Benchmarks: benchmarks.md
  - Changelog: changelog.md
  - Cite: cite.md
