"""The paper-reproduction scripts of media/reproduction run end to end (tiny CPU versions), so they
do not rot between GPU sessions."""

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1] / "media" / "reproduction"


def load(name):
    spec = importlib.util.spec_from_file_location(name, ROOT / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.slow
def test_paper_points_pipeline_and_figures(tmp_path):
    run = load("run_paper_points")
    run.main(["--device", "cpu", "--L", "12", "--t-end", "0.6", "--t-onset", "0.4", "--thermo-every", "100",
              "--stages", "ab", "--ax", "1.0", "--only-best", "--out", str(tmp_path)])
    summary = json.loads((tmp_path / "summary.json").read_text())
    points = summary["stage_b"]["ax1"]["points"]
    assert len(points) == len(run.V0_GRID) * len(run.FR_GRID)
    b = np.load(tmp_path / "stage_b_ax1.npz")
    assert b["phi_t"].shape == (len(b["time"]), len(points))
    for name in ("fig2_ax1.png", "fig3_ax1.png", "fig4_ax1.png", "fig5_ax1.png", "fig6_ax1.png", "onset_ax.png"):
        assert (tmp_path / name).stat().st_size > 1000
    again = tmp_path / "again"
    again.mkdir()
    load("make_figures").main([str(tmp_path), "--tag", "ax1", "--out", str(again)])
    assert (again / "fig4_ax1.png").stat().st_size > 1000


def test_long_points_writes_partial_results(tmp_path):
    load("run_long_points").main(["--device", "cpu", "--L", "12", "--t-end", "0.4", "--thermo-every", "100",
                                  "--save-every", "0.2", "--out", str(tmp_path)])
    d = np.load(tmp_path / "long_points.npz")
    assert d["order_parameter"].shape == (4, 4)  # 4 records x 4 points
    assert d["positions"].shape == (4, 144, 2)
