"""The valve-driver plug point: a small Protocol, its registry and the result of a command.

A driver switches the valves of a spray boom; it never decides what to spray (the planner does) and never
asks the ledger. Every command returns a :class:`DriverResult`; a fault (a timeout, a hardware error, an
unknown nozzle, a closed driver) is a result with ``ok=False`` and a reason, never an exception and never
dropped. Wrap a driver in :class:`~rowsight.act.drivers.safety.SafeValveBank` to stop spraying safely on
the first fault.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

from rowsight.core.errors import InputError
from rowsight.core.registry import Registry


class ToolCommand(Protocol):
    """One tool state change (``rowsight.act.spray.ValveCommand`` is one).

    ``t_s`` is when the treatment starts or stops on the ground, ``command_t_s`` when to send the command
    (seconds); ``nozzle`` the tool (nozzle, gripper, arm nozzle) index; ``plant_id`` the plant it acts for
    (-1 for none); ``action`` ``"open"`` or ``"close"``.
    """

    @property
    def t_s(self) -> float: ...

    @property
    def command_t_s(self) -> float: ...

    @property
    def nozzle(self) -> int: ...

    @property
    def plant_id(self) -> int: ...

    @property
    def action(self) -> str: ...


@dataclass(frozen=True)
class DriverResult:
    """The outcome of one driver command.

    Attributes:
        ok: The command was carried out (and acknowledged, where the hardware acknowledges).
        reason: Why not, when ``ok`` is false (one line); empty otherwise.
        nozzle: The nozzle commanded, or ``None`` for a command to all of them.
        t_s: The command's time stamp, seconds.
    """

    ok: bool
    reason: str = ""
    nozzle: int | None = None
    t_s: float | None = None

    @staticmethod
    def success(nozzle: int | None = None, t_s: float | None = None) -> DriverResult:
        return DriverResult(True, "", nozzle, t_s)

    @staticmethod
    def failure(reason: str, nozzle: int | None = None, t_s: float | None = None) -> DriverResult:
        return DriverResult(False, reason, nozzle, t_s)


@runtime_checkable
class ValveDriver(Protocol):
    """Switches the valves of one boom.

    ``nozzles`` lists the nozzle indices it drives (``Nozzle.index``). Commands are sent when called; the
    ``t_s`` argument is the time stamp the caller sends them at (for logs and simulation), seconds.
    """

    @property
    def nozzles(self) -> tuple[int, ...]:
        """The nozzle indices this driver switches."""
        ...

    def set(self, nozzle: int, open: bool, t_s: float) -> DriverResult:
        """Open (``True``) or close one valve."""
        ...

    def close_all(self, t_s: float) -> DriverResult:
        """Close every valve; ``ok`` only when all closed."""
        ...

    def close(self) -> None:
        """Close every valve (best effort) and release the hardware; later commands fail. Idempotent."""
        ...


DRIVERS: Registry[ValveDriver] = Registry("valve driver")


def create_driver(name: str, **kwargs: Any) -> ValveDriver:
    """Build a registered driver (``simulated``, ``gpio``, ``serial``) with its constructor's arguments.

    Raises:
        UnknownNameError: An unknown name (the message lists the known ones).
    """
    import rowsight.act.drivers  # noqa: F401  (registers the built-in drivers)

    return DRIVERS.create(name, **kwargs)


def nozzle_map(mapping: Mapping[int, int] | Sequence[int], what: str) -> dict[int, int]:
    """``nozzle → pin/channel`` from a mapping or a sequence (nozzle *i* → ``seq[i]``), validated."""
    items = dict(mapping) if isinstance(mapping, Mapping) else dict(enumerate(mapping))
    if not items:
        raise InputError(None, f"at least one nozzle → {what}", "none")
    out = {}
    for n, v in items.items():
        if isinstance(n, bool) or isinstance(v, bool) or int(n) != n or int(v) != v or n < 0 or v < 0:
            raise InputError(None, f"non-negative integer nozzle → {what} pairs", f"{n!r} → {v!r}")
        out[int(n)] = int(v)
    if len(set(out.values())) != len(out):
        raise InputError(None, f"one {what} per nozzle", f"{what}s {sorted(out.values())}")
    return out
