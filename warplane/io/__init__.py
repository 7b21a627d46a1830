"""Input/output: GSD trajectories, exact checkpoints, atomic file writes, thermo.csv."""

from .atomic import atomic_write, atomic_write_bytes, atomic_write_text
from .checkpoint import CHECKPOINT_FORMAT, load_checkpoint, read_checkpoint, save_checkpoint
from .thermo import read_thermo
from .trajectory import (GSDWriter, iter_frames, read_frame, read_log, read_trajectory, trajectory_length,
                         truncate_trajectory)

__all__ = ["atomic_write", "atomic_write_bytes", "atomic_write_text", "CHECKPOINT_FORMAT",
           "save_checkpoint", "load_checkpoint", "read_checkpoint", "GSDWriter", "read_trajectory", "iter_frames",
           "read_frame", "read_log", "trajectory_length", "truncate_trajectory", "read_thermo"]
