#!/usr/bin/env bash
# The Dask stack for a GPU machine without a package registry: downloads into .device/wheels/ (git-ignored)
# the wheels of dask, distributed and dask-cuda at the versions dask-cuda pins (rapids-dask-dependency
# 26.10: dask, distributed 2026.7.1; the set that ran `--scheduler local-cuda` on an H200), for Python 3.12
# on x86-64 Linux, without their common dependencies (click, cloudpickle, fsspec, jinja2, msgpack, pandas,
# psutil, pyyaml, sortedcontainers, toolz, urllib3 ...: install those too where the machine lacks them).
# Copy .device/wheels/ to the machine and install there:
#   python3 -m pip install --no-index --no-deps .device/wheels/*.whl
# Usage (here, in the checkout): bash benchmarks/device_dask_wheels.sh    (~1 MB a wheel, ~4 MB in all)
set -euo pipefail
top=$(git rev-parse --show-toplevel)
grep -qx '/.device/' "$top/.git/info/exclude" 2>/dev/null || echo '/.device/' >> "$top/.git/info/exclude"
mkdir -p "$top/.device/wheels"
python3 -m pip download -q --no-deps --only-binary=:all: --python-version 3.12 --implementation cp \
  --platform manylinux_2_28_x86_64 --platform manylinux_2_17_x86_64 --platform manylinux2014_x86_64 \
  -d "$top/.device/wheels" dask==2026.7.1 distributed==2026.7.1 "dask-cuda==26.10.*" "rapids-dask-dependency==26.10.*" \
  tornado zict tblib partd locket importlib_metadata
ls -la "$top/.device/wheels"
