// MathJax 3 configuration for the whole site (Markdown pages and notebooks).
//
// * Markdown pages: pymdownx.arithmatex (generic) emits \( \) and \[ \].
// * Notebook pages (mkdocs-jupyter): the Markdown cells keep $...$ and $$...$$
//   as plain text inside .jp-RenderedMarkdown, without the arithmatex class,
//   so MathJax must process the whole document, not only .arithmatex.
// * Everything is local: docs/javascripts/mathjax/ holds the MathJax 3.2.2
//   components the site uses and nothing else (0.93 MB instead of the 2.1 MB
//   of the combined tex-mml-svg.js): the loader (startup.js), the core, TeX
//   input with the ams, newcommand and configmacros packages, CommonHTML
//   output with its TeX font metrics and web fonts (woff-v2; a page loads
//   only the fonts its formulas use), and the hidden MathML copy for screen
//   readers. Of MathJax's 23 web fonts the 11 that some page of the site
//   loads are kept (measured by loading every page in Chromium: Main,
//   Math-Italic, AMS, Calligraphic, SansSerif, Typewriter, Size1-4, Zero);
//   the bold, Fraktur, Script, Main-Italic, Math-Regular and Vector fonts
//   (0.19 MB) are left out. A formula that needs one of them (\mathbf,
//   \boldsymbol, \mathfrak, \mathscr, \mathit, \vec) makes the browser ask
//   for a missing file, which tests/test_docs_site.py reports as a console
//   error: copy that font from MathJax 3.2.2's es5/output/chtml/fonts/woff-v2. CommonHTML, not SVG: the SVG output's font is 1.07 MB of
//   JavaScript on every page with math, CommonHTML's is 0.10 MB of metrics
//   plus 0.35 MB of fonts; the Tracking page typesets in about the same time
//   with either (measured, docs/_hooks/README.md). Left out:
//   MathML input (the site has no <math>), the context menu (0.43 MB), the
//   autoload/require packages (they fetch further files at run time) and
//   noundefined, so an unknown macro shows as a MathJax error (which the
//   site test detects) instead of silent red text. A macro from another TeX
//   package: add that package's file here and to `load` and `packages`.
// * Pages without math do not load MathJax at all (docs/_hooks/site_size.py).
window.MathJax = {
  tex: {
    inlineMath: [["$", "$"], ["\\(", "\\)"]],
    displayMath: [["$$", "$$"], ["\\[", "\\]"]],
    processEscapes: true,
    processEnvironments: true,
    tags: "ams",
    packages: ["base", "ams", "newcommand", "configmacros"],
    macros: {
      // Common commands that live in autoloaded extensions.
      boldsymbol: ["\\mathbf{#1}", 1],
      bm: ["\\mathbf{#1}", 1],
      sgn: "\\operatorname{sgn}",
    },
  },
  // CommonHTML output: its fonts are found next to it by default
  // (javascripts/mathjax/output/chtml/fonts/woff-v2, relative to startup.js).
  loader: {
    load: ["core", "input/tex-base", "[tex]/ams", "[tex]/newcommand", "[tex]/configmacros",
           "output/chtml", "a11y/assistive-mml"],
  },
  options: {
    // Never touch code (notebook sources keep r"$x_1$" labels verbatim).
    skipHtmlTags: ["script", "noscript", "style", "textarea", "pre", "code", "annotation", "annotation-xml"],
    ignoreHtmlClass: "tex2jax_ignore|mathjax_ignore",
  },
  startup: {
    ready() {
      MathJax.startup.defaultReady();
      // If Material's instant navigation is ever switched on, typeset each
      // new page as it is swapped in.
      if (typeof window.document$ !== "undefined" && window.document$.subscribe) {
        let first = true;
        window.document$.subscribe(() => {
          if (first) { first = false; return; }
          MathJax.startup.output.clearCache();
          MathJax.typesetClear();
          MathJax.texReset();
          MathJax.typesetPromise().then(fitInlineMath);
        });
      }
    },
    pageReady() {
      if (window.performance && performance.mark) performance.mark("mathjax-typeset-start");
      return MathJax.startup.defaultPageReady().then(() => {
        fitInlineMath();
        window.addEventListener("resize", () => {
          clearTimeout(fitTimer);
          fitTimer = setTimeout(fitInlineMath, 100);
        });
        // The browser test reads the typesetting time from these marks.
        if (window.performance && performance.mark) performance.mark("mathjax-typeset-done");
      }).finally(mathShown);
    },
  },
};

// Raw TeX is never on screen: until MathJax has typeset the page, the math
// sources are hidden (docs/stylesheets/extra.css, `html.mj-pending`). If
// MathJax fails or takes very long, the sources are shown after 10 s.
document.documentElement.classList.add("mj-pending");
function mathShown() { document.documentElement.classList.remove("mj-pending"); }
setTimeout(mathShown, 10000);

// An inline formula wider than its line cannot wrap (MathJax 3 does not
// break lines): it gets the class mjx-wide and scrolls sideways in its own
// box instead of making the whole page wider (extra.css). Measured again when the window is resized.
let fitTimer = null;
function fitInlineMath() {
  // Read everything first (one layout), then write the classes.
  const changes = [];
  for (const c of document.querySelectorAll('mjx-container:not([display="true"])')) {
    const math = c.firstElementChild;  // mjx-math
    if (!math) continue;
    const w = math.getBoundingClientRect().width;
    let wide = false;
    if (w > 120) {  // narrower formulas fit any line of the site
      const block = c.parentElement && c.parentElement.closest(
        "p, li, td, th, dd, dt, div, h1, h2, h3, h4, h5, h6, blockquote");
      if (block) {
        const cs = getComputedStyle(block);
        const room = block.clientWidth - parseFloat(cs.paddingLeft || "0")
          - parseFloat(cs.paddingRight || "0");
        wide = w > room + 0.5;
      }
    }
    if (wide !== c.classList.contains("mjx-wide")) changes.push([c, wide]);
  }
  for (const [c, wide] of changes) c.classList.toggle("mjx-wide", wide);
}
