"""Sweep configuration: the ``[params]``/``[sweep]``/``[run]`` tables (the example in
:mod:`warplane.sweep`), their validation and the state points.

:class:`SweepConfig` validates them (every error names the key); :meth:`SweepConfig.points` lists the
:class:`StatePoint` s.  ``seed_mode``: "shared" (default) gives every point of a seed that seed, so
that all points of one seed start from the same initial configuration; "per_point" gives each point
its own seed, derived from (seed, V0, friction_ratio, ax, L) by :func:`derive_seed`.  The keys of
``[run]`` that only say how the points are computed (:data:`EXECUTION_KEYS`) may change between a
sweep and its resumption; docs/cli.md lists every key.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import numbers
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from ..config import RunConfig, _NAME_RE, check_run_limits, pop_steps, read_toml, tables_to_toml
from ..params import Params
from ..validation import require_number_list
from .scheduler import parse_scheduler

POINT_FORMAT = "warplane-sweep-point-1"
CONFIG_FILE = "sweep.toml"
POINTS_DIR = "points"
CSV_FILE = "phase_diagram.csv"
FIGURE_FILE = "phase_diagram.png"

TOP_KEYS = ("params", "sweep", "run")
SWEEP_KEYS = ("V0", "friction_ratio", "L", "ax", "seeds", "n_seeds", "seed_mode")
#: Values of ``[sweep] seed_mode``: every point of a seed starts from that seed's initial configuration
#: ("shared"), or each point from its own (``per_point``, seeds from :func:`derive_seed`).
SEED_MODES = ("shared", "per_point")
SWEEP_RUN_KEYS = ("name", "steps", "t_end", "average_from", "thermo_every", "correlation_every", "device",
                  "precision", "replicas_per_batch", "workers", "skin", "checkpoint_every", "scheduler",
                  "sort_every", "demixing_every")
#: [run] keys that only say how the points are computed; they may change between a sweep and its resumption.
EXECUTION_KEYS = ("name", "device", "replicas_per_batch", "workers", "checkpoint_every", "scheduler", "sort_every")
#: The ``phase`` of a point whose simulation failed (a failure record, see :func:`failure_result`).
FAILED_PHASE = "failed"
CHECKPOINT_DIR = "checkpoints"


# ------------------------------------------------------------------------------------ configuration
@dataclass(frozen=True)
class SweepRun:
    """The ``[run]`` table of a sweep (``steps`` resolved from ``t_end``; ``average_from`` in time units)."""

    steps: int
    average_from: float
    thermo_every: int = 100
    name: str = "sweep"
    device: str = "cpu"
    precision: str = "auto"
    replicas_per_batch: int = 64
    skin: float = 0.4
    correlation_every: int = 0
    workers: int = 1
    checkpoint_every: int = 0
    scheduler: str = ""
    sort_every: int | None = None
    demixing_every: int = 0

    @property
    def sim_precision(self) -> str | None:
        return None if self.precision == "auto" else self.precision


@dataclass(frozen=True)
class StatePoint:
    """One state point of a sweep: its Params, the sweep's seed and how the seed of its initial
    protocol follows from it (``seed_mode``, see :data:`SEED_MODES`; :attr:`run_seed`)."""

    params: Params
    seed: int
    seed_mode: str = "shared"

    def __post_init__(self) -> None:
        check_seed_mode(self.seed_mode, "seed_mode")

    @property
    def run_seed(self) -> int:
        """The seed given to the point's Simulation or replica: ``seed`` ("shared"), or
        :func:`derive_seed` of it and the point's V0, friction_ratio, ax, L ("per_point")."""
        if self.seed_mode == "shared":
            return int(self.seed)
        p = self.params
        return derive_seed(self.seed, p.V0, p.friction_ratio, p.ax, p.L)

    def seed_fields(self) -> dict:
        """What a point file records of the seeds beyond ``seed``: nothing for "shared" (the point
        files of such sweeps are unchanged), else ``seed_mode`` and ``derived_seed``."""
        if self.seed_mode == "shared":
            return {}
        return {"seed_mode": self.seed_mode, "derived_seed": self.run_seed}

    @property
    def key(self) -> str:
        """File name stem, e.g. ``V0=4.0_ar=1.0_ax=1.0_L=20.0_seed=0`` (ar = a_y/a_x)."""
        p = self.params
        return (f"V0={float(p.V0)!r}_ar={float(p.friction_ratio)!r}_ax={float(p.ax)!r}_L={float(p.L)!r}"
                f"_seed={self.seed}")


def check_seed_mode(value: Any, what: str = "sweep key 'seed_mode'") -> str:
    """``value`` if it is one of :data:`SEED_MODES`, else ValueError naming ``what`` and the allowed values."""
    if not isinstance(value, str) or value not in SEED_MODES:
        raise ValueError(f"{what} must be one of {list(SEED_MODES)} ('shared': every point of a seed starts from "
                         f"the same initial configuration; 'per_point': each point from its own), got {value!r}")
    return value


def derive_seed(seed: int, V0: float, friction_ratio: float, ax: float, L: float) -> int:
    """The seed of a point's initial protocol under ``seed_mode = "per_point"``: a 32-bit integer
    from :class:`numpy.random.SeedSequence` of entropy ``seed`` and spawn key the SHA-256 words of
    the point's values (``V0=..._ar=..._ax=..._L=...``, as in its key) -- the same on every machine
    and Python (no salted ``hash``), different for the points of one seed."""
    text = f"V0={float(V0)!r}_ar={float(friction_ratio)!r}_ax={float(ax)!r}_L={float(L)!r}"
    words = np.frombuffer(hashlib.sha256(text.encode("ascii")).digest(), dtype="<u4")
    return int(np.random.SeedSequence(int(seed), spawn_key=tuple(int(w) for w in words)).generate_state(1)[0])


def _number_list(key: str, value: Any, low: float, integer: bool = False) -> tuple:
    """A [sweep] list (:func:`warplane.validation.require_number_list`)."""
    return require_number_list(f"sweep key '{key}'", value, low, integer=integer, example=f"{key} = [1.0, 2.0]")


@dataclass(frozen=True)
class SweepConfig:
    """A validated sweep: base Params, the lists of the swept values and the run settings."""

    params: Params
    V0: tuple[float, ...]
    friction_ratio: tuple[float, ...]
    L: tuple[float, ...]
    ax: tuple[float, ...]
    seeds: tuple[int, ...]
    run: SweepRun
    warnings: tuple[str, ...] = ()
    seed_mode: str = "shared"

    # ---- construction
    @classmethod
    def from_dict(cls, data: Mapping[str, Any], name: str | None = None) -> "SweepConfig":
        """Validate a parsed sweep TOML document (``name``: the default run name, e.g. the file's stem)."""
        if not isinstance(data, Mapping):
            raise ValueError(f"sweep configuration must be a table, got {type(data).__name__}")
        unknown = sorted(set(data) - set(TOP_KEYS))
        if unknown:
            raise ValueError(f"unknown top-level key(s) {unknown} in the sweep configuration; "
                             f"allowed tables: {list(TOP_KEYS)}")
        for table in TOP_KEYS:
            if not isinstance(data.get(table, {}), Mapping):
                raise ValueError(f"'{table}' must be a table ([{table}]), got {data[table]!r}")
        if "sweep" not in data:
            raise ValueError("the sweep configuration needs a [sweep] table with V0 = [...] and friction_ratio = [...]")
        sw, rt = dict(data["sweep"]), dict(data.get("run", {}))
        for table, keys, allowed in (("sweep", sw, SWEEP_KEYS), ("run", rt, SWEEP_RUN_KEYS)):
            unknown = sorted(set(keys) - set(allowed))
            if unknown:
                raise ValueError(f"unknown key(s) {unknown} in [{table}]; allowed: {list(allowed)}")
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            base = Params.from_dict(data.get("params", {}))
        for key in ("V0", "friction_ratio"):
            if key not in sw:
                raise ValueError(f"[sweep] needs the list '{key}' (e.g. {key} = [1.0, 2.0])")
        V0 = _number_list("V0", sw["V0"], 0.0)
        fr = _number_list("friction_ratio", sw["friction_ratio"], 0.0)
        L = _number_list("L", sw["L"], 0.0) if "L" in sw else (float(base.L),)
        ax = _number_list("ax", sw["ax"], 0.0) if "ax" in sw else (float(base.ax),)
        if "seeds" in sw and "n_seeds" in sw:
            raise ValueError("[sweep] takes 'seeds' (a list) or 'n_seeds' (a count), not both")
        if "n_seeds" in sw:
            n = sw["n_seeds"]
            if isinstance(n, bool) or not isinstance(n, numbers.Integral) or n < 1:
                raise ValueError(f"sweep key 'n_seeds' must be an integer >= 1, got {n!r}")
            seeds = tuple(range(int(n)))
        else:
            seeds = _number_list("seeds", sw.get("seeds", [0]), 0, integer=True)
        seed_mode = check_seed_mode(sw.get("seed_mode", "shared"))
        for key, values in (("V0", V0), ("friction_ratio", fr), ("L", L), ("ax", ax)):
            for v in values:            # Params checks each value (range, N = density L^2 even ...)
                try:
                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore")
                        base.replace(**{key: v})
                except ValueError as err:
                    raise ValueError(f"sweep key '{key}' value {v!r}: {err}") from None
        if name is not None and "name" not in rt:
            rt["name"] = name if _NAME_RE.match(name) else "sweep"
        steps = pop_steps(rt, base.dt)
        if steps < 1:
            raise ValueError(f"run key 'steps' must be >= 1 for a sweep, got {steps}")
        average_from = rt.pop("average_from", None)
        rpb = rt.pop("replicas_per_batch", 64)
        if isinstance(rpb, bool) or not isinstance(rpb, numbers.Integral) or rpb < 1:
            raise ValueError(f"run key 'replicas_per_batch' must be an integer >= 1, got {rpb!r}")
        corr_every = rt.pop("correlation_every", 0)
        ck_every = rt.pop("checkpoint_every", 0)
        dmx_every = rt.pop("demixing_every", 0)
        workers = rt.pop("workers", 1)
        if isinstance(workers, bool) or not isinstance(workers, numbers.Integral) or workers < 1:
            raise ValueError(f"run key 'workers' must be an integer >= 1, got {workers!r}")
        scheduler = rt.pop("scheduler", "")
        parse_scheduler(scheduler, "run key 'scheduler'")
        # name, device, precision, skin, thermo_every: the checks of `warplane run`
        rc = RunConfig(steps=steps, **rt)
        # the skin's range and the box sizes Warp can hold, per box side (on CUDA: a whole batch)
        per_L = len(V0) * len(fr) * len(ax) * len(seeds)
        replicas = 1 if rc.device == "cpu" else min(int(rpb), per_L) if isinstance(rpb, numbers.Integral) else 1
        for value in L:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                p = base.replace(L=value)
            try:
                check_run_limits(p, rc.skin, replicas)
            except ValueError as err:
                raise ValueError(f"sweep key 'L' value {value!r}: {err}" if "'L'" in str(err) else str(err)) from None
        if steps % rc.thermo_every:
            raise ValueError(f"run key 'thermo_every' ({rc.thermo_every}) must divide the number of steps "
                             f"({steps}): the series are sampled at equal intervals up to the end")
        t_end = steps * base.dt
        if average_from is None:
            average_from = 0.5 * t_end
        if isinstance(average_from, bool) or not isinstance(average_from, numbers.Real) or not (
                0.0 <= average_from <= t_end):
            raise ValueError(f"run key 'average_from' must be a time in [0, t_end = {t_end:g}], got {average_from!r}")
        for key, every in (("correlation_every", corr_every), ("checkpoint_every", ck_every),
                           ("demixing_every", dmx_every)):
            if (isinstance(every, bool) or not isinstance(every, numbers.Integral) or every < 0
                    or (every and every % rc.thermo_every)):
                raise ValueError(f"run key '{key}' must be 0 (off) or a positive multiple of thermo_every "
                                 f"({rc.thermo_every}), got {every!r}")
        run = SweepRun(steps=steps, average_from=float(average_from), thermo_every=rc.thermo_every, name=rc.name,
                       device=rc.device, precision=rc.precision, replicas_per_batch=int(rpb), skin=rc.skin,
                       correlation_every=int(corr_every), workers=int(workers), checkpoint_every=int(ck_every),
                       scheduler=scheduler.strip(), sort_every=rc.sort_every, demixing_every=int(dmx_every))
        return cls(base, V0, fr, L, ax, seeds, run, tuple(str(w.message) for w in caught), seed_mode)

    @classmethod
    def load(cls, path: str | Path) -> "SweepConfig":
        """Read and validate a sweep TOML file."""
        path = Path(path)
        data = read_toml(path)
        try:
            return cls.from_dict(data, name=path.stem)
        except ValueError as err:
            raise ValueError(f"{path}: {err}") from None

    def replace_run(self, **changes: Any) -> "SweepConfig":
        return dataclasses.replace(self, run=dataclasses.replace(self.run, **changes))

    # ---- views
    def points(self) -> list[StatePoint]:
        """All state points, L slowest, then V0, friction_ratio, ax, seed."""
        out = []
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")   # the large-dt warning was collected once
            for L, v, fr, ax, s in itertools.product(self.L, self.V0, self.friction_ratio, self.ax, self.seeds):
                out.append(StatePoint(self.params.replace(L=L, V0=v, friction_ratio=fr, ax=ax), s, self.seed_mode))
        return out

    def to_dict(self) -> dict[str, dict[str, Any]]:
        sweep = {"V0": list(self.V0), "friction_ratio": list(self.friction_ratio), "L": list(self.L),
                 "ax": list(self.ax), "seeds": list(self.seeds), "seed_mode": self.seed_mode}
        return {"params": self.params.to_dict(), "sweep": sweep, "run": dataclasses.asdict(self.run)}

    def to_toml(self) -> str:
        """TOML text that :meth:`load` reads back to an equal SweepConfig (``seed_mode`` is written only
        when it is not the default "shared", ``sort_every`` only when given and ``demixing_every``
        only when on: the sweep.toml of such sweeps is unchanged)."""
        data = self.to_dict()
        if self.seed_mode == "shared":
            del data["sweep"]["seed_mode"]
        if self.run.sort_every is None:
            data["run"].pop("sort_every", None)
        if not self.run.demixing_every:
            del data["run"]["demixing_every"]
        return tables_to_toml(data, "# warplane sweep configuration (see docs/cli.md)")

    def differences(self, other: "SweepConfig") -> list[str]:
        """'table.key: a -> b' for every result-defining key that differs (execution keys ignored)."""
        a, b = self.to_dict(), other.to_dict()
        out = []
        for table in TOP_KEYS:
            for key in sorted(set(a[table]) | set(b[table])):
                if table == "run" and key in EXECUTION_KEYS:
                    continue
                if a[table].get(key) != b[table].get(key):
                    out.append(f"[{table}] {key}: {a[table].get(key)!r} -> {b[table].get(key)!r}")
        return out


