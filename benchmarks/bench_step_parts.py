"""The graph path's step in its parts at large N, from a flowing state.

    python benchmarks/bench_step_parts.py --device cuda:0 --sizes 102400,409600 --out DIR

For each N (one system, L = sqrt(N)): the flowing state of bench_plan.py (t = 50 at (5, 0.2)), then, with
the particles unsorted and sorted every 1000 steps: the engine's graph path (µs a step over 2000
steps, best of three), list builds a step (the host loop over 2000 steps, the list tested every step),
the step kernel alone (a captured graph of 200 launches without the rebuild test, from a saved state
restored before each replay: the list goes stale within it, so the positions are thrown away) and one
list build (a graph of 20).  Writes DIR/step_parts.json (one row per N and sort) as it goes.  The rows
of case ``profile`` in benchmarks/results.csv (docs/performance.md, "What bounds the step").
"""

import argparse
import datetime
import json
import os
import sys
import time

import warp as wp

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from bench_plan import flowing_state  # noqa: E402

from warplane import _warp  # noqa: E402
from warplane.engine import Engine  # noqa: E402


def timed(dev, fn, reps: int) -> float:
    wp.synchronize_device(dev)
    t = time.perf_counter()
    for _ in range(reps):
        fn()
    wp.synchronize_device(dev)
    return (time.perf_counter() - t) / reps


def parts(p, snap, dev: str, sort_every: int) -> dict:
    eng = Engine.from_snapshots([p], [snap], [0], device=dev, sort_every=sort_every, step_path="graph")
    eng.run(2000)
    engine_us = min(timed(dev, lambda: eng.run(2000), 1) for _ in range(3)) / 2000 * 1e6
    s, st = eng.state, eng.stepper
    nl = s.nlist
    b0 = nl.builds
    st.host.advance(2000)
    wp.synchronize_device(dev)
    builds_per_step = (nl.builds - b0) / 2000
    nl.build(s.x[s.parity], s.rebuild, s.status)
    saved = [wp.clone(a) for a in (s.x[0], s.x[1], s.vh, s.image)]

    def restore():
        for a, b in zip((s.x[0], s.x[1], s.vh, s.image), saved):
            wp.copy(a, b)
        s.status.zero_()

    cmds = st.commands(1, None)
    with wp.ScopedCapture(device=dev) as cap:
        for k in range(200):
            cmds[(s.parity + k) % 2].launch()
    steps = cap.graph
    step_us = timed(dev, lambda: (restore(), wp.capture_launch(steps)), 5) / 200 * 1e6
    with wp.ScopedCapture(device=dev) as cap:
        for _ in range(20):
            nl.launch_build(s.x[s.parity], s.rebuild, s.status)
    builds = cap.graph
    build_us = timed(dev, lambda: wp.capture_launch(builds), 5) / 20 * 1e6
    return dict(engine_us=engine_us, step_kernel_us=step_us, build_us=build_us, builds_per_step=builds_per_step,
                capacity=nl.capacity, cell_capacity=nl.cell_capacity, dims=nl.dims)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cuda:0")
    ap.add_argument("--sizes", default="102400,409600")
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    _warp.init()
    dev = wp.get_device(args.device)
    if not dev.is_cuda:
        ap.error(f"--device must be a CUDA device (the parts are timed as captured CUDA graphs), got {args.device!r}")
    rows = []
    for n in [int(s) for s in args.sizes.split(",") if s]:
        p, snap, _ = flowing_state(n, dev.alias, 50.0)
        for se in (0, 1000):
            row = dict(N=n, sort_every=se, name=dev.name, date=datetime.date.today().isoformat(),
                       command="python benchmarks/bench_step_parts.py " + " ".join(argv if argv is not None else sys.argv[1:]))
            row.update(parts(p, snap, dev.alias, se))
            print(json.dumps(row), flush=True)
            rows.append(row)
            with open(os.path.join(args.out, "step_parts.json.tmp"), "w") as fh:
                json.dump(rows, fh, indent=1)
            os.replace(os.path.join(args.out, "step_parts.json.tmp"), os.path.join(args.out, "step_parts.json"))


if __name__ == "__main__":
    main()
