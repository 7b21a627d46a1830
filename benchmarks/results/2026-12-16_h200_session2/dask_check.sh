#!/usr/bin/env bash
# Session-1 check of --scheduler local-cuda on one GPU: the same 8-point CUDA sweep in-process and on dask-cuda.
set -uo pipefail
W=/tmp/dc; rm -rf $W; mkdir -p $W $OUT/r
cat > $W/s.toml <<T
[params]
L = 40.0
[sweep]
V0 = [3.0, 5.0]
friction_ratio = [0.2, 1.0]
n_seeds = 2
[run]
name = "dask_cuda_check"
t_end = 200.0
thermo_every = 2000
device = "cuda:0"
precision = "float32"
replicas_per_batch = 4
T
python3 -c "import dask, distributed, dask_cuda; print('dask', dask.__version__, 'distributed', distributed.__version__, 'dask_cuda', dask_cuda.__version__)" 2>&1 | tee $OUT/r/dask_versions.txt
t0=$(date +%s.%N)
timeout 150 python3 -m warplane.cli sweep $W/s.toml --out $W/inproc -q > $OUT/r/dask_inproc.log 2>&1; echo "rc $?" >> $OUT/r/dask_inproc.log
t1=$(date +%s.%N)
timeout 200 python3 -m warplane.cli sweep $W/s.toml --out $W/dcuda --scheduler local-cuda > $OUT/r/dask_local_cuda.log 2>&1; echo "rc $?" >> $OUT/r/dask_local_cuda.log
t2=$(date +%s.%N)
python3 - $W/inproc $W/dcuda $t0 $t1 $t2 <<'P' 2>&1 | tee $OUT/r/dask_compare.txt
import json, sys, pathlib, math
a, b = map(pathlib.Path, sys.argv[1:3]); t0, t1, t2 = map(float, sys.argv[3:6])
fa = sorted((a / "points").glob("*.json")); fb = sorted((b / "points").glob("*.json"))
print(f"in-process: {len(fa)} points {t1 - t0:.1f} s; local-cuda: {len(fb)} points {t2 - t1:.1f} s")
worst = 0.0; diff = []
for f in fa:
    x = json.loads(f.read_text()); g = b / "points" / f.name
    if not g.exists(): print("missing", f.name); continue
    y = json.loads(g.read_text())
    for k, v in x.items():
        if isinstance(v, float) and isinstance(y.get(k), float) and k != "batch_wall_seconds":
            d = abs(v - y[k]) / max(abs(v), 1e-300) if v else abs(y[k]); worst = max(worst, d)
        elif k not in ("batch_wall_seconds",) and v != y.get(k): diff.append((f.name, k, v, y.get(k)))
print("largest relative difference of float scalars:", worst); print("other differences:", diff[:10])
P
tar czf $OUT/r/dask_dirs.tar.gz -C $W inproc/points dcuda/points 2>/dev/null
