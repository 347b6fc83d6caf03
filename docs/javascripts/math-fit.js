// Formulas are typeset when the site is built (docs/_hooks/math_render.py):
// this page needs no JavaScript to show them. This small script only helps
// with one thing CSS cannot do: an inline formula wider than its line (MathJax
// does not break lines) gets the class mjx-wide and scrolls sideways in its
// own box instead of making the whole page wider (extra.css). Measured again
// when the window is resized. Without JavaScript such a formula overflows its
// line instead.
(function () {
  let timer = null;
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
    if (window.performance && performance.mark) performance.mark("math-fit-done");
  }
  function start() {
    fitInlineMath();
    window.addEventListener("resize", () => {
      clearTimeout(timer);
      timer = setTimeout(fitInlineMath, 100);
    });
  }
  if (document.readyState === "loading") document.addEventListener("DOMContentLoaded", start);
  else start();
})();
