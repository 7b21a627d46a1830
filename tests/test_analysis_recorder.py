"""Recorder: device-reduced scalars every k steps, accumulators fed every m steps."""

import numpy as np
import pytest

import warplane as wl
from warplane.analysis import OrderParameter, Recorder, order_parameter

from reference import reference_forces


@pytest.fixture(scope="module")
def sim():
    return wl.Simulation(wl.Params(L=10.0, V0=4.0, friction_ratio=0.5, init_steps=200), device="cpu", seed=3)


def test_records_thermo_and_feeds_accumulators(sim):
    op = OrderParameter()
    first = sim.snapshot()
    rec = Recorder(sim, every=50, accumulators=[op], snapshot_every=100)
    start = sim.step
    sim.run(400)
    rec.detach()
    sim.run(100)                       # nothing recorded after detach
    np.testing.assert_array_equal(rec.step, start + np.arange(0, 401, 50))
    np.testing.assert_allclose(rec.time, rec.step * sim.params.dt)
    assert len(rec) == 9 and set(sim.thermo()) == set(rec.keys())
    # the last record is the thermo() of step start + 400; the host accumulator agrees with the device Phi
    assert len(op.values) == 5
    np.testing.assert_allclose(op.values, rec["order_parameter"][::2], atol=1e-12)
    d = rec.as_dict()
    assert d["total_energy"].shape == (9,)
    # the first record against an independent evaluation of the state it was taken at:
    # (m/2) sum v^2 and the O(N^2) numpy pair energy
    ke = 0.5 * sim.params.mass * np.sum(first.velocities ** 2)
    _, pe = reference_forces(first.positions, first.L)
    assert d["kinetic_energy"][0] == pytest.approx(ke, rel=1e-12)
    assert d["potential_energy"][0] == pytest.approx(pe, rel=1e-10, abs=1e-10)
    assert d["total_energy"][0] == pytest.approx(ke + pe, rel=1e-10)


def test_selected_quantities_and_errors(sim):
    rec = Recorder(sim, every=10, quantities=("order_parameter",), record_initial=False)
    sim.run(30)
    rec.detach()
    assert rec.keys() == ("time", "step", "order_parameter") and len(rec) == 3
    snap = sim.snapshot()
    assert rec["order_parameter"][-1] == pytest.approx(order_parameter(snap), abs=1e-12)
    with pytest.raises(KeyError):
        rec["drift_velocity"]
    with pytest.raises(ValueError, match="quantities"):
        Recorder(sim, quantities=("temperature",))
    with pytest.raises(ValueError, match="every"):
        Recorder(sim, every=0)
    with pytest.raises(ValueError, match="accumulators"):
        Recorder(sim, accumulators=[object()])


def test_plot_smoke(sim):
    import matplotlib

    matplotlib.use("Agg")
    rec = Recorder(sim, every=20)
    sim.run(60)
    rec.detach()
    ax = rec.plot("order_parameter")
    assert ax.get_ylabel() == r"$\Phi$" and len(ax.lines[0].get_xdata()) == 4
    rec.plot("drift_velocity")
