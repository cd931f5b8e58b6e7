"""A simulated gantry: ruckig kinematics, a simulated clock (no sleeping), a tool-path log, fault injection.

Moves are executed in order like a controller's buffer: each starts when the previous one ends, and the clock
advances only in :meth:`SimulatedGantry.wait`, :meth:`~SimulatedGantry.dwell` and
:meth:`~SimulatedGantry.grip`. Every move is logged as sampled tool-tip points with the gripper state
(:attr:`SimulatedGantry.path`), every grip as a :class:`GripRecord`.

Faults are injected by command number (``move_to``, ``wait``, ``dwell`` and ``grip`` each count one, from 0):
a *failed* command does nothing and returns ``ok=False``; a *timed-out* command returns ``ok=False`` after
``timeout_s`` seconds of the clock (a move that timed out was not carried out).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rowsight.act.weeding.config import GantryConfig
from rowsight.act.weeding.gantry.base import GANTRIES, GantryResult
from rowsight.act.weeding.motion import MotionModel, Move
from rowsight.core.config import bounded, check_fields

#: Tolerance of the travel-range check, metres.
TRAVEL_TOL_M = 1e-9


@dataclass(frozen=True)
class GripRecord:
    """One gripper command that was carried out.

    Attributes:
        t_s: When the jaws finished moving, seconds.
        xyz_m: Tool-tip position then, metres.
        close: Closed (``True``) or opened.
    """

    t_s: float
    xyz_m: tuple[float, float, float]
    close: bool


@dataclass(frozen=True)
class SimulatedGantryConfig:
    """Settings of :class:`SimulatedGantry` (mirrors its constructor, less the runtime ``gantry``)."""

    fail_at: tuple[int, ...] = ()
    timeout_at: tuple[int, ...] = ()
    timeout_s: float = bounded(5.0, gt=0, le=600.0, unit="s")

    def __post_init__(self) -> None:
        check_fields(self, "SimulatedGantryConfig")


@GANTRIES.register("simulated", config=SimulatedGantryConfig)
class SimulatedGantry:
    """An XYZ gantry in memory with the timing of :class:`~rowsight.act.weeding.motion.MotionModel`.

    Args:
        fail_at: Command numbers that fail.
        timeout_at: Command numbers that time out.
        timeout_s: Clock time a timed-out command takes, seconds.
        gantry: The gantry (limits, travel, gripper times, home); ``None``: the defaults.
        start_xyz: Where the tool starts (default: home).
    """

    def __init__(self, fail_at: Sequence[int] = (), timeout_at: Sequence[int] = (), timeout_s: float = 5.0,
                 gantry: GantryConfig | None = None, start_xyz: ArrayLike | None = None) -> None:
        self.config = gantry if gantry is not None else GantryConfig()
        self.motion = MotionModel(self.config)
        self.fail_at, self.timeout_at = frozenset(int(i) for i in fail_at), frozenset(int(i) for i in timeout_at)
        self.timeout_s = float(SimulatedGantryConfig(timeout_s=timeout_s).timeout_s)
        start = self.config.home_xyz_m if start_xyz is None else start_xyz
        self._pos = np.asarray(start, dtype=np.float64).reshape(3)
        self._t = 0.0
        self._t_free = 0.0
        self._pending: list[tuple[float, Move]] = []
        self.gripper_closed = False
        self.commands = 0
        self.stopped = False
        self.closed = False
        self.grips: list[GripRecord] = []
        self._path: list[tuple[float, float, float, float, float]] = [(0.0, *self._pos.tolist(), 0.0)]

    # ------------------------------------------------------------------ state
    def now_s(self) -> float:
        return self._t

    def position(self) -> tuple[float, float, float]:
        p = self._position_at(self._t)
        return (float(p[0]), float(p[1]), float(p[2]))

    @property
    def path(self) -> NDArray[np.float64]:
        """``(K, 5)`` logged tool path up to the clock: ``(t_s, x, y, z, gripper_closed)``."""
        rows = [r for r in self._path if r[0] <= self._t + 1e-12]
        return np.asarray(rows, dtype=np.float64).reshape(-1, 5)

    def _position_at(self, t: float) -> NDArray[np.float64]:
        for t0, mv in self._pending:
            if t < t0 + mv.duration_s:
                return mv.at(t - t0) if t >= t0 else mv.start
        return self._pending[-1][1].end if self._pending else self._pos

    def _settle(self) -> None:
        """Forget moves finished by the clock."""
        done = [(t0, mv) for t0, mv in self._pending if t0 + mv.duration_s <= self._t]
        if done:
            self._pos = done[-1][1].end
            self._pending = self._pending[len(done):]

    def _fault(self) -> str:
        index = self.commands
        self.commands += 1
        if self.closed:
            return "driver closed"
        if self.stopped:
            return "gantry stopped (rebuild the driver after checking it)"
        if index in self.fail_at:
            return f"failed (injected at command {index})"
        if index in self.timeout_at:
            self._t = max(self._t, self._t_free) + self.timeout_s
            return f"timed out after {self.timeout_s:g} s (injected at command {index})"
        return ""

    # ------------------------------------------------------------------ commands
    def move_to(self, xyz_m: ArrayLike) -> GantryResult:
        fault = self._fault()
        if fault:
            return GantryResult.failure(fault, self._t)
        x, y, z = (float(v) for v in np.asarray(xyz_m, dtype=np.float64).reshape(3))
        c = self.config
        tol = TRAVEL_TOL_M
        inside = (c.travel_x_m[0] - tol <= x <= c.travel_x_m[1] + tol
                  and c.travel_y_m[0] - tol <= y <= c.travel_y_m[1] + tol and c.z_min_m - tol <= z <= c.z_max_m + tol)
        if not inside:
            return GantryResult.failure(f"target ({x:.3f}, {y:.3f}, {z:.3f}) m outside the travel", self._t)
        t0 = max(self._t, self._t_free)
        start = self._pending[-1][1].end if self._pending else self._position_at(t0)
        mv = self.motion.move(start, (x, y, z))
        self._pending.append((t0, mv))
        self._t_free = t0 + mv.duration_s
        closed = 1.0 if self.gripper_closed else 0.0
        for row in mv.sample(c.path_sample_s, t0)[1:]:
            self._path.append((float(row[0]), float(row[1]), float(row[2]), float(row[3]), closed))
        return GantryResult.success(self._t)

    def wait(self, timeout_s: float) -> GantryResult:
        fault = self._fault()
        if fault:
            return GantryResult.failure(fault, self._t)
        if self._t_free - self._t > timeout_s:
            self._t += float(timeout_s)
            self._settle()
            return GantryResult.failure(f"move not finished after {timeout_s:g} s", self._t)
        self._t = max(self._t, self._t_free)
        self._settle()
        return GantryResult.success(self._t)

    def dwell(self, duration_s: float) -> GantryResult:
        fault = self._fault()
        if fault:
            return GantryResult.failure(fault, self._t)
        self._t = max(self._t, self._t_free) + max(0.0, float(duration_s))
        self._settle()
        return GantryResult.success(self._t)

    def grip(self, close: bool) -> GantryResult:
        fault = self._fault()
        if fault:
            return GantryResult.failure(fault, self._t)
        self._t = max(self._t, self._t_free)
        self._settle()
        p = self.position()
        self._path.append((self._t, *p, 1.0 if self.gripper_closed else 0.0))
        self._t += self.config.gripper_close_s if close else self.config.gripper_open_s
        self.gripper_closed = bool(close)
        self._path.append((self._t, *p, 1.0 if close else 0.0))
        self.grips.append(GripRecord(self._t, p, bool(close)))
        return GantryResult.success(self._t)

    def stop(self) -> GantryResult:
        """Stop where the tool is at the clock: pending moves are cut, their unexecuted samples dropped."""
        if self.closed:
            return GantryResult.failure("driver closed", self._t)
        p = self._position_at(self._t)
        self._pending, self._pos, self._t_free = [], p, self._t
        self._path = [r for r in self._path if r[0] <= self._t + 1e-12]
        self.stopped = True
        return GantryResult.success(self._t)

    def close(self) -> None:
        self.closed = True
