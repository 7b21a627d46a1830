"""The engine and its two faces: trigger semantics of the one run loop, writers refusing an Ensemble
without a replica, per-replica checkpoints."""

import numpy as np
import pytest

import warplane as wl
from warplane import io
from warplane.analysis import OrderParameter, Recorder
from warplane.engine import Engine
from warplane.triggers import EveryTime, Periodic


@pytest.fixture(scope="module")
def start():
    p = wl.Params(L=10.0, V0=4.0, friction_ratio=0.5, init_steps=100)
    return p, wl.Simulation(p, seed=2).snapshot()


def fresh(start):
    p, snap = start
    return wl.Simulation.from_snapshot(p, snap)


# ---------------------------------------------------------------------------------- faces
def test_faces_share_the_engine_not_a_class():
    assert not issubclass(wl.Ensemble, wl.Simulation) and not issubclass(wl.Simulation, wl.Ensemble)
    ens = wl.Ensemble([wl.Params(L=10.0, init_steps=0)] * 2, seeds=[4, 5])
    sim = wl.Simulation(wl.Params(L=10.0, init_steps=0), seed=4)
    assert isinstance(ens.engine, Engine) and isinstance(sim.engine, Engine)
    assert not isinstance(ens, wl.Simulation)
    assert ens.engine.R == 2 and sim.engine.R == 1
    assert isinstance(sim.params, wl.Params) and isinstance(sim.seed, int)
    assert isinstance(ens.params, list) and ens.params == ens.params_list and ens.seeds == [4, 5]
    assert isinstance(sim.order_parameter(), float) and ens.order_parameter().shape == (2,)
    assert isinstance(sim.kinetic_energy(), float) and ens.kinetic_energy().shape == (2,)
    # replica 0 of the ensemble is the simulation of the same seed
    assert ens.thermo()["potential_energy"][0] == sim.thermo()["potential_energy"]
    with pytest.raises(ValueError, match="Ensemble.from_state_dict"):
        wl.Simulation.from_state_dict(ens.state_dict())
    assert not hasattr(wl.Ensemble, "from_snapshots")


# ---------------------------------------------------------------------------------- triggers
def test_periodic_fires_at_multiples_of_the_absolute_step_never_at_the_start(start):
    sim = fresh(start)
    seen = []
    sim.attach(lambda s: seen.append(s.step), Periodic(7))
    sim.run(0)
    sim.run(10)
    sim.run(25)
    assert seen == [7, 14, 21, 28, 35]
    sim.run(0)                    # a run of 0 steps fires nothing, also not at a multiple
    assert seen == [7, 14, 21, 28, 35]


def test_every_k_is_periodic_and_every_time_is_converted_with_dt(start):
    sim = fresh(start)
    a, b, c, d = [], [], [], []
    sim.attach(lambda s: a.append(s.step), every=5)
    sim.attach(lambda s: b.append(s.step), Periodic(5))
    sim.attach(lambda s: c.append(s.step), EveryTime(0.005))     # dt = 0.001: every 5 steps
    sim.attach(lambda s: d.append(s.step), 5)                    # attach(callback, k) as before triggers
    sim.run(20)
    assert a == b == c == d == [5, 10, 15, 20]
    assert EveryTime(0.25).bind(0.001) == Periodic(250)


def test_every_time_not_a_whole_number_of_steps_is_refused(start):
    sim = fresh(start)
    with pytest.raises(ValueError, match="interval = 0.0015 is not a whole number of time steps"):
        sim.attach(lambda s: None, EveryTime(0.0015))
    with pytest.raises(ValueError, match="interval"):
        EveryTime(0.0)
    with pytest.raises(ValueError, match="every_steps"):
        Periodic(0)
    with pytest.raises(ValueError, match="exactly one of trigger"):
        sim.attach(lambda s: None, Periodic(2), every=2)
    with pytest.raises(ValueError, match="trigger must be"):
        sim.attach(lambda s: None, "5")
    with pytest.raises(ValueError, match="every must be an integer >= 1"):
        sim.attach(lambda s: None, 0)


def test_operations_at_the_same_step_fire_in_attach_order(start):
    sim = fresh(start)
    log = []
    sim.attach(lambda s: log.append(("a", s.step)), every=2)
    sim.attach(lambda s: log.append(("b", s.step)), every=3)
    sim.attach(lambda s: log.append(("c", s.step)), every=2)
    sim.run(6)
    assert log == [("a", 2), ("c", 2), ("b", 3), ("a", 4), ("c", 4), ("a", 6), ("b", 6), ("c", 6)]


def test_detach_and_attach_during_a_run(start):
    sim = fresh(start)
    log = []

    def late(s):
        log.append(("late", s.step))

    def b(s):
        log.append(("b", s.step))

    def a(s):
        log.append(("a", s.step))
        if s.step == 4:
            s.detach(b)                  # b, due at this step after a, does not fire any more
            s.attach(late, every=2)      # first fires at its next event after step 4
            s.detach(a)                  # a detaches itself: it has fired at 4, not again

    sim.attach(a, every=2)
    sim.attach(b, every=2)
    sim.run(8)
    assert log == [("a", 2), ("b", 2), ("a", 4), ("late", 6), ("late", 8)]
    assert [op for op, _ in sim.engine.attached] == [late]


def test_an_operation_that_raises_stops_the_run_at_its_step(start):
    sim = fresh(start)
    log = []

    def boom(s):
        if s.step == 6:
            raise RuntimeError("disk full")

    sim.attach(lambda s: log.append(("first", s.step)), every=3)
    sim.attach(boom, every=2)
    sim.attach(lambda s: log.append(("after", s.step)), every=3)
    with pytest.raises(RuntimeError, match="disk full") as err:
        sim.run(20)
    assert sim.step == 6
    assert log == [("first", 3), ("after", 3), ("first", 6)]   # the rest of step 6 did not fire
    assert any("at step 6" in note for note in err.value.__notes__)
    # the run can go on from there
    sim.detach(boom)
    sim.run(3)
    assert sim.step == 9 and log[-2:] == [("first", 9), ("after", 9)]


def test_until_is_polled_after_each_event(start):
    sim = fresh(start)
    seen = []
    sim.attach(lambda s: seen.append(s.step), every=10)
    sim.run(100, until=lambda: sim.step >= 30)
    assert sim.step == 30 and seen == [10, 20, 30]


def test_attached_operations_leave_the_trajectory_unchanged(start):
    plain = fresh(start).run(300).snapshot()
    sim = fresh(start)
    sim.attach(lambda s: s.thermo(), every=7)
    sim.attach(lambda s: s.snapshot(), EveryTime(0.05))
    b = sim.run(300).snapshot()
    assert np.array_equal(plain.positions, b.positions) and np.array_equal(plain.velocities, b.velocities)


def test_ensemble_operations_get_the_ensemble():
    ens = wl.Ensemble([wl.Params(L=10.0, init_steps=0)] * 2)
    got = []
    ens.attach(lambda e: got.append((e, e.step)), every=5)
    ens.run(10)
    assert got == [(ens, 5), (ens, 10)]


# ---------------------------------------------------------------------------------- writers
@pytest.fixture(scope="module")
def ens():
    base = wl.Params(L=10.0, V0=4.0, init_steps=50)
    return wl.Ensemble([base, base.replace(V0=2.0, friction_ratio=0.2)], seeds=[1, 2]).run(20)


def test_gsd_writer_refuses_an_ensemble_without_a_replica(ens, tmp_path):
    with pytest.raises(ValueError, match="replica"):
        io.GSDWriter(tmp_path / "a.gsd", ens)
    with pytest.raises(ValueError, match="replica must be an integer in"):
        io.GSDWriter(tmp_path / "a.gsd", ens, replica=2)
    with io.GSDWriter(tmp_path / "b.gsd", ens, replica=1) as w:
        w.write()
    snap, log = io.read_frame(tmp_path / "b.gsd")
    assert np.allclose(snap.positions, ens.snapshot(1).positions, atol=1e-5)
    assert log["potential_energy"] == ens.thermo()["potential_energy"][1]
    with io.GSDWriter(tmp_path / "c.gsd", ens.params[0]) as w:
        with pytest.raises(ValueError, match="replica"):
            w.write(ens)
        w.write(ens, replica=0)


def test_movie_capture_refuses_an_ensemble_without_a_replica(ens, tmp_path):
    from warplane.render import MovieWriter

    movie = MovieWriter(tmp_path / "m.gif")
    with pytest.raises(ValueError, match="replica"):
        movie.capture(ens)
    movie.abort()


def test_recorder_of_an_ensemble(ens):
    rec = Recorder(ens, every=10, record_initial=True)       # all replicas: rows of arrays
    assert rec["order_parameter"].shape == (1, 2)
    rec.detach()
    with pytest.raises(ValueError, match="replica"):
        Recorder(ens, every=10, accumulators=[OrderParameter()])
    one = Recorder(ens, every=10, replica=1, accumulators=[OrderParameter()])
    assert one["potential_energy"][0] == ens.thermo()["potential_energy"][1]
    one.detach()


def test_checkpoint_of_one_replica_continues_it_bitwise(ens, tmp_path):
    io.save_checkpoint(ens, tmp_path / "all.npz")
    io.save_checkpoint(ens, tmp_path / "one.npz", replica=1)
    whole = io.load_checkpoint(tmp_path / "all.npz")
    one = io.load_checkpoint(tmp_path / "one.npz")
    assert isinstance(whole, wl.Ensemble) and whole.R == 2
    assert isinstance(one, wl.Simulation) and one.params == ens.params[1] and one.seed == 2
    whole.run(200)
    one.run(200)
    a, b = whole.snapshot(1), one.snapshot()
    assert np.array_equal(a.positions, b.positions) and np.array_equal(a.velocities, b.velocities)


def test_load_state_in_place_continues_bit_for_bit_and_keeps_the_attached_operations():
    """Engine.load_state puts a saved state back into the same engine: the run from it equals the run
    that went on from the save, bit for bit, the attached operation still fires, and a state of
    another shape is refused by name."""
    import numpy as np
    import warplane as wl

    p = wl.Params(L=12.0, V0=5.0, friction_ratio=0.2, init_steps=50)
    sim = wl.Simulation(p, seed=2)
    calls = []
    sim.attach(lambda s: calls.append(s.step), every=50)
    sim.run(100)
    saved = sim.state_dict()
    sim.run(150)
    ref = sim.snapshot()
    sim.engine.switch_params([p.replace(V0=2.0)])   # the live parameters may differ from the state's
    sim.engine.load_state(saved)
    assert sim.step == 100 and sim.params.V0 == 5.0
    calls.clear()
    sim.run(150)
    assert calls == [150, 200, 250]
    got = sim.snapshot()
    assert np.array_equal(got.positions, ref.positions) and np.array_equal(got.velocities, ref.velocities)
    other = wl.Simulation(p.replace(L=14.0), seed=2).state_dict()
    with pytest.raises(ValueError, match="'L'"):
        sim.engine.load_state(other)
    with pytest.raises(ValueError, match="not a warplane state"):
        sim.engine.load_state({"format": "x"})
