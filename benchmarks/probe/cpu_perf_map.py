"""Warp's CPU kernels by name under Linux ``perf``: runs N = L^2 particles on the CPU and, once the
kernels are loaded, writes ``/tmp/perf-<pid>.map`` (perf's map of JIT code: address, size, name) for
the step and the list build, then steps on.  ``perf report`` then names them instead of "[JIT]", and
the addresses printed here, with the object files Warp compiled (``objdump -d`` of the .o printed),
place each sample in the kernel's code.

    perf record -F 5000 -o /tmp/p.data python benchmarks/probe/cpu_perf_map.py [--L 80] [--steps 4000]
    perf report -i /tmp/p.data --sort sym
    perf script -i /tmp/p.data -F ip,sym     # per-sample addresses: subtract the printed base

Session 24 (docs/performance.md): the float64 CPU step at N = 6400 spent ~40 % of its samples in the
pair-once row loop and ~53 % in the integration (the two implicit kicks' packed division, the wrap and
the tests); the list build ~11 % of the step kernel's samples.
"""
import argparse
import ctypes
import os
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", ".."))
import warp as wp  # noqa: E402

import warplane as wl  # noqa: E402
from warplane import kernels as K  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--L", type=float, default=80.0)
    ap.add_argument("--steps", type=int, default=4000)
    ap.add_argument("--precision", default="float64")
    a = ap.parse_args(argv)
    p = wl.Params(L=a.L, V0=4.0, ax=5.0, friction_ratio=0.5, init_steps=0)
    sim = wl.Simulation(p, device="cpu", seed=0, precision=a.precision)
    sim.run(500)   # compiles and loads the kernels, melts the lattice
    k = K.get_kernels(wp.float64 if a.precision == "float64" else wp.float32, "wca")
    rows = []
    for name in ("step_serial", "build_cells_serial"):
        kernel = getattr(k, name)
        module_exec = next(iter(kernel.module.execs.values()))
        address = ctypes.cast(module_exec.get_kernel_hooks(kernel).forward, ctypes.c_void_p).value
        rows.append(f"{address:x} 8000 {name}")
        print(f"{name}: {address:#x} ({module_exec.binary_path})")
    with open(f"/tmp/perf-{os.getpid()}.map", "w") as fh:
        fh.write("\n".join(rows) + "\n")
    t = time.perf_counter()
    sim.run(a.steps)
    print(f"{(time.perf_counter() - t) / a.steps * 1e6:.1f} us/step over {a.steps} steps")
    return 0


if __name__ == "__main__":
    sys.exit(main())
