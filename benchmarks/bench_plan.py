"""Step-path benchmark: every step path of the engine at each size users run, from a flowing state.

For each N per replica (L = sqrt(N) at density 1) one system is driven at (V0, a_y/a_x) = (5, 0.2)
from the paper's initial protocol for ``--flow-time`` (default t = 50); R copies of that flowing
state then run on each step path ("graph", "blocks" and "auto", with and without spatial sorting
where asked), timed over whole blocks of steps after a warm-up (graphs captured, kernels compiled).
The best and the median of ``--repeats`` timed blocks are written as JSON rows, one file per
case as it finishes, so that a run cut short keeps what it measured.

    python benchmarks/bench_plan.py --device cuda:0 --out DIR
    python benchmarks/bench_plan.py --device cuda:0 --sizes 6400,102400 --replicas 1,64 --paths graph,blocks

The rows feed the plan's thresholds (:mod:`warplane.plan`) and the table "How the step path is
chosen" of docs/performance.md.
"""

from __future__ import annotations

import argparse
import datetime
import json
import math
import os
import subprocess
import sys
import time

import numpy as np
import warp as wp

if not any(os.path.isdir(os.path.join(p, "warplane")) for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p):
    sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
import warplane as wl  # noqa: E402
from warplane import _warp  # noqa: E402
from warplane.engine import Engine  # noqa: E402


def flowing_state(n: int, device: str, flow_time: float, seed: int = 0):
    """One system of n particles driven at (5, 0.2) for flow_time from the initial protocol."""
    L = math.sqrt(n)
    p = wl.Params(L=L, V0=5.0, friction_ratio=0.2)
    # the graph path drives the large boxes faster on today's plan-less engines (same trajectory either way)
    sim = wl.Simulation(p, device=device, seed=seed, step_path="graph" if n >= 102400 else "auto")
    steps = int(round(flow_time / p.dt))
    t = time.perf_counter()
    sim.run(steps)
    wp.synchronize_device(device)
    return p, sim.snapshot(), time.perf_counter() - t


def path_of(engine) -> str:
    plan = getattr(engine, "plan", None)
    return plan.path if plan is not None else engine._step_path


def time_case(p, snap, replicas: int, device: str, path: str, sort_every: int, repeats: int, target_s: float):
    eng = Engine.from_snapshots([p] * replicas, [snap] * replicas, list(range(replicas)), device=device,
                                sort_every=sort_every, step_path=path)
    eng.run(400)  # warm-up: kernels compiled, graphs captured, rows grown
    wp.synchronize_device(device)
    t = time.perf_counter()
    eng.run(400)
    wp.synchronize_device(device)
    per = (time.perf_counter() - t) / 400
    block = int(min(20000, max(400, target_s / per)) // 400 * 400)
    walls = []
    for _ in range(repeats):
        t = time.perf_counter()
        eng.run(block)
        wp.synchronize_device(device)
        walls.append((time.perf_counter() - t) / block)
    out = dict(path_taken=path_of(eng), us_per_step=min(walls) * 1e6, median_us=float(np.median(walls)) * 1e6,
               steps_timed=block * repeats)
    plan = getattr(eng, "plan", None)
    if plan is not None:
        out["plan"] = {k: getattr(plan, k) for k in ("path", "block_dim", "cluster", "launch_steps", "sort_every")
                       if hasattr(plan, k)}
        out["sort_every_run"] = eng.sort_every
    else:
        out["plan"] = dict(block_dim=getattr(eng, "_block_dim", None), cluster=getattr(eng, "_cluster", None))
    del eng
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cuda:0")
    ap.add_argument("--sizes", default="6400,25600,102400,409600,1638400", help="particles per replica")
    ap.add_argument("--replicas", default="1,8,64")
    ap.add_argument("--paths", default="graph,blocks,auto")
    ap.add_argument("--sort", default="plan", help="sort_every values to try (comma-separated; 0 = off, "
                    "plan = the plan's choice)")
    ap.add_argument("--sort-from", type=int, default=102400, help="try sort_every > 0 only from this N on")
    ap.add_argument("--flow-time", type=float, default=50.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--target-s", type=float, default=0.25, help="seconds a timed block")
    ap.add_argument("--max-particles", type=int, default=30_000_000, help="skip R x N above this")
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    _warp.init()
    dev = wp.get_device(args.device)
    device = dev.alias
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                                cwd=os.path.dirname(__file__)).stdout.strip() or "unknown"
    except OSError:
        commit = "unknown"
    head = dict(device=device, name=dev.name if dev.is_cuda else "cpu", date=datetime.date.today().isoformat(),
                commit=os.environ.get("WARPLANE_COMMIT", commit), command="python benchmarks/bench_plan.py " +
                " ".join(argv if argv is not None else sys.argv[1:]), warp=wp.__version__)
    sizes = [int(s) for s in args.sizes.split(",") if s]
    reps = [int(s) for s in args.replicas.split(",") if s]
    paths = [s for s in args.paths.split(",") if s]
    sorts = [None if s == "plan" else int(s) for s in args.sort.split(",") if s]
    for n in sizes:
        p, snap, flow_s = flowing_state(n, device, args.flow_time)
        print(f"N = {n}: flowing state in {flow_s:.1f} s", flush=True)
        for R in reps:
            if R * n > args.max_particles:
                continue
            for path in paths:
                for se in sorts:
                    if se and n < args.sort_from:
                        continue
                    row = dict(head, N=n, replicas=R, path=path, sort_every="plan" if se is None else se,
                               flow_time=args.flow_time)
                    try:
                        row.update(time_case(p, snap, R, device, path, se, args.repeats, args.target_s))
                        row["particle_steps_per_s"] = R * n / (row["us_per_step"] * 1e-6)
                    except (ValueError, RuntimeError, MemoryError) as err:  # refused (size limits) or failed
                        row["error"] = f"{type(err).__name__}: {err}"
                    print(json.dumps(row), flush=True)
                    name = f"plan_N{n}_R{R}_{path}_s{'plan' if se is None else se}.json"
                    with open(os.path.join(args.out, name + ".tmp"), "w") as fh:
                        json.dump(row, fh)
                    os.replace(os.path.join(args.out, name + ".tmp"), os.path.join(args.out, name))


if __name__ == "__main__":
    main()
