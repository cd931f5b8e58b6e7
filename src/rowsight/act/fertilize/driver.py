"""The arm's driver: a small :class:`ArmDriver` protocol and :class:`SimulatedArm`.

A driver follows timed joint trajectories and switches the nozzle's solenoid valve at given times within
them (the caller sends the commands ``valve_latency_s`` early: the driver sends them when told). The
simulated arm keeps a log: the joint trajectory, the nozzle poses (FK), every valve command with the
time it takes effect (command + latency), and injects faults for tests.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rowsight.act.fertilize.arm import ArmModel


@dataclass(frozen=True)
class ArmResult:
    """What a driver call did: ``ok``, a one-line ``reason`` when not, the driver clock ``t_s`` at its end."""

    ok: bool
    t_s: float
    reason: str = ""


@runtime_checkable
class ArmDriver(Protocol):
    """A fertilizing arm with a valve."""

    def now_s(self) -> float:
        """The driver's clock (seconds)."""
        ...

    def joints(self) -> NDArray[np.float64]:
        """``(J,)`` current joint angles (radians)."""
        ...

    def follow(self, t_s: ArrayLike, q_rad: ArrayLike, valve: Sequence[tuple[float, bool]] = ()) -> ArmResult:
        """Move through ``q_rad (L, J)`` at times ``t_s (L,)`` from now; send each valve command
        ``(t from now, open)`` at its time. Returns when done, or at the first fault."""
        ...

    def valve(self, open_: bool) -> ArmResult:
        """Command the valve now."""
        ...

    def stop(self) -> ArmResult:
        """Stop the arm where it is (best effort)."""
        ...


@dataclass(frozen=True)
class ValveLog:
    """A valve command: when it was sent, when it took effect (``+ latency``), open or closed."""

    command_t_s: float
    effect_t_s: float
    open: bool


@dataclass
class SimulatedArm:
    """An ideal arm that follows every trajectory exactly (for tests and the simulated app).

    Args:
        arm: The arm model (its FK gives the logged nozzle poses).
        valve_latency_s: Delay from a valve command to its effect (seconds).
        fail_after_s: A fault at the first trajectory sample after this driver time (``None``: never).
        on_sample: ``on_sample(t_s, q_rad, valve_open)`` after every sample (a test may raise from it to
            simulate a crash).
    """

    arm: ArmModel
    valve_latency_s: float = 0.05
    fail_after_s: float | None = None
    on_sample: Callable[[float, NDArray[np.float64], bool], None] | None = None
    t: float = 0.0
    q: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    trajectory: list[tuple[float, NDArray[np.float64]]] = field(default_factory=list)
    valve_log: list[ValveLog] = field(default_factory=list)
    commanded_open: bool = False

    def __post_init__(self) -> None:
        if self.q.size == 0:
            self.q = self.arm.home_q_rad.copy()

    def now_s(self) -> float:
        return self.t

    def joints(self) -> NDArray[np.float64]:
        return self.q.copy()

    def valve(self, open_: bool) -> ArmResult:
        self.valve_log.append(ValveLog(self.t, self.t + self.valve_latency_s, open_))
        self.commanded_open = open_
        return ArmResult(True, self.t)

    def stop(self) -> ArmResult:
        return ArmResult(True, self.t)

    def follow(self, t_s: ArrayLike, q_rad: ArrayLike, valve: Sequence[tuple[float, bool]] = ()) -> ArmResult:
        ts = np.asarray(t_s, dtype=np.float64).reshape(-1)
        qs = np.asarray(q_rad, dtype=np.float64).reshape(len(ts), -1)
        t0 = self.t
        pending = sorted(valve)
        for tk, qk in zip(ts, qs, strict=True):
            while pending and pending[0][0] <= tk + 1e-12:
                tv, op = pending.pop(0)
                self.t = t0 + tv
                self.valve(op)
            self.t = t0 + float(tk)
            if self.fail_after_s is not None and self.t > self.fail_after_s:
                return ArmResult(False, self.t, "simulated arm fault")
            self.q = qk.copy()
            self.trajectory.append((self.t, self.q.copy()))
            if self.on_sample is not None:
                self.on_sample(self.t, self.q, self.commanded_open)
        for tv, op in pending:  # commands after the last sample
            self.t = max(self.t, t0 + tv)
            self.valve(op)
        return ArmResult(True, self.t)

    # ------------------------------------------------------------------ log views
    def nozzle_poses(self) -> NDArray[np.float64]:
        """``(K, 7)`` ``(t_s, x, y, z, dx, dy, dz)``: nozzle tip and spray axis at every logged sample."""
        rows = []
        for t, q in self.trajectory:
            T = self.arm.fk(q)
            rows.append([t, *T.t_m, *T.R[:, 2]])
        return np.array(rows).reshape(-1, 7)

    def spray_intervals(self) -> list[tuple[float, float]]:
        """``(start, end)`` driver times when the valve was actually open (effect times)."""
        out: list[tuple[float, float]] = []
        start: float | None = None
        for v in self.valve_log:
            if v.open and start is None:
                start = v.effect_t_s
            elif not v.open and start is not None:
                out.append((start, v.effect_t_s))
                start = None
        return out
