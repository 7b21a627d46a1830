"""Checks of the stored box-size results (media/reproduction/results/box_L*_t10000, box_size_t10000.json,
cyy_cell_size/): the summary against the point files it summarises, and box_size.py's trend fit
against an independent reference.  No simulation runs here."""

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "media" / "reproduction"))
import box_size  # noqa: E402


def test_weighted_slope_matches_numpy_polyfit_and_its_covariance():
    rng = np.random.default_rng(11)
    x = np.array([80.0, 120.0, 160.0, 200.0])
    sem = np.array([0.01, 0.02, 0.015, 0.03])
    y = 0.3 + 0.002 * x + rng.normal(0, sem)
    slope, err = box_size.weighted_slope(x, y, sem)
    # numpy's weighted fit: w = 1/sigma; cov="unscaled" gives the covariance from the weights alone
    p, cov = np.polyfit(x, y, 1, w=1 / sem, cov="unscaled")
    assert slope == pytest.approx(p[0], rel=1e-10) and err == pytest.approx(math.sqrt(cov[0, 0]), rel=1e-10)
    assert all(math.isnan(v) for v in box_size.weighted_slope(x[:2], y[:2], sem[:2]))


def test_stored_summary_is_the_one_the_point_files_give():
    groups = box_size.load()
    summary = box_size.summarise(groups)
    stored = json.loads((ROOT / "media/reproduction/results/box_size_t10000.json").read_text())
    key = lambda r: (r["V0"], r["friction_ratio"], r["L"], r["runs"], r["stopped"])   # noqa: E731
    assert [key(r) for r in summary["rows"]] == [key(r) for r in stored["rows"]]
    for a, b in zip(summary["rows"], stored["rows"]):
        assert a["order_parameter"]["mean"] == pytest.approx(b["order_parameter"]["mean"], rel=1e-12)
        assert a["cyy_first_zero_x_over_L"]["mean"] == pytest.approx(b["cyy_first_zero_x_over_L"]["mean"])
    # the boxes the docs compare: L = 80 (16 seeds), 120 and 160 (8 seeds each) at both points
    assert {(r["V0"], r["friction_ratio"], r["L"]): r["runs"] for r in summary["rows"]} == {
        (4.0, 0.0, 80.0): 16, (4.0, 0.0, 120.0): 8, (4.0, 0.0, 160.0): 8,
        (5.0, 0.2, 80.0): 16, (5.0, 0.2, 120.0): 8, (5.0, 0.2, 160.0): 8}
    for r in summary["rows"]:      # N = L^2 at density 1, and each point file is the box it claims
        assert r["N"] == int(r["L"] ** 2)
        assert all(p["L"] == r["L"] and p["t_end"] == 10_000.0 and p["precision"] == "float32"
                   for p in groups[(r["V0"], r["friction_ratio"], r["L"])])


def test_stored_box_loader_refuses_a_mislabelled_box(tmp_path):
    src = ROOT / "media/reproduction/results/box_L120_t10000"
    dst = tmp_path / "box_L120_t10000" / "box_L120_V5_t10000"
    dst.mkdir(parents=True)
    p = json.loads((src / "box_L120_V5_t10000" / "points.json").read_text())[0]
    p["L"] = 100.0
    (dst / "points.json").write_text(json.dumps([p]))
    with pytest.raises(SystemExit, match="expected 120"):
        box_size.load({120.0: "box_L120_t10000"}, results=str(tmp_path))


def test_stored_cell_size_table_is_the_one_the_stored_snapshots_give():
    import cyy_cell_size

    rows = cyy_cell_size.measure(str(ROOT / "media/reproduction/results/long_points_t10000.npz"))
    stored = json.loads((ROOT / "media/reproduction/results/cyy_cell_size/cyy_cell_size.json").read_text())
    assert rows == stored and len(rows) == 6
    for r in rows:              # every run flows at t = 2000; x_c moves by < 1.2 sigma (10 %) between 1 and 4 sigma cells
        assert 2000.0 in r["frames_t"]
        xs = [r[f"x_c_cell{c:g}"] for c in cyy_cell_size.CELLS]
        assert max(xs) - min(xs) < 1.2 and (max(xs) - min(xs)) / r["x_c_cell2"] < 0.1
