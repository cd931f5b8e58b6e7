"""What a :class:`~rowsight.act.session.TreatmentSession` needs of a planner and of an actuator.

A *planner* turns the robot pose and the plants in view into claims and tool commands, frame by frame
(``rowsight.act.spray.SprayPlanner`` today; a gantry pick list and an arm nozzle path next). An *actuator*
carries the commands out and reports each one (``rowsight.act.drivers.SafeValveBank`` today: it closes every
valve on its first fault and refuses opens after it).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any, Protocol, runtime_checkable

from rowsight.act.drivers.base import ToolCommand
from rowsight.core.tracks import Tracks
from rowsight.core.transforms import Pose2D


class PlanStepLike(Protocol):
    """What a planner decided at one frame (``rowsight.act.spray.PlanStep`` is one).

    ``claims``: plants to claim in the ledger before any command of this step is sent; ``events``: the tool
    commands due before the next frame; ``completed``/``interrupted``: plants whose treatment ended, fully
    or cut short (treated: never again); ``released``: claims forgotten before any treatment reached them;
    ``speed_mps``: signed ground speed, m/s.
    """

    @property
    def claims(self) -> Sequence[int]: ...

    @property
    def events(self) -> Sequence[ToolCommand]: ...

    @property
    def completed(self) -> Sequence[int]: ...

    @property
    def interrupted(self) -> Sequence[int]: ...

    @property
    def released(self) -> Sequence[int]: ...

    @property
    def speed_mps(self) -> float: ...


@runtime_checkable
class TreatmentPlanner(Protocol):
    """Plans one kind of treatment (``kind`` is the ledger's treatment kind)."""

    @property
    def kind(self) -> str: ...

    def step(self, t_s: float, T_field_robot: Pose2D, tracks: Tracks,
             is_treated: Callable[[int], bool]) -> PlanStepLike:
        """Plan the frame at *t_s* (seconds) for the robot at *T_field_robot* and the plants in *tracks*."""
        ...

    def abort(self, t_s: float) -> tuple[int, ...]:
        """Stop treating at *t_s*; returns the plants whose treatment had begun or was claimed."""
        ...

    def state_dict(self) -> dict[str, Any]:
        """Everything needed to resume (JSON-serialisable)."""
        ...

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        """Resume from :meth:`state_dict`."""
        ...


class CommandResult(Protocol):
    """The outcome of one command (``rowsight.act.drivers.DriverResult`` is one)."""

    @property
    def ok(self) -> bool: ...

    @property
    def reason(self) -> str: ...


class ActuatorFault(Protocol):
    """The first fault of an actuator (``rowsight.act.drivers.ValveFault`` is one)."""

    @property
    def t_s(self) -> float: ...

    @property
    def reason(self) -> str: ...

    @property
    def plant_ids(self) -> tuple[int, ...]: ...


@runtime_checkable
class Actuator(Protocol):
    """Carries tool commands out, safely: after its first fault every tool is closed and opens are refused."""

    @property
    def faulted(self) -> bool: ...

    @property
    def fault(self) -> ActuatorFault | None: ...

    @property
    def open_nozzles(self) -> dict[int, int]:
        """Tool index → plant id of the treatments it believes running."""
        ...

    def apply(self, commands: Sequence[ToolCommand]) -> Sequence[CommandResult]:
        """Send each command in order; one result per command."""
        ...

    def close_all(self, t_s: float) -> CommandResult:
        """Close every tool (stop every treatment) at *t_s*, seconds."""
        ...

    def close(self) -> None:
        """Close every tool and release the hardware (idempotent)."""
        ...


__all__ = ["Actuator", "ActuatorFault", "CommandResult", "PlanStepLike", "ToolCommand", "TreatmentPlanner"]
