"""Hardware drivers switch their valves off when the process ends: at exit, and on SIGTERM (a fake serial
port records the relay frames written to it)."""

from __future__ import annotations

import signal
import subprocess
import sys
import textwrap

import pytest

from rowsight.act.drivers import SerialRelayDriver, exit_guard, relay_frame
from tests.apps.conftest import sim_seq  # noqa: F401  (fixture)

SCRIPT = textwrap.dedent('''
    import os, signal, sys, time
    from rowsight.act.drivers import SerialRelayDriver

    class RecordingPort:
        def __init__(self, path): self.path = path
        def write(self, data):
            with open(self.path, "ab") as fh: fh.write(bytes(data))
            return len(data)
        def read(self, n): return b""
        def reset_input_buffer(self): pass
        def close(self): pass

    drv = SerialRelayDriver(channels=[1, 2], expect_echo=False, serial_port=RecordingPort(sys.argv[1]))
    assert drv.set(1, True, 0.0).ok  # valve of nozzle 1 (relay channel 2) open
    how = sys.argv[2]
    if how == "sigterm":
        print("ready", flush=True)
        time.sleep(30)
    elif how == "exception":
        raise RuntimeError("crash while a valve is open")
    # "exit": the program ends without closing the driver
''')


@pytest.mark.parametrize("how", ["exit", "exception", "sigterm"])
def test_an_open_valve_is_switched_off_when_the_process_ends(tmp_path, how):
    log = tmp_path / "port.bin"
    proc = subprocess.Popen([sys.executable, "-c", SCRIPT, str(log), how], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    if how == "sigterm":
        assert proc.stdout is not None and proc.stdout.readline().strip() == "ready"
        proc.send_signal(signal.SIGTERM)
    proc.communicate(timeout=60)
    assert proc.returncode == {"exit": 0, "exception": 1, "sigterm": exit_guard.SIGTERM_EXIT_STATUS}[how]
    data = log.read_bytes()
    frames = [data[i:i + 4] for i in range(0, len(data), 4)]
    assert frames[0] == relay_frame(2, True)
    assert relay_frame(2, False) in frames[1:]  # switched off again by the exit hook


def test_a_driver_closed_by_the_app_is_released_from_the_exit_hook():
    class Port:
        def write(self, data: bytes) -> int:
            return len(data)

        def read(self, n: int) -> bytes:
            return b""

        def reset_input_buffer(self) -> None:
            pass

        def close(self) -> None:
            pass

    before = exit_guard.guarded()
    drv = SerialRelayDriver(expect_echo=False, serial_port=Port())
    assert exit_guard.guarded() == before + 1
    drv.close()
    assert exit_guard.guarded() == before


def test_the_spray_cli_names_a_serial_port(sim_seq, tmp_path):  # noqa: F811
    pytest.importorskip("serial")
    out = subprocess.run([sys.executable, "-m", "rowsight", "spray", str(sim_seq), "--ledger",
                          f"sqlite:///{tmp_path / 'l.db'}", "--out", str(tmp_path / "o"), "--driver", "serial",
                          "--port", str(tmp_path / "no-such-tty")], capture_output=True, text=True)
    lines = out.stderr.strip().splitlines()
    assert out.returncode == 2 and len(lines) == 1 and "no-such-tty" in lines[0], out.stderr

