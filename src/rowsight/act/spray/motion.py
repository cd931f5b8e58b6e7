"""Robot motion for the spray planner: speed estimation from recent poses and short-term prediction.

The estimate is a least-squares fit to the poses of a short window: positions quadratic in time (when
there are at least five poses), heading linear. It gives the pose *now* (smoother than the newest pose
alone), the robot-frame velocity, the heading rate and the forward acceleration, without the lag of a
finite difference while the robot starts or brakes.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

F64 = NDArray[np.float64]
PoseSample = tuple[float, float, float, float]  # t_s, x_m, y_m, yaw_rad


@dataclass(frozen=True)
class MotionEstimate:
    """The robot's motion at one instant.

    Attributes:
        x_m, y_m, yaw_rad: Fitted pose ``T_field_robot`` (metres, radians).
        vx_mps, vy_mps: Velocity in the robot frame (forward, left), m/s; ``vx_mps`` is negative when
            reversing.
        yaw_rate_rad_s: Heading rate, rad/s (positive turning left).
        ax_mps2: Forward acceleration, m/s² (0 with fewer than five poses).
    """

    x_m: float
    y_m: float
    yaw_rad: float
    vx_mps: float = 0.0
    vy_mps: float = 0.0
    yaw_rate_rad_s: float = 0.0
    ax_mps2: float = 0.0


def _unwrap_to(yaw: F64, ref: float) -> F64:
    return ref + np.asarray([math.remainder(v - ref, math.tau) for v in yaw])


def fit_motion(history: Sequence[PoseSample], t_s: float, window_s: float,
               speed_mps: float | None = None) -> MotionEstimate:
    """Fit the poses within ``window_s`` of *t_s* (both sides) and evaluate the fit at *t_s*.

    Args:
        history: Pose samples ``(t_s, x_m, y_m, yaw_rad)``, time increasing.
        t_s: When to evaluate, seconds.
        window_s: Half-width of the fitted stretch, seconds. Longer smooths pose noise (for ``n`` poses
            the speed error falls roughly like ``n^-1.5``) but follows changes of acceleration later.
        speed_mps: Forward speed from odometry, replacing the fitted ``vx_mps`` when given.
    """
    sel = [h for h in history if abs(h[0] - t_s) <= window_s + 1e-9]
    if len(sel) < 2:
        near = min(history, key=lambda h: abs(h[0] - t_s))
        v = 0.0 if speed_mps is None else float(speed_mps)
        return MotionEstimate(near[1], near[2], near[3], v)
    a = np.asarray(sel)
    t = a[:, 0] - t_s
    yaw = _unwrap_to(a[:, 3], float(a[-1, 3]))
    deg = 2 if len(a) >= 5 else 1
    V = np.vander(t, deg + 1, increasing=True)  # columns 1, t[, t²]
    cx = np.linalg.lstsq(V, a[:, 1], rcond=None)[0]
    cy = np.linalg.lstsq(V, a[:, 2], rcond=None)[0]
    cw = np.linalg.lstsq(V[:, :2], yaw, rcond=None)[0]
    th = float(cw[0])
    c, s = math.cos(th), math.sin(th)
    vx, vy = c * cx[1] + s * cy[1], -s * cx[1] + c * cy[1]
    ax = 2.0 * (c * cx[2] + s * cy[2]) if deg == 2 else 0.0
    if speed_mps is not None:
        vx = float(speed_mps)
    return MotionEstimate(float(cx[0]), float(cy[0]), float(math.remainder(th, math.tau)), float(vx), float(vy),
                          float(cw[1]), float(ax))


@dataclass
class PredictedPoses:
    """Predicted robot poses on a time grid (all ``(K,)``)."""

    t: F64
    x: F64
    y: F64
    yaw: F64
    v: F64  # forward speed, m/s
    cos: F64 = field(init=False)
    sin: F64 = field(init=False)

    def __post_init__(self) -> None:
        self.cos, self.sin = np.cos(self.yaw), np.sin(self.yaw)

    def __len__(self) -> int:
        return len(self.t)

    def to_robot(self, xy_m: F64) -> tuple[F64, F64]:
        """Field points ``(P, 2)`` in the robot frame at every grid time: two ``(P, K)`` arrays."""
        dx = xy_m[:, 0:1] - self.x[None, :]
        dy = xy_m[:, 1:2] - self.y[None, :]
        return self.cos * dx + self.sin * dy, -self.sin * dx + self.cos * dy

    def index(self, t_s: float) -> int:
        """The grid index of the first time at or after *t_s* (clamped to the grid)."""
        return min(int(np.searchsorted(self.t, t_s - 1e-12)), len(self.t) - 1)


def predict(m: MotionEstimate, t_s: float, lookahead_s: float, resolution_s: float,
            accel_horizon_s: float) -> PredictedPoses:
    """Poses from *t_s* to ``t_s + lookahead_s`` every *resolution_s*.

    Constant twist (exact arcs), plus the forward acceleration for the first *accel_horizon_s* (never
    past a standstill: braking stops at zero speed), then the speed reached is held.
    """
    k = round(lookahead_s / resolution_s)
    tau = np.arange(k + 1) * resolution_s
    a = m.yaw_rate_rad_s * tau
    # ∫ R(ω s) ds from 0 to τ (np.sinc(x) = sin(πx)/(πx))
    s1 = tau * np.sinc(a / math.pi)
    s2 = 0.5 * a * tau * np.sinc(a / (2.0 * math.pi)) ** 2
    bx = s1 * m.vx_mps - s2 * m.vy_mps
    by = s2 * m.vx_mps + s1 * m.vy_mps
    v = np.full(len(tau), m.vx_mps)
    t_acc = accel_horizon_s
    if m.ax_mps2 * m.vx_mps < 0:
        t_acc = min(t_acc, abs(m.vx_mps / m.ax_mps2))
    if t_acc > 0 and m.ax_mps2 != 0:
        ta = np.minimum(tau, t_acc)
        bx = bx + m.ax_mps2 * (0.5 * ta * ta + ta * (tau - ta))
        v = v + m.ax_mps2 * ta
    c, s = math.cos(m.yaw_rad), math.sin(m.yaw_rad)
    return PredictedPoses(t_s + tau, m.x_m + c * bx - s * by, m.y_m + s * bx + c * by, m.yaw_rad + a, v)


def disc_hits(grid: PredictedPoses, xy_m: F64, radius_m: F64, boom_geometry: F64) -> NDArray[np.bool_]:
    """``(P, N, K)``: disc *p* meets nozzle *n*'s footprint at grid time *k*.

    Args:
        grid: Predicted poses.
        xy_m: ``(P, 2)`` disc centres in the field, metres.
        radius_m: ``(P,)`` disc radii, metres (a radius ≤ 0 meets nothing).
        boom_geometry: ``(N, 4)`` rows ``x, y, length, width`` of the footprints (robot frame, metres).
    """
    n, k = len(boom_geometry), len(grid)
    if len(xy_m) == 0:
        return np.zeros((0, n, k), dtype=bool)
    rx, ry = grid.to_robot(np.asarray(xy_m, float))
    g = boom_geometry
    u = np.maximum(np.abs(rx[:, None, :] - g[None, :, 0, None]) - 0.5 * g[None, :, 2, None], 0.0)
    v = np.maximum(np.abs(ry[:, None, :] - g[None, :, 1, None]) - 0.5 * g[None, :, 3, None], 0.0)
    r = np.maximum(np.asarray(radius_m, float), 0.0)
    return (u * u + v * v <= (r * r)[:, None, None]) & (r > 0)[:, None, None]
