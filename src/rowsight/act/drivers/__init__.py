"""Valve drivers behind a small Protocol (:mod:`.base`): simulated, GPIO relays, serial relay boards.

Importing this package registers the built-in drivers in :data:`DRIVERS`; the GPIO and serial ones import
their libraries (the ``gpio`` and ``serial`` extras) only when built.
"""

from rowsight.act.drivers.base import DRIVERS, DriverResult, ValveDriver, create_driver
from rowsight.act.drivers.gpio import GpioRelayDriver, GpioRelayDriverConfig
from rowsight.act.drivers.safety import SafeValveBank, ValveFault
from rowsight.act.drivers.serial_relay import SerialRelayDriver, SerialRelayDriverConfig, relay_frame
from rowsight.act.drivers.simulated import DriverRecord, SimulatedDriver, SimulatedDriverConfig

__all__ = [
    "DRIVERS",
    "DriverRecord",
    "DriverResult",
    "GpioRelayDriver",
    "GpioRelayDriverConfig",
    "SafeValveBank",
    "SerialRelayDriver",
    "SerialRelayDriverConfig",
    "SimulatedDriver",
    "SimulatedDriverConfig",
    "ValveDriver",
    "ValveFault",
    "create_driver",
    "relay_frame",
]
