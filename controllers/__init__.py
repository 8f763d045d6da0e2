"""Pure-numpy controllers: ChNN adaptive feedback linearisation, plain FL, and a firmware-style
PID baseline, all behind one interface (:class:`controllers.base.Controller`).

Imports nothing but numpy, pydantic (the ``controller:`` section's models) and the standard
library: nothing of the ground station, cflib, Textual or MCAP (``tests/test_layering.py`` and
``tests/controllers/test_purity.py`` check).
"""

from controllers.base import Controller, OutputStage
from controllers.config import ConfigError, ControllerConfig, load_config
from controllers.factory import PhasedController, make_controller
from controllers.types import Command, RateLoopState, Reference, VehicleModel, VehicleState

__all__ = [
    "Command",
    "ConfigError",
    "Controller",
    "ControllerConfig",
    "OutputStage",
    "PhasedController",
    "RateLoopState",
    "Reference",
    "VehicleModel",
    "VehicleState",
    "load_config",
    "make_controller",
]
