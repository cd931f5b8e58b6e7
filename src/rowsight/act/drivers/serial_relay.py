"""USB/serial relay boards speaking a 4-byte frame protocol (LC-Technology "LCUS" style).

Protocol, one frame per relay switch::

    0xA0, channel (1–255), state (0x01 closes the relay = valve open, 0x00 opens it), checksum

with ``checksum = (0xA0 + channel + state) & 0xFF``. With ``expect_echo=True`` the board must send the same
four bytes back within ``timeout_s`` (boards with a microcontroller echo; plain LCUS boards do not: set
``expect_echo=False``, then only write errors are detected). ``close_all`` sends an "off" frame to every
channel. A missing, short or different echo, a write error or a closed port is a fault.

Needs the ``serial`` extra (``pip install "rowsight[serial]"``: pyserial), imported when a driver is built.
``port`` is anything ``serial.serial_for_url`` opens: ``/dev/ttyUSB0``, ``COM3``, ``loop://`` (a loopback that
echoes: for tests), ``socket://host:port``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from rowsight.act.drivers import exit_guard
from rowsight.act.drivers.base import DRIVERS, DriverResult, nozzle_map
from rowsight.core.errors import InputError, RowsightError

START = 0xA0


def relay_frame(channel: int, on: bool) -> bytes:
    """The 4-byte frame switching relay *channel* (1–255) on or off."""
    if not 1 <= channel <= 255:
        raise InputError(None, "a relay channel in 1..255", repr(channel))
    state = 1 if on else 0
    return bytes([START, channel, state, (START + channel + state) & 0xFF])


def _pyserial() -> Any:
    try:
        import serial
    except ImportError:
        raise RowsightError('the serial valve driver needs pyserial: pip install "rowsight[serial]"') from None
    return serial


@dataclass(frozen=True)
class SerialRelayDriverConfig:
    """Settings of :class:`SerialRelayDriver` (mirrors its constructor, less ``serial_port``)."""

    port: str = "/dev/ttyUSB0"
    channels: dict[int, int] | None = None
    baudrate: int = 9600
    timeout_s: float = 0.05
    expect_echo: bool = True


@DRIVERS.register("serial", config=SerialRelayDriverConfig)
class SerialRelayDriver:
    """A relay board on a serial port (protocol in the module docs).

    Args:
        port: Port name or pyserial URL.
        channels: Nozzle index → relay channel (1-based), or a sequence (nozzle *i* → ``channels[i]``);
            ``None``: nozzles 0–3 on channels 1–4.
        baudrate: Serial speed.
        timeout_s: How long to wait for an echo, seconds.
        expect_echo: Require the board to echo every frame.
        serial_port: An already open pyserial-like port (``write``, ``read``, ``close``,
            ``reset_input_buffer``) to use instead of opening *port*.

    Raises:
        RowsightError: pyserial is missing (naming the ``serial`` extra) or the port cannot be opened.
    """

    def __init__(
        self,
        port: str = "/dev/ttyUSB0",
        channels: Mapping[int, int] | Sequence[int] | None = None,
        baudrate: int = 9600,
        timeout_s: float = 0.05,
        expect_echo: bool = True,
        serial_port: Any = None,
    ) -> None:
        self._channels = nozzle_map({0: 1, 1: 2, 2: 3, 3: 4} if channels is None else channels, "relay channel")
        for ch in self._channels.values():
            relay_frame(ch, False)  # validates the channel
        self.expect_echo = bool(expect_echo)
        if serial_port is None:
            serial = _pyserial()
            try:
                serial_port = serial.serial_for_url(port, baudrate=baudrate, timeout=timeout_s,
                                                    write_timeout=timeout_s)
            except (serial.SerialException, ValueError, OSError) as exc:
                raise RowsightError(f"serial valve driver: cannot open {port!r}: {exc}") from None
        self._port = serial_port
        self._closed = False
        exit_guard.guard(self)  # valves off at process exit and on SIGTERM

    @property
    def nozzles(self) -> tuple[int, ...]:
        return tuple(self._channels)

    def _send(self, channel: int, on: bool) -> str:
        """Send one frame; returns the fault ('' when fine)."""
        frame = relay_frame(channel, on)
        try:
            if self.expect_echo:
                self._port.reset_input_buffer()
            written = self._port.write(frame)
            if written is not None and written != len(frame):
                return f"relay channel {channel}: wrote {written} of 4 bytes"
            if self.expect_echo:
                echo = bytes(self._port.read(len(frame)))
                if len(echo) < len(frame):
                    return f"relay channel {channel}: timed out waiting for the echo ({len(echo)} of 4 bytes)"
                if echo != frame:
                    return f"relay channel {channel}: bad echo {echo.hex()} for {frame.hex()}"
        except Exception as exc:  # pyserial raises SerialException, SerialTimeoutException, OSError, …
            return f"relay channel {channel}: {type(exc).__name__}: {exc}"
        return ""

    def set(self, nozzle: int, open: bool, t_s: float) -> DriverResult:
        if self._closed:
            return DriverResult.failure("driver closed", nozzle, t_s)
        ch = self._channels.get(nozzle)
        if ch is None:
            return DriverResult.failure(f"unknown nozzle {nozzle} (known {list(self._channels)})", nozzle, t_s)
        fault = self._send(ch, bool(open))
        return DriverResult.failure(fault, nozzle, t_s) if fault else DriverResult.success(nozzle, t_s)

    def close_all(self, t_s: float) -> DriverResult:
        if self._closed:
            return DriverResult.failure("driver closed", None, t_s)
        bad = [f for f in (self._send(ch, False) for ch in self._channels.values()) if f]
        return DriverResult.failure("; ".join(bad), None, t_s) if bad else DriverResult.success(None, t_s)

    def close(self) -> None:
        if self._closed:
            return
        for ch in self._channels.values():
            self._send(ch, False)
        try:
            self._port.close()
        except Exception:  # best effort on shutdown
            pass
        self._closed = True
        exit_guard.release(self)
