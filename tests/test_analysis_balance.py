"""Per-point energy balance (warplane.analysis.point_energy_balance).

Against an independent numpy computation from snapshots taken at the same steps as the recorded
thermo rows, and against the conservation identity dE/dt = W' - Q'_hk - Q'_ex of eq. (ene) over a
short, densely sampled run.
"""

import numpy as np
import pytest

import warplane as wl
from warplane.analysis import ENERGY_FIELDS, pair_potential_energy, point_energy_balance

P = wl.Params(L=10.0, V0=5.0, friction_ratio=0.5, init_steps=300)


@pytest.fixture(scope="module")
def run():
    sim = wl.Simulation(P, device="cpu", seed=3)
    rows, snaps = [], []

    def record(s):
        rows.append(s.thermo())
        snaps.append(s.snapshot())

    record(sim)
    sim.attach(record, every=2)
    sim.run(800)
    return {k: np.array([r[k] for r in rows]) for k in rows[0]}, snaps


def test_matches_a_direct_numpy_computation_from_snapshots(run):
    series, snaps = run
    t_min = 0.6
    got = point_energy_balance(series, P, t_min=t_min)
    assert set(got) == set(ENERGY_FIELDS)
    w = [s for s in snaps if s.time >= t_min - 1e-9]
    ax, ay, V0, N = P.ax, P.ax * P.friction_ratio, P.V0, P.N
    work, hk, ex_x, ex_y = [], [], [], []
    for s in w:
        u, v, sp = s.velocities[:, 0], s.velocities[:, 1], s.species.astype(float)
        ud = np.sum(sp * u) / N
        work.append(ax * V0 * ud)
        hk.append(ax * ud ** 2)
        ex_x.append(ax * np.sum((u - sp * ud) ** 2) / N)
        ex_y.append(ay * np.sum(v ** 2) / N)
    ref = {"work_rate": np.mean(work), "housekeeping_rate": np.mean(hk), "excess_rate_x": np.mean(ex_x),
           "excess_rate_y": np.mean(ex_y)}
    ref["excess_rate"] = ref["excess_rate_x"] + ref["excess_rate_y"]
    ref["excess_share_y"] = ref["excess_rate_y"] / ref["excess_rate"]
    e = [0.5 * np.sum(s.velocities ** 2) + pair_potential_energy(s, P) for s in (w[0], w[-1])]
    ref["energy_drift"] = (e[1] - e[0]) / (N * (w[-1].time - w[0].time))
    for k, val in ref.items():
        assert got[k] == pytest.approx(val, rel=1e-9, abs=1e-12), k


def test_energy_drift_equals_the_mean_supply(run):
    """Over a densely sampled window, [E(t1) - E(t0)] / (t1 - t0) = <W' - Q'> (trapezoid of the rates)."""
    series, _ = run
    t_min, t_max = 0.1, 0.8          # the run is far from steady here: E changes fast, a strict check
    got = point_energy_balance(series, P, t_min=t_min, t_max=t_max)
    m = (series["time"] >= t_min - 1e-9) & (series["time"] <= t_max + 1e-9)
    t = series["time"][m]
    supply = []
    for k in range(len(series["time"])):
        one = {key: series[key][k:k + 1] for key in series}
        r = point_energy_balance(one, P, t_min=series["time"][k])
        supply.append(r["work_rate"] - r["housekeeping_rate"] - r["excess_rate"])
    f = np.array(supply)[m]
    trapezoid = np.sum(0.5 * np.diff(t) * (f[1:] + f[:-1])) / (t[-1] - t[0])
    assert abs(got["energy_drift"]) > 0.05                  # E does change
    assert got["energy_drift"] == pytest.approx(trapezoid, rel=0.01)
    # the plain window mean of the rates differs from the trapezoid by O(1 / samples)
    assert got["work_rate"] - got["housekeeping_rate"] - got["excess_rate"] == pytest.approx(trapezoid, rel=0.05)


def test_static_box_and_validation(run):
    series, _ = run
    still = {k: np.asarray(v) for k, v in series.items()}
    still = {**still, "kinetic_energy_x": 0 * still["kinetic_energy_x"], "kinetic_energy_y": 0 * still["kinetic_energy_y"],
             "drift_velocity": 0 * still["drift_velocity"]}
    r = point_energy_balance(still, P, t_min=0.5)
    assert r["work_rate"] == 0.0 and r["excess_rate"] == 0.0 and r["excess_share_y"] is None
    one = {k: v[-1:] for k, v in series.items()}
    assert point_energy_balance(one, P, t_min=0.0)["energy_drift"] is None
    no_e = {k: v for k, v in series.items() if k not in ("total_energy", "potential_energy")}
    r = point_energy_balance(no_e, P, t_min=0.5)
    assert r["energy_drift"] is None and r["work_rate"] == point_energy_balance(series, P, t_min=0.5)["work_rate"]
    with pytest.raises(ValueError, match="no samples in the window"):
        point_energy_balance(series, P, t_min=5.0)
    with pytest.raises(ValueError, match="t_min must be a finite time"):
        point_energy_balance(series, P, t_min=float("nan"))
    with pytest.raises(ValueError, match="missing the series"):
        point_energy_balance({"time": series["time"], "total_energy": series["time"]}, P, t_min=0.0)


def test_from_a_point_files_stored_means_equals_the_series_balance():
    """energy_balance_from_means on what an older point file stores (u_d mean and std, T_x, T_y over
    the window) gives the balance point_energy_balance takes from the series, to round-off: the same
    samples, by the identities Q'_ex,x / N = 2 a_x T_x / m, Q'_ex,y / N = 2 a_y T_y / m and
    <u_d^2> = <u_d>^2 + std^2 (mass 2 and a_x = 3, so that a missing factor shows)."""
    from warplane.analysis import energy_balance_from_means
    from warplane.sweep import BatchSettings, StatePoint, run_points

    p = wl.Params(L=10.0, V0=4.0, friction_ratio=0.5, ax=3.0, mass=2.0, init_steps=200)
    (r,) = run_points([StatePoint(p, 1)], BatchSettings("cpu", 1000, 20, 0.4))
    got = energy_balance_from_means(p, r["drift_velocity"], r["drift_velocity_std"], r["temperature_x"],
                                    r["temperature_y"])
    assert set(got) == set(ENERGY_FIELDS) and got["energy_drift"] is None and r["energy_drift"] is not None
    for k in ENERGY_FIELDS[:-1]:
        assert got[k] == pytest.approx(r[k], rel=1e-9, abs=1e-12), k
    assert r["work_rate"] > 0 and r["excess_rate_y"] > 0
    # a point file's balance: the stored fields as they are, else derived from its means
    from warplane.analysis import stored_energy_balance

    assert stored_energy_balance(r) == ({k: r[k] for k in ENERGY_FIELDS}, False)
    older = {k: v for k, v in r.items() if k not in ENERGY_FIELDS}
    assert stored_energy_balance(older) == (got, True)
    with pytest.raises(ValueError, match=r"has no energy balance and lacks \['temperature_y'\]"):
        stored_energy_balance({k: v for k, v in older.items() if k != "temperature_y"})
    with pytest.raises(ValueError, match="temperature_x must be a finite number"):
        energy_balance_from_means(p, 0.1, 0.0, None, 1.0)
    with pytest.raises(ValueError, match="drift_velocity_std must be >= 0"):
        energy_balance_from_means(p, 0.1, -1.0, 1.0, 1.0)
