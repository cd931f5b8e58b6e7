"""The fertilizing cycle: claim before spray, valve timing with latency, several stops, exactly once, resume."""

from __future__ import annotations

from pathlib import Path

import pytest

from rowsight.act.fertilize.arm import ArmModel, default_arm
from rowsight.act.fertilize.cycle import CRASH_REASON, KIND, FertilizeCycle
from rowsight.act.fertilize.driver import SimulatedArm
from rowsight.act.fertilize.plan import plan_fertilize
from rowsight.act.ledger import open_ledger
from rowsight.core.transforms import Pose2D
from tests.act.fertilize_builders import stop_targets

POSE = Pose2D(1.0, 0.0, 0.0)


class Crash(Exception):
    pass


@pytest.fixture(scope="module")
def arm() -> ArmModel:
    return default_arm()


def _cycle(db: Path, arm: ArmModel, driver: SimulatedArm, name: str = "run") -> FertilizeCycle:
    return FertilizeCycle(open_ledger(f"sqlite:///{db}"), name, "field", arm, driver)


def test_a_stop_sprays_every_plant_once_with_the_valve_on_the_circle(tmp_path: Path, arm: ArmModel):
    drv = SimulatedArm(arm, valve_latency_s=0.05)
    cyc = _cycle(tmp_path / "l.db", arm, drv)
    cyc.open()
    plan = plan_fertilize(stop_targets(), arm, is_treated=cyc.is_treated)
    res = cyc.run_stop(plan, POSE)
    assert not res.stopped and res.count("sprayed") == len(plan.plants) == 4
    spray = drv.spray_intervals()
    assert len(spray) == 4
    for (on, off), out, pp in zip(spray, res.outcomes, plan.plants, strict=True):
        assert on == pytest.approx(out.open_cmd_s + 0.05) and off == pytest.approx(out.close_cmd_s + 0.05)
        assert off - on == pytest.approx(pp.path.duration_s)
        at_on = min(drv.trajectory, key=lambda s: abs(s[0] - on))[1]
        assert arm.fk(at_on).t_m == pytest.approx(pp.path.tip_xyz_m[0], abs=2e-3), "spray starts at the circle"
    treatments = cyc.ledger.treatments(run_id=cyc.claims.run_id)
    assert [t.status for t in treatments] == ["sprayed"] * 4 and {t.kind for t in treatments} == {KIND}
    events = cyc.ledger.valve_events(cyc.claims.run_id)
    claim_frame = {t.plant_id: t.frame for t in treatments}
    assert all(claim_frame[e.plant_id] < e.frame for e in events), "claim committed before the valve opens"
    plants = {p.plant_id: p for p in cyc.ledger.plants("field")}
    assert plants[plan.plants[0].target.plant_id].x_field_m == pytest.approx(plan.plants[0].target.xy_field_m[0])
    cyc.finish()
    assert cyc.ledger.check().ok


def test_a_second_stop_seeing_the_same_plants_under_new_ids_fertilizes_none_twice(tmp_path: Path, arm: ArmModel):
    drv = SimulatedArm(arm)
    cyc = _cycle(tmp_path / "l.db", arm, drv)
    cyc.open()
    first = cyc.run_stop(plan_fertilize(stop_targets(1), arm, is_treated=cyc.is_treated), POSE)
    again = stop_targets(101)  # the same field positions, another stop's ids
    plan2 = plan_fertilize(again, arm, stop=1, is_treated=cyc.is_treated)
    assert {e.code for e in plan2.excluded} == {"already fertilized"} and not plan2.plants
    # a stale plan (made before the first stop was recorded) is caught at claim time
    stale = plan_fertilize(again, arm, stop=2)
    second = cyc.run_stop(stale, Pose2D(1.0, 0.0, 0.0))
    assert second.count("sprayed") == 0 and second.count("skipped") == len(stale.plants)
    assert first.count("sprayed") == 4 and len(cyc.ledger.treatments(run_id=cyc.claims.run_id)) == 4


@pytest.mark.parametrize("crash_plant", [0, 2])
def test_a_run_killed_mid_circle_resumes_and_fertilizes_nothing_twice(tmp_path: Path, arm: ArmModel,
                                                                     crash_plant: int):
    db = tmp_path / "l.db"
    plan = plan_fertilize(stop_targets(), arm)
    victim = plan.plants[crash_plant]

    def kill(t: float, q, valve_open: bool) -> None:
        if valve_open and t > victim.arrive_s + 0.5 * victim.path.duration_s:
            raise Crash

    drv = SimulatedArm(arm, on_sample=kill)
    cyc = _cycle(db, arm, drv)
    with pytest.raises(Crash):
        cyc.run_stop(plan, POSE)
    assert not drv.commanded_open, "the valve is closed on the way out"
    cyc.ledger.close()
    drv2 = SimulatedArm(arm)
    again = _cycle(db, arm, drv2)
    assert again.open() is True and again.crashed == (victim.target.plant_id,)
    res = again.run_stop(plan_fertilize(stop_targets(), arm, is_treated=again.is_treated), POSE)
    states = {o.plant_id: (o.state, o.restored) for o in res.outcomes}
    assert states[victim.target.plant_id] == ("failed", True)
    assert [o.reason for o in res.outcomes if o.plant_id == victim.target.plant_id] == [CRASH_REASON]
    done_before = {p.target.plant_id for p in plan.plants[:crash_plant]}
    assert all(states[pid] == ("sprayed", True) for pid in done_before)
    assert len(drv2.spray_intervals()) == len(plan.plants) - crash_plant - 1, "only the rest are sprayed"
    statuses = [t.status for t in again.ledger.treatments(run_id=again.claims.run_id)]
    assert statuses.count("failed") == 1 and statuses.count("sprayed") == len(plan.plants) - 1
    again.finish()
    assert again.ledger.check().ok


def test_a_driver_fault_closes_the_valve_records_failed_and_stops(tmp_path: Path, arm: ArmModel):
    plan = plan_fertilize(stop_targets(), arm)
    first = plan.plants[0]
    drv = SimulatedArm(arm, fail_after_s=first.arrive_s + 0.5 * first.path.duration_s)
    cyc = _cycle(tmp_path / "l.db", arm, drv)
    res = cyc.run_stop(plan, POSE)
    assert res.stopped and res.outcomes[0].state == "failed"
    assert [o.state for o in res.outcomes[1:]] == ["pending"] * 3
    assert not drv.commanded_open
    events = cyc.ledger.valve_events(cyc.claims.run_id)
    assert [e.action for e in events] == ["open", "close"]
    assert cyc.ledger.check().ok
