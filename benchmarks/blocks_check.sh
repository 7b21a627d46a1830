#!/usr/bin/env bash
# The first GPU run of the replica-block path (warplane/blocks.py), one call on the GPU machine:
#   1. its CUDA tests (bitwise equality with the graph path, overflow redo, NaN report, path choice);
#   2. bench_engine.py on the graph path and on the block path, same call, same card;
#   3. $OUT/blocks_check.tgz and the tables last.
# Usage (Warp under /tmp/site):  export PYTHONPATH=/tmp/site:$PWD; bash benchmarks/blocks_check.sh
# Environment: SIZES (default 80), ENS (replica counts, default 16,64,256), C1=1 adds the block path with
# clusters off, BD=256 (or 1024) adds another block size.  About 4-5 minutes on an H100.
set -uo pipefail
export PYTHONUNBUFFERED=1
OUT=${OUT:-/tmp/blocks_check_out}
R=$OUT/r; mkdir -p $R
nvidia-smi --query-gpu=name,driver_version,clocks.max.sm --format=csv,noheader > $R/card.txt
date -u +%FT%TZ >> $R/card.txt
timeout 150 python3 -m pytest tests/test_cuda.py -q -rs -p no:cacheprovider -k "blocks or auto_path" > $R/test_blocks.log 2>&1
echo "tests: $(tail -n 1 $R/test_blocks.log)"
A="--device cuda:0 --sizes ${SIZES:-80} --ensembles ${ENS:-16,64,256} --steps 10000 --repeats 2"
runs="graph blocks"
timeout 110 python3 benchmarks/bench_engine.py $A --step-path graph --out $R/graph > $R/graph.log 2>&1
timeout 110 python3 benchmarks/bench_engine.py $A --step-path blocks --out $R/blocks > $R/blocks.log 2>&1
if [ "${C1:-0}" = 1 ]; then
  timeout 110 python3 benchmarks/bench_engine.py $A --step-path blocks --cluster 1 --out $R/blocks_c1 > $R/blocks_c1.log 2>&1
  runs="$runs blocks_c1"
fi
if [ -n "${BD:-}" ]; then
  timeout 110 python3 benchmarks/bench_engine.py $A --step-path blocks --block-dim $BD --out $R/blocks_bd$BD > $R/blocks_bd$BD.log 2>&1
  runs="$runs blocks_bd$BD"
fi
(cd $OUT && tar czf blocks_check.tgz r)
tail -n 3 $R/test_blocks.log
for t in $runs; do echo "== $t"; grep -E "^(case|single|ensemble)" $R/$t.log | tail -n 5; done
