"""Spray actuation: boom geometry (:mod:`.boom`) and the spray-once valve planner (:mod:`.planner`)."""

from rowsight.act.spray.boom import (
    Boom,
    Nozzle,
    boom_from_mapping,
    boom_to_mapping,
    default_boom,
    load_boom,
    save_boom,
)
from rowsight.act.spray.planner import PlanStep, SprayPlanner, SprayPlannerConfig, ValveCommand

__all__ = [
    "Boom",
    "Nozzle",
    "PlanStep",
    "SprayPlanner",
    "SprayPlannerConfig",
    "ValveCommand",
    "boom_from_mapping",
    "boom_to_mapping",
    "default_boom",
    "load_boom",
    "save_boom",
]
