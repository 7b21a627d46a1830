"""Figures of the paper's Figs. 3-6 (warplane.render.figures) and save_figure."""

import os

import imageio.v3 as iio
import numpy as np
import pytest
from matplotlib.figure import Figure

import warplane as wl
from warplane.analysis import Profiles, VelocityCorrelation
from warplane.render import (figure_correlation, figure_lanes, figure_order_parameter, figure_phase_diagram,
                             save_figure)
from warplane.render.figures import PHASE_MARKERS


def lane_snapshot(L=12.0, seed=0):
    """Two lanes: s = +1 in y < L/2 moving +x, s = -1 above moving -x, small random jitter."""
    rng = np.random.default_rng(seed)
    g = np.arange(int(L)) + 0.5
    X, Y = np.meshgrid(g, g)
    pos = np.column_stack([X.ravel(), Y.ravel()])
    s = np.where(pos[:, 1] < L / 2, 1, -1)
    vel = np.column_stack([2.0 * s + 0.1 * rng.normal(size=len(s)), 0.3 * rng.normal(size=len(s))])
    return wl.Snapshot(pos, vel, s, L, 5.0, 5000)


@pytest.fixture(scope="module")
def lanes():
    snaps = [lane_snapshot(seed=k) for k in range(3)]
    prof = Profiles(12.0)
    corr = VelocityCorrelation(cell_size=2.0)
    for s in snaps:
        prof.accumulate(s)
        corr.accumulate(s)
    return snaps[-1], prof, corr


@pytest.mark.slow
def test_figure_lanes_draws_the_analysis_profiles(lanes, tmp_path):
    snap, prof, _ = lanes
    fig = figure_lanes(snap, prof, wl.Params(L=12.0, V0=2.0))
    assert isinstance(fig, Figure)
    lines = {ln.get_label(): ln for ax in fig.get_axes() for ln in ax.get_lines()}
    np.testing.assert_array_equal(lines[r"$\rho_A$"].get_ydata(), prof.density)
    np.testing.assert_array_equal(lines[r"$T_A$"].get_ydata(), prof.temperature)
    np.testing.assert_array_equal(lines[r"$\rho_A$"].get_xdata(), prof.y)
    assert any(np.array_equal(ln.get_ydata(), prof.mean_u) for ln in lines.values())
    png, pdf = save_figure(fig, tmp_path / "lanes.png", dpi=80), save_figure(fig, tmp_path / "lanes.pdf")
    img = iio.imread(png)
    w, h = fig.get_size_inches() * 80
    assert abs(img.shape[1] - w) <= 1 and abs(img.shape[0] - h) <= 1
    assert pdf.read_bytes()[:5] == b"%PDF-"
    assert sorted(os.listdir(tmp_path)) == ["lanes.pdf", "lanes.png"]


def _figure_data(fig):
    """Every line's (x, y) and every image's array of a figure, inset axes included."""
    axes = [a for ax in fig.get_axes() for a in [ax, *ax.child_axes]]
    return ([(ln.get_label(), np.asarray(ln.get_xdata()), np.asarray(ln.get_ydata()))
             for a in axes for ln in a.get_lines()],
            [np.asarray(im.get_array()) for a in axes for im in a.get_images()])


def _assert_same_figure_data(a, b):
    (lines_a, images_a), (lines_b, images_b) = _figure_data(a), _figure_data(b)
    assert [ln[0] for ln in lines_a] == [ln[0] for ln in lines_b] and len(images_a) == len(images_b)
    for (label, xa, ya), (_, xb, yb) in zip(lines_a, lines_b):
        np.testing.assert_array_equal(xa, xb, err_msg=label)
        np.testing.assert_array_equal(ya, yb, err_msg=label)
    for ia, ib in zip(images_a, images_b):
        np.testing.assert_array_equal(ia, ib)


def test_stored_profiles_and_map_draw_the_same_figures(lanes):
    """Profiles.from_arrays and VelocityCorrelation.from_map of stored results (what the reproduction
    scripts read back) draw the same Fig. 3 and Fig. 6 data as the accumulated objects."""
    snap, prof, corr = lanes
    params = wl.Params(L=12.0, V0=2.0)
    stored = Profiles.from_arrays(L=12.0, y=prof.y, density=prof.density, temperature=prof.temperature,
                                  mean_u=prof.mean_u)
    _assert_same_figure_data(figure_lanes(snap, stored, params), figure_lanes(snap, prof, params))
    wrapped = VelocityCorrelation.from_map(corr.map, corr.dx)
    a, b = figure_correlation(wrapped), figure_correlation(corr)
    _assert_same_figure_data(a, b)
    assert len(_figure_data(a)[0]) >= 4 and len(_figure_data(a)[1]) == 1   # both profiles, x_c / y_c marks, the map


def test_figure_order_parameter_from_arrays_and_recorded_series(tmp_path):
    t = np.linspace(0, 100, 51)
    phi = 0.5 + 0.4 * np.sin(t / 10)
    fig = figure_order_parameter(t, phi)
    (line,) = [ln for ln in fig.axes[0].get_lines() if len(ln.get_xdata()) == t.size]
    np.testing.assert_array_equal(line.get_ydata(), phi)
    fig2 = figure_order_parameter({"time": t, "order_parameter": phi})
    (line2,) = [ln for ln in fig2.axes[0].get_lines() if len(ln.get_xdata()) == t.size]
    np.testing.assert_array_equal(line2.get_ydata(), phi)
    fig3 = figure_order_parameter(t, np.stack([phi, 1 - phi]), labels=["a", "b"])
    assert len([ln for ln in fig3.axes[0].get_lines() if len(ln.get_xdata()) == t.size]) == 2
    save_figure(fig, tmp_path / "phi.pdf")
    with pytest.raises(ValueError, match="phi"):
        figure_order_parameter(t, phi[:-1])
    with pytest.raises(ValueError, match="phi"):
        figure_order_parameter(t, phi + 1.0)
    with pytest.raises(ValueError, match="labels"):
        figure_order_parameter(t, phi, labels=["a", "b"])


def test_figure_correlation_draws_both_axis_profiles_and_the_map(lanes, tmp_path):
    _, _, corr = lanes
    fig = figure_correlation(corr)
    ax = fig.axes[0]
    ys = [ln.get_ydata() for ln in ax.get_lines() if len(ln.get_xdata()) == corr.lags.size]
    assert any(np.array_equal(y, corr.along_x) for y in ys)
    assert any(np.array_equal(y, corr.along_y) for y in ys)
    images = [im for a in fig.axes + ax.child_axes for im in a.get_images()]
    assert len(images) == 1
    np.testing.assert_array_equal(images[0].get_array(), corr.map)
    save_figure(fig, tmp_path / "c.png", dpi=60)
    with pytest.raises(ValueError, match="corr"):
        figure_correlation(VelocityCorrelation())        # nothing accumulated
    with pytest.raises(ValueError, match="corr"):
        figure_correlation(np.zeros(3))


def test_phase_diagram_puts_each_point_in_its_phi_bin(tmp_path):
    phi = np.array([0.0, 0.1, 0.25, 0.49, 0.5, 0.74, 0.75, 1.0, 0.1, np.nan])
    want_bin = [0, 0, 1, 1, 2, 2, 3, 3]                     # [0,.25) [.25,.5) [.5,.75) [.75,1]
    V0 = np.arange(10, dtype=float)
    fr = np.linspace(0, 1, 10)
    phase = ["flow"] * 8 + ["jammed", "no-flow"]
    fig = figure_phase_diagram(V0, fr, phi, phase)
    ax = fig.axes[0]
    cols = ax.collections
    assert len(cols) == 6                                    # four Phi bins, no-flow, jammed
    for k in range(4):
        got = sorted(cols[k].get_offsets()[:, 0].tolist())
        assert got == [float(i) for i in range(8) if want_bin[i] == k]
    order = list(PHASE_MARKERS)                              # no-flow, jammed
    assert cols[4 + order.index("jammed")].get_offsets()[:, 0].tolist() == [8.0]
    assert cols[4 + order.index("no-flow")].get_offsets()[:, 0].tolist() == [9.0]
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert len(labels) == 6 and "jammed" in labels
    save_figure(fig, tmp_path / "phase.pdf")


@pytest.mark.parametrize("args, name", [
    (dict(phi=[0.5, 1.2]), "phi"),
    (dict(phi=[0.5]), "phi"),
    (dict(friction_ratio=[1.0]), "friction_ratio"),
    (dict(phase=["flow", "lanes"]), "phase"),
    (dict(V0=[-1.0, 2.0]), "V0"),
])
def test_phase_diagram_rejects_bad_input(args, name):
    kw = dict(V0=[1.0, 2.0], friction_ratio=[0.2, 1.0], phi=[0.1, 0.9], phase=None)
    kw.update(args)
    with pytest.raises(ValueError, match=name):
        figure_phase_diagram(**kw)


def test_save_figure_is_atomic_and_checks_its_arguments(tmp_path):
    fig = figure_order_parameter([0.0, 1.0], [0.2, 0.3])
    path = tmp_path / "f.png"
    path.write_bytes(b"old")
    with pytest.raises(ValueError, match="path"):
        save_figure(fig, tmp_path / "f.jpg")
    with pytest.raises(ValueError, match="dpi"):
        save_figure(fig, path, dpi=0)
    with pytest.raises(ValueError, match="fig"):
        save_figure("not a figure", path)

    class Broken(Figure):
        def savefig(self, *a, **k):
            raise RuntimeError("disk full")

    with pytest.raises(RuntimeError):
        save_figure(Broken(), path)
    assert path.read_bytes() == b"old"                        # the old file survives a failed write
    assert os.listdir(tmp_path) == ["f.png"]
    save_figure(fig, path)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
