"""Trajectories in GSD files (HOOMD schema), readable by ``gsd.hoomd.open`` and HOOMD-blue tools.

Conventions of a warplane frame:

* ``configuration/box`` = [L, L, 0, 0, 0, 0] and ``configuration/dimensions`` = 2 (2D: Lz = 0);
  ``configuration/step`` = steps since the end of the initial protocol.
* ``particles/position`` (N, 3) float32, z = 0.  HOOMD boxes span [-L/2, L/2) while warplane's
  positions lie in [0, L): the file holds ``x - L/2`` (and ``y - L/2``); :func:`read_trajectory`
  adds L/2 back.  ``particles/image`` (N, 3) int32 keeps the unwrapped positions consistent
  (unwrapped = position + image * L, in either convention).
* ``particles/velocity`` (N, 3) float32, z = 0.
* ``particles/types`` = ["A", "B"]; ``particles/typeid`` 0 ("A") means s = +1 (driven to +x),
  1 ("B") means s = -1 (driven to -x).
* ``particles/mass`` and ``particles/diameter`` are the model's m and sigma.
* ``log/warplane/<name>``: scalar time series of the frame (float64, shape (1,)): ``time`` and,
  for frames written from a :class:`~warplane.Simulation`, every entry of ``sim.thermo()``
  (``order_parameter``, ``kinetic_energy``, ``potential_energy``, ``total_energy``,
  ``drift_velocity``, ...).

Positions and velocities are stored in single precision: a trajectory is for analysis and movies;
exact continuation uses the checkpoints of :mod:`warplane.io.checkpoint`.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Iterator, Mapping

import gsd.hoomd
import numpy as np

from ..params import Params
from ..state import Snapshot

__all__ = ["GSDWriter", "read_trajectory", "iter_frames", "read_frame", "read_log", "trajectory_length",
           "truncate_trajectory", "frame_steps", "TYPES", "LOG_PREFIX"]

#: Particle type names: "A" is s = +1, "B" is s = -1.
TYPES = ("A", "B")
#: Prefix of warplane's entries in the frames' ``log/`` chunks.
LOG_PREFIX = "warplane/"


def _is_face(obj) -> bool:
    from ..face import Face

    return isinstance(obj, Face)


def snapshot_to_frame(snap: Snapshot, params: Params | None = None,
                      log: Mapping[str, Any] | None = None) -> gsd.hoomd.Frame:
    """A HOOMD-schema frame of ``snap`` (see the module docstring for the conventions)."""
    L = snap.L
    n = snap.N
    half = 0.5 * L
    images = np.zeros((n, 2), np.int32) if snap.images is None else snap.images.astype(np.int32).copy()
    pos = (snap.positions - half).astype(np.float32)
    # float32 rounding can put x - L/2 exactly on +L/2; wrap it to -L/2 and count the image
    over = pos >= np.float32(half)
    pos[over] -= np.float32(L)
    images[over] += 1
    under = pos < np.float32(-half)
    pos[under] += np.float32(L)
    images[under] -= 1
    frame = gsd.hoomd.Frame()
    frame.configuration.step = int(snap.step)
    frame.configuration.dimensions = 2
    frame.configuration.box = np.array([L, L, 0.0, 0.0, 0.0, 0.0], dtype=np.float32)
    frame.particles.N = n
    frame.particles.types = list(TYPES)
    frame.particles.typeid = (snap.species == -1).astype(np.uint32)
    frame.particles.position = np.column_stack([pos, np.zeros(n, np.float32)])
    frame.particles.velocity = np.column_stack([snap.velocities, np.zeros(n)]).astype(np.float32)
    frame.particles.image = np.column_stack([images, np.zeros(n, np.int32)]).astype(np.int32)
    if params is not None:
        frame.particles.mass = np.full(n, params.mass, np.float32)
        frame.particles.diameter = np.full(n, params.sigma, np.float32)
    entries = {"time": float(snap.time)}
    for key, value in (log or {}).items():
        if key == "step":
            continue
        entries[key] = value
    for key, value in entries.items():
        frame.log[LOG_PREFIX + key] = np.array([value], dtype=np.float64).reshape(-1)
    return frame


def frame_to_snapshot(frame: gsd.hoomd.Frame) -> Snapshot:
    """Undo :func:`snapshot_to_frame`: positions back in [0, L), typeid back to s = +-1."""
    box = np.asarray(frame.configuration.box, dtype=np.float64)
    L = float(box[0])
    if L <= 0 or abs(box[1] - L) > 1e-6 * L:
        raise ValueError(f"warplane reads square 2D boxes only, got box {box.tolist()}")
    types = list(frame.particles.types)
    if types[: len(TYPES)] != list(TYPES) or len(types) != len(TYPES):
        raise ValueError(f"particle types must be {list(TYPES)} (s = +1, -1), got {types}")
    n = int(frame.particles.N)
    pos = np.asarray(frame.particles.position, dtype=np.float64)[:, :2] + 0.5 * L
    img = (np.zeros((n, 2), np.int32) if frame.particles.image is None
           else np.asarray(frame.particles.image, dtype=np.int64)[:, :2])
    shift = np.floor(pos / L)
    pos -= shift * L
    pos[pos >= L] = 0.0
    img = (img + shift.astype(np.int64)).astype(np.int32)
    vel = (np.zeros((n, 2)) if frame.particles.velocity is None
           else np.asarray(frame.particles.velocity, dtype=np.float64)[:, :2])
    species = np.where(np.asarray(frame.particles.typeid) == 0, 1, -1).astype(np.int8)
    t = frame.log.get(LOG_PREFIX + "time")
    time = float(np.asarray(t).reshape(-1)[0]) if t is not None else 0.0
    return Snapshot(pos, vel, species, L, time, int(frame.configuration.step), img)


def frame_log(frame: gsd.hoomd.Frame) -> dict[str, float]:
    """The frame's warplane log entries as {name: float} (prefix removed), plus ``step``."""
    out: dict[str, float] = {"step": int(frame.configuration.step)}
    for key, value in frame.log.items():
        if key.startswith(LOG_PREFIX):
            arr = np.asarray(value).reshape(-1)
            if arr.size == 1:
                out[key[len(LOG_PREFIX):]] = float(arr[0])
    return out


class GSDWriter:
    """Write frames of a simulation to a GSD file.

    ``GSDWriter(path, sim, every=k)`` attaches itself (``sim.attach(writer.write, every=k)``);
    ``GSDWriter(path, sim_or_params)`` without ``every`` writes only when :meth:`write` is called.
    The file is flushed after every ``flush_every`` frames, so an interrupted run leaves a
    readable file holding all flushed frames.  Use as a context manager or call :meth:`close`.

    Parameters
    ----------
    path : str or os.PathLike
        The GSD file to write.
    sim_or_params : Simulation, Ensemble or warplane.Params
        A :class:`~warplane.Simulation`, an :class:`~warplane.Ensemble` (with ``replica``: a GSD
        file is one system; an Ensemble without a replica is refused), or the
        :class:`warplane.Params` of the snapshots to be written; anything else raises
        ``ValueError``.
    every : int or warplane.triggers.Trigger, optional
        Write automatically during ``run``: a number of steps (positive) or a trigger (e.g.
        ``EveryTime(0.5)``).  Needs a Simulation / Ensemble, not Params.  Default None: write
        only on :meth:`write` calls.
    mode : str, optional
        "w" (default: create or overwrite), "x" (create, fail if the file exists) or "a" (append
        to an existing file, e.g. after a resume); anything else raises ``ValueError``.
    flush_every : int, optional
        Frames between flushes to disk, a positive integer; default 1 (every frame).
    replica : int, optional
        With an Ensemble: the replica written, in [0, R - 1].  With a Simulation only None or 0;
        with Params not allowed.  Default None.
    """

    def __init__(self, path: str | os.PathLike, sim_or_params, every=None, mode: str = "w",
                 flush_every: int = 1, replica: int | None = None):
        if mode not in ("w", "x", "a"):
            raise ValueError(f"GSDWriter mode must be 'w', 'x' or 'a', got {mode!r}")
        if isinstance(flush_every, bool) or not isinstance(flush_every, int) or flush_every < 1:
            raise ValueError(f"flush_every must be a positive integer, got {flush_every!r}")
        self._replica = None
        if _is_face(sim_or_params):
            from ..face import one_replica

            engine, self._replica = one_replica(sim_or_params, replica, "GSDWriter")
            self._sim = sim_or_params
            self.params = engine.params[self._replica]
        elif isinstance(sim_or_params, Params):
            if replica is not None:
                raise ValueError("GSDWriter 'replica' needs a Simulation or Ensemble, not Params")
            self._sim = None
            self.params = sim_or_params
        else:
            raise ValueError(f"GSDWriter needs a warplane.Simulation, Ensemble (with replica) or warplane.Params, "
                             f"got {type(sim_or_params).__name__}")
        if every is not None and self._sim is None:
            raise ValueError("GSDWriter 'every' needs a Simulation to attach to, not Params")
        self.path = Path(path)
        from .atomic import file_mode

        keep = file_mode(self.path)      # a trajectory written again keeps its mode
        self._file = gsd.hoomd.open(str(self.path), mode)
        if mode != "a":  # gsd creates files 0640; give the trajectory the usual permissions (0644 under umask 022)
            os.chmod(self.path, keep)
        self._flush_every = flush_every
        self._unflushed = 0
        self.frames_written = 0
        if every is not None:
            from ..triggers import Trigger

            if isinstance(every, Trigger):
                self._sim.attach(self.write, every)
            else:
                self._sim.attach(self.write, every=every)

    def write(self, source=None, log: Mapping[str, Any] | None = None, replica: int | None = None) -> None:
        """Append one frame (also the callback ``sim.attach(writer.write, every=k)``).

        The frame holds positions and velocities (float32), species (typeid) and image counts
        and, under ``log/warplane/``, the time, the thermo read-outs and the given ``log`` entries
        (float64; ``step`` is the frame's own).

        Parameters
        ----------
        source : Simulation, Ensemble or warplane.Snapshot, optional
            A Simulation (its snapshot, and ``sim.thermo()`` in the log), an Ensemble with
            ``replica`` (that replica's), or a Snapshot (logged with ``log`` alone); default
            None: the simulation (and replica) given to the constructor.  The snapshot's N and L
            must match the writer's params, else ``ValueError``.
        log : mapping of str to float, optional
            Extra log entries for this frame (overriding thermo entries of the same name);
            default None.
        replica : int, optional
            Replica of an Ensemble ``source``, in [0, R - 1]; default None (the constructor's).
        """
        if self._file is None:
            raise ValueError(f"GSD file {str(self.path)!r} is closed")
        if source is None or (source is self._sim and replica is None):
            source, replica = self._sim, self._replica
        if _is_face(source):
            from ..face import one_replica

            engine, r = one_replica(source, replica, "GSDWriter.write")
            snap = engine.snapshot(r)
            entries = engine.thermo_row(r)
            entries.update(log or {})
        elif isinstance(source, Snapshot):
            snap = source
            entries = dict(log or {})
        else:
            raise ValueError(f"GSDWriter.write needs a Simulation, Ensemble (with replica) or Snapshot, "
                             f"got {type(source).__name__}")
        if abs(snap.L - self.params.L) > 1e-12 * self.params.L or snap.N != self.params.N:
            raise ValueError(f"snapshot (N = {snap.N}, L = {snap.L:g}) does not match the writer's params "
                             f"(N = {self.params.N}, L = {self.params.L:g})")
        self._file.append(snapshot_to_frame(snap, self.params, entries))
        self.frames_written += 1
        self._unflushed += 1
        if self._unflushed >= self._flush_every:
            self.flush()

    __call__ = write

    def flush(self) -> None:
        """Write the buffered frames to disk now (nothing happens once closed)."""
        if self._file is not None:
            self._file.flush()
            self._unflushed = 0

    def close(self) -> None:
        """Detach from the simulation (if attached), flush and close the file; closing twice is a no-op."""
        if self._file is not None:
            if self._sim is not None:
                self._sim.detach(self.write)
            self._file.close()
            self._file = None

    def __enter__(self) -> "GSDWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _open(path: str | os.PathLike):
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"trajectory {str(path)!r} does not exist")
    try:
        return gsd.hoomd.open(str(path), "r")
    except (RuntimeError, OSError) as err:
        raise ValueError(f"{str(path)!r} is not a readable GSD trajectory: {err}") from None


def trajectory_length(path: str | os.PathLike) -> int:
    """Number of frames in a GSD file.

    Parameters
    ----------
    path : str or os.PathLike
        The GSD file; a missing or unreadable file raises ``ValueError``.

    Returns
    -------
    int
    """
    with _open(path) as traj:
        return len(traj)


def read_trajectory(path: str | os.PathLike, start: int = 0, stop: int | None = None,
                    stride: int = 1) -> Iterator[Snapshot]:
    """Iterate over the frames of a GSD file as :class:`warplane.Snapshot`.

    Snapshots hold float64 copies of the stored float32 data, positions back in [0, L), time from
    ``log/warplane/time`` (0 if absent).  Log values: :func:`read_log` or :func:`iter_frames`.

    Parameters
    ----------
    path : str or os.PathLike
        The GSD file; a missing or unreadable file raises ``ValueError``.
    start : int, default 0
        First frame index (Python slice semantics: negative counts from the end).
    stop : int or None, default None
        Stop before this frame index; None: to the end.
    stride : int, default 1
        Take every ``stride``-th frame.

    Yields
    ------
    Snapshot
    """
    with _open(path) as traj:
        for i in range(len(traj))[start:stop:stride]:
            yield frame_to_snapshot(traj[i])


def iter_frames(path: str | os.PathLike, start: int = 0, stop: int | None = None,
                stride: int = 1) -> Iterator[tuple[Snapshot, dict[str, float]]]:
    """Like :func:`read_trajectory`, yielding ``(snapshot, log)`` pairs.

    Parameters
    ----------
    path : str or os.PathLike
        The GSD file; a missing or unreadable file raises ``ValueError``.
    start : int, default 0
        First frame index (Python slice semantics: negative counts from the end).
    stop : int or None, default None
        Stop before this frame index; None: to the end.
    stride : int, default 1
        Take every ``stride``-th frame.

    Yields
    ------
    snapshot : Snapshot
        The frame, as in :func:`read_trajectory`.
    log : dict
        The frame's warplane log entries {name: float} (``log/warplane/`` prefix removed), plus
        ``step``.
    """
    with _open(path) as traj:
        for i in range(len(traj))[start:stop:stride]:
            frame = traj[i]
            yield frame_to_snapshot(frame), frame_log(frame)


def read_frame(path: str | os.PathLike, index: int = -1) -> tuple[Snapshot, dict[str, float]]:
    """One frame (default: the last) as ``(snapshot, log)``.

    Parameters
    ----------
    path : str or os.PathLike
        The GSD file; a missing or unreadable file raises ``ValueError``.
    index : int, default -1
        Frame index (negative counts from the end).  A file without frames raises ``ValueError``.

    Returns
    -------
    snapshot : Snapshot
        The frame, as in :func:`read_trajectory`.
    log : dict
        The frame's warplane log entries {name: float} (prefix removed), plus ``step``.
    """
    with _open(path) as traj:
        if len(traj) == 0:
            raise ValueError(f"trajectory {str(path)!r} has no frames")
        frame = traj[index]
        return frame_to_snapshot(frame), frame_log(frame)


def read_log(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """Time series of the file's warplane log entries.

    Parameters
    ----------
    path : str or os.PathLike
        The GSD file; a missing or unreadable file raises ``ValueError``.

    Returns
    -------
    dict
        {name: array over frames} of the ``log/warplane/<name>`` entries (float64; ``time`` in
        sqrt(m sigma^2 / epsilon)), with ``step`` (int64).
    """
    out: dict[str, list] = {}
    with _open(path) as traj:
        for frame in traj:
            for key, value in frame_log(frame).items():
                out.setdefault(key, []).append(value)
    return {k: np.asarray(v, dtype=np.int64 if k == "step" else np.float64) for k, v in out.items()}


def frame_steps(path: str | os.PathLike) -> list[int]:
    """``configuration/step`` of every frame, read without loading the particle data."""
    with _open(path) as traj:
        out = []
        for i in range(len(traj)):
            if traj.file.chunk_exists(frame=i, name="configuration/step"):
                out.append(int(traj.file.read_chunk(frame=i, name="configuration/step")[0]))
            else:  # not stored: the value of frame 0, else the schema default 0
                out.append(out[0] if out else 0)
        return out


def truncate_trajectory(path: str | os.PathLike, last_step: int) -> tuple[int, int]:
    """Keep only the frames with ``step <= last_step``.

    The file is rewritten atomically (keeping its permissions) when frames must go, and left
    untouched otherwise.  When frames must go, the frame steps must be increasing (else
    ``ValueError``).

    Parameters
    ----------
    path : str or os.PathLike
        The GSD file; a missing or unreadable file raises ``ValueError``.
    last_step : int
        Last ``configuration/step`` to keep (steps since the end of the initial protocol).

    Returns
    -------
    tuple of int
        (frames kept, frames removed).
    """
    path = Path(path)
    steps = frame_steps(path)
    keep = [i for i, s in enumerate(steps) if s <= last_step]
    if len(keep) == len(steps):
        return len(keep), 0
    if keep != list(range(len(keep))):
        raise ValueError(f"trajectory {str(path)!r}: frame steps are not increasing")
    tmp = path.with_name(f".{path.name}.truncate.tmp")
    try:
        with _open(path) as src, gsd.hoomd.open(str(tmp), "w") as dst:
            for i in keep:
                dst.append(src[i])
        from .atomic import fsync_directory, fsync_path

        fsync_path(tmp)
        os.chmod(tmp, path.stat().st_mode & 0o7777)   # keep the trajectory's permissions
        os.replace(tmp, path)
        fsync_directory(path.parent)
    except BaseException:
        if tmp.exists():
            tmp.unlink()
        raise
    return len(keep), len(steps) - len(keep)
