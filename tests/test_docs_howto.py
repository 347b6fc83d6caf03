"""Every Python block of the how-to pages runs against the library, and the
numbers the pages quote are the numbers their code computes.

The blocks of one page run in order in one namespace (as a reader would paste
them), so a renamed function or parameter fails here rather than on the site.
The percentage of the Lyapunov how-to is checked by tests/test_errata.py
(it is erratum 1's measurement); the solver how-to's numbers here.
"""

from __future__ import annotations

import os
import re
import warnings
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = sorted((ROOT / "docs" / "howto").glob("*.md"))
FENCE = re.compile(r"^```python\n(.*?)^```", re.DOTALL | re.MULTILINE)


def _blocks(page: Path) -> list[str]:
    return FENCE.findall(page.read_text(encoding="utf-8"))


def _run_page(page: Path) -> dict:
    """Run the Python blocks of one page in order in one namespace; return the namespace."""
    if page in _NAMESPACES:
        return _NAMESPACES[page]
    pytest.importorskip("adaptivebook")
    import matplotlib

    matplotlib.use("Agg")
    # "__main__": the blocks run as in a script or a console (guarded blocks included)
    namespace: dict = {"__name__": "__main__"}
    for i, code in enumerate(_blocks(page), start=1):
        with warnings.catch_warnings():
            # python-control notes unused outputs of hand-written interconnects
            warnings.filterwarnings("ignore", message="Unused output", category=UserWarning)
            try:
                exec(compile(code, f"{page.name}[block {i}]", "exec"), namespace)
            except Exception as exc:
                pytest.fail(f"{page.name}, block {i} failed: {type(exc).__name__}: {exc}\n{code}")
    _NAMESPACES[page] = namespace
    return namespace


_NAMESPACES: dict = {}


#: pages that register something (a law): run in a fresh interpreter, not in this process
FRESH = {"own-law"}


@pytest.mark.parametrize("page", [p for p in PAGES if _blocks(p) and p.stem not in FRESH],
                         ids=lambda p: p.stem)
def test_howto_code_runs(page, capsys):
    _run_page(page)
    capsys.readouterr()


def test_the_own_law_howto_runs_as_pasted_in_a_fresh_interpreter(tmp_path):
    """The law of "Write your own law", pasted block by block into one script, designs,
    runs on both back ends with its identity V' = -sum k z^2 to 1e-6, enters a study and
    Section V's figures (the page's own asserts), and touches no file of the package."""
    import subprocess
    import sys

    page = ROOT / "docs" / "howto" / "own-law.md"
    script = tmp_path / "own_law.py"
    script.write_text("import matplotlib\nmatplotlib.use('Agg')\n"
                      + "\n".join(_blocks(page)), encoding="utf-8")
    before = {p: p.stat().st_mtime_ns for p in (ROOT / "adaptivebook").rglob("*.py")}
    run = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                         cwd=tmp_path, timeout=600)
    assert run.returncode == 0, run.stderr[-3000:]
    assert "claimed: True" in run.stdout and "fig4_rho_xi_N" in run.stdout
    after = {p: p.stat().st_mtime_ns for p in (ROOT / "adaptivebook").rglob("*.py")}
    assert after == before, "the how-to's law must not need a change in the package"
    # one file: every block of the page after the first only uses what the first defines
    first = _blocks(page)[0]
    assert "class TuningFunctions(GraphLaw)" in first and "register(LawEntry(" in first


def page_script(page: Path) -> str:
    """The Python blocks of a how-to page, in order, as one script."""
    return "\n\n".join(f"# --- {page.name}, block {i}\n{code}"
                       for i, code in enumerate(_blocks(page), start=1))


@pytest.mark.parametrize("page", [p for p in PAGES if _blocks(p)], ids=lambda p: p.stem)
def test_howto_page_runs_as_one_script(page, tmp_path):
    """Saved as one file and run as ``python page.py`` in a fresh interpreter.

    The reader who copies a whole page gets a script: worker processes that
    import it again (Dask's LocalCluster always spawns) need the page's
    ``if __name__ == "__main__":`` guards ("Nanny failed to start" without).
    """
    import subprocess
    import sys

    script = tmp_path / f"{page.stem}.py"
    script.write_text(page_script(page), encoding="utf-8")
    env = dict(os.environ, PYTHONPATH=str(ROOT), MPLBACKEND="Agg")
    proc = subprocess.run([sys.executable, "-W", "ignore::UserWarning", str(script)],
                          cwd=tmp_path, env=env, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, (f"{page.name} as a script (exit {proc.returncode}):\n"
                                  f"{proc.stderr[-3000:]}")


def _sci(x: float, digits: int = 2) -> tuple[str, int]:
    """Mantissa (``digits`` significant figures) and exponent, as the pages write them."""
    m, e = f"{x:.{digits - 1}e}".split("e")
    return m, int(e)


def _about(count: int, mantissa: str, exponent: int, rel: float = 0.1) -> bool:
    """A solver's call count quoted as "about m*10^e": within ``rel`` of the measured count.

    Counts of right-hand-side calls are not properties of the equations: a patch
    release of scipy or numpy moves them by a few percent (round-off decides some
    step-size choices), so pinning two significant digits fails at a digit boundary.
    The page's claim is the size of the count; 10 % is what "about" carries.
    """
    quoted = float(mantissa) * 10.0**exponent
    return abs(count - quoted) <= rel * count


def test_solver_page_numbers(capsys):
    """Every number docs/howto/solver.md quotes from a run is what its own code computes."""
    page = ROOT / "docs" / "howto" / "solver.md"
    text = page.read_text(encoding="utf-8")
    ns = _run_page(page)
    capsys.readouterr()
    # right-hand-side calls of the three methods on the Section V Theorem 2 loop
    quoted = dict((m, (mant, int(e))) for m, mant, e in
                  re.findall(r"(LSODA|BDF|Radau) about\s+\$([\d.]+)\\cdot10\^(\d)\$", text))
    assert set(quoted) == {"LSODA", "BDF", "Radau"}, quoted
    for method, calls in ns["calls"].items():
        assert _about(calls, *quoted[method]), (method, calls, quoted[method])
    assert {_sci(v)[0] + f"e{_sci(v)[1]}" for v in ns["tails"].values()} == {"1.2e-12"}, ns["tails"]
    assert "$|x(10)|\\approx1.2\\cdot10^{-12}$" in text
    # the hard case, b > 0: calls, peak of u, its time and width, xi(2)
    m = re.search(r"about \$([\d.]+)\\cdot10\^(\d)\$ calls, \$\\max\|u\|\\approx([\d.]+)"
                  r"\\cdot10\^(\d)\$ at\s+\$t\\approx([\d.]+)\$ s, above half that value for "
                  r"about (\d+) µs, and\s+\$\\xi\\approx([\d.]+)\$", text)
    assert m, "the hard-case sentence of solver.md changed; update this test with it"
    res, u = ns["res"], np.abs(ns["u"])
    assert _about(res.nfev, m.group(1), int(m.group(2))), res.nfev
    assert _sci(u.max()) == (m.group(3), int(m.group(4))), u.max()
    assert f"{res.time[np.argmax(u)]:.3f}" == m.group(5)
    assert f"{np.ptp(res.time[u >= u.max() / 2]) * 1e6:.0f}" == m.group(6)
    assert f"{ns['ab'].analysis.signal(res, 'xi')[-1]:.2f}" == m.group(7)
    # the Theory page rounds the same peak
    theory = (ROOT / "docs" / "theory.md").read_text(encoding="utf-8")
    assert f"about ${_sci(u.max(), 1)[0]}\\cdot10^{_sci(u.max(), 1)[1]}$" in theory
    # loose tolerances: the factor quoted for this loop
    f = re.search(r"off by a factor of about (\d+) with", text)
    a, b, c = ns["a"], ns["b"], ns["c"]
    # "about N": the nearest integer of the measured factor
    assert f and round(max(c / b, b / c)) == int(f.group(1)), (c / b, f and f.group(1))
    assert abs(a - b) / b < 0.05  # default vs tight: the tail is resolved
