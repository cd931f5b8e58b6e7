"""Planning a stop: exclusions with reasons, the paper's and the optimised order, IK trajectories, to_dict."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from rowsight.act.fertilize.arm import ArmModel, default_arm
from rowsight.act.fertilize.config import FertilizeConfig
from rowsight.act.fertilize.plan import EXCLUSION_CODES, FertilizePlan, plan_fertilize
from tests.act.fertilize_builders import base_distance, stop_targets, target


@pytest.fixture(scope="module")
def arm() -> ArmModel:
    return default_arm()


@pytest.fixture(scope="module")
def plans(arm: ArmModel) -> dict[str, FertilizePlan]:
    return {o: plan_fertilize(stop_targets(), arm, FertilizeConfig(order=o)) for o in ("paper", "optimised")}


def test_the_paper_order_takes_the_plant_nearest_the_base_axis_first(plans):
    p = plans["paper"]
    assert len(p.plants) == 4 and not p.excluded and not p.problems
    d = [base_distance(pp.target) for pp in p.plants]
    assert d == sorted(d)


def test_the_optimised_order_travels_no_further_than_the_paper_order(plans):
    assert set(plans["optimised"].order) == set(plans["paper"].order)
    assert plans["optimised"].travel_m <= plans["paper"].travel_m + 1e-9


def test_every_pose_of_every_circle_is_solved_inside_the_limits(arm: ArmModel, plans):
    for pp in plans["paper"].plants:
        assert pp.q_rad.shape == (len(pp.path.t_s), arm.n_joints)
        for q, tip, d in zip(pp.q_rad, pp.path.tip_xyz_m, pp.path.direction, strict=True):
            T = arm.fk(q)
            assert np.linalg.norm(T.t_m - tip) < 2e-3 and float(T.R[:, 2] @ d) > math.cos(math.radians(0.5))
            assert arm.within_limits(q)
        dq = np.abs(np.diff(pp.q_rad, axis=0)).max(axis=1) / np.diff(pp.path.t_s)
        assert dq.max() <= arm.max_joint_speed_rad_s + 1e-9


def test_the_schedule_opens_the_valve_latency_before_arrival(plans):
    cfg = FertilizeConfig()
    t = 0.0
    for pp in plans["paper"].plants:
        assert pp.arrive_s > t
        assert math.isclose(pp.open_cmd_s, pp.arrive_s - cfg.valve_latency_s)
        assert math.isclose(pp.close_cmd_s, pp.arrive_s + pp.path.duration_s - cfg.valve_latency_s)
        t = pp.arrive_s + pp.path.duration_s
    assert plans["paper"].total_time_s > t


@pytest.mark.parametrize(("tgt", "code"), [
    (target(9, 0.35, 0.15, needs=False), "not needed"),
    (target(9, 1.20, 0.00), "out of reach"),
    (target(9, 0.10, 0.00, r=0.04, h=0.40), "joint limit"),  # a tall plant under the shoulder
    (target(9, 0.05, 0.02, r=0.03, h=0.05), "arm too slow"),  # circling the base axis: the yaw cannot keep up
    (target(9, 0.40, 0.00, r=0.10, h=0.10), "leaves in the way"),
])
def test_every_excluded_plant_has_a_reason_code(arm: ArmModel, tgt, code):
    cfg = FertilizeConfig(radial_clearance_m=0.0, vertical_clearance_m=0.0) if code == "leaves in the way" else None
    p = plan_fertilize([tgt], arm, cfg)
    assert not p.plants and len(p.excluded) == 1
    assert p.excluded[0].code == code and code in EXCLUSION_CODES and p.excluded[0].detail


def test_plants_the_ledger_holds_are_excluded_as_already_fertilized(arm: ArmModel):
    ts = stop_targets()
    p = plan_fertilize(ts, arm, is_treated=lambda t: t.plant_id == ts[0].plant_id)
    assert [(e.plant_id, e.code) for e in p.excluded] == [(ts[0].plant_id, "already fertilized")]


def test_a_plan_survives_its_dict_through_json(plans):
    p = plans["optimised"]
    q = FertilizePlan.from_dict(json.loads(json.dumps(p.to_dict())))
    assert q.order == p.order and q.excluded == p.excluded and q.canopies == p.canopies
    assert all(np.allclose(a.q_rad, b.q_rad) for a, b in zip(p.plants, q.plants, strict=True))
    assert q.to_dict() == p.to_dict()
