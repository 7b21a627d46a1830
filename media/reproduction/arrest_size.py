"""Arrest as a function of the box: stops for good, stalls and restarts at (4, 0) and (5, 0.2) against L.

    python media/reproduction/arrest_size.py [--json results/arrest_size.json] [--figure arrest_size.png]

Reads the stored t = 10^4 runs of (4, 0) and (5, 0.2), float32, a u_d row every t = 1: L = 40, 56, 114,
226 (``results/arrest_size_t10000/``), L = 80 (``results/arrest_t10000/``), L = 120 and 160
(``results/box_L*_t10000/``, seeds 0-7 and 8-15), and the L = 40 runs to t = 2000 at (4, 0.5), (4, 1), (5, 0.5), (5, 1)
(``results/arrest_L40_t2000/``); a folder not stored yet is left out (and named in the output).

For each run the stalls of :func:`stalls.stalls` (u_d / V0 averaged over the preceding 50 time units
below FLOW_MIN = 0.01 after the run first flowed; a stall that ends is a restart, the last one, if
it reaches the end, the permanent stop).  Per state point and L:

* the fraction stopped for good by t_end, with its 95 % Wilson interval;
* the rates per unit of flowing time: stalls (every stall onset, the permanent one included), stops
  for good (the hazard of the permanent stop), and restarts per unit of stalled time; each with the
  exact 95 % interval of a Poisson count;
* constant hazard against a lag: the exponential model of the permanent stop times from the start of
  the flow (t = 100, the first time a stall can be seen) against the same with a lag d (no stop before
  100 + d; maximum likelihood d = the first stop), with censoring at t_end; the likelihood-ratio
  statistic 2 Delta log L and its p-value against chi^2(1) (approximate: d sits on the boundary of
  its range).

Across L: the stop hazard fitted as a power law lambda = A (L / 80)^-alpha and as an exponential
lambda = A exp(-(L - 80) / ell), by Poisson maximum likelihood on the stops and flowing times of the
boxes; both fits' log-likelihoods (the same number of parameters: the larger wins) and their
parameters with profile-likelihood 95 % intervals.
"""

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parents[1]))
import arrest_statistics as ars  # noqa: E402
from stalls import stalls  # noqa: E402
from stored import load_points  # noqa: E402

RES = HERE / "results"
POINTS = ((4.0, 0.0), (5.0, 0.2))
FOLDERS = [RES / "arrest_size_t10000" / "arrest_size_V4_t10000", RES / "arrest_size_t10000" / "arrest_size_V5_t10000",
           RES / "arrest_t10000" / "arrest_V4_t10000", RES / "arrest_t10000" / "arrest_V5_t10000",
           *sorted(RES.glob("box_L*_t10000/box_*")),
           *sorted(p for p in RES.glob("arrest_size_t10000/arrest_size_*")   # L = 226, once stored
                   if p.name not in ("arrest_size_V4_t10000", "arrest_size_V5_t10000"))]
L40 = RES / "arrest_L40_t2000" / "arrest_L40_t2000"
FLOW_FROM = 100.0  # the first time a stall can be seen: 50 of start-up and a 50-long window


def wilson(k: int, n: int) -> list:
    """The 95 % Wilson interval of k / n (arrest_statistics.wilson), as a list."""
    return list(ars.wilson(k, n))


def poisson_interval(k: int) -> list:
    """Exact (Garwood) 95 % interval of a Poisson mean from a count k: [chi2(0.025, 2k) / 2,
    chi2(0.975, 2k + 2) / 2], the quantiles of arrest_statistics (its lifetime's interval)."""
    return [0.0 if k == 0 else ars._chi2_ppf(0.025, 2 * k) / 2, ars._chi2_ppf(0.975, 2 * k + 2) / 2]


def chi2_1_sf(x: float) -> float:
    """P(chi^2(1) > x)."""
    return math.erfc(math.sqrt(max(x, 0.0) / 2.0))


def runs_of(folder: Path, t_end: float | None = None):
    z = np.load(folder / "series.npz")
    out = []
    for p in load_points(folder):
        if p.get("precision", "float32") != "float32":
            continue
        k = p["key"]
        t, ud = z[f"{k}__time"], z[f"{k}__drift_velocity"]
        st = stalls(t, ud, p["V0"])
        end = float(t[-1])
        stop = st[-1][0] if st and st[-1][1] is None else None
        flowing = end - FLOW_FROM - sum(((b if b is not None else end) - a) for a, b in st)
        stalled = sum(((b if b is not None else end) - a) for a, b in st if b is not None)
        out.append(dict(V0=p["V0"], friction_ratio=p["friction_ratio"], L=p["L"], seed=p["seed"],
                        t_end=end, stalls=len(st), restarts=sum(1 for s in st if s[1] is not None),
                        stop=stop, flowing_time=flowing, stalled_time=stalled,
                        stall_list=[[a, b] for a, b in st]))
    return out


def lag_test(stops, censored_n: int, t_end: float):
    """Exponential from FLOW_FROM against exponential after a lag; stops = permanent stop times."""
    k = len(stops)
    if k < 2:
        return None
    s = np.asarray(stops) - FLOW_FROM
    T0 = s.sum() + censored_n * (t_end - FLOW_FROM)
    lam0 = k / T0
    ll0 = k * math.log(lam0) - lam0 * T0
    d = float(s.min())
    T1 = (s - d).sum() + censored_n * (t_end - FLOW_FROM - d)
    lam1 = k / T1
    ll1 = k * math.log(lam1) - lam1 * T1
    stat = 2 * (ll1 - ll0)
    return dict(stops=k, rate_no_lag=lam0, lag=d, rate_after_lag=lam1, lr_statistic=stat,
                p_value_chi2_1=chi2_1_sf(stat))


def summarise(runs):
    n = len(runs)
    stops = [r["stop"] for r in runs if r["stop"] is not None]
    k = len(stops)
    Tf = sum(r["flowing_time"] for r in runs)
    Ts = sum(r["stalled_time"] for r in runs)
    nst = sum(r["stalls"] for r in runs)
    nre = sum(r["restarts"] for r in runs)
    t_end = max(r["t_end"] for r in runs)
    rate = lambda c, T: [c / T if T > 0 else math.nan, *[x / T if T > 0 else math.nan for x in poisson_interval(c)]]
    return dict(runs=n, stopped_for_good=k, fraction_stopped=k / n, fraction_interval=wilson(k, n),
                stop_times=sorted(stops), flowing_time=Tf, stalled_time=Ts, stalls=nst, restarts=nre,
                runs_with_a_restart=sum(1 for r in runs if r["restarts"]),
                stop_rate=rate(k, Tf), stall_rate=rate(nst, Tf), restart_rate=rate(nre, Ts) if Ts > 0 else None,
                lag_test=lag_test(stops, n - k, t_end), t_end=t_end)


def fit_rate_vs_L(rows):
    """Poisson ML of stops_L ~ Poisson(lambda(L) T_L) for the power law and the exponential in L."""
    L = np.array([r["L"] for r in rows], float)
    k = np.array([r["stopped_for_good"] for r in rows], float)
    T = np.array([r["flowing_time"] for r in rows], float)
    if len(rows) < 3 or k.sum() < 2:
        return None
    out = {}
    for name, shape, grid in (("power_law", lambda b: (L / 80.0) ** (-b), np.linspace(-5, 15, 8001)),
                              ("exponential", lambda b: np.exp(-(L - 80.0) * b), np.linspace(-0.05, 0.2, 8001))):
        ll = []
        for b in grid:
            g = shape(b)
            A = k.sum() / (g * T).sum()
            mu = A * g * T
            ll.append(float(np.sum(k * np.log(np.where(mu > 0, mu, 1e-300)) - mu)))
        ll = np.array(ll)
        i = int(np.argmax(ll))
        inside = grid[ll >= ll[i] - 1.92]   # profile likelihood, 95 %
        b = float(grid[i])
        A = float(k.sum() / (shape(b) * T).sum())
        if name == "power_law":
            out[name] = dict(A_at_L80=A, alpha=b, alpha_interval=[float(inside.min()), float(inside.max())],
                             log_likelihood=float(ll[i]), at_grid_edge=bool(i in (0, len(grid) - 1)))
        else:
            ell = 1.0 / b if b > 0 else math.inf
            out[name] = dict(A_at_L80=A, inverse_length=b, inverse_length_interval=[float(inside.min()), float(inside.max())],
                             length=ell, log_likelihood=float(ll[i]), at_grid_edge=bool(i in (0, len(grid) - 1)))
    out["preferred"] = max(("power_law", "exponential"), key=lambda m: out[m]["log_likelihood"])
    out["log_likelihood_difference"] = abs(out["power_law"]["log_likelihood"] - out["exponential"]["log_likelihood"])
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", default=str(RES / "arrest_size.json"))
    ap.add_argument("--figure", default=str(HERE / "arrest_size.png"))
    a = ap.parse_args(argv)
    runs, missing = [], []
    for f in FOLDERS:
        if (f / "points.json").exists():
            runs += runs_of(f)
        else:
            missing.append(str(f.relative_to(HERE)))
    out = {"flow_from": FLOW_FROM, "missing_folders": missing, "points": {}}
    for V0, fr in POINTS:
        rows = []
        for L in sorted({r["L"] for r in runs if (r["V0"], r["friction_ratio"]) == (V0, fr)}):
            sel = [r for r in runs if (r["V0"], r["friction_ratio"], r["L"]) == (V0, fr, L)]
            rows.append(dict(L=L, **summarise(sel)))
        out["points"][f"{V0:g},{fr:g}"] = dict(by_L=rows, fit=fit_rate_vs_L(rows))
    if (L40 / "points.json").exists():
        r40 = runs_of(L40)
        out["L40_t2000"] = {f"{V0:g},{fr:g}": summarise([r for r in r40 if (r["V0"], r["friction_ratio"]) == (V0, fr)])
                            for V0, fr in sorted({(r["V0"], r["friction_ratio"]) for r in r40})}
    else:
        missing.append(str(L40.relative_to(HERE)))
    for key, pt in out["points"].items():
        print(f"({key}):")
        for r in pt["by_L"]:
            lo, hi = r["fraction_interval"]
            lt = r["lag_test"]
            print(f"  L = {r['L']:g}: {r['stopped_for_good']}/{r['runs']} stop for good ({lo:.2f}-{hi:.2f}), "
                  f"stop rate {r['stop_rate'][0]:.2e}/t, stalls {r['stalls']} ({r['stall_rate'][0]:.2e}/t), "
                  f"restarts {r['restarts']}" + (f", lag {lt['lag']:.0f}, LR {lt['lr_statistic']:.2f} p = {lt['p_value_chi2_1']:.3f}" if lt else ""))
        if pt["fit"]:
            f = pt["fit"]
            print(f"  fit: power law alpha = {f['power_law']['alpha']:.2f} {f['power_law']['alpha_interval']}, "
                  f"logL {f['power_law']['log_likelihood']:.2f}; exponential 1/ell = {f['exponential']['inverse_length']:.4f} "
                  f"{f['exponential']['inverse_length_interval']}, logL {f['exponential']['log_likelihood']:.2f}")
    for key, s in out.get("L40_t2000", {}).items():
        print(f"L = 40, t = 2000, ({key}): {s['stopped_for_good']}/{s['runs']} stop for good {s['fraction_interval']}, "
              f"{s['stalls']} stalls, {s['restarts']} restarts")
    if missing:
        print("not stored (left out):", ", ".join(missing))
    if a.json:
        Path(a.json).write_text(json.dumps(out, indent=1) + "\n")
        print(f"wrote {a.json}")
    if a.figure:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, ax = plt.subplots(1, 2, figsize=(9, 3.6))
        for (key, pt), c in zip(out["points"].items(), ("C0", "C3")):
            L = np.array([r["L"] for r in pt["by_L"]])
            fr = np.array([r["fraction_stopped"] for r in pt["by_L"]])
            ci = np.array([r["fraction_interval"] for r in pt["by_L"]])
            ax[0].errorbar(L, fr, yerr=[fr - ci[:, 0], ci[:, 1] - fr], fmt="o-", color=c, capsize=3, label=f"({key})")
            rate = np.array([r["stop_rate"] for r in pt["by_L"]])
            ok = rate[:, 0] > 0
            ax[1].errorbar(L[ok], rate[ok, 0], yerr=[rate[ok, 0] - rate[ok, 1], rate[ok, 2] - rate[ok, 0]], fmt="o",
                           color=c, capsize=3, label=f"({key}) stops for good")
            st = np.array([r["stall_rate"] for r in pt["by_L"]])
            seen = st[:, 0] > 0   # a box without a stall has no point on the log scale
            ax[1].plot(L[seen], st[seen, 0], "s--", color=c, mfc="none", label=f"({key}) stalls")
            if pt["fit"]:
                f = pt["fit"]["power_law"]
                Lf = np.linspace(L.min(), L.max(), 100)
                ax[1].plot(Lf, f["A_at_L80"] * (Lf / 80) ** (-f["alpha"]), ":", color=c)
                e = pt["fit"]["exponential"]
                ax[1].plot(Lf, e["A_at_L80"] * np.exp(-(Lf - 80) * e["inverse_length"]), "-.", color=c, lw=0.8)
        ax[0].set(xlabel="L", ylabel="fraction stopped for good by t = $10^4$", ylim=(-0.02, 1.02))
        ax[1].set(xlabel="L", ylabel="rate per unit flowing time", xscale="log", yscale="log", ylim=(3e-6, 1e-3))
        ax[0].legend(fontsize=8)
        ax[1].legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(a.figure, dpi=110)
        print(f"wrote {a.figure}")
    return out


if __name__ == "__main__":
    main()
