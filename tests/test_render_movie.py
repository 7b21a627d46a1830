"""Movies (warplane.render.movie): MP4 / GIF round trip, live run vs stored snapshots, atomic writes, errors."""

import os

import imageio.v3 as iio
import numpy as np
import pytest

import warplane as wl
from warplane.render import FrameRenderer, MovieWriter, render_movie

from reference import assert_frames_are_their_renders


def random_snapshots(n_frames, L=10.0, n=100, seed=0):
    rng = np.random.default_rng(seed)
    species = np.where(np.arange(n) % 2 == 0, 1, -1)
    return [wl.Snapshot(rng.uniform(0, L, (n, 2)), rng.normal(size=(n, 2)), species, L, 0.5 * k, k)
            for k in range(n_frames)]


def leftovers(directory, name):
    return [f for f in os.listdir(directory) if f != name]


@pytest.mark.parametrize("suffix", [".mp4", ".gif"])
def test_movie_read_back_has_the_frame_count_and_size(tmp_path, suffix):
    snaps = random_snapshots(7)
    path = tmp_path / f"movie{suffix}"
    out = render_movie(snaps, path, fps=10, width_px=256, speed_max=3.0)
    assert out == path and path.is_file()
    frames = iio.imread(path, index=None)
    w = 256
    assert frames.shape[0] == 7
    assert frames.shape[2] == w and frames.shape[1] % 16 == 0 and frames.shape[3] == 3
    # every frame is its own snapshot's render, in order (lossy codecs: see assert_frames_are_their_renders)
    r = FrameRenderer(None, width_px=256, speed_max=3.0)
    rendered = [r.render(s) for s in snaps]
    assert frames.shape[1:] == rendered[0].shape
    assert_frames_are_their_renders(frames, rendered)
    assert leftovers(tmp_path, path.name) == []          # no temporary file left behind


@pytest.mark.slow
def test_live_run_and_stored_snapshots_give_identical_frames(tmp_path):
    p = wl.Params(L=10.0, V0=4.0, init_steps=200)
    sim = wl.Simulation(p, seed=3)
    stored = []
    live_frames = []
    renderer = FrameRenderer(p, width_px=256)
    movie = MovieWriter(tmp_path / "live.gif", fps=5, params=p, width_px=256)
    sim.attach(movie.capture, every=40)
    sim.attach(lambda s: stored.append(s.snapshot()), every=40)
    sim.attach(lambda s: live_frames.append(renderer.render(s.snapshot())), every=40)
    sim.run(200)
    movie.close()
    assert movie.frames_written == len(stored) == 5
    again = FrameRenderer(p, width_px=256)
    for a, snap in zip(live_frames, stored):
        np.testing.assert_array_equal(a, again.render(snap))
    render_movie(stored, tmp_path / "stored.gif", fps=5, params=p, width_px=256)
    live = iio.imread(tmp_path / "live.gif", index=None)
    from_file = iio.imread(tmp_path / "stored.gif", index=None)
    assert live.shape[0] == 5
    np.testing.assert_array_equal(live, from_file)
    assert not np.array_equal(live[0], live[-1])           # the state did change during the run


def test_writer_is_atomic_and_discards_on_error(tmp_path):
    path = tmp_path / "m.mp4"
    path.write_bytes(b"old movie")
    with pytest.raises(RuntimeError):
        with MovieWriter(path, fps=10, width_px=256) as movie:
            for snap in random_snapshots(3):
                movie.write(snap)
            assert path.read_bytes() == b"old movie"        # nothing replaces the target before close
            raise RuntimeError("simulation failed")
    assert path.read_bytes() == b"old movie"
    assert leftovers(tmp_path, "m.mp4") == []


def test_writer_streams_frames_and_checks_them(tmp_path):
    path = tmp_path / "raw.mp4"
    with MovieWriter(path, fps=4) as movie:
        for k in range(3):
            movie.append_frame(np.full((32, 48, 3), 60 * k, np.uint8))
        with pytest.raises(ValueError, match="frame"):
            movie.append_frame(np.zeros((32, 32, 3), np.uint8))
        with pytest.raises(ValueError, match="frame"):
            movie.append_frame(np.zeros((32, 48, 3), np.float32))
        assert movie._size == (32, 48, 3)
    frames = iio.imread(path, index=None)
    assert frames.shape == (3, 32, 48, 3)
    np.testing.assert_allclose(frames.mean(axis=(1, 2, 3)), [0, 60, 120], atol=3)
    with pytest.raises(ValueError, match="closed"):
        movie.append_frame(np.zeros((32, 48, 3), np.uint8))


def test_empty_movie_is_an_error(tmp_path):
    movie = MovieWriter(tmp_path / "empty.gif")
    with pytest.raises(ValueError, match="no frames"):
        movie.close()
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize("kwargs, name", [
    (dict(path="movie.avi"), "path"),
    (dict(path="no/such/dir/movie.mp4"), "path"),
    (dict(fps=0), "fps"),
    (dict(fps=-5), "fps"),
    (dict(fps=1000), "fps"),
    (dict(crf=52), "crf"),
    (dict(preset="quick"), "preset"),
    (dict(renderer="default"), "renderer"),
    (dict(params=3), "params"),
    (dict(width_px=100), "width_px"),
    (dict(total=-1), "total"),
])
def test_invalid_writer_arguments_name_the_parameter(tmp_path, kwargs, name):
    kw = dict(path=tmp_path / "m.mp4")
    kw.update(kwargs)
    if not os.path.isabs(str(kw["path"])):
        kw["path"] = tmp_path / kw["path"]
    with pytest.raises(ValueError, match=name):
        MovieWriter(kw.pop("path"), **kw)
    assert os.listdir(tmp_path) == []


def test_progress_bar_counts_frames(tmp_path, capsys):
    render_movie(random_snapshots(3), tmp_path / "p.gif", width_px=256, progress=True)
    err = capsys.readouterr().err
    assert "3/3" in err


def test_render_movie_from_a_stored_gsd_trajectory(tmp_path):
    """A generator of Snapshots (here warplane.io's GSD reader) renders like the snapshots it stores."""
    io = pytest.importorskip("warplane.io")
    p = wl.Params(L=10.0, V0=4.0, init_steps=100)
    sim = wl.Simulation(p, seed=5)
    stored = []
    writer = io.GSDWriter(tmp_path / "traj.gsd", sim, every=50)
    sim.attach(lambda s: stored.append(s.snapshot()), every=50)
    sim.run(150)
    writer.close()
    frames = io.read_trajectory(tmp_path / "traj.gsd")           # a generator: no len()
    render_movie(frames, tmp_path / "traj.gif", params=p, width_px=256, progress=True)
    movie = iio.imread(tmp_path / "traj.gif", index=None)
    assert movie.shape[0] == len(stored) == 3
    # GSD stores float32 positions: frames agree with the float64 originals up to sub-pixel moves
    direct = FrameRenderer(p, width_px=256)
    for got, snap in zip(movie, stored):
        assert np.mean(np.abs(got.astype(int) - direct.render(snap))) < 6
