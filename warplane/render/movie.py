"""Movies of a run: frames streamed to ffmpeg (the binary shipped in the imageio-ffmpeg wheel).

``.mp4``: H.264 (libx264, yuv420p); ``.gif``: ffmpeg's GIF encoder with a palette made per frame
(streamed: no frame is held back).  Frames go to a temporary file next to the target, renamed onto
the target when the writer closes and only if ffmpeg reported success (exit status 0, a non-empty
file); otherwise -- a full disk, a failing encoder -- the temporary file is removed, any old target is
left untouched and an ``OSError`` names the target and the cause.  A writer closed by an exception
removes its temporary file as well.
"""

from __future__ import annotations

import errno
import os
import subprocess
import tempfile
from fractions import Fraction
from pathlib import Path

import numpy as np

from ..params import Params
from ._checks import positive_int, positive_number
from .frame import FrameRenderer

__all__ = ["MovieWriter", "render_movie", "MOVIE_SUFFIXES"]

MOVIE_SUFFIXES = (".mp4", ".gif")
_GIF_FILTER = "split[a][b];[a]palettegen=stats_mode=single:reserve_transparent=0[p];[b][p]paletteuse=new=1"


class MovieWriter:
    """Stream frames to an MP4 (H.264) or GIF file, chosen by the suffix of ``path``.

    Use as a context manager, or call :meth:`close` (and :meth:`abort` to discard).  From a live run::

        with MovieWriter("lanes.mp4", fps=20) as movie:
            sim.attach(movie.capture, every=500)
            sim.run(100_000)

    Parameters
    ----------
    path : str or os.PathLike
        Target file, suffix ``.mp4`` or ``.gif`` (the format); its directory must exist.  The
        movie is written to a temporary file beside it and renamed onto ``path`` by :meth:`close`.
    fps : float, optional
        Frames per second of the movie, in (0, 120]; default 20.
    renderer : FrameRenderer, optional
        The renderer of the frames; default None: one is made at the first frame from
        ``params`` (or, in :meth:`capture`, from the simulation's parameters) with
        ``renderer_options``.
    params : warplane.Params, optional
        Parameters for the default renderer; default None.
    crf : int, optional
        H.264 constant rate factor, 0 (lossless) .. 51 (worst); default 23.  MP4 only.
    preset : str, optional
        x264 preset (speed/size trade-off), "ultrafast" .. "veryslow", e.g. "superfast"
        (default) or "medium".  MP4 only.
    progress : bool, optional
        Show a tqdm bar of the frames written; default False.
    total : int, optional
        Number of frames expected (the progress bar's length), an integer >= 0; default None
        (unknown).
    replica : int, optional
        The replica :meth:`capture` films when given an :class:`~warplane.Ensemble`, an integer
        >= 0; default None.
    **renderer_options : Any
        Passed to the default :class:`FrameRenderer` (cell_size, width_px, speed_max, cmap);
        checked at once, and refused together with ``renderer``.
    """

    def __init__(self, path, fps: float = 20.0, renderer: FrameRenderer | None = None,
                 params: Params | None = None, crf: int = 23, preset: str = "superfast",
                 progress: bool = False, total: int | None = None, replica: int | None = None,
                 **renderer_options):
        path = Path(path)
        suffix = path.suffix.lower()
        if suffix not in MOVIE_SUFFIXES:
            raise ValueError(f"path must end in one of {MOVIE_SUFFIXES} (the movie format), got {str(path)!r}")
        if not path.parent.exists() and str(path.parent) != "":
            raise ValueError(f"path: directory {str(path.parent)!r} does not exist")
        self.path = path
        self.format = suffix[1:]
        self.fps = positive_number("fps", fps)
        if self.fps > 120:
            raise ValueError(f"fps must be in (0, 120], got {fps!r}")
        if renderer is not None and not isinstance(renderer, FrameRenderer):
            raise ValueError(f"renderer must be a warplane.render.FrameRenderer or None, got {type(renderer).__name__}")
        if renderer is not None and renderer_options:
            raise ValueError(f"renderer options {sorted(renderer_options)} apply only without a renderer")
        if params is not None and not isinstance(params, Params):
            raise ValueError(f"params must be a warplane.Params or None, got {type(params).__name__}")
        self.crf = positive_int("crf", crf, low=0, high=51)
        if not isinstance(preset, str) or preset not in ("ultrafast", "superfast", "veryfast", "faster", "fast",
                                                         "medium", "slow", "slower", "veryslow"):
            raise ValueError(f"preset must be an x264 preset name (ultrafast .. veryslow), got {preset!r}")
        self.preset = preset
        if total is not None:
            total = positive_int("total", total, low=0)
        if renderer is None:
            FrameRenderer(None, **renderer_options).close()   # check the options now, not at frame 1
        if replica is not None:
            replica = positive_int("replica", replica, low=0)
        self.replica = replica
        self.renderer = renderer
        self.params = params
        self._renderer_options = renderer_options
        self._progress = bool(progress)
        self._total = total
        self._bar = None
        self._gen = None
        self._proc = None
        self._log = None
        self._tmp: str | None = None
        self._size = None
        self.frames_written = 0
        self.closed = False

    # ------------------------------------------------------------------ frames in
    def capture(self, sim, replica: int | None = None) -> None:
        """Render and write ``sim.snapshot()``: the callback for ``sim.attach(movie.capture, every=k)``.

        An :class:`~warplane.Ensemble` needs ``replica`` (given here or to the constructor, e.g.
        ``ens.attach(MovieWriter(path, replica=2).capture, every=k)``); without one it is refused.

        Parameters
        ----------
        sim : Simulation or Ensemble
            The system to film; anything else raises ``ValueError``.
        replica : int, optional
            Replica of an Ensemble, in [0, R - 1]; default None: the constructor's ``replica``.
            With a Simulation only None or 0.
        """
        from ..face import one_replica

        engine, r = one_replica(sim, self.replica if replica is None else replica, "MovieWriter.capture")
        if self.renderer is None:
            self.renderer = FrameRenderer(self.params if self.params is not None else engine.params[r],
                                          **self._renderer_options)
        self.write(engine.snapshot(r))

    def write(self, snapshot) -> None:
        """Render one snapshot and append its frame.

        Parameters
        ----------
        snapshot : warplane.Snapshot
            The state to draw; it must belong to the renderer's parameters (box side L, N).
        """
        if self.renderer is None:
            self.renderer = FrameRenderer(self.params, **self._renderer_options)
        self.append_frame(self.renderer.render(snapshot))

    def append_frame(self, frame: np.ndarray) -> None:
        """Append one ready-made RGB frame; every frame must have the size of the first.

        Parameters
        ----------
        frame : numpy.ndarray
            Shape (H, W, 3), dtype uint8 (RGB); for MP4, H and W must be even.  A wrong shape,
            dtype or size raises ``ValueError``.
        """
        if self.closed:
            raise ValueError("this MovieWriter is closed")
        frame = np.asarray(frame)
        if frame.dtype != np.uint8 or frame.ndim != 3 or frame.shape[2] != 3:
            raise ValueError(f"frame must be an (H, W, 3) uint8 array, got {frame.dtype} {frame.shape}")
        if self._gen is None:
            self._open(frame.shape)
        elif frame.shape != self._size:
            raise ValueError(f"frame size {frame.shape} differs from the first frame's {self._size}")
        try:
            self._gen.write(np.ascontiguousarray(frame).tobytes())
        except OSError as err:      # ffmpeg ended (a full disk, ...): its pipe is broken
            raise self._ffmpeg_error(err) from None
        except BaseException:
            self.abort()
            raise
        self.frames_written += 1
        if self._bar is not None:
            self._bar.update(1)

    def _open(self, shape) -> None:
        import imageio_ffmpeg

        h, w = shape[0], shape[1]
        if self.format == "mp4" and (h % 2 or w % 2):
            raise ValueError(f"frame height and width must be even for H.264, got {shape}")
        fd, self._tmp = tempfile.mkstemp(dir=self.path.parent if str(self.path.parent) else ".",
                                         prefix=f".{self.path.name}.", suffix=f".part.{self.format}")
        os.close(fd)
        from ..io.atomic import file_mode

        os.chmod(self._tmp, file_mode(self.path))   # mkstemp makes 0600: the old movie's mode, or the usual one
        if self.format == "mp4":
            codec = ["-vcodec", "libx264", "-pix_fmt", "yuv420p", "-v", "error",
                     "-crf", str(self.crf), "-preset", self.preset]
        else:
            codec = ["-vcodec", "gif", "-pix_fmt", "pal8", "-v", "error", "-filter_complex", _GIF_FILTER]
        fps = str(Fraction(self.fps).limit_denominator())
        cmd = [imageio_ffmpeg.get_ffmpeg_exe(), "-y", "-f", "rawvideo", "-vcodec", "rawvideo", "-s", f"{w}x{h}",
               "-pix_fmt", "rgb24", "-r", fps, "-i", "-", "-an", *codec, self._tmp]
        # ffmpeg's messages go to a file (read when it fails); its own process group keeps Ctrl-C for us
        try:
            self._log = tempfile.TemporaryFile()
            self._proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL,
                                          stderr=self._log, start_new_session=True)
        except OSError as err:      # no ffmpeg binary, no space for its log ...
            self.abort()
            raise OSError(err.errno, f"could not write the movie {str(self.path)!r}: cannot start ffmpeg "
                                     f"({err.strerror or err})") from None
        self._gen = self._proc.stdin
        self._size = tuple(shape)
        if self._progress:
            from tqdm.auto import tqdm

            self._bar = tqdm(total=self._total, unit="frame", desc=self.path.name)

    def _ffmpeg_error(self, cause: BaseException | None = None) -> OSError:
        """The writer failed: stop ffmpeg, remove the temporary file, and describe why (naming the target)."""
        proc, log = self._proc, self._log
        code = None
        if proc is not None:
            try:
                if self._gen is not None:
                    self._gen.close()
            except OSError:
                pass
            self._gen = None
            try:
                code = proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()
                code = proc.wait()
        text = ""
        if log is not None:
            try:
                log.seek(0)
                text = log.read().decode("utf-8", "replace")
            except OSError:
                pass
        lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
        self.abort()
        err = getattr(cause, "errno", None)
        if "No space left on device" in text or err == errno.ENOSPC:
            err, why = errno.ENOSPC, "No space left on device"
        elif lines:
            why = lines[-1].split("] ", 1)[-1]
        elif cause is not None:
            why = getattr(cause, "strerror", None) or str(cause)
        else:
            why = f"ffmpeg exited with code {code}"
        return OSError(err or errno.EIO, f"could not write the movie {str(self.path)!r}: {why} (ffmpeg exit "
                                         f"code {code}); no movie file was left")

    # ------------------------------------------------------------------ finish
    def close(self) -> Path:
        """Finish the file and rename it onto ``path``; returns ``path``.  A movie needs >= 1 frame."""
        if self.closed:
            return self.path
        if self._gen is None:
            self.closed = True
            self._close_bar()
            raise ValueError(f"no frames were written to {str(self.path)!r}")
        try:
            self._gen.close()
            self._gen = None
            code = self._proc.wait()
        except OSError as err:
            raise self._ffmpeg_error(err) from None
        except BaseException:
            self.abort()
            raise
        if code != 0 or not os.path.getsize(self._tmp):
            raise self._ffmpeg_error()
        try:
            from ..io.atomic import fsync_directory, fsync_path

            fsync_path(self._tmp)          # the movie is on disk before its name says it is complete
            os.replace(self._tmp, self.path)
            fsync_directory(self.path.parent if str(self.path.parent) else ".")
        except OSError as err:
            self.abort()
            raise OSError(err.errno, f"could not write the movie {str(self.path)!r}: {err.strerror or err}") from None
        self._tmp = None
        self._proc = None
        self._close_log()
        self.closed = True
        self._close_bar()
        return self.path

    def abort(self) -> None:
        """Stop writing and delete the temporary file (the target is left as it was)."""
        if self._gen is not None:
            try:
                self._gen.close()
            except Exception:
                pass
            self._gen = None
        if self._proc is not None:
            if self._proc.poll() is None:
                self._proc.kill()
            try:
                self._proc.wait(timeout=30)
            except subprocess.TimeoutExpired:  # pragma: no cover
                pass
            self._proc = None
        self._close_log()
        if self._tmp is not None and os.path.exists(self._tmp):
            os.remove(self._tmp)
        self._tmp = None
        self.closed = True
        self._close_bar()

    def _close_log(self) -> None:
        if self._log is not None:
            self._log.close()
            self._log = None

    def _close_bar(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def __enter__(self) -> "MovieWriter":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


def render_movie(snapshots, path, fps: float = 20.0, params: Params | None = None,
                 renderer: FrameRenderer | None = None, progress: bool = False, crf: int = 23,
                 preset: str = "superfast", **renderer_options) -> Path:
    """Render every snapshot of an iterable (e.g. a stored trajectory) into a movie at ``path``.

    Frames as in the paper's Fig. 2 (:class:`FrameRenderer`), written by a :class:`MovieWriter`
    (atomically: on failure any old file at ``path`` is left untouched).

    Parameters
    ----------
    snapshots : iterable of Snapshot
        The frames, in order (e.g. ``warplane.io.read_trajectory(path)``).
    path : str or os.PathLike
        Target file, suffix ``.mp4`` (H.264) or ``.gif``, in an existing directory.
    fps : float, default 20.0
        Frames per second of the movie; 0 < fps <= 120.
    params : Params or None, default None
        Parameters for the default renderer (disc size, caption, colour scale).
    renderer : FrameRenderer or None, default None
        Renderer to use; None: one is made at the first frame from ``params`` and
        ``renderer_options``.
    progress : bool, default False
        Show a tqdm bar of frames written; its total is ``len(snapshots)`` when known.
    crf : int, default 23
        H.264 constant rate factor, 0 (lossless) .. 51 (worst); MP4 only.
    preset : str, default "superfast"
        x264 preset (speed/size trade-off), "ultrafast" .. "veryslow"; MP4 only.
    **renderer_options : Any
        Passed to the default :class:`FrameRenderer` (``cell_size``, ``width_px``, ``speed_max``,
        ``cmap``); only without ``renderer``.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    try:
        total = len(snapshots)
    except TypeError:
        total = None
    with MovieWriter(path, fps=fps, renderer=renderer, params=params, crf=crf, preset=preset,
                     progress=progress, total=total, **renderer_options) as movie:
        for snap in snapshots:
            movie.write(snap)
    return movie.path
