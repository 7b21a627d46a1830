"""The paper-reproduction scripts of media/reproduction run end to end (tiny CPU versions), so they
do not rot between GPU sessions."""

import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1] / "media" / "reproduction"


def load(name):
    """The script as module ``name``, importable by that name (worker processes import it again)."""
    if str(ROOT) not in sys.path:
        sys.path.insert(0, str(ROOT))
    spec = importlib.util.spec_from_file_location(name, ROOT / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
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


def test_long_points_results_movies_and_figures(tmp_path):
    load("run_long_points").main(["--device", "cpu", "--L", "12", "--t-end", "0.4", "--seeds", "2",
                                  "--thermo-every", "100", "--frame-every", "0.1", "--average-from", "0.2",
                                  "--save-every", "0.2", "--snapshot-times", "0.1,0.2", "--movies",
                                  "--movie-frames", "2", "--out", str(tmp_path)])
    d = np.load(tmp_path / "long_points.npz")
    assert d["order_parameter"].shape == (5, 8)           # t = 0, 0.1, ..., 0.4 x 4 points x 2 seeds
    assert d["snapshot_time"].tolist() == pytest.approx([0.1, 0.2, 0.4])
    assert d["positions"].shape == (3, 8, 144, 2)
    an = np.load(tmp_path / "long_analysis.npz")
    assert int(an["frames"]) == 3                          # t = 0.2, 0.3, 0.4
    assert an["cyy_map"].shape == (8, 6, 6) and an["temperature"].shape == (8, 12)
    results = json.loads((tmp_path / "long_points.json").read_text())
    assert [(r["V0"], r["friction_ratio"], r["seed"]) for r in results][:2] == [(5.0, 0.5, 0), (5.0, 0.5, 1)]
    assert all(r["cyy_frames"] == 3 and r["samples_averaged"] == 3 for r in results)
    for name in ("movie_V0-5_ratio-0.5.mp4", "movie_V0-4_ratio-1.mp4"):
        assert (tmp_path / name).stat().st_size > 1000
    figs = tmp_path / "figs"
    figs.mkdir()
    load("make_long_figures").main([str(tmp_path), "--fig2-times", "0.1,0.4", "--out", str(figs)])
    for name in ("fig2", "fig3", "fig5", "fig6"):
        assert (figs / f"{name}_t10000.png").stat().st_size > 1000
