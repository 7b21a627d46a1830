"""Parameter sweeps over state points (V0, a_y/a_x, a_x, L, seed) and the phase diagram (paper Fig. 4).

A sweep configuration (TOML) has three tables::

    [params]                 # the base warplane.Params
    L = 20.0
    [sweep]                  # lists; every combination is a state point
    V0 = [1.0, 3.0, 5.0]
    friction_ratio = [0.2, 1.0]
    seeds = [0, 1]           # or n_seeds = 2; optional: L = [...], ax = [...], seed_mode = "per_point"
    [run]
    t_end = 200.0            # or steps
    average_from = 100.0     # start of the time averages (default: half the run)

Each state point runs the paper's initial protocol and ``steps`` steps; Phi (eq. def-phi, strips
parallel to x), Phi_y and the drift velocity u_d are recorded every ``thermo_every`` steps from the
device reductions of ``thermo()``, averaged over t >= average_from and classified with
:func:`warplane.analysis.classify_features`.  Every point is written to ``DIR/points/<key>.json``
(scalars) and ``DIR/points/<key>.npz`` (the series) as soon as it is done, atomically; a restarted
sweep skips the points already written and continues a point or batch that was stopped mid-run from
its checkpoint (``DIR/checkpoints/``, written when stopped and every ``checkpoint_every`` steps).  On
CPU each point is its own :class:`warplane.Simulation`; on CUDA points of equal L run together as
:class:`warplane.Ensemble` batches.  docs/cli.md lists every key.

The package, a module a job:

* :mod:`~warplane.sweep.config`: :class:`SweepConfig`, :class:`SweepRun`, :class:`StatePoint`, the key
  lists, the seeds of ``seed_mode``;
* :mod:`~warplane.sweep.scheduler`: where the points run (``--scheduler``, :class:`SchedulerSpec`);
* :mod:`~warplane.sweep.runner`: :func:`run_points` (in this process, :class:`BatchSettings`), batch
  checkpoints, worker processes;
* :mod:`~warplane.sweep.dispatch`: :func:`run_sweep`, the sweep as a whole (here, workers or Dask);
* :mod:`~warplane.sweep.store`: the sweep directory and its point files (:func:`load_results`,
  :func:`load_series`, :func:`load_failures`, :func:`relabel_points`);
* :mod:`~warplane.sweep.results`: a point's scalars (:func:`point_result`, :func:`failure_result`),
  its phase and the seeds averaged (:func:`aggregate_seeds`);
* :mod:`~warplane.sweep.diagram`: the phase diagram's CSV and figure (:func:`write_phase_diagram`);
* :mod:`~warplane.sweep.dask_runner`: the points as Dask tasks (needs dask only when used).
"""

from __future__ import annotations

from .config import (CHECKPOINT_DIR, CONFIG_FILE, CSV_FILE, EXECUTION_KEYS, FAILED_PHASE, FIGURE_FILE, POINT_FORMAT,
                     POINTS_DIR, SEED_MODES, SWEEP_KEYS, SWEEP_RUN_KEYS, TOP_KEYS, StatePoint, SweepConfig, SweepRun,
                     check_seed_mode, derive_seed)
from .diagram import read_phase_csv, write_phase_diagram
from .dispatch import run_sweep
from .results import CSV_COLUMNS, aggregate_seeds, failure_result, figure_phase, point_phase, point_result
from .runner import BatchSettings, _batches, _resume_batch, run_points
from .store import (RESULT_FIELDS, finished_keys, load_failures, load_results, load_series, prepare_directory,
                    relabel_points, remove_leftovers)

__all__ = ["SweepConfig", "SweepRun", "StatePoint", "run_sweep", "run_points", "load_results", "load_series",
           "load_failures", "failure_result", "FAILED_PHASE",
           "aggregate_seeds", "SWEEP_KEYS", "SWEEP_RUN_KEYS", "POINTS_DIR", "CONFIG_FILE", "CSV_FILE",
           "FIGURE_FILE", "BatchSettings", "SEED_MODES", "derive_seed", "point_result", "point_phase"]
