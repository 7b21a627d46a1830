"""Where a sweep's points run: the ``--scheduler`` / ``[run] scheduler`` value parsed into a
:class:`SchedulerSpec` (needs no dask; :mod:`warplane.sweep.dask_runner` connects to it)."""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

__all__ = ["SCHEDULER_FORMS", "SchedulerSpec", "parse_scheduler", "scheduler_summary"]

SCHEDULER_FORMS = ("tcp://HOST:PORT (a running Dask scheduler; also tls://, ucx://, ws://, wss://), "
                   "local:N (a LocalCluster of N single-threaded worker processes, N >= 1) or local-cuda "
                   "(dask-cuda's LocalCUDACluster, one worker per GPU)")
_ADDRESS_RE = re.compile(r"^(tcp|tls|ucx|ws|wss)://\S+$")


@dataclass(frozen=True)
class SchedulerSpec:
    """A parsed ``--scheduler`` value: ``kind`` is 'address', 'local' or 'local-cuda'."""

    kind: str
    address: str | None = None
    n_workers: int | None = None


def parse_scheduler(value: Any, what: str = "--scheduler") -> SchedulerSpec | None:
    """The scheduler named by ``value`` ("" or "none": None, in-process); ``what`` names the option or
    key in the error message, which lists the allowed forms.  Needs no dask."""
    if value is None:
        return None
    if not isinstance(value, str):
        raise ValueError(f"{what} must be a string: {SCHEDULER_FORMS}; got {value!r}")
    text = value.strip()
    if text.lower() in ("", "none"):
        return None
    if text == "local-cuda":
        return SchedulerSpec("local-cuda")
    if text.startswith("local:"):
        n = text[len("local:"):]
        if not (n.isascii() and n.isdigit()) or int(n) < 1:
            raise ValueError(f"{what} local:N needs a number of workers N >= 1, got {value!r}; allowed: "
                             f"{SCHEDULER_FORMS}")
        return SchedulerSpec("local", n_workers=int(n))
    if text.lower().startswith("inproc://"):
        raise ValueError(f"{what} {value!r}: an inproc:// address reaches a scheduler in the same process only, "
                         f"which a sweep cannot start; from Python pass run_sweep(..., client=Client(...)); "
                         f"allowed: {SCHEDULER_FORMS}")
    if _ADDRESS_RE.match(text):
        return SchedulerSpec("address", address=text)
    raise ValueError(f"{what} must be {SCHEDULER_FORMS}; got {value!r}")


def scheduler_summary(spec: SchedulerSpec | None) -> str:
    """A few words on where the points run, for the command line's opening message."""
    if spec is None:
        return "in this process"
    if spec.kind == "local":
        return f"on a local Dask cluster of {spec.n_workers} worker process(es)"
    if spec.kind == "local-cuda":
        return "on a local dask-cuda cluster (one worker per GPU)"
    return f"on the Dask scheduler {spec.address}"

