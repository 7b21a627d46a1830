#!/usr/bin/env bash
# The arrest-statistics sweeps (docs/reproduction.md, "Arrest: how often, when, and for good?") on one GPU, all four at once
# (they share the card): float32, 16 seeds of (5, 0.2), (5, 0.5), (4, 0), (4, 1); float64, 4 seeds each.
#   bash media/reproduction/run_arrest.sh OUTDIR
# A sweep that is stopped resumes from its batch checkpoint when the same command runs again.
# Writes OUTDIR/<name>/ (a sweep directory each) and OUTDIR/<name>.log; prints the wall times last.
set -uo pipefail
out=${1:?usage: run_arrest.sh OUTDIR}
mkdir -p "$out"
names="arrest_V5_t10000 arrest_V4_t10000 arrest_V5_t10000_f64 arrest_V4_t10000_f64"
for n in $names; do
  ( t0=$(date +%s)
    python3 -m warplane.cli sweep "media/reproduction/sweeps/$n.toml" --out "$out/$n" --quiet > "$out/$n.log" 2>&1
    echo "rc $? wall $(( $(date +%s) - t0 )) s" >> "$out/$n.log" ) &
  sleep 5
done
wait
for n in $names; do echo "$n: $(tail -1 "$out/$n.log")"; done
