"""Live exploration in a notebook: watch the lanes buckle while you turn a_y/a_x.

* :class:`Explorer` -- the model, without widgets: a running :class:`warplane.Simulation` stepped in
  chunks (in the caller's thread or a background one), V0, a_y/a_x and a_x changed in place at the
  next chunk and logged, play / pause / step / reset, checkpoint and movie of the last frames.
* :func:`explore`, :class:`ExplorerView` -- its view on ipywidgets (``pip install -e ".[live]"``):
  the Fig. 2 frame, Phi(t) and u_d(t) strips, sliders and buttons.
* :class:`Drawing` -- the pictures (frame, strips) as arrays, for the view and the frame-rate benchmark.

::

    import warplane as wl
    from warplane.live import explore
    sim = wl.Simulation(wl.Params(L=40, V0=5.0, friction_ratio=1.0))
    explore(sim, play=True)        # in a notebook cell
"""

from .drawing import Drawing, encode_image
from .model import KNOB_RANGES, KNOBS, Explorer
from .view import ExplorerView, explore   # ipywidgets is imported when a view is made

__all__ = ["Explorer", "ExplorerView", "explore", "Drawing", "encode_image"]
