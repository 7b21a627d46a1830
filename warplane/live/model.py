"""The explorer's model, without widgets: a running :class:`warplane.Simulation` stepped in chunks
("frames") of ``steps_per_frame`` steps, its knobs, its record and its controls.

* **Knobs**: :meth:`Explorer.set_params` changes V0, a_y/a_x (``friction_ratio``) and a_x.  A value
  :class:`warplane.Params` refuses raises its ``ValueError`` (naming the parameter and the range) at
  once; an accepted one is applied at the start of the next chunk through
  :meth:`warplane.engine.Engine.switch_params` (in place: x_n and v_n kept) and logged with that
  step in :attr:`Explorer.log`.
* **Stepping**: :meth:`Explorer.advance` runs chunks in the caller's thread; :meth:`Explorer.play`
  runs them in a background thread (so a Jupyter kernel stays free to handle the widgets' events)
  until :meth:`Explorer.pause`.  Listeners (:meth:`Explorer.add_listener`) are called after every
  chunk, in the stepping thread.
* **Record**: Phi(t) and u_d(t) after every chunk (:meth:`Explorer.series`), the steps/s of the
  last chunk, and the snapshots of the last ``movie_frames`` chunks for :meth:`Explorer.write_movie`.
* **Blow-ups**: a chunk that raises :class:`warplane.SimulationError` is undone -- the system goes
  back to the state and parameters at the chunk's start (the last good state), stepping stops and
  :attr:`Explorer.error` holds the message; nothing is raised into the caller's loop or thread.
* **Reset** (:meth:`Explorer.reset`) restores the state and parameters the explorer was opened with
  (for a fresh Simulation: the end of the paper's initial protocol), bit for bit.

The running system is ``explorer.sim``, the object the explorer was given; a reset or an undone
chunk gives it a restored engine (``sim.engine`` is then a new object; operations attached to the
old one are not carried over).
"""

from __future__ import annotations

import collections
import math
import os
import threading
import time as _time
from pathlib import Path
from typing import Callable

import numpy as np

from ..errors import SimulationError
from ..params import Params
from ..simulation import Simulation
from ..validation import require_int

__all__ = ["Explorer", "KNOBS", "KNOB_RANGES"]

#: The parameters the explorer can turn, with the label the widget shows.
KNOBS = {"V0": "V0", "friction_ratio": "a_y/a_x", "ax": "a_x"}

#: Slider ranges (low, high, step).  The lows are the bounds :class:`warplane.Params` accepts (V0,
#: a_x, a_y/a_x >= 0; ``tests/test_live.py`` checks that Params takes both ends and refuses just
#: below the low); Params sets no top, these are the sliders' (the model takes any value Params takes).
KNOB_RANGES = {"V0": (0.0, 20.0, 0.1), "friction_ratio": (0.0, 2.0, 0.01), "ax": (0.0, 10.0, 0.1)}

_MAX_STEPS_PER_FRAME = 1_000_000


class Explorer:
    """A running system to explore: chunked stepping, live parameter changes, record, controls.

    Parameters
    ----------
    sim : warplane.Simulation
        The system (one replica); its current state and parameters are the explorer's initial ones
        (:meth:`reset` returns to them).  An Ensemble or anything else raises ``ValueError``.
    steps_per_frame : int, default 200
        Steps per chunk (one frame of the view), in [1, 1000000].
    history : int, default 5000
        Chunks of Phi(t) and u_d(t) kept (the oldest dropped), an integer >= 2.
    movie_frames : int, default 200
        Snapshots of the last chunks kept for :meth:`write_movie`, an integer >= 1.
    """

    def __init__(self, sim: Simulation, steps_per_frame: int = 200, history: int = 5000, movie_frames: int = 200):
        if not isinstance(sim, Simulation):
            raise ValueError(f"sim must be a warplane.Simulation (one system), got {type(sim).__name__}")
        self.sim = sim
        self.steps_per_frame = steps_per_frame
        self._history = require_int("history", history, 2)
        self._movie_frames = require_int("movie_frames", movie_frames, 1)
        self._lock = threading.RLock()          # the state: held while a chunk runs, a reset, a save
        self._knobs = threading.Lock()          # the pending changes and the switch (never held over a run)
        self._initial_state = sim.state_dict()
        self._pending: dict[str, float] = {}
        self.log: list[dict] = []
        self.error: str | None = None
        self.steps_per_second: float | None = None
        self._listeners: list[Callable] = []
        self._thread: threading.Thread | None = None
        self._playing = threading.Event()
        self._clear_record()

    # ------------------------------------------------------------------ settings
    @property
    def steps_per_frame(self) -> int:
        """Steps per chunk, in [1, 1000000] (else ``ValueError``); a change applies from the next chunk."""
        return self._steps_per_frame

    @steps_per_frame.setter
    def steps_per_frame(self, value: int) -> None:
        self._steps_per_frame = require_int("steps_per_frame", value, 1, _MAX_STEPS_PER_FRAME)

    @property
    def params(self) -> Params:
        """The running system's parameters (those of its engine)."""
        return self.sim.engine.params[0]

    @property
    def step(self) -> int:
        """The running system's step."""
        return self.sim.step

    @property
    def time(self) -> float:
        """The running system's time, step * dt."""
        return self.sim.time

    @property
    def pending(self) -> dict:
        """Changes set but not yet applied (they are at the start of the next chunk): name -> value."""
        with self._knobs:
            return dict(self._pending)

    def set_params(self, **changes: float) -> Params:
        """Change V0, ``friction_ratio`` (a_y/a_x) and / or ``ax`` (a_x) from the next chunk on.

        Parameters
        ----------
        **changes : float
            ``V0=``, ``friction_ratio=``, ``ax=``: any other name raises ``ValueError`` naming the
            three; a value :class:`warplane.Params` refuses raises its ``ValueError`` (e.g.
            "parameter 'V0' must be >= 0 ...") and changes nothing.

        Returns
        -------
        warplane.Params
            The parameters the next chunk will run with.
        """
        unknown = sorted(set(changes) - set(KNOBS))
        if unknown:
            raise ValueError(f"the explorer changes only {sorted(KNOBS)} of a running system, not {unknown}")
        with self._knobs:      # not the state lock: a slider does not wait for the chunk under way
            new = self.params.replace(**{**self._pending, **changes})   # Params validates (names the parameter)
            pending = {**self._pending, **changes}
            self._pending = {k: getattr(new, k) for k in pending if getattr(new, k) != getattr(self.params, k)}
            return new

    # ------------------------------------------------------------------ record
    def _clear_record(self) -> None:
        self._series = collections.deque(maxlen=self._history)
        self._snapshots = collections.deque(maxlen=self._movie_frames)
        self._record()

    def _record(self) -> None:
        th = self.sim.thermo()
        self._series.append((th["step"], th["time"], th["order_parameter"], th["drift_velocity"]))

    def series(self) -> dict:
        """The record after each chunk (and at the start): ``step``, ``time``, ``order_parameter`` (Phi,
        eq. def-phi) and ``drift_velocity`` (u_d), numpy arrays of one length."""
        with self._lock:
            rows = np.array(list(self._series), dtype=float).reshape(-1, 4)
        return {"step": rows[:, 0].astype(np.int64), "time": rows[:, 1], "order_parameter": rows[:, 2],
                "drift_velocity": rows[:, 3]}

    def snapshot(self):
        """The current state as a :class:`warplane.Snapshot`: the one kept after the last chunk while it
        is still current (no second copy from the engine for the pictures), else a new one."""
        with self._lock:
            if self._snapshots and self._snapshots[-1][0].step == self.sim.step:
                return self._snapshots[-1][0]
            return self.sim.snapshot()

    @property
    def movie_snapshots(self) -> list:
        """The snapshots of the last chunks kept for :meth:`write_movie` (oldest first)."""
        with self._lock:
            return [s for s, _ in self._snapshots]

    # ------------------------------------------------------------------ stepping
    def _restore(self, state: dict) -> None:
        """Put ``state`` back into ``self.sim``'s engine (exact: the same trajectory on; attached
        operations stay)."""
        self.sim.engine.load_state(state)

    def _chunk(self) -> bool:
        """One chunk: apply the pending changes, run steps_per_frame steps, record.  A SimulationError
        undoes it (back to the last good state) and returns False."""
        with self._lock:
            good = self.sim.state_dict()
            step0 = self.sim.step
            applied = None
            try:
                with self._knobs:
                    if self._pending:
                        old = self.params
                        new = old.replace(**self._pending)
                        self.sim.engine.switch_params([new])
                        applied = {k: [getattr(old, k), getattr(new, k)] for k in self._pending}
                        self._pending = {}
                t0 = _time.perf_counter()
                self.sim.run(self._steps_per_frame)
                dt = _time.perf_counter() - t0
            except SimulationError as err:
                with self._knobs:
                    self._restore(good)
                    self._pending = {}
                self.error = (f"{err} -- the explorer went back to the last good state (step {step0}"
                              + (f", before the change {applied}" if applied else "") + ") and paused.")
                self._playing.clear()
                if applied:
                    self.log.append({"event": "undone", "step": step0, "changes": applied, "error": str(err)})
                return False
            if applied:
                self.log.append({"event": "params", "step": step0, "time": step0 * self.params.dt, "changes": applied})
            self.steps_per_second = self._steps_per_frame / dt if dt > 0 else math.inf
            self.error = None
            self._record()
            self._snapshots.append((self.sim.snapshot(), self.params))
            return True

    def _notify(self) -> None:
        for fn in list(self._listeners):
            fn(self)

    def advance(self, frames: int = 1) -> int:
        """Run ``frames`` chunks in this thread (listeners called after each); stops early at a
        blow-up (see :attr:`error`).  Refused (``RuntimeError``) while :meth:`play` is stepping.

        Parameters
        ----------
        frames : int, default 1
            Chunks of :attr:`steps_per_frame` steps, an integer >= 0.

        Returns
        -------
        int
            The chunks run without error.
        """
        frames = require_int("frames", frames, 0)
        if self.playing:
            raise RuntimeError("the explorer is playing: pause() it before stepping by hand")
        done = 0
        for _ in range(frames):
            ok = self._chunk()
            self._notify()
            if not ok:
                break
            done += 1
        return done

    def add_listener(self, fn: Callable) -> Callable:
        """Call ``fn(explorer)`` after every chunk (and after a reset), in the thread that ran it.

        Parameters
        ----------
        fn : callable
            ``fn(explorer)``; an exception it raises while playing stops the playing (shown in
            :attr:`error`).

        Returns
        -------
        callable
            ``fn``.
        """
        if not callable(fn):
            raise ValueError(f"listener must be callable, got {type(fn).__name__}")
        self._listeners.append(fn)
        return fn

    @property
    def playing(self) -> bool:
        """True while the background thread steps."""
        return self._playing.is_set()

    def play(self, max_fps: float | None = None) -> None:
        """Step in a background thread, chunk after chunk, until :meth:`pause` (or a blow-up).

        Parameters
        ----------
        max_fps : float or None
            At most this many chunks a second (None: as fast as they run), > 0.
        """
        if max_fps is not None and not (isinstance(max_fps, (int, float)) and max_fps > 0):
            raise ValueError(f"max_fps must be a number > 0 or None, got {max_fps!r}")
        if self.playing:
            return
        if self._thread is not None:
            self._thread.join()
        self._playing.set()
        self._thread = threading.Thread(target=self._loop, args=(max_fps,), name="warplane-explorer", daemon=True)
        self._thread.start()

    def _loop(self, max_fps) -> None:
        while self._playing.is_set():
            t0 = _time.perf_counter()
            try:
                self._chunk()
                self._notify()
            except BaseException as err:   # a listener's (or another unexpected) error stops playing, shown
                self.error = f"stopped: {type(err).__name__}: {err}"
                self._playing.clear()
                try:
                    self._notify()
                except Exception:
                    pass
                return
            if max_fps is not None:
                rest = 1.0 / max_fps - (_time.perf_counter() - t0)
                if rest > 0:
                    _time.sleep(rest)

    def pause(self) -> None:
        """Stop stepping; returns once the chunk under way (if any) has ended."""
        self._playing.clear()
        th = self._thread
        if th is not None and th is not threading.current_thread():
            th.join()

    def close(self) -> None:
        """Pause and drop the listeners."""
        self.pause()
        self._listeners.clear()

    # ------------------------------------------------------------------ controls
    def reset(self) -> None:
        """Back to the state and parameters the explorer was opened with, bit for bit (logged)."""
        was = self.playing
        self.pause()
        with self._lock:
            self.log.append({"event": "reset", "step": self.sim.step})
            with self._knobs:
                self._restore(self._initial_state)
                self._pending = {}
            self.error = None
            self.steps_per_second = None
            self._clear_record()
        self._notify()
        if was:
            self.play()

    def save_checkpoint(self, path: str | os.PathLike) -> Path:
        """Write the current state as a warplane checkpoint (:func:`warplane.io.save_checkpoint`), the
        explorer's log under ``extra["explorer_log"]``; :func:`warplane.io.load_checkpoint` continues it.

        Parameters
        ----------
        path : str or os.PathLike
            The ``.npz`` file, written atomically (an old one is left intact on an error).

        Returns
        -------
        pathlib.Path
            ``path``.
        """
        from ..io import save_checkpoint

        with self._lock:
            return save_checkpoint(self.sim, path, extra={"explorer_log": self.log})

    def write_movie(self, path: str | os.PathLike, fps: float = 20.0, **renderer_options) -> Path:
        """Write the kept snapshots of the last chunks as a movie (:class:`warplane.render.MovieWriter`:
        ``.mp4`` or ``.gif``), each frame drawn with the parameters it ran with.

        Parameters
        ----------
        path : str or os.PathLike
            The movie file, ``.mp4`` or ``.gif``.
        fps : float, default 20
            Frames per second of the movie.
        **renderer_options : Any
            ``width_px`` (default 768) and ``cell_size`` (default 2) of the frames, as for
            :class:`warplane.render.FrameRenderer`.

        Returns
        -------
        pathlib.Path
            ``path``.
        """
        from ..render import MovieWriter
        from .drawing import Drawing

        with self._lock:
            frames = list(self._snapshots)
        if not frames:
            raise ValueError("no frames to write yet: advance or play the explorer first")
        draw = Drawing(width_px=renderer_options.pop("width_px", 768), backend="matplotlib", **renderer_options)
        try:
            with MovieWriter(path, fps=fps) as movie:
                for snap, params in frames:
                    movie.append_frame(draw.frame(snap, params))
        finally:
            draw.close()
        return Path(path)
