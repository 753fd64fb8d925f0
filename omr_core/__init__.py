"""omr_core: the SOFNN-SMC + preview tracking method of Qin, Zhao & Zhang (Entropy 2023) as a library."""

from . import _cache  # noqa: F401  (first: stamps numba's cache per module, before any function is compiled)
from .config import ConfigError as ConfigError
from .config import LaneConfig as LaneConfig
from .config import RunConfig as RunConfig
from .config import ScenarioConfig as ScenarioConfig
from .engine import Event as Event
from .engine import Simulation as Simulation
from .engine import warm as warm
from .runs import export_run as export_run
from .runs import load_run as load_run
from .runs import replay as replay
from .scenarios import PRESETS as PRESETS
from .scenarios import get_preset as get_preset

__all__ = [
    "PRESETS",
    "ConfigError",
    "Event",
    "LaneConfig",
    "RunConfig",
    "ScenarioConfig",
    "Simulation",
    "export_run",
    "get_preset",
    "load_run",
    "replay",
    "warm",
]
