"""Where a phase-diagram batch spends the time that the bare ensemble step does not: the 64-point L = 80
diagram (media/reproduction/sweeps/diagram_pp_t10000_seed3.toml, one batch of 64 replicas) run to a
shorter t_end with its recorders as in production and with them off, in one process on one GPU.

    export PYTHONPATH=/tmp/site:$PWD        # on the GPU machine
    python3 benchmarks/diagram_gap.py [--t-end 1000] [--device cuda:0] [--out DIR]

Variants (each its own sweep directory, so no point is skipped): "production" (thermo every 5000 steps,
C_yy and kappa every 20,000, psi every 200,000 from t_end/2 on, a checkpoint every 10^6 steps), "no
recorders" (thermo every 5000 only, no checkpoint).  Each point file's ``batch_wall_seconds`` is the
batch's wall time; particle-steps/s = 64 x 6400 x steps / that.  Compare with ``bench_engine.py
--ensembles 64`` in the same call.  A table last; results in --out.
"""
import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

# this checkout's warplane, unless PYTHONPATH names a tree that has one (an A/B of two trees: without
# this test the checkout shadowed the tree asked for, and both sides of an A/B timed the same code)
if not any(os.path.isdir(os.path.join(p, "warplane")) for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p):
    sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
from warplane.sweep import SweepConfig, load_results, run_sweep  # noqa: E402

CONFIG = Path(__file__).resolve().parents[1] / "media/reproduction/sweeps/diagram_pp_t10000_seed3.toml"


def variant(t_end: float, recorders: bool, L: float | None = None) -> SweepConfig:
    import tomllib
    data = tomllib.loads(CONFIG.read_text())
    if L:
        data["params"]["L"] = float(L)
    run = data["run"]
    run.update(name="diagram_gap", t_end=float(t_end), average_from=0.5 * float(t_end))
    steps = round(t_end / 0.001)
    if steps % run["thermo_every"]:   # a dry run's few steps: sample them all, no frames
        run.update(thermo_every=steps, correlation_every=steps, demixing_every=steps, checkpoint_every=steps)
    if not recorders:
        for key in ("correlation_every", "demixing_every", "checkpoint_every"):
            run.pop(key, None)
    return SweepConfig.from_dict(data)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-end", type=float, default=1000.0)
    ap.add_argument("--device", default="cuda:0")
    ap.add_argument("--L", type=float, default=0.0, help="another box side (a dry run on the CPU: --L 10 --t-end 0.2)")
    ap.add_argument("--out", default="", help="keep the sweep directories here (default: a temporary one)")
    a = ap.parse_args(argv)
    base = Path(a.out) if a.out else Path(tempfile.mkdtemp(prefix="diagram_gap_"))
    rows = []
    for name, recorders in (("production", True), ("no recorders", False)):
        out = base / name.replace(" ", "_")
        t0 = time.perf_counter()
        run_sweep(variant(a.t_end, recorders, a.L), out, device=a.device, progress=False, overwrite=True)
        wall = time.perf_counter() - t0
        res = load_results(out)
        batch = max(r.get("batch_wall_seconds") or 0.0 for r in res) or wall   # the CPU runs no batches
        steps = res[0]["steps"]
        rows.append(dict(variant=name, points=len(res), steps=steps, batch_wall_seconds=batch, command_seconds=wall,
                         particle_steps_per_s=len(res) * res[0]["N"] * steps / batch,
                         step_path=res[0].get("step_path"), device_name=res[0].get("device_name")))
    (base / "diagram_gap.json").write_text(json.dumps(rows, indent=1))
    print(f"{rows[0]['device_name']}, t_end {a.t_end:g}, {rows[0]['points']} points, step path {rows[0]['step_path']}")
    print(f"{'variant':>14} {'batch s':>9} {'command s':>10} {'particle-steps/s':>17}")
    for r in rows:
        print(f"{r['variant']:>14} {r['batch_wall_seconds']:>9.1f} {r['command_seconds']:>10.1f} {r['particle_steps_per_s']:>17.3e}")


if __name__ == "__main__":
    main()
