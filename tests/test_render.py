"""Frames like the paper's Fig. 2 (warplane.render.frame): size, particle colours, arrow colours, errors."""

import matplotlib
import numpy as np
import pytest

import warplane as wl
from warplane.render import FrameRenderer, render_frame
from warplane.render._panels import BACKGROUND, BLUE

BLUE8 = np.round(np.array(BLUE[:3]) * 255)
BG8 = np.round(np.array(BACKGROUND[:3]) * 255)


def lattice_snapshot(L=12, spacing=1.0, velocity=None, time=0.0):
    """Particles on a square lattice (species alternating), velocities from ``velocity(x, y)``."""
    g = (np.arange(int(L / spacing)) + 0.5) * spacing
    X, Y = np.meshgrid(g, g)
    pos = np.column_stack([X.ravel(), Y.ravel()])
    n = len(pos)
    species = np.where(np.arange(n) % 2 == 0, 1, -1)
    vel = np.zeros((n, 2)) if velocity is None else velocity(pos[:, 0], pos[:, 1])
    return wl.Snapshot(pos, vel, species, L, time, 0)


@pytest.mark.parametrize("width", [256, 512, 1024])
def test_frame_size_is_a_multiple_of_16_and_uint8(width):
    snap = lattice_snapshot(L=10)
    frame = render_frame(snap, width_px=width)
    assert frame.dtype == np.uint8
    assert frame.ndim == 3 and frame.shape[2] == 3
    assert frame.shape[1] == width
    assert frame.shape[0] % 16 == 0 and frame.shape[0] >= 16
    assert frame.flags.c_contiguous


def test_particle_centres_have_their_species_colour():
    L = 10.0
    pos = np.array([[2.0, 2.0], [5.0, 7.0], [7.5, 3.0], [3.0, 8.0], [0.2, 5.0], [9.0, 9.0]])
    species = np.array([1, -1, 1, -1, 1, -1])
    snap = wl.Snapshot(pos, np.zeros_like(pos), species, L)
    r = FrameRenderer(None, width_px=512)
    frame = r.render(snap).astype(int)
    for (x, y), s in zip(pos, species):
        row, col = r.pixel_of("particles", x, y)
        want = BLUE8 if s > 0 else np.array([255, 255, 255])
        np.testing.assert_allclose(frame[row, col], want, atol=2, err_msg=f"particle at {(x, y)}, s = {s}")
    # a void between particles shows the background, not a species colour
    row, col = r.pixel_of("particles", 5.0, 4.5)
    np.testing.assert_allclose(frame[row, col], BG8, atol=2)
    # the white disc has a dark edge just inside its radius 0.5 (sigma = 1)
    row, col = r.pixel_of("particles", 5.0 + 0.48, 7.0)
    assert frame[row, col].max() < 120
    # periodic image: the blue particle at x = 0.2 also covers x = L - 0.2 (its image at L + 0.2)
    row, col = r.pixel_of("particles", L - 0.15, 5.0)
    np.testing.assert_allclose(frame[row, col], BLUE8, atol=2)
    r.close()


def test_disc_diameter_is_sigma_at_true_scale():
    L = 10.0
    snap = wl.Snapshot(np.array([[5.0, 5.0], [2.0, 2.0]]), np.zeros((2, 2)), np.array([1, -1]), L)
    r = FrameRenderer(wl.Params(L=L, density=0.02), width_px=1024)
    frame = r.render(snap).astype(int)
    row, _ = r.pixel_of("particles", 5.0, 5.0)
    _, c0 = r.pixel_of("particles", 3.0, 5.0)
    _, c1 = r.pixel_of("particles", 7.0, 5.0)
    line = frame[row, c0:c1]
    blue = np.all(np.abs(line - BLUE8) <= 40, axis=1)
    px_per_sigma = (c1 - c0) / 4.0
    assert abs(blue.sum() / px_per_sigma - 1.0) < 0.08       # diameter sigma = 1
    r.close()


def test_arrow_colours_follow_the_speed_and_arrows_the_direction():
    L, w = 12.0, 2.0
    speed_lo, speed_hi, vmax = 1.0, 3.0, 4.0

    def velocity(x, y):  # left half: along +x at speed 1; right half: along +y at speed 3
        v = np.zeros((len(x), 2))
        left = x < L / 2
        v[left, 0] = speed_lo
        v[~left, 1] = speed_hi
        return v

    snap = lattice_snapshot(L=L, velocity=velocity)
    r = FrameRenderer(None, cell_size=w, width_px=768, speed_max=vmax)
    frame = r.render(snap).astype(int)
    cmap = matplotlib.colormaps["viridis"]
    col_lo = np.round(np.array(cmap(speed_lo / vmax)[:3]) * 255)
    col_hi = np.round(np.array(cmap(speed_hi / vmax)[:3]) * 255)
    assert np.abs(col_lo - col_hi).max() > 60          # the two expected colours are distinguishable
    white = np.array([255, 255, 255])
    for cx in (np.arange(6) + 0.5) * w:
        for cy in (np.arange(6) + 0.5) * w:
            left = cx < L / 2
            want = col_lo if left else col_hi
            row, col = r.pixel_of("field", cx, cy)
            np.testing.assert_allclose(frame[row, col], want, atol=3, err_msg=f"cell at {(cx, cy)}")
            # the shaft runs along the velocity: along x on the left, along y on the right
            ra, ca = r.pixel_of("field", cx + 0.25 * w, cy)
            rb, cb = r.pixel_of("field", cx, cy + 0.25 * w)
            along, across = (frame[ra, ca], frame[rb, cb]) if left else (frame[rb, cb], frame[ra, ca])
            np.testing.assert_allclose(along, want, atol=3)
            np.testing.assert_allclose(across, white, atol=3)
            # the head points along +v: the arrow (length 0.8 w, pivot in the middle, shaft width
            # 0.12 w, head 3.2 x 0.12 w wide and 3.6 x 0.12 w long) is 0.384 w wide just ahead of the
            # centre, so 0.12 w off the axis at +0.06 w is inside the head; the mirror point at -0.06 w
            # is beside the shaft (half-width 0.06 w): white.  A reversed arrow swaps the two.
            d = np.array([1.0, 0.0]) if left else np.array([0.0, 1.0])
            n = np.array([-d[1], d[0]])
            for side in (1, -1):
                head = np.array([cx, cy]) + 0.06 * w * d + side * 0.12 * w * n
                tail = np.array([cx, cy]) - 0.06 * w * d + side * 0.12 * w * n
                np.testing.assert_allclose(frame[r.pixel_of("field", *head)], want, atol=3,
                                           err_msg=f"head of the arrow at {(cx, cy)}")
                np.testing.assert_allclose(frame[r.pixel_of("field", *tail)], white, atol=3,
                                           err_msg=f"tail of the arrow at {(cx, cy)}")
    r.close()


def test_empty_cells_draw_no_arrow():
    L = 8.0
    pos = np.array([[1.0, 1.0], [1.5, 1.2]])     # only the cell at (1, 1) is occupied
    snap = wl.Snapshot(pos, np.array([[1.0, 0.0], [1.0, 0.0]]), np.array([1, -1]), L)
    r = FrameRenderer(None, cell_size=2.0, width_px=512, speed_max=1.0)
    frame = r.render(snap).astype(int)
    row, col = r.pixel_of("field", 5.0, 5.0)
    np.testing.assert_array_equal(frame[row, col], [255, 255, 255])
    row, col = r.pixel_of("field", 1.0, 1.0)
    assert np.abs(frame[row, col] - 255).max() > 100
    r.close()


def test_renderer_reuses_its_figure_and_updates_only_the_data():
    s0 = lattice_snapshot(L=10, time=1.0)
    rng = np.random.default_rng(1)
    s1 = wl.Snapshot(rng.uniform(0, 10, (100, 2)), rng.normal(size=(100, 2)), s0.species, 10.0, 2.0)
    r = FrameRenderer(None, width_px=512, speed_max=2.0)
    f0, f1, f0_again = r.render(s0), r.render(s1), r.render(s0)
    fig = r.figure
    assert r.render(s1) is not None and r.figure is fig
    assert not np.array_equal(f0, f1)
    np.testing.assert_array_equal(f0, f0_again)          # no state leaks from one frame into the next
    np.testing.assert_array_equal(f0, render_frame(s0, width_px=512, speed_max=2.0))
    r.close()


def test_caption_shows_time():
    r = FrameRenderer(None, width_px=512, speed_max=1.0)
    a = r.render(lattice_snapshot(L=10, time=1.0))
    b = r.render(lattice_snapshot(L=10, time=250.5))
    diff = np.flatnonzero(np.any(a != b, axis=(1, 2)))
    assert diff.size and diff.max() < 0.1 * a.shape[0]    # only the caption band at the top changed
    r.close()


@pytest.mark.parametrize("kwargs, name", [
    (dict(width_px=1000), "width_px"),
    (dict(width_px=128), "width_px"),
    (dict(width_px=512.0), "width_px"),
    (dict(cell_size=0.0), "cell_size"),
    (dict(cell_size=-1.0), "cell_size"),
    (dict(speed_max=0.0), "speed_max"),
    (dict(speed_max=float("nan")), "speed_max"),
    (dict(cmap="no-such-map"), "cmap"),
    (dict(params={"L": 10}), "params"),
])
def test_invalid_renderer_arguments_name_the_parameter(kwargs, name):
    with pytest.raises(ValueError, match=name):
        FrameRenderer(**kwargs)


def test_snapshot_must_match_params_and_renderer():
    p = wl.Params(L=10.0)
    with pytest.raises(ValueError, match="cell_size"):
        FrameRenderer(p, cell_size=11.0)
    r = FrameRenderer(p, width_px=256)
    with pytest.raises(ValueError, match="L"):
        r.render(lattice_snapshot(L=12))
    with pytest.raises(ValueError, match="N"):
        r.render(lattice_snapshot(L=10, spacing=2.0))
    with pytest.raises(ValueError, match="snapshot"):
        r.render(np.zeros((4, 2)))
    r.close()
    r = FrameRenderer(None, width_px=256)
    r.render(lattice_snapshot(L=10))
    with pytest.raises(ValueError, match="L"):
        r.render(lattice_snapshot(L=12))
    r.close()
