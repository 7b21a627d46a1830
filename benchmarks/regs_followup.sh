#!/usr/bin/env bash
# After regs_check.sh, on the same warm GPU machine: the register budget REGS (default: the fastest
# r<REGS> of regs_check's 64-replica rows, read from /tmp/regs_check_table.txt) through tests/test_cuda.py,
# benchmarks/diagram_gap.py --t-end ${T_END:-1000} (at REGS and at 0, the compiler's choice) and benchmarks/probe/drive_probe.py; then, where an older
# tree is carried (.device/base_warplane.tgz: `git archive COMMIT warplane | gzip`), that tree against
# this one at REGS: the same bits (benchmarks/probe/bits_ab.py), drive_probe.py and one system on
# the graph path (bench_engine.py), alternated.  Usage (Warp under /tmp/site):
#   export PYTHONPATH=/tmp/site:$PWD; [REGS=64] bash benchmarks/regs_followup.sh   # $OUT/regs_followup
# PARTS (default "test diagram drive bits ab") picks the parts.  A table last.
set -uo pipefail
export PYTHONUNBUFFERED=1 WARPLANE_BLOCK_SMEM=0
OUT=${OUT:-/tmp/regs_followup_out}; R=$OUT/regs_followup; mkdir -p $R
T=${TABLE:-/tmp/regs_check_table.txt}
PARTS=${PARTS:-test diagram drive bits ab}
if [ -z "${REGS:-}" ]; then   # rows "r64_a  ensemble 64x6400 nan 18.2 ...": the lowest µs/step
  best=$(awk '$1 ~ /^r[0-9]+_/ && $2 == "ensemble" && $3 == "64x6400" {split($1, a, "_")
              if (b == "" || $5 < b) {b = $5; c = a[1]}} END {print c}' "$T" 2>/dev/null)
  [ -n "$best" ] || { echo "no 64-replica rows in $T: pass REGS" >&2; exit 2; }
  REGS=${best#r}
fi
export WARPLANE_BLOCK_REGS=$REGS
echo "REGS=$REGS" | tee $R/table.txt
nvidia-smi --query-gpu=name,driver_version --format=csv,noheader > $R/card.txt
has() { case " $PARTS " in *" $1 "*) return 0;; esac; return 1; }
if has test; then
  timeout 200 python3 -m pytest -q -x tests/test_cuda.py > $R/test_cuda.log 2>&1
  echo "test_cuda.py at REGS=$REGS: rc $? $(tail -1 $R/test_cuda.log)" >> $R/table.txt
fi
if has diagram; then
  for regs in $REGS 0; do
    WARPLANE_BLOCK_REGS=$regs timeout 150 python3 benchmarks/diagram_gap.py --t-end ${T_END:-1000} \
      --out /tmp/dg_r$regs > $R/diagram_gap_r$regs.log 2>&1 || echo "diagram_gap r$regs: rc $?" >> $R/table.txt
    tail -4 $R/diagram_gap_r$regs.log | sed "s/^/r$regs  /" >> $R/table.txt
  done
fi
if has drive; then   # the drive's cost on the block path (rebuild-heavy, unbalanced launches) and larger skins
  timeout 200 python3 benchmarks/probe/drive_probe.py --out $R/drive_probe.json > $R/drive_probe.log 2>&1 \
    || echo "drive_probe: rc $?" >> $R/table.txt
  sed "s/^/drive  /" $R/drive_probe.log >> $R/table.txt
fi
if [ -f .device/base_warplane.tgz ] && { has bits || has ab; }; then
  rm -rf /tmp/base && mkdir -p /tmp/base && tar xzf .device/base_warplane.tgz -C /tmp/base
fi
if has bits && [ -f .device/base_warplane.tgz ]; then
  PYTHONPATH=/tmp/site:/tmp/base timeout 120 python3 benchmarks/probe/bits_ab.py --save /tmp/bits_base.npz > $R/bits.log 2>&1
  PYTHONPATH=/tmp/site:$PWD timeout 120 python3 benchmarks/probe/bits_ab.py --save /tmp/bits_new.npz \
    --compare /tmp/bits_base.npz >> $R/bits.log 2>&1
  echo "bits_ab base vs this tree: rc $? $(tail -1 $R/bits.log)" >> $R/table.txt
fi
if has ab && [ -f .device/base_warplane.tgz ]; then
  for tree in /tmp/base $PWD /tmp/base $PWD; do
    tag=$([ $tree = /tmp/base ] && echo base || echo new)
    PYTHONPATH=/tmp/site:$tree timeout 120 python3 benchmarks/probe/drive_probe.py \
      --cases ${AB_CASES:-bench,v10,diagram} --skins 0.4 >> $R/ab_drive_$tag.log 2>&1 || echo "ab drive $tag: rc $?" >> $R/table.txt
    PYTHONPATH=/tmp/site:$tree timeout 90 python3 benchmarks/bench_engine.py --device cuda:0 --sizes 80 --steps 20000 \
      --repeats 3 --step-path graph >> $R/ab_graph_$tag.log 2>&1 || echo "ab graph $tag: rc $?" >> $R/table.txt
  done
  for f in $R/ab_drive_*.log; do sed "s/^/$(basename $f .log)  /" $f >> $R/table.txt; done
  for f in $R/ab_graph_*.log; do grep -h "^single" $f | sed "s/^/$(basename $f .log)  /" >> $R/table.txt; done
fi
(cd $OUT && tar czf regs_followup.tgz regs_followup)
cat $R/table.txt
