"""A simulated valve driver: records every command, can inject faults, and has valve latency and jitter.

The valves switch ``open_latency_s`` / ``close_latency_s`` after the command (plus seeded Gaussian jitter),
and :attr:`SimulatedDriver.switches` records when each one really did, so a spray run can be scored on the
valves' actual timing rather than the planner's intentions (``rowsight.eval.spray``).
"""

from __future__ import annotations

import math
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
class ValveSwitch:
    """One valve of a :class:`SimulatedDriver` changing state, when it really did.

    Attributes:
        command: Number of the command that caused it (:attr:`DriverRecord.index`; -1 for :meth:`close`).
        nozzle: The nozzle.
        open: The new state.
        command_t_s: The command's time stamp, seconds.
        t_s: When the valve switched: ``command_t_s`` + the latency + jitter, never earlier than the command
            nor than the nozzle's previous switch, seconds.
    """

    command: int
    nozzle: int
    open: bool
    command_t_s: float
    t_s: float


@dataclass(frozen=True)
class SimulatedDriverConfig:
    """Settings of :class:`SimulatedDriver` (mirrors its constructor)."""

    nozzles: tuple[int, ...] = (0, 1, 2, 3)
    fail_at: tuple[int, ...] = ()
    timeout_at: tuple[int, ...] = ()
    fault_probability: float = 0.0
    timeout_probability: float = 0.0
    seed: int = 0
    open_latency_s: float = 0.0
    close_latency_s: float = 0.0
    jitter_s: float = 0.0


@DRIVERS.register("simulated", config=SimulatedDriverConfig)
class SimulatedDriver:
    """Keeps valve states in memory and records every command with its time stamp.

    Faults are injected by command number or at random (seeded): a *failed* command leaves the valve as
    it was; a *timed-out* command was sent but not acknowledged, and this simulation applies it (a real
    valve may or may not have switched). Both return ``ok=False``.

    :attr:`state` is the state last commanded. Each change of it is a :class:`ValveSwitch` in
    :attr:`switches`, at the time the valve really switched: the command's time stamp plus
    *open_latency_s* or *close_latency_s* plus a Gaussian draw of standard deviation *jitter_s* (its own
    seeded stream, so jitter does not move the random faults), clipped so that no valve switches before
    its command or before its own previous switch. Commanding a valve to the state it is in switches
    nothing.

    Args:
        nozzles: Nozzle indices.
        fail_at: Command numbers that fail.
        timeout_at: Command numbers that time out.
        fault_probability: Probability that any other command fails.
        timeout_probability: Probability that any other command times out.
        seed: Seed of the random faults and of the jitter.
        open_latency_s: Time from an open command until the spray reaches the ground, seconds (>= 0). The
            spray planner sends commands early by the boom's configured latency: set this to the same value
            for valves that behave as configured, or differently to see what a wrong configuration costs.
        close_latency_s: Time from a close command until the spray stops on the ground, seconds (>= 0).
        jitter_s: Standard deviation of the random part of every switch's latency, seconds (>= 0).
    """

    def __init__(
        self,
        nozzles: Sequence[int] = (0, 1, 2, 3),
        fail_at: Sequence[int] = (),
        timeout_at: Sequence[int] = (),
        fault_probability: float = 0.0,
        timeout_probability: float = 0.0,
        seed: int = 0,
        open_latency_s: float = 0.0,
        close_latency_s: float = 0.0,
        jitter_s: float = 0.0,
    ) -> None:
        self._nozzles = tuple(int(n) for n in nozzles)
        if not self._nozzles or len(set(self._nozzles)) != len(self._nozzles):
            raise InputError(None, "SimulatedDriver nozzles: distinct indices", repr(nozzles))
        for name, p in (("fault_probability", fault_probability), ("timeout_probability", timeout_probability)):
            if not 0.0 <= p <= 1.0:
                raise InputError(None, f"SimulatedDriver {name} in [0, 1]", repr(p))
        for name, v in (("open_latency_s", open_latency_s), ("close_latency_s", close_latency_s),
                        ("jitter_s", jitter_s)):
            if not (math.isfinite(float(v)) and float(v) >= 0.0):
                raise InputError(None, f"SimulatedDriver {name}: a finite number >= 0", repr(v))
        self.open_latency_s, self.close_latency_s = float(open_latency_s), float(close_latency_s)
        self.jitter_s = float(jitter_s)
        self._jitter_rng = np.random.default_rng([int(seed), 1])
        self.switches: list[ValveSwitch] = []
        self._last_switch_t: dict[int, float] = {}
        self._last_t = 0.0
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

    def _switch(self, command: int, nozzle: int, open_: bool, t_s: float) -> None:
        """Set one valve, recording a :class:`ValveSwitch` when its state changes."""
        if self.state[nozzle] == open_:
            return
        self.state[nozzle] = open_
        delay = (self.open_latency_s if open_ else self.close_latency_s)
        if self.jitter_s > 0:
            delay += self.jitter_s * float(self._jitter_rng.standard_normal())
        t = max(t_s + max(delay, 0.0), self._last_switch_t.get(nozzle, -math.inf))
        self._last_switch_t[nozzle] = t
        self.switches.append(ValveSwitch(command, nozzle, open_, float(t_s), float(t)))

    def _record(self, t_s: float, nozzle: int, open_: bool, reason: str) -> DriverResult:
        self._last_t = max(self._last_t, float(t_s))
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
            self._switch(index, nozzle, bool(open), float(t_s))
        return self._record(t_s, nozzle, open, fault)

    def close_all(self, t_s: float) -> DriverResult:
        index = len(self.records)
        fault = self._fault(index)
        if self.closed:
            return self._record(t_s, -1, False, "driver closed")
        if not fault or fault.startswith("timed out"):
            for n in self._nozzles:
                self._switch(index, n, False, float(t_s))
        return self._record(t_s, -1, False, fault)

    def close(self) -> None:
        """Close every valve (at the last command's time stamp) and refuse later commands."""
        if not self.closed:
            for n in self._nozzles:
                self._switch(-1, n, False, self._last_t)
            self.closed = True

    def open_nozzles(self) -> tuple[int, ...]:
        """Nozzles whose valve is open now."""
        return tuple(n for n, s in self.state.items() if s)
