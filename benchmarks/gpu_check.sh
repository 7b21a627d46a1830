#!/usr/bin/env bash
# The GPU check of a session that changes engine code, in one call on the GPU machine:
#   1. tests/test_cuda.py (verbose), its log named by date and card;
#   2. benchmarks/bench_engine.py on this tree and, if a baseline tarball is given, on the baseline
#      tree in the same call (same card), alternating new / baseline / new / baseline;
#   3. one tarball $OUT/gpu_check.tar.gz and a short table last.
#
# Usage (Warp already installed under /tmp/site, see the README's device notes):
#   export PYTHONPATH=/tmp/site:$PWD
#   bash benchmarks/gpu_check.sh [BASELINE.tar.gz]      # BASELINE: `git archive` of warplane/ + benchmarks/
# Environment: BENCH_ARGS (default "--sizes 80 --ensembles 64,256 --steps 20000"), SKIP_TESTS=1, SKIP_BENCH=1,
#   COMMIT (the commit to name in the log), BUDGET (seconds for the whole call, default 540: the tests get at most half, a benchmark round starts
#   only while 150 s are left). Results are plain files under $OUT/r, so a call cut short keeps them.
set -uo pipefail
start=$(date +%s)
budget=${BUDGET:-540}
left() { echo $(( budget - ($(date +%s) - start) )); }
OUT=${OUT:-/tmp/gpu_check_out}
mkdir -p "$OUT/r"
card=$(nvidia-smi --query-gpu=name --format=csv,noheader 2>/dev/null | head -1 | tr ' ' '_' )
card=${card:-unknown}
stamp=$(date -u +%Y-%m-%d)
echo "card $card date $stamp" | tee "$OUT/r/card.txt"
nvidia-smi -L >> "$OUT/r/card.txt" 2>&1
summary=()
if [ "${SKIP_TESTS:-0}" != 1 ]; then
  log="$OUT/r/${stamp}_${card}_test_cuda.log"
  { echo "# tests/test_cuda.py on $card, $(date -u +%FT%TZ), commit ${COMMIT:-unknown, set COMMIT}";
    timeout -s TERM $(( budget / 2 )) python3 -m pytest tests/test_cuda.py -v -rs -p no:cacheprovider 2>&1; } > "$log"
  summary+=("tests: $(tail -1 "$log")")
fi
if [ "${SKIP_BENCH:-0}" != 1 ]; then
  args=${BENCH_ARGS:-"--sizes 80 --ensembles 64,256 --steps 20000"}
  base_tar=${1:-}
  if [ -n "$base_tar" ]; then rm -rf /tmp/bench_base && mkdir -p /tmp/bench_base && tar xzf "$base_tar" -C /tmp/bench_base; fi
  for round in 1 2; do
    [ "$(left)" -gt 150 ] || { summary+=("round $round skipped: $(left) s left"); break; }
    python3 benchmarks/bench_engine.py --device cuda:0 $args --out "$OUT/r/new$round" > "$OUT/r/new$round.log" 2>&1
    summary+=("new  round $round: $(grep -E '^(single|ensemble)' "$OUT/r/new$round/"*.txt 2>/dev/null | tr -s ' ' | tr '\n' ';')")
    if [ -n "$base_tar" ]; then
      (cd /tmp/bench_base && python3 benchmarks/bench_engine.py --device cuda:0 $args --out "$OUT/r/base$round") \
        > "$OUT/r/base$round.log" 2>&1
      summary+=("base round $round: $(grep -E '^(single|ensemble)' "$OUT/r/base$round/"*.txt 2>/dev/null | tr -s ' ' | tr '\n' ';')")
    fi
  done
fi
tar czf "$OUT/gpu_check.tar.gz" -C "$OUT" r
printf '%s\n' "${summary[@]}"
