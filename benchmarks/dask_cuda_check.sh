#!/usr/bin/env bash
# A CUDA sweep in-process and on dask-cuda's LocalCUDACluster (`--scheduler local-cuda`), in one call
# on a GPU machine: 16 points at L = 40 (N = 1600), t = 200, float32, replicas_per_batch = 8 (two
# Ensemble batches); the point files compared (scalars with rtol 1e-6: on CUDA the float64 atomic sums
# may differ in their last bits between runs), the wall times printed, everything in one tarball
# $OUT/dask_cuda_check.tar.gz.
#
# Usage (Warp, dask, distributed, dask-cuda and their dependencies installed beforehand):
#   export PYTHONPATH=/tmp/site:$PWD
#   bash benchmarks/dask_cuda_check.sh
#   bash benchmarks/dask_cuda_check.sh --compare DIR_A DIR_B      # only the comparison of two sweep directories
# Environment: BUDGET (seconds for the whole call, default 240), RTOL (default 1e-6), STEPS (default 200000),
#   and for a dry run of the whole script on a CPU machine: DEVICE (default cuda), SCHEDULER (default
#   local-cuda), SIZE (L, default 40), e.g.  DEVICE=cpu SCHEDULER=local:2 SIZE=10 STEPS=1000 bash benchmarks/dask_cuda_check.sh
# Results are plain files under $OUT/dask_cuda_check, so a call cut short keeps them. The in-process run goes
# first and fills Warp's kernel cache, so the Dask run's wall time holds no kernel compilation.
set -uo pipefail

compare() {   # compare DIR_A DIR_B: every point file of A in B; JSON scalars and series within RTOL
  python3 - "$1" "$2" "${RTOL:-1e-6}" <<'EOF'
import json, sys
from pathlib import Path
import numpy as np

a, b, rtol = Path(sys.argv[1]), Path(sys.argv[2]), float(sys.argv[3])
SKIP = {"batch_wall_seconds"}                   # the only value that may differ by design
fa = sorted(p.name for p in (a / "points").glob("*"))
fb = sorted(p.name for p in (b / "points").glob("*"))
problems, worst, n_exact, n_values = [], (0.0, ""), 0, 0
if fa != fb or not fa:
    problems.append(f"different point files: {len(fa)} in {a}, {len(fb)} in {b}; only in A: "
                    f"{sorted(set(fa) - set(fb))[:4]}, only in B: {sorted(set(fb) - set(fa))[:4]}")


def close(x, y, where):
    global worst, n_exact, n_values
    x, y = np.asarray(x), np.asarray(y)
    if x.shape != y.shape:
        problems.append(f"{where}: shapes {x.shape} and {y.shape}")
        return
    n_values += 1
    if x.dtype.kind in "fc" or y.dtype.kind in "fc":
        x, y = x.astype(float), y.astype(float)
        both_nan = np.isnan(x) & np.isnan(y)
        d = np.where(both_nan, 0.0, np.abs(x - y))
        scale = np.maximum(np.abs(x), np.abs(y))
        rel = np.where(d == 0, 0.0, d / np.where(scale > 0, scale, 1.0))
        m = float(rel.max()) if rel.size else 0.0
        n_exact += bool(m == 0.0)
        if m > worst[0]:
            worst = (m, where)
        if m > rtol:
            problems.append(f"{where}: relative difference {m:.3g} > {rtol:g}")
    else:
        same = bool(np.array_equal(x, y))
        n_exact += same
        if not same:
            problems.append(f"{where}: {x.ravel()[:3]} != {y.ravel()[:3]}")


for name in sorted(set(fa) & set(fb)):
    if name.endswith(".json"):
        x, y = json.loads((a / "points" / name).read_text()), json.loads((b / "points" / name).read_text())
        for k in sorted(set(x) | set(y)):
            if k in SKIP:
                continue
            if k not in x or k not in y:
                problems.append(f"{name}: key {k} in one file only")
            elif isinstance(x[k], (int, float)) and isinstance(y[k], (int, float)) and not isinstance(x[k], bool):
                close(x[k], y[k], f"{name}:{k}")
            elif x[k] != y[k]:
                if isinstance(x[k], (list, dict)):
                    try:
                        close(np.asarray(x[k], dtype=float), np.asarray(y[k], dtype=float), f"{name}:{k}")
                        continue
                    except (TypeError, ValueError):
                        pass
                problems.append(f"{name}:{k}: {str(x[k])[:60]} != {str(y[k])[:60]}")
            else:
                n_values += 1
                n_exact += 1
    elif name.endswith(".npz"):
        with np.load(a / "points" / name) as za, np.load(b / "points" / name) as zb:
            if za.files != zb.files:
                problems.append(f"{name}: arrays {za.files} != {zb.files}")
            for k in set(za.files) & set(zb.files):
                close(za[k], zb[k], f"{name}:{k}")
print(f"compared {len(fa)} point files of {a} and {b}: {n_values} values, {n_exact} bit for bit equal; "
      f"largest relative difference {worst[0]:.3g} ({worst[1] or '-'}); rtol {rtol:g}: "
      + ("all within" if not problems else f"{len(problems)} problem(s)"))
for p in problems[:20]:
    print("  " + p)
sys.exit(1 if problems else 0)
EOF
}

if [ "${1:-}" = "--compare" ]; then
  compare "$2" "$3"
  exit $?
fi

start=$(date +%s)
budget=${BUDGET:-240}
left() { echo $(( budget - ($(date +%s) - start) )); }
OUT=${OUT:-/tmp/dask_cuda_check_out}
R="$OUT/dask_cuda_check"
rm -rf "$R" && mkdir -p "$R"
card=$(nvidia-smi --query-gpu=name --format=csv,noheader 2>/dev/null | head -1 | tr ' ' '_')
{ echo "card ${card:-unknown} date $(date -u +%FT%TZ) commit ${COMMIT:-$(git rev-parse HEAD 2>/dev/null || echo unknown)}";
  nvidia-smi -L 2>&1; } | tee "$R/card.txt"
python3 -c "import warp, dask, distributed; print('warp', warp.config.version, 'dask', dask.__version__,
'distributed', distributed.__version__)" 2>&1 | tee "$R/versions.txt"
python3 -c "import dask_cuda; print('dask_cuda', dask_cuda.__version__)" 2>&1 | tail -1 | tee -a "$R/versions.txt"

cat > "$R/sweep.toml" <<EOF
# 16 points, two Ensemble batches of 8 at L = ${SIZE:-40}, ${STEPS:-200000} steps (dt = 0.001), float32
[params]
L = ${SIZE:-40}.0
[sweep]
V0 = [1.0, 2.0, 3.0, 4.0]
friction_ratio = [0.2, 1.0]
seeds = [0, 1]
[run]
name = "dask_cuda_check"
steps = ${STEPS:-200000}
thermo_every = 1000
device = "${DEVICE:-cuda}"
precision = "float32"
replicas_per_batch = 8
EOF

summary=()
scheduler=${SCHEDULER:-local-cuda}
for how in in-process dask; do
  t=$(( $(left) - 15 ))
  if [ "$t" -lt 30 ]; then summary+=("$how: skipped, $(left) s left"); continue; fi
  args=(); [ "$how" = dask ] && args=(--scheduler "$scheduler")
  t0=$(date +%s.%N)
  timeout -s INT -k 10 "$t" python3 -m warplane sweep "$R/sweep.toml" --out "$R/$how" ${args[@]+"${args[@]}"} > "$R/$how.log" 2>&1
  rc=$?
  wall=$(python3 -c "import sys; print(f'{float(sys.argv[2]) - float(sys.argv[1]):.1f}')" "$t0" "$(date +%s.%N)")
  n=$(ls "$R/$how/points/"*.json 2>/dev/null | wc -l)
  summary+=("$how${args[1]:+ ($scheduler)}: exit $rc, wall $wall s (Python start${args[1]:+ and cluster start} included), $n/16 point files")
  tr '\r' '\n' < "$R/$how.log" | grep -v '^ *$' | tail -3
done
compare "$R/in-process" "$R/dask" > "$R/compare.txt" 2>&1
summary+=("comparison: $(head -1 "$R/compare.txt")")
printf '%s\n' "${summary[@]}" | tee "$R/summary.txt"
tail -n +2 "$R/compare.txt" | head -20
tar czf "$OUT/dask_cuda_check.tar.gz" -C "$OUT" dask_cuda_check
echo "wrote $OUT/dask_cuda_check.tar.gz ($(left) s of the budget left)"
