"""Gantry drivers behind a small Protocol (:mod:`.base`): simulated (:mod:`.simulated`), GRBL (:mod:`.grbl`).

Importing this package registers the built-in drivers in :data:`GANTRIES`; the GRBL one imports pyserial (the
``serial`` extra) only when built without an open port.
"""

from rowsight.act.weeding.gantry.base import GANTRIES, GantryDriver, GantryResult, create_gantry
from rowsight.act.weeding.gantry.grbl import GrblGantry, GrblGantryConfig
from rowsight.act.weeding.gantry.simulated import GripRecord, SimulatedGantry, SimulatedGantryConfig

__all__ = [
    "GANTRIES",
    "GantryDriver",
    "GantryResult",
    "GrblGantry",
    "GrblGantryConfig",
    "GripRecord",
    "SimulatedGantry",
    "SimulatedGantryConfig",
    "create_gantry",
]
