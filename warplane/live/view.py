"""The explorer's view on ipywidgets (``pip install -e ".[live]"``): the Fig. 2 frame, the Phi(t) and
u_d(t) strips, a status line, sliders for V0, a_y/a_x and a_x, steps per frame, and the buttons.

The widgets only forward to the model (:class:`warplane.live.Explorer`): a slider calls
``set_params`` (applied at the next chunk), the buttons call ``play`` / ``pause`` / ``advance`` /
``reset`` / ``save_checkpoint`` / ``write_movie``.  The pictures and the status line are redrawn
after every chunk from the running system itself (its engine's parameters, step and time), in the
thread that stepped.
"""

from __future__ import annotations

import html
import os
import time as _time

from .drawing import Drawing, encode_image
from .model import KNOB_RANGES, KNOBS, Explorer

__all__ = ["ExplorerView", "explore"]


def _widgets():
    try:
        import ipywidgets
    except ImportError as err:   # pragma: no cover - the message is the point
        raise ImportError("the live explorer's widgets need ipywidgets: pip install -e \".[live]\"") from err
    return ipywidgets


class ExplorerView:
    """ipywidgets view of an :class:`Explorer`; display it with ``display(view)`` or as a cell's value.

    Parameters
    ----------
    explorer : Explorer
        The model.
    width_px : int, default 768
        Width of the frame and the strips (a multiple of 16).
    directory : str or os.PathLike, default "."
        Where the save and movie buttons write (``explorer-<step>.npz``, ``explorer-<step>.mp4``).
    """

    def __init__(self, explorer: Explorer, width_px: int = 768, directory: str | os.PathLike = "."):
        if not isinstance(explorer, Explorer):
            raise ValueError(f"explorer must be a warplane.live.Explorer, got {type(explorer).__name__}")
        w = _widgets()
        self.explorer = explorer
        self.directory = os.fspath(directory)
        self.drawing = Drawing(width_px=width_px)
        self.draw_seconds: float | None = None
        self._last_draw = None
        p = explorer.params
        self.frame = w.Image(format="jpeg", layout=w.Layout(width=f"{width_px}px"))
        self.strips = w.Image(format="jpeg", layout=w.Layout(width=f"{width_px}px"))
        self.status = w.HTML()
        self.message = w.HTML()
        style = {"description_width": "120px"}
        self.sliders = {}
        for key, label in KNOBS.items():
            lo, hi, step = KNOB_RANGES[key]
            s = w.FloatSlider(value=min(max(getattr(p, key), lo), hi), min=lo, max=max(hi, getattr(p, key)),
                              step=step, description=label, continuous_update=False, readout_format=".2f",
                              style=style, layout=w.Layout(width="460px"))
            s.observe(self._on_slider, names="value")
            self.sliders[key] = s
        self.steps = w.IntSlider(value=explorer.steps_per_frame, min=10, max=max(20_000, explorer.steps_per_frame),
                                 step=10, description="steps / frame", continuous_update=False, style=style,
                                 layout=w.Layout(width="460px"))
        self.steps.observe(self._on_steps, names="value")
        self.buttons = {}
        for name, icon, tip in (("play", "play", "step in the background"), ("pause", "pause", "stop stepping"),
                                ("step", "step-forward", "one frame"), ("reset", "undo", "back to the initial state"),
                                ("save", "save", "save a checkpoint"), ("movie", "film", "write the last frames as MP4")):
            b = w.Button(description=name, icon=icon, tooltip=tip, layout=w.Layout(width="90px"))
            b.on_click(getattr(self, f"_on_{name}"))
            self.buttons[name] = b
        controls = w.VBox([*self.sliders.values(), self.steps, w.HBox(list(self.buttons.values()))])
        self.widget = w.VBox([self.status, self.frame, self.strips, controls, self.message])
        self.widget.add_class("warplane-explorer")
        explorer.add_listener(self._on_chunk)
        self.redraw()

    def _ipython_display_(self):
        from IPython.display import display

        display(self.widget)

    # ------------------------------------------------------------------ from the model
    def redraw(self) -> None:
        """Draw the current state: frame, strips, status line (and the sliders, if the model's values moved)."""
        t0 = _time.perf_counter()
        ex = self.explorer
        p = ex.params
        snap = ex.snapshot()
        ser = ex.series()
        self.frame.value = encode_image(self.drawing.frame(snap, p))
        self.strips.value = encode_image(self.drawing.strips(ser["time"], ser["order_parameter"],
                                                             ser["drift_velocity"], V0=p.V0))
        self.draw_seconds = _time.perf_counter() - t0
        self._sync_sliders(p)
        self._show_status()

    def _sync_sliders(self, p) -> None:
        pending = self.explorer.pending
        for key, s in self.sliders.items():
            v = pending.get(key, getattr(p, key))
            if v > s.max:
                s.max = v
            if abs(s.value - v) > 1e-12:
                s.unobserve(self._on_slider, names="value")
                s.value = v
                s.observe(self._on_slider, names="value")

    def _show_status(self) -> None:
        ex = self.explorer
        p = ex.params
        sps = f"{ex.steps_per_second:,.0f}" if ex.steps_per_second else "–"
        fps = f"{1.0 / self._frame_period:.1f}" if getattr(self, "_frame_period", None) else "–"
        state = "playing" if ex.playing else "paused"
        self.status.value = (
            f"<span class='warplane-status' data-step='{ex.step}' data-v0='{p.V0!r}' "
            f"data-friction-ratio='{p.friction_ratio!r}' data-ax='{p.ax!r}'>"
            f"<b>t = {ex.time:.2f}</b> (step {ex.step:,}) &nbsp; {sps} steps/s &nbsp; {fps} frames/s &nbsp; "
            f"running with V0 = {p.V0:g}, a_y/a_x = {p.friction_ratio:g}, a_x = {p.ax:g} &nbsp; [{state}]</span>")
        if ex.error:
            self.message.value = f"<pre class='warplane-error' style='color:#b00020;white-space:pre-wrap'>{html.escape(ex.error)}</pre>"
        elif ex.log:
            e = ex.log[-1]
            text = (f"step {e['step']}: " + ", ".join(f"{KNOBS[k]} {a:g} → {b:g}" for k, (a, b) in e["changes"].items())
                    if e["event"] == "params" else f"step {e['step']}: {e['event']}")
            self.message.value = f"<span class='warplane-log'>last change: {html.escape(text)}</span>"

    def _on_chunk(self, ex) -> None:
        now = _time.perf_counter()
        if self._last_draw is not None:
            self._frame_period = now - self._last_draw
        self._last_draw = now
        self.redraw()

    # ------------------------------------------------------------------ from the widgets
    def _say(self, text: str, error: bool = False) -> None:
        colour = "#b00020" if error else "#205020"
        self.message.value = f"<span style='color:{colour}'>{html.escape(text)}</span>"

    def _on_slider(self, change) -> None:
        key = next(k for k, s in self.sliders.items() if s is change["owner"])
        try:
            self.explorer.set_params(**{key: change["new"]})
        except ValueError as err:      # refused by Params: the slider goes back
            self._say(str(err), error=True)
            s = self.sliders[key]
            s.unobserve(self._on_slider, names="value")
            s.value = change["old"]
            s.observe(self._on_slider, names="value")
            return
        if not self.explorer.playing:
            self._show_status()
            self._say(f"{KNOBS[key]} = {change['new']:g} from the next frame (step {self.explorer.step})")

    def _on_steps(self, change) -> None:
        self.explorer.steps_per_frame = int(change["new"])

    def _on_play(self, _=None) -> None:
        self._last_draw = None
        self.explorer.play()
        self._show_status()

    def _on_pause(self, _=None) -> None:
        self.explorer.pause()
        self._show_status()

    def _on_step(self, _=None) -> None:
        if not self.explorer.playing:
            self.explorer.advance(1)

    def _on_reset(self, _=None) -> None:
        self.explorer.reset()

    def _on_save(self, _=None) -> None:
        path = os.path.join(self.directory, f"explorer-{self.explorer.step}.npz")
        try:
            self.explorer.save_checkpoint(path)
        except (OSError, ValueError) as err:
            self._say(f"could not save: {err}", error=True)
            return
        self._say(f"saved the state at step {self.explorer.step} to {path}")

    def _on_movie(self, _=None) -> None:
        path = os.path.join(self.directory, f"explorer-{self.explorer.step}.mp4")
        try:
            self.explorer.write_movie(path)
        except (OSError, ValueError) as err:
            self._say(f"could not write the movie: {err}", error=True)
            return
        self._say(f"wrote the last {len(self.explorer.movie_snapshots)} frames to {path}")


def explore(sim, steps_per_frame: int = 200, width_px: int = 768, play: bool = False,
            directory: str | os.PathLike = ".", **explorer_options) -> ExplorerView:
    """Open the live explorer on ``sim`` (a :class:`warplane.Simulation`) and return its view.

    Parameters
    ----------
    sim : warplane.Simulation
        The system to explore.
    steps_per_frame : int, default 200
        Steps per frame (the view's slider changes it).
    width_px : int, default 768
        Width of the pictures.
    play : bool, default False
        Start stepping at once.
    directory : str or os.PathLike, default "."
        Where the save and movie buttons write.
    **explorer_options : Any
        ``history``, ``movie_frames`` of :class:`Explorer`.

    Returns
    -------
    ExplorerView
        Its ``explorer`` is the model; the view displays itself as a notebook cell's value.
    """
    view = ExplorerView(Explorer(sim, steps_per_frame=steps_per_frame, **explorer_options), width_px=width_px,
                        directory=directory)
    if play:
        view.explorer.play()
    return view
