"""warplane: the oppositely driven binary mixture of Ikeda, Wada & Hayakawa (EPL 99, 68005, 2012) on NVIDIA Warp."""

from .params import Params
from .state import Snapshot
from .simulation import Simulation, SimulationError

__all__ = ["Params", "Snapshot", "Simulation", "SimulationError"]
__version__ = "0.1.0"
