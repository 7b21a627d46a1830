"""The live explorer's model (warplane.live.Explorer) and its widgets, without a browser: a knob reaches the
engine at the next chunk and is logged, pause stops stepping, reset restores the initial state bit for
bit, a checkpoint loads and continues, refused values, a blow-up leaves the last good state."""

from __future__ import annotations

import time

import numpy as np
import pytest

import warplane as wl
from warplane.io import load_checkpoint, read_checkpoint
from warplane.live import KNOB_RANGES, KNOBS, Drawing, Explorer, encode_image

P = wl.Params(L=16, V0=4.0, ax=5.0, friction_ratio=1.0)   # N = 256, flowing within t ~ 50 (notebooks/README.md)
SPF = 40


def fresh(seed=0):
    return wl.Simulation(P, seed=seed)


def same_state(a: dict, b: dict) -> bool:
    return all(np.array_equal(a[k], b[k]) for k in ("x", "vh", "image", "species")) and a["step"] == b["step"] \
        and a["params"] == b["params"]


def test_a_change_reaches_the_engine_at_the_next_chunk_and_is_logged_with_its_step():
    ex = Explorer(fresh(), steps_per_frame=SPF)
    ex.advance(2)
    assert ex.set_params(friction_ratio=0.2).friction_ratio == 0.2
    assert ex.sim.engine.params[0].friction_ratio == 1.0 and ex.pending == {"friction_ratio": 0.2}
    assert ex.log == []
    ex.advance(1)
    assert ex.sim.engine.params[0].friction_ratio == 0.2 and ex.params.ay == pytest.approx(0.2 * P.ax)
    assert ex.pending == {}
    assert ex.log == [{"event": "params", "step": 2 * SPF, "time": pytest.approx(2 * SPF * P.dt),
                       "changes": {"friction_ratio": [1.0, 0.2]}}]
    assert ex.step == 3 * SPF
    # the same as switching the engine by hand at that step, bit for bit
    ref = fresh()
    ref.run(2 * SPF)
    ref.engine.switch_params([P.replace(friction_ratio=0.2)])
    ref.run(SPF)
    assert same_state(ex.sim.state_dict(), ref.state_dict())


def test_changes_set_between_chunks_merge_and_a_change_back_is_no_change():
    ex = Explorer(fresh(), steps_per_frame=SPF)
    ex.set_params(V0=5.0)
    ex.set_params(ax=2.0, V0=4.0)                  # V0 back to the running value: nothing to change
    assert ex.pending == {"ax": 2.0}
    ex.advance(1)
    assert (ex.params.V0, ex.params.ax) == (4.0, 2.0)
    assert ex.log[-1]["changes"] == {"ax": [5.0, 2.0]}


@pytest.mark.parametrize("key", sorted(KNOBS))
def test_slider_ranges_are_values_params_accepts(key):
    lo, hi, step = KNOB_RANGES[key]
    assert 0 < step < hi - lo
    P.replace(**{key: lo})
    P.replace(**{key: hi})
    with pytest.raises(ValueError, match=key):
        P.replace(**{key: lo - 1e-9})              # the slider's low is Params' bound


def test_a_refused_value_names_the_parameter_and_changes_nothing():
    ex = Explorer(fresh(), steps_per_frame=SPF)
    with pytest.raises(ValueError, match=r"parameter 'V0' must be .*>= 0"):
        ex.set_params(V0=-1.0)
    with pytest.raises(ValueError, match="friction_ratio"):
        ex.set_params(friction_ratio=float("nan"))
    with pytest.raises(ValueError, match=r"changes only \['V0', 'ax', 'friction_ratio'\].*'dt'"):
        ex.set_params(dt=0.002)
    assert ex.pending == {}
    ex.advance(1)
    assert ex.params == P and ex.log == []
    with pytest.raises(ValueError, match="steps_per_frame"):
        ex.steps_per_frame = 0
    with pytest.raises(ValueError, match="Simulation"):
        Explorer(wl.Ensemble([P, P], seeds=[0, 1]))


def _wait(cond, timeout=60.0):
    end = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > end:
            raise AssertionError("timed out")
        time.sleep(0.01)


def test_play_steps_in_the_background_and_pause_stops_it():
    ex = Explorer(fresh(), steps_per_frame=SPF)
    seen = []
    ex.add_listener(lambda e: seen.append(e.step))
    ex.play()
    try:
        _wait(lambda: ex.step >= 3 * SPF)
        assert ex.playing
        with pytest.raises(RuntimeError, match="pause"):
            ex.advance(1)
        ex.set_params(V0=3.0)                      # from another thread, taken at the next chunk
        _wait(lambda: ex.params.V0 == 3.0)
    finally:
        ex.pause()
    assert not ex.playing
    stopped = ex.step
    assert stopped % SPF == 0 and seen[-1] == stopped
    time.sleep(0.3)
    assert ex.step == stopped and seen[-1] == stopped
    assert ex.log[-1]["event"] == "params" and ex.log[-1]["step"] % SPF == 0
    ex.advance(1)                                   # stepping by hand again once paused
    assert ex.step == stopped + SPF


def test_a_knob_does_not_wait_for_the_chunk_under_way():
    ex = Explorer(fresh(), steps_per_frame=20_000)          # a chunk of ~1 s or more on a CPU core
    started = []
    ex.add_listener(lambda e: started.append(e.step))
    ex.play()
    try:
        _wait(lambda: started)                              # the second chunk is under way now
        t0 = time.perf_counter()
        ex.set_params(V0=3.0)
        took = time.perf_counter() - t0
        assert 20_000 <= ex.sim.step < 40_000 and ex.pending == {"V0": 3.0}
    finally:
        ex.pause()                                          # after the chunk under way
    assert took < 0.1, f"set_params waited {took:.3f} s"
    assert ex.step == 40_000 and ex.params.V0 == 4.0 and ex.pending == {"V0": 3.0}
    ex.steps_per_frame = 10
    ex.advance(1)
    assert ex.log[-1]["step"] == 40_000 and ex.params.V0 == 3.0


def test_reset_restores_the_initial_state_and_parameters_bit_for_bit():
    sim = fresh()
    start = sim.state_dict()
    ex = Explorer(sim, steps_per_frame=SPF)
    ex.advance(2)
    ex.set_params(V0=5.0, friction_ratio=0.2)
    ex.advance(2)
    ex.set_params(ax=1.0)                           # pending at the reset: dropped
    ex.reset()
    assert same_state(ex.sim.state_dict(), start) and ex.params == P and ex.pending == {}
    assert ex.step == 0 and len(ex.series()["time"]) == 1 and ex.log[-1] == {"event": "reset", "step": 4 * SPF}
    assert ex.sim is sim                            # the object the explorer was given keeps running
    ex.advance(3)
    ref = fresh()
    ref.run(3 * SPF)
    assert same_state(ex.sim.state_dict(), ref.state_dict())


def test_save_writes_a_checkpoint_that_loads_and_continues_bit_for_bit(tmp_path):
    ex = Explorer(fresh(), steps_per_frame=SPF)
    ex.advance(1)
    ex.set_params(friction_ratio=0.5)
    ex.advance(1)
    path = ex.save_checkpoint(tmp_path / "live.npz")
    back = load_checkpoint(path)
    assert back.step == 2 * SPF and back.params == P.replace(friction_ratio=0.5)
    _, extra = read_checkpoint(path)
    assert extra["explorer_log"] == [{"event": "params", "step": SPF, "time": SPF * P.dt,
                                      "changes": {"friction_ratio": [1.0, 0.5]}}]
    ex.advance(2)
    back.run(2 * SPF)
    assert same_state(back.state_dict(), ex.sim.state_dict())


def test_a_blow_up_is_undone_back_to_the_last_good_state_and_shown():
    ex = Explorer(fresh(), steps_per_frame=500)
    ex.advance(1)
    good = ex.sim.state_dict()
    ex.set_params(V0=400.0)                         # accepted by Params; the drive outruns dt mid-chunk
    assert ex.advance(1) == 0
    assert "went bad at step" in ex.error and "last good state (step 500" in ex.error
    bad_step = int(ex.error.split("went bad at step ")[1].split()[0])
    assert 500 < bad_step < 1000                    # it went bad inside the chunk ...
    assert same_state(ex.sim.state_dict(), good)    # ... and the chunk was undone, the old V0 back
    assert ex.params.V0 == 4.0 and not ex.playing and ex.pending == {}
    assert ex.log[-1]["event"] == "undone" and ex.log[-1]["changes"] == {"V0": [4.0, 400.0]}
    ex.advance(1)                                   # it goes on from there
    assert ex.error is None and ex.step == 1000


def test_a_blow_up_while_playing_stops_the_thread_not_the_caller():
    ex = Explorer(fresh(), steps_per_frame=500)
    ex.set_params(V0=1e6)
    ex.play()
    _wait(lambda: not ex.playing)
    ex.pause()
    assert ex.error and ex.step == 0 and ex.params.V0 == 4.0


def test_write_movie_from_the_last_frames(tmp_path):
    ex = Explorer(fresh(), steps_per_frame=SPF, movie_frames=3)
    with pytest.raises(ValueError, match="no frames"):
        ex.write_movie(tmp_path / "none.mp4")
    ex.advance(2)
    ex.set_params(V0=2.0)
    ex.advance(3)
    assert [s.step for s in ex.movie_snapshots] == [3 * SPF, 4 * SPF, 5 * SPF]
    out = ex.write_movie(tmp_path / "last.gif", width_px=256)
    assert out.is_file() and out.stat().st_size > 1000
    import imageio.v3 as iio

    assert len(iio.imread(out, index=None)) == 3


def test_series_and_drawing():
    ex = Explorer(fresh(), steps_per_frame=SPF)
    ex.advance(3)
    s = ex.series()
    assert list(s["step"]) == [0, SPF, 2 * SPF, 3 * SPF]
    assert s["order_parameter"][-1] == pytest.approx(ex.sim.order_parameter())
    assert s["drift_velocity"][-1] == pytest.approx(ex.sim.thermo()["drift_velocity"])
    d = Drawing(width_px=512)
    frame = d.frame(ex.sim.snapshot(), ex.params)
    strips = d.strips(s["time"], s["order_parameter"], s["drift_velocity"], V0=P.V0)
    assert frame.shape[1] == strips.shape[1] == 512 and frame.dtype == strips.dtype == np.uint8
    again = d.strips(s["time"], s["order_parameter"], s["drift_velocity"], V0=P.V0)
    assert np.array_equal(strips, again)            # a blitted frame is the fully drawn one
    assert encode_image(frame)[:2] == b"\xff\xd8" and encode_image(frame, "png")[:4] == b"\x89PNG"
    with pytest.raises(ValueError, match="one length"):
        d.strips([0, 1], [0.5], [0.1, 0.2])


def test_the_pictures_take_the_snapshot_the_chunk_kept_while_it_is_current():
    ex = Explorer(fresh(), steps_per_frame=SPF)
    first = ex.snapshot()
    assert first.step == 0 and np.array_equal(first.positions, ex.sim.snapshot().positions)
    ex.advance(2)
    assert ex.snapshot() is ex.movie_snapshots[-1] and ex.snapshot().step == 2 * SPF
    ex.sim.run(5)                                           # stepped past it by hand: a new one
    assert ex.snapshot().step == 2 * SPF + 5 and np.array_equal(ex.snapshot().positions, ex.sim.snapshot().positions)
    ex.reset()
    assert ex.snapshot().step == 0 and np.array_equal(ex.snapshot().positions, first.positions)


# ---------------------------------------------------------------------- the raster drawing
FEW = wl.Params(L=16.0, V0=4.0, friction_ratio=0.5, density=4 / 256)       # N = 4 particles, placed by hand


def few(positions, species=(1, 1, -1, -1), velocities=None):
    v = np.zeros((4, 2)) if velocities is None else velocities
    return wl.Snapshot(np.asarray(positions, float), v, np.asarray(species), FEW.L, time=12.5)


def test_the_raster_frame_has_the_frame_renderers_layout():
    from warplane.live.raster import RasterFrame

    for width in (256, 512, 768):
        r = RasterFrame(FEW, width_px=width)
        frame = r.render(few([(4, 4), (4, 12), (12, 4), (12, 12)]))
        assert frame.shape == r.shape and frame.shape[1] == width and frame.shape[0] % 16 == 0
        assert frame.dtype == np.uint8
    d = Drawing(width_px=512)
    assert d.backend == "raster" and d.frame(few([(4, 4)] * 4), FEW).shape == RasterFrame(FEW, width_px=512).shape
    with pytest.raises(ValueError, match="L = 16"):
        r.render(wl.Snapshot(np.zeros((4, 2)), np.zeros((4, 2)), np.array([1, 1, -1, -1]), 8.0))
    with pytest.raises(ValueError, match="backend"):
        Drawing(backend="svg")


def test_the_species_colours_are_where_the_particles_are():
    from warplane.live.raster import BACKGROUND, BLUE, EDGE, WHITE, RasterFrame

    r = RasterFrame(FEW, width_px=768)                    # 19 px a sigma
    frame = r.render(few([(4, 4), (4.3, 12), (12, 4.6), (11.5, 11.2)]))
    px = lambda x, y: tuple(frame[r.pixel_of("particles", x, y)])
    assert px(4, 4) == BLUE and px(4.3, 12) == BLUE
    assert px(12, 4.6) == WHITE and px(11.5, 11.2) == WHITE
    rim = [px(12 + 0.5 * np.cos(a) * 0.93, 4.6 + 0.5 * np.sin(a) * 0.93) for a in np.linspace(0, 6, 12)]
    assert all(max(c) < 120 for c in rim) and EDGE in rim, rim   # the white disks' dark rim
    assert px(8, 8) == BACKGROUND and px(4 + 0.7, 4) == BACKGROUND   # between and just outside the disks
    assert px(4, 4 + 0.45) != BACKGROUND                  # inside the disk of diameter sigma ...
    assert px(4, 4 + 0.56) == BACKGROUND                  # ... and not beyond it
    blue = np.all(frame == BLUE, axis=-1).sum()
    assert 2 * 0.8 * np.pi * (19 / 2) ** 2 < blue < 2 * 1.1 * np.pi * (19 / 2) ** 2   # two disks' area


def test_a_disk_at_the_box_edge_wraps_round_the_periodic_box():
    from warplane.live.raster import BACKGROUND, BLUE, RasterFrame

    r = RasterFrame(FEW, width_px=768)
    frame = r.render(few([(0.1, 8), (8, 15.9), (0.2, 0.2), (8, 8)], species=(1, 1, 1, -1)))
    px = lambda x, y: tuple(frame[r.pixel_of("particles", x, y)])
    assert px(0.1, 8) == BLUE and px(15.85, 8) == BLUE    # the part beyond x = 0 at the right edge
    assert px(8, 15.9) == BLUE and px(8, 0.2) == BLUE     # beyond y = L at the bottom
    for x, y in ((15.9, 15.9), (0.2, 15.9), (15.9, 0.2)):  # the corner disk in all four corners
        assert px(x, y) == BLUE, (x, y)
    assert px(15.3, 8) == BACKGROUND and px(8, 0.8) == BACKGROUND


def test_the_velocity_field_is_drawn_as_arrows_coloured_by_speed():
    from warplane.live.raster import RasterFrame

    r = RasterFrame(FEW, width_px=512)
    pos = [(3, 3), (3, 13), (13, 3), (13, 13)]
    still = r.render(few(pos))
    moving = r.render(few(pos, velocities=np.array([[4.0, 0.0], [0.0, 2.0], [-1.0, 0.0], [3.0, 3.0]])))
    top, left, P = r.top, r.x2, r.P
    still_field, field = still[top:top + P, left:left + P], moving[top:top + P, left:left + P]
    assert np.all(still_field == 255)                       # no velocity: no arrows, a white panel
    assert not np.array_equal(still_field, field) and np.all(still[:, :left] == moving[:, :left])
    drawn = np.any(field != 255, axis=-1)
    assert 4 * 10 < drawn.sum() < 4 * 400                   # four arrows, in the four occupied cells
    assert drawn[r.pixel_of("field", 3, 3)[0] - top].any()  # the one at (3, 3) on its row
    colours = {tuple(c) for c in field[drawn]}
    assert tuple(r.lut[255]) in colours and tuple(r.lut[63]) in colours   # |v| = 4 = V0 and 1


def test_the_strips_follow_the_series():
    d = Drawing(width_px=512)
    t = np.linspace(0.0, 50.0, 51)
    low = d.strips(t, np.full(51, 0.1), np.full(51, 1.0), V0=4.0)
    high = d.strips(t, np.full(51, 0.9), np.full(51, 1.0), V0=4.0)
    assert low.shape == (150, 512, 3) and not np.array_equal(low, high)
    blue = np.array([0x1F, 0x4F, 0xD1])
    rows = lambda img: np.flatnonzero(np.all(img[:, :256] == blue, axis=-1).any(axis=1))
    assert rows(high).max() < rows(low).min()               # Phi = 0.9 drawn above Phi = 0.1
    assert np.array_equal(low, d.strips(t, np.full(51, 0.1), np.full(51, 1.0), V0=4.0))
    longer = d.strips(np.linspace(0.0, 200.0, 51), np.full(51, 0.1), np.full(51, 1.0), V0=4.0)
    assert not np.array_equal(low, longer)                  # a new time axis
    gap = np.full(51, 1.0)
    gap[20:30] = np.nan                                     # a gap in u_d is left out, not an error
    assert d.strips(t, np.full(51, 0.1), gap, V0=4.0).shape == low.shape


def test_the_matplotlib_drawing_stays_selectable():
    d = Drawing(width_px=512, backend="matplotlib")
    frame = d.frame(few([(4, 4), (4, 12), (12, 4), (12, 12)]), FEW)
    strips = d.strips([0.0, 1.0], [0.2, 0.3], [0.0, 1.0], V0=4.0)
    assert frame.shape[1] == strips.shape[1] == 512


# ---------------------------------------------------------------------- the widgets (no browser)
def test_the_view_forwards_sliders_and_buttons_and_redraws(tmp_path):
    pytest.importorskip("ipywidgets")
    from warplane.live import explore

    view = explore(fresh(), steps_per_frame=SPF, width_px=512, directory=tmp_path)
    ex = view.explorer
    first = view.frame.value
    assert first[:2] == b"\xff\xd8" and "step 0" in view.status.value
    view.sliders["friction_ratio"].value = 0.3          # what the browser's slider does
    assert ex.pending == {"friction_ratio": 0.3} and ex.sim.engine.params[0].friction_ratio == 1.0
    view.buttons["step"].click()
    assert ex.sim.engine.params[0].friction_ratio == 0.3 and ex.log[-1]["step"] == 0
    assert view.frame.value != first and "a_y/a_x = 0.3" in view.status.value
    assert "data-friction-ratio='0.3'" in view.status.value
    view.sliders["V0"].value = -2.0                      # a slider cannot go below Params' bound
    assert view.sliders["V0"].value == 0.0 and ex.pending["V0"] == 0.0
    view.steps.value = 100
    assert ex.steps_per_frame == 100
    view.buttons["save"].click()
    assert (tmp_path / f"explorer-{ex.step}.npz").is_file()
    view.buttons["movie"].click()
    assert (tmp_path / f"explorer-{ex.step}.mp4").is_file()
    view.buttons["play"].click()
    _wait(lambda: ex.step >= SPF + 200)
    view.buttons["pause"].click()
    assert not ex.playing and "[paused]" in view.status.value
    view.buttons["reset"].click()
    assert ex.step == 0 and view.sliders["friction_ratio"].value == 1.0 and view.sliders["V0"].value == 4.0


def test_the_view_shows_a_blow_up():
    pytest.importorskip("ipywidgets")
    from warplane.live import explore

    view = explore(fresh(), steps_per_frame=SPF, width_px=256)
    view.sliders["V0"].max = 1e6
    view.sliders["V0"].value = 1e6
    view.buttons["step"].click()
    assert "warplane-error" in view.message.value and "went bad" in view.message.value
    assert view.explorer.step == 0 and view.sliders["V0"].value == 4.0


def test_the_frame_rate_benchmark_runs_and_writes_its_json(tmp_path):
    import importlib.util
    import json
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "benchmarks" / "bench_live.py"
    spec = importlib.util.spec_from_file_location("bench_live", path)
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    out = tmp_path / "r" / "live.json"
    bench.main(["--out", str(out), "--L", "16", "--frames", "2", "--seconds", "0.3", "--warmup", "10",
                "--steps-per-frame", "20", "--width", "256"])
    r = json.loads(out.read_text())
    assert r["N"] == 256 and r["steps_per_frame"] == 20 and r["stepping"]["n"] == r["drawing"]["n"] == 2
    assert r["stepping"]["mean_s"] > 0 and r["drawing"]["mean_s"] > 0 and r["playing"]["frames"] >= 1
    assert r["sequential_frames_per_s"] == pytest.approx(1 / (r["stepping"]["mean_s"] + r["drawing"]["mean_s"]))


def test_the_frame_rate_benchmark_needs_no_widgets_gsd_or_imageio(tmp_path):
    """What a GPU machine with numpy, matplotlib, Pillow and warp only can run."""
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    code = f"""
import importlib.abc, sys
class Refuse(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in ("ipywidgets", "IPython", "gsd", "imageio", "imageio_ffmpeg", "tqdm"):
            raise ImportError("refused: " + name)
sys.meta_path.insert(0, Refuse())
sys.argv = ["bench_live.py", "--out", {str(tmp_path / "live.json")!r}, "--L", "16", "--frames", "2",
            "--seconds", "0.2", "--warmup", "10", "--steps-per-frame", "20", "--width", "256"]
exec(compile(open({str(root / "benchmarks" / "bench_live.py")!r}).read(), "bench_live.py", "exec"))
"""
    env = {**__import__("os").environ, "PYTHONPATH": str(root)}
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300, check=False)
    assert run.returncode == 0, run.stderr[-3000:]
    assert (tmp_path / "live.json").is_file() and "(raster)" in run.stdout
