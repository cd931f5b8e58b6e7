"""Gantry kinematics and timing: rest-to-rest, straight, time-optimal, jerk-limited moves computed with ruckig.

Every move starts and ends at rest, and follows the **straight segment** between its two points: the
keep-out checks of :mod:`rowsight.act.weeding.path` test that segment (and sample the trajectory). A move is
one ruckig trajectory of the path parameter ``s`` (metres along the segment, unit direction ``u``) from a
standstill to a standstill, under the per-axis limits projected on the line — velocity
``min_i v_i / |u_i|``, likewise acceleration and jerk (:class:`~rowsight.act.weeding.config.GantryConfig`) —
so no axis exceeds its limits and the tool is exactly on the segment at every instant. This is the fastest
straight move under those limits: what ruckig's phase synchronisation gives where it applies. (Ruckig's
3-axis time synchronisation, its fallback where phase synchronisation fails — e.g. a move limited by z in
velocity and by x in acceleration — bends the path off the segment by millimetres; a GRBL-class controller
also moves on the line with the limits projected on it.)

A :class:`MotionModel` owns its ruckig objects (no module state); durations cost a few microseconds each.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from ruckig import InputParameter, Result, Ruckig, RuckigError, Trajectory

from rowsight.act.weeding.config import GantryConfig
from rowsight.core.errors import InputError

#: Moves shorter than this (metres, per axis) take no time.
MIN_MOVE_M = 1e-9


@dataclass(frozen=True)
class Move:
    """One rest-to-rest move of the tool tip.

    Attributes:
        start, end: ``(3,)`` tool-tip positions in the gantry frame, metres.
        duration_s: Time-optimal duration under the limits, seconds.
        trajectory: The ruckig trajectory of the distance along the segment (``None`` for a zero-length move).
    """

    start: NDArray[np.float64]
    end: NDArray[np.float64]
    duration_s: float
    trajectory: Trajectory | None

    def at(self, t_s: float) -> NDArray[np.float64]:
        """Position ``(3,)`` at *t_s* seconds after the move's start (clamped to the move)."""
        if self.trajectory is None or t_s >= self.duration_s:
            return np.array(self.end, dtype=np.float64)
        pos, _, _ = self.trajectory.at_time(max(0.0, float(t_s)))
        return np.asarray(self.start + (float(pos[0]) / self.length_m) * (self.end - self.start), dtype=np.float64)

    @property
    def length_m(self) -> float:
        """Length of the segment, metres."""
        return float(np.linalg.norm(self.end - self.start))

    def progress_range(self) -> tuple[float, float]:
        """Smallest and largest distance along the segment over the whole trajectory (ruckig's exact position
        extrema), metres: ``(0, length)`` for a move that never leaves its segment (no overshoot)."""
        if self.trajectory is None:
            return 0.0, 0.0
        ext = self.trajectory.position_extrema[0]
        return float(ext.min), float(ext.max)

    def sample(self, dt_s: float, t0_s: float = 0.0) -> NDArray[np.float64]:
        """The move sampled every *dt_s* seconds, both ends included: ``(K, 4)`` rows ``(t_s, x, y, z)``
        with ``t_s`` offset by *t0_s*."""
        if not (math.isfinite(dt_s) and dt_s > 0):
            raise InputError(None, "a sample step dt_s > 0 (seconds)", repr(dt_s))
        n = max(1, math.ceil(self.duration_s / dt_s))
        ts = np.linspace(0.0, self.duration_s, n + 1)
        if self.trajectory is None:
            pts = np.repeat(np.asarray(self.end, dtype=np.float64)[None, :], n + 1, axis=0)
        else:
            at = self.trajectory.at_time
            frac = np.array([at(float(t))[0][0] for t in ts[:-1]] + [self.length_m]) / self.length_m
            pts = self.start + np.outer(frac, self.end - self.start)
            pts[-1] = self.end
        return np.column_stack([ts + t0_s, pts])


class MotionModel:
    """Time-optimal moves of one gantry.

    Args:
        config: Per-axis limits (``max_velocity``, ``max_acceleration``, ``max_jerk``).
    """

    def __init__(self, config: GantryConfig) -> None:
        self.config = config
        self._vmax = np.asarray(config.max_velocity, dtype=np.float64)
        self._amax = np.asarray(config.max_acceleration, dtype=np.float64)
        self._jmax = np.asarray(config.max_jerk, dtype=np.float64)
        self._otg = Ruckig(1)
        self._inp = InputParameter(1)

    def move(self, start: ArrayLike, end: ArrayLike) -> Move:
        """The rest-to-rest move from *start* to *end* (``(3,)`` metres each).

        Raises:
            InputError: Non-finite positions, or ruckig refused the input (a bug in the limits).
        """
        a = np.asarray(start, dtype=np.float64).reshape(3)
        b = np.asarray(end, dtype=np.float64).reshape(3)
        if not (np.isfinite(a).all() and np.isfinite(b).all()):
            raise InputError(None, "finite move end points", f"{a.tolist()} → {b.tolist()}")
        if np.all(np.abs(b - a) <= MIN_MOVE_M):
            return Move(a, b, 0.0, None)
        d = b - a
        length = float(np.linalg.norm(d))
        u = np.abs(d) / length
        on = u > 0
        self._inp.max_velocity = [float(np.min(self._vmax[on] / u[on]))]
        self._inp.max_acceleration = [float(np.min(self._amax[on] / u[on]))]
        j_line = float(np.min(self._jmax[on] / u[on]))
        self._inp.current_position = [0.0]
        self._inp.current_velocity = [0.0]
        self._inp.current_acceleration = [0.0]
        self._inp.target_position = [length]
        self._inp.target_velocity = [0.0]
        self._inp.target_acceleration = [0.0]
        traj = Trajectory(1)
        res = None
        for shrink in (1.0, 1.0 - 1e-9, 1.0 - 1e-6):  # ruckig can fail exactly on a profile-regime boundary:
            self._inp.max_jerk = [j_line * shrink]    # a hair less jerk (never more) steps off it
            try:
                res = self._otg.calculate(self._inp, traj)
            except RuckigError:
                continue
            break
        if res not in (Result.Working, Result.Finished):
            raise InputError(None, "a move ruckig can plan", f"{res} for {a.tolist()} → {b.tolist()}")
        return Move(a, b, float(traj.duration), traj)

    def duration(self, start: ArrayLike, end: ArrayLike) -> float:
        """Seconds of the rest-to-rest move from *start* to *end*."""
        return self.move(start, end).duration_s

    def path_duration(self, points: ArrayLike) -> float:
        """Seconds to visit the ``(K, 3)`` *points* in order, stopping at each."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        return float(sum(self.duration(p[i], p[i + 1]) for i in range(len(p) - 1)))

    def travel_matrix(self, a_xy: ArrayLike, b_xy: ArrayLike, z_m: float) -> NDArray[np.float64]:
        """``(len(a), len(b))`` seconds between the ``(x, y)`` points of *a* and *b*, both at height *z_m*."""
        a = np.asarray(a_xy, dtype=np.float64).reshape(-1, 2)
        b = np.asarray(b_xy, dtype=np.float64).reshape(-1, 2)
        out = np.zeros((len(a), len(b)))
        for i, (ax, ay) in enumerate(a):
            for j, (bx, by) in enumerate(b):
                out[i, j] = self.duration((ax, ay, z_m), (bx, by, z_m))
        return out


def trapezoid_time(distance_m: float, v_max: float, a_max: float, j_max: float = math.inf) -> float:
    """Analytic rest-to-rest time of one axis (the reference the tests hold ruckig to).

    With ``j_max = inf`` the trapezoid: ``d/v + v/a`` when the cruise speed is reached (``d >= v²/a``), else
    ``2 √(d/a)``. With a finite jerk and both the speed and the acceleration limit reached
    (``v >= a²/j`` and ``d >= v (v/a + a/j)``): ``d/v + v/a + a/j``. Other jerk-limited regimes raise.
    """
    d = abs(float(distance_m))
    if d == 0:
        return 0.0
    if math.isinf(j_max):
        return d / v_max + v_max / a_max if d >= v_max**2 / a_max else 2.0 * math.sqrt(d / a_max)
    if v_max >= a_max**2 / j_max and d >= v_max * (v_max / a_max + a_max / j_max):
        return d / v_max + v_max / a_max + a_max / j_max
    raise InputError(None, "a move long enough to reach both the speed and the acceleration limit",
                     f"{d:g} m at v={v_max:g}, a={a_max:g}, j={j_max:g}")
