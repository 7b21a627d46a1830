"""Registers and stack frame (spills) of warplane's CUDA kernels, without a GPU: Warp's NVRTC compiles
each module to an sm_90 cubin here, and the cubin's .nv.info section holds each kernel's register count
(EIATTR_REGCOUNT) and frame size (EIATTR_FRAME_SIZE: bytes of local memory a thread, > 0 when registers
spill).  The replica-block kernel is compiled for 1024 threads a block with each register budget asked.

    python benchmarks/probe/cubin_regs.py [--regs 0,64,48] [--precision float32]
"""
import argparse
import os
import struct
import sys
import tempfile

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", ".."))
import warp as wp  # noqa: E402

wp.config.log_level = wp.LOG_WARNING
from warplane import kernels as K  # noqa: E402

EIATTR = {0x2f: "registers", 0x11: "frame_bytes"}


def kernel_resources(module) -> dict:
    """{attribute: value} of the (one) kernel of ``module`` from its sm_90 cubin (frame: the largest)."""
    paths = wp.compile_aot_module(module, arch=90, module_dir=tempfile.mkdtemp(), use_ptx=False)
    b = next(p for p in paths if str(p).endswith(".cubin")).read_bytes()
    shoff = struct.unpack_from("<Q", b, 0x28)[0]
    shentsize, shnum, shstrndx = struct.unpack_from("<HHH", b, 0x3A)
    hdr = [struct.unpack_from("<IIQQQQIIQQ", b, shoff + i * shentsize) for i in range(shnum)]
    strtab = hdr[shstrndx][4]
    out = {}
    for h in hdr:
        name = b[strtab + h[0]:b.index(b"\0", strtab + h[0])].decode()
        if name != ".nv.info":
            continue
        blob, i = b[h[4]:h[4] + h[5]], 0
        while i + 4 <= len(blob):
            fmt, attr, size = blob[i], blob[i + 1], struct.unpack_from("<H", blob, i + 2)[0]
            if fmt == 4:    # EIFMT_SVAL: (symbol, value)
                if attr in EIATTR and size == 8:
                    key = EIATTR[attr]
                    out[key] = max(out.get(key, 0), struct.unpack_from("<II", blob, i + 4)[1])
                i += 4 + size
            else:
                i += 4
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--regs", default="0,64,48", help="register budgets of the block kernel (0: launch bounds)")
    ap.add_argument("--precision", default="float32")
    a = ap.parse_args()
    k = K.get_kernels(wp.float32 if a.precision == "float32" else wp.float64, "wca")
    print(f"{'kernel':<40} {'registers':>9} {'frame bytes':>11}")
    for name in ("step", "build_list_cells"):
        r = kernel_resources(getattr(k, name).module)
        print(f"{name:<40} {r.get('registers', '?'):>9} {r.get('frame_bytes', 0):>11}")
    for regs in [int(x) for x in a.regs.split(",")]:
        for c in (1, 2, 8):
            r = kernel_resources(K.get_block_kernel(k, 1024, cluster=c, regs=regs).module)
            label = f"run_blocks 1024 x {c}, " + (f"__maxnreg__({regs})" if regs else "__launch_bounds__(1024)")
            print(f"{label:<40} {r.get('registers', '?'):>9} {r.get('frame_bytes', 0):>11}")


if __name__ == "__main__":
    main()
