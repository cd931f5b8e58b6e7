"""Fertilizing plant by plant with a 5-DOF arm and a nozzle (paper 001, section 3.5).

* :mod:`.arm` — :class:`ArmModel` (DH table or URDF → ikpy chain; FK, IK with reach and limit reasons);
* :mod:`.nozzle` — the circle around a plant's leaves aimed at its drip line, the dose, the valve timing;
* :mod:`.need` — NDVI need rules (``threshold``, ``percentile``; :data:`NEED_RULES`);
* :mod:`.config` — :class:`FertilizeConfig`;
* :mod:`.plan` — :func:`plan_fertilize` → :class:`FertilizePlan` (order, IK trajectories, exclusions);
* :mod:`.driver` — the :class:`ArmDriver` protocol and :class:`SimulatedArm`;
* :mod:`.cycle` — :class:`FertilizeCycle`: stops of one ledger run, claim before spray, resumable.
"""

from rowsight.act.fertilize.arm import IK_TOL_M, IK_TOL_RAD, ArmJoint, ArmModel, IKResult, default_arm
from rowsight.act.fertilize.config import ORDERS, FertilizeConfig
from rowsight.act.fertilize.cycle import (
    CHECKPOINT_VERSION,
    CRASH_REASON,
    KIND,
    NOZZLE,
    STOP_DONE,
    FertilizeCycle,
    PlantOutcome,
    StopResult,
)
from rowsight.act.fertilize.driver import ArmDriver, ArmResult, SimulatedArm, ValveLog
from rowsight.act.fertilize.need import NEED_RULES, NeedRule, PercentileNeed, ThresholdNeed, need_rule
from rowsight.act.fertilize.nozzle import Canopy, NozzlePath, circle_path, dose_ml, valve_commands
from rowsight.act.fertilize.plan import (
    EXCLUSION_CODES,
    Exclusion,
    FertilizePlan,
    FertilizeTarget,
    Leg,
    PlannedPlant,
    plan_fertilize,
    transit,
    travel_height,
)

__all__ = [
    "CHECKPOINT_VERSION", "CRASH_REASON", "EXCLUSION_CODES", "IK_TOL_M", "IK_TOL_RAD", "KIND", "NEED_RULES",
    "NOZZLE", "ORDERS", "STOP_DONE", "ArmDriver", "ArmJoint", "ArmModel", "ArmResult", "Canopy", "Exclusion",
    "FertilizeConfig", "FertilizeCycle", "FertilizePlan", "FertilizeTarget", "IKResult", "Leg", "NeedRule",
    "NozzlePath", "PercentileNeed", "PlannedPlant", "PlantOutcome", "SimulatedArm", "StopResult", "ThresholdNeed",
    "ValveLog", "circle_path", "default_arm", "dose_ml", "need_rule", "plan_fertilize", "transit",
    "travel_height", "valve_commands",
]
