"""The paper-reproduction scripts of media/reproduction run end to end (tiny CPU versions), so they
do not rot between GPU sessions."""

import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1] / "media" / "reproduction"


def strip_order_parameter(positions, species, L, n_strips):
    """Eq. def-phi in plain numpy (strips of width L / n_strips parallel to x)."""
    strip = np.minimum((positions[:, 1] / (L / n_strips)).astype(int), n_strips - 1)
    plus = np.bincount(strip[species == 1], minlength=n_strips)
    minus = np.bincount(strip[species == -1], minlength=n_strips)
    tot = plus + minus
    ok = tot > 0
    return np.mean(np.abs(plus - minus)[ok] / tot[ok])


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
    # what the figures show, recomputed from the stored data: the Fig. 4 Phi of each point is the mean
    # of its Phi(t) over the second half (summary rounded to 4 digits) ...
    t = b["time"]
    half = t >= 0.5 * (t[0] + t[-1])
    for k, pt in enumerate(points):
        assert (pt["V0"], pt["friction_ratio"]) == (b["V0"][k], b["friction_ratio"][k])
        assert pt["phi"] == pytest.approx(b["phi_t"][half, k].mean(), abs=1e-4)
        assert pt["phase"] == b["phase"][k]
    # ... the Fig. 2 frames are of the (V0 = 5, a_y/a_x = 0.2) replica at the recorded times: their
    # particles give (numpy eq. def-phi) the Phi recorded for that replica then
    f2 = np.load(tmp_path / "fig2_snapshots_ax1.npz")
    i2 = [k for k in range(len(points)) if (b["V0"][k], b["friction_ratio"][k]) == (5.0, 0.2)][0]
    assert len(f2["time"]) >= 2
    for time_, pos in zip(f2["time"], f2["positions"]):
        row = int(np.argmin(np.abs(t - time_)))
        assert t[row] == pytest.approx(time_)
        assert strip_order_parameter(pos.astype(np.float64), f2["species"], 12.0, 12) == pytest.approx(
            b["phi_t"][row, i2], abs=1e-9)
    # ... and the Fig. 3 density profile averages to N / L^2 = 1 (strips tile the box)
    prof = np.load(tmp_path / "profiles_ax1.npz")
    assert prof["density"].mean() == pytest.approx(1.0, rel=1e-12)
    for name in ("fig2_ax1.png", "fig3_ax1.png", "fig4_ax1.png", "fig5_ax1.png", "fig6_ax1.png", "onset_ax.png"):
        assert (tmp_path / name).stat().st_size > 1000
    again = tmp_path / "again"
    again.mkdir()
    load("make_figures").main([str(tmp_path), "--tag", "ax1", "--out", str(again)])
    assert (again / "fig4_ax1.png").stat().st_size > 1000


@pytest.mark.slow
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
    # the stored snapshots (the Fig. 2 frames) are the recorded states: their numpy Phi and drift
    # velocity are the series' values at the snapshot times (float32 positions and velocities)
    for k, ts in enumerate(d["snapshot_time"]):
        row = int(np.argmin(np.abs(d["time"] - ts)))
        assert d["time"][row] == pytest.approx(ts)
        for r in range(8):
            s_r = d["species"][r]
            assert strip_order_parameter(d["positions"][k, r].astype(np.float64), s_r, 12.0, 12) == pytest.approx(
                d["order_parameter"][row, r], abs=1e-6)  # series stored in float32; one particle
            # in another strip would change Phi by >~ 1 / (2 * 144) = 3e-3
            assert np.mean(s_r * d["velocities"][k, r, :, 0]) == pytest.approx(d["drift_velocity"][row, r],
                                                                               rel=1e-5, abs=1e-5)
    # the table's averages are those of the series over t >= average_from = 0.2 (3 samples), and the
    # Fig. 3 density profiles average to N / L^2 = 1
    late = d["time"] >= 0.2 - 1e-12
    for r, res in enumerate(results):
        assert res["order_parameter"] == pytest.approx(d["order_parameter"][late, r].mean(), rel=1e-6)  # float32 series
    np.testing.assert_allclose(an["density"].mean(axis=1), 1.0, rtol=1e-12)
    for name in ("movie_V0-5_ratio-0.5.mp4", "movie_V0-4_ratio-1.mp4"):
        assert (tmp_path / name).stat().st_size > 1000
    figs = tmp_path / "figs"
    figs.mkdir()
    load("make_long_figures").main([str(tmp_path), "--fig2-times", "0.1,0.4", "--out", str(figs)])
    for name in ("fig2", "fig3", "fig5", "fig6"):
        assert (figs / f"{name}_t10000.png").stat().st_size > 1000


@pytest.mark.slow
def test_pack_sweep_and_the_sweep_figures(tmp_path):
    """A tiny a_x sweep: packed (point files copied, series thinned), then the onset and series figures."""
    from warplane import cli
    from warplane.sweep import SweepConfig, load_results, load_series, run_sweep

    cfg = SweepConfig.from_dict({"params": {"L": 8.0, "init_steps": 100},
                                 "sweep": {"V0": [1.0, 3.0], "friction_ratio": [1.0], "ax": [1.0, 2.0], "n_seeds": 2},
                                 "run": {"name": "tiny_onset", "steps": 400, "thermo_every": 50}})
    out = tmp_path / "sweep"
    run_sweep(cfg, out, progress=False)
    pack = load("pack_sweep")
    packed = tmp_path / "packed"
    info = pack.pack([out], packed, every=0.1)                 # samples every 0.05: every second one kept
    assert info["points"] == 8 and (packed / "tiny_onset.toml").is_file()
    assert load_results(packed) == load_results(out)
    data = np.load(packed / "series.npz")
    for r in load_results(out):
        s = load_series(out, r["key"])
        for name in ("time", "order_parameter", "order_parameter_y", "drift_velocity"):
            np.testing.assert_array_equal(data[f"{r['key']}__{name}"], s[name][::2].astype(np.float32))
    with pytest.raises(ValueError, match="--every"):
        pack.pack([out], packed, every=0.0)
    assert cli.main(["phase-diagram", str(packed), "-q"]) == 0  # Fig. 4 from the packed folder

    figs = load("make_sweep_figures")
    table = figs.onset_table(load_results(packed))
    assert sorted(table) == [1.0, 2.0]
    for ax, row in table.items():
        rs = [r for r in load_results(out) if r["ax"] == ax]
        for v, frac in zip(row["V0"], row["flowing"]):
            labels = [r["phase"] for r in rs if r["V0"] == v]
            assert frac == np.mean([p in figs.FLOWING for p in labels]) and len(labels) == 2
    # the onset interpolates the fraction linearly to 1/2
    fake = [{"friction_ratio": 1.0, "L": 80.0, "ax": 1.0, "V0": v, "phase": p, "order_parameter": 0.5}
            for v, ps in ((2.0, ["no-flow"] * 3 + ["lane"]), (2.5, ["lane"] * 3 + ["jammed"])) for p in ps]
    assert figs.onset_table(fake)[1.0]["onset"] == pytest.approx(2.25)
    with pytest.raises(ValueError, match="one a_y/a_x"):
        figs.onset_table(fake + [dict(fake[0], friction_ratio=0.5)])
    for kind in ("onset", "series"):
        figs.main([kind, str(packed), "--output", str(tmp_path / f"{kind}.png")])
        assert (tmp_path / f"{kind}.png").stat().st_size > 10_000
