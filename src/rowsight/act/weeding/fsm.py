"""The per-target state machine of one pick (paper 002, sections 2.6–2.7), one target at a time.

States and transitions::

    PENDING → APPROACH → CONFIRM ─┬─ wrist "none"             → SKIPPED ("not found")
                                  ├─ wrist "crop"             → SKIPPED (top said weed, wrist says crop)
                                  ├─ wrist: in a crop volume  → SKIPPED (keep-out overlap)
                                  └─ wrist "weed"             → REFINE → CLAIM ─┬─ rejected → SKIPPED
                                                                                └─ granted  → DESCEND → GRASP
                                                                                   → LIFT → DROP → DONE
    any driver fault, or a state longer than ``state_timeout_s``  → SAFE_STOP

**The wrist check.** At APPROACH the tool stops above the target at the travel height; CONFIRM holds still for
``wrist_capture_s``, captures an :class:`~rowsight.core.rgbd.RGBDImage` at the wrist camera's pose (the tool
tip plus ``wrist_camera_offset_m``, looking straight down) and asks the injected :class:`WristCheck`. The
paper's four cases: both cameras say weed → pick (at the wrist's refined point when it moved at most
``max_refine_m``; a larger correction is ignored — the wrist matched another plant — and the top camera's
point is used); top says weed, wrist says crop → skip; the wrist sees the target inside a crop volume → skip;
both wrong (a crop both called weed) → the pick happens: this machine cannot know, it records what both said
(``TargetOutcome.wrist``) for the evaluation. A refined point is checked again (z travel, every keep-out).

**Heights and legs.** The plan gives each target an approach height (the capture: the jaws clear of the
weed's top, the wrist camera in range) and a lift height; APPROACH flies the leg from wherever the tool is to
the approach point and DROP the carrying leg from the lift point to the bin, each planned here at run time
by :func:`rowsight.act.weeding.path.plan_leg` (per-segment heights, a straight combined move when it and
its sampled trajectory clear every keep-out, else the fallback) — the same legs the plan priced, unless the
wrist moved the pick point. A refinement hop (level, at the approach height) is checked against every
keep-out like the descent; DESCEND and LIFT are vertical (the weed is pulled straight up); the tool stops
over the bin to release (stop, open, go).

**SAFE_STOP.** The gantry is stopped (:meth:`GantryDriver.stop`: feed hold and abort) and nothing else is sent:
the gripper is **left as it is** (a faulted controller is not trusted with another command; a held weed is
harmless, and opening over the crops could drop it on one). ``TargetOutcome.gripper_closed`` says whether it
holds a plant, for the operator. The cycle then stops: no further targets.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Literal, Protocol, runtime_checkable

import numpy as np

from rowsight.act.weeding.config import GantryConfig
from rowsight.act.weeding.gantry.base import GantryDriver, GantryResult
from rowsight.act.weeding.motion import MotionModel
from rowsight.act.weeding.path import Leg, LegPlanner, approach_to, lift_from, move_clear
from rowsight.act.weeding.picks import KeepOut, PickTarget, check_target
from rowsight.act.weeding.plan import PickPlan
from rowsight.core.camera import R_ROBOT_CAMERA_NADIR
from rowsight.core.rgbd import RGBDImage
from rowsight.core.transforms import Transform3D

Xyz = tuple[float, float, float]


class State(StrEnum):
    """States of one target."""

    PENDING = "pending"
    APPROACH = "approach"
    CONFIRM = "confirm"
    REFINE = "refine"
    CLAIM = "claim"
    DESCEND = "descend"
    GRASP = "grasp"
    LIFT = "lift"
    DROP = "drop"
    DONE = "done"
    SKIPPED = "skipped"
    FAILED = "failed"
    SAFE_STOP = "safe_stop"


#: States a target ends in.
TERMINAL: frozenset[State] = frozenset({State.DONE, State.SKIPPED, State.FAILED, State.SAFE_STOP})


@dataclass(frozen=True)
class WristObservation:
    """What the wrist camera made of the target.

    Attributes:
        kind: ``"weed"``, ``"crop"`` or ``"none"`` (nothing there: already pulled, or never a plant).
        xyz_m: Refined pick point ``(x, y, z)`` in the gantry frame, metres, or ``None`` (keep the plan's).
        overlaps_keep_out: The target seen inside (overlapping) a crop's keep-out volume.
        reason: One line for the log.
    """

    kind: Literal["weed", "crop", "none"]
    xyz_m: Xyz | None = None
    overlaps_keep_out: bool = False
    reason: str = ""


@runtime_checkable
class WristCheck(Protocol):
    """The wrist camera's perception (the app supplies it; tests use a fake)."""

    def check(self, target: PickTarget, rgbd: RGBDImage) -> WristObservation:
        """Classify and localise *target* in the wrist image *rgbd* (camera pose in ``rgbd.camera``)."""
        ...


Capture = Callable[[Transform3D], RGBDImage]
"""``capture(T_gantry_camera) → RGBDImage``: an image of the wrist camera at that pose (optical frame)."""
Claim = Callable[[PickTarget, Xyz], bool]
"""``claim(target, pick_xyz) → granted``: make the claim durable; only a granted target is grasped."""
OnGrasp = Callable[[PickTarget, Xyz], None]
"""``on_grasp(target, pick_xyz)``: the jaws closed on the target at *pick_xyz* (e.g. pull it in a sim)."""


@dataclass
class TargetOutcome:
    """What happened to one target.

    Attributes:
        plant_id: The weed's plant id.
        state: Final state (one of :data:`TERMINAL`).
        reason: Why it ended there (one line; empty for DONE).
        t_start_s, t_end_s: Driver clock at its start and end, seconds.
        pick_xyz_m: The pick point used (refined or planned), or ``None`` before REFINE.
        wrist: The wrist observation, when one was made.
        refine_m: Horizontal distance between the planned and the refined point, metres (0 if not refined).
        claimed: Whether its claim was granted.
        grasp_t_s, release_t_s: When the jaws closed on it and opened over the bin (``None``: did not).
        gripper_closed: Whether the jaws were closed when it ended (SAFE_STOP may leave them closed).
        bin_index: The bin it went to.
        trace: ``(state, t_s)`` for every state entered.
    """

    plant_id: int
    state: State = State.PENDING
    reason: str = ""
    t_start_s: float = 0.0
    t_end_s: float = 0.0
    pick_xyz_m: Xyz | None = None
    wrist: WristObservation | None = None
    refine_m: float = 0.0
    claimed: bool = False
    grasp_t_s: float | None = None
    release_t_s: float | None = None
    gripper_closed: bool = False
    bin_index: int = -1
    trace: list[tuple[str, float]] = field(default_factory=list)


def wrist_camera_pose(tool_xyz: Xyz, config: GantryConfig) -> Transform3D:
    """``T_gantry_camera`` of the wrist camera with the tool tip at *tool_xyz* (looking straight down)."""
    return Transform3D(R_ROBOT_CAMERA_NADIR, np.asarray(tool_xyz) + np.asarray(config.wrist_camera_offset_m))


class TargetMachine:
    """Runs targets one at a time through the states (module docs).

    Args:
        driver: The gantry.
        wrist: The wrist camera's perception.
        capture: The wrist camera.
        config: The gantry configuration.
        plan: The plan: its crop volumes (a refined point is checked against them), travel and carry heights.
        claim: Makes a target's claim durable before it is grasped.
        on_grasp: Called when the jaws closed on a target.
    """

    def __init__(self, driver: GantryDriver, wrist: WristCheck, capture: Capture, config: GantryConfig,
                 plan: PickPlan, claim: Claim, on_grasp: OnGrasp | None = None) -> None:
        self.driver, self.wrist, self.capture, self.config = driver, wrist, capture, config
        self.keep_outs: tuple[KeepOut, ...] = plan.keep_outs
        self.travel_z, self.carry_z = float(plan.travel_z_m), float(plan.carry_z_m)
        self.plan = plan
        self.motion = MotionModel(config)
        self.legs = LegPlanner(plan.keep_outs, config, self.motion)
        self.claim, self.on_grasp = claim, on_grasp
        self._gripper_closed = False
        self._za = self.travel_z
        self._carry: Leg | None = None

    # ------------------------------------------------------------------ helpers
    def _move(self, xyz: Xyz) -> GantryResult:
        res = self.driver.move_to(xyz)
        return self.driver.wait(self.config.state_timeout_s) if res.ok else res

    def _path(self, points: np.ndarray) -> GantryResult:
        """Every move of a leg, one after the other (each to rest)."""
        res = GantryResult.success(self.driver.now_s())
        for p in points[1:]:
            res = self._move((float(p[0]), float(p[1]), float(p[2])))
            if not res.ok:
                return res
        return res

    def _grip(self, close: bool) -> GantryResult:
        res = self.driver.grip(close)
        if res.ok:
            self._gripper_closed = close
        return res

    def _refined(self, target: PickTarget, obs: WristObservation, out: TargetOutcome) -> tuple[Xyz | None, str]:
        """The point to pick at, or ``None`` and why not."""
        planned = target.xyz_m
        if obs.xyz_m is None or not all(math.isfinite(v) for v in obs.xyz_m):
            return planned, ""
        shift = math.hypot(obs.xyz_m[0] - planned[0], obs.xyz_m[1] - planned[1])
        if shift > self.config.max_refine_m:
            return planned, ""  # the wrist matched another plant: keep the top camera's point
        point = (float(obs.xyz_m[0]), float(obs.xyz_m[1]), float(obs.xyz_m[2]))
        # a refined point that cannot be reached safely falls back to the planned one, whose column and legs
        # the plan checked: grasping there is safe (at worst it closes on air beside the weed)
        if not self.config.in_workspace(point[0], point[1]):
            return planned, ""
        if check_target(point, self._za, self.config, self.keep_outs) is not None or point[2] >= self._za:
            return planned, ""
        hop = self.motion.move((planned[0], planned[1], self._za), (point[0], point[1], self._za))
        if not move_clear(hop, self.keep_outs, self.config, 0.0):
            return planned, ""
        out.refine_m = shift
        return point, ""

    # ------------------------------------------------------------------ states
    def _confirm(self, target: PickTarget, out: TargetOutcome) -> tuple[State, str]:
        res = self.driver.dwell(self.config.wrist_capture_s)
        if not res.ok:
            return State.SAFE_STOP, f"confirm: {res.reason}"
        tool = (target.xyz_m[0], target.xyz_m[1], self._za)
        obs = self.wrist.check(target, self.capture(wrist_camera_pose(tool, self.config)))
        out.wrist = obs
        if obs.kind == "none":
            return State.SKIPPED, "not found by the wrist camera (already pulled?)"
        if obs.kind == "crop":
            return State.SKIPPED, "the wrist camera sees a crop"
        if obs.overlaps_keep_out:
            return State.SKIPPED, "the wrist camera sees the target inside a crop keep-out"
        return State.REFINE, ""

    def _step(self, state: State, target: PickTarget, bin_xy: tuple[float, float],
              out: TargetOutcome) -> tuple[State, str]:
        """Carry out *state*; returns the next state and, for a terminal one, why."""
        z = self._za
        if state is State.PENDING:
            return State.APPROACH, ""
        if state is State.APPROACH:
            app = approach_to(self.legs, self.driver.position(), target)
            if app is None:
                return State.SKIPPED, "no clear path to its approach point"
            self._za = app[1]
            res = self._path(app[0].points)
            return (State.CONFIRM, "") if res.ok else (State.SAFE_STOP, f"approach: {res.reason}")
        if state is State.CONFIRM:
            return self._confirm(target, out)
        if state is State.REFINE:
            assert out.wrist is not None
            point, why = self._refined(target, out.wrist, out)
            if point is None:
                return State.SKIPPED, why
            out.pick_xyz_m = point
            if point[:2] != target.xyz_m[:2]:
                res = self._move((point[0], point[1], z))
                if not res.ok:
                    return State.SAFE_STOP, f"refine: {res.reason}"
            return State.CLAIM, ""
        if state is State.CLAIM:
            assert out.pick_xyz_m is not None
            out.claimed = bool(self.claim(target, out.pick_xyz_m))
            return (State.DESCEND, "") if out.claimed else (State.SKIPPED, "claim rejected: already treated")
        return self._act(state, target, bin_xy, out)

    def _act(self, state: State, target: PickTarget, bin_xy: tuple[float, float],
             out: TargetOutcome) -> tuple[State, str]:
        """The states that move the plant: DESCEND, GRASP, LIFT, DROP."""
        assert out.pick_xyz_m is not None
        x, y, zp = out.pick_xyz_m
        if state is State.DESCEND:
            res = self._move((x, y, zp))
            return (State.GRASP, "") if res.ok else (State.SAFE_STOP, f"descend: {res.reason}")
        if state is State.GRASP:
            res = self._grip(True)
            if not res.ok:
                return State.SAFE_STOP, f"grasp: {res.reason}"
            out.grasp_t_s = res.t_s
            if self.on_grasp is not None:
                self.on_grasp(target, out.pick_xyz_m)
            return State.LIFT, ""
        if state is State.LIFT:
            lift = lift_from(self.legs, target, out.pick_xyz_m, (bin_xy[0], bin_xy[1],
                                                                 self.plan.drop_height(out.bin_index)))
            if lift is None:  # not for a checked plan: straight up over every keep-out, then over to the bin
                zc = self.carry_z
                pts = np.array([(x, y, zc), (bin_xy[0], bin_xy[1], zc),
                                (bin_xy[0], bin_xy[1], self.plan.drop_height(out.bin_index))])
                self._carry = Leg(pts, 0.0, "up-over-down")
            else:
                self._carry = lift[0]
            p = self._carry.points[0]
            res = self._move((float(p[0]), float(p[1]), float(p[2])))
            return (State.DROP, "") if res.ok else (State.SAFE_STOP, f"lift: {res.reason}")
        if state is State.DROP:
            zb = self.plan.drop_height(out.bin_index)
            assert self._carry is not None
            res = self._path(self._carry.points)
            dz = self.config.drop_z_m
            lower = dz is not None and abs(dz - zb) > 1e-12
            if res.ok and lower:
                res = self._move((bin_xy[0], bin_xy[1], dz))
            if res.ok:
                res = self._grip(False)
                out.release_t_s = res.t_s if res.ok else None
            if res.ok and lower:
                res = self._move((bin_xy[0], bin_xy[1], zb))
            return (State.DONE, "") if res.ok else (State.SAFE_STOP, f"drop: {res.reason}")
        raise AssertionError(f"no handler for {state}")  # pragma: no cover

    # ------------------------------------------------------------------ run
    def run(self, target: PickTarget, bin_xy: tuple[float, float], bin_index: int = -1) -> TargetOutcome:
        """Run one target from PENDING to a terminal state (see the module docs)."""
        out = TargetOutcome(target.plant_id, t_start_s=self.driver.now_s(), bin_index=bin_index)
        state = State.PENDING
        while state not in TERMINAL:
            t0 = self.driver.now_s()
            out.trace.append((state.value, t0))
            nxt, why = self._step(state, target, bin_xy, out)
            elapsed = self.driver.now_s() - t0
            if nxt is not State.SAFE_STOP and elapsed > self.config.state_timeout_s:
                nxt, why = State.SAFE_STOP, (f"timeout in {state.value}: {elapsed:.1f} s > "
                                             f"{self.config.state_timeout_s:g} s")
            state = nxt
            out.reason = why
        if state is State.SAFE_STOP:
            res = self.driver.stop()
            if not res.ok:
                out.reason += f"; stop failed: {res.reason}"
        out.trace.append((state.value, self.driver.now_s()))
        out.state, out.t_end_s, out.gripper_closed = state, self.driver.now_s(), self._gripper_closed
        return out
