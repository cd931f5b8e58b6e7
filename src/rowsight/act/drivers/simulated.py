"""A simulated valve driver: records every command and can inject faults."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from rowsight.act.drivers.base import DRIVERS, DriverResult
from rowsight.core.errors import InputError


@dataclass(frozen=True)
class DriverRecord:
    """One command a :class:`SimulatedDriver` received.

    Attributes:
        index: Command number, from 0 (``set`` and ``close_all`` each count one).
        t_s: The command's time stamp, seconds.
        nozzle: The nozzle, or -1 for ``close_all``.
        open: The state asked for.
        ok: Whether it succeeded.
        reason: The fault, when it did not.
    """

    index: int
    t_s: float
    nozzle: int
    open: bool
    ok: bool
    reason: str = ""


@dataclass(frozen=True)
class SimulatedDriverConfig:
    """Settings of :class:`SimulatedDriver` (mirrors its constructor)."""

    nozzles: tuple[int, ...] = (0, 1, 2, 3)
    fail_at: tuple[int, ...] = ()
    timeout_at: tuple[int, ...] = ()
    fault_probability: float = 0.0
    timeout_probability: float = 0.0
    seed: int = 0


@DRIVERS.register("simulated", config=SimulatedDriverConfig)
class SimulatedDriver:
    """Keeps valve states in memory and records every command with its time stamp.

    Faults are injected by command number or at random (seeded): a *failed* command leaves the valve as
    it was; a *timed-out* command was sent but not acknowledged, and this simulation applies it (a real
    valve may or may not have switched). Both return ``ok=False``.

    Args:
        nozzles: Nozzle indices.
        fail_at: Command numbers that fail.
        timeout_at: Command numbers that time out.
        fault_probability: Probability that any other command fails.
        timeout_probability: Probability that any other command times out.
        seed: Seed of the random faults.
    """

    def __init__(
        self,
        nozzles: Sequence[int] = (0, 1, 2, 3),
        fail_at: Sequence[int] = (),
        timeout_at: Sequence[int] = (),
        fault_probability: float = 0.0,
        timeout_probability: float = 0.0,
        seed: int = 0,
    ) -> None:
        self._nozzles = tuple(int(n) for n in nozzles)
        if not self._nozzles or len(set(self._nozzles)) != len(self._nozzles):
            raise InputError(None, "SimulatedDriver nozzles: distinct indices", repr(nozzles))
        for name, p in (("fault_probability", fault_probability), ("timeout_probability", timeout_probability)):
            if not 0.0 <= p <= 1.0:
                raise InputError(None, f"SimulatedDriver {name} in [0, 1]", repr(p))
        self.fail_at, self.timeout_at = frozenset(fail_at), frozenset(timeout_at)
        self.fault_probability, self.timeout_probability = float(fault_probability), float(timeout_probability)
        self._rng = np.random.default_rng(seed)
        self.state: dict[int, bool] = {n: False for n in self._nozzles}
        self.records: list[DriverRecord] = []
        self.closed = False

    @property
    def nozzles(self) -> tuple[int, ...]:
        return self._nozzles

    def _fault(self, index: int) -> str:
        u = float(self._rng.random())  # drawn for every command, so faults do not shift other draws
        if index in self.fail_at:
            return f"failed (injected at command {index})"
        if index in self.timeout_at:
            return f"timed out (injected at command {index})"
        if u < self.fault_probability:
            return "failed (random fault)"
        if u < self.fault_probability + self.timeout_probability:
            return "timed out (random fault)"
        return ""

    def _record(self, t_s: float, nozzle: int, open_: bool, reason: str) -> DriverResult:
        self.records.append(DriverRecord(len(self.records), float(t_s), nozzle, open_, not reason, reason))
        n = None if nozzle < 0 else nozzle
        return DriverResult.failure(reason, n, t_s) if reason else DriverResult.success(n, t_s)

    def set(self, nozzle: int, open: bool, t_s: float) -> DriverResult:
        index = len(self.records)
        fault = self._fault(index)
        if self.closed:
            return self._record(t_s, nozzle, open, "driver closed")
        if nozzle not in self.state:
            return self._record(t_s, nozzle, open, f"unknown nozzle {nozzle} (known {list(self._nozzles)})")
        if not fault or fault.startswith("timed out"):
            self.state[nozzle] = bool(open)
        return self._record(t_s, nozzle, open, fault)

    def close_all(self, t_s: float) -> DriverResult:
        index = len(self.records)
        fault = self._fault(index)
        if self.closed:
            return self._record(t_s, -1, False, "driver closed")
        if not fault or fault.startswith("timed out"):
            self.state = {n: False for n in self._nozzles}
        return self._record(t_s, -1, False, fault)

    def close(self) -> None:
        if not self.closed:
            self.state = {n: False for n in self._nozzles}
            self.closed = True

    def open_nozzles(self) -> tuple[int, ...]:
        """Nozzles whose valve is open now."""
        return tuple(n for n, s in self.state.items() if s)
