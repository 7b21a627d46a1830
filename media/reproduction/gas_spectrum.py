"""The velocity spectrum S_y(k) per run, the active-turbulence candidate for the gas criterion.

    python media/reproduction/gas_spectrum.py SCRATCH [SCRATCH ...] [--stride 1]
        [--out media/reproduction/results/gas_criterion] [--figure media/reproduction/gas_spectrum.png]

SCRATCH: output directories of ``run_gas_criterion.py`` (the frames of the runs in docs/reproduction.md,
"The gas-like phase"; scratch, not stored).  For every run: ``analysis.VelocitySpectrum`` of the
transverse velocity over its frames (every ``--stride``-th; wavelengths down to 1 sigma): the shell
means S(|k|), and band means over fixed wavelengths 1-2, 2-4, 4-8, 8-16, 16-32 sigma with their null
errors (independent velocities give 1 in every band, at any L); the share of <v_y^2> in the box's
longest modes (shell 1, wavelengths L and L / sqrt 2: 8 modes, so 8 / N for independent velocities); the run's phase and kappa (2 sigma cells)
from ``results/gas_criterion/gas_criterion.json`` where it lists the same run and window.  Writes
``OUT/spectrum.json``, prints a table, draws the figure: left, S_y(k) of the turbulence-like (4, 0) and
of the hot (20, 1) at each L; right, the band means of the 4-8 and 8-16 sigma bands against L per
state point.
"""

import argparse
import ast
import json
import os
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", ".."))
import warplane as wl  # noqa: E402
from warplane.analysis import velocity_spectrum  # noqa: E402
from warplane.io import atomic_write  # noqa: E402

HERE = Path(__file__).resolve().parent
BANDS = ((1.0, 2.0), (2.0, 4.0), (4.0, 8.0), (8.0, 16.0), (16.0, 32.0))


def analyse_run(path, stride: int = 1, known=None) -> dict:
    """The spectrum of one run file of ``run_gas_criterion.py``; ``known``: gas_criterion.json's rows
    by (key, average_from, t_end), for the phase and kappa."""
    z = np.load(path)
    params = wl.Params.from_dict(ast.literal_eval(str(z["params"])))
    times = z["frame_time"]
    frames = [wl.Snapshot(z["frame_positions"][i], z["frame_velocities"][i], z["species"], params.L, times[i])
              for i in range(0, len(times), stride)]
    s = velocity_spectrum(frames, wavelength_min=1.0)
    key = Path(path).stem
    t_end = float(z["series__time"][-1])
    row = {"key": key, "V0": params.V0, "friction_ratio": params.friction_ratio, "L": params.L, "seed": int(z["seed"]),
           "average_from": float(times[0]), "t_end": t_end, "frames": s.n_frames,
           "k": [round(float(v), 6) for v in s.k], "shell_spectrum": [round(float(v), 5) for v in s.shell_spectrum],
           "shell_modes": [int(v) for v in s.shell_modes], "bands": {},
           # the share of <v_y^2> in the box's longest modes (shell 1: wavelengths L and L / sqrt 2), by
           # Parseval: sum over those modes of S / N
           "box_mode_share": float(s.shell_spectrum[0] * s.shell_modes[0] / s.n_particles)}
    for lo, hi in BANDS:
        try:
            m, e, n = s.band(lo, hi)
        except ValueError:          # no mode of this box in the band (16-32 sigma at L = 20 ...)
            continue
        row["bands"][f"{lo:g}-{hi:g}"] = {"S": m, "null_error": e, "modes": n}
    ref = (known or {}).get((key, round(float(times[0])), round(t_end)))
    row["phase"] = ref.get("phase") if ref else None
    row["kappa"] = ref["coherence"]["2.0"]["kappa"] if ref and ref.get("coherence") else None
    return row


def known_runs(path):
    if not Path(path).is_file():
        return {}
    d = json.loads(Path(path).read_text())
    return {(r["key"], round(r["average_from"]), round(r["t_end"])): r for r in d.get("runs", [])}


def table(rows):
    print("| L | (V0, a_y/a_x) | window (frames) | phase | kappa(2) | box-mode share | "
          + " | ".join(f"S {lo:g}-{hi:g} σ" for lo, hi in BANDS) + " |")
    print("|---|---|---|---|---|---|" + "---|" * len(BANDS))
    for r in rows:
        cells = []
        for lo, hi in BANDS:
            b = r["bands"].get(f"{lo:g}-{hi:g}")
            cells.append("–" if b is None else f"{b['S']:.2f} ± {b['null_error']:.2f}")
        kap = "–" if r["kappa"] is None else f"{r['kappa']:.3f}"
        print(f"| {r['L']:g} | ({r['V0']:g}, {r['friction_ratio']:g}) | {r['average_from']:g}-{r['t_end']:g} "
              f"({r['frames']}) | {r['phase'] or '–'} | {kap} | {r['box_mode_share']:.3f} | " + " | ".join(cells) + " |")


def figure(rows, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4), layout="constrained")
    styles = {20.0: ":", 40.0: "--", 80.0: "-"}
    for (V0, ratio), colour in (((4.0, 0.0), "#31a354"), ((20.0, 1.0), "#fd8d3c"), ((15.0, 1.0), "#08306b")):
        for r in rows:
            if (r["V0"], r["friction_ratio"]) != (V0, ratio):
                continue
            if r["L"] == 80.0 and V0 >= 15 and r["average_from"] < 2000:      # the latest window only
                continue
            a.loglog(r["k"], r["shell_spectrum"], styles.get(r["L"], "-"), color=colour, lw=1.2,
                     label=f"({V0:g}, {ratio:g}) L = {r['L']:g}, t {r['average_from']:g}-{r['t_end']:g}")
    a.axhline(1.0, color="0.5", lw=0.8, ls="--")
    a.set_xlabel(r"$|k|\sigma$")
    a.set_ylabel(r"$S_y(k) = \langle|v_y(k)|^2\rangle / \langle\sum_i v_{y,i}^2\rangle$")
    a.legend(fontsize=7, frameon=False)
    pts = sorted({(r["V0"], r["friction_ratio"]) for r in rows})
    for band, marker in (("4-8", "o"), ("8-16", "s")):
        for k, (V0, ratio) in enumerate(pts):
            rs = sorted((r for r in rows if (r["V0"], r["friction_ratio"]) == (V0, ratio) and band in r["bands"]),
                        key=lambda r: (r["L"], r["average_from"]))
            if not rs:
                continue
            L = np.array([r["L"] for r in rs]) * (1 + 0.02 * (k - len(pts) / 2))
            b.errorbar(L, [r["bands"][band]["S"] for r in rs], yerr=[r["bands"][band]["null_error"] for r in rs],
                       fmt=marker + "-", ms=4, lw=0.8, capsize=2, color=f"C{k}",
                       label=f"({V0:g}, {ratio:g})" if band == "4-8" else None)
    b.axhline(1.0, color="0.5", lw=0.8, ls="--")
    b.set_xscale("log")
    b.set_yscale("log")
    b.set_xticks([20, 40, 80], ["20", "40", "80"])
    b.minorticks_off()
    b.set_xlabel("L")
    b.set_ylabel(r"band mean of $S_y$: wavelengths 4–8σ (circles), 8–16σ (squares)")
    b.legend(title=r"($V_0$, $a_y/a_x$)", fontsize=7, title_fontsize=7, ncol=2, frameon=False)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scratch", nargs="+")
    ap.add_argument("--stride", type=int, default=1, help="use every STRIDE-th frame")
    ap.add_argument("--out", default=str(HERE / "results" / "gas_criterion"))
    ap.add_argument("--figure", default=str(HERE / "gas_spectrum.png"))
    a = ap.parse_args(argv)
    if a.stride < 1:
        ap.error(f"--stride must be >= 1, got {a.stride}")
    known = known_runs(Path(a.out) / "gas_criterion.json")
    rows = []
    for d in a.scratch:
        for p in sorted(Path(d).glob("*.npz")):
            if p.name.endswith(".ckpt.npz"):
                continue
            rows.append(analyse_run(p, a.stride, known))
    if not rows:
        ap.error("no run files (*.npz of run_gas_criterion.py) in " + ", ".join(a.scratch))
    rows.sort(key=lambda r: (r["L"], r["V0"], r["friction_ratio"], r["average_from"]))
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    with atomic_write(out / "spectrum.json", "w") as fh:
        json.dump({"command": "python media/reproduction/gas_spectrum.py " + " ".join(a.scratch) + f" --stride {a.stride}",
                   "bands_sigma": BANDS, "runs": rows}, fh, indent=1)
    table(rows)
    if a.figure:
        figure(rows, a.figure)
    return rows


if __name__ == "__main__":
    main()
