"""A GRBL-class CNC controller (GRBL 1.1, grblHAL, FluidNC) driving the gantry: G-code over a serial port.

Protocol (the subset used)::

    start:   "\\r\\n\\r\\n" (wake), then "$H" (homing) when home=True, then "G21 G90 G94" (mm, absolute, mm/min)
    move:    "G1 X<mm> Y<mm> Z<mm> F<mm/min>"          → "ok" | "error:N" | "ALARM:N"
    wait:    "G4 P0" (its "ok" comes once every buffered move is done), then "?" (real-time, no newline)
             polled until → "<Idle|WPos:x,y,z|...>" (or MPos with WCO). The dwell closes GRBL's race in which
             a status poll right after a move's "ok" still reads Idle (the block is planned, not started)
    grip:    gripper_close_gcode / gripper_open_gcode (default "M3 S1000" / "M5": a spindle-enable output
             wired to the gripper's valve or driver), then "G4 P<s>" (dwell while the jaws move)
    dwell:   "G4 P<s>"
    stop:    "!" (feed hold), then "\\x18" (soft reset; GRBL answers with its banner and, when it was
             moving, ALARM:3 — homing again is needed)

Coordinates are the gantry frame in millimetres in the controller's **work** coordinates: set G54 once
(``G10 L20 P1 X0 Y0 Z0`` with the tool tip at the gantry origin) so that work zero is the gantry origin.
The feed of each move is the fastest vector speed at which no axis exceeds its limit of
:class:`~rowsight.act.weeding.config.GantryConfig` (GRBL's own ``$110``–``$112`` and acceleration settings
still apply; set them to the config's values so that the simulated times match).

Every reply line is read until ``ok``, ``error:N`` or ``ALARM:N``; other lines (``[MSG:…]``, status reports,
the banner) are skipped. An error, an alarm, a timeout or a serial exception is a fault result; an alarm
also marks the driver faulted (every later command fails until it is rebuilt and homed again).

Needs the ``serial`` extra (``pip install "rowsight[serial]"``: pyserial), imported when a driver is built
without an open port.
"""

from __future__ import annotations

import re
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from rowsight.act.weeding.config import GantryConfig
from rowsight.act.weeding.gantry.base import GANTRIES, GantryResult
from rowsight.core.config import bounded, check_fields
from rowsight.core.errors import RowsightError

#: A few GRBL 1.1 error and alarm codes, for messages.
GRBL_ERRORS: Mapping[int, str] = MappingProxyType({
    1: "expected command letter", 2: "bad number format", 3: "invalid $ statement", 9: "G-code locked out during alarm",
    15: "target exceeds machine travel", 20: "unsupported command", 22: "feed rate not set", 33: "invalid target",
})
GRBL_ALARMS: Mapping[int, str] = MappingProxyType({
    1: "hard limit", 2: "soft limit", 3: "reset while in motion", 4: "probe fail", 6: "homing fail: reset",
    7: "homing fail: door", 8: "homing fail: pull-off", 9: "homing fail: no switch",
})
_STATUS = re.compile(r"<([A-Za-z]+)[^|>]*((?:\|[^>]*)?)>")


def _pyserial() -> Any:
    try:
        import serial
    except ImportError:
        raise RowsightError('the grbl gantry driver needs pyserial: pip install "rowsight[serial]"') from None
    return serial


def describe(line: str) -> str:
    """``"error:9"`` → ``"error:9 (G-code locked out during alarm)"``; other lines unchanged."""
    kind, _, code = line.partition(":")
    table: Mapping[int, str] = GRBL_ERRORS if kind == "error" else GRBL_ALARMS if kind == "ALARM" else {}
    try:
        text = table.get(int(code), "")
    except ValueError:
        text = ""
    return f"{line} ({text})" if text else line


@dataclass(frozen=True)
class GrblGantryConfig:
    """Settings of :class:`GrblGantry` (mirrors its constructor, less the runtime arguments)."""

    port: str = "/dev/ttyUSB0"
    baudrate: int = 115200
    timeout_s: float = bounded(2.0, gt=0, le=600.0, unit="s")
    homing_timeout_s: float = bounded(60.0, gt=0, le=600.0, unit="s")
    home: bool = True
    gripper_close_gcode: str = "M3 S1000"
    gripper_open_gcode: str = "M5"
    poll_s: float = bounded(0.05, gt=0, le=10.0, unit="s")
    startup_s: float = bounded(2.0, ge=0, le=60.0, unit="s")

    def __post_init__(self) -> None:
        check_fields(self, "GrblGantryConfig")


@GANTRIES.register("grbl", config=GrblGantryConfig)
class GrblGantry:
    """The gantry behind a GRBL-class controller (protocol in the module docs).

    Args:
        port: Port name or pyserial URL (``/dev/ttyACM0``, ``socket://host:port``).
        baudrate: Serial speed (GRBL: 115200).
        timeout_s: Longest wait for a reply to one line, seconds.
        homing_timeout_s: Longest wait for ``$H``, seconds.
        home: Home (``$H``) when built; without it a controller in alarm refuses moves (``error:9``).
        gripper_close_gcode, gripper_open_gcode: The gripper's commands.
        poll_s: Interval of ``?`` status polls while waiting, seconds.
        startup_s: Wait after opening the port (an Arduino resets on open), seconds.
        gantry: Speed limits and gripper times (``None``: the defaults).
        serial_port: An open pyserial-like port (``write``, ``readline``, ``in_waiting``, ``close``,
            ``reset_input_buffer``) to use instead of opening *port*.
        clock, sleep: Time source and sleep (tests pass simulated ones).

    Raises:
        RowsightError: pyserial is missing (naming the ``serial`` extra) or the port cannot be opened.
    """

    def __init__(self, port: str = "/dev/ttyUSB0", baudrate: int = 115200, timeout_s: float = 2.0,
                 homing_timeout_s: float = 60.0, home: bool = True, gripper_close_gcode: str = "M3 S1000",
                 gripper_open_gcode: str = "M5", poll_s: float = 0.05, startup_s: float = 2.0,
                 gantry: GantryConfig | None = None, serial_port: Any = None,
                 clock: Callable[[], float] = time.monotonic, sleep: Callable[[float], None] = time.sleep) -> None:
        self.settings = GrblGantryConfig(port, baudrate, timeout_s, homing_timeout_s, home, gripper_close_gcode,
                                         gripper_open_gcode, poll_s, startup_s)
        self.config = gantry if gantry is not None else GantryConfig()
        self._clock, self._sleep = clock, sleep
        if serial_port is None:
            serial = _pyserial()
            try:
                serial_port = serial.serial_for_url(port, baudrate=baudrate, timeout=poll_s, write_timeout=timeout_s)
            except (serial.SerialException, ValueError, OSError) as exc:
                raise RowsightError(f"grbl gantry driver: cannot open {port!r}: {exc}") from None
        self._port = serial_port
        self._pos = tuple(float(v) for v in self.config.home_xyz_m)
        self._target = self._pos  # the last commanded position (the start of the next move's feed)
        self._wco = (0.0, 0.0, 0.0)
        self.fault = ""
        self.closed = False
        self.sent: list[str] = []
        self.startup = self._start()

    # ------------------------------------------------------------------ low level
    def _write(self, data: bytes) -> str:
        try:
            self._port.write(data)
        except Exception as exc:  # SerialException, SerialTimeoutException, OSError
            return f"serial write failed: {type(exc).__name__}: {exc}"
        return ""

    def _readline(self) -> str:
        raw = self._port.readline()
        return bytes(raw).decode("ascii", errors="replace").strip() if raw else ""

    def _send(self, line: str, timeout_s: float | None = None) -> GantryResult:
        """Send one line and wait for its ``ok`` (a fault result otherwise)."""
        if self.closed:
            return GantryResult.failure("driver closed", self.now_s())
        if self.fault:
            return GantryResult.failure(f"controller faulted ({self.fault}); rebuild the driver", self.now_s())
        self.sent.append(line)
        bad = self._write((line + "\n").encode("ascii"))
        if bad:
            return GantryResult.failure(bad, self.now_s())
        deadline = self._clock() + (self.settings.timeout_s if timeout_s is None else timeout_s)
        try:
            while True:
                reply = self._readline()
                if reply == "ok":
                    return GantryResult.success(self.now_s())
                if reply.startswith("error:"):
                    return GantryResult.failure(f"{line!r}: {describe(reply)}", self.now_s())
                if reply.startswith("ALARM:"):
                    self.fault = describe(reply)
                    return GantryResult.failure(f"{line!r}: {self.fault}", self.now_s())
                if reply.startswith("<"):
                    self._parse_status(reply)
                if not reply:
                    if self._clock() > deadline:
                        return GantryResult.failure(f"{line!r}: no reply within the timeout", self.now_s())
                    self._sleep(self.settings.poll_s)
        except Exception as exc:
            return GantryResult.failure(f"{line!r}: serial read failed: {type(exc).__name__}: {exc}", self.now_s())

    def _parse_status(self, line: str) -> str:
        """Update the position from a status report; returns the machine state (``Idle``, ``Run``, …)."""
        m = _STATUS.match(line)
        if m is None:
            return ""
        fields = dict(f.split(":", 1) for f in m.group(2).split("|") if ":" in f)
        try:
            if "WCO" in fields:
                self._wco = tuple(float(v) for v in fields["WCO"].split(",")[:3])  # type: ignore[assignment]
            if "WPos" in fields:
                mm = [float(v) for v in fields["WPos"].split(",")[:3]]
            elif "MPos" in fields:
                mm = [float(v) - w for v, w in zip(fields["MPos"].split(",")[:3], self._wco, strict=False)]
            else:
                mm = []
        except ValueError:
            mm = []
        if len(mm) == 3:
            self._pos = (mm[0] / 1000.0, mm[1] / 1000.0, mm[2] / 1000.0)
        return m.group(1)

    def _start(self) -> GantryResult:
        self._write(b"\r\n\r\n")
        self._sleep(self.settings.startup_s)
        try:
            self._port.reset_input_buffer()
        except Exception:  # a port without an input buffer to flush
            pass
        res = self._send("$H", self.settings.homing_timeout_s) if self.settings.home else GantryResult.success(0.0)
        if res.ok:
            res = self._send("G21 G90 G94")
        if res.ok:  # learn where homing left the tool
            res = self.wait(self.settings.homing_timeout_s)
            self._target = self._pos
        if not res.ok:  # a controller that did not start cleanly is never moved
            self.fault = self.fault or f"start-up failed: {res.reason}"
        return res

    # ------------------------------------------------------------------ protocol
    def now_s(self) -> float:
        return float(self._clock())

    def position(self) -> tuple[float, float, float]:
        return (float(self._pos[0]), float(self._pos[1]), float(self._pos[2]))

    def feed_mm_per_min(self, start: ArrayLike, end: ArrayLike) -> float:
        """Fastest vector feed from *start* to *end* (metres) at which no axis exceeds its speed limit."""
        d = np.asarray(end, dtype=np.float64) - np.asarray(start, dtype=np.float64)
        n = float(np.linalg.norm(d))
        if n == 0:
            return 60_000.0 * self.config.max_speed_xy_mps
        u = np.abs(d) / n
        v = min(vmax / ui for vmax, ui in zip(self.config.max_velocity, u, strict=True) if ui > 1e-12)
        return 60_000.0 * v

    def move_to(self, xyz_m: ArrayLike) -> GantryResult:
        p = np.asarray(xyz_m, dtype=np.float64).reshape(3)
        if not np.isfinite(p).all():
            return GantryResult.failure(f"non-finite target {p.tolist()}", self.now_s())
        feed = self.feed_mm_per_min(self._target, p)
        x, y, z = (1000.0 * p).tolist()
        res = self._send(f"G1 X{x:.3f} Y{y:.3f} Z{z:.3f} F{feed:.0f}")
        if res.ok:
            self._target = (float(p[0]), float(p[1]), float(p[2]))
        return res

    def wait(self, timeout_s: float) -> GantryResult:
        if self.closed or self.fault:
            return GantryResult.failure("driver closed" if self.closed else f"controller faulted ({self.fault})",
                                        self.now_s())
        deadline = self._clock() + float(timeout_s)
        sync = self._send("G4 P0", float(timeout_s))
        if not sync.ok:
            return sync
        try:
            while True:
                bad = self._write(b"?")
                if bad:
                    return GantryResult.failure(bad, self.now_s())
                reply = self._readline()
                if reply.startswith("ALARM:"):
                    self.fault = describe(reply)
                    return GantryResult.failure(self.fault, self.now_s())
                state = self._parse_status(reply) if reply.startswith("<") else ""
                if state == "Idle":
                    return GantryResult.success(self.now_s())
                if state == "Alarm":
                    self.fault = "controller in alarm state"
                    return GantryResult.failure(self.fault, self.now_s())
                if self._clock() > deadline:
                    return GantryResult.failure(f"gantry not idle after {timeout_s:g} s (state {state or '?'})",
                                                self.now_s())
                self._sleep(self.settings.poll_s)
        except Exception as exc:
            return GantryResult.failure(f"status poll failed: {type(exc).__name__}: {exc}", self.now_s())

    def dwell(self, duration_s: float) -> GantryResult:
        d = max(0.0, float(duration_s))
        return self._send(f"G4 P{d:.3f}", self.settings.timeout_s + d)

    def grip(self, close: bool) -> GantryResult:
        res = self._send(self.settings.gripper_close_gcode if close else self.settings.gripper_open_gcode)
        if not res.ok:
            return res
        return self.dwell(self.config.gripper_close_s if close else self.config.gripper_open_s)

    def stop(self) -> GantryResult:
        """Feed hold, then soft reset; the controller needs homing again (the driver stays faulted)."""
        if self.closed:
            return GantryResult.failure("driver closed", self.now_s())
        bad = self._write(b"!") or self._write(b"\x18")
        self.fault = self.fault or "stopped (feed hold + soft reset)"
        if bad:
            return GantryResult.failure(bad, self.now_s())
        deadline = self._clock() + self.settings.timeout_s
        try:
            while self._clock() <= deadline:
                reply = self._readline()
                if reply.startswith("Grbl") or reply.startswith("[MSG:Reset"):
                    return GantryResult.success(self.now_s())
                if not reply:
                    self._sleep(self.settings.poll_s)
        except Exception as exc:
            return GantryResult.failure(f"reset failed: {type(exc).__name__}: {exc}", self.now_s())
        return GantryResult.failure("no banner after the soft reset", self.now_s())

    def close(self) -> None:
        """Open the gripper (best effort, unless faulted) and close the port."""
        if self.closed:
            return
        if not self.fault:
            self._send(self.settings.gripper_open_gcode)
        try:
            self._port.close()
        except Exception:  # best effort on shutdown
            pass
        self.closed = True
