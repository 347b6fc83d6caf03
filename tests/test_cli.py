"""The main job: `adaptivebook reproduce` writes the five figures and summary.json."""

import json
import subprocess
import sys

import pytest

from adaptivebook import paper
from adaptivebook.apps.cli import main

FIGS = ["fig1_states", "fig2_input", "fig3_estimates", "fig4_rho_xi_N", "fig5_parameters"]


@pytest.fixture(scope="module")
def reproduced(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    assert main(["reproduce", "--out", str(out), "--quiet"]) == 0
    return out


def test_writes_figures_png_and_svg(reproduced):
    for stem in FIGS:
        for ext in ("png", "svg"):
            f = reproduced / f"{stem}.{ext}"
            assert f.exists() and f.stat().st_size > 1000


def test_summary_has_the_required_keys_and_claims(reproduced):
    summary = json.loads((reproduced / "summary.json").read_text())
    assert list(summary) == list(paper.CONTROLLERS)
    for key, s in summary.items():
        assert set(s["state_norm"]) == {"1", "2", "5", "10"}
        assert s["state_norm"]["10"] < 1e-8 * s["state_norm"]["1"]
        assert len(s["theta_hat_final"]) == 2
        assert s["dissipation_margin"] <= 1e-6
        assert s["decay_rate"] > 0 and s["max_abs_u"] > 0
        if key == "Theorem2":
            assert s["xi_min"] >= 0 and s["xi_final"] >= s["xi_min"]
            assert "rho_hat_final" not in s
        else:
            assert s["rho_hat_final"] < 0  # keeps the sign of b (Theorem 1)
    assert summary["Theorem1"]["decay_rate"] >= paper.LAM
    assert summary["Theorem2"]["decay_rate"] >= paper.LAM


def test_console_script_prints_progress_and_table(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "adaptivebook", "reproduce", "--out",
                           str(tmp_path), "--tf", "2"], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "[3/3] Theorem2" in proc.stderr
    assert "Theorem1" in proc.stdout and "|x(2)|" in proc.stdout
