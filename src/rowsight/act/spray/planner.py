"""Spray-once actuation planner: turns tracked plants and the robot pose into valve commands.

Each frame :meth:`SprayPlanner.step` gets the robot pose ``T_field_robot``, the tracker's plants (field
positions and radii) and a callable that says whether a plant is already treated (the ledger's answer;
the planner never decides that for a plant it did not treat itself). It returns the plants it is about to
treat (``claims``: the app claims them in the ledger before sending any valve command) and the valve state
changes due before the next frame.

Motion model and geometry
    Ground speed ``vx`` (signed: negative when reversing), lateral speed ``vy`` and heading rate ``ω`` come
    from a least-squares fit to the poses of the last ``speed_window_s`` (or ``vx`` from odometry). The
    future is predicted at constant twist on a time grid of ``resolution_s`` over ``lookahead_s``. A plant is
    a disc (field position, radius + ``margin_m``); a nozzle's footprint is a robot-frame rectangle
    (:mod:`rowsight.act.spray.boom`). A nozzle *wants* to be open while the footprint intersects the disc:
    it opens when the footprint's leading edge reaches the disc's near edge and closes when its trailing
    edge passes the far edge, so every point of the disc stays under the spray for ``length / speed``
    seconds. Commands go out ``valve_open_latency_s`` / ``valve_close_latency_s`` before the ground times.
    Everything is re-planned every frame from the newest estimate (speed changes, corrected positions): an
    open valve closes at the newest predicted exit time.

Rules
    * **Once**: a plant is planned when it is untreated (``is_treated(id)`` is false) or already the
      planner's own. Once its pass is finished it is *done* and never sprayed again, whichever way the
      robot drives; the footprint is not allowed over the disc of a done or ledger-treated plant (a valve
      over such a plant is closed or kept closed even if a neighbour loses coverage: no double spray beats
      full coverage).
    * **Stopping**: while ``|vx| < min_speed_mps`` every valve closes (as soon as the close latency
      allows) rather than spraying in place. The footprint each valve had when it closed is remembered; on
      resuming in the same direction the valve reopens only when its footprint has moved off that patch
      (its trailing edge ``resume_gap_m`` past the patch's leading edge), so the part of a plant sprayed before the stop is not sprayed
      again and the rest is.
    * **Reversal**: when the sign of ``vx`` changes, plants whose pass had begun are finished as they are
      (reported in ``interrupted``: driving back would take the footprint over their sprayed part first),
      the stop patches are dropped, and plants not yet sprayed are planned for the new direction (the
      planner uses the signed speed; a treated plant passing under the boom again is not sprayed).
    * **Valve limits**: gaps shorter than ``min_gap_s`` between two pulses of one valve are bridged (the
      pulses merge) unless a done plant lies in the gap; pulses shorter than ``min_pulse_s`` are lengthened
      (end first, else start), or dropped when that would cross a done plant.
    * **No bare soil**: a valve opens only for a pulse that intersects a planned plant's disc under the
      motion model (merging and lengthening extend pulses, never create them).
    * **Memory**: every plant the tracker reported is remembered by its newest field position, so a pulse
      in progress completes after the plant left the camera view; plants farther than ``memory_m`` from the
      robot are forgotten (a claimed plant forgotten before it was sprayed is reported in ``released``).

Every-detection baseline
    ``treat_once=False`` turns the rules above off: ``is_treated`` is not asked, a finished plant is planned
    again at its next pass, there is no stop patch. Fed tracks whose ids are new in every frame (or a
    tracker's ids), it sprays every detection on every pass, like a detection-only sprayer with dead
    reckoning: paper 000's motivation, for comparison in :mod:`rowsight.eval.spray`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from rowsight.act.spray.boom import Boom
from rowsight.core.errors import InputError
from rowsight.core.tracks import Tracks
from rowsight.core.transforms import Pose2D

F64 = NDArray[np.float64]
_STATE_VERSION = 1
_DEFAULT_FRAME_DT_S = 1.0 / 30.0


@dataclass(frozen=True)
class ValveCommand:
    """One valve state change.

    Attributes:
        t_s: When the spray starts (``"open"``) or stops (``"close"``) **on the ground**, seconds.
        command_t_s: When to send the command: ``t_s`` minus the valve latency, seconds.
        nozzle: Nozzle index (:attr:`Nozzle.index`).
        plant_id: The plant the pulse opens for (``"open"``) or last covers (``"close"``); -1 when none.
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
        t_s: The frame's time stamp, seconds.
        kind: Treatment kind for the ledger (``SprayPlanner.kind``).
        claims: Plant ids to claim in the ledger now, before any valve command of this step is sent.
        events: Valve state changes whose command time falls before the next frame, sorted by command
            time (then nozzle).
        completed: Plant ids whose pass finished this frame (treated).
        interrupted: Plant ids whose pass began but was cut short (reversal, :meth:`SprayPlanner.abort`);
            partly treated, never sprayed again.
        released: Plant ids claimed earlier but forgotten before any spray reached them.
        speed_mps: Estimated signed ground speed along robot x, m/s (negative when reversing).
        yaw_rate_rad_s: Estimated heading rate, rad/s (positive turning left).
        moving: ``|speed_mps| >= min_speed_mps`` (valves may open).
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
    lookahead_s: float = 1.0
    resolution_s: float = 0.002
    min_speed_mps: float = 0.05
    speed_window_s: float = 0.15
    accel_horizon_s: float = 0.2
    resume_gap_m: float = 0.001
    reverse_confirm_m: float = 0.01
    default_radius_m: float = 0.05
    memory_m: float = 10.0
    treat_once: bool = True


@dataclass
class _Plant:
    x: float
    y: float
    r: float
    status: str = "new"  # new → claimed → started → done
    t_first: float | None = None  # ground time the spray first reaches it


@dataclass
class _Valve:
    open: bool = False
    t_open: float = -math.inf  # ground time of the last open
    t_close: float = -math.inf  # ground time of the last close


@dataclass
class _Zone:
    nozzle: int
    t_s: float  # ground time of the stop close
    x: float  # footprint centre in the field, metres
    y: float
    final: bool = False  # position refined from the recorded poses


@dataclass
class _Grid:
    """Predicted robot poses at the grid times (all ``(K,)``)."""

    t: F64
    x: F64
    y: F64
    yaw: F64
    v: F64  # predicted forward speed, m/s
    cos: F64 = field(init=False)
    sin: F64 = field(init=False)

    def __post_init__(self) -> None:
        self.cos, self.sin = np.cos(self.yaw), np.sin(self.yaw)

    def to_robot(self, xy: F64) -> tuple[F64, F64]:
        """Field points ``(P, 2)`` in the robot frame at every grid time: two ``(P, K)`` arrays."""
        dx = xy[:, 0:1] - self.x[None, :]
        dy = xy[:, 1:2] - self.y[None, :]
        return self.cos * dx + self.sin * dy, -self.sin * dx + self.cos * dy


class SprayPlanner:
    """Plans valve pulses that spray each plant's disc once (rules in the module docs).

    Args:
        boom: Nozzle geometry and valve timing.
        kind: Treatment kind the app records in the ledger (reported in every :class:`PlanStep`).
        margin_m: Added to every plant radius when planning, metres. Raising it tolerates more position
            error (more coverage) at the cost of chemical and of bridging more gaps between plants.
        lookahead_s: Prediction horizon, seconds (> latencies + a frame). Longer sees merges and stop
            patches earlier; costs compute.
        resolution_s: Time grid step, seconds. Ground times are exact to this; smaller costs compute.
        min_speed_mps: Below this ground speed the robot counts as stopped and every valve closes.
        speed_window_s: Poses of this recent stretch are fitted (quadratic in time) for the speed and
            acceleration estimate. Longer smooths pose noise but follows changes of acceleration later.
        accel_horizon_s: The estimated forward acceleration is extrapolated this far ahead, then the speed
            is held; 0 gives a constant-velocity model. It removes the lag of valve timing when starting
            and braking (the seam after a stop).
        resume_gap_m: After a stop, a valve reopens this far past the patch it sprayed before stopping.
            Raising it avoids spraying a strip twice when the pose is noisy, leaving a strip of that width
            unsprayed instead.
        reverse_confirm_m: A change of direction counts only once the robot has driven this far back from
            the farthest point it reached; until then it counts as stopped (valves closed). Raising it
            makes pose noise at standstill less likely to end the passes of plants under the boom.
        default_radius_m: Plant radius when the tracks carry no ``data["radius_m"]``, metres.
        memory_m: Plants farther than this from the robot are forgotten, metres.
        treat_once: ``False`` gives the every-detection baseline (no ledger, re-spray every pass).
    """

    def __init__(
        self,
        boom: Boom,
        kind: str = "spray",
        margin_m: float = 0.01,
        lookahead_s: float = 1.0,
        resolution_s: float = 0.002,
        min_speed_mps: float = 0.05,
        speed_window_s: float = 0.15,
        accel_horizon_s: float = 0.2,
        resume_gap_m: float = 0.001,
        reverse_confirm_m: float = 0.01,
        default_radius_m: float = 0.05,
        memory_m: float = 10.0,
        treat_once: bool = True,
    ) -> None:
        if not isinstance(boom, Boom):
            raise InputError(None, "a Boom", type(boom).__name__)
        lat = max(boom.valve_open_latency_s, boom.valve_close_latency_s)
        checks = (
            ("margin_m", margin_m >= 0, ">= 0"),
            ("resolution_s", 0 < resolution_s <= 0.02, "in (0, 0.02]"),
            ("lookahead_s", lookahead_s >= lat + 0.1 + boom.min_pulse_s, f">= {lat + 0.1 + boom.min_pulse_s:g}"
             " (latency + min pulse + 0.1 s)"),
            ("min_speed_mps", min_speed_mps > 0, "> 0"),
            ("speed_window_s", speed_window_s >= 0, ">= 0"),
            ("accel_horizon_s", accel_horizon_s >= 0, ">= 0"),
            ("resume_gap_m", resume_gap_m >= 0, ">= 0"),
            ("reverse_confirm_m", reverse_confirm_m >= 0, ">= 0"),
            ("default_radius_m", default_radius_m > 0, "> 0"),
            ("memory_m", memory_m > 0, "> 0"),
        )
        values = {"margin_m": margin_m, "resolution_s": resolution_s, "lookahead_s": lookahead_s,
                  "min_speed_mps": min_speed_mps, "speed_window_s": speed_window_s, "accel_horizon_s": accel_horizon_s,
                  "resume_gap_m": resume_gap_m, "reverse_confirm_m": reverse_confirm_m,
                  "default_radius_m": default_radius_m, "memory_m": memory_m}
        for name, ok, what in checks:
            if not ok:
                raise InputError(None, f"SprayPlanner {name} {what}", repr(values[name]))
        self.boom = boom
        self.config = SprayPlannerConfig(
            kind, float(margin_m), float(lookahead_s), float(resolution_s), float(min_speed_mps),
            float(speed_window_s), float(accel_horizon_s), float(resume_gap_m), float(reverse_confirm_m), float(default_radius_m),
            float(memory_m),
            bool(treat_once),
        )
        self.kind = kind
        g = boom.geometry()
        self._nx, self._ny = g[:, 0], g[:, 1]
        self._hl, self._hw = 0.5 * g[:, 2], 0.5 * g[:, 3]
        ext = boom.extent_robot_m()
        self._boom_reach_m = math.hypot(max(abs(ext[0]), abs(ext[1])), max(abs(ext[2]), abs(ext[3])))
        self._reset()

    @classmethod
    def from_config(cls, boom: Boom, config: SprayPlannerConfig) -> SprayPlanner:
        """Build from a :class:`SprayPlannerConfig`."""
        return cls(boom, **{f: getattr(config, f) for f in config.__dataclass_fields__})

    def _reset(self) -> None:
        self._hist: list[tuple[float, float, float, float]] = []
        self._plants: dict[int, _Plant] = {}
        self._valves: list[_Valve] = [_Valve() for _ in self.boom.nozzles]
        self._zones: list[_Zone] = []
        self._direction = 0
        self._apex: tuple[float, float, float] | None = None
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
            tracks: Plants reported this frame; uses ``ids``, ``xy_field_m`` (rows with NaN are skipped)
                and ``data["radius_m"]`` when present. Not modified.
            is_treated: Ledger query for plants the planner has not treated itself; asked only for plants
                that are about to pass under the boom.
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
        pose = T_field_robot
        self._hist.append((t_s, pose.x_m, pose.y_m, pose.yaw_rad))
        keep = max(1.0, 3.0 * cfg.speed_window_s)
        while len(self._hist) > 2 and self._hist[0][0] < t_s - keep:
            self._hist.pop(0)
        if len(self._hist) >= 2:
            dts = np.diff([h[0] for h in self._hist[-11:]])
            self._frame_dt = float(np.median(dts))
        vx, vy, w, ax = self._twist(speed_mps)
        self._remember(tracks)

        moving = abs(vx) >= cfg.min_speed_mps
        interrupted: list[int] = []
        d = 1 if vx > 0 else -1
        if self._direction == 0 or self._apex is None:
            if moving:
                self._direction, self._apex = d, (pose.x_m, pose.y_m, pose.yaw_rad)
        else:
            px, py, pth = self._apex
            progress = self._direction * ((pose.x_m - px) * math.cos(pth) + (pose.y_m - py) * math.sin(pth))
            if progress > 0:
                self._apex = (pose.x_m, pose.y_m, pose.yaw_rad)
            if moving and d != self._direction:
                if progress < -cfg.reverse_confirm_m:
                    interrupted = self._reverse(t_s)
                    self._direction, self._apex = d, (pose.x_m, pose.y_m, pose.yaw_rad)
                else:
                    moving = False  # not yet a confirmed reversal: hold still
        self._refine_zones()

        grid = self._predict(t_s, pose, vx, vy, w, ax)
        cand = self._candidates(pose, vx)
        want_ids, forbid_ids = self._classify(cand, is_treated)
        W = self._intersections(grid, want_ids, cfg.margin_m)  # (P, N, K)
        core = self._intersections(grid, want_ids, 0.0).any(axis=0) if want_ids else None  # (N, K)
        F = self._intersections(grid, forbid_ids, 0.0)
        forbid = F.any(axis=0) if len(forbid_ids) else np.zeros((len(self.boom), len(grid.t)), bool)
        forbid |= self._zone_mask(grid)
        want = W.any(axis=0) if len(want_ids) else np.zeros_like(forbid)
        under = want.copy()  # a planned disc is under the footprint (before the speed rules)
        if not moving:
            forbid[:] = True
        else:  # no spraying where the robot is predicted to come to rest (braking to a stop) ...
            want &= (np.abs(grid.v) >= cfg.min_speed_mps)[None, :]
            if core is not None:  # ... and a pulse must reach a disc well before: stops come early
                core &= (np.abs(grid.v) >= 2.0 * cfg.min_speed_mps)[None, :]

        t_next = t_s + self._frame_dt
        events: list[ValveCommand] = []
        stretches: list[list[tuple[float, float]]] = []
        for j in range(len(self.boom)):
            ev, st = self._plan_valve(j, grid, want[j], forbid[j], W[:, j] if len(want_ids) else None,
                                      None if core is None else core[j], under[j], want_ids, t_s, t_next)
            events += ev
            stretches.append(st)
        claims = self._claim_and_start(grid, W, want_ids, stretches, t_next)
        completed = self._finish(t_s, W, want_ids)
        released = self._forget(pose)
        events.sort(key=lambda e: (e.command_t_s, e.nozzle))
        return PlanStep(
            t_s, self.kind, tuple(claims), tuple(events), tuple(completed), tuple(sorted(interrupted)),
            tuple(released), float(vx), float(w), bool(moving),
        )

    def abort(self, t_s: float) -> tuple[int, ...]:
        """Stop treating: every valve counts as closed at *t_s* (the driver closed them).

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

    # -------------------------------------------------------------------------------------- estimation
    def _twist(self, speed_mps: float | None) -> tuple[float, float, float, float]:
        """Robot-frame velocity ``vx, vy`` (m/s), heading rate (rad/s) and forward acceleration (m/s²) now.

        Least squares over the poses of the last ``speed_window_s``: positions quadratic in time when there
        are at least four poses (velocity at the newest pose, no lag while accelerating), else linear;
        heading linear.
        """
        h = self._hist
        t_now = h[-1][0]
        if len(h) < 2:
            return (float(speed_mps) if speed_mps is not None else 0.0), 0.0, 0.0, 0.0
        sel = [e for e in h if e[0] >= t_now - self.config.speed_window_s - 1e-9]
        if len(sel) < 2:
            sel = h[-2:]
        a = np.asarray(sel)
        t = a[:, 0] - t_now
        yaw = a[-1, 3] + np.asarray([math.remainder(v - a[-1, 3], math.tau) for v in a[:, 3]])
        deg = 2 if len(a) >= 4 else 1
        V = np.vander(t, deg + 1, increasing=True)  # columns 1, t[, t²]
        cx, cy = (np.linalg.lstsq(V, col, rcond=None)[0] for col in (a[:, 1], a[:, 2]))
        tc = t - t.mean()
        w = float(np.dot(tc, yaw - yaw.mean()) / np.dot(tc, tc))
        c, s = math.cos(a[-1, 3]), math.sin(a[-1, 3])
        vx, vy = c * cx[1] + s * cy[1], -s * cx[1] + c * cy[1]
        ax = 2.0 * (c * cx[2] + s * cy[2]) if deg == 2 else 0.0
        if speed_mps is not None:
            vx = float(speed_mps)
        return float(vx), float(vy), w, float(ax)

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
            pid = int(tracks.ids[i])
            p = self._plants.get(pid)
            if p is None:
                self._plants[pid] = _Plant(x, y, ri)
            else:
                p.x, p.y, p.r = x, y, ri

    def _reverse(self, t_s: float) -> list[int]:
        """The direction changed: finish plants whose pass began, forget stop patches."""
        out = []
        for pid, p in self._plants.items():
            if p.status == "started":
                if p.t_first is not None and p.t_first <= t_s:
                    p.status = "done" if self.config.treat_once else "new"
                    out.append(pid)
                else:
                    p.status, p.t_first = "claimed", None
        self._zones.clear()
        return out

    def _refine_zones(self) -> None:
        """Move each stop patch to the recorded pose at its close time once poses bracket it."""
        if len(self._hist) < 2:
            return
        a = np.asarray(self._hist)
        for z in self._zones:
            if z.final or not a[0, 0] <= z.t_s <= a[-1, 0]:
                continue
            yaw = a[-1, 3] + np.asarray([math.remainder(v - a[-1, 3], math.tau) for v in a[:, 3]])
            x, y, th = (float(np.interp(z.t_s, a[:, 0], col)) for col in (a[:, 1], a[:, 2], yaw))
            j = self.boom.indices.index(z.nozzle)
            c, s = math.cos(th), math.sin(th)
            z.x = x + c * self._nx[j] - s * self._ny[j]
            z.y = y + s * self._nx[j] + c * self._ny[j]
            z.final = True

    # ------------------------------------------------------------------------------------- prediction
    def _predict(self, t_s: float, pose: Pose2D, vx: float, vy: float, w: float, ax: float) -> _Grid:
        """Robot poses on the time grid: constant twist, plus the forward acceleration for the first
        ``accel_horizon_s`` (never past a standstill)."""
        cfg = self.config
        k = int(round(cfg.lookahead_s / cfg.resolution_s))
        tau = np.arange(k + 1) * cfg.resolution_s
        a = w * tau
        # ∫ R(ω s) ds from 0 to τ, exact for constant twist (np.sinc(x) = sin(πx)/(πx))
        s1 = tau * np.sinc(a / math.pi)
        s2 = 0.5 * a * tau * np.sinc(a / (2.0 * math.pi)) ** 2
        bx = s1 * vx - s2 * vy
        by = s2 * vx + s1 * vy
        t_acc = cfg.accel_horizon_s
        if ax * vx < 0:
            t_acc = min(t_acc, abs(vx / ax))
        v = np.full(len(tau), vx)
        if t_acc > 0 and ax != 0:
            ta = np.minimum(tau, t_acc)
            bx = bx + ax * (0.5 * ta * ta + ta * (tau - ta))
            v = v + ax * ta
        c, s = math.cos(pose.yaw_rad), math.sin(pose.yaw_rad)
        return _Grid(t_s + tau, pose.x_m + c * bx - s * by, pose.y_m + s * bx + c * by, pose.yaw_rad + a, v)

    def _candidates(self, pose: Pose2D, vx: float) -> list[int]:
        reach = self._boom_reach_m + abs(vx) * self.config.lookahead_s + self.config.margin_m + 0.1
        out = []
        for pid, p in self._plants.items():
            if math.hypot(p.x - pose.x_m, p.y - pose.y_m) <= reach + p.r:
                out.append(pid)
        return out

    def _classify(self, cand: list[int], is_treated: Callable[[int], bool]) -> tuple[list[int], list[int]]:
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

    def _intersections(self, grid: _Grid, ids: list[int], margin: float) -> NDArray[np.bool_]:
        """``(P, N, K)``: the disc of plant *p* (radius + *margin*) meets nozzle *n*'s footprint at time *k*."""
        n, k = len(self.boom), len(grid.t)
        if not ids:
            return np.zeros((0, n, k), dtype=bool)
        xy = np.array([[self._plants[i].x, self._plants[i].y] for i in ids])
        rad = np.array([self._plants[i].r for i in ids]) + margin
        rx, ry = grid.to_robot(xy)  # (P, K)
        u = np.abs(rx[:, None, :] - self._nx[None, :, None]) - self._hl[None, :, None]
        v = np.abs(ry[:, None, :] - self._ny[None, :, None]) - self._hw[None, :, None]
        u, v = np.maximum(u, 0.0), np.maximum(v, 0.0)
        return u * u + v * v <= (rad * rad)[:, None, None]

    def _zone_mask(self, grid: _Grid) -> NDArray[np.bool_]:
        """``(N, K)``: nozzle *n*'s footprint still overlaps its stop patch (plus ``resume_gap_m``)."""
        out = np.zeros((len(self.boom), len(grid.t)), dtype=bool)
        keep = []
        for z in self._zones:
            j = self.boom.indices.index(z.nozzle)
            rx, ry = grid.to_robot(np.array([[z.x, z.y]]))
            dx, dy = np.abs(rx[0] - self._nx[j]), np.abs(ry[0] - self._ny[j])
            out[j] |= (dx < 2.0 * self._hl[j] + self.config.resume_gap_m) & (dy < self._hw[j])
            if dx[0] <= 4.0 * self._hl[j] + 0.05:  # forget patches the footprint has left behind
                keep.append(z)
        self._zones = keep
        return out

    # ----------------------------------------------------------------------------------------- valves
    def _runs(self, mask: NDArray[np.bool_]) -> list[list[int]]:
        d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
        return [[int(a), int(b)] for a, b in zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1), strict=True)]

    def _merge(self, runs: list[list[int]], forbid: NDArray[np.bool_], gap_n: int) -> list[list[int]]:
        out: list[list[int]] = []
        for r in runs:
            if out and r[0] - out[-1][1] < gap_n and not forbid[out[-1][1]:r[0]].any():
                out[-1][1] = max(out[-1][1], r[1])
            elif out and r[0] <= out[-1][1]:
                out[-1][1] = max(out[-1][1], r[1])
            else:
                out.append(list(r))
        return out

    def _plan_valve(
        self, j: int, grid: _Grid, want: NDArray[np.bool_], forbid: NDArray[np.bool_],
        W: NDArray[np.bool_] | None, core: NDArray[np.bool_] | None, under: NDArray[np.bool_],
        want_ids: list[int], t_s: float, t_next: float,
    ) -> tuple[list[ValveCommand], list[tuple[float, float]]]:
        """Events due before *t_next* for valve *j* and its committed open stretches (ground times)."""
        b, cfg, v = self.boom, self.config, self._valves[j]
        res, k = cfg.resolution_s, len(grid.t)
        lo, lc = b.valve_open_latency_s, b.valve_close_latency_s
        allowed = want & ~forbid
        if v.open:
            ec = max(t_s + lc, v.t_open + b.min_pulse_s)
            allowed[grid.t < ec - 1e-12] = True
        else:
            eo = max(t_s + lo, v.t_close + b.min_gap_s)
            allowed[grid.t < eo - 1e-12] = False
        gap_n = int(math.ceil(b.min_gap_s / res - 1e-9))
        pulse_n = int(math.ceil(b.min_pulse_s / res - 1e-9))
        runs = self._merge(self._runs(allowed), forbid, gap_n)
        # earliest sample a pulse may start at: the valve's own limits, then min_gap after the previous run
        bound = 0 if v.open else int(np.searchsorted(grid.t, eo - 1e-12))
        fixed: list[list[int]] = []
        for r in runs:
            if (v.open and r[0] == 0) or r[1] - r[0] >= pulse_n or r[1] == k:
                fixed.append(r)
            elif r[0] + pulse_n <= k and not forbid[r[1]:r[0] + pulse_n].any():
                fixed.append([r[0], r[0] + pulse_n])
            elif r[1] - pulse_n >= bound and not forbid[r[1] - pulse_n:r[0]].any():
                fixed.append([r[1] - pulse_n, r[1]])
            if fixed:
                bound = fixed[-1][1] + gap_n
        runs = self._merge(fixed, forbid, gap_n)
        # a new pulse must meet a plant's own disc, not only its margin (no pulse over bare soil)
        runs = [r for r in runs if (v.open and r[0] == 0) or (core is not None and core[r[0]:r[1]].any())]

        events: list[ValveCommand] = []
        stretches: list[tuple[float, float]] = []
        is_open, t_open, t_close = v.open, v.t_open, v.t_close
        nozzle = b.nozzles[j].index
        for a, e in runs:
            t_a = float(grid.t[a])
            t_e = float(t_s + e * res) if e < k else math.inf
            if not is_open:
                t_o = max(t_a, t_s + lo, t_close + b.min_gap_s)
                if t_o >= t_e:
                    continue
                if t_o - lo >= t_next:
                    break
                events.append(ValveCommand(t_o, t_o - lo, nozzle, self._pulse_plant(W, want_ids, a, e, True),
                                           "open"))
                is_open, t_open = True, t_o
            tc = max(t_e, t_open + b.min_pulse_s, t_s + lc)
            stretches.append((t_open, tc))
            if not math.isfinite(tc) or tc - lc >= t_next:
                break
            events.append(ValveCommand(tc, tc - lc, nozzle, self._pulse_plant(W, want_ids, a, e, False),
                                       "close"))
            is_open, t_close = False, tc
            i_close = min(int(np.searchsorted(grid.t, tc - 1e-12)), k - 1)
            if self.config.treat_once and under[i_close]:  # cut short over a plant: remember the patch
                self._add_zone(nozzle, j, grid, tc)
        if is_open and not stretches:  # an open valve always has the run starting now
            stretches.append((t_open, math.inf))
        v.open, v.t_open, v.t_close = is_open, t_open, t_close
        return events, stretches

    def _pulse_plant(self, W: NDArray[np.bool_] | None, ids: list[int], a: int, e: int, first: bool) -> int:
        if W is None or not ids:
            return -1
        seg = W[:, a:e]
        hit = seg.any(axis=1)
        if not hit.any():
            return -1
        if first:
            start = np.where(hit, np.argmax(seg, axis=1), np.iinfo(np.int64).max)
            return ids[int(np.argmin(start))]
        end = np.where(hit, seg.shape[1] - 1 - np.argmax(seg[:, ::-1], axis=1), -1)
        return ids[int(np.argmax(end))]

    def _add_zone(self, nozzle: int, j: int, grid: _Grid, t_close: float) -> None:
        i = int(np.clip(np.searchsorted(grid.t, t_close), 0, len(grid.t) - 1))
        c, s = float(grid.cos[i]), float(grid.sin[i])
        x = float(grid.x[i]) + c * self._nx[j] - s * self._ny[j]
        y = float(grid.y[i]) + s * self._nx[j] + c * self._ny[j]
        self._zones = [z for z in self._zones if z.nozzle != nozzle or math.hypot(z.x - x, z.y - y) > 1e-3]
        self._zones.append(_Zone(nozzle, t_close, x, y))

    # ----------------------------------------------------------------------------------- bookkeeping
    def _claim_and_start(
        self, grid: _Grid, W: NDArray[np.bool_], ids: list[int], stretches: list[list[tuple[float, float]]],
        t_next: float,
    ) -> list[int]:
        claims = []
        for p_i, pid in enumerate(ids):
            p = self._plants[pid]
            first = math.inf
            for j, st in enumerate(stretches):
                hits = W[p_i, j]
                if not st or not hits.any():
                    continue
                t_hit = grid.t[hits]
                for t0, t1 in st:
                    inside = t_hit[(t_hit >= t0 - 1e-12) & (t_hit < t1)]
                    if len(inside):
                        first = min(first, float(inside[0]))
            if not math.isfinite(first):
                continue
            if p.status in ("new", "done"):  # "done" only without treat_once
                p.status, p.t_first = "claimed", None
                claims.append(pid)
            if p.status == "claimed" and first < t_next:
                p.status, p.t_first = "started", first
        return claims

    def _finish(self, t_s: float, W: NDArray[np.bool_], ids: list[int]) -> list[int]:
        hit = {pid for pid, row in zip(ids, W.any(axis=(1, 2)), strict=True) if row} if len(ids) else set()
        done = []
        for pid, p in self._plants.items():
            if p.status == "started" and p.t_first is not None and p.t_first <= t_s and pid not in hit:
                p.status = "done" if self.config.treat_once else "new"
                if not self.config.treat_once:
                    p.t_first = None
                done.append(pid)
        return sorted(done)

    def _forget(self, pose: Pose2D) -> list[int]:
        released = []
        far = self.config.memory_m
        for pid in [i for i, p in self._plants.items() if math.hypot(p.x - pose.x_m, p.y - pose.y_m) > far + p.r]:
            p = self._plants[pid]
            if p.status == "started":
                continue
            if p.status == "claimed":
                released.append(pid)
            del self._plants[pid]
        return sorted(released)

    # --------------------------------------------------------------------------------------- state
    def state_dict(self) -> dict[str, Any]:
        """The planner's state as JSON-serialisable data (no NaN or infinity)."""

        def num(v: float) -> float | None:
            return v if math.isfinite(v) else None

        return {
            "version": _STATE_VERSION,
            "kind": self.kind,
            "history": [list(h) for h in self._hist],
            "frame_dt_s": self._frame_dt,
            "direction": self._direction,
            "apex": None if self._apex is None else list(self._apex),
            "plants": [[pid, p.x, p.y, p.r, p.status, p.t_first] for pid, p in self._plants.items()],
            "valves": [[v.open, num(v.t_open), num(v.t_close)] for v in self._valves],
            "zones": [[z.nozzle, z.t_s, z.x, z.y, z.final] for z in self._zones],
        }

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        """Restore a :meth:`state_dict` (e.g. after a crash) so the run continues identically.

        Raises:
            InputError: A state of another version or for a boom with another number of nozzles.
        """
        if not isinstance(state, Mapping) or state.get("version") != _STATE_VERSION:
            got = state.get("version") if isinstance(state, Mapping) else type(state).__name__
            raise InputError(None, f"a SprayPlanner state of version {_STATE_VERSION}", repr(got))
        if len(state["valves"]) != len(self.boom):
            raise InputError(None, f"a SprayPlanner state for {len(self.boom)} nozzles",
                             str(len(state["valves"])))

        def num(v: float | None) -> float:
            return -math.inf if v is None else float(v)

        self._reset()
        self._hist = [(float(a), float(b), float(c), float(d)) for a, b, c, d in state["history"]]
        self._frame_dt = float(state["frame_dt_s"])
        self._direction = int(state["direction"])
        apex = state.get("apex")
        self._apex = None if apex is None else (float(apex[0]), float(apex[1]), float(apex[2]))
        self._plants = {
            int(pid): _Plant(float(x), float(y), float(r), str(st), None if tf is None else float(tf))
            for pid, x, y, r, st, tf in state["plants"]
        }
        self._valves = [_Valve(bool(o), num(a), num(c)) for o, a, c in state["valves"]]
        self._zones = [_Zone(int(n), float(t), float(x), float(y), bool(f)) for n, t, x, y, f in state["zones"]]
