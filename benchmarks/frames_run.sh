#!/bin/sh
# One run of the frame-heavy sweep benchmarks/frames_sweep.toml on the CPU in the tree TREE (default: this
# checkout), into a temporary directory; for farm-bench, a tree against another (a git worktree):
#   farm-bench -n 6 --timeout 300 --pin 0,1 --vs "benchmarks/frames_run.sh /tmp/base" -- benchmarks/frames_run.sh
here=$(cd "$(dirname "$0")/.." && pwd)
tree=${1:-$here}
d=$(mktemp -d)
cd "$tree" && PYTHONPATH="$tree" python -m warplane sweep "$here/benchmarks/frames_sweep.toml" --out "$d/o" --device cpu \
  > /dev/null 2>&1
rc=$?
rm -rf "$d"
exit $rc
