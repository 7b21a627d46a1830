"""Checks of the stored arrest results (media/reproduction/results/arrest_t10000/): the summary against
the point files and series it summarises, and arrest_statistics.py's statistics against independent
references.  No simulation runs here."""

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "media" / "reproduction"))
import arrest_statistics as ars  # noqa: E402


def test_chi2_quantiles_match_tabulated_values():
    # tabulated chi-square quantiles (Abramowitz & Stegun, table 26.8)
    for q, dof, ref in ((0.975, 2, 7.3778), (0.025, 2, 0.050636), (0.975, 14, 26.119), (0.025, 12, 4.4038),
                        (0.5, 1, 0.45494)):
        assert ars._chi2_ppf(q, dof) == pytest.approx(ref, rel=2e-4)


def test_fisher_exact_on_the_tea_tasting_table_and_by_enumeration():
    assert ars.fisher_exact(3, 1, 1, 3) == pytest.approx(34 / 70)     # Fisher's lady tasting tea, two-sided
    assert ars.fisher_exact(4, 0, 0, 4) == pytest.approx(2 / 70)
    assert ars.fisher_exact(2, 2, 2, 2) == pytest.approx(1.0)


def test_wilson_interval_covers_at_the_nominal_rate():
    rng = np.random.default_rng(3)
    n, p = 16, 0.35
    hits = sum(lo <= p <= hi for lo, hi in (ars.wilson(int(k), n) for k in rng.binomial(n, p, 4000)))
    assert 0.93 <= hits / 4000 <= 0.99          # Wilson's coverage at n = 16 is close to 95 %
    assert ars.wilson(0, 16)[0] == 0.0 and ars.wilson(16, 16)[1] == 1.0


def test_lifetime_recovers_an_exponential_hazard_with_censoring():
    """Censored exponential stop times: the estimate is unbiased and its 95 % interval covers the
    true lifetime at about the nominal rate."""
    rng = np.random.default_rng(5)
    tau, t0, t_end, n, reps = 8000.0, 50.0, 10_000.0, 64, 400
    est, cover = [], 0
    for _ in range(reps):
        stop = t0 + rng.exponential(tau, n)
        lt = ars.lifetime([s for s in stop if s < t_end], n, t0, t_end)
        est.append(lt["tau"])
        cover += lt["tau_low"] <= tau <= lt["tau_high"]
    assert 0.92 <= cover / reps <= 0.985
    assert np.median(est) == pytest.approx(tau, rel=0.06)
    none = ars.lifetime([], 16, t0, t_end)
    assert none["tau"] == math.inf and none["tau_low"] == pytest.approx(2 * 16 * (t_end - t0) / 7.3778, rel=1e-3)


def test_stored_summary_is_the_one_the_point_files_give(tmp_path):
    results = ROOT / "media" / "reproduction" / "results" / "arrest_t10000"
    rows = ars.summarise(ars.load(str(results)))
    stored = json.loads((results / "summary.json").read_text())
    assert [(r["V0"], r["friction_ratio"], r["precision"], r["stopped"], r["runs"]) for r in rows] == \
           [(r["V0"], r["friction_ratio"], r["precision"], r["stopped"], r["runs"]) for r in stored]
    by = {(r["V0"], r["friction_ratio"], r["precision"]): r for r in rows}
    assert by[(5.0, 0.2, "float32")]["runs"] == 16 and by[(4.0, 1.0, "float32")]["stopped"] == 0
    # every stop time lies inside the run and after the start-up that flow_stop_time ignores
    assert all(50 < t <= r["t_end"] for r in rows for t in r["stop_times"])
    # the stored series agree: a run that stopped has u_d/V0 < 0.01 over its last 100 time units
    ser = ars.series(str(results))
    for (V0, fr, prec), pts in ars.load(str(results)).items():
        for p in pts:
            ud = ser[p["sweep"], p["key"] + "__drift_velocity"] / V0
            tail = ud[-10:].mean()
            assert (tail < 0.01) == (p["flow_stopped_at"] is not None), p["key"]
