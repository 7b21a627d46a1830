"""The paper-reproduction scripts of media/reproduction run end to end (tiny CPU versions), so they
do not rot between GPU runs."""

import json
from pathlib import Path

import numpy as np
import pytest
from scripts import load_script

import warplane as wl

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
    return load_script(ROOT, name)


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
    stored = load("stored")
    by_key = lambda rows: sorted(rows, key=lambda r: r["key"])     # noqa: E731
    assert stored.load_points(packed) == by_key(load_results(out))      # one points.json, the point files' records
    assert not (packed / "points").exists() and (packed / "points.json").is_file()
    data = np.load(packed / "series.npz")
    for r in load_results(out):
        s = load_series(out, r["key"])
        for name in ("time", "order_parameter", "order_parameter_y", "drift_velocity"):
            np.testing.assert_array_equal(data[f"{r['key']}__{name}"], s[name][::2].astype(np.float32))
    with pytest.raises(ValueError, match="--every"):
        pack.pack([out], packed, every=0.0)
    # a later seed joins the packed folder without the first sweep's full series
    cfg2 = SweepConfig.from_dict({"params": {"L": 8.0, "init_steps": 100},
                                  "sweep": {"V0": [3.0], "friction_ratio": [1.0], "ax": [1.0], "seeds": [7]},
                                  "run": {"name": "tiny_onset_seed7", "steps": 400, "thermo_every": 50}})
    out2 = tmp_path / "sweep7"
    run_sweep(cfg2, out2, progress=False)
    before = dict(np.load(packed / "series.npz"))
    info = pack.pack([out2], packed, every=0.1, append=True)
    assert info["points"] == 9 and len(stored.load_points(packed)) == 9
    after = np.load(packed / "series.npz")
    for k, v in before.items():
        np.testing.assert_array_equal(after[k], v)              # the stored series untouched
    (r7,) = load_results(out2)
    np.testing.assert_array_equal(after[f"{r7['key']}__order_parameter"],
                                  load_series(out2, r7["key"])["order_parameter"][::2].astype(np.float32))
    with pytest.raises(ValueError, match="already in"):
        pack.pack([out2], packed, every=0.1, append=True)
    # a later seed of the same sweep (same run name, another config): both configs stay
    first_config = (packed / "tiny_onset.toml").read_bytes()
    cfg3 = SweepConfig.from_dict({"params": {"L": 8.0, "init_steps": 100},
                                  "sweep": {"V0": [3.0], "friction_ratio": [1.0], "ax": [1.0], "seeds": [8]},
                                  "run": {"name": "tiny_onset", "steps": 400, "thermo_every": 50}})
    out3 = tmp_path / "sweep8"
    run_sweep(cfg3, out3, progress=False)
    pack.pack([out3], packed, every=0.1, append=True)
    assert (packed / "tiny_onset.toml").read_bytes() == first_config
    assert (packed / "sweep8.toml").read_bytes() == (out3 / "sweep.toml").read_bytes()
    assert SweepConfig.load(packed / "sweep8.toml").seeds == (8,)
    with pytest.raises(ValueError, match="not a packed folder"):
        pack.pack([out2], tmp_path / "nothing", every=0.1, append=True)
    pack.pack([out], packed, every=0.1)                        # as before, for what follows
    assert len(stored.load_points(packed)) == 8
    unpacked = tmp_path / "unpacked"
    assert stored.unpack(packed, unpacked) == 8
    assert load_results(unpacked) == by_key(load_results(out))
    assert cli.main(["phase-diagram", str(unpacked), "-q"]) == 0  # Fig. 4 from the unpacked stored folder

    figs = load("make_sweep_figures")
    table = figs.onset_table(stored.load_points(packed))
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


def _fake_points(d, rows):
    """Point files (complete, as a sweep writes them; made-up results) of L = 80 runs to t = 10^4."""
    import warplane as wl
    from warplane.sweep import POINT_FORMAT, POINTS_DIR, StatePoint

    (d / POINTS_DIR).mkdir(parents=True)
    for V0, ratio, seed, phase, phi, prec in rows:
        params = wl.Params(L=80.0, V0=V0, friction_ratio=ratio)
        key = StatePoint(params, seed).key
        (d / POINTS_DIR / f"{key}.json").write_text(json.dumps(
            {"format": POINT_FORMAT, "key": key, "V0": V0, "friction_ratio": ratio, "ax": 1.0, "L": 80.0, "N": 6400,
             "seed": seed, "params": params.to_dict(), "steps": 10_000_000, "t_end": 10000.0, "average_from": 5000.0,
             "order_parameter": phi, "order_parameter_std": 0.01, "order_parameter_y": 0.1, "drift_velocity": 1.0,
             "drift_velocity_std": 0.1, "phase": phase, "precision": prec}))


def _complete_point(fields: dict) -> dict:
    """A made-up point file's fields completed to what a sweep writes (format, key from its values,
    N, params, steps to t = 10^4, averages); the given fields are kept as they are."""
    import warplane as wl
    from warplane.sweep import POINT_FORMAT, StatePoint

    ax = fields.get("ax", 1.0)
    params = wl.Params(L=fields["L"], V0=fields["V0"], friction_ratio=fields["friction_ratio"], ax=ax)
    point = StatePoint(params, fields["seed"], fields.get("seed_mode", "shared"))
    full = {"format": POINT_FORMAT, "key": point.key, "V0": fields["V0"], "friction_ratio": fields["friction_ratio"],
            "ax": ax, "L": fields["L"], "N": params.N, "seed": fields["seed"], **point.seed_fields(),
            "params": params.to_dict(), "steps": 10_000_000, "t_end": 10000.0, "average_from": 5000.0,
            "order_parameter": 0.5, "order_parameter_std": 0.01, "order_parameter_y": 0.1, "drift_velocity": 1.0,
            "drift_velocity_std": 0.1}
    return {**full, **fields}


def test_fig4_paper_style_from_a_tiny_results_dir(tmp_path, capsys):
    """Bins of the flowing seeds' Phi, non-flow symbols, jammed counts, duplicates counted once."""
    a, b = tmp_path / "a", tmp_path / "b"
    _fake_points(a, [(1.0, 0.0, 0, "no-flow", 0.09, "float32"), (1.0, 0.0, 1, "no-flow", 0.09, "float32"),
                     (4.0, 0.0, 0, "jammed", 0.15, "float32"), (4.0, 0.0, 1, "turbulence", 0.30, "float32"),
                     (4.0, 1.0, 0, "lane", 0.88, "float32"), (3.0, 0.0, 0, "jammed", 0.1, "float32")])
    _fake_points(b, [(4.0, 0.0, 0, "jammed", 0.15, "float32"),            # the same trajectory again: once
                     (4.0, 0.0, 2, "turbulence", 0.26, "float32")])
    c = tmp_path / "c"
    _fake_points(c, [(4.0, 0.0, 0, "turbulence", 0.34, "float64")])       # another precision: a run of its own
    fig4 = load("make_fig4_paper_style")
    out = tmp_path / "fig4.png"
    rows = fig4.main([str(a), str(b), str(c), "--output", str(out)])
    by = {(r["V0"], r["friction_ratio"]): r for r in rows}
    assert by[(4.0, 0.0)]["n"] == 4 and by[(4.0, 0.0)]["labels"] == {"jammed": 1, "turbulence": 3}
    assert by[(4.0, 0.0)]["phi_flowing"] == pytest.approx(0.30)
    assert fig4.paper_symbol(by[(4.0, 0.0)]) == ("bin1", 1)
    assert fig4.paper_symbol(by[(4.0, 1.0)]) == ("bin3", None)
    assert fig4.paper_symbol(by[(1.0, 0.0)]) == ("no-flow", None)
    assert fig4.paper_symbol(by[(3.0, 0.0)]) == ("jammed", None)
    # no seed flows: the majority's symbol, and k/n marked where some but not all seeds jammed
    assert fig4.paper_symbol({"labels": {"no-flow": 2, "jammed": 1}, "n": 3, "phi_flowing": None}) == ("no-flow", 1)
    assert fig4.paper_symbol({"labels": {"no-flow": 1, "jammed": 2}, "n": 3, "phi_flowing": None}) == ("jammed", 2)
    assert 10_000 < out.stat().st_size < 300_000
    assert "| 4 | 0 | 4 | jammed 1, turbulence-like 3 | 0.300 | Φ in 0.25-0.50, x (1 jammed) |" in capsys.readouterr().out
    with pytest.raises(ValueError, match="no stored points with a_x = 2"):
        fig4.main([str(a), "--ax", "2", "--output", str(out)])


def test_check_reproduction_claims_prints_the_corrected_numbers(capsys):
    load("check_reproduction_claims").main([])
    text = capsys.readouterr().out
    assert "'gas': 14" in text
    assert "interface peaks T_A = 1.780 (y = 25.5) and 1.649" in text
    assert "quiet (no drop) for >= 1000 over [(1451.0, 5173.0)]; last drop at t = 5390" in text
    assert "seed 1: stored flow_stopped_at = 931.0" in text
    assert "V0 = 3-6: all runs within 0.0091" in text
    assert "x_c / L = 0.206, 0.195, 0.189 at L = 80, 120, 160; x_c = 2.70 + 0.1723 L" in text
    assert "(4, 0): float32 seeds 4-15 stop 9/12, float64 seeds 0-3 2/4, Fisher p = 0.55" in text
    assert "324 distinct runs with V0 >= 3: 51 stop for good; 17 runs flow again after a stall" in text
    assert "seed 12 float32: 50-unit mean of u_d/V0 < 0.01 over 560-580, 790-870, 6920-end" in text
    assert "4: 0.878" in text and "20: 0.551" in text
    assert "(5, 0.2) Phi: 0.361 +- 0.002 (10 runs) against 0.374 +- 0.003 (2): z = 3.3" in text


def test_gas_criterion_runs_and_table(tmp_path, capsys):
    """run_gas_criterion.py (tiny CPU run) -> gas_criterion.py: point scalars, kappa, energy, figure."""
    run = load("run_gas_criterion")
    scratch = tmp_path / "scratch"
    run.main(["--out", str(scratch), "--points", "20,1", "--L", "8", "--t-end", "6", "--average-from", "2",
              "--frame-every", "1"])
    gas = load("gas_criterion")
    rows, long_rows = gas.main([str(scratch), "--long", "", "--out", str(tmp_path / "out"),
                                "--figure", str(tmp_path / "g.png")])
    assert long_rows == [] and len(rows) == 1
    r = rows[0]
    assert r["L"] == 8.0 and r["V0"] == 20.0 and r["average_from"] == 2.0
    k = r["coherence"]["2.0"]
    assert k["frames"] == 5 and -1.0 <= k["kappa"] <= 1.0 and k["null_error"] > 0 and k["block_error"] is None
    assert r["energy_work_rate"] > 0 and r["energy_energy_drift"] is not None
    d = r["demixing"]
    assert d["frames"] == 5 and -1.0 <= d["psi"] <= 1.0 and d["block_error"] is None
    assert d["psi"] == pytest.approx((d["same_fraction"] - d["random_fraction"]) / (1 - d["random_fraction"]))
    data = json.loads((tmp_path / "out" / "gas_criterion.json").read_text())
    assert data["runs"][0]["key"] == r["key"]
    assert (tmp_path / "g.png").stat().st_size > 10_000
    assert "| 8 | (20, 1) | 0 |" in capsys.readouterr().out
    # the velocity spectrum of the same frames, with the phase and kappa read from gas_criterion.json
    spec = load("gas_spectrum")
    srows = spec.main([str(scratch), "--out", str(tmp_path / "out"), "--figure", str(tmp_path / "s.png")])
    assert len(srows) == 1 and srows[0]["phase"] == r["phase"] and srows[0]["kappa"] == k["kappa"]
    z = np.load(next(scratch.glob("*.npz")))
    from warplane.analysis import velocity_spectrum
    ref = velocity_spectrum([wl.Snapshot(x, v, z["species"], 8.0) for x, v in
                             zip(z["frame_positions"], z["frame_velocities"])], wavelength_min=1.0)
    np.testing.assert_allclose(srows[0]["shell_spectrum"], ref.shell_spectrum, rtol=1e-4)
    assert srows[0]["box_mode_share"] == pytest.approx(ref.shell_spectrum[0] * ref.shell_modes[0] / 64)
    assert set(srows[0]["bands"]) == {"1-2", "2-4", "4-8", "8-16"}   # L = 8: no wavelength of 16-32 sigma
    stored = json.loads((tmp_path / "out" / "spectrum.json").read_text())
    assert stored["runs"][0]["bands"]["2-4"]["S"] == pytest.approx(ref.band(2.0, 4.0)[0])
    assert (tmp_path / "s.png").stat().st_size > 10_000
    assert "| 8 | (20, 1) | 2-6 (5) |" in capsys.readouterr().out


def test_gas_criterion_run_continues_from_its_checkpoint_bit_for_bit(tmp_path, capsys):
    """A run stopped at t = 2 (its checkpoint kept) and run again to t = 4 equals a run straight to
    t = 4: series and frames bit for bit; the stored checkpoint is not taken for a result."""
    run = load("run_gas_criterion")
    args = ["--points", "5,0.2", "--L", "8", "--average-from", "1", "--frame-every", "1"]
    run.main(["--out", str(tmp_path / "a"), "--t-end", "4"] + args)
    b = tmp_path / "b"
    run.main(["--out", str(b), "--t-end", "2", "--checkpoint-every", "1"] + args)
    (done,) = [p for p in b.glob("V0=*.npz") if not p.name.endswith(".ckpt.npz")]
    done.unlink()                                      # as if stopped: only the checkpoint is left
    run.main(["--out", str(b), "--t-end", "4", "--checkpoint-every", "1"] + args)
    assert "resumed at t = 2 (2 frames)" in capsys.readouterr().out
    with np.load(tmp_path / "a" / done.name) as za, np.load(done) as zb:
        for k in za.files:
            if k != "wall_seconds":
                assert np.array_equal(za[k], zb[k]), k
        assert len(zb["frame_time"]) == 4


def test_fig4_paper_style_tells_per_point_runs_apart_by_their_derived_seed(tmp_path):
    """A per_point sweep's seed 2 is another initial condition than a shared sweep's seed 2: both count."""
    from warplane.sweep import POINTS_DIR

    a, b = tmp_path / "a", tmp_path / "b"
    _fake_points(a, [(4.0, 0.0, 2, "turbulence", 0.30, "float32")])
    _fake_points(b, [(4.0, 0.0, 2, "jammed", 0.10, "float32")])
    f = next((b / POINTS_DIR).glob("*.json"))
    d = json.loads(f.read_text())
    f.write_text(json.dumps(_complete_point({k: d[k] for k in ("V0", "friction_ratio", "L", "seed", "phase",
                                                                "order_parameter")} | {"seed_mode": "per_point"})))
    rows = load("make_fig4_paper_style").collect([a, b])
    assert rows[0]["n"] == 2 and rows[0]["labels"] == {"turbulence": 1, "jammed": 1}


def test_diagram_by_phase_means_and_table(tmp_path, capsys):
    """Per-phase means and spreads over runs, computed by hand here; runs without the stored energy
    balance are skipped; the figure is written."""
    from warplane.sweep import POINT_FORMAT, POINTS_DIR

    d = tmp_path / "sweep"
    (d / POINTS_DIR).mkdir(parents=True)
    rows = [  # V0, ratio, seed, phase, W', Q_hk, Q_ex_x, Q_ex_y, kappa
        (4.0, 1.0, 0, "lane", 4.0, 1.0, 2.0, 1.0, 0.9), (4.0, 1.0, 1, "lane", 6.0, 2.0, 3.0, 1.0, 0.7),
        (15.0, 1.0, 0, "turbulence", 30.0, 3.0, 20.0, 7.0, 0.3), (1.0, 0.0, 0, "no-flow", 0.0, 0.0, 0.1, 0.1, 0.2)]
    for V0, ar, seed, phase, w, hk, ex, ey, kappa in rows:
        key = f"V0={V0!r}_ar={ar!r}_ax=1.0_L=80.0_seed={seed}"
        (d / POINTS_DIR / f"{key}.json").write_text(json.dumps(_complete_point(dict(
            format=POINT_FORMAT, key=key, V0=V0, friction_ratio=ar, ax=1.0, L=80.0, seed=seed, phase=phase,
            order_parameter=0.5, drift_velocity=w / V0, temperature_x=1.0, temperature_y=0.5, work_rate=w,
            housekeeping_rate=hk, excess_rate=ex + ey, excess_rate_x=ex, excess_rate_y=ey,
            excess_share_y=ey / (ex + ey), energy_drift=0.0, transverse_coherence=kappa,
            **({"species_demixing": 1.0 - kappa} if phase == "lane" else {})))))
    key = "V0=2.0_ar=1.0_ax=1.0_L=80.0_seed=0"   # an older point file: no energy balance stored
    (d / POINTS_DIR / f"{key}.json").write_text(json.dumps(_complete_point(dict(
        format=POINT_FORMAT, key=key, V0=2.0, friction_ratio=1.0, ax=1.0, L=80.0, seed=0, phase="lane",
        order_parameter=0.8, drift_velocity=1.0))))
    # an older point file with the window means only: its balance is derived (a_x = 2, a_y = 1, m = 1)
    key = "V0=5.0_ar=0.5_ax=2.0_L=80.0_seed=0"
    (d / POINTS_DIR / f"{key}.json").write_text(json.dumps(_complete_point(dict(
        format=POINT_FORMAT, key=key, V0=5.0, friction_ratio=0.5, ax=2.0, L=80.0, seed=0, phase="jammed",
        order_parameter=0.3, drift_velocity=0.5, drift_velocity_std=0.2, temperature_x=1.5, temperature_y=0.5,
        params=wl.Params(L=80.0, V0=5.0, friction_ratio=0.5, ax=2.0).to_dict()))))
    bp = load("diagram_by_phase")
    out = tmp_path / "bp.png"
    bp.main([str(d), "--json", str(tmp_path / "bp.json"), "--output", str(out), "--points-json",
             str(tmp_path / "runs.json")])
    per_run = {r["key"]: r for r in json.loads((tmp_path / "runs.json").read_text())}
    assert len(per_run) == 5 and per_run["V0=5.0_ar=0.5_ax=2.0_L=80.0_seed=0"]["energy_derived"] is True
    assert per_run["V0=15.0_ar=1.0_ax=1.0_L=80.0_seed=0"]["work_rate"] == 30.0
    stats = json.loads((tmp_path / "bp.json").read_text())
    assert list(stats) == ["no-flow", "lane", "turbulence", "jammed"]
    jam = {k: v[0] for k, v in stats["jammed"].items() if isinstance(v, list)}
    assert stats["jammed"]["energy_derived"] == 1 and stats["lane"]["energy_derived"] == 0
    assert jam["work_rate"] == pytest.approx(2.0 * 5.0 * 0.5)              # a_x V0 <u_d>
    assert jam["housekeeping_rate"] == pytest.approx(2.0 * (0.25 + 0.04))   # a_x (<u_d>^2 + std^2)
    assert jam["excess_rate_x"] == pytest.approx(2 * 2.0 * 1.5) and jam["excess_rate_y"] == pytest.approx(2 * 1.0 * 0.5)
    assert stats["lane"]["runs"] == 2 and stats["lane"]["points"] == 1
    assert stats["lane"]["work_rate"] == pytest.approx([5.0, np.std([4.0, 6.0], ddof=1)])
    assert stats["lane"]["transverse_coherence"] == pytest.approx([0.8, np.std([0.9, 0.7], ddof=1)])
    assert stats["turbulence"]["excess_share_y"] == pytest.approx([7.0 / 27.0, 0.0])
    assert stats["lane"]["species_demixing"] == pytest.approx([0.2, np.std([0.1, 0.3], ddof=1)])
    assert stats["turbulence"]["species_demixing"] is None          # not stored there
    text = capsys.readouterr().out
    assert "1 point files without the energy balance or the means it follows from skipped" in text
    assert "1 of 5 runs: energy balance derived" in text
    assert "| lane | 2 (1) | 5 ± 1.4 |" in text
    assert out.stat().st_size > 10_000


def test_movie_frames_and_movies_t10000(tmp_path, capsys):
    """The recorder's frames (quantised positions, float16 velocities, Phi every phi_every) and the
    movies made from them (1280 px, a Phi strip under the panels, CSV and last frame beside)."""
    frames = tmp_path / "frames"
    load("run_movie_frames").main(["--out", str(frames), "--device", "cpu", "--t-end", "1.0",
                                   "--frame-every", "0.5", "--phi-every", "0.25"])
    meta = json.loads((frames / "movie_frames.json").read_text())
    assert meta["frames"] == 3 and meta["points"]["fig5"]["friction_ratio"] == 0.5
    with np.load(frames / "fig2_pos.npz") as z:
        assert z["positions"].shape == (3, 6400, 2) and z["positions"].dtype == np.uint16
        assert np.array_equal(z["time"], [0.0, 0.5, 1.0])
        assert sorted(np.unique(z["species"])) == [-1, 1]
    with np.load(frames / "fig2_vel.npz") as z:
        assert z["velocities"].dtype == np.float16
        assert np.allclose(z["series_time"], [0.0, 0.25, 0.5, 0.75, 1.0])
        assert np.all((z["phi"] >= 0) & (z["phi"] <= 1))
    out = tmp_path / "media"
    out.mkdir()
    res = load("make_movies_t10000").main([str(frames), "--out", str(out), "--names", "fig2",
                                           "--series-every", "0.5", "--still-width", "320"])
    assert res[0]["frames"] == 3 and res[0]["width_px"] == 1280 and res[0]["megabytes"] <= 5.0
    # every second recorded frame, and always the last: frames 0, 1.0 of 0, 0.5, 1.0
    res2 = load("make_movies_t10000").main([str(frames), "--out", str(tmp_path), "--names", "fig2",
                                            "--frame-stride", "2", "--fps", "10"])
    assert res2[0]["frames"] == 2 and res2[0]["frame_every"] == 1.0 and res2[0]["fps"] == 10.0
    spread = res[0]["phi_window_seeds"]  # the stored arrest runs at (5, 0.2): 16 float32, 4 float64 seeds
    assert spread["float32"]["n"] == 16 and spread["float64"]["n"] == 4
    assert spread["float32"]["min"] <= spread["float32"]["mean"] <= spread["float32"]["max"]
    assert sum(spread["float32"]["phases"].values()) == 16
    assert (out / "fig2-L80-t10000.mp4").stat().st_size > 10_000
    rows = (out / "fig2-L80-t10000-phi.csv").read_text().splitlines()
    assert rows[0] == "time,order_parameter,order_parameter_y,drift_velocity"
    assert [r.split(",")[0] for r in rows[1:]] == ["0.000", "0.500", "1.000"]     # thinned to every 0.5
    import imageio.v3 as iio
    still = iio.imread(out / "fig2-L80-t10000-last.png")
    assert 300 <= still.shape[1] <= 320 and still.dtype == np.uint8


def test_movie_frames_resume_from_checkpoint_bit_for_bit(tmp_path):
    """One point, float64 on the CPU: a run stopped at its checkpoint (t = 0.5) and continued by the
    same command to t = 1 has the frames and series of the run made in one go, bit for bit; a
    checkpoint of another run is refused."""
    mod = load("run_movie_frames")
    args = ["--device", "cpu", "--frame-every", "0.25", "--phi-every", "0.25", "--points", "fig5",
            "--checkpoint-every", "0.5"]
    mod.main(["--out", str(tmp_path / "whole"), "--t-end", "1.0"] + args)
    mod.main(["--out", str(tmp_path / "legs"), "--t-end", "0.5"] + args)
    assert (tmp_path / "legs" / "movie.ckpt.npz").exists()
    mod.main(["--out", str(tmp_path / "legs"), "--t-end", "1.0"] + args)
    meta = json.loads((tmp_path / "legs" / "movie_frames.json").read_text())
    assert meta["resumed_at"] == pytest.approx(0.5) and meta["frames"] == 5
    assert meta["precision"] == "float64" and list(meta["points"]) == ["fig5"]
    for f in ("fig5_pos.npz", "fig5_vel.npz"):
        with np.load(tmp_path / "whole" / f) as a, np.load(tmp_path / "legs" / f) as b:
            assert sorted(a.files) == sorted(b.files)
            for k in a.files:
                assert np.array_equal(a[k], b[k]), (f, k)
    with pytest.raises(SystemExit, match="another run"):
        mod.main(["--out", str(tmp_path / "legs"), "--t-end", "1.0", "--device", "cpu", "--frame-every", "0.25",
                  "--points", "fig2", "--checkpoint-every", "0.5"])
    with pytest.raises(SystemExit, match="multiple of --frame-every"):
        mod.main(["--out", str(tmp_path / "x"), "--device", "cpu", "--frame-every", "0.25", "--checkpoint-every", "0.3"])


def test_excess_heat_by_state_groups_runs_and_takes_the_welch_difference(tmp_path, capsys):
    """Runs of one point with two flowing labels: per-label means and spreads, and the difference of
    the mean Q'_ex/N with its Welch standard error, computed by hand here."""
    from warplane.sweep import POINT_FORMAT, POINTS_DIR

    d = tmp_path / "sweep"
    (d / POINTS_DIR).mkdir(parents=True)
    qex = {"lane": [4.0, 4.2, 4.4], "turbulence": [5.0, 4.6]}
    seed = 0
    for phase, vals in qex.items():
        for q in vals:
            key = f"V0=5.0_ar=0.5_ax=1.0_L=80.0_seed={seed}"
            (d / POINTS_DIR / f"{key}.json").write_text(json.dumps(_complete_point(dict(
                format=POINT_FORMAT, key=key, V0=5.0, friction_ratio=0.5, ax=1.0, L=80.0, seed=seed, phase=phase,
                precision="float32", work_rate=10.0, housekeeping_rate=10.0 - q, excess_rate=q,
                excess_rate_x=0.9 * q, excess_rate_y=0.1 * q))))
            seed += 1
    eh = load("excess_heat_by_state")
    eh.main([str(d), "--json", str(tmp_path / "eh.json")])
    row = json.loads((tmp_path / "eh.json").read_text())["(5, 0.5) float32"]
    assert row["lane"]["runs"] == 3 and row["lane"]["excess_rate"] == pytest.approx([4.2, 0.2])
    se = np.sqrt(0.2 ** 2 / 3 + np.std([5.0, 4.6], ddof=1) ** 2 / 2)
    assert row["difference"]["excess_rate"] == pytest.approx(4.2 - 4.8)
    assert row["difference"]["error"] == pytest.approx(se)
    assert "lane - turbulence = -0.600" in capsys.readouterr().out


def test_stored_sweep_configs_load_and_the_diagram_seeds_differ_only_in_their_seed():
    """Every configuration under media/reproduction/sweeps/ loads; the per-point diagram's seed-3 sweep,
    whose results join the stored seed 2, and the gas sweep, which extends it to V0 = 20, differ from
    the seed-2 sweep only where they must (seeds; V0; execution keys such as checkpoint_every)."""
    from warplane.sweep import SweepConfig
    configs = {p.stem: SweepConfig.load(p) for p in sorted((ROOT / "sweeps").glob("*.toml"))}
    assert len(configs) >= 19 and all(len(c.points()) > 0 for c in configs.values())
    pp = configs["diagram_pp_t10000"]
    assert configs["diagram_pp_t10000_seed3"].differences(pp) == ["[sweep] seeds: [3] -> [2]"]
    gas = configs["diagram_gas_t10000"].differences(pp)
    assert {d.split(":")[0] for d in gas} == {"[sweep] V0", "[sweep] seeds"} and len(gas) == 2, gas
    assert pp.seed_mode == "per_point" and configs["diagram_gas_t10000"].seed_mode == "per_point"


def test_gas_psi_line_selects_the_lines_and_fits_psi_against_L(tmp_path, capsys):
    """gas_psi_line.py: the a_y/a_x = 0, 0.1 points at L = 80, the V0 = 20 points of every L and the gas
    sweep's rows at t = 10^4, from sweep point files and gas_criterion.json runs; the line psi(L) fitted by
    hand here, jammed runs left out."""
    from warplane.sweep import POINT_FORMAT, POINTS_DIR

    res = tmp_path / "results"

    def point(directory, V0, ar, L, seed, phase, psi):
        d = res / directory / POINTS_DIR
        d.mkdir(parents=True, exist_ok=True)
        key = f"V0={V0!r}_ar={ar!r}_ax=1.0_L={L!r}_seed={seed}"
        (d / f"{key}.json").write_text(json.dumps(_complete_point(dict(
            format=POINT_FORMAT, key=key, V0=V0, friction_ratio=ar, L=L, seed=seed, phase=phase,
            average_from=5000.0, t_end=10000.0, species_demixing=psi, species_demixing_error=0.01))))

    point("diagram_pp_t10000", 10.0, 0.0, 80.0, 2, "turbulence", 0.2)
    point("diagram_pp_t10000", 4.0, 0.1, 80.0, 2, "jammed", 0.6)
    point("diagram_pp_t10000", 4.0, 0.5, 80.0, 2, "turbulence", 0.5)      # another ratio: not drawn
    point("diagram_gas_t10000", 20.0, 0.0, 80.0, 0, "turbulence", 0.07)
    runs = [dict(L=L, V0=20.0, friction_ratio=0.0, seed=0, phase=ph, average_from=1000.0, t_end=2000.0,
                 demixing=dict(psi=psi, block_error=0.002))
            for L, ph, psi in ((20.0, "turbulence", 0.05), (40.0, "turbulence", 0.06), (160.0, "jammed", 0.5))]
    runs.append(dict(L=80.0, V0=15.0, friction_ratio=0.1, seed=0, phase="turbulence", average_from=1000.0,
                     t_end=2000.0, demixing=dict(psi=0.13, block_error=0.004)))
    runs.append(dict(L=80.0, V0=15.0, friction_ratio=0.5, seed=19, phase="turbulence", average_from=5000.0,
                     t_end=10000.0, demixing=dict(psi=0.3, block_error=0.004)))    # a row point at t = 10^4
    (res / "gas_criterion" / "some_runs").mkdir(parents=True)
    (res / "gas_criterion" / "some_runs" / "gas_criterion.json").write_text(json.dumps({"runs": runs}))
    out = tmp_path / "psi.png"
    load("gas_psi_line").main(["--results", str(res), "--output", str(out)])
    data = json.loads((res / "gas_criterion" / "gas_psi_line.json").read_text())
    assert sorted((p["V0"], p["ratio"]) for p in data["line_L80"]) == [(4.0, 0.1), (10.0, 0.0), (15.0, 0.1), (20.0, 0.0)]
    assert sorted(p["L"] for p in data["box_V20"]) == [20.0, 40.0, 80.0, 160.0]
    fit = data["fits_psi_against_L"]["0.0"]
    slope, icpt = np.polyfit([20.0, 40.0, 80.0], [0.05, 0.06, 0.07], 1)   # the jammed L = 160 run left out
    assert fit["runs"] == 3 and fit["slope"] == pytest.approx(slope) and fit["intercept"] == pytest.approx(icpt)
    assert fit["L_at_threshold"] == pytest.approx((0.1 - icpt) / slope)
    assert "0.1" not in data["fits_psi_against_L"]      # (20, 0.1): no runs
    # the rows V0 = 12.5, 15, 20 take the 5000-10^4 windows only: not (15, 0.1) over 1000-2000, not V0 = 10
    assert sorted((p["V0"], p["ratio"], p["source"][:3]) for p in data["rows_L80_t10000"]) == [
        (15.0, 0.5, "CPU"), (20.0, 0.0, "GPU")]
    assert "CPU float64 (some_runs)" in capsys.readouterr().out
    assert out.stat().st_size > 10_000


def test_seed_agreement_counts_labels_pairs_and_jams():
    """seed_agreement.summarise on hand-made labels: counts by hand, Fisher p from the hypergeometric sum."""
    import math
    sa = load("seed_agreement")
    pts = [(1.0, 0.0), (2.0, 0.0), (3.0, 0.0), (4.0, 0.0)]
    lab = {0: ["no-flow", "lane", "jammed", "turbulence"],
           1: ["no-flow", "lane", "jammed", "jammed"],
           2: ["no-flow", "jammed", "turbulence", "lane"]}
    by_seed = {s: {p: (l, 10.0 if l == "jammed" else None) for p, l in zip(pts, ls)} for s, ls in lab.items()}
    by_seed[2][(5.0, 0.0)] = ("lane", None)                  # a point only one seed has is left out
    out = sa.summarise(by_seed)
    assert out["points"] == 4 and out["all_seeds_agree"] == 1
    assert {k: v["same"] for k, v in out["pairs"].items()} == {"0-1": 3, "0-2": 1, "1-2": 1}
    assert out["pairs"]["0-2"]["differ_at"] == [[2.0, 0.0], [3.0, 0.0], [4.0, 0.0]]
    assert out["seeds"][1]["labels"] == {"no-flow": 1, "lane": 1, "jammed": 2}
    assert [j["V0"] for j in out["seeds"][1]["jammed"]] == [3.0, 4.0]
    # [[1, 3], [3, 1]]: tables with a = 0..4 have probabilities 1, 16, 36, 16, 1 (/ 70); as likely or less
    # than a = 1: a = 0, 1, 3, 4 -> 34/70
    assert out["pairs"]["0-2"]["fisher_p_vs_reference"] == pytest.approx(34 / 70)
    assert math.isclose(out["pairs"]["1-2"]["fisher_p_vs_reference"], 34 / 70)
    # seed 2: 1 jam in 4 against seeds 0, 1's 3 in 8; both others together = seed 2 alone here
    p = sum(math.comb(4, x) * math.comb(8, 4 - x) for x in range(5)
            if math.comb(4, x) * math.comb(8, 4 - x) <= math.comb(4, 1) * math.comb(8, 3)) / math.comb(12, 4)
    assert out["seeds"][2]["fisher_p_jams_vs_reference"] == pytest.approx(p)
    assert out["jams_others_vs_reference"]["jammed"] == 1 and out["jams_others_vs_reference"]["reference_jammed"] == 3
    assert "fisher_p_jams_vs_reference" not in out["seeds"][0]
    assert "all seeds give the same label at 1 of 4 points" in sa.table(out)


def test_the_by_phase_table_in_the_docs_is_the_stored_one():
    """docs/reproduction.md's energy table is diagram_by_phase.table(doc=True) of the stored JSON, number for number."""
    dbp = load("diagram_by_phase")
    assert dbp._num(2.1e-10, 2) == "2.1·10⁻¹⁰" and dbp._num(-3.76e-7, 3) == "−3.76·10⁻⁷"
    assert dbp._num(0.772, 3) == "0.772" and dbp._num(28.299, 3) == "28.3" and dbp._num(0.0, 2) == "0"
    root = Path(__file__).resolve().parents[1]
    stats = json.loads((root / "media/reproduction/results/diagram_by_phase.json").read_text())
    doc = (root / "docs/reproduction.md").read_text()
    table = doc.split("<!-- by-phase table -->\n", 1)[1].split("<!-- /by-phase table -->", 1)[0].strip()
    assert table == dbp.table(stats, doc=True)


def test_gpu_runner_collect_waits_for_and_packs_the_sweeps_start_ran(tmp_path):
    """run_gpu_sweeps.sh: `collect` without NAMES takes the sweeps `start` ran in OUTDIR (it once
    waited out its time for the default sweep while the started one had finished).  The sweep itself
    is a stand-in python3 that fails at once, so nothing runs on any device."""
    import os
    import subprocess

    fake = tmp_path / "bin" / "python3"
    fake.parent.mkdir()
    fake.write_text("#!/bin/sh\necho 'stand-in sweep' >&2\nexit 3\n")
    fake.chmod(0o755)
    out = tmp_path / "o"
    env = dict(os.environ, PATH=f"{fake.parent}:{os.environ['PATH']}", NAMES="diagram_pp_t10000_seed3")
    script = str(ROOT / "run_gpu_sweeps.sh")
    subprocess.run(["bash", script, "start", str(out)], env=env, cwd=ROOT.parents[1], check=True,
                   capture_output=True, timeout=60)
    del env["NAMES"]
    env["OUT"] = str(tmp_path)
    r = subprocess.run(["bash", script, "collect", str(out), "30"], env=env, cwd=ROOT.parents[1],
                       capture_output=True, text=True, timeout=90)
    assert "diagram_pp_t10000_seed3: 0 point files; rc 3" in r.stdout, r.stdout + r.stderr
    assert "diagram_gas_t10000" not in r.stdout


def test_stalls_finds_restarts_and_the_permanent_stop():
    """stalls.stalls on a hand-made u_d(t): flow, a stall of 100 time units, flow, a stop for good; the
    last stall starts where warplane.analysis.flow_stop_time puts the stop."""
    from warplane.analysis import flow_stop_time

    st = load("stalls")
    t = np.arange(0.0, 1001.0, 10.0)
    ud = np.where((t >= 300) & (t < 400), 0.0, 2.0)
    ud = np.where(t >= 700, 0.0, ud)
    out = st.stalls(t, ud, V0=4.0)
    assert len(out) == 2 and out[1][1] is None
    a, b = out[0]
    assert 300 <= a <= 350 and 400 <= b <= 450            # the 50-unit mean lags the stall
    assert out[1][0] == flow_stop_time(t, ud, 4.0)
    assert st.stalls(t, np.zeros_like(t), 4.0) == []        # never flowed: no stall


def test_arrest_size_intervals_lag_test_and_hazard_fits_against_references():
    """arrest_size.py's statistics on hand-made inputs: the exact Poisson interval against its tabulated
    values (Garwood: k = 0 -> [0, 3.689], k = 5 -> [1.623, 11.668]), the Wilson interval against its
    formula, the lag test against the closed-form exponential likelihoods, and the Poisson fits of the
    stop hazard against L recovering the exponent and the length of counts drawn exactly from each law."""
    a = load("arrest_size")
    assert a.poisson_interval(0) == pytest.approx([0.0, 3.6889], abs=2e-4)
    assert a.poisson_interval(5) == pytest.approx([1.6235, 11.6683], abs=2e-4)
    lo, hi = a.wilson(3, 10)
    assert (lo, hi) == pytest.approx((0.1078, 0.6032), abs=2e-4)
    assert a.chi2_1_sf(3.841) == pytest.approx(0.05, abs=2e-4)
    # lag test: stops at 100 + {200, 300, 400}, one run censored at t_end = 1100
    r = a.lag_test([300.0, 400.0, 500.0], 1, 1100.0)
    T0 = 200 + 300 + 400 + 1000
    T1 = 0 + 100 + 200 + 800
    ll0 = 3 * np.log(3 / T0) - 3
    ll1 = 3 * np.log(3 / T1) - 3
    assert r["lag"] == 200 and r["rate_no_lag"] == pytest.approx(3 / T0)
    assert r["lr_statistic"] == pytest.approx(2 * (ll1 - ll0))
    assert a.lag_test([500.0], 3, 1100.0) is None                  # one stop: no test
    # the hazard fits: counts exactly lambda(L) T with T = 1e6 (large: the ML sits at the truth)
    L = np.array([40.0, 56.0, 80.0, 113.0, 160.0])
    T = 1e6
    power = [dict(L=x, stopped_for_good=float(2e-4 * (x / 80) ** -1.5 * T), flowing_time=T) for x in L]
    f = a.fit_rate_vs_L(power)
    assert f["power_law"]["alpha"] == pytest.approx(1.5, abs=0.01) and f["preferred"] == "power_law"
    assert f["power_law"]["A_at_L80"] == pytest.approx(2e-4, rel=1e-3)
    expo = [dict(L=x, stopped_for_good=float(2e-4 * np.exp(-(x - 80) / 40) * T), flowing_time=T) for x in L]
    g = a.fit_rate_vs_L(expo)
    assert g["exponential"]["length"] == pytest.approx(40.0, rel=0.01) and g["preferred"] == "exponential"


def test_stored_arrest_size_results_print_the_reports_numbers(tmp_path, capsys):
    """arrest_size.py on the stored runs (this checks the stored files, not the engine): the numbers the
    report's section "Arrest and the box" quotes."""
    out = load("arrest_size").main(["--json", str(tmp_path / "a.json"), "--figure", ""])
    text = capsys.readouterr().out
    assert "L = 40: 13/16 stop for good (0.57-0.93)" in text
    assert "L = 56: 15/16 stop for good (0.72-0.99)" in text
    by = {r["L"]: r for r in out["points"]["4,0"]["by_L"]}
    assert by[80.0]["stopped_for_good"] == 11 and by[160.0]["stopped_for_good"] == 0
    assert out["points"]["4,0"]["fit"]["power_law"]["alpha"] == pytest.approx(1.77, abs=0.01)
    assert out["L40_t2000"]["4,1"]["stopped_for_good"] == 0 and out["L40_t2000"]["4,1"]["runs"] == 32


@pytest.mark.slow
def test_run_large_box_continues_from_its_checkpoint_bit_for_bit(tmp_path, capsys):
    """run_large_box.py at a tiny size on the CPU: stopped by its wall limit after the first checkpoint and
    run again, it ends where one uninterrupted run does (series, C_yy zeros, spectrum); the averages are
    those of the stored series, and the spectrum's box-mode share is its first shell's share of <v_y^2>."""
    big = load("run_large_box")
    common = ["--device", "cpu", "--L", "12", "--points", "4,0", "--seeds", "2", "--t-end", "40",
              "--frame-every", "4", "--spectrum-every", "8", "--checkpoint-every", "10", "--wavelength-min", "3",
              "--precision", "float64"]
    whole = big.main(common + ["--out", str(tmp_path / "a")])
    assert big.main(common + ["--out", str(tmp_path / "b"), "--wall-limit", "0"]) is None   # stopped at t = 10
    again = big.main(common + ["--out", str(tmp_path / "b")])
    assert "continuing from t = 10" in capsys.readouterr().out
    drop = ("batch_wall_seconds",)
    assert json.dumps([{k: v for k, v in r.items() if k not in drop} for r in whole]) == \
        json.dumps([{k: v for k, v in r.items() if k not in drop} for r in again])   # NaNs compare as text
    za, zb = np.load(tmp_path / "a" / "series.npz"), np.load(tmp_path / "b" / "series.npz")
    assert za.files == zb.files and all(np.array_equal(za[k], zb[k]) for k in za.files)
    r = whole[0]
    t, ud = za[f"{r['key']}__time"], za[f"{r['key']}__drift_velocity"]
    assert r["frames"] == 3 and r["cyy_frames"] == 6 and r["drift_velocity"] == pytest.approx(ud[t >= 20].mean(), rel=1e-6)
    assert r["box_mode_share"] == pytest.approx(r["shell_spectrum"][0] * r["shell_modes"][0] / r["N"])
    # a stored sweep folder: stored.load_points reads it, as box_size.py does
    stored = load("stored")
    assert [p["key"] for p in stored.load_points(tmp_path / "a")] == sorted(p["key"] for p in whole)


def test_gpu_runner_start_puts_a_sweeps_stored_points_in_its_directory(tmp_path):
    """run_gpu_sweeps.sh start for a box-size arrest sweep with stored points: they are unpacked into the
    new sweep directory (sweep.toml, one point file each), which the sweep then continues: the same
    sweep (prepare_directory accepts it) with those points done.  The sweep run itself is a stand-in
    that fails at once (python3 -m ...), so nothing runs on any device."""
    import os
    import subprocess
    import sys

    from warplane import sweep
    from warplane.sweep import SweepConfig, load_results

    fake = tmp_path / "bin" / "python3"
    fake.parent.mkdir()
    fake.write_text(f'#!/bin/sh\nif [ "$1" = "-m" ]; then exit 3; fi\nexec {sys.executable} "$@"\n')
    fake.chmod(0o755)
    out = tmp_path / "o"
    name = "arrest_size_V4_t10000"
    env = dict(os.environ, PATH=f"{fake.parent}:{os.environ['PATH']}", NAMES=name)
    subprocess.run(["bash", str(ROOT / "run_gpu_sweeps.sh"), "start", str(out)], env=env, cwd=ROOT.parents[1],
                   check=True, capture_output=True, timeout=120)
    d = out / name
    assert (d / "sweep.toml").is_file() and not (d / "series.npz").exists()
    assert len(list((d / "points").glob("*.json"))) == 32
    sweep.prepare_directory(SweepConfig.load(ROOT / "sweeps" / f"{name}.toml"), d)   # the same sweep
    assert {r["L"] for r in load_results(d)} == {40.0, 56.0}


def test_checkpoint_summary_reads_a_batch_checkpoint_against_its_own_series(tmp_path):
    """checkpoint_summary.py on a batch checkpoint written by the sweep runner (two replicas, frames of
    psi and C_yy taken): the window means are numpy's over the stored rows (T_x without the drift's
    kinetic energy, as the point files), psi is the demixing accumulator's, its frames are the frames."""
    from warplane.analysis import SpeciesDemixing, TransverseCoherence, VelocityCorrelation
    from warplane.sweep import runner

    p = wl.Params(L=12.0, V0=4.0, friction_ratio=0.5, init_steps=50)
    ens = wl.Ensemble([p, p.replace(V0=5.0)], seeds=[0, 1], precision="float64")
    rows, corrs = [ens.thermo()], [VelocityCorrelation(cell_size=2.0) for _ in range(2)]
    cohs, dmxs = [TransverseCoherence(cell_size=2.0) for _ in range(2)], [SpeciesDemixing() for _ in range(2)]
    for k in range(6):
        ens.run(50)
        rows.append(ens.thermo())
        if k >= 2:
            for c, h, d, snap in zip(corrs, cohs, dmxs, ens.snapshots()):
                c.accumulate(snap), h.accumulate(snap), d.accumulate(snap)
    settings = {"keys": ["a", "b"], "steps": 1000, "thermo_every": 50, "average_from": 0.15, "correlation_every": 50,
                "demixing_every": 50}
    ck = tmp_path / "a+2.npz"
    runner._save_batch(ck, ens, settings, rows, corrs, cohs, dmxs)
    out = load("checkpoint_summary").main([str(ck), "--json", str(tmp_path / "s.json")])
    t = np.array([r["time"] for r in rows])
    w = t >= 0.15 - 1e-9
    for i, r in enumerate(out["runs"]):
        ud = np.array([row["drift_velocity"][i] for row in rows])[w]
        kx = np.array([row["kinetic_energy_x"][i] for row in rows])[w]
        phi = np.array([row["order_parameter"][i] for row in rows])[w]
        assert r["t_reached"] == pytest.approx(0.3) and r["samples"] == int(w.sum())
        assert r["order_parameter"] == pytest.approx(phi.mean()) and r["drift_over_V0"] == pytest.approx(ud.mean() / r["V0"])
        assert r["temperature_x"] == pytest.approx(np.mean((kx - 0.5 * ens.N * ud ** 2) / ens.N))
        assert r["psi"] == pytest.approx(dmxs[i].as_fields()["species_demixing"])
        assert r["psi_frames"] == pytest.approx(dmxs[i].frame_values) and len(r["psi_frames"]) == 4
    assert json.loads((tmp_path / "s.json").read_text())["runs"][1]["V0"] == 5.0
