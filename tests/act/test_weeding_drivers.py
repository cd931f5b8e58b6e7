"""Gantry-driver contract (every registered driver) and the simulated gantry's clock, log and faults."""

from __future__ import annotations

import pytest

from rowsight.act.weeding import GANTRIES, GantryConfig, GantryDriver, GantryResult, MotionModel, SimulatedGantry
from rowsight.core.config import config_defaults, constructor_defaults
from tests.act.test_weeding_grbl import FakeClock, FakeGrbl

RUNTIME = ("gantry", "start_xyz", "serial_port", "clock", "sleep")


def _build(name: str) -> GantryDriver:
    if name == "grbl":
        clock = FakeClock()
        return GANTRIES.build(name, None, serial_port=FakeGrbl(busy_polls=1), clock=clock, sleep=clock.sleep)
    return GANTRIES.build(name)


@pytest.mark.parametrize("name", GANTRIES.names())
def test_driver_contract(name):
    d = _build(name)
    assert isinstance(d, GantryDriver)
    for res in (d.move_to((0.2, 0.3, 0.25)), d.wait(10.0), d.dwell(0.1), d.grip(True), d.grip(False)):
        assert isinstance(res, GantryResult) and res.ok, res.reason
    assert d.position() == pytest.approx((0.2, 0.3, 0.25))
    assert d.stop().ok
    after = d.move_to((0.1, 0.1, 0.3))
    assert not after.ok and after.reason
    d.close()
    d.close()  # idempotent
    assert not d.grip(True).ok


@pytest.mark.parametrize("name", GANTRIES.names())
def test_driver_configs_mirror_constructors(name):
    cls = GANTRIES.config_class(name)
    assert cls is not None
    ctor = {k: v for k, v in constructor_defaults(GANTRIES.get(name)).items() if k not in RUNTIME}
    assert list(ctor.items()) == list(config_defaults(cls).items())


def test_the_simulated_clock_advances_on_wait_not_on_move():
    cfg = GantryConfig()
    g = SimulatedGantry(gantry=cfg)
    t_move = MotionModel(cfg).duration(cfg.home_xyz_m, (0.5, 0.5, 0.30))
    assert g.move_to((0.5, 0.5, 0.30)).ok and g.now_s() == 0.0
    assert g.wait(10.0).t_s == pytest.approx(t_move)
    assert g.grip(True).t_s == pytest.approx(t_move + cfg.gripper_close_s)
    path = g.path
    assert path[-1, 4] == 1.0 and path[-1, 0] == pytest.approx(g.now_s())
    assert g.grips[-1].close and g.grips[-1].xyz_m == pytest.approx((0.5, 0.5, 0.30))


def test_moves_outside_the_travel_are_refused():
    g = SimulatedGantry()
    res = g.move_to((1.5, 0.2, 0.2))
    assert not res.ok and "outside the travel" in res.reason
    assert not g.move_to((0.2, 0.2, 0.5)).ok


def test_a_stop_cuts_the_move_where_the_tool_is():
    g = SimulatedGantry()
    g.move_to((0.7, 0.7, 0.30))
    assert not g.wait(0.5).ok  # not there yet
    p = g.position()
    assert g.stop().ok and g.position() == p
    assert 0 < p[0] < 0.7 and g.path[-1, 0] <= 0.5 + 1e-9


def test_injected_faults_count_every_command():
    g = SimulatedGantry(fail_at=(1,), timeout_at=(2,), timeout_s=3.0)
    assert g.move_to((0.2, 0.2, 0.3)).ok
    res = g.wait(10.0)
    assert not res.ok and "injected at command 1" in res.reason
    res = g.grip(True)
    assert not res.ok and "timed out after 3 s" in res.reason and g.now_s() >= 3.0 and not g.gripper_closed
