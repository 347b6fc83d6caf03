"""Benchmark: how long a site page takes to typeset its math, in headless Chromium.

Serves each built site given (``mkdocs build --site-dir DIR``) from 127.0.0.1,
loads PAGE in turn from each (alternating, so a change of the machine's load
hits all of them alike) and prints, per site, the median time from
navigation start to MathJax's ``mathjax-typeset-done`` mark (set by
docs/javascripts/mathjax-config.js when ``MathJax.startup.defaultPageReady()``
has resolved), with the load average during the runs. Asserts nothing.

    python benchmarks/bench_site_typeset.py [--page theory-tracking.html] [--n 8]
        [--width 1280] SITE_DIR [SITE_DIR ...]

Needs Chromium, chromedriver (/usr/bin) and selenium (the docs extra).
"""

import argparse
import functools
import http.server
import statistics
import threading

from selenium import webdriver
from selenium.webdriver.chrome.service import Service

_DONE_JS = """const done = arguments[arguments.length - 1];
MathJax.startup.promise.then(() => {
  const m = performance.getEntriesByName('mathjax-typeset-done');
  done(m.length ? m[0].startTime : null);
});"""


class _Quiet(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args):
        pass


def _load() -> float:
    with open("/proc/loadavg") as f:
        return float(f.read().split()[0])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sites", nargs="+")
    ap.add_argument("--page", default="theory-tracking.html")
    ap.add_argument("--n", type=int, default=8)
    ap.add_argument("--width", type=int, default=1280)
    args = ap.parse_args()
    urls = []
    for site in args.sites:
        httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0),
                                                functools.partial(_Quiet, directory=site))
        threading.Thread(target=httpd.serve_forever, daemon=True).start()
        urls.append(f"http://127.0.0.1:{httpd.server_address[1]}/{args.page}")
    opts = webdriver.ChromeOptions()
    opts.binary_location = "/usr/bin/chromium"
    for a in ("--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
              "--disable-dev-shm-usage", f"--window-size={args.width},1000"):
        opts.add_argument(a)
    drv = webdriver.Chrome(service=Service("/usr/bin/chromedriver"), options=opts)
    drv.set_window_size(args.width, 1000)
    times = {u: [] for u in urls}
    loads = []
    try:
        for u in urls:  # warm the cache
            drv.get(u)
            drv.execute_async_script(_DONE_JS)
        for _ in range(args.n):
            for u in urls:
                drv.get("about:blank")
                drv.get(u)
                times[u].append(drv.execute_async_script(_DONE_JS))
            loads.append(_load())
    finally:
        drv.quit()
    for site, u in zip(args.sites, urls):
        v = times[u]
        print(f"{site}: {args.page} at {args.width} px: typeset {statistics.median(v):.0f} ms "
              f"after navigation start (median of {args.n}; min {min(v):.0f}, max {max(v):.0f})")
    print(f"load average (1 min) during the runs: {min(loads):.1f}-{max(loads):.1f} "
          f"(2 cores)")


if __name__ == "__main__":
    main()
