"""Robot motion: paths, scenarios (a registry), a driving model with realistic wobble, and wheel odometry.

A scenario plans a :class:`MotionPlan` — a nominal :class:`Path` in the field and a list of legs
(:class:`Move` to an arclength, :class:`Pause`). :func:`drive` turns the plan into per-frame poses: the
cruise speed wanders inside the speed band, starts and stops are acceleration-limited, and a small
steering controller keeps the robot near the path with a lateral drift and heading wobble.

Scenarios (``SCENARIOS``): ``straight``, ``back-and-forth``, ``stop-and-go``, ``leave-reenter``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from rowsight.core.registry import Registry
from rowsight.core.transforms import Pose2D, wrap_angle
from rowsight.sim.topdown.noise import smooth_series

F64 = NDArray[np.float64]


# ----------------------------------------------------------------------------------------- paths
class Path:
    """A planar path of lines and arcs, parametrised by arclength ``s`` (metres).

    Beyond its ends the path continues straight along its first/last heading, so ``s < 0`` and
    ``s > length_m`` are valid (a robot may reverse past its start or drive on after the last leg).

    Args:
        start: Pose of the path at ``s = 0`` in the field frame.
    """

    def __init__(self, start: Pose2D | None = None) -> None:
        p = start or Pose2D()
        self._segs: list[tuple[float, float, float, float, float, float]] = []  # s0, len, x0, y0, yaw0, curv
        self._end = (p.x_m, p.y_m, p.yaw_rad)
        self._start = self._end
        self.length_m = 0.0

    def line(self, length_m: float) -> Path:
        """Append a straight segment of *length_m* (≥ 0); returns ``self``."""
        return self._add(length_m, 0.0)

    def arc(self, radius_m: float, angle_rad: float) -> Path:
        """Append an arc of *radius_m* turning by *angle_rad* (> 0 turns left); returns ``self``."""
        return self._add(abs(radius_m * angle_rad), math.copysign(1.0 / radius_m, angle_rad))

    def _add(self, length: float, curv: float) -> Path:
        if length <= 0:
            return self
        x0, y0, yaw0 = self._end
        self._segs.append((self.length_m, length, x0, y0, yaw0, curv))
        x, y, yaw = self._eval_seg(len(self._segs) - 1, np.array([length]))
        self._end = (float(x[0]), float(y[0]), float(yaw[0]))
        self.length_m += length
        return self

    def _eval_seg(self, k: int, ds: F64) -> tuple[F64, F64, F64]:
        _, _, x0, y0, yaw0, curv = self._segs[k]
        if curv == 0.0:
            return x0 + ds * math.cos(yaw0), y0 + ds * math.sin(yaw0), np.full_like(ds, yaw0)
        yaw = yaw0 + curv * ds
        return x0 + (np.sin(yaw) - math.sin(yaw0)) / curv, y0 - (np.cos(yaw) - math.cos(yaw0)) / curv, yaw

    def poses(self, s_m: F64) -> tuple[F64, F64, F64]:
        """Path points and headings ``(x, y, yaw)`` at arclengths *s_m* ``(N,)``."""
        s = np.asarray(s_m, dtype=np.float64).reshape(-1)
        x, y, yaw = np.empty_like(s), np.empty_like(s), np.empty_like(s)
        before = s < 0
        after = s > self.length_m
        for pts, (px, py, pyaw), ds in ((before, self._start, s), (after, self._end, s - self.length_m)):
            x[pts] = px + ds[pts] * math.cos(pyaw)
            y[pts] = py + ds[pts] * math.sin(pyaw)
            yaw[pts] = pyaw
        mid = ~(before | after)
        if self._segs and mid.any():
            starts = np.array([seg[0] for seg in self._segs])
            k = np.clip(np.searchsorted(starts, s[mid], side="right") - 1, 0, len(self._segs) - 1)
            xm, ym, yawm = np.empty(mid.sum()), np.empty(mid.sum()), np.empty(mid.sum())
            for j in np.unique(k):
                sel = k == j
                xm[sel], ym[sel], yawm[sel] = self._eval_seg(int(j), s[mid][sel] - starts[j])
            x[mid], y[mid], yaw[mid] = xm, ym, yawm
        elif mid.any():
            x[mid], y[mid], yaw[mid] = self._start[0], self._start[1], self._start[2]
        return x, y, yaw


@dataclass(frozen=True)
class Move:
    """Drive along the path to arclength *to_s_m* (forwards or backwards, whichever way it lies)."""

    to_s_m: float


@dataclass(frozen=True)
class Pause:
    """Stand still for *duration_s* seconds."""

    duration_s: float


@dataclass(frozen=True, eq=False)
class MotionPlan:
    """A path and the legs driven on it. The last leg must be a :class:`Move`; it is driven through
    (no braking) and, when more frames are asked for than the plan needs, continued."""

    path: Path
    legs: tuple[Move | Pause, ...]


@dataclass(frozen=True)
class ScenarioContext:
    """What a scenario may know when planning.

    Attributes:
        rows_y_m: y of every crop row (bed 0 around ``y = 0``, other beds towards ``-y``).
        max_plant_radius_m: Largest crop leaf extent expected.
        footprint_radius_m: Largest distance from the robot origin to the edge of the camera footprint.
        speed_range_mps: ``(min, max)`` cruise speed.
        frame_rate_hz: Frame rate.
        frames: Frames asked for, or ``None`` for the scenario's natural length.
    """

    rows_y_m: tuple[float, ...]
    max_plant_radius_m: float
    footprint_radius_m: float
    speed_range_mps: tuple[float, float]
    frame_rate_hz: float
    frames: int | None = None

    @property
    def mean_speed_mps(self) -> float:
        return 0.5 * (self.speed_range_mps[0] + self.speed_range_mps[1])

    @property
    def duration_s(self) -> float | None:
        """Length of the run asked for in seconds, or ``None``."""
        return None if self.frames is None else self.frames / self.frame_rate_hz


@runtime_checkable
class Scenario(Protocol):
    """Plans the robot's motion for a run (registered in :data:`SCENARIOS`)."""

    def plan(self, ctx: ScenarioContext, rng: np.random.Generator) -> MotionPlan:
        """A motion plan; with ``ctx.frames`` set, sized to fill about that many frames."""
        ...


SCENARIOS: Registry[Scenario] = Registry("scenario")


def _line_path() -> Path:
    return Path(Pose2D(0.0, 0.0, 0.0)).line(1.0)


@SCENARIOS.register("straight")
@dataclass(frozen=True)
class Straight:
    """Drive forward along bed 0.

    Args:
        distance_m: Distance driven at the natural length (300 frames at 0.4 m/s and 30 Hz).
    """

    distance_m: float = 4.0

    def plan(self, ctx: ScenarioContext, rng: np.random.Generator) -> MotionPlan:
        d = self.distance_m if ctx.duration_s is None else ctx.duration_s * ctx.mean_speed_mps
        return MotionPlan(_line_path(), (Move(max(d, 0.05)),))


@SCENARIOS.register("back-and-forth")
@dataclass(frozen=True)
class BackAndForth:
    """Forward, stop, then reverse back past the starting point (like LettuceMOT's B&F sequences).

    Args:
        forward_m: Distance driven forward at the natural length.
        pause_s: Standstill before reversing.
        overshoot_m: How far the reverse leg goes past the start at the natural length.
    """

    forward_m: float = 3.0
    pause_s: float = 1.5
    overshoot_m: float = 0.6

    def plan(self, ctx: ScenarioContext, rng: np.random.Generator) -> MotionPlan:
        fwd, pause, over = self.forward_m, self.pause_s, self.overshoot_m
        if ctx.duration_s is not None:
            pause = min(pause, 0.1 * ctx.duration_s)
            total = max(ctx.duration_s - pause - 1.5, 0.2 * ctx.duration_s) * ctx.mean_speed_mps
            fwd = max(total / 2.4, 0.1)
            over = 0.2 * fwd
        return MotionPlan(_line_path(), (Move(fwd), Pause(pause), Move(-over)))


@SCENARIOS.register("stop-and-go")
@dataclass(frozen=True)
class StopAndGo:
    """Drive forward with several stops of random length at random places.

    Args:
        distance_m: Distance driven at the natural length.
        stops: Number of stops.
        pause_s: ``(min, max)`` duration of each stop.
    """

    distance_m: float = 4.0
    stops: int = 3
    pause_s: tuple[float, float] = (0.7, 2.0)

    def plan(self, ctx: ScenarioContext, rng: np.random.Generator) -> MotionPlan:
        stops = self.stops
        if ctx.duration_s is not None:  # about one stop per 5 s asked for, at most `stops`
            stops = max(1, min(self.stops, round(ctx.duration_s / 5.0)))
        pauses = rng.uniform(self.pause_s[0], self.pause_s[1], stops)
        d = self.distance_m
        if ctx.duration_s is not None:
            pauses *= min(1.0, 0.3 * ctx.duration_s / max(float(pauses.sum()), 1e-9))
            brake = stops * ctx.mean_speed_mps / 0.8  # time lost braking and starting again
            d = max((ctx.duration_s - pauses.sum() - brake) * ctx.mean_speed_mps, 0.1 * (stops + 1))
        parts = rng.uniform(0.6, 1.4, stops + 1)
        cuts = np.cumsum(parts / parts.sum() * d)
        legs: list[Move | Pause] = []
        for k in range(stops):
            legs += [Move(float(cuts[k])), Pause(float(pauses[k]))]
        legs.append(Move(float(cuts[-1])))
        return MotionPlan(_line_path(), tuple(legs))


@SCENARIOS.register("leave-reenter")
@dataclass(frozen=True)
class LeaveReenter:
    """Leave the bed sideways, loop around, and re-enter the same row further back.

    The robot drives along bed 0, turns left out of the field (towards ``+y``) until no crop is in
    view, drives back along the headland, turns into the bed again and drives on: after re-entry it sees
    plants it saw before (between the re-entry and exit points) and then new ones.

    Args:
        before_m: Distance along the row before leaving (natural length).
        back_m: How far behind the exit point the robot re-enters (natural length).
        after_m: Distance along the row after re-entering (natural length).
        turn_radius_m: Radius of the four quarter turns.
        clearance_m: Extra margin between the camera footprint and the nearest crop on the headland.
    """

    before_m: float = 2.0
    back_m: float = 1.0
    after_m: float = 3.0
    turn_radius_m: float = 0.5
    clearance_m: float = 0.1

    def plan(self, ctx: ScenarioContext, rng: np.random.Generator) -> MotionPlan:
        rho = self.turn_radius_m
        y_top = max(ctx.rows_y_m) + ctx.max_plant_radius_m + 0.05
        # Headland leg at y = 2ρ + side: the footprint must clear the top row there.
        side = max(0.2, y_top + self.clearance_m + ctx.footprint_radius_m - 2.0 * rho)
        before, back, after = self.before_m, self.back_m, self.after_m
        if ctx.duration_s is not None:  # keep the proportions before : back : after = 2 : 1 : 3
            loop = 2.0 * math.pi * rho + 2.0 * side
            unit = max((ctx.duration_s * ctx.mean_speed_mps - loop) / 6.0, 0.4)
            before, back, after = 2.0 * unit, unit, 3.0 * unit
        q = math.pi / 2.0
        path = (
            Path(Pose2D(0.0, 0.0, 0.0))
            .line(before)
            .arc(rho, q)
            .line(side)
            .arc(rho, q)
            .line(back)
            .arc(rho, q)
            .line(side)
            .arc(rho, q)
            .line(after)
        )
        return MotionPlan(path, (Move(path.length_m),))


# ----------------------------------------------------------------------------------------- driving
@dataclass(frozen=True, eq=False)
class Trajectory:
    """True robot poses, one per frame (all ``(N,)`` float64).

    Attributes:
        t_s: Time stamps, seconds (0 at the first frame).
        x_m, y_m, yaw_rad: ``T_field_robot`` per frame.
        speed_mps: Signed forward speed along the path (negative when reversing).
        s_m: Arclength along the plan's path.
    """

    t_s: F64
    x_m: F64
    y_m: F64
    yaw_rad: F64
    speed_mps: F64
    s_m: F64

    def __len__(self) -> int:
        return len(self.t_s)

    def pose(self, index: int) -> Pose2D:
        """``T_field_robot`` at frame *index* (0-based)."""
        return Pose2D(float(self.x_m[index]), float(self.y_m[index]), float(self.yaw_rad[index]))


class _Cruise:
    """Cruise speed wandering inside the band: new random target every 1.5-3.5 s, linear in between."""

    def __init__(self, band: tuple[float, float], rng: np.random.Generator) -> None:
        self.band, self.rng = band, rng
        self.t = [0.0]
        self.v = [float(rng.uniform(*band))]

    def __call__(self, t: float) -> float:
        while self.t[-1] < t:
            self.t.append(self.t[-1] + float(self.rng.uniform(1.5, 3.5)))
            self.v.append(float(self.rng.uniform(*self.band)))
        return float(np.interp(t, self.t, self.v))


def drive(
    plan: MotionPlan,
    *,
    frame_rate_hz: float,
    frames: int | None,
    speed_range_mps: tuple[float, float],
    lateral_drift_m: float,
    heading_wobble_rad: float,
    rng: np.random.Generator,
    accel_mps2: float = 0.8,
    max_frames: int = 1_000_000,
) -> Trajectory:
    """Drive *plan*: per-frame true poses.

    Args:
        plan: Path and legs.
        frame_rate_hz: Frame rate.
        frames: Number of frames, or ``None`` to stop when the last leg reaches its end.
        speed_range_mps: ``(min, max)`` cruise speed; the target wanders inside it.
        lateral_drift_m: Typical (standard deviation) distance from the path; a steering controller
            pulls the robot back over ≈ 1.5 m of travel.
        heading_wobble_rad: Standard deviation of the fast heading vibration (does not move the robot).
        rng: Random source.
        accel_mps2: Acceleration and braking limit.
        max_frames: Safety limit when *frames* is ``None``.
    """
    dt = 1.0 / frame_rate_hz
    cruise = _Cruise(speed_range_mps, rng)
    legs = plan.legs
    if not legs or not isinstance(legs[-1], Move):
        raise ValueError("a motion plan must end with a Move leg")
    first_move = next(leg for leg in legs if isinstance(leg, Move))
    s, leg_i, pause_t = 0.0, 0, 0.0
    dirn = 1.0 if first_move.to_s_m >= 0 else -1.0
    v = dirn * cruise(0.0) if isinstance(legs[0], Move) else 0.0
    done = False
    ts, ss, vs = [], [], []
    k = 0
    while True:
        ts.append(k * dt)
        ss.append(s)
        vs.append(v)
        k += 1
        if (frames is not None and k >= frames) or (frames is None and done) or k >= max_frames:
            break
        t = k * dt
        leg = legs[min(leg_i, len(legs) - 1)]
        last = leg_i >= len(legs) - 1
        if isinstance(leg, Pause):
            v = 0.0
            pause_t += dt
            if pause_t >= leg.duration_s:
                leg_i, pause_t = leg_i + 1, 0.0
            continue
        vc = cruise(t)
        if done:  # driven through the end of the plan: keep going the same way
            dirn = 1.0 if v >= 0 else -1.0
            v += float(np.clip(dirn * vc - v, -accel_mps2 * dt, accel_mps2 * dt))
            s += v * dt
            continue
        target = leg.to_s_m
        dirn = 1.0 if target >= s else -1.0
        remaining = dirn * (target - s)
        vlim = vc if last else min(vc, math.sqrt(2.0 * accel_mps2 * max(remaining, 0.0)))
        v += float(np.clip(dirn * vlim - v, -accel_mps2 * dt, accel_mps2 * dt))
        s_new = s + v * dt
        if dirn * (target - s_new) <= 0.0:
            if last:
                done, s = True, s_new
            else:
                s, v, leg_i = target, 0.0, leg_i + 1
        else:
            s = s_new
    s_arr, v_arr = np.asarray(ss), np.asarray(vs)
    x, y, yaw = _steer(plan.path, s_arr, lateral_drift_m, heading_wobble_rad, rng)
    return Trajectory(np.asarray(ts), x, y, yaw, v_arr, s_arr)


def _steer(
    path: Path, s: F64, drift_m: float, wobble_rad: float, rng: np.random.Generator
) -> tuple[F64, F64, F64]:
    """Offset the nominal path by a steering-controlled lateral error and add heading wobble."""
    ds = np.diff(s, prepend=s[0])
    travelled = np.cumsum(np.abs(ds))
    length = float(travelled[-1]) + 1.0
    step = 0.005
    gain = 1.0 / 1.5  # lateral error → heading command, 1/m (pulls back within ≈ 1.5 m)
    lag = 0.15  # heading follows its command over ≈ 0.15 m of travel
    noise = smooth_series(length, step, 0.6, rng) * (drift_m * gain * 1.6)
    wob = smooth_series(length, step, 0.12, rng) * wobble_rad
    grid = np.arange(len(noise)) * step
    cmd_noise = np.interp(travelled, grid, noise)
    e = float(rng.normal(0.0, drift_m)) if drift_m > 0 else 0.0
    delta = 0.0
    sign = 1.0 if s[-1] >= s[0] else -1.0
    es, deltas = np.empty(len(s)), np.empty(len(s))
    for i in range(len(s)):
        if ds[i] != 0.0:
            sign = 1.0 if ds[i] > 0 else -1.0
            cmd = cmd_noise[i] - sign * gain * e
            delta += (cmd - delta) * min(1.0, abs(ds[i]) / lag)
            e += math.sin(delta) * ds[i]
        es[i], deltas[i] = e, delta
    px, py, pyaw = path.poses(s)
    x = px - np.sin(pyaw) * es
    y = py + np.cos(pyaw) * es
    yaw = np.asarray(wrap_angle(pyaw + deltas + np.interp(travelled, grid, wob)), dtype=np.float64)
    return x, y, yaw


# ----------------------------------------------------------------------------------------- odometry
@dataclass(frozen=True, eq=False)
class WheelOdometry:
    """Noisy wheel odometry per frame: ``T_odom_robot`` (starting at the identity) and speed.

    Attributes:
        x_m, y_m, yaw_rad: ``(N,)`` pose in the odometry frame.
        speed_mps: ``(N,)`` measured signed forward speed.
        scale: The run's wheel-radius scale factor (``1 + error``) used.
    """

    x_m: F64
    y_m: F64
    yaw_rad: F64
    speed_mps: F64
    scale: float

    def pose(self, index: int) -> Pose2D:
        return Pose2D(float(self.x_m[index]), float(self.y_m[index]), float(self.yaw_rad[index]))


def wheel_odometry(
    traj: Trajectory,
    *,
    scale_error: float,
    distance_noise: float,
    yaw_noise_rad_per_sqrt_m: float,
    rng: np.random.Generator,
) -> WheelOdometry:
    """Integrate noisy frame-to-frame motion of *traj* into wheel odometry.

    Each frame's true motion in the robot frame ``(dx, dy, dyaw)`` is measured as
    ``(dx, dy) · (scale + n)`` with ``n ~ N(0, distance_noise)`` and ``dyaw + N(0, σ² |ds|)`` with
    ``σ = yaw_noise_rad_per_sqrt_m``; ``scale = 1 + ε``, ``ε ~ N(0, scale_error)`` clipped at ±3σ, once
    per run.
    """
    n = len(traj)
    eps = (
        float(np.clip(rng.normal(0.0, scale_error), -3 * scale_error, 3 * scale_error))
        if scale_error > 0
        else 0.0
    )
    scale = 1.0 + eps
    dxw, dyw = np.diff(traj.x_m), np.diff(traj.y_m)
    c, s = np.cos(traj.yaw_rad[:-1]), np.sin(traj.yaw_rad[:-1])
    dx, dy = c * dxw + s * dyw, -s * dxw + c * dyw
    dyaw = np.asarray(wrap_angle(np.diff(traj.yaw_rad)), dtype=np.float64).reshape(-1)
    m = scale + (rng.normal(0.0, distance_noise, n - 1) if distance_noise > 0 else np.zeros(n - 1))
    dx_m, dy_m = dx * m, dy * m
    dist = np.hypot(dx, dy)
    dyaw_m = dyaw + (
        rng.normal(0.0, 1.0, n - 1) * yaw_noise_rad_per_sqrt_m * np.sqrt(dist)
        if yaw_noise_rad_per_sqrt_m > 0
        else 0.0
    )
    x, y, yaw = np.zeros(n), np.zeros(n), np.zeros(n)
    for i in range(1, n):
        ci, si = math.cos(yaw[i - 1]), math.sin(yaw[i - 1])
        x[i] = x[i - 1] + ci * dx_m[i - 1] - si * dy_m[i - 1]
        y[i] = y[i - 1] + si * dx_m[i - 1] + ci * dy_m[i - 1]
        yaw[i] = float(wrap_angle(yaw[i - 1] + dyaw_m[i - 1]))
    dt = np.diff(traj.t_s)
    speed = np.empty(n)
    speed[0] = traj.speed_mps[0] * scale
    if n > 1:
        speed[1:] = dx_m / dt
    return WheelOdometry(x, y, yaw, speed, scale)
