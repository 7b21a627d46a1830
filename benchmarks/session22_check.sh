#!/usr/bin/env bash
# One call on a GPU machine (Warp under /tmp/site): this tree's replica blocks at their automatic register
# budget (blocks.REGS = None) through tests/test_cuda.py; this tree against the carried older one
# (.device/base_warplane.tgz) at 64 registers: the same bits, drive_probe.py and the graph path
# (regs_followup.sh PARTS=ab); bench_engine.py on the default paths (8, 64, 128, 256 replicas and one
# system); diagram_gap.py --t-end 1000.  Results in $OUT/s22, a table last.
#   export PYTHONPATH=/tmp/site:$PWD; bash benchmarks/session22_check.sh
set -uo pipefail
export PYTHONUNBUFFERED=1
OUT=${OUT:-/tmp/s22_out}; R=$OUT/s22; mkdir -p $R
nvidia-smi --query-gpu=name,driver_version,clocks.max.sm --format=csv,noheader | tee $R/card.txt
timeout 200 python3 -m pytest -q -x tests/test_cuda.py > $R/test_cuda.log 2>&1
echo "test_cuda.py (automatic registers): rc $? $(tail -1 $R/test_cuda.log)" >> $R/table.txt
OUT=$R REGS=64 PARTS=ab AB_CASES=${AB_CASES:-bench,v2,v10,diagram} bash benchmarks/regs_followup.sh > $R/ab.log 2>&1
cat $R/regs_followup/table.txt >> $R/table.txt
timeout 120 python3 benchmarks/bench_engine.py --device cuda:0 --sizes 80 --ensembles 8,64,128,256 --steps 20000 \
  --repeats 3 --out $R/bench > $R/bench.log 2>&1 || echo "bench: rc $?" >> $R/table.txt
grep -hE "^(single|ensemble)" $R/bench.log | sed "s/^/auto  /" >> $R/table.txt
timeout 150 python3 benchmarks/diagram_gap.py --t-end ${T_END:-1000} --out /tmp/dg_auto > $R/diagram_gap.log 2>&1 \
  || echo "diagram_gap: rc $?" >> $R/table.txt
tail -4 $R/diagram_gap.log | sed "s/^/auto  /" >> $R/table.txt
rm -rf $R/regs_followup/*.tgz
(cd $OUT && tar czf s22.tgz s22)
cat $R/table.txt
