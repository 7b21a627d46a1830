"""Run configuration for the command line: a TOML file with a ``[params]`` and a ``[run]`` table.

```toml
[params]            # warplane.Params fields; missing ones take Params' defaults
L = 40.0
V0 = 4.0
friction_ratio = 1.0

[run]
t_end = 300.0       # or steps = 300000 (exactly one of the two is required)
seed = 0
```

Every key is documented in docs/cli.md.  Unknown keys and wrong types raise ValueError naming the
key and the allowed keys / values.  This module holds no physics.
"""

from __future__ import annotations

import dataclasses
import numbers
import re
import tomllib
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

from .limits import MAX_STEPS, check_particle_arrays, skin_range
from .params import Params
from .validation import require_bool, require_choice, require_int, require_real, require_str

__all__ = ["RunConfig", "Config", "load_config", "config_from_dict", "default_config", "DEFAULT_CONFIG",
           "pop_steps", "read_toml", "check_run_limits"]

_NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")
PRECISIONS = ("auto", "float32", "float64")


@dataclass(frozen=True)
class RunConfig:
    """How a run is carried out and what it writes (the ``[run]`` table)."""

    steps: int
    name: str = "run"
    device: str = "cpu"
    precision: str = "auto"
    seed: int = 0
    skin: float = 0.4
    sort_every: int | None = None
    trajectory_every: int = 1000
    checkpoint_every: int = 10000
    thermo_every: int = 100
    movie: bool = True
    movie_every: int | None = None
    movie_fps: int = 30
    plot: bool = True

    def __post_init__(self) -> None:
        for key in ("steps", "seed", "trajectory_every", "checkpoint_every", "thermo_every", "movie_fps"):
            _check_int(key, getattr(self, key), low=0 if key in ("steps", "seed") else 1)
        if self.steps > MAX_STEPS:
            raise ValueError(f"run key 'steps' = {self.steps} is beyond the largest run warplane makes, "
                             f"{MAX_STEPS:.0e} steps (months even on a GPU; see warplane.limits); allowed: "
                             f"0 <= steps <= {MAX_STEPS}")
        if self.movie_every is not None:
            _check_int("movie_every", self.movie_every, low=1)
            if self.movie_every % self.trajectory_every:
                raise ValueError(f"run key 'movie_every' ({self.movie_every}) must be a multiple of "
                                 f"'trajectory_every' ({self.trajectory_every}): the movie is made from the "
                                 "trajectory frames")
        _check_str("name", self.name)
        if not _NAME_RE.match(self.name):
            raise ValueError(f"run key 'name' must be letters, digits, '_', '-', '.' (starting with a letter "
                             f"or digit), got {self.name!r}")
        _check_str("device", self.device)
        if self.device != "cpu" and not re.match(r"^cuda(:\d+)?$", self.device):
            raise ValueError(f"run key 'device' must be 'cpu', 'cuda' or 'cuda:<index>', got {self.device!r}")
        _check_str("precision", self.precision)
        require_choice("run key 'precision'", self.precision, PRECISIONS)
        object.__setattr__(self, "skin", require_real("run key 'skin'", self.skin, low=0.0, low_open=True,
                                                      note="Verlet-list skin in sigma"))
        if self.sort_every is not None:  # steps between spatial sorts, 0 = off, None = the plan's
            _check_int("sort_every", self.sort_every, low=0)
        for key in ("movie", "plot"):
            require_bool(f"run key '{key}'", getattr(self, key))

    @property
    def movie_stride(self) -> int:
        """Trajectory frames per movie frame."""
        return 1 if self.movie_every is None else self.movie_every // self.trajectory_every

    @property
    def sim_precision(self) -> str | None:
        return None if self.precision == "auto" else self.precision


RUN_KEYS = [f.name for f in dataclasses.fields(RunConfig)] + ["t_end"]
TOP_KEYS = ["params", "run"]


def _check_int(key: str, value: Any, low: int) -> None:
    """A [run] key that must be an integer >= low (:func:`warplane.validation.require_int`)."""
    require_int(f"run key '{key}'", value, low=low)


def _check_str(key: str, value: Any) -> None:
    """A [run] key that must be a string (:func:`warplane.validation.require_str`)."""
    require_str(f"run key '{key}'", value)


@dataclass(frozen=True)
class Config:
    """A complete run configuration: the model's :class:`Params` and the :class:`RunConfig`."""

    params: Params
    run: RunConfig
    warnings: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, dict[str, Any]]:
        # sort_every only where set: config.toml files of runs without it stay as they were
        run = {k: v for k, v in dataclasses.asdict(self.run).items() if v is not None}
        return {"params": self.params.to_dict(), "run": run}

    def to_toml(self) -> str:
        """TOML text that :func:`load_config` reads back to an equal Config."""
        return tables_to_toml(self.to_dict(), "# warplane run configuration (see docs/cli.md)")

    def replace_run(self, **changes: Any) -> "Config":
        run = dataclasses.replace(self.run, **changes)
        if "skin" in changes:
            check_run_limits(self.params, run.skin)
        return Config(self.params, run, self.warnings)


def _toml_value(value: Any) -> str:
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, numbers.Integral):
        return str(int(value))
    if isinstance(value, numbers.Real):
        return repr(float(value))
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    raise ValueError(f"cannot write {value!r} to TOML")


def tables_to_toml(tables: dict, header: str) -> str:
    """TOML text of {table: {key: value}} (the value types of warplane configs), with a comment header."""
    lines = [header, ""]
    for table, values in tables.items():
        lines.append(f"[{table}]")
        for key, value in values.items():
            lines.append(f"{key} = {_toml_value(value)}")
        lines.append("")
    return "\n".join(lines)


def check_run_limits(params: Params, skin: float, replicas: int = 1) -> None:
    """The run keys that depend on the model: the skin's range and the box size Warp can hold."""
    low, high = skin_range(params.cutoff)
    require_real("run key 'skin'", skin, low, high, low_open=True,
                 note=f"at most twice the interaction cut-off {params.cutoff:.4g}")
    need = 3.0 * (params.cutoff + skin)
    if params.L < need:
        raise ValueError(f"run key 'skin' = {skin!r} is too large for the box: the neighbour grid needs "
                         f"L >= 3 (cut-off + skin) = {need:.4g}, got L = {params.L:g}; use a smaller skin")
    check_particle_arrays(params.L, params.density, params.cutoff, skin, replicas)


def config_from_dict(data: Mapping[str, Any], name: str | None = None, steps: int | None = None) -> Config:
    """Validate a parsed TOML document.  ``name`` is the default run name (e.g. the file's stem);
    ``steps`` (e.g. ``--steps``) replaces the table's ``steps`` / ``t_end`` and may stand in for both."""
    if not isinstance(data, Mapping):
        raise ValueError(f"configuration must be a table, got {type(data).__name__}")
    unknown = sorted(set(data) - set(TOP_KEYS))
    if unknown:
        raise ValueError(f"unknown top-level key(s) {unknown} in the configuration; allowed tables: {TOP_KEYS}")
    params_table = data.get("params", {})
    run_table = data.get("run", {})
    for table, value in (("params", params_table), ("run", run_table)):
        if not isinstance(value, Mapping):
            raise ValueError(f"'{table}' must be a table ([{table}]), got {value!r}")
    unknown = sorted(set(run_table) - set(RUN_KEYS))
    if unknown:
        raise ValueError(f"unknown key(s) {unknown} in [run]; allowed: {RUN_KEYS}")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        params = Params.from_dict(params_table)
    run = dict(run_table)
    if name is not None and "name" not in run:
        run["name"] = name if _NAME_RE.match(name) else "run"
    if steps is None:
        steps = pop_steps(run, params.dt)
    else:
        run.pop("steps", None)
        run.pop("t_end", None)
    cfg = RunConfig(steps=steps, **run)
    check_run_limits(params, cfg.skin)
    return Config(params, cfg, tuple(str(w.message) for w in caught))


def pop_steps(run: dict, dt: float) -> int:
    """Remove 'steps' / 't_end' from a [run] table and return the number of steps (exactly one of
    the two must be given; t_end must be a whole number of time steps dt)."""
    steps, t_end = run.pop("steps", None), run.pop("t_end", None)
    if (steps is None) == (t_end is None):
        raise ValueError("[run] needs exactly one of 'steps' (integer) or 't_end' (simulated time), "
                         f"got steps = {steps!r}, t_end = {t_end!r}")
    if t_end is not None:
        require_real("run key 't_end'", t_end, low=0.0)
        if t_end / dt > MAX_STEPS:
            raise ValueError(f"run key 't_end' = {t_end!r} is {t_end / dt:.3g} steps of dt = {dt!r}, beyond the "
                             f"largest run warplane makes ({MAX_STEPS:.0e} steps); allowed: t_end <= "
                             f"{MAX_STEPS * dt:g}")
        steps = round(t_end / dt)
        if abs(steps * dt - t_end) > 1e-9 * max(1.0, t_end):
            raise ValueError(f"run key 't_end' = {t_end!r} is not a whole number of time steps dt = {dt!r}")
    return steps


def read_toml(path: str | Path) -> dict:
    """A TOML file as a dict; a missing, unreadable or malformed file raises ValueError naming it."""
    path = Path(path)
    try:
        with path.open("rb") as fh:
            data = fh.read()
    except FileNotFoundError:
        raise ValueError(f"configuration file {str(path)!r} does not exist") from None
    except IsADirectoryError:
        raise ValueError(f"configuration file {str(path)!r} is a directory") from None
    except OSError as err:  # permission, an I/O error of the disk ...: a file-system error (exit 1)
        raise OSError(err.errno, f"could not read the configuration file {str(path)!r}: "
                                 f"{err.strerror or err}") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as err:
        raise ValueError(f"configuration file {str(path)!r} is not UTF-8 text (byte {err.start}: "
                         f"{data[err.start:err.start + 1]!r}); a TOML file is UTF-8 text") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ValueError(f"configuration file {str(path)!r} is not valid TOML: {err}") from None
    except RecursionError:
        raise ValueError(f"configuration file {str(path)!r} is not valid TOML (nested too deeply)") from None


def load_config(path: str | Path, steps: int | None = None) -> Config:
    """Read and validate a run configuration TOML file (``steps``: see :func:`config_from_dict`)."""
    path = Path(path)
    data = read_toml(path)
    try:
        return config_from_dict(data, name=path.stem, steps=steps)
    except ValueError as err:
        raise ValueError(f"{path}: {err}") from None


#: The built-in example of ``warplane run`` without a configuration file: lane formation at
#: V0 = 4, a_y/a_x = 1, L = 40 (N = 1600).  Phi grows from ~0.14 (mixed) to ~0.6 by t = 300
#: (measured on CPU, seed 0; about 2 minutes at ~3000 steps/s).
DEFAULT_CONFIG = {
    "params": {"L": 40.0, "density": 1.0, "V0": 4.0, "friction_ratio": 1.0},
    "run": {"name": "lanes", "t_end": 300.0, "seed": 0, "trajectory_every": 1000,
            "checkpoint_every": 20000, "thermo_every": 200},
}


def default_config() -> Config:
    return config_from_dict(DEFAULT_CONFIG)
