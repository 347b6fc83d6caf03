"""adaptivebook.apps.lab: the notebooks' constants, checks on their own scale, gated claims.

    python -m pytest -o addopts="" tests/test_lab.py -q
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from adaptivebook.apps import explorer, lab

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = ROOT / "notebooks"


def test_a_scalar_where_a_list_is_expected_is_broadcast_and_strings_are_read():
    ns = {"K": 2.0, "AMPS": 1e-4, "TOL": "[1e-7, 1e-10]", "LAM": "1e-5", "N": 4.0, "TF": None,
          "YAML": ["1e-5", "1e-3"]}
    out = lab.read(ns, K=lab.numbers(size=2, positive=True), AMPS=lab.numbers(positive=True),
                   TOL=lab.numbers(size=2), LAM=lab.number(positive=True),
                   N=lab.integer(low=1), TF=lab.number(none=True), YAML=lab.numbers())
    assert out == {"K": (2.0, 2.0), "AMPS": (1e-4,), "TOL": (1e-7, 1e-10), "LAM": 1e-5,
                   "N": 4, "TF": None, "YAML": (1e-5, 1e-3)}
    assert ns["K"] == (2.0, 2.0) and isinstance(ns["N"], int)


def test_every_wrong_constant_is_named_in_one_message():
    ns = {"K": "fast", "X0": [1.0, "a"], "RHO": 0.3, "N": 2.5, "S": [4.0, 1.0], "B": -2.0,
          "E": "dask2"}
    with pytest.raises(lab.ParameterError) as err:
        lab.read(ns, K=lab.numbers(size=2), X0=lab.numbers(size=2),
                 RHO=lab.number(negative=True, why="Assumption 2"), N=lab.integer(),
                 S=lab.numbers(increasing=True), B=lab.numbers(size=2, broadcast=False),
                 E=lab.choice("serial", "dask"), MISSING=lab.number())
    text = str(err.value)
    for fragment in ("K = 'fast'", "X0 = [1.0, 'a']: entry 1", "RHO = 0.3: 0.3 is not < 0",
                     "(Assumption 2)", "N = 2.5: 2.5 is not a whole number",
                     "S = [4.0, 1.0]", "not increasing", "B = -2.0: got one number",
                     "E = 'dask2'", "MISSING is not defined"):
        assert fragment in text, (fragment, text)
    assert isinstance(err.value, ValueError) and not isinstance(err.value, TypeError)
    assert ns["K"] == "fast", "nothing is written back when a constant is wrong"


def test_the_float_resolution_is_the_floor_of_a_dissipation_check():
    # issue 28, notebook 05 with GAMMA = 1e-7: V(0) = 3.56e9, margin 1.2e-6 of the dissipated 0.52
    dis = SimpleNamespace(V=np.array([3.56e9, 3.56e9 - 0.5]), dissipated=0.52,
                          margin=1.2e-6 * 0.52)
    assert dis.margin > 1e-6 * dis.dissipated  # the old check's verdict: "fails"
    assert dis.margin <= lab.dissipation_limit(dis)  # round-off of V: not a violation
    # on the shipped scale (V(0) = 3.6e5) the same relative margin is a violation
    dis.V = np.array([3.6e5, 3.6e5 - 0.5])
    assert dis.margin > lab.dissipation_limit(dis)
    assert lab.resolution([1.0]) == 64 * np.finfo(float).eps


def test_claims_are_asserted_only_when_the_assumptions_hold():
    ok = lab.Checks("Theorem 1", {"Assumption 1": (True, "")})
    ok.claim("rate >= lambda", False, "0.1 < 0.6")
    ok.observe("far from the truth", False)
    with pytest.raises(AssertionError, match="rate >= lambda"):
        ok.finish()
    broken = lab.Checks("Theorem 1", {"Assumption 1": (False, "radius 0.5335 > delta 0.5")})
    broken.claim("rate >= lambda", False)
    broken.identity("V(0) agrees", True)
    text = broken.finish()
    assert "Assumption 1 is broken (radius 0.5335 > delta 0.5): Theorem 1 does not apply" in text
    assert "all assertions passed" not in text
    broken.identity("V(0) agrees", False)  # an identity holds whatever the assumptions
    with pytest.raises(AssertionError):
        broken.finish()
    obs = lab.Checks("Theorem 1", {})
    obs.observe("theta_hat stays away from the truth", False, "0.1")
    assert "not observed on this run: theta_hat" in obs.finish()


def test_numbers_print_plainly():
    assert lab.fmt({"AC": np.float64(1 / 3)}) == "{AC: 0.3333}"
    assert "np." not in lab.fmt([np.float64(2.5), (np.int64(3), np.bool_(True))])


def test_every_notebook_reads_its_constants_through_the_lab_module():
    import ast

    for path in sorted(NOTEBOOKS.glob("[01A]*.ipynb")):
        if "09_exercises" in path.name:
            continue
        nb = json.loads(path.read_text(encoding="utf-8"))
        params = next(c for c in nb["cells"] if "parameters" in c["metadata"].get("tags", []))
        names = {t.id for node in ast.parse("".join(params["source"])).body
                 if isinstance(node, ast.Assign) for t in node.targets}
        code = "\n".join("".join(c["source"]) for c in nb["cells"] if c["cell_type"] == "code")
        m = re.search(r"ablab\.read\(globals\(\),(.*?)\)\n", code, re.S)
        assert m, f"{path.name}: no ablab.read(globals(), ...) of the parameters"
        read = set(re.findall(r"\b([A-Z][A-Z0-9_]*)=ablab\.", m.group(1)))
        assert names <= read, f"{path.name}: constants not read: {sorted(names - read)}"


def test_the_readme_counts_the_notebooks():
    n = len(list(NOTEBOOKS.glob("*.ipynb")))
    words = {12: "twelve", 13: "thirteen", 14: "fourteen", 15: "fifteen", 16: "sixteen"}
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert f"opens the {words[n]} notebooks" in readme, n


@pytest.mark.parametrize("kind, b_sign", [("theorem1", -1), ("theorem1", 1), ("theorem2", 1)])
def test_the_explorer_labels_follow_the_assumptions(kind, b_sign):
    case = explorer.run(kind, lam=0.6, delta=0.4, gamma=1e-3, k=1.0, theta_rel=0.02,
                        b_sign=b_sign, tf=3.0)
    lines = explorer.assess(case)
    assert lines[0].startswith("Assumption 1 is broken: radius of theta(t) 0.5335 > delta 0.4")
    assert any("does not apply" in line for line in lines)
    if kind == "theorem1" and b_sign > 0:
        assert "Assumption 2 is broken" in lines[1] and case.res is None
        assert any(line.startswith("the run failed") for line in lines)
    good = explorer.assess(explorer.run(kind, 0.6, 0.6, 1e-3, 1.0, 0.02, -1, tf=3.0))
    assert any("applies" in line for line in good) and not any("FAILS" in ln for ln in good)


def test_the_explorer_redraws_in_well_under_a_second():
    import time

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(11, 5.6))
    explorer.draw(explorer.run("theorem2", 0.6, 0.6, 1e-3, 1.0, 0.02, -1), fig)  # warm
    times = []
    for lam in (0.3, 1.0, 1.5):
        t0 = time.perf_counter()
        explorer.draw(explorer.run("theorem2", lam, 0.6, 1e-3, 1.0, 0.02, 1), fig)
        fig.canvas.draw()
        times.append(time.perf_counter() - t0)
    plt.close(fig)
    assert min(times) < 1.0, f"a redraw took {times} s"
