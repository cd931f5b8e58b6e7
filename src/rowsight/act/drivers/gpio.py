"""Relay boards on Raspberry Pi (or other gpiozero-supported) GPIO pins: one ``OutputDevice`` per nozzle.

Needs the ``gpio`` extra (``pip install "rowsight[gpio]"``: gpiozero and, on a Pi 5, lgpio); it is imported
when a driver is built, not before. ``pin_factory="mock"`` uses gpiozero's ``MockFactory`` (no hardware:
for tests and dry runs).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from rowsight.act.drivers import exit_guard
from rowsight.act.drivers.base import DRIVERS, DriverResult, nozzle_map
from rowsight.core.errors import RowsightError

DEFAULT_PINS = {0: 17, 1: 27, 2: 22, 3: 23}  # nozzle → BCM pin (a common 4-relay HAT wiring)


def _gpiozero() -> Any:
    try:
        import gpiozero
    except ImportError:
        raise RowsightError(
            'the gpio valve driver needs gpiozero: pip install "rowsight[gpio]"'
        ) from None
    return gpiozero


@dataclass(frozen=True)
class GpioRelayDriverConfig:
    """Settings of :class:`GpioRelayDriver` (mirrors its constructor)."""

    pins: dict[int, int] | None = None
    active_high: bool = True
    pin_factory: Any = None


@DRIVERS.register("gpio", config=GpioRelayDriverConfig)
class GpioRelayDriver:
    """One GPIO output per nozzle, driving a relay or MOSFET that powers the valve.

    Args:
        pins: Nozzle index → GPIO pin (BCM numbering), or a sequence (nozzle *i* → ``pins[i]``);
            ``None``: :data:`DEFAULT_PINS`.
        active_high: ``True`` when a high pin opens the valve; ``False`` for active-low relay boards.
        pin_factory: gpiozero pin factory: ``None`` for gpiozero's default, ``"mock"`` for its
            ``MockFactory`` (no hardware), or a factory object.

    Raises:
        RowsightError: gpiozero is not installed (the message names the ``gpio`` extra).
        InputError: Bad pin numbers.
    """

    def __init__(
        self,
        pins: Mapping[int, int] | Sequence[int] | None = None,
        active_high: bool = True,
        pin_factory: Any = None,
    ) -> None:
        self._pins = nozzle_map(DEFAULT_PINS if pins is None else pins, "GPIO pin")
        gz = _gpiozero()
        if pin_factory == "mock":
            from gpiozero.pins.mock import MockFactory

            pin_factory = MockFactory()
        self._devices: dict[int, Any] = {}
        try:
            for n, pin in self._pins.items():
                self._devices[n] = gz.OutputDevice(pin, active_high=active_high, initial_value=False,
                                                   pin_factory=pin_factory)
        except Exception as exc:  # gpiozero raises its own hierarchy (BadPinFactory, PinInvalidPin, …)
            self.close()
            raise RowsightError(f"gpio valve driver: cannot set up pins {self._pins}: {exc}") from None
        self._closed = False
        exit_guard.guard(self)  # valves off at process exit and on SIGTERM

    @property
    def nozzles(self) -> tuple[int, ...]:
        return tuple(self._pins)

    @property
    def devices(self) -> dict[int, Any]:
        """Nozzle index → gpiozero ``OutputDevice`` (for tests and diagnostics)."""
        return dict(self._devices)

    def set(self, nozzle: int, open: bool, t_s: float) -> DriverResult:
        if self._closed:
            return DriverResult.failure("driver closed", nozzle, t_s)
        dev = self._devices.get(nozzle)
        if dev is None:
            return DriverResult.failure(f"unknown nozzle {nozzle} (known {list(self._pins)})", nozzle, t_s)
        try:
            dev.on() if open else dev.off()
        except Exception as exc:  # a pin that fails to switch is a fault, reported, never dropped
            return DriverResult.failure(f"GPIO pin {self._pins[nozzle]}: {exc}", nozzle, t_s)
        return DriverResult.success(nozzle, t_s)

    def close_all(self, t_s: float) -> DriverResult:
        if self._closed:
            return DriverResult.failure("driver closed", None, t_s)
        bad = [r.reason for r in (self.set(n, False, t_s) for n in self._pins) if not r.ok]
        return DriverResult.failure("; ".join(bad), None, t_s) if bad else DriverResult.success(None, t_s)

    def close(self) -> None:
        for dev in self._devices.values():
            try:
                dev.off()
                dev.close()
            except Exception:  # best effort on shutdown; the pins are released either way
                pass
        self._devices = {}
        self._closed = True
        exit_guard.release(self)
