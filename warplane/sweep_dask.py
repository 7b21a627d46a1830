"""Deprecated: the Dask runner of sweeps is :mod:`warplane.sweep.dask_runner`.

Importing this module warns (DeprecationWarning) and gives that module itself (so that attributes
set here, e.g. by tests, are the runner's).
"""

import sys
import warnings

from .sweep import dask_runner as _dask_runner

warnings.warn("warplane.sweep_dask is deprecated: import warplane.sweep.dask_runner (the same names)",
              DeprecationWarning, stacklevel=2)
sys.modules[__name__] = _dask_runner
