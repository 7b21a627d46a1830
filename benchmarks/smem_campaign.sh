#!/usr/bin/env bash
# The shared-memory modes of the replica blocks on a GPU, in two calls (each < 10 min):
#   PARTS="probe test": the modes' probe (benchmarks/probe/smem_probe.py: each mode in its own process,
#                       float64 and float32), then tests/test_cuda.py without the modes that did not run
#                       bit for bit like the graph path (their names kept in /tmp/smem_modes);
#   PARTS=bench:        benchmarks/smem_check.sh PART=bench with the modes that did.
# Usage (Warp under /tmp/site):  export PYTHONPATH=/tmp/site:$PWD; PARTS="probe test" bash benchmarks/smem_campaign.sh
set -uo pipefail
OUT=${OUT:-/tmp/smem_campaign}; mkdir -p $OUT
PARTS=${PARTS:-probe test}
case " $PARTS " in *" probe "*)
  for p in float64 float32; do
    timeout 230 python3 benchmarks/probe/smem_probe.py --precision $p > $OUT/probe_$p.txt 2>&1
    cat $OUT/probe_$p.txt
  done
  ok=""; deselect=""
  for m in copy push; do
    all=$(cat $OUT/probe_*.txt | grep -cE " $m:[0-9]+:")
    same=$(cat $OUT/probe_*.txt | grep -E " $m:[0-9]+:" | grep -c "RESULT same")
    if [ "$all" -gt 0 ] && [ "$all" = "$same" ]; then ok="$ok $m"; else deselect="$deselect and not $m"; fi
  done
  echo "0$ok" > /tmp/smem_modes; echo "${deselect# and }" > /tmp/smem_deselect ;;
esac
modes=$(cat /tmp/smem_modes 2>/dev/null || echo 0)
echo "modes bitwise like the graph path: $modes"
export WARPLANE_BLOCK_SMEM=$(echo "$modes" | awk '{print $NF}')   # push, else copy, else 0: runs that name none
case " $PARTS " in *" test "*)
  OUT=$OUT PART=test TEST_LIMIT=${TEST_LIMIT:-200} TEST_K="$(cat /tmp/smem_deselect 2>/dev/null)" \
    bash benchmarks/smem_check.sh | tail -n 4 ;;
esac
case " $PARTS " in *" bench "*) OUT=$OUT PART=bench MODES="$modes" bash benchmarks/smem_check.sh ;; esac
