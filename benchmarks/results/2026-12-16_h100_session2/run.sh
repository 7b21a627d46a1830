#!/usr/bin/env bash
# GPU session 2 (one call, after install): CUDA tests of the merged tree, then bench_engine A/B
# (this tree vs the f1f9075 baseline, alternated; sorting on/off from a shuffled order), then the
# gas-diagram sweep if time is left.  Everything under $OUT/r, tarred at the end; table last.
set -uo pipefail
start=$(date +%s); budget=${BUDGET:-520}
left() { echo $(( budget - ($(date +%s) - start) )); }
R=$OUT/r; mkdir -p $R
nvidia-smi --query-gpu=name,driver_version --format=csv,noheader > $R/card.txt
echo "commit ${COMMIT:-?} start $(date -u +%FT%TZ)" >> $R/card.txt
summary=()
# A. CUDA tests
timeout 170 python3 -m pytest tests/test_cuda.py tests/test_sorting.py -q -rs -p no:cacheprovider > $R/test_cuda.log 2>&1
summary+=("tests: $(tail -n 1 $R/test_cuda.log)")
# B. benchmarks
rm -rf /tmp/base && mkdir -p /tmp/base && tar xzf .device/baseline-f1f9075.tar.gz -C /tmp/base
A="--device cuda:0 --sizes 80 --ensembles 64 --steps 20000 --repeats 3"
bench() { local tag=$1; shift; timeout 100 "$@" > $R/$tag.log 2>&1; summary+=("$tag: $(grep -E '^(single|ensemble)' $R/$tag/*.txt 2>/dev/null | tr -s ' ' | tr '\n' ';')"); }
for round in 1 2; do
  [ $round = 1 ] || [ "$(left)" -gt 360 ] || break
  bench new$round python3 benchmarks/bench_engine.py $A --out $R/new$round
  bench base$round bash -c "cd /tmp/base && python3 benchmarks/bench_engine.py $A --out $R/base$round"
  bench shuf$round python3 benchmarks/bench_engine.py $A --shuffle --out $R/shuf$round
  bench sort$round python3 benchmarks/bench_engine.py $A --shuffle --sort-every 1000 --out $R/sort$round
  [ $round = 1 ] && [ "$(left)" -gt 330 ] && bench sortlat$round python3 benchmarks/bench_engine.py $A --sort-every 1000 --out $R/sortlat$round
done
# C. the gas diagram (V0 = 12.5-20 x 8 ratios, L = 80, t = 10^4, one batch of 24)
if [ "${SKIP_SWEEP:-0}" != 1 ] && [ "$(left)" -gt 170 ]; then
  timeout $(( $(left) - 25 )) python3 -m warplane.cli sweep media/reproduction/sweeps/diagram_gas_t10000.toml --out /tmp/gas --quiet > $R/gas.log 2>&1
  echo "rc $?" >> $R/gas.log
  python3 media/reproduction/pack_sweep.py /tmp/gas --out /tmp/gas_packed --every 10 >> $R/gas.log 2>&1 && tar czf $R/gas_packed.tar.gz -C /tmp gas_packed
  summary+=("gas: $(tail -n 2 $R/gas.log | tr '\n' ' ')")
fi
tar czf $OUT/s2.tar.gz -C $OUT r && rm -rf $R
printf '%s\n' "${summary[@]}"
