"""``SafeValveBank``: a driver wrapper that stops spraying safely on the first fault.

On the first failed command (open or close) the bank tries to close every valve (``close_all``, then each
valve on its own if that fails too), marks itself faulted and keeps a :class:`ValveFault` naming the plants
whose pulses were open or being opened, so the app can record them in the ledger as ``failed`` (together
with ``SprayPlanner.abort``, which knows every plant whose pass had begun). A faulted bank refuses every
open (the command is not sent) and still sends closes. It stays faulted until :meth:`SafeValveBank.reset`.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

from rowsight.act.drivers.base import DriverResult, ToolCommand, ValveDriver


@dataclass(frozen=True)
class ValveFault:
    """The first fault of a :class:`SafeValveBank`.

    Attributes:
        t_s: Time stamp of the failed command, seconds.
        nozzle: Its nozzle (``None`` for a close-all).
        reason: The driver's reason.
        plant_ids: Plants whose pulses were open, or being opened, on any valve (sorted, ≥ 0).
        closed_all: Whether every valve was then closed successfully.
        close_reason: Why closing them failed, when it did.
    """

    t_s: float
    nozzle: int | None
    reason: str
    plant_ids: tuple[int, ...]
    closed_all: bool
    close_reason: str = ""


class SafeValveBank:
    """Sends valve commands through *driver*; on the first fault closes everything and refuses opens.

    Args:
        driver: Any :class:`ValveDriver`.
    """

    def __init__(self, driver: ValveDriver) -> None:
        self.driver = driver
        self.fault: ValveFault | None = None
        self._open: dict[int, int] = {}  # nozzle → plant id of the pulse it opened for

    @property
    def faulted(self) -> bool:
        return self.fault is not None

    @property
    def open_nozzles(self) -> dict[int, int]:
        """Nozzle → plant id of the pulses the bank believes open."""
        return dict(self._open)

    def set(self, nozzle: int, open: bool, t_s: float, plant_id: int = -1) -> DriverResult:
        """Open or close one valve (an open is refused once faulted)."""
        if open and self.fault is not None:
            return DriverResult.failure(f"valve bank faulted ({self.fault.reason}); open refused", nozzle, t_s)
        result = self.driver.set(nozzle, open, t_s)
        if result.ok:
            if open:
                self._open[nozzle] = plant_id
            else:
                self._open.pop(nozzle, None)
        elif self.fault is None:
            self._trip(t_s, nozzle, result.reason, plant_id if open else -1)
        return result

    def apply(self, commands: Iterable[ToolCommand]) -> list[DriverResult]:
        """Send each command (at its ``command_t_s``) in order; one result per command."""
        return [self.set(c.nozzle, c.action == "open", c.command_t_s, c.plant_id) for c in commands]

    def close_all(self, t_s: float) -> DriverResult:
        """Close every valve (a failure trips the bank like any other)."""
        result = self.driver.close_all(t_s)
        if result.ok:
            self._open.clear()
        elif self.fault is None:
            self._trip(t_s, None, result.reason, -1)
        return result

    def close(self) -> None:
        """Close the valves and the driver."""
        self.driver.close()
        self._open.clear()

    def reset(self) -> None:
        """Clear the fault (after an operator checked the hardware)."""
        self.fault = None

    def _trip(self, t_s: float, nozzle: int | None, reason: str, plant_id: int) -> None:
        plants = {p for p in self._open.values() if p >= 0}
        if plant_id >= 0:
            plants.add(plant_id)
        res = self.driver.close_all(t_s)
        reasons = [] if res.ok else [res.reason]
        if not res.ok:  # close them one by one
            singles = [self.driver.set(n, False, t_s) for n in self.driver.nozzles]
            reasons += [r.reason for r in singles if not r.ok]
            ok = all(r.ok for r in singles)
        else:
            ok = True
        if ok:
            self._open.clear()
        self.fault = ValveFault(t_s, nozzle, reason, tuple(sorted(plants)), ok, "; ".join(reasons) if not ok else "")
