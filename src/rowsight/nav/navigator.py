"""The row navigator: one forward camera in, a steering command out, once per frame.

It composes the navigation stages, each behind its own seam, and owns nothing but their order:

1. **visual odometry** (:class:`~rowsight.nav.vo.MonocularVO`, metric from the camera's height and pitch) gives
   the robot's motion since the last frame;
2. a **row detector** (:data:`~rowsight.nav.base.ROW_DETECTORS`, default ``"corridor"``) measures heading and
   lateral offset relative to the rows in this frame;
3. the **row filter** (:class:`~rowsight.nav.fusion.RowFilter`) predicts with the odometry (or, when VO is lost,
   the last command) and fuses the measurement; it raises the row-lost alarm when no measurement has been
   accepted for ``alarm_after_s`` (≤ 1 s);
4. the **obstruction check** (:class:`~rowsight.nav.obstruction.LeafObstructionDetector`, every
   ``obstruction_every`` frames) tells "leaf, drive on" from "blocked, stop": while a leaf covers the view the
   navigator drives on dead reckoning for up to ``leaf_hold_s`` (slowly) instead of stopping; a blocked corridor
   seen on ``blocked_frames`` consecutive checks stops the robot;
5. the **exit check** (:mod:`rowsight.nav.exit`) stops the robot at the row's end;
6. a **controller** (:data:`~rowsight.nav.control.CONTROLLERS`: ``"pid"``, ``"pure-pursuit"``, ``"mpc"``)
   turns the fused state into a command.

Nothing here draws, writes files or drives hardware: the app hands each :class:`NavStep` to its sinks and the
command to the robot (or the simulator).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rowsight.core.camera import Camera
from rowsight.core.config import bounded, build, check_fields, from_mapping
from rowsight.core.errors import InputError
from rowsight.core.transforms import Pose2D
from rowsight.nav.base import ROW_DETECTORS, RowDetector, RowObservation, load_row_detectors
from rowsight.nav.control import CONTROLLERS, SteeringCommand, SteeringController
from rowsight.nav.fusion import FusedRowState, RowFilter, RowFilterConfig
from rowsight.nav.row_tracker import RowTracker

#: Phases of a row traversal (:attr:`NavStep.phase`).
PHASES = ("following", "coast", "leaf", "blocked", "lost", "exited")


@dataclass(frozen=True)
class NavigatorConfig:
    """Settings of :class:`RowNavigator` (mirrors its constructor).

    Attributes:
        detector: Row detector name (:data:`ROW_DETECTORS`).
        detector_config: Its config keys (``None``: its defaults).
        controller: Controller name (:data:`CONTROLLERS`).
        controller_config: Its config keys.
        filter: :class:`RowFilterConfig` keys.
        use_vo: Predict with visual odometry (``False``: with the last command only, noisier).
        vo_config: :class:`~rowsight.nav.vo.VOConfig` keys.
        obstruction: The leaf/obstacle check (:data:`~rowsight.nav.obstruction.OBSTRUCTION_DETECTORS`): ``segnet``
            (the default; a per-pixel segmentation network, :mod:`rowsight.nav.obstruction_seg`) or ``forest``
            (paper 003's superpixel random forest, with an obstacle class). In closed loop through corridors that
            each hold an obstacle (``bench/sim_nav_obstacles.py``, report seeds 0-19) segnet stopped in front of
            17 of 20 and the forest of 8 (it drove into 12). Segnet's known fault: it takes some leaves hanging
            across the corridor for a lodged stalk and stops the robot for them (a false stop, not a collision).
        obstruction_every: Run the leaf/obstacle check every N frames (0: never). Lower reacts sooner, costs more.
        obstruction_config: The check's config keys (:class:`~rowsight.nav.obstruction_seg.SegObstructionConfig`
            or :class:`~rowsight.nav.obstruction.LeafObstructionConfig`).
        blocked_frames: Consecutive "blocked" checks before stopping. Higher ignores one-off misclassifications
            and stops later: at 5, segnet drove into 3 of the 4 obstacles of tuning seeds 100-103 at 0.8 m/s
            (it stopped in front of all 4 at 2).
        leaf_hold_s: How long a leaf over the view may keep the robot driving without row measurements (s).
        leaf_speed_mps: Speed while driving on through a leaf, or coasting (m/s).
        coast_m: How far the robot may drive on odometry alone, slowly, after the row-lost alarm (a gap in the
            rows, a frame the detector cannot read) before it stops (m; 0: stop at the alarm). The alarm is still
            raised and reported; longer coasting crosses longer gaps and trusts the odometry further.
        stop_at_exit: Stop when the exit check says the row has ended.
    """

    detector: str = "corridor"
    detector_config: dict[str, Any] | None = None
    controller: str = "pure-pursuit"
    controller_config: dict[str, Any] | None = None
    filter: dict[str, Any] | None = None
    use_vo: bool = True
    vo_config: dict[str, Any] | None = None
    obstruction: str = "segnet"
    obstruction_every: int = bounded(2, ge=0, le=1000, unit="frames")
    obstruction_config: dict[str, Any] | None = None
    blocked_frames: int = bounded(2, ge=1, le=100, unit="checks")
    leaf_hold_s: float = bounded(2.5, ge=0.0, le=30.0, unit="s")
    leaf_speed_mps: float = bounded(0.3, gt=0.0, le=3.0, unit="m/s")
    coast_m: float = bounded(0.8, ge=0.0, le=10.0, unit="m")
    stop_at_exit: bool = True

    def __post_init__(self) -> None:
        check_fields(self)
        if self.detector not in load_row_detectors():
            ROW_DETECTORS.get(self.detector)  # raises with the known names
        if self.controller not in CONTROLLERS:
            CONTROLLERS.get(self.controller)
        from rowsight.nav.obstruction import load_obstruction_detectors

        if self.obstruction not in load_obstruction_detectors():
            load_obstruction_detectors().get(self.obstruction)


@dataclass(frozen=True, eq=False)
class NavStep:
    """Everything the navigator decided on one frame.

    Attributes:
        t_s: The frame's time stamp (s).
        observation: The row detector's output (rows as polylines, this frame's estimate).
        motion: The robot's increment since the previous frame from VO (``None``: VO lost or off).
        vo_ok: Whether VO measured this frame's motion.
        vo_pose: VO's pose of the robot in its odometry frame (``None`` when off).
        state: The fused heading and offset the controller saw (while coasting or driving through a leaf, the
            alarm is lowered for it and the confidence held low).
        alarm: The row filter's own row-lost alarm on this frame (raised within ``alarm_after_s`` of the last
            accepted measurement), whatever the navigator did about it.
        obstruction: The obstruction call on this frame (``"clear"``, ``"leaf"``, ``"blocked"``, or ``""``
            when not checked).
        exited: Whether the exit check says the row has ended.
        command: The steering command.
        phase: One of :data:`PHASES`.
    """

    t_s: float
    observation: RowObservation
    motion: Pose2D | None
    vo_ok: bool
    vo_pose: Pose2D | None
    state: FusedRowState
    alarm: bool
    obstruction: str
    exited: bool
    command: SteeringCommand
    phase: str
    timings_ms: dict[str, float] = field(default_factory=dict)


def _build_vo(camera: Camera, config: dict[str, Any] | None) -> Any:
    from rowsight.nav.vo import MonocularVO, VOConfig

    return MonocularVO(from_mapping(VOConfig, config or {}, "navigator.vo_config"), camera)


def _build_obstruction(name: str, config: dict[str, Any] | None) -> Any:
    from rowsight.nav.obstruction import load_obstruction_detectors

    return load_obstruction_detectors().build(name, config, where="navigator.obstruction_config")


class RowNavigator:
    """Follows the corridor between two crop rows from one forward camera.

    Args:
        camera: The calibrated forward camera (``T_robot_camera``: its height and pitch give the metric scale).
        config: :class:`NavigatorConfig` (``None``: defaults).
        detector, controller, row_filter, vo, obstruction, exit_check: Ready-made stages that replace the ones
            the config would build (tests, custom stages); ``vo=False`` / ``obstruction=False`` switch one off.

    Raises:
        InputError: The camera is not a :class:`Camera`.
    """

    def __init__(self, camera: Camera, config: NavigatorConfig | None = None, *,
                 detector: RowDetector | None = None, controller: SteeringController | None = None,
                 row_filter: RowFilter | None = None, vo: Any = None, obstruction: Any = None,
                 exit_check: Any = None) -> None:
        if not isinstance(camera, Camera):
            raise InputError(None, "a Camera for the navigator", type(camera).__name__)
        self.camera = camera
        self.config = c = config or NavigatorConfig()
        self.detector = detector or ROW_DETECTORS.build(c.detector, c.detector_config, where="navigator.detector")
        self.controller = controller or CONTROLLERS.build(c.controller, c.controller_config,
                                                          where="navigator.controller")
        self.row_filter = row_filter or build(RowFilter, from_mapping(RowFilterConfig, c.filter or {},
                                                                      "navigator.filter"))
        self.vo = None if vo is False or (not c.use_vo and vo is None) else (vo or _build_vo(camera, c.vo_config))
        self.tracker = RowTracker(camera, self.detector, self.row_filter, self.vo)
        self.obstruction = (None if obstruction is False or (c.obstruction_every == 0 and obstruction is None)
                            else (obstruction or _build_obstruction(c.obstruction, c.obstruction_config)))
        self.exit_check = exit_check
        self.reset()

    def reset(self, offset_m: float = 0.0, heading_rad: float = 0.0, *, placed: bool = False) -> None:
        """Start afresh: filter prior, controller, VO, counters.

        Args:
            offset_m: The prior offset (m).
            heading_rad: The prior heading (rad).
            placed: The robot was just put at exactly that offset and heading (a supervisor's re-placement):
                the filter trusts the prior and drives on at once instead of re-acquiring the rows first.
        """
        self.tracker.reset(offset_m, heading_rad, placed=placed)
        self.controller.reset()
        self._last_t: float | None = None
        self._last_cmd = SteeringCommand(0.0, 0.0)
        self._frame = 0
        self._blocked_run = 0
        self._last_obstruction = ""
        self._exited = False
        self._coasted_m = 0.0

    def step(self, image_bgr: NDArray[np.uint8], t_s: float) -> NavStep:
        """Process one frame taken at *t_s* (s) and return the command for the robot.

        Args:
            image_bgr: ``(H, W, 3)`` uint8 frame of the forward camera (the calibration's size).
            t_s: Its time stamp, seconds (non-decreasing).
        """
        dt = 0.0 if self._last_t is None else max(float(t_s) - self._last_t, 0.0)
        self._last_t = float(t_s)
        t0 = time.perf_counter()
        obstruction = self._obstruction(image_bgr)
        t1 = time.perf_counter()
        blocked = self._blocked_run >= self.config.blocked_frames
        tracked = self.tracker.update(image_bgr, t_s, v_mps=self._last_cmd.v_mps,
                                      omega_radps=self._last_cmd.omega_radps, blocked=blocked)
        observation = tracked.observation
        if not tracked.state.row_lost_alarm:
            self._coasted_m = 0.0  # distance driven since the alarm was raised
        elif tracked.motion is not None:
            self._coasted_m += math.hypot(tracked.motion.x_m, tracked.motion.y_m)
        else:
            self._coasted_m += abs(self._last_cmd.v_mps) * dt
        state, phase = self._phase(tracked.state, blocked)
        if self.exit_check is not None and self.config.stop_at_exit and not self._exited:
            self._exited = bool(self._check_exit(image_bgr, observation))
        if self._exited:
            phase = "exited"
            command = SteeringCommand.halt("row exit: the rows have ended")
        else:
            command = self.controller.command(state, dt if dt > 0 else 1e-3)
            if phase in ("leaf", "coast") and not command.stop:
                command = replace(command, v_mps=min(command.v_mps, self.config.leaf_speed_mps),
                                  reason=state.reason)
        t2 = time.perf_counter()
        timings = {**tracked.timings_ms, "obstruction": 1e3 * (t1 - t0),
                   "control": 1e3 * (t2 - t1) - sum(tracked.timings_ms.values())}
        self._last_cmd = command
        self._frame += 1
        return NavStep(float(t_s), observation, tracked.motion, tracked.vo_ok, tracked.vo_pose, state,
                       tracked.state.row_lost_alarm, obstruction, self._exited, command, phase, timings)

    # -- stages --------------------------------------------------------------------------------------------
    def _obstruction(self, image_bgr: NDArray[np.uint8]) -> str:
        every = self.config.obstruction_every
        if self.obstruction is None or every == 0:
            return ""
        if self._frame % every:
            return ""
        result = self.obstruction.detect(image_bgr, self.camera)
        self._last_obstruction = result.decision
        self._blocked_run = self._blocked_run + 1 if result.decision == "blocked" else 0
        return str(result.decision)

    def _phase(self, state: FusedRowState, blocked: bool) -> tuple[FusedRowState, str]:
        if blocked:
            return state, "blocked"
        leafy = self._last_obstruction == "leaf"
        if state.row_lost_alarm and leafy and state.since_measurement_s <= self.config.leaf_hold_s:
            # a leaf over the lens hides the rows: hold the course on odometry for a while, slowly
            held = replace(state, row_lost_alarm=False, confidence=max(min(state.confidence, 0.3), 0.2),
                           reason=f"leaf over the view: driving on odometry ({state.since_measurement_s:.1f} s)")
            return held, "leaf"
        timed_out = state.reason.startswith("no rows accepted")  # not "too uncertain", not "no rows seen yet"
        if state.row_lost_alarm and timed_out and self._coasted_m <= self.config.coast_m:
            held = replace(state, row_lost_alarm=False, confidence=max(min(state.confidence, 0.3), 0.2),
                           reason=f"rows lost: coasting on odometry ({self._coasted_m:.2f} m since the alarm)")
            return held, "coast"
        if state.row_lost_alarm:
            return state, "lost"
        return state, "following"

    def _check_exit(self, image_bgr: NDArray[np.uint8], observation: RowObservation) -> bool:
        result = self.exit_check(image_bgr, self.camera, observation)
        return bool(getattr(result, "exited", result))
