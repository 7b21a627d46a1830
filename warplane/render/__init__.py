"""Frames, movies and figures of the paper's plots (Ikeda, Wada & Hayakawa, EPL 99, 68005 (2012)).

* :func:`render_frame`, :class:`FrameRenderer` -- Fig. 2 frames: particles | coarse-grained velocity field
* :class:`MovieWriter`, :func:`render_movie` -- MP4 (H.264) or GIF, streamed, written atomically
* ``figure_*`` -- Figs. 3-6 as matplotlib Figures; :func:`save_figure` (PNG / PDF, atomic)

All measurements come from :mod:`warplane.analysis`; nothing here re-computes them.
"""

from .frame import FrameRenderer, render_frame
from .movie import MovieWriter, render_movie
from .figures import (figure_correlation, figure_lanes, figure_order_parameter, figure_phase_diagram,
                      save_figure)

__all__ = ["FrameRenderer", "render_frame", "MovieWriter", "render_movie",
           "figure_lanes", "figure_order_parameter", "figure_correlation", "figure_phase_diagram",
           "save_figure"]
