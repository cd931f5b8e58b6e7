"""The gantry-driver plug point: a small Protocol, its registry and the result of a command.

A gantry driver moves the tool tip and opens or closes the gripper; it never decides what to pick (the plan
and the state machine do) and never asks the ledger. Like the valve drivers (:mod:`rowsight.act.drivers.base`)
every command returns a result: a fault (a timeout, a controller error or alarm, a position outside the
travel, a closed driver) is a :class:`GantryResult` with ``ok=False`` and a one-line reason, never an
exception and never dropped. Positions are tool-tip positions in the gantry frame, metres; times are the
driver's clock (simulated or monotonic), seconds.

``move_to`` may return before the move is done (a real controller buffers it); ``wait`` blocks until the
gantry is at rest. ``grip`` returns once the jaws are closed or open (its duration included).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

from numpy.typing import ArrayLike

from rowsight.core.registry import Registry


@dataclass(frozen=True)
class GantryResult:
    """The outcome of one gantry command.

    Attributes:
        ok: Carried out (and acknowledged by the controller).
        reason: Why not, when ``ok`` is false (one line); empty otherwise.
        t_s: The driver's clock when the command returned, seconds.
    """

    ok: bool
    reason: str = ""
    t_s: float = 0.0

    @staticmethod
    def success(t_s: float) -> GantryResult:
        return GantryResult(True, "", float(t_s))

    @staticmethod
    def failure(reason: str, t_s: float) -> GantryResult:
        return GantryResult(False, reason, float(t_s))


@runtime_checkable
class GantryDriver(Protocol):
    """Moves one XYZ gantry and its gripper."""

    def now_s(self) -> float:
        """The driver's clock, seconds."""
        ...

    def position(self) -> tuple[float, float, float]:
        """The tool tip's last known position ``(x, y, z)``, metres."""
        ...

    def move_to(self, xyz_m: ArrayLike) -> GantryResult:
        """Start a straight, time-optimal move of the tool tip to *xyz_m* (``(3,)`` metres)."""
        ...

    def wait(self, timeout_s: float) -> GantryResult:
        """Block until every commanded move is finished (``ok``) or *timeout_s* seconds passed (a fault)."""
        ...

    def dwell(self, duration_s: float) -> GantryResult:
        """Hold still for *duration_s* seconds (camera settle and capture)."""
        ...

    def grip(self, close: bool) -> GantryResult:
        """Close (``True``) or open the jaws; returns when they have moved."""
        ...

    def stop(self) -> GantryResult:
        """Stop every axis now (feed hold, then abort); later moves fail until the driver is rebuilt."""
        ...

    def close(self) -> None:
        """Release the hardware (best effort, idempotent); later commands fail."""
        ...


GANTRIES: Registry[GantryDriver] = Registry("gantry driver")


def create_gantry(name: str, **kwargs: Any) -> GantryDriver:
    """Build a registered gantry driver (``simulated``, ``grbl``) with its constructor's arguments.

    Raises:
        UnknownNameError: An unknown name (the message lists the known ones).
    """
    import rowsight.act.weeding.gantry  # noqa: F401  (registers the built-in drivers)

    return GANTRIES.create(name, **kwargs)
