"""Spray-once actuation planner: turns tracked plants and the robot pose into valve commands.

Each frame :meth:`SprayPlanner.step` gets the robot pose ``T_field_robot``, the tracker's plants (field
positions and radii) and a callable that says whether a plant is already treated (the ledger's answer;
the planner decides nothing about a plant it did not treat itself). It returns the plants it is about to
treat (``claims``: the app claims them in the ledger before sending any valve command of the step) and the
valve state changes due before the next frame.

Motion and geometry
    Speed, heading rate and forward acceleration come from a least-squares fit to the poses of the last
    ``speed_window_s`` (:mod:`rowsight.act.spray.motion`; odometry may give the speed). The future is
    predicted on a ``resolution_s`` grid over ``lookahead_s``. A plant is a disc (field position, radius +
    ``margin_m``); a nozzle's footprint is a robot-frame rectangle (:mod:`rowsight.act.spray.boom`). A
    nozzle *wants* to be open while its footprint meets the disc: it opens when the footprint's leading
    edge reaches the disc's near edge and closes when its trailing edge passes the far edge, so every
    point of the disc is under the spray for ``length / speed`` seconds, and timing errors up to a
    footprint length still cover the disc. Commands go out ``valve_open_latency_s`` /
    ``valve_close_latency_s`` before the ground times. Everything is re-planned every frame from the
    newest estimate (speed changes, corrected positions): an open valve closes at the newest predicted exit.

Rules
    * **Once**: a plant is planned when it is untreated (``is_treated(id)`` false) or already the planner's
      own. When its pass ends it is *done* and never sprayed again, whichever way the robot drives. No
      footprint may be over the disc of a done or ledger-treated plant: a valve is closed (or kept closed)
      there even if a neighbour loses coverage, because no double spray beats full coverage.
    * **Stopping**: the robot is *stopped* when ``|speed| < min_speed_mps``; every valve closes (as early as
      its latency allows) rather than spraying in place, and valves close ahead of a predicted standstill
      when braking. It counts as moving again once it is ``restart_distance_m`` from where it stopped (so
      pose noise at standstill opens nothing). A valve that closes while a planned disc is still under it
      remembers the footprint it had; when the robot goes on in the same direction the valve reopens only
      once its trailing edge is ``resume_gap_m`` past that patch, so the part sprayed before the stop is
      not sprayed again and the rest is.
    * **Reversal**: when the robot restarts the other way, plants whose pass had begun are finished as
      they are (``interrupted``: driving back would take the footprint over their sprayed part first), the
      stop patches are dropped and plants not yet sprayed are planned for the new direction with the
      signed speed. A treated plant passing under the boom again is not sprayed.
    * **Valve limits**: gaps shorter than ``min_gap_s`` between two pulses of one valve are bridged (the
      pulses merge) unless the gap holds a done plant; pulses shorter than ``min_pulse_s`` are lengthened
      (end first, else start), or dropped when that would cross a done plant.
    * **No bare soil**: a valve opens only for a pulse predicted to reach ``min_overlap_m`` into a planned
      plant's disc while the robot moves at least ``2 × min_speed_mps`` (judged, while braking, as if it
      braked twice as hard: where a stop ends is the least sure prediction, and a plant the robot stops in
      front of is sprayed when it moves on); merging and lengthening extend pulses, never create them.
    * **Done**: a plant's pass ends when its disc (with the margin) is wholly behind every footprint in
      the direction driven; a stop pauses the pass, it does not end it.
    * **Memory**: every plant the tracker reported is remembered at its newest field position, so a pulse
      in progress completes after the plant left the camera view; plants farther than ``memory_m`` from the
      robot are forgotten (a claimed plant forgotten before any spray reached it is ``released``).

Every-detection baseline
    ``treat_once=False`` turns the once-rules off: ``is_treated`` is not asked, a finished plant is planned
    again at its next pass, there are no stop patches. Fed a tracker's ids (or ids new in every frame), it
    sprays every detection on every pass like a detection-only sprayer with dead reckoning: paper 000's
    motivation, to compare with :mod:`rowsight.eval.spray`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from rowsight.act.registry import PLANNERS
from rowsight.act.spray.boom import Boom
from rowsight.act.spray.motion import MotionEstimate, PoseSample, PredictedPoses, disc_hits, fit_motion, predict
from rowsight.act.spray.pulses import pulse_plant, pulses
from rowsight.core.errors import InputError
from rowsight.core.rig import DEFAULT_FRAME_RATE_HZ
from rowsight.core.tracks import Tracks
from rowsight.core.transforms import Pose2D

Mask = NDArray[np.bool_]
_STATE_VERSION = 1
_DEFAULT_FRAME_DT_S = 1.0 / DEFAULT_FRAME_RATE_HZ


@dataclass(frozen=True)
class ValveCommand:
    """One valve state change.

    Attributes:
        t_s: When the spray starts (``"open"``) or stops (``"close"``) **on the ground**, seconds.
        command_t_s: When to send the command: ``t_s`` minus the valve latency, seconds.
        nozzle: Nozzle index (:attr:`Nozzle.index`).
        plant_id: The plant the pulse opens for (``"open"``) or last covers (``"close"``); -1 for none.
        action: ``"open"`` or ``"close"``.
    """

    t_s: float
    command_t_s: float
    nozzle: int
    plant_id: int
    action: Literal["open", "close"]

    @property
    def open(self) -> bool:
        """``True`` for an open command."""
        return self.action == "open"


@dataclass(frozen=True)
class PlanStep:
    """What the planner decided at one frame.

    Attributes:
        t_s: The frame's time, seconds.
        kind: Treatment kind for the ledger (``SprayPlanner.kind``).
        claims: Plant ids to claim in the ledger now, before any valve command of this step is sent.
        events: Valve state changes whose command time falls before the next frame, sorted by command
            time (then nozzle).
        completed: Plant ids whose pass ended this frame (treated).
        interrupted: Plant ids whose pass began but was cut short (reversal, :meth:`SprayPlanner.abort`):
            partly treated, never sprayed again.
        released: Plant ids claimed earlier but forgotten before any spray reached them.
        speed_mps: Estimated signed ground speed along robot x, m/s (negative when reversing).
        yaw_rate_rad_s: Estimated heading rate, rad/s (positive turning left).
        moving: The robot counts as moving (valves may open); see the stopping rule.
    """

    t_s: float
    kind: str
    claims: tuple[int, ...]
    events: tuple[ValveCommand, ...]
    completed: tuple[int, ...] = ()
    interrupted: tuple[int, ...] = ()
    released: tuple[int, ...] = ()
    speed_mps: float = 0.0
    yaw_rate_rad_s: float = 0.0
    moving: bool = False


@dataclass(frozen=True)
class SprayPlannerConfig:
    """Settings of :class:`SprayPlanner` (mirrors its constructor, less ``boom``)."""

    kind: str = "spray"
    margin_m: float = 0.01
    min_overlap_m: float = 0.005
    lookahead_s: float = 1.0
    resolution_s: float = 0.002
    min_speed_mps: float = 0.05
    restart_distance_m: float = 0.01
    speed_window_s: float = 0.25
    accel_horizon_s: float = 0.2
    resume_gap_m: float = 0.001
    default_radius_m: float = 0.05
    memory_m: float = 10.0
    treat_once: bool = True


@dataclass
class _Plant:
    x: float
    y: float
    r: float
    status: str = "new"  # new → claimed → started → done
    t_first: float | None = None  # ground time the spray first reaches its (inflated) disc


@dataclass
class _Valve:
    open: bool = False
    t_open: float = -math.inf  # ground time of the last open
    t_close: float = -math.inf  # ground time of the last close


@dataclass
class _Zone:
    """A footprint a valve had when it closed over a plant (field frame), kept until the robot moves on."""

    nozzle: int
    t_s: float
    x: float
    y: float
    final: bool = False  # refitted from poses on both sides of t_s


class SprayPlanner:
    """Plans valve pulses that spray each plant's disc once (the rules are in the module docs).

    Args:
        boom: Nozzle geometry and valve timing.
        kind: Treatment kind the app records in the ledger (reported in every :class:`PlanStep`).
        margin_m: Added to every plant radius when planning, metres. Raising it tolerates more position
            error (more coverage) at the cost of chemical and of bridging more gaps between plants.
        min_overlap_m: A valve opens only for a pulse predicted to reach this far into a plant's disc
            (the margin does not count). Raising it avoids pulses that pose error makes miss (a plant
            poking that little into a neighbouring nozzle's strip), leaving such slivers dry.
        lookahead_s: Prediction horizon, seconds (at least the latency + min pulse + 0.1 s). Longer sees
            merges and stop patches earlier and costs compute.
        resolution_s: Time grid step, seconds: ground times are exact to this; smaller costs compute.
        min_speed_mps: Below this ground speed the robot counts as stopped and every valve closes.
        restart_distance_m: After a stop the robot counts as moving again (either way) only once it is this
            far from where it stopped. Raising it keeps pose noise at standstill from opening valves or
            ending the passes of plants under the boom; it delays spraying after a restart.
        speed_window_s: Poses of this recent stretch are fitted for the speed estimate. Longer smooths pose
            noise but follows changes of acceleration later.
        accel_horizon_s: The fitted forward acceleration is extrapolated this far ahead, then the speed is
            held (0: constant velocity). It removes the lag of valve timing when starting and braking.
        resume_gap_m: After a stop over a plant, the valve reopens with its trailing edge this far past
            the patch it sprayed before. Raising it avoids spraying a strip twice when the pose is noisy,
            leaving a strip of that width dry instead.
        default_radius_m: Plant radius when the tracks carry no ``data["radius_m"]``, metres.
        memory_m: Plants farther than this from the robot are forgotten, metres.
        treat_once: ``False`` gives the every-detection baseline (no ledger, re-spray on every pass).
    """

    def __init__(
        self,
        boom: Boom,
        kind: str = "spray",
        margin_m: float = 0.01,
        min_overlap_m: float = 0.005,
        lookahead_s: float = 1.0,
        resolution_s: float = 0.002,
        min_speed_mps: float = 0.05,
        restart_distance_m: float = 0.01,
        speed_window_s: float = 0.25,
        accel_horizon_s: float = 0.2,
        resume_gap_m: float = 0.001,
        default_radius_m: float = 0.05,
        memory_m: float = 10.0,
        treat_once: bool = True,
    ) -> None:
        if not isinstance(boom, Boom):
            raise InputError(None, "a Boom", type(boom).__name__)
        need_s = max(boom.valve_open_latency_s, boom.valve_close_latency_s) + boom.min_pulse_s + 0.1
        values = {"margin_m": margin_m, "min_overlap_m": min_overlap_m, "lookahead_s": lookahead_s,
                  "resolution_s": resolution_s, "min_speed_mps": min_speed_mps,
                  "restart_distance_m": restart_distance_m, "speed_window_s": speed_window_s,
                  "accel_horizon_s": accel_horizon_s, "resume_gap_m": resume_gap_m,
                  "default_radius_m": default_radius_m, "memory_m": memory_m}
        rules = {"lookahead_s": (lookahead_s >= need_s, f">= {need_s:g} (latency + min pulse + 0.1 s)"),
                 "resolution_s": (0 < resolution_s <= 0.02, "in (0, 0.02]"),
                 "min_speed_mps": (min_speed_mps > 0, "> 0"), "default_radius_m": (default_radius_m > 0, "> 0"),
                 "memory_m": (memory_m > 0, "> 0")}
        for name, value in values.items():
            ok, what = rules.get(name, (value >= 0, ">= 0"))
            if not (math.isfinite(value) and ok):
                raise InputError(None, f"SprayPlanner {name} {what}", repr(value))
        self.boom = boom
        self.kind = kind
        self.config = SprayPlannerConfig(kind=kind, treat_once=bool(treat_once),
                                         **{k: float(v) for k, v in values.items()})
        self._geometry = boom.geometry()
        ext = boom.extent_robot_m()
        self._reach_m = math.hypot(max(abs(ext[0]), abs(ext[1])), max(abs(ext[2]), abs(ext[3])))
        self._boom_x_m = (ext[0], ext[1])  # the footprints' rear and front edges along robot x
        self._reset()

    def _reset(self) -> None:
        self._hist: list[PoseSample] = []
        self._plants: dict[int, _Plant] = {}
        self._valves = [_Valve() for _ in self.boom.nozzles]
        self._zones: list[_Zone] = []
        self._direction = 0  # last direction driven: +1 forward, -1 backward, 0 not yet
        self._moving = False
        self._stop_xy: tuple[float, float, float] | None = None  # pose where the robot stopped
        self._frame_dt = _DEFAULT_FRAME_DT_S

    # ------------------------------------------------------------------------------------------ public
    def step(
        self,
        t_s: float,
        T_field_robot: Pose2D,
        tracks: Tracks,
        is_treated: Callable[[int], bool],
        speed_mps: float | None = None,
    ) -> PlanStep:
        """Plan one frame.

        Args:
            t_s: Frame time, seconds; must increase from call to call.
            T_field_robot: Robot pose in the field at *t_s* (metres, radians).
            tracks: Plants reported this frame; uses ``ids``, ``xy_field_m`` (rows with NaN are skipped) and
                ``data["radius_m"]`` when present (metres). Not modified.
            is_treated: Ledger query for plants the planner has not treated itself; asked only for plants
                near the boom.
            speed_mps: Signed ground speed from odometry, m/s; ``None`` estimates it from the poses.

        Returns:
            The claims, the valve events due before the next frame and the plants finished this frame.

        Raises:
            InputError: *t_s* not finite or not after the previous frame's.
        """
        t_s = float(t_s)
        if not math.isfinite(t_s) or (self._hist and t_s <= self._hist[-1][0]):
            last = self._hist[-1][0] if self._hist else None
            raise InputError(None, f"a finite t_s after the previous frame's ({last})", repr(t_s))
        cfg = self.config
        self._hist.append((t_s, T_field_robot.x_m, T_field_robot.y_m, T_field_robot.yaw_rad))
        keep = max(1.0, 3.0 * cfg.speed_window_s)
        while len(self._hist) > 2 and self._hist[0][0] < t_s - keep:
            self._hist.pop(0)
        if len(self._hist) >= 2:
            self._frame_dt = float(np.median(np.diff([h[0] for h in self._hist[-11:]])))
        m = fit_motion(self._hist, t_s, cfg.speed_window_s, speed_mps)
        self._remember(tracks)
        interrupted = self._update_motion_state(t_s, m)
        self._refine_zones(t_s)

        grid = predict(m, t_s, cfg.lookahead_s, cfg.resolution_s, cfg.accel_horizon_s)
        want_ids, forbid_ids = self._classify(self._candidates(m), is_treated)
        W = self._hits(grid, want_ids, cfg.margin_m)  # (P, N, K)
        core = self._hits(grid, want_ids, -cfg.min_overlap_m).any(axis=0)  # (N, K)
        forbid = self._hits(grid, forbid_ids, 0.0).any(axis=0) | self._zone_mask(grid)
        want = W.any(axis=0)
        under = want.copy()  # a planned disc is under the footprint (before the speed rules)
        if not self._moving:
            forbid[:] = True
        else:  # no spraying where the robot is predicted to come to rest, and a pulse must reach a disc
            want &= (np.abs(grid.v) >= cfg.min_speed_mps)[None, :]  # well before (stops come early):
            v_core = grid.v  # while braking, judged as if braking twice as hard
            if m.ax_mps2 * m.vx_mps < 0:
                v_core = m.vx_mps + 2.0 * m.ax_mps2 * (grid.t - t_s)
            core &= (v_core * m.vx_mps > 0)[None, :] & (np.abs(v_core) >= 2.0 * cfg.min_speed_mps)[None, :]

        t_next = t_s + self._frame_dt
        events: list[ValveCommand] = []
        stretches: list[list[tuple[float, float]]] = []
        for j in range(len(self.boom)):
            ev, st = self._plan_valve(j, grid, want[j], forbid[j], core[j], under[j], W[:, j], want_ids,
                                      t_s, t_next)
            events += ev
            stretches.append(st)
        claims = self._claim_and_start(grid, W, want_ids, stretches, t_next)
        completed = self._finish(t_s, m)
        released = self._forget(m)
        events.sort(key=lambda e: (e.command_t_s, e.nozzle))
        return PlanStep(t_s, self.kind, tuple(claims), tuple(events), tuple(completed),
                        tuple(sorted(interrupted)), tuple(released), m.vx_mps, m.yaw_rate_rad_s, self._moving)

    def abort(self, t_s: float) -> tuple[int, ...]:
        """Stop treating: every valve counts as closed at *t_s* (e.g. the driver faulted and closed them).

        Plants whose pass had begun become done (partly treated); claimed plants not yet sprayed become
        unclaimed. Returns both groups' ids, sorted, for the app to record (e.g. as ``failed``).
        """
        ids = []
        for pid, p in self._plants.items():
            if p.status == "started":
                p.status = "done"
                ids.append(pid)
            elif p.status == "claimed":
                p.status, p.t_first = "new", None
                ids.append(pid)
        for v in self._valves:
            if v.open:
                v.open, v.t_close = False, float(t_s)
        self._zones.clear()
        return tuple(sorted(ids))

    def valve_open(self, nozzle: int) -> bool:
        """Whether the planner's last command for *nozzle* was an open."""
        return self._valves[self.boom.indices.index(nozzle)].open

    # ----------------------------------------------------------------------------------------- state
    def _remember(self, tracks: Tracks) -> None:
        n = len(tracks)
        if n == 0:
            return
        radius = tracks.data.get("radius_m")
        r = np.full(n, self.config.default_radius_m) if radius is None else np.asarray(radius, float)
        for i in range(n):
            x, y = float(tracks.xy_field_m[i, 0]), float(tracks.xy_field_m[i, 1])
            if not (math.isfinite(x) and math.isfinite(y)):
                continue
            ri = float(r[i]) if math.isfinite(r[i]) and r[i] > 0 else self.config.default_radius_m
            p = self._plants.get(int(tracks.ids[i]))
            if p is None:
                self._plants[int(tracks.ids[i])] = _Plant(x, y, ri)
            else:
                p.x, p.y, p.r = x, y, ri

    def _update_motion_state(self, t_s: float, m: MotionEstimate) -> list[int]:
        """Stopped/moving and the direction (stopping rule); returns plants interrupted by a reversal."""
        cfg = self.config
        fast = abs(m.vx_mps) >= cfg.min_speed_mps
        d = 1 if m.vx_mps > 0 else -1
        if self._stop_xy is None:
            self._stop_xy = (m.x_m, m.y_m, m.yaw_rad)
        if self._moving:
            if not fast or d != self._direction:
                self._moving, self._stop_xy = False, (m.x_m, m.y_m, m.yaw_rad)
            return []
        sx, sy, sth = self._stop_xy
        away = (m.x_m - sx) * math.cos(sth) + (m.y_m - sy) * math.sin(sth)
        if not (fast and d * away >= cfg.restart_distance_m):
            return []
        out = self._reverse(t_s) if self._direction not in (0, d) else []
        self._direction, self._moving = d, True
        return out

    def _reverse(self, t_s: float) -> list[int]:
        """The robot restarted the other way: finish plants whose pass began, forget stop patches."""
        out = []
        for pid, p in self._plants.items():
            if p.status != "started":
                continue
            if p.t_first is not None and p.t_first <= t_s:
                p.status = "done" if self.config.treat_once else "new"
                out.append(pid)
            else:
                p.status = "claimed"
            if p.status != "done":
                p.t_first = None
        self._zones.clear()
        return out

    def _refine_zones(self, t_s: float) -> None:
        """Refit each stop patch from the poses on both sides of its close time, once they exist (a short
        window: the robot is braking to a stop there, which a long quadratic fit would smear)."""
        w = min(self.config.speed_window_s, 2.5 * self._frame_dt)
        for z in self._zones:
            if z.final or t_s < z.t_s:
                continue
            m = fit_motion(self._hist, z.t_s, w)
            z.x, z.y = self._footprint_centre(self.boom.indices.index(z.nozzle), m.x_m, m.y_m, m.yaw_rad)
            z.final = t_s >= z.t_s + w

    def _footprint_centre(self, j: int, x: float, y: float, yaw: float) -> tuple[float, float]:
        c, s = math.cos(yaw), math.sin(yaw)
        nx, ny = self._geometry[j, 0], self._geometry[j, 1]
        return float(x + c * nx - s * ny), float(y + s * nx + c * ny)

    # ------------------------------------------------------------------------------------- prediction
    def _candidates(self, m: MotionEstimate) -> list[int]:
        reach = self._reach_m + abs(m.vx_mps) * self.config.lookahead_s + self.config.margin_m + 0.1
        return [pid for pid, p in self._plants.items() if math.hypot(p.x - m.x_m, p.y - m.y_m) <= reach + p.r]

    def _classify(self, cand: list[int], is_treated: Callable[[int], bool]) -> tuple[list[int], list[int]]:
        """Split the candidates into plants to spray and plants no footprint may cover."""
        want, forbid = [], []
        for pid in cand:
            p = self._plants[pid]
            if p.status in ("claimed", "started"):
                want.append(pid)
            elif p.status == "done":
                (forbid if self.config.treat_once else want).append(pid)
            elif self.config.treat_once and bool(is_treated(pid)):
                forbid.append(pid)
            else:
                want.append(pid)
        return want, forbid

    def _hits(self, grid: PredictedPoses, ids: list[int], grow_m: float) -> Mask:
        """``(P, N, K)``: plant discs (radius + *grow_m*) meet the footprints on the grid."""
        xy = np.array([[self._plants[i].x, self._plants[i].y] for i in ids]).reshape(-1, 2)
        r = np.array([self._plants[i].r for i in ids]) + grow_m
        return disc_hits(grid, xy, r, self._geometry)

    def _zone_mask(self, grid: PredictedPoses) -> Mask:
        """``(N, K)``: a footprint still overlaps its stop patch (plus ``resume_gap_m``)."""
        out = np.zeros((len(self.boom), len(grid)), dtype=bool)
        keep = []
        for z in self._zones:
            j = self.boom.indices.index(z.nozzle)
            length, width = self._geometry[j, 2], self._geometry[j, 3]
            rx, ry = grid.to_robot(np.array([[z.x, z.y]]))
            dx, dy = np.abs(rx[0] - self._geometry[j, 0]), np.abs(ry[0] - self._geometry[j, 1])
            out[j] |= (dx < length + self.config.resume_gap_m) & (dy < 0.5 * width)
            if dx[0] <= 2.0 * length + 0.05:  # forget patches the footprint has left behind
                keep.append(z)
        self._zones = keep
        return out

    # ----------------------------------------------------------------------------------------- valves
    def _plan_valve(
        self, j: int, grid: PredictedPoses, want: Mask, forbid: Mask, core: Mask, under: Mask, W: Mask,
        ids: list[int], t_s: float, t_next: float,
    ) -> tuple[list[ValveCommand], list[tuple[float, float]]]:
        """Events of valve *j* due before *t_next*, and its committed open stretches (ground times)."""
        b, v, res = self.boom, self._valves[j], self.config.resolution_s
        lo, lc = b.valve_open_latency_s, b.valve_close_latency_s
        allowed = want & ~forbid
        if v.open:  # it stays open at least until it can close
            allowed[grid.t < max(t_s + lc, v.t_open + b.min_pulse_s) - 1e-12] = True
            first = 0
        else:  # it cannot open before it can
            first = grid.index(max(t_s + lo, v.t_close + b.min_gap_s))
            allowed[:first] = False
        runs = pulses(allowed, forbid, core, first, v.open, math.ceil(b.min_gap_s / res - 1e-9),
                       math.ceil(b.min_pulse_s / res - 1e-9))

        events: list[ValveCommand] = []
        stretches: list[tuple[float, float]] = []
        is_open, t_open, t_close = v.open, v.t_open, v.t_close
        nozzle, k = b.nozzles[j].index, len(grid)
        for a, e in runs:
            t_e = float(t_s + e * res) if e < k else math.inf
            if not is_open:
                t_o = max(float(grid.t[a]), t_s + lo, t_close + b.min_gap_s)
                if t_o >= t_e:
                    continue
                if t_o - lo >= t_next:
                    break
                events.append(ValveCommand(t_o, t_o - lo, nozzle, pulse_plant(W, ids, a, e, True), "open"))
                is_open, t_open = True, t_o
            tc = max(t_e, t_open + b.min_pulse_s, t_s + lc)
            stretches.append((t_open, tc))
            if not math.isfinite(tc) or tc - lc >= t_next:
                break
            events.append(ValveCommand(tc, tc - lc, nozzle, pulse_plant(W, ids, a, e, False), "close"))
            is_open, t_close = False, tc
            if self.config.treat_once and under[grid.index(tc)]:  # cut short over a plant: keep the patch
                self._add_zone(j, grid, tc)
        v.open, v.t_open, v.t_close = is_open, t_open, t_close
        return events, stretches

    def _add_zone(self, j: int, grid: PredictedPoses, t_close: float) -> None:
        i = grid.index(t_close)
        x, y = self._footprint_centre(j, float(grid.x[i]), float(grid.y[i]), float(grid.yaw[i]))
        nozzle = self.boom.nozzles[j].index
        self._zones = [z for z in self._zones if z.nozzle != nozzle or math.hypot(z.x - x, z.y - y) > 1e-3]
        self._zones.append(_Zone(nozzle, t_close, x, y))

    # ----------------------------------------------------------------------------------- bookkeeping
    def _claim_and_start(self, grid: PredictedPoses, W: Mask, ids: list[int],
                         stretches: list[list[tuple[float, float]]], t_next: float) -> list[int]:
        """Claim the plants a committed open stretch reaches; mark those it reaches before the next frame."""
        claims = []
        for p_i, pid in enumerate(ids):
            first = math.inf
            for j, st in enumerate(stretches):
                if not st or not W[p_i, j].any():
                    continue
                t_hit = grid.t[W[p_i, j]]
                for t0, t1 in st:
                    inside = t_hit[(t_hit >= t0 - 1e-12) & (t_hit < t1)]
                    if len(inside):
                        first = min(first, float(inside[0]))
            if not math.isfinite(first):
                continue
            p = self._plants[pid]
            if p.status in ("new", "done"):  # "done" only without treat_once
                p.status, p.t_first = "claimed", None
                claims.append(pid)
            if p.status == "claimed" and first < t_next:
                p.status, p.t_first = "started", first
        return claims

    def _finish(self, t_s: float, m: MotionEstimate) -> list[int]:
        """Plants whose pass began and whose disc is now wholly past the boom (in the direction driven)
        are done. While stopped nothing finishes: the pass goes on when the robot does."""
        if not self._moving:
            return []
        x0, x1 = self._boom_x_m
        c, s = math.cos(m.yaw_rad), math.sin(m.yaw_rad)
        grow = self.config.margin_m
        done = []
        for pid, p in self._plants.items():
            if p.status != "started" or p.t_first is None or p.t_first > t_s:
                continue
            rx = c * (p.x - m.x_m) + s * (p.y - m.y_m)
            if (rx + p.r + grow < x0) if self._direction > 0 else (rx - p.r - grow > x1):
                if self.config.treat_once:
                    p.status = "done"
                else:
                    p.status, p.t_first = "new", None
                done.append(pid)
        return sorted(done)

    def _forget(self, m: MotionEstimate) -> list[int]:
        released = []
        far = [pid for pid, p in self._plants.items()
               if p.status != "started" and math.hypot(p.x - m.x_m, p.y - m.y_m) > self.config.memory_m + p.r]
        for pid in far:
            if self._plants[pid].status == "claimed":
                released.append(pid)
            del self._plants[pid]
        return sorted(released)

    # --------------------------------------------------------------------------------------- snapshot
    def state_dict(self) -> dict[str, Any]:
        """The planner's state as JSON-serialisable data (no NaN or infinity)."""

        def num(v: float) -> float | None:
            return v if math.isfinite(v) else None

        return {
            "version": _STATE_VERSION,
            "nozzles": list(self.boom.indices),
            "history": [list(h) for h in self._hist],
            "frame_dt_s": self._frame_dt,
            "direction": self._direction,
            "moving": self._moving,
            "stop_pose": None if self._stop_xy is None else list(self._stop_xy),
            "plants": [[pid, p.x, p.y, p.r, p.status, p.t_first] for pid, p in self._plants.items()],
            "valves": [[v.open, num(v.t_open), num(v.t_close)] for v in self._valves],
            "zones": [[z.nozzle, z.t_s, z.x, z.y, z.final] for z in self._zones],
        }

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        """Restore a :meth:`state_dict` (e.g. after a crash) so the run continues identically.

        Raises:
            InputError: A state of another version or for a boom with other nozzles.
        """
        if not isinstance(state, Mapping) or state.get("version") != _STATE_VERSION:
            got = state.get("version") if isinstance(state, Mapping) else type(state).__name__
            raise InputError(None, f"a SprayPlanner state of version {_STATE_VERSION}", repr(got))
        if list(state.get("nozzles", [])) != list(self.boom.indices):
            raise InputError(None, f"a SprayPlanner state for nozzles {list(self.boom.indices)}",
                             repr(state.get("nozzles")))

        def num(v: float | None) -> float:
            return -math.inf if v is None else float(v)

        self._reset()
        self._hist = [(float(a), float(b), float(c), float(d)) for a, b, c, d in state["history"]]
        self._frame_dt = float(state["frame_dt_s"])
        self._direction = int(state["direction"])
        self._moving = bool(state["moving"])
        sp = state["stop_pose"]
        self._stop_xy = None if sp is None else (float(sp[0]), float(sp[1]), float(sp[2]))
        self._plants = {int(pid): _Plant(float(x), float(y), float(r), str(st), None if tf is None else float(tf))
                        for pid, x, y, r, st, tf in state["plants"]}
        self._valves = [_Valve(bool(o), num(a), num(c)) for o, a, c in state["valves"]]
        self._zones = [_Zone(int(n), float(t), float(x), float(y), bool(f)) for n, t, x, y, f in state["zones"]]


PLANNERS.register("spray", config=SprayPlannerConfig)(SprayPlanner)
