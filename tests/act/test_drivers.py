"""Valve drivers: the Protocol contract over every registered driver, faults, SafeValveBank."""

from __future__ import annotations

import builtins
import importlib.util
from typing import Any

import numpy as np
import pytest

from rowsight.act.drivers import (
    DRIVERS,
    DriverResult,
    GpioRelayDriver,
    SafeValveBank,
    SerialRelayDriver,
    SimulatedDriver,
    ValveDriver,
    create_driver,
    relay_frame,
)
from rowsight.act.spray import ValveCommand
from rowsight.core.config import config_defaults, constructor_defaults
from rowsight.core.errors import InputError, RowsightError, UnknownNameError

HAVE_GPIOZERO = importlib.util.find_spec("gpiozero") is not None
HAVE_PYSERIAL = importlib.util.find_spec("serial") is not None

# how the contract test builds each registered driver without hardware
TEST_KWARGS: dict[str, dict[str, Any]] = {
    "simulated": {"nozzles": (0, 1, 2, 3)},
    "gpio": {"pins": {0: 17, 1: 27, 2: 22, 3: 23}, "pin_factory": "mock"},
    "serial": {"port": "loop://", "channels": {0: 1, 1: 2, 2: 3, 3: 4}},
}
NEEDS = {"gpio": HAVE_GPIOZERO, "serial": HAVE_PYSERIAL}


def _build(name: str) -> ValveDriver:
    if not NEEDS.get(name, True):
        pytest.skip(f"the {name} driver's library is not installed")
    return create_driver(name, **TEST_KWARGS[name])


def test_every_registered_driver_has_a_test_recipe() -> None:
    assert set(DRIVERS.names()) == set(TEST_KWARGS)


@pytest.mark.parametrize("name", DRIVERS.names())
def test_driver_contract(name: str) -> None:
    d = _build(name)
    assert isinstance(d, ValveDriver)
    assert d.nozzles == (0, 1, 2, 3)
    for n in d.nozzles:
        r = d.set(n, True, 0.1 * n)
        assert isinstance(r, DriverResult) and r.ok and r.nozzle == n and r.t_s == pytest.approx(0.1 * n)
        assert d.set(n, False, 1.0).ok
    bad = d.set(9, True, 2.0)
    assert not bad.ok and "unknown nozzle 9" in bad.reason
    assert d.close_all(3.0).ok
    d.close()
    d.close()  # idempotent
    after = d.set(0, True, 4.0)
    assert not after.ok and "closed" in after.reason
    assert not d.close_all(4.0).ok


@pytest.mark.parametrize("name", DRIVERS.names())
def test_driver_configs_mirror_constructors(name: str) -> None:
    cls = DRIVERS.config_class(name)
    assert cls is not None
    ctor = constructor_defaults(DRIVERS.get(name))
    ctor.pop("serial_port", None)
    assert list(ctor.items()) == list(config_defaults(cls).items())


def test_unknown_driver_lists_the_known_ones() -> None:
    with pytest.raises(UnknownNameError, match="gpio, serial, simulated"):
        create_driver("can-bus")


# ------------------------------------------------------------------------------------------ simulated
def test_simulated_driver_records_every_command() -> None:
    d = SimulatedDriver(nozzles=(0, 1))
    d.set(0, True, 0.5)
    d.set(1, True, 0.6)
    d.set(0, False, 0.9)
    assert d.open_nozzles() == (1,)
    d.close_all(1.0)
    assert [(r.index, r.t_s, r.nozzle, r.open, r.ok) for r in d.records] == [
        (0, 0.5, 0, True, True), (1, 0.6, 1, True, True), (2, 0.9, 0, False, True), (3, 1.0, -1, False, True)]
    assert d.open_nozzles() == ()


def test_simulated_faults_at_given_commands() -> None:
    d = SimulatedDriver(nozzles=(0, 1), fail_at=(1,), timeout_at=(2,))
    assert d.set(0, True, 0.0).ok
    failed = d.set(1, True, 0.1)
    timed_out = d.set(1, True, 0.2)
    assert not failed.ok and "failed" in failed.reason
    assert not timed_out.ok and "timed out" in timed_out.reason
    assert d.state == {0: True, 1: True}  # the timed-out command was applied, the failed one not
    assert [r.ok for r in d.records] == [True, False, False]


def test_simulated_random_faults_are_seeded() -> None:
    def outcomes(seed: int) -> list[bool]:
        d = SimulatedDriver(fault_probability=0.2, timeout_probability=0.1, seed=seed)
        return [d.set(i % 4, bool(i % 2), i * 0.01).ok for i in range(300)]

    a = outcomes(5)
    assert a == outcomes(5) and a != outcomes(6)
    assert 0.55 < sum(a) / len(a) < 0.85


# ------------------------------------------------------------------------------------------ valve timing
SWITCH_CASES = {
    # name: (driver kwargs, commands (method, nozzle, open, t_s), expected switches (nozzle, open, t_s))
    "instant by default": ({}, [("set", 0, True, 1.0), ("set", 0, False, 1.5)], [(0, True, 1.0), (0, False, 1.5)]),
    "open and close latencies": ({"open_latency_s": 0.03, "close_latency_s": 0.02},
                                 [("set", 0, True, 1.0), ("set", 1, True, 1.1), ("set", 0, False, 1.5)],
                                 [(0, True, 1.03), (1, True, 1.13), (0, False, 1.52)]),
    "a valve already in that state does not switch": ({"open_latency_s": 0.03},
                                                      [("set", 0, True, 1.0), ("set", 0, True, 1.2),
                                                       ("set", 1, False, 1.3)], [(0, True, 1.03)]),
    "close_all switches only the open valves": ({"close_latency_s": 0.05},
                                                [("set", 1, True, 1.0), ("close_all", -1, False, 2.0)],
                                                [(1, True, 1.0), (1, False, 2.05)]),
    "a failed command switches nothing, a timed-out one does": ({"fail_at": (0,), "timeout_at": (1,)},
                                                                [("set", 0, True, 1.0), ("set", 1, True, 1.1)],
                                                                [(1, True, 1.1)]),
    "no valve closes before it opened": ({"open_latency_s": 0.2, "close_latency_s": 0.0},
                                         [("set", 0, True, 1.0), ("set", 0, False, 1.1)],
                                         [(0, True, 1.2), (0, False, 1.2)]),
}


@pytest.mark.parametrize("name", list(SWITCH_CASES))
def test_simulated_valves_switch_after_their_latency(name: str) -> None:
    kwargs, commands, expected = SWITCH_CASES[name]
    d = SimulatedDriver(nozzles=(0, 1), **kwargs)
    for method, nozzle, open_, t in commands:
        d.close_all(t) if method == "close_all" else d.set(nozzle, open_, t)
    assert [(s.nozzle, s.open, s.t_s) for s in d.switches] == [
        (n, o, pytest.approx(t)) for n, o, t in expected]
    assert all(s.t_s >= s.command_t_s for s in d.switches)


def test_jitter_is_seeded_spread_and_leaves_the_faults_alone() -> None:
    def run(seed: int, jitter_s: float) -> tuple[list[float], list[bool]]:
        d = SimulatedDriver(nozzles=(0,), open_latency_s=0.05, close_latency_s=0.05, jitter_s=jitter_s,
                            fault_probability=0.1, seed=seed)
        oks = [d.set(0, i % 2 == 0, 0.2 * i).ok for i in range(400)]
        return [s.t_s - s.command_t_s for s in d.switches], oks

    delays, oks = run(3, 0.01)
    assert (delays, oks) == run(3, 0.01) and delays != run(4, 0.01)[0]
    assert oks == run(3, 0.0)[1]  # the jitter draws come from their own stream
    assert np.mean(delays) == pytest.approx(0.05, abs=0.003) and np.std(delays) == pytest.approx(0.01, rel=0.2)
    assert min(delays) >= 0.0


def test_close_switches_the_open_valves_at_the_last_command_time() -> None:
    d = SimulatedDriver(nozzles=(0, 1), close_latency_s=0.02)
    d.set(1, True, 3.0)
    d.close()
    assert [(s.command, s.nozzle, s.open, s.t_s) for s in d.switches][-1] == (-1, 1, False, pytest.approx(3.02))


@pytest.mark.parametrize("kwargs", [{"open_latency_s": -0.01}, {"close_latency_s": float("nan")},
                                    {"jitter_s": -1.0}])
def test_bad_latencies_are_input_errors(kwargs: dict[str, float]) -> None:
    with pytest.raises(InputError, match=next(iter(kwargs))):
        SimulatedDriver(**kwargs)


# ------------------------------------------------------------------------------------------ safety
def _cmd(t: float, nozzle: int, plant: int, action: str) -> ValveCommand:
    return ValveCommand(t + 0.03, t, nozzle, plant, action)  # type: ignore[arg-type]


def test_fault_closes_everything_and_reports_the_plants() -> None:
    d = SimulatedDriver(fail_at=(3,))
    bank = SafeValveBank(d)
    results = bank.apply([_cmd(0.0, 0, 11, "open"), _cmd(0.1, 1, 12, "open"), _cmd(0.2, 0, 11, "close"),
                          _cmd(0.3, 2, 13, "open"), _cmd(0.4, 3, 14, "open"), _cmd(0.5, 1, 12, "close")])
    assert [r.ok for r in results] == [True, True, True, False, False, True]
    assert "refused" in results[4].reason
    assert bank.faulted and bank.fault is not None
    assert bank.fault.plant_ids == (12, 13) and bank.fault.closed_all and bank.fault.nozzle == 2
    assert d.open_nozzles() == ()
    assert [r.nozzle for r in d.records][4] == -1  # close_all right after the fault
    assert all(not r.open for r in d.records[4:])  # nothing opened after it
    bank.reset()
    assert bank.set(3, True, 1.0, 14).ok


def test_a_failing_close_all_falls_back_to_single_closes() -> None:
    d = SimulatedDriver(nozzles=(0, 1), fail_at=(1, 2))
    bank = SafeValveBank(d)
    assert bank.set(0, True, 0.0, 7).ok
    assert not bank.set(1, True, 0.1, 8).ok  # command 1 fails, close_all (command 2) fails too
    assert bank.fault is not None and bank.fault.closed_all and bank.fault.plant_ids == (7, 8)
    assert d.state == {0: False, 1: False}


def test_a_fault_that_cannot_close_is_reported_as_such() -> None:
    d = SimulatedDriver(nozzles=(0,), fault_probability=1.0)
    bank = SafeValveBank(d)
    r = bank.set(0, False, 0.0)
    assert not r.ok and bank.fault is not None and not bank.fault.closed_all and bank.fault.close_reason


# ------------------------------------------------------------------------------------------ hardware
@pytest.mark.skipif(not HAVE_GPIOZERO, reason="gpiozero not installed")
def test_gpio_driver_switches_mock_pins_with_polarity() -> None:
    d = GpioRelayDriver(pins=[5, 6], active_high=False, pin_factory="mock")
    pin = d.devices[1].pin
    assert d.set(1, True, 0.0).ok
    assert d.devices[1].value == 1 and pin.state == 0  # active-low: open → pin low
    assert d.set(1, False, 0.1).ok and pin.state == 1
    d.close()


@pytest.mark.skipif(not HAVE_GPIOZERO, reason="gpiozero not installed")
def test_gpio_pin_fault_is_a_result() -> None:
    d = GpioRelayDriver(pins={0: 5}, pin_factory="mock")

    def boom() -> None:
        raise OSError("pin stuck")

    d.devices[0].on = boom  # type: ignore[method-assign]
    r = d.set(0, True, 0.0)
    assert not r.ok and "pin stuck" in r.reason and "GPIO pin 5" in r.reason


def test_missing_library_names_the_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    real = builtins.__import__

    def fake(name: str, *a: Any, **k: Any) -> Any:
        if name in ("gpiozero", "serial"):
            raise ImportError(name)
        return real(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", fake)
    with pytest.raises(RowsightError, match=r"rowsight\[gpio\]"):
        GpioRelayDriver(pins=[5])
    with pytest.raises(RowsightError, match=r"rowsight\[serial\]"):
        SerialRelayDriver(port="loop://")


def test_relay_frame_format() -> None:
    assert relay_frame(1, True) == bytes([0xA0, 0x01, 0x01, 0xA2])
    assert relay_frame(2, False) == bytes([0xA0, 0x02, 0x00, 0xA2])


class _FakePort:
    def __init__(self, echo: bytes | None = None, fail: bool = False) -> None:
        self.written: list[bytes] = []
        self.echo, self.fail = echo, fail

    def reset_input_buffer(self) -> None:
        pass

    def write(self, data: bytes) -> int:
        if self.fail:
            raise OSError("cable unplugged")
        self.written.append(bytes(data))
        return len(data)

    def read(self, n: int) -> bytes:
        return self.written[-1] if self.echo is None else self.echo

    def close(self) -> None:
        pass


def test_serial_driver_protocol_and_faults() -> None:
    port = _FakePort()
    d = SerialRelayDriver(channels={0: 3}, serial_port=port)
    assert d.set(0, True, 0.0).ok and port.written == [relay_frame(3, True)]
    bad_echo = SerialRelayDriver(channels={0: 3}, serial_port=_FakePort(echo=b"\x00\x00\x00\x00"))
    assert "bad echo" in bad_echo.set(0, True, 0.0).reason
    silent = SerialRelayDriver(channels={0: 3}, serial_port=_FakePort(echo=b""))
    assert "timed out" in silent.set(0, True, 0.0).reason
    assert SerialRelayDriver(channels={0: 3}, serial_port=_FakePort(echo=b""), expect_echo=False).set(0, True, 0).ok
    unplugged = SerialRelayDriver(channels={0: 3}, serial_port=_FakePort(fail=True))
    r = unplugged.set(0, False, 0.0)
    assert not r.ok and "cable unplugged" in r.reason


@pytest.mark.skipif(not HAVE_PYSERIAL, reason="pyserial not installed")
def test_serial_driver_over_a_pyserial_loopback() -> None:
    d = SerialRelayDriver(port="loop://", channels=[1, 2])
    assert d.set(1, True, 0.0).ok and d.close_all(0.1).ok
    d._port.close()  # the port goes away under the driver
    r = d.set(0, True, 0.2)
    assert not r.ok and "relay channel 1" in r.reason
