"""The GRBL gantry driver against a fake serial peer that answers like GRBL 1.1."""

from __future__ import annotations

import re
import sys

import pytest

from rowsight.act.weeding import (
    GANTRIES,
    GantryConfig,
    GantryDriver,
    GrblGantry,
    SimulatedGantry,
    State,
    TargetMachine,
    create_gantry,
    plan_picks,
)
from rowsight.core.errors import RowsightError, UnknownNameError
from tests.act.test_weeding_builders import FakeWrist, fake_capture, make_plants


class FakeGrbl:
    """The pyserial ``Serial`` surface (write, readline, in_waiting, reset_input_buffer, close), replying as GRBL.

    Args:
        errors: Line prefix → error code answered instead of ``ok``.
        alarms: Line prefix → alarm code answered instead of ``ok`` (the peer then reports ``Alarm``).
        busy_polls: Status polls answered ``Run`` after each move before ``Idle``.
        silent: Line prefixes never answered.
    """

    def __init__(self, errors=None, alarms=None, busy_polls=2, silent=()):
        self.errors, self.alarms, self.silent = dict(errors or {}), dict(alarms or {}), tuple(silent)
        self.busy_polls = busy_polls
        self.lines: list[str] = []
        self.realtime: list[bytes] = []
        self._buf = b""
        self._out: list[bytes] = []
        self._busy = 0
        self.pos = [0.0, 0.0, 300.0]
        self.state = "Idle"
        self.closed = False

    def _reply(self, text: str) -> None:
        self._out.append((text + "\r\n").encode())

    def write(self, data: bytes) -> int:
        for rt in (b"?", b"!", b"\x18"):
            if data == rt:
                self.realtime.append(rt)
                if rt == b"?":
                    state = self.state if self._busy == 0 else "Run"
                    self._busy = max(0, self._busy - 1)
                    self._reply(f"<{state}|WPos:{self.pos[0]:.3f},{self.pos[1]:.3f},{self.pos[2]:.3f}|FS:0,0>")
                elif rt == b"\x18":
                    self._reply("Grbl 1.1h ['$' for help]")
                return len(data)
        self._buf += data
        while b"\n" in self._buf:
            raw, self._buf = self._buf.split(b"\n", 1)
            line = raw.decode().strip()
            if line:
                self._line(line)
        return len(data)

    def _line(self, line: str) -> None:
        self.lines.append(line)
        if any(line.startswith(s) for s in self.silent):
            return
        for prefix, code in self.errors.items():
            if line.startswith(prefix):
                return self._reply(f"error:{code}")
        for prefix, code in self.alarms.items():
            if line.startswith(prefix):
                self.state = "Alarm"
                return self._reply(f"ALARM:{code}")
        if line.startswith("G1"):
            for axis, value in re.findall(r"([XYZ])(-?[\d.]+)", line):
                self.pos["XYZ".index(axis)] = float(value)
            self._busy = self.busy_polls
            self._reply("[MSG:buffered]")
        self._reply("ok")

    def readline(self) -> bytes:
        return self._out.pop(0) if self._out else b""

    @property
    def in_waiting(self) -> int:
        return sum(len(b) for b in self._out)

    def reset_input_buffer(self) -> None:
        self._out.clear()

    def close(self) -> None:
        self.closed = True


class FakeClock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t

    def sleep(self, s: float) -> None:
        self.t += s


def _grbl(peer: FakeGrbl, **kw) -> tuple[GrblGantry, FakeClock]:
    clock = FakeClock()
    return GrblGantry(serial_port=peer, clock=clock, sleep=clock.sleep, **kw), clock


def test_startup_homes_and_sets_units():
    peer = FakeGrbl()
    g, _ = _grbl(peer)
    assert isinstance(g, GantryDriver)
    assert g.startup.ok and peer.lines == ["$H", "G21 G90 G94", "G4 P0"] and peer.realtime == [b"?"]
    assert g.position() == pytest.approx((0.0, 0.0, 0.3))  # read from the controller after homing
    g2, _ = _grbl(FakeGrbl(), home=False)
    assert g2.sent == ["G21 G90 G94", "G4 P0"]


def test_moves_use_millimetres_and_a_feed_no_axis_exceeds():
    peer = FakeGrbl()
    g, _ = _grbl(peer)
    assert g.move_to((0.1, 0.0, 0.30)).ok
    assert peer.lines[-1] == "G1 X100.000 Y0.000 Z300.000 F30000"  # 0.5 m/s
    assert g.wait(5.0).ok
    assert g.position() == pytest.approx((0.1, 0.0, 0.3))
    assert g.move_to((0.1, 0.0, 0.10)).ok
    assert peer.lines[-1].endswith("F12000")  # z: 0.2 m/s
    assert g.feed_mm_per_min((0, 0, 0), (0.3, 0.4, 0.0)) == pytest.approx(30000 / 0.8)  # y limits at 0.5 m/s


def test_wait_polls_status_until_idle():
    peer = FakeGrbl(busy_polls=3)
    g, _ = _grbl(peer)
    g.move_to((0.2, 0.3, 0.25))
    before = len(peer.realtime)
    assert g.wait(5.0).ok
    assert peer.lines[-1] == "G4 P0"  # synchronise with the buffer first
    assert peer.realtime[before:] == [b"?"] * 4  # Run, Run, Run, Idle
    assert g.position() == pytest.approx((0.2, 0.3, 0.25))


def test_wait_times_out_when_the_gantry_never_stops():
    g, clock = _grbl(FakeGrbl(busy_polls=10**6))
    g.move_to((0.2, 0.3, 0.25))
    res = g.wait(1.0)
    assert not res.ok and "not idle after 1 s (state Run)" in res.reason and clock.t >= 1.0


def test_grip_sends_the_gripper_command_and_dwells():
    peer = FakeGrbl()
    g, _ = _grbl(peer, gripper_close_gcode="M8", gripper_open_gcode="M9")
    assert g.grip(True).ok and peer.lines[-2:] == ["M8", "G4 P0.400"]
    assert g.grip(False).ok and peer.lines[-2:] == ["M9", "G4 P0.300"]


def test_an_error_reply_is_a_fault_result_and_the_driver_carries_on():
    peer = FakeGrbl(errors={"M3": 20})
    g, _ = _grbl(peer)
    res = g.grip(True)
    assert not res.ok and "error:20 (unsupported command)" in res.reason
    assert g.move_to((0.1, 0.1, 0.3)).ok


def test_an_alarm_faults_the_driver():
    peer = FakeGrbl(alarms={"G1 X700": 2})
    g, _ = _grbl(peer)
    res = g.move_to((0.7, 0.1, 0.3))
    assert not res.ok and "ALARM:2 (soft limit)" in res.reason
    again = g.move_to((0.1, 0.1, 0.3))
    assert not again.ok and "faulted" in again.reason and peer.lines[-1].startswith("G1 X700")
    assert not g.wait(1.0).ok


def test_a_homing_alarm_leaves_the_driver_unusable():
    g, _ = _grbl(FakeGrbl(alarms={"$H": 9}))
    assert not g.startup.ok and "ALARM:9 (homing fail: no switch)" in g.startup.reason
    assert not g.move_to((0.1, 0.1, 0.3)).ok


def test_no_reply_is_a_timeout():
    g, clock = _grbl(FakeGrbl(silent=("G4 P0.2",)), timeout_s=0.5)
    t0 = clock.t
    res = g.dwell(0.2)
    assert not res.ok and "no reply" in res.reason and clock.t - t0 > 0.7


def test_a_controller_that_does_not_start_cleanly_is_never_moved():
    peer = FakeGrbl(errors={"G21": 20})
    g, _ = _grbl(peer)
    assert not g.startup.ok and "error:20" in g.startup.reason
    assert not g.move_to((0.1, 0.1, 0.3)).ok and not any(line.startswith("G1") for line in peer.lines)


def test_stop_is_feed_hold_then_soft_reset():
    peer = FakeGrbl()
    g, _ = _grbl(peer)
    assert g.stop().ok
    assert peer.realtime[-2:] == [b"!", b"\x18"]
    assert not g.move_to((0.1, 0.1, 0.3)).ok
    g.close()
    assert peer.closed and "M5" not in peer.lines  # a stopped controller is sent nothing more


def test_close_opens_the_gripper_and_is_idempotent():
    peer = FakeGrbl()
    g, _ = _grbl(peer)
    g.close()
    g.close()
    assert peer.lines[-1] == "M5" and peer.lines.count("M5") == 1 and peer.closed
    assert not g.move_to((0.1, 0.1, 0.3)).ok


def test_a_whole_pick_on_grbl_sends_the_expected_program():
    cfg = GantryConfig()
    plan = plan_picks(make_plants([{"x": 0.4, "y": 0.2, "d": 0.02, "id": 7}]), cfg)
    peer = FakeGrbl(busy_polls=1)
    g, _ = _grbl(peer)
    fsm = TargetMachine(g, FakeWrist(), fake_capture, cfg, plan, lambda t, xyz: True)
    out = fsm.run(plan.targets[0], cfg.bins_xy_m[plan.bins[0]])
    assert out.state is State.DONE
    bx, by = (1000 * v for v in cfg.bins_xy_m[plan.bins[0]])
    assert peer.lines[3].startswith("G1 X400.000 Y200.000 Z100.000 F")  # approach from home (z 0.30 → 0.10)
    assert peer.lines[4:] == [
        "G4 P0", "G4 P0.300",                                                    # wait, wrist capture
        "G1 X400.000 Y200.000 Z40.000 F12000", "G4 P0", "M3 S1000", "G4 P0.400",  # descend, grasp
        "G1 X400.000 Y200.000 Z130.000 F12000", "G4 P0",                         # lift to the carry height
        f"G1 X{bx:.3f} Y{by:.3f} Z130.000 F{peer.lines[-4].split('F')[1]}", "G4 P0", "M5", "G4 P0.300",  # drop
    ]


def test_registry_and_missing_extra(monkeypatch):
    assert {"simulated", "grbl"} <= set(GANTRIES.names())
    with pytest.raises(UnknownNameError, match="known: grbl, simulated"):
        create_gantry("linuxcnc")
    sim = GANTRIES.build("simulated", {"fail_at": [3]})
    assert isinstance(sim, SimulatedGantry) and sim.fail_at == {3}
    clock = FakeClock()
    g = GANTRIES.build("grbl", {"home": False}, serial_port=FakeGrbl(), clock=clock, sleep=clock.sleep)
    assert isinstance(g, GrblGantry) and g.startup.ok
    monkeypatch.setitem(sys.modules, "serial", None)
    with pytest.raises(RowsightError, match=r'rowsight\[serial\]'):
        GrblGantry(port="/dev/null")
