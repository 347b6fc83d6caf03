"""Every Python block of the how-to pages runs against the library.

The blocks of one page run in order in one namespace (as a reader would paste
them), so a renamed function or parameter fails here rather than on the site.
"""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = sorted((ROOT / "docs" / "howto").glob("*.md"))
FENCE = re.compile(r"^```python\n(.*?)^```", re.DOTALL | re.MULTILINE)


def _blocks(page: Path) -> list[str]:
    return FENCE.findall(page.read_text(encoding="utf-8"))


@pytest.mark.parametrize("page", [p for p in PAGES if _blocks(p)], ids=lambda p: p.stem)
def test_howto_code_runs(page, capsys):
    pytest.importorskip("adaptivebook")
    import matplotlib

    matplotlib.use("Agg")
    namespace: dict = {"__name__": f"howto_{page.stem}"}
    for i, code in enumerate(_blocks(page), start=1):
        with warnings.catch_warnings():
            # python-control notes unused outputs of hand-written interconnects
            warnings.filterwarnings("ignore", message="Unused output", category=UserWarning)
            try:
                exec(compile(code, f"{page.name}[block {i}]", "exec"), namespace)
            except Exception as exc:
                pytest.fail(f"{page.name}, block {i} failed: {type(exc).__name__}: {exc}\n{code}")
    capsys.readouterr()


def test_lyapunov_page_claims():
    """The numbers quoted on howto/lyapunov.md: corrected holds, printed (psi) breaks."""
    ab = pytest.importorskip("adaptivebook")
    sp = pytest.importorskip("sympy")
    x1, x2 = sp.symbols("x1 x2")
    sys2 = ab.StrictFeedback(states=[x1, x2], regressors=[[x1**2, 0], [0, x2]])
    theta2 = ab.signals.Switching([1.0, 1.0], relative=0.3, omega=3.0)
    plant2 = sys2.plant(theta=theta2, b=1.0, name="plant")
    margins = {}
    for printed in (False, True):
        c = ab.theorem1_controller(sys2, lam=0.5, delta=0.43, k=[1, 1], Gamma=10.0,
                                   rho_hat0=1.0, printed_psi=printed)
        r = ab.simulate(ab.closed_loop(plant2, c), tf=5.0, x0=[1.0, 1.0])
        margins[printed] = ab.analysis.dissipation(r).relative_margin
    assert margins[False] < 1e-10
    assert margins[True] > 0.1
