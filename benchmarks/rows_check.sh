#!/usr/bin/env bash
# The replica blocks' list build with its rows sorted in thread-local vectors (WARPLANE_BLOCK_LOCAL_ROWS=1)
# against global memory (0, the default), one GPU call (Warp under /tmp/site): tests/test_cuda.py's
# bitwise blocks test (both builds), then benchmarks/probe/drive_probe.py at skin 0.4 (bench, v2, v10,
# diagram: a build costs ~85 µs, ~5 steps, on an H100, session 22), the two alternated twice.  Results in
# $OUT/rows, a table last.
#   export PYTHONPATH=/tmp/site:$PWD; bash benchmarks/rows_check.sh
set -uo pipefail
export PYTHONUNBUFFERED=1
OUT=${OUT:-/tmp/rows_out}; R=$OUT/rows; mkdir -p $R
nvidia-smi --query-gpu=name,driver_version,clocks.max.sm --format=csv,noheader | tee $R/card.txt
timeout 200 python3 -m pytest -q -x tests/test_cuda.py -k blocks_equal_graph_bitwise > $R/test.log 2>&1
echo "test_blocks_equal_graph_bitwise: rc $? $(tail -1 $R/test.log)" >> $R/table.txt
for rows in 0 1 0 1; do
  WARPLANE_BLOCK_LOCAL_ROWS=$rows timeout 120 python3 benchmarks/probe/drive_probe.py --skins 0.4 \
    --cases ${CASES:-bench,v2,v10,diagram} >> $R/local$rows.log 2>&1 || echo "local rows $rows: rc $?" >> $R/table.txt
done
for rows in 0 1; do sed "s/^/local_rows=$rows  /" $R/local$rows.log >> $R/table.txt; done
(cd $OUT && tar czf rows.tgz rows)
cat $R/table.txt
