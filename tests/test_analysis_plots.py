"""plot() helpers draw what the objects hold (Agg backend; no files written)."""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from warplane import Snapshot  # noqa: E402
from warplane.analysis import (EnergyBalance, OrderParameter, profiles, temperature_profile,  # noqa: E402
                               velocity_correlation, velocity_field)


@pytest.fixture
def snaps():
    rng = np.random.default_rng(0)
    L, N = 12.0, 144
    return [Snapshot(rng.uniform(0, L, (N, 2)), rng.normal(size=(N, 2)), np.repeat([1, -1], N // 2), L,
                     time=float(k)) for k in range(3)]


def test_plots(snaps):
    f = velocity_field(snaps[0], 2.0)
    ax = f.plot()
    assert len(ax.collections) == 1 and ax.get_xlim() == (0, 12.0)
    p = profiles(snaps)
    a, b = p.plot()
    np.testing.assert_allclose(a.lines[1].get_ydata(), p.temperature)
    np.testing.assert_allclose(b.lines[0].get_ydata(), p.mean_u)
    y, T = temperature_profile(snaps)
    np.testing.assert_allclose(T, p.temperature)
    c = velocity_correlation(snaps, cell_size=2.0)
    ax = c.plot()
    np.testing.assert_allclose(ax.lines[0].get_ydata(), c.along_x)
    op = OrderParameter()
    for s in snaps:
        op.accumulate(s)
    ax = op.plot()
    np.testing.assert_allclose(ax.lines[0].get_ydata(), op.values)
    t = np.linspace(0, 1, 5)
    eb = EnergyBalance(t, t ** 2, t, t, t, t, t)
    ax = eb.plot()
    assert len(ax.lines) == 4
    plt.close("all")
    with pytest.raises(ValueError, match="snapshots"):
        velocity_correlation([])
