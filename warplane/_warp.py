"""Warp initialisation and device / precision resolution (shared by the modules that launch kernels)."""

from __future__ import annotations

import warp as wp

_initialised = False


def init() -> None:
    """wp.init() once, without the banner."""
    global _initialised
    if not _initialised:
        wp.config.log_level = wp.LOG_WARNING if hasattr(wp, "LOG_WARNING") else wp.config.log_level
        wp.config.quiet = True
        wp.init()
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


def resolve_precision(precision, device: str):
    """"float32" / "float64" / None (float64 on CPU, float32 on CUDA) -> Warp scalar type."""
    if precision is None:
        precision = "float64" if device == "cpu" else "float32"
    table = {"float32": wp.float32, "float64": wp.float64}
    if precision not in table:
        raise ValueError(f"precision must be one of {sorted(table)} or None, got {precision!r}")
    return precision, table[precision]
