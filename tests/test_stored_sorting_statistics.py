"""Checks of the stored sorting-statistics results (media/reproduction/results/sorting_statistics*/):
sorted and unsorted runs agree statistically, and sorting_statistics.py's Welch t and bookkeeping
against hand computations.  No simulation runs here (sorting_statistics.py makes the stored runs)."""

import json
import math
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "media" / "reproduction"))
import sorting_statistics as ss  # noqa: E402


def test_welch_t_by_hand():
    a, b = [1.0, 2.0, 3.0, 4.0], [2.0, 4.0, 6.0]
    # means 2.5 and 4; variances (ddof 1) 5/3 and 4
    assert ss.welch(a, b) == pytest.approx((2.5 - 4.0) / math.sqrt(5 / 3 / 4 + 4 / 3), rel=1e-12)


def test_permutation_and_fisher_p_by_enumeration():
    # all 70 splits of 4 + 4: only the observed split and its mirror are as extreme
    assert ss.permutation_p([0, 0, 0, 0], [1, 1, 1, 1]) == pytest.approx(2 / 70)
    assert ss.permutation_p([1.0, 2.0, 3.0], [1.0, 2.0, 3.0]) == 1.0
    assert ss.fisher_p(3, 4, 1, 4) == pytest.approx(34 / 70)     # Fisher's tea tasting, two-sided
    assert ss.fisher_p(0, 8, 3, 8) == pytest.approx(0.2)          # 2 * C(8,3) / C(16,3) = 112 / 560


def test_compare_pairs_the_same_seeds_and_scales_the_drift():
    def res(phi, ud, fr, seed):
        return {"V0": 4.0, "friction_ratio": fr, "seed": seed, "order_parameter": phi, "drift_velocity": ud}

    plain = [res(0.5 + 0.01 * s, 2.0 + 0.1 * s, fr, s) for fr in (0.2, 1.0) for s in range(3)]
    srt = [res(0.5 + 0.01 * s, 2.0 + 0.1 * s + (0.05 if s == 2 else 0.0), fr, s) for fr in (0.2, 1.0) for s in range(3)]
    rows = ss.compare(plain, srt)
    assert [(r["friction_ratio"], r["seeds"]) for r in rows] == [(0.2, 3), (1.0, 3)]
    r = rows[0]
    assert r["order_parameter"]["welch_t"] == 0.0 and r["order_parameter"]["identical_runs"] == 3
    assert r["drift_velocity"]["unsorted_mean"] == pytest.approx(2.1 / 4.0)
    assert r["drift_velocity"]["identical_runs"] == 2 and r["drift_velocity"]["welch_t"] > 0


def _stored(name):
    return json.loads((ROOT / "media/reproduction/results" / name / "sorting_statistics.json").read_text())


@pytest.mark.parametrize("name", ["sorting_statistics", "sorting_statistics_V10"])
def test_stored_statistics_are_those_of_the_stored_seed_values(name):
    for r in _stored(name)["rows"]:
        for key in ("order_parameter", "drift_velocity"):
            d = r[key]
            assert len(d["sorted"]) == len(d["unsorted"]) == r["seeds"] >= 8
            assert d["permutation_p"] == pytest.approx(ss.permutation_p(d["sorted"], d["unsorted"]))
            assert d["welch_t"] == pytest.approx(ss.welch(d["sorted"], d["unsorted"]))
            assert d["identical_runs"] < r["seeds"]      # the sort did change the trajectories
        V0 = _stored(name).get("V0", 4.0)
        f = r["flowing"]
        assert f["unsorted"] == sum(v >= 0.01 for v in r["drift_velocity"]["unsorted"])
        assert f["sorted"] == sum(v >= 0.01 for v in r["drift_velocity"]["sorted"]) and V0 > 0


def test_stored_sorted_and_unsorted_runs_flow_equally_often_at_V0_4():
    """At V0 = 4 (L = 20) runs flow or jam (a bimodal outcome): the fraction that flows agrees."""
    rows = _stored("sorting_statistics")["rows"]
    for r in rows:
        assert r["flowing"]["fisher_p"] >= 0.01
    pooled = [sum(r["flowing"][k] for r in rows) for k in ("unsorted", "sorted")]
    n = sum(r["seeds"] for r in rows)
    assert ss.fisher_p(pooled[1], n, pooled[0], n) >= 0.05


def test_stored_sorted_and_unsorted_runs_agree_where_every_run_flows():
    """At V0 = 10 (L = 20) the averages agree: every permutation p and Fisher p >= 0.01."""
    for r in _stored("sorting_statistics_V10")["rows"]:
        assert r["flowing"]["fisher_p"] >= 0.01
        for key in ("order_parameter", "drift_velocity"):
            assert r[key]["permutation_p"] >= 0.01, (r["friction_ratio"], key, r[key]["permutation_p"])
