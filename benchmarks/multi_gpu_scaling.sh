#!/usr/bin/env bash
# One sweep spread over the GPUs of one machine (`warplane sweep ... --scheduler local-cuda`, one
# dask-cuda worker per GPU): the same 128-point L = 80 sweep (t = 10^3, float32; 16 V0 x 8 a_y/a_x,
# seed 0, each point its own initial condition, Ensemble batches of 16 replicas = 8 tasks) on 1, 2, 4
# and 8 GPUs (those the machine has), one after the other; wall time of the whole command (cluster start
# included) and the GPUs' busy time (the batches' own wall times, summed over batches / GPUs), particle-
# steps/s in all and per GPU, scaling efficiency T_1 / (g T_g); every run's point files compared with the
# one-GPU run's (`compare_points.py`, numbers within RTOL). Everything in $OUT/multi_gpu_scaling/
# and one tarball $OUT/multi_gpu_scaling.tgz; a table last.
#
# Usage, on the GPU machine, in the checkout (warplane with ".[dask]" and dask-cuda installed):
#   bash benchmarks/multi_gpu_scaling.sh            # OUT=DIR to choose where (default ./multi_gpu_scaling_out)
# Environment: GPUS (default "1 2 4 8", those above the machine's count are skipped), BUDGET (seconds for
#   the whole call, default 570: a run that cannot finish in what is left is stopped and marked), RTOL
#   (1e-6), SIZE (L, 80), T_END (1000), PER_BATCH (16), and for a dry run on a CPU machine DEVICE (cuda),
#   SCHEDULER (local-cuda; "local" gives local:g), e.g.
#     DEVICE=cpu SCHEDULER=local SIZE=8 T_END=2 GPUS="1 2" bash benchmarks/multi_gpu_scaling.sh
# NVLink multicast stays off (NCCL_NVLS_ENABLE=0; nothing here uses NCCL, the workers share no memory).
set -uo pipefail
export NCCL_NVLS_ENABLE=0 PYTHONUNBUFFERED=1
start=$(date +%s)
budget=${BUDGET:-570}
left() { echo $(( budget - ($(date +%s) - start) )); }
here=$(cd "$(dirname "$0")" && pwd)
OUT=${OUT:-multi_gpu_scaling_out}
R="$OUT/multi_gpu_scaling"
rm -rf "$R" && mkdir -p "$R"
L=${SIZE:-80}; T_END=${T_END:-1000}; PER_BATCH=${PER_BATCH:-16}; DEVICE=${DEVICE:-cuda}
SCHED=${SCHEDULER:-local-cuda}
ngpu=$(nvidia-smi -L 2>/dev/null | grep -c '^GPU')
[ "$DEVICE" = cpu ] && ngpu=64
{ echo "date $(date -u +%FT%TZ) commit ${COMMIT:-$(git rev-parse HEAD 2>/dev/null || echo unknown)} gpus $ngpu";
  nvidia-smi -L 2>&1; nvidia-smi topo -m 2>&1 | head -20; } 2>/dev/null | tee "$R/machine.txt"
python3 -c "import warp, dask, distributed; print('warp', warp.config.version, 'dask', dask.__version__,
'distributed', distributed.__version__)" 2>&1 | tee "$R/versions.txt"
python3 -c "import dask_cuda; print('dask_cuda', dask_cuda.__version__)" 2>&1 | tail -1 | tee -a "$R/versions.txt"

toml() {  # toml FILE NAME T_END V0-LIST: the sweep (a_y/a_x 8 values, seed 0, per-point initial conditions)
  cat > "$1" <<EOF
# multi_gpu_scaling.sh: 16 V0 x 8 a_y/a_x at L = $L, t = $3, float32, batches of $PER_BATCH replicas
[params]
L = $L.0
[sweep]
V0 = [$4]
friction_ratio = [0.0, 0.1, 0.2, 0.3, 0.5, 0.7, 0.85, 1.0]
seeds = [0]
seed_mode = "per_point"
[run]
name = "$2"
t_end = $3.0
thermo_every = $(( $3 * 100 ))   # ten samples a run
device = "$DEVICE"
precision = "float32"
replicas_per_batch = $PER_BATCH
EOF
}
V0S="2.0, 2.5, 3.0, 3.5, 4.0, 4.5, 5.0, 5.5, 6.0, 6.5, 7.0, 7.5, 8.0, 8.5, 9.0, 9.5"
toml "$R/sweep.toml" multi_gpu_scaling "$T_END" "$V0S"
toml "$R/warmup.toml" warmup 1 "2.0, 4.0"   # fills Warp's kernel cache, so no timed run compiles

sched() { if [ "$SCHED" = local ]; then echo "local:$1"; else echo "$SCHED"; fi; }
visible() { seq -s, 0 $(( $1 - 1 )); }
CUDA_VISIBLE_DEVICES=0 timeout 300 python3 -m warplane sweep "$R/warmup.toml" --out "$R/warmup" \
  --scheduler "$(sched 1)" --quiet > "$R/warmup.log" 2>&1
echo "warm-up rc $? at $(( $(date +%s) - start )) s" | tee -a "$R/warmup.log"

rows=()
for g in ${GPUS:-1 2 4 8}; do
  if [ "$g" -gt "$ngpu" ]; then rows+=("$g | skipped: the machine has $ngpu GPUs"); continue; fi
  t=$(( $(left) - 20 ))
  if [ "$t" -lt 30 ]; then rows+=("$g | skipped: $(left) s of the budget left"); continue; fi
  t0=$(date +%s.%N)
  CUDA_VISIBLE_DEVICES=$(visible "$g") timeout -s INT -k 10 "$t" python3 -m warplane sweep "$R/sweep.toml" \
    --out "$R/g$g" --scheduler "$(sched "$g")" --quiet > "$R/g$g.log" 2>&1
  rc=$?
  wall=$(python3 -c "import time; print(f'{time.time() - $t0:.1f}')")
  echo "g $g rc $rc wall $wall" | tee -a "$R/g$g.log"
  rows+=("$g | $rc | $wall")
  if [ "$g" -gt 1 ] && [ -d "$R/g1/points" ]; then
    python3 "$here/compare_points.py" "$R/g$g/points" "$R/g1/points" --tol "${RTOL:-1e-6}" > "$R/compare_g$g.txt" 2>&1
    echo "compare with g1: rc $? $(head -1 "$R/compare_g$g.txt")" | tee -a "$R/g$g.log"
  fi
done
printf '%s\n' "${rows[@]}" > "$R/rows.txt"

python3 - "$R" "$L" "$T_END" <<'EOF' | tee "$R/table.md"
import json, sys
from pathlib import Path
R, L, t_end = Path(sys.argv[1]), float(sys.argv[2]), float(sys.argv[3])
n_part, steps = round(L * L), round(t_end / 0.001)   # density 1; the run's steps (the initial protocol not counted)
rows = [r.split(" | ") for r in (R / "rows.txt").read_text().splitlines()]
print(f"| GPUs | rc | points | wall s (command) | busy s per GPU (batches) | particle-steps/s (wall) | per GPU | efficiency (wall) | efficiency (busy) |")
print("|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
base = {}
for r in rows:
    g = int(r[0])
    if len(r) == 2:
        print(f"| {g} | {r[1]} |||||||")
        continue
    rc, wall = r[1], float(r[2])
    pts = sorted((R / f"g{g}" / "points").glob("*.json"))
    busy, cards = 0.0, set()
    for p in pts:   # each point carries its batch's wall time: a batch counts once
        d = json.loads(p.read_text())
        busy += float(d.get("batch_wall_seconds", 0.0)) / max(int(d.get("replicas_in_batch", 1)), 1)
        cards.add(d.get("device_name", "?"))
    busy /= g
    ps = len(pts) * n_part * steps / wall
    if g == 1:
        base = dict(wall=wall, busy=busy)
    eff_w = base["wall"] / (g * wall) if base else float("nan")
    eff_b = base["busy"] / (g * busy) if base and busy > 0 else float("nan")
    print(f"| {g} | {rc} | {len(pts)} | {wall:.1f} | {busy:.1f} | {ps:.3g} | {ps / g:.3g} | {eff_w:.2f} | {eff_b:.2f} |"
          f"  ({', '.join(sorted(map(str, cards)))})")
EOF
rm -rf "$R"/g*/checkpoints
tar czf "$OUT/multi_gpu_scaling.tgz" -C "$OUT" multi_gpu_scaling
echo "total $(( $(date +%s) - start )) s; $OUT/multi_gpu_scaling.tgz"
