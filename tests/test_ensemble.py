"""Replica ensembles: each replica follows exactly the trajectory of the same system run alone."""

import numpy as np
import pytest

import warplane as wl


@pytest.mark.parametrize("builder", ["hashgrid", "cells"])
def test_each_replica_equals_its_system_run_alone(builder):
    base = wl.Params(L=10.0, V0=4.0, init_steps=200)
    params = [base.replace(V0=2.0, friction_ratio=0.2), base.replace(V0=5.0, ax=2.0), base.replace(friction_ratio=0.0)]
    seeds = [3, 4, 5]
    ens = wl.Ensemble(params, seeds=seeds, neighbor_builder=builder).run(400)
    th = ens.thermo()
    for r, (p, s) in enumerate(zip(params, seeds)):
        alone = wl.Simulation(p, seed=s, neighbor_builder=builder).run(400)
        a, e = alone.snapshot(), ens.snapshot(r)
        assert np.array_equal(a.positions, e.positions)
        assert np.array_equal(a.velocities, e.velocities)
        assert np.array_equal(a.species, e.species)
        t = alone.thermo()
        assert th["order_parameter"][r] == t["order_parameter"]
        assert th["drift_velocity"][r] == pytest.approx(t["drift_velocity"], rel=1e-12, abs=1e-14)
        np.testing.assert_array_equal(ens.forces(r), alone.forces())


def test_grid_constructor_and_observables_shapes():
    base = wl.Params(L=10.0, init_steps=50)
    ens = wl.Ensemble.grid(base, V0=[1.0, 3.0], friction_ratio=[0.2, 1.0], seeds_per_point=2)
    assert ens.R == 8
    assert [p.V0 for p in ens.params_list] == [1.0] * 4 + [3.0] * 4
    assert ens.seeds == list(range(8))
    ens.run(20)
    assert ens.order_parameters().shape == (8,)
    th = ens.thermo()
    assert th["drift_velocity"].shape == (8,)
    assert th["time"] == ens.time and th["step"] == ens.step == 20
    assert len(ens.snapshots()) == 8


def test_replicas_must_share_box_and_potential():
    with pytest.raises(ValueError, match="share 'L'"):
        wl.Ensemble([wl.Params(L=10.0, init_steps=0), wl.Params(L=12.0, init_steps=0)])
    with pytest.raises(ValueError, match="seeds"):
        wl.Ensemble([wl.Params(L=10.0, init_steps=0)] * 2, seeds=[1])
    ens = wl.Ensemble([wl.Params(L=10.0, init_steps=0)] * 2)
    with pytest.raises(ValueError, match="replica"):
        ens.snapshot(2)


def test_snapshots_copy_each_device_array_once(monkeypatch):
    """Ensemble.snapshots() reads each state array from the device once, however many replicas (it read
    the species and image counts once a replica: on CUDA 2 R full-array copies a frame, the bulk of a
    64-replica sweep's recorder time), with the same snapshots as one replica at a time."""
    import warp as wp

    p = wl.Params(L=12.0, init_steps=0)
    ens = wl.Ensemble([p.replace(V0=v) for v in (1.0, 2.0, 3.0, 4.0, 5.0)], seeds=[0, 1, 2, 3, 4]).run(30)
    one = [ens.snapshot(r) for r in range(5)]
    calls = []
    real = wp.array.numpy

    def counting(self):
        calls.append(self.shape)
        return real(self)

    monkeypatch.setattr(wp.array, "numpy", counting)
    snaps = ens.snapshots()
    assert len(calls) <= 5, calls   # positions, velocities, species, images (and at most one more)
    for a, b in zip(snaps, one):
        assert np.array_equal(a.positions, b.positions) and np.array_equal(a.velocities, b.velocities)
        assert np.array_equal(a.species, b.species) and np.array_equal(a.images, b.images)
    snaps[0].species[0] = 7   # each snapshot owns its arrays
    assert ens.snapshot(0).species[0] != 7 and snaps[1].species[0] != 7
