"""warplane: the oppositely driven binary mixture of Ikeda, Wada & Hayakawa (EPL 99, 68005, 2012) on NVIDIA Warp."""

from .params import Params
from .state import Snapshot
from .simulation import Simulation, SimulationError
from .ensemble import Ensemble
from .triggers import EveryTime, Periodic

__all__ = ["Params", "Snapshot", "Simulation", "SimulationError", "Ensemble", "Periodic", "EveryTime"]
__version__ = "0.1.0"
