"""Runs for choosing the gas-like criterion: short float64 CPU runs at L = 40.

    python media/reproduction/run_gas_criterion.py --out SCRATCH [--points 20,1 4,0 ...] [--L 40]
        [--t-end 800] [--average-from 400] [--frame-every 4] [--seed 0] [--checkpoint-every T]

For each (V0, a_y/a_x) point (a_x = 1, the paper's initial protocol, float64 on the CPU, one core)
writes ``SCRATCH/<key>.npz``: the ``Simulation.thermo()`` series every t = 1 from t = 0 and the
frames (positions and velocities as float32, species) every --frame-every time units at
t >= --average-from.  The frames are scratch (~3 MB a run, not for the repository);
``gas_criterion.py`` turns them into the small stored results.  Default points: the L = 40 gas
probe's V0 = 10, 15, 20 at a_y/a_x = 1 and 0.5, against the turbulence-like (4, 0), (5, 0.2),
the hot disordered (10, 0) and the lanes (4, 1).
"""

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", ".."))
import warplane as wl  # noqa: E402
from warplane.sweep import StatePoint  # noqa: E402

DEFAULT_POINTS = [(20.0, 1.0), (4.0, 0.0), (10.0, 1.0), (5.0, 0.2), (15.0, 1.0), (4.0, 1.0), (10.0, 0.0),
                  (20.0, 0.5)]


def _save_progress(sim, path, rows, frames):
    """Checkpoint a run in flight (exact state, the series and frames so far), atomically."""
    from warplane.io.checkpoint import save_checkpoint

    arrays = {f"series__{k}": np.array([r[k] for r in rows]) for k in rows[0]}
    if frames:
        arrays.update(frame_time=np.array([f[0] for f in frames]),
                      frame_positions=np.array([f[1] for f in frames]),
                      frame_velocities=np.array([f[2] for f in frames]))
    save_checkpoint(sim, path, extra={"gas_criterion_run": True}, arrays=arrays)


def _resume(path):
    """(sim, rows, frames) from a checkpoint of ``_save_progress``."""
    from warplane.io.checkpoint import read_checkpoint

    state, extra = read_checkpoint(path)
    arrays = extra["arrays"]
    sim = wl.Simulation.from_state_dict(state, device="cpu")
    cols = {k[len("series__"):]: v for k, v in arrays.items() if k.startswith("series__")}
    n = len(next(iter(cols.values())))
    rows = [{k: v[j] for k, v in cols.items()} for j in range(n)]
    frames = []
    if "frame_time" in arrays:
        frames = list(zip(arrays["frame_time"], arrays["frame_positions"], arrays["frame_velocities"]))
    return sim, rows, frames


def run_point(V0, ratio, L, seed, t_end, average_from, frame_every, out, checkpoint_every=0.0):
    """One run; with ``checkpoint_every`` > 0 (time units) it checkpoints to ``<key>.ckpt.npz`` and
    a later call with the same arguments continues from there bit for bit (a larger ``t_end`` extends a
    finished run from its last checkpoint; frames before ``average_from`` are dropped)."""
    p = wl.Params(L=L, V0=V0, friction_ratio=ratio)
    key = StatePoint(p, seed).key
    path = os.path.join(out, key + ".npz")
    ckpt = os.path.join(out, key + ".ckpt.npz")
    if os.path.exists(path):
        print(f"{key}: exists, skipped", flush=True)
        return path
    t0 = time.perf_counter()
    steps_row = int(round(1.0 / p.dt))
    steps_frame = int(round(frame_every / p.dt))
    steps_ckpt = int(round(checkpoint_every / p.dt)) if checkpoint_every > 0 else 0
    if steps_ckpt and os.path.exists(ckpt):
        sim, rows, frames = _resume(ckpt)
        if sim.params != p:
            raise SystemExit(f"{ckpt} holds other parameters ({sim.params}); remove it or use another --out")
        frames = [f for f in frames if f[0] >= average_from - 1e-9]
        print(f"{key}: resumed at t = {sim.time:g} ({len(frames)} frames)", flush=True)
    else:
        sim = wl.Simulation(p, device="cpu", seed=seed, precision="float64")
        rows, frames = [sim.thermo()], []
    n_rows = int(round(t_end))
    while len(rows) - 1 < n_rows:
        sim.run(steps_row)
        rows.append(sim.thermo())
        if sim.time >= average_from - 1e-9 and sim.step % steps_frame == 0:
            s = sim.snapshot()
            frames.append((s.time, s.positions.astype(np.float32), s.velocities.astype(np.float32)))
        if steps_ckpt and (sim.step % steps_ckpt == 0 or len(rows) - 1 == n_rows):
            _save_progress(sim, ckpt, rows, frames)
    s = sim.snapshot()
    series = {k: np.array([r[k] for r in rows]) for k in rows[0]}
    tmp = path + ".part.npz"
    np.savez_compressed(tmp, **{f"series__{k}": v for k, v in series.items()},
                        frame_time=np.array([f[0] for f in frames]),
                        frame_positions=np.array([f[1] for f in frames]),
                        frame_velocities=np.array([f[2] for f in frames]),
                        species=np.asarray(s.species, dtype=np.int8), L=np.float64(L),
                        params=np.array(repr(p.to_dict())), seed=np.int64(seed),
                        wall_seconds=np.float64(time.perf_counter() - t0))
    os.replace(tmp, path)
    print(f"{key}: {len(frames)} frames, {time.perf_counter() - t0:.0f} s", flush=True)
    return path


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--points", nargs="*", default=None, help="V0,ratio pairs (default: the eight above)")
    ap.add_argument("--L", type=float, default=40.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--t-end", type=float, default=800.0)
    ap.add_argument("--average-from", type=float, default=400.0)
    ap.add_argument("--frame-every", type=float, default=4.0)
    ap.add_argument("--checkpoint-every", type=float, default=0.0,
                    help="time units between checkpoints (<key>.ckpt.npz; a rerun continues from it); 0: none")
    a = ap.parse_args(argv)
    pts = DEFAULT_POINTS if a.points is None else [tuple(float(x) for x in s.split(",")) for s in a.points]
    os.makedirs(a.out, exist_ok=True)
    for V0, ratio in pts:
        run_point(V0, ratio, a.L, a.seed, a.t_end, a.average_from, a.frame_every, a.out, a.checkpoint_every)


if __name__ == "__main__":
    main()
