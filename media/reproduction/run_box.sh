#!/usr/bin/env bash
# The box-size sweeps (docs/reproduction.md, "Correlation lengths and box size"): (5, 0.2) and (4, 0) at L = 120,
# 8 seeds each, t = 10^4, both at once on one GPU, each stopped after LIMIT seconds (default 480; a
# stopped sweep continues from its batch checkpoint when run again on the same machine), then packed:
#   bash media/reproduction/run_box.sh WORKDIR OUT.tar.gz [LIMIT]
set -uo pipefail
work=${1:?usage: run_box.sh WORKDIR OUT.tar.gz [LIMIT]}; tarball=${2:?}; limit=${3:-480}
mkdir -p "$work/packed"
names="box_L120_V5_t10000 box_L120_V4_t10000"
for n in $names; do
  ( timeout -s TERM "$limit" python3 -m warplane.cli sweep "media/reproduction/sweeps/$n.toml" --out "$work/$n" --quiet \
      >> "$work/$n.log" 2>&1; echo "rc $? $(date -u +%T)" >> "$work/$n.log" ) &
done
wait
for n in $names; do
  python3 media/reproduction/pack_sweep.py "$work/$n" --out "$work/packed/$n" --every 10 >> "$work/$n.log" 2>&1
  cp "$work/$n.log" "$work/packed/"
done
tar czf "$tarball" -C "$work/packed" .
for n in $names; do echo "$n: $(grep '^rc' "$work/$n.log" | tail -1)"; done
