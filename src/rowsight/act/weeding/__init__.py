"""Weeding with an XYZ gantry and two RGB-D cameras (paper 002): plan the picks, move, pick, record.

* :mod:`.config` — :class:`GantryConfig` (workspace, travel, limits, gripper, bins, wrist camera);
* :mod:`.picks` — pick points, reachability, crop keep-out volumes and the segment/box geometry;
* :mod:`.motion` — ruckig time-optimal, jerk-limited, straight moves (:class:`MotionModel`);
* :mod:`.path` — the legs between stops: per-segment heights, combined moves, the fallback (:func:`plan_leg`);
* :mod:`.tour` — order and drop bins (paper, nearest-neighbour, optimised, exact);
* :mod:`.plan` — :func:`plan_picks` → :class:`PickPlan` (path checked against every keep-out);
* :mod:`.fsm` — the per-target state machine and the :class:`WristCheck` protocol;
* :mod:`.gantry` — the :class:`GantryDriver` protocol, :class:`SimulatedGantry`, :class:`GrblGantry`;
* :mod:`.cycle` — :class:`WeedingCycle`: the patch through the machine, claim before grasp, resumable.
"""

from rowsight.act.weeding.config import BACK_BINS_XY_M, SIDE_BINS_XY_M, GantryConfig
from rowsight.act.weeding.cycle import GRIPPER_TOOL, KIND, PATCH_DONE, CycleResult, Grasp, WeedingCycle
from rowsight.act.weeding.fsm import (
    TERMINAL,
    Capture,
    State,
    TargetMachine,
    TargetOutcome,
    WristCheck,
    WristObservation,
    wrist_camera_pose,
)
from rowsight.act.weeding.gantry import (
    GANTRIES,
    GantryDriver,
    GantryResult,
    GrblGantry,
    GrblGantryConfig,
    SimulatedGantry,
    SimulatedGantryConfig,
    create_gantry,
)
from rowsight.act.weeding.motion import MotionModel, Move, trapezoid_time
from rowsight.act.weeding.path import Leg, LegPlanner, plan_leg, segment_floor
from rowsight.act.weeding.picks import EXCLUSION_CODES, Exclusion, KeepOut, PickTarget, keep_outs, pick_points
from rowsight.act.weeding.plan import PickPlan, compare_strategies, plan_picks, plan_waypoints
from rowsight.act.weeding.tour import STRATEGIES, Tour, TravelCosts, make_tour

__all__ = [
    "BACK_BINS_XY_M", "EXCLUSION_CODES", "GANTRIES", "GRIPPER_TOOL", "KIND", "PATCH_DONE", "SIDE_BINS_XY_M",
    "STRATEGIES", "TERMINAL", "Capture", "CycleResult", "Exclusion", "GantryConfig", "GantryDriver", "GantryResult",
    "Grasp", "GrblGantry", "GrblGantryConfig", "KeepOut", "Leg", "LegPlanner", "MotionModel", "Move", "PickPlan",
    "PickTarget",
    "SimulatedGantry", "SimulatedGantryConfig", "State", "TargetMachine", "TargetOutcome", "Tour", "TravelCosts",
    "WeedingCycle", "WristCheck", "WristObservation", "compare_strategies", "create_gantry", "keep_outs",
    "make_tour", "pick_points", "plan_leg", "plan_picks", "plan_waypoints", "segment_floor", "trapezoid_time",
    "wrist_camera_pose",
]
