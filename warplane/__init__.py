"""warplane: the oppositely driven binary mixture of Ikeda, Wada & Hayakawa (EPL 99, 68005, 2012) on NVIDIA Warp."""

from .params import Params
from .state import Snapshot
from .simulation import Simulation, SimulationError
from .ensemble import Ensemble
from .triggers import EveryTime, Periodic

__all__ = ["Params", "Snapshot", "Simulation", "SimulationError", "Ensemble", "Periodic", "EveryTime"]


def _version() -> str:
    """The version of pyproject.toml: read from it in a source checkout (an editable install's metadata
    keeps the version it was installed with), else from the installed package's metadata."""
    from importlib import metadata
    from pathlib import Path

    pyproject = Path(__file__).resolve().parent.parent / "pyproject.toml"
    if pyproject.is_file():
        import tomllib

        project = tomllib.loads(pyproject.read_text()).get("project", {})
        if project.get("name") == "warplane" and "version" in project:
            return project["version"]
    try:
        return metadata.version("warplane")
    except metadata.PackageNotFoundError:
        return "0+unknown"


__version__ = _version()
