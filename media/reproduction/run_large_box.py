"""Large boxes: (4, 0) and (5, 0.2) at L = 320 or 640 to t = 2x10^4, with C_yy and the transverse
velocity spectrum over the second half (docs/reproduction.md, "Correlation lengths and box size").

    python media/reproduction/run_large_box.py --device cuda:0 --L 320 --seeds 4 --out DIR
        [--points 4,0 5,0.2] [--t-end 20000] [--frame-every 20] [--checkpoint-every 1000]
        [--wall-limit SECONDS] [--wavelength-min 8] [--spectrum-every T]

One Ensemble of points x seeds replicas (seeds 0 .. --seeds - 1 of the paper's initial protocol at each
point, a_x = 1, float32 on CUDA), a thermo row every t = 1 (Phi, Phi_y, u_d, K_x, K_y); from
t = t_end / 2 on, a frame every --frame-every time units adds to each replica's C_yy
(``analysis.VelocityCorrelation``, 2 sigma cells, as the sweeps) and to its spectrum of v_y
(``analysis.VelocitySpectrum``, wavelengths down to --wavelength-min sigma: the long-wavelength end;
every --spectrum-every time units, a multiple of the frames': its exact particle sums cost
~N (2 L / wavelength_min)^2 a frame, seconds at L = 640).

Every --checkpoint-every time units ``DIR/checkpoint.npz`` is written atomically: the ensemble's exact
state, the series so far and the C_yy and spectrum sums.  The same command continues from it (bit for
bit); --wall-limit SECONDS stops after the first checkpoint past that wall time (for machines lent for
short calls: call again to go on).  At the end DIR is a stored sweep folder (as ``pack_sweep.py``
writes): ``points.json``, a point file a replica (``warplane.sweep.point_result``: the averages over
t >= t_end / 2, the phase, C_yy's first zeros, ``flow_stopped_at``, the energy balance) with its
spectrum's shells (k, S) and the share of <v_y^2> in the box's longest modes (shell 1, wavelengths L
and L / sqrt 2); ``series.npz``, Phi, Phi_y and u_d every t = 1; ``large_box.json``, the settings.
Stored as ``results/box_L<L>_t20000/large_box/`` it joins ``box_size.py``.
"""

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", ".."))
import warplane as wl  # noqa: E402
from warplane.analysis import VelocityCorrelation, VelocitySpectrum  # noqa: E402
from warplane.io import atomic_write  # noqa: E402
from warplane.io.checkpoint import read_checkpoint, save_checkpoint  # noqa: E402
from warplane.sweep import StatePoint, point_result  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from stored import write_points  # noqa: E402

THERMO_EVERY = 1.0  # time units between thermo rows


def parse_point(text: str):
    v0, ratio = (float(s) for s in text.split(","))
    return v0, ratio


def build(args):
    points = [parse_point(s) for s in args.points]
    params, seeds, labels = [], [], []
    for v0, ratio in points:
        for seed in range(args.seeds):
            params.append(wl.Params(L=args.L, V0=v0, friction_ratio=ratio))
            seeds.append(seed)
            labels.append({"V0": v0, "friction_ratio": ratio, "seed": seed})
    return params, seeds, labels


def settings_of(args) -> dict:
    return {"L": args.L, "points": list(args.points), "seeds": args.seeds, "t_end": args.t_end,
            "frame_every": args.frame_every, "spectrum_every": args.spectrum_every or args.frame_every,
            "wavelength_min": args.wavelength_min, "precision": args.precision}


def save(path: Path, ens, rows, corrs, specs, settings) -> None:
    arrays = {f"series__{k}": np.array([np.atleast_1d(r[k]) for r in rows]) for k in rows[0]}
    for i, (c, s) in enumerate(zip(corrs, specs)):
        arrays.update({f"corr{i}__{k}": v for k, v in c.state_dict().items() if v is not None})
        arrays.update({f"spec{i}__{k}": v for k, v in s.state_dict().items()})
    save_checkpoint(ens, path, extra={"large_box": settings}, arrays=arrays)


def resume(path: Path, device: str, settings: dict):
    if not path.is_file():
        return None
    state, extra = read_checkpoint(path)
    if extra.get("large_box") != settings:
        raise SystemExit(f"{path} was written by another command ({extra.get('large_box')}); use another --out")
    arrays = extra["arrays"]
    ens = wl.Ensemble.from_state_dict(state, device=device)
    cols = {k[len("series__"):]: v for k, v in arrays.items() if k.startswith("series__")}
    rows = [{k: v[j] for k, v in cols.items()} for j in range(len(cols["time"]))]

    def part(prefix, i):
        return {k.split("__", 1)[1]: v for k, v in arrays.items() if k.startswith(f"{prefix}{i}__")}

    corrs = [VelocityCorrelation.from_state_dict(part("corr", i)) for i in range(ens.R)]
    specs = [VelocitySpectrum.from_state_dict(part("spec", i)) for i in range(ens.R)]
    return ens, rows, corrs, specs


def row_of(ens) -> dict:
    return ens.thermo()


def summarise(ens, rows, corrs, specs, labels, args, precision: str) -> list:
    """A point file for each replica (``warplane.sweep.point_result``: the averages over t >= t_end / 2,
    the phase, C_yy's first zeros, the energy balance, ``flow_stopped_at``), with its spectrum."""
    data = {k: np.array([np.atleast_1d(r[k]) for r in rows]) for k in rows[0]}
    out = []
    for i, lab in enumerate(labels):
        series = {k: v[:, i if v.shape[1] > 1 else 0] for k, v in data.items()}
        series["step"] = series["step"].astype(np.int64)
        rec = point_result(StatePoint(ens.params[i], lab["seed"]), series, args.t_end / 2,
                           corrs[i] if corrs[i].n_frames else None)
        rec.update(precision=precision, drift_over_V0=rec["drift_velocity"] / lab["V0"], frames=specs[i].n_frames)
        try:
            s = specs[i]
            rec.update(k=[float(v) for v in s.k], shell_spectrum=[float(v) for v in s.shell_spectrum],
                       shell_modes=[int(v) for v in s.shell_modes],
                       box_mode_share=float(s.shell_spectrum[0] * s.shell_modes[0] / s.n_particles))
        except ValueError as err:
            rec["spectrum_error"] = str(err)
        out.append(rec)
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cuda:0")
    ap.add_argument("--L", type=float, default=320.0)
    ap.add_argument("--points", nargs="+", default=["4,0", "5,0.2"])
    ap.add_argument("--seeds", type=int, default=4)
    ap.add_argument("--t-end", type=float, default=20000.0)
    ap.add_argument("--frame-every", type=float, default=20.0)
    ap.add_argument("--spectrum-every", type=float, default=None,
                    help="time units between the spectrum's frames (a multiple of --frame-every; default: every frame)")
    ap.add_argument("--checkpoint-every", type=float, default=1000.0)
    ap.add_argument("--wall-limit", type=float, default=math.inf)
    ap.add_argument("--wavelength-min", type=float, default=8.0)
    ap.add_argument("--precision", default=None)
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    ck = out / "checkpoint.npz"
    settings = settings_of(args)
    params, seeds, labels = build(args)
    dt = params[0].dt
    thermo_steps = int(round(THERMO_EVERY / dt))
    frame_steps = int(round(args.frame_every / dt))
    spectrum_steps = int(round((args.spectrum_every or args.frame_every) / dt))
    ck_steps = int(round(args.checkpoint_every / dt))
    total = int(round(args.t_end / dt))
    if frame_steps % thermo_steps or ck_steps % thermo_steps or total % thermo_steps or spectrum_steps % frame_steps:
        raise SystemExit("--frame-every, --checkpoint-every and --t-end must be whole multiples of t = 1, "
                         "--spectrum-every one of --frame-every")
    t0 = time.perf_counter()
    got = resume(ck, args.device, settings)
    if got is None:
        ens = wl.Ensemble(params, seeds=seeds, device=args.device, precision=args.precision)
        rows = [row_of(ens)]
        corrs = [VelocityCorrelation(cell_size=2.0) for _ in params]
        specs = [VelocitySpectrum(wavelength_min=args.wavelength_min) for _ in params]
    else:
        ens, rows, corrs, specs = got
        print(f"continuing from t = {ens.time:g}", flush=True)
    while ens.step < total:
        ens.run(thermo_steps)
        rows.append(row_of(ens))
        if ens.step % frame_steps == 0 and ens.time >= args.t_end / 2 - 1e-9:
            spectrum = ens.step % spectrum_steps == 0
            for c, s, snap in zip(corrs, specs, ens.snapshots()):
                c.accumulate(snap)
                if spectrum:
                    s.accumulate(snap)
        if ens.step % ck_steps == 0 and ens.step < total:
            save(ck, ens, rows, corrs, specs, settings)
            print(f"t = {ens.time:g}: checkpoint ({time.perf_counter() - t0:.0f} s)", flush=True)
            if time.perf_counter() - t0 > args.wall_limit:
                print("wall limit: stopped after the checkpoint; run the same command again to go on")
                return None
    save(ck, ens, rows, corrs, specs, settings)
    res = summarise(ens, rows, corrs, specs, labels, args, ens.precision)
    # the layout of a stored sweep folder (pack_sweep.py): points.json and series.npz, keyed by point
    t = np.array([np.atleast_1d(r["time"])[0] for r in rows], dtype=np.float32)
    arrays = {}
    for i, r in enumerate(res):
        arrays[f"{r['key']}__time"] = t
        for name in ("order_parameter", "order_parameter_y", "drift_velocity"):
            arrays[f"{r['key']}__{name}"] = np.array([np.atleast_1d(row[name])[i] for row in rows], dtype=np.float32)
    with atomic_write(out / "series.npz", "wb") as fh:
        np.savez_compressed(fh, **arrays)
    write_points(out, res)
    with atomic_write(out / "large_box.json", "w") as fh:
        json.dump({"settings": settings}, fh, indent=1)
    for r in res:
        print(f"({r['V0']:g}, {r['friction_ratio']:g}) seed {r['seed']}: Phi {r['order_parameter']:.3f}, "
              f"u_d/V0 {r['drift_over_V0']:.3f}, T_y {r['temperature_y']:.3f}, x_c {r.get('cyy_first_zero_x') or math.nan:.1f}, "
              f"y_c {r.get('cyy_first_zero_y') or math.nan:.1f}, box-mode share {r.get('box_mode_share', math.nan):.3f}, "
              f"{r['phase']}, stop {r['flow_stopped_at']}")
    return res


if __name__ == "__main__":
    main()
