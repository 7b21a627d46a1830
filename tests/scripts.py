"""Loading the project's scripts (media/*.py, media/reproduction/*.py) as modules in tests."""

import importlib.util
import sys
from pathlib import Path


def load_script(folder: Path, name: str):
    """``folder/name.py`` as module ``name``, importable by that name (worker processes import it
    again), with ``folder`` on sys.path for the scripts' own imports of their neighbours."""
    if str(folder) not in sys.path:
        sys.path.insert(0, str(folder))
    spec = importlib.util.spec_from_file_location(name, folder / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod
