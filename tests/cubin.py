"""Registers and stack frame (spills) of a Warp CUDA kernel, without a GPU: Warp's NVRTC compiles the
module to an sm_90 cubin, whose .nv.info section holds each kernel's register count (EIATTR_REGCOUNT) and
frame size (EIATTR_FRAME_SIZE: bytes of local memory a thread, > 0 when registers spill)."""

import struct
import tempfile

import warp as wp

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
