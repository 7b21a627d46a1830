#!/usr/bin/env bash
# After regs_check.sh, on the same warm GPU machine: the register budget REGS (default: the fastest
# budget of regs_check's 64-replica rows, read from /tmp/regs_check_table.txt) through
# tests/test_cuda.py, then benchmarks/diagram_gap.py --t-end ${T_END:-1000} with REGS and with 0 (the
# compiler's choice), alternated.  Usage (Warp under /tmp/site):
#   export PYTHONPATH=/tmp/site:$PWD; [REGS=64] bash benchmarks/regs_followup.sh   # $OUT/regs_followup, a table last
set -uo pipefail
export PYTHONUNBUFFERED=1 WARPLANE_BLOCK_SMEM=0
OUT=${OUT:-/tmp/regs_followup_out}; R=$OUT/regs_followup; mkdir -p $R
T=${TABLE:-/tmp/regs_check_table.txt}
if [ -z "${REGS:-}" ]; then   # rows "regsNN_a  ensemble ... 64 ... us/step": the lowest 64-replica figure
  REGS=$(awk '$1 ~ /^regs[0-9]+_/ && $2 == "ensemble" && $3 == "64x6400" {split($1, a, "_"); sub("regs", "", a[1])
              if (best == "" || $5 < best) {best = $5; regs = a[1]}} END {print regs}' "$T" 2>/dev/null)
  [ -n "$REGS" ] || { echo "no 64-replica rows in $T: pass REGS" >&2; exit 2; }
fi
echo "REGS=$REGS" | tee $R/table.txt
nvidia-smi --query-gpu=name,driver_version --format=csv,noheader > $R/card.txt
WARPLANE_BLOCK_REGS=$REGS timeout 200 python3 -m pytest -q -x tests/test_cuda.py > $R/test_cuda.log 2>&1
echo "test_cuda.py at REGS=$REGS: rc $? $(tail -1 $R/test_cuda.log)" >> $R/table.txt
for regs in $REGS 0; do
  WARPLANE_BLOCK_REGS=$regs timeout 150 python3 benchmarks/diagram_gap.py --t-end ${T_END:-1000} --out /tmp/dg$regs \
    > $R/diagram_gap_regs$regs.log 2>&1 || echo "diagram_gap regs$regs: rc $?" >> $R/table.txt
  tail -4 $R/diagram_gap_regs$regs.log | sed "s/^/regs$regs  /" >> $R/table.txt
done
# the drive's cost on the block path (rebuild-heavy and unbalanced launches) and larger skins, at REGS
WARPLANE_BLOCK_REGS=$REGS timeout 200 python3 benchmarks/probe/drive_probe.py --out $R/drive_probe.json \
  > $R/drive_probe.log 2>&1 || echo "drive_probe: rc $?" >> $R/table.txt
sed "s/^/drive  /" $R/drive_probe.log >> $R/table.txt
# A/B against an older tree where one is carried (.device/base_warplane.tgz: `git archive COMMIT warplane`)
if [ -f .device/base_warplane.tgz ]; then
  rm -rf /tmp/base && mkdir -p /tmp/base && tar xzf .device/base_warplane.tgz -C /tmp/base
  for tree in /tmp/base $PWD /tmp/base $PWD; do
    WARPLANE_BLOCK_REGS=$REGS PYTHONPATH=/tmp/site:$tree timeout 120 python3 benchmarks/probe/drive_probe.py \
      --cases ${AB_CASES:-bench,v10,diagram} --skins 0.4 >> $R/ab_$(basename $tree).log 2>&1 || echo "ab $tree: rc $?" >> $R/table.txt
  done
  for f in $R/ab_*.log; do sed "s/^/$(basename $f .log)  /" $f >> $R/table.txt; done
fi
(cd $OUT && tar czf regs_followup.tgz regs_followup)
cat $R/table.txt
