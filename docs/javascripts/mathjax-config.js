// MathJax 3 configuration for the whole site (Markdown pages and notebooks).
//
// * Markdown pages: pymdownx.arithmatex (generic) emits \( \) and \[ \].
// * Notebook pages (mkdocs-jupyter): the Markdown cells keep $...$ and $$...$$
//   as plain text inside .jp-RenderedMarkdown, without the arithmatex class,
//   so MathJax must process the whole document, not only .arithmatex.
// * Everything is local: tex-mml-svg.js (one file, SVG output, no web fonts).
//   Packages that would fetch further files at run time (autoload, require)
//   are removed, and so is noundefined, so an unknown macro shows as a
//   MathJax error (which the site test detects) instead of silent red text.
window.MathJax = {
  tex: {
    inlineMath: [["$", "$"], ["\\(", "\\)"]],
    displayMath: [["$$", "$$"], ["\\[", "\\]"]],
    processEscapes: true,
    processEnvironments: true,
    tags: "ams",
    packages: { "[-]": ["autoload", "require", "noundefined"] },
    macros: {
      // Common commands that live in autoloaded extensions.
      boldsymbol: ["\\mathbf{#1}", 1],
      bm: ["\\mathbf{#1}", 1],
      sgn: "\\operatorname{sgn}",
    },
  },
  svg: { fontCache: "global" },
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
          MathJax.typesetPromise();
        });
      }
    },
  },
};
