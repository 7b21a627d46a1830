"""Warp initialisation and device / precision resolution (shared by the modules that launch kernels)."""

from __future__ import annotations

import os
import sys
import tempfile

import warp as wp

_initialised = False
#: Printed by Warp's native library on every machine without a GPU; expected there, so not shown.
_NO_DRIVER = "Could not find or load the NVIDIA CUDA driver"


def init() -> None:
    """wp.init() once, without the banner and without the no-GPU driver notice (any other message
    Warp writes to stderr while initialising is passed through)."""
    global _initialised
    if _initialised:
        return
    wp.config.log_level = wp.LOG_WARNING if hasattr(wp, "LOG_WARNING") else wp.config.log_level
    wp.config.quiet = True
    try:
        fd = sys.stderr.fileno()
    except (AttributeError, OSError, ValueError):  # no real stderr (e.g. some notebook front ends)
        wp.init()
        _initialised = True
        return
    sys.stderr.flush()
    saved = os.dup(fd)
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        os.dup2(tmp.fileno(), fd)
        try:
            wp.init()
        finally:
            os.dup2(saved, fd)
            os.close(saved)
            tmp.seek(0)
            text = tmp.read().decode(errors="replace")
    kept = [line for line in text.splitlines() if _NO_DRIVER not in line]
    if kept:
        sys.stderr.write("\n".join(kept) + "\n")
    _initialised = True


def resolve_device(device) -> str:
    """Validate a device name ("cpu", "cuda", "cuda:0", ...) and return Warp's alias for it."""
    init()
    name = str(device) if device is not None else "cpu"
    if name.startswith("cuda") and not wp.is_cuda_available():
        raise ValueError(f"device {name!r} requested but CUDA is not available on this machine; "
                         f"available devices: {[d.alias for d in wp.get_devices()]}")
    try:
        return wp.get_device(name).alias
    except Exception:
        raise ValueError(f"unknown device {name!r}; available devices: "
                         f"{[d.alias for d in wp.get_devices()]}") from None


def device_name(device: str) -> str:
    """The hardware name of a Warp device: the card's (e.g. "NVIDIA H200") or the CPU's architecture."""
    init()
    return str(wp.get_device(device).name)


def resolve_precision(precision, device: str):
    """"float32" / "float64" / None (float64 on CPU, float32 on CUDA) -> Warp scalar type."""
    if precision is None:
        precision = "float64" if device == "cpu" else "float32"
    table = {"float32": wp.float32, "float64": wp.float64}
    if precision not in table:
        raise ValueError(f"precision must be one of {sorted(table)} or None, got {precision!r}")
    return precision, table[precision]
