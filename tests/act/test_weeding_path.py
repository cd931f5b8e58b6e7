"""Legs between the stops of a pick: per-segment heights, combined moves, the fallback, the carried weed."""

from __future__ import annotations

import numpy as np
import pytest
from ruckig import InputParameter, Ruckig, Synchronization, Trajectory

from rowsight.act.ledger import open_ledger
from rowsight.act.weeding import GantryConfig, MotionModel, PickPlan, SimulatedGantry, WeedingCycle, plan_picks
from rowsight.act.weeding.path import (
    LegPlanner,
    approach_height,
    direct_bound,
    move_clear,
    plan_leg,
    segment_floor,
)
from rowsight.act.weeding.picks import TRAVEL_CLEARANCE_M, keep_outs, path_conflicts, segment_hits_box
from tests.act.test_weeding_builders import (
    FakeWrist,
    crop_grid,
    fake_capture,
    free_weeds_layout,
    make_plants,
    random_layout,
)

CFG = GantryConfig(keep_out_margin_m=0.02)  # the geometry below is worked out with a 20 mm margin
CROP = {"x": 0.40, "y": 0.40, "crop": True, "d": 0.10, "h": 0.12, "id": 1}  # keep-out [0.33, 0.47]², top 0.14
BOXES = keep_outs(make_plants([CROP]), CFG)  # with the 20 mm jaws: [0.31, 0.49]²


def _clear(points, boxes=BOXES, carry=False):
    """Every move of *points* clear of *boxes* (jaws, travel clearance and, carrying, the hanging weed)."""
    m = MotionModel(CFG)
    lift = TRAVEL_CLEARANCE_M + (CFG.carry_margin_m if carry else 0.0)
    return all(move_clear(m.move(points[i], points[i + 1]), boxes, CFG, lift) for i in range(len(points) - 1))


@pytest.mark.parametrize(("a", "b", "carry", "z"), [
    ((0.1, 0.2), (0.7, 0.2), False, 0.10),   # beside the crop: the minimum clearance, not the crop's height
    ((0.1, 0.4), (0.7, 0.4), False, 0.15),   # over it: its top 0.14 + 10 mm
    ((0.1, 0.4), (0.7, 0.4), True, 0.18),    # carrying: + the 30 mm the weed hangs below the jaws
    ((0.1, 0.48), (0.7, 0.48), False, 0.15),  # the jaws (20 mm) would brush its side: counts
    ((0.1, 0.50), (0.7, 0.50), False, 0.10),  # 10 mm further: clear
    ((0.2, 0.1), (0.6, 0.7), False, 0.15),   # diagonal across it
])
def test_the_floor_of_a_segment_counts_only_the_keep_outs_it_passes_over(a, b, carry, z):
    assert segment_floor(a, b, BOXES, CFG, carry) == pytest.approx(z)


def test_a_clear_straight_segment_is_one_combined_move_descending_while_travelling():
    legs = LegPlanner(BOXES, CFG, MotionModel(CFG))
    s, e = (0.05, 0.05, 0.30), (0.70, 0.20, 0.10)
    leg = legs(s, e)
    assert leg is not None and leg.combined and leg.kind == "direct"
    assert leg.points.tolist() == [list(s), list(e)]
    assert leg.duration_s == pytest.approx(MotionModel(CFG).duration(s, e))
    # the old way (level at the height over every crop, then down) is slower
    old = MotionModel(CFG).path_duration([s, (s[0], s[1], 0.15), (e[0], e[1], 0.15), e])
    assert leg.duration_s < old


def test_a_segment_that_would_clip_a_keep_out_falls_back_to_a_safe_path():
    s, e = (0.10, 0.40, 0.13), (0.70, 0.40, 0.10)  # straight through the crop at 0.10–0.13 m
    assert segment_hits_box(s, e, BOXES[0].grown(CFG.gripper_radius_m).lo, BOXES[0].grown(CFG.gripper_radius_m).hi)
    leg = plan_leg(s, e, BOXES, CFG, MotionModel(CFG))
    assert leg is not None and not leg.combined
    assert leg.points[0].tolist() == list(s) and leg.points[-1].tolist() == list(e)
    assert leg.points[1:-1, 2].min() >= 0.15 - 1e-12  # via points at the floor over the crop
    assert _clear(leg.points)
    assert path_conflicts(leg.points, BOXES, CFG.gripper_radius_m) == []


def test_a_carried_weed_is_checked_where_it_hangs():
    s, e = (0.10, 0.40, 0.165), (0.70, 0.40, 0.165)  # 15 mm over the crop's 0.15 floor: fine for empty jaws
    assert _clear([s, e]) and not _clear([s, e], carry=True)
    assert plan_leg(s, e, BOXES, CFG, MotionModel(CFG)).combined
    carried = plan_leg(s, e, BOXES, CFG, MotionModel(CFG), carry=True)
    assert not carried.combined and carried.points[:, 2].max() == pytest.approx(0.18)
    assert _clear(carried.points, carry=True)


@pytest.mark.parametrize("seed", range(6))
def test_the_direct_bound_is_the_lowest_clear_straight_segment(seed):
    rng = np.random.default_rng(seed)
    boxes = keep_outs(make_plants(crop_grid()), CFG)
    checked = 0
    for _ in range(30):
        fixed = np.array([*rng.uniform(-0.08, 0.85, 2), rng.uniform(0.13, 0.30)])
        free = rng.uniform(0.0, 0.8, 2)
        if any(b.grown(CFG.gripper_radius_m).contains([[*free, 0.0]]).any() for b in boxes):
            continue
        for carry in (False, True):
            for vary_end in (False, True):
                z = direct_bound(fixed, free, boxes, CFG, carry, vary_end)
                if not -1.0 < z < 0.5:
                    continue
                pts = [fixed, (*free, z)] if vary_end else [(*free, z), fixed]
                low = [fixed, (*free, z - 2e-3)] if vary_end else [(*free, z - 2e-3), fixed]
                assert _clear(pts, boxes, carry)
                assert not _clear(low, boxes, carry)
                checked += 1
    assert checked > 10


def test_moves_stay_on_their_segment_even_where_ruckig_cannot_synchronise_the_phase():
    a, b = np.array([0.20, -0.08, 0.18]), np.array([0.0, 0.0, 0.30])  # z limits the speed, x the acceleration
    # ruckig's own 3-axis trajectory falls back to time synchronisation and leaves the line by millimetres
    otg, inp, tr = Ruckig(3), InputParameter(3), Trajectory(3)
    inp.current_position, inp.target_position = a.tolist(), b.tolist()
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = CFG.max_velocity, CFG.max_acceleration, CFG.max_jerk
    inp.synchronization = Synchronization.Phase
    otg.calculate(inp, tr)
    u = (b - a) / np.linalg.norm(b - a)

    def off(p):
        return np.linalg.norm((p - a) - np.outer((p - a) @ u, u), axis=1).max()

    ts = np.linspace(0, tr.duration, 100)
    assert off(np.array([tr.at_time(t)[0] for t in ts])) > 1e-3
    # the motion model moves along the line with the limits projected on it
    mv = MotionModel(CFG).move(a, b)
    s = mv.sample(0.005)
    assert off(s[:, 1:]) < 1e-9
    assert mv.progress_range() == pytest.approx((0.0, mv.length_m))
    v = np.abs(np.diff(s[:, 1:], axis=0)) / np.diff(s[:, 0])[:, None]
    assert (v <= np.array(CFG.max_velocity) + 1e-6).all()


def test_the_approach_height_keeps_the_jaws_clear_and_the_wrist_camera_in_range():
    p = make_plants([{"x": 0.4, "y": 0.2, "h": 0.08, "id": 7}])
    (t,) = plan_picks(p).targets
    assert approach_height(t, CFG) == pytest.approx(0.10)  # top 0.08 + 20 mm (= the minimum clearance)
    low_cam = GantryConfig(wrist_camera_offset_m=(0.0, 0.05, 0.03))
    assert approach_height(t, low_cam) == pytest.approx(0.08 + 0.07 - 0.03)  # camera 7 cm over the top
    tall = plan_picks(make_plants([{"x": 0.4, "y": 0.2, "h": 0.16, "id": 7}])).targets[0]
    assert approach_height(tall, CFG) == pytest.approx(0.18)


@pytest.mark.parametrize(("layout", "bins"), [(free_weeds_layout, "back"), (free_weeds_layout, "side"),
                                              (random_layout, "back"), (random_layout, "side")])
def test_the_estimate_is_the_simulated_clock_and_the_path_is_clear(tmp_path, layout, bins):
    cfg = GantryConfig(bins=bins, path_sample_s=0.01, keep_out_margin_m=0.02)
    plants = layout(6)
    plan = plan_picks(plants, cfg)
    assert plan.targets and not plan.path_problems
    drv = SimulatedGantry(gantry=cfg)
    with open_ledger(f"sqlite:///{tmp_path / 'l.db'}") as led:
        res = WeedingCycle(led, "r", "p", plan, drv, FakeWrist(), fake_capture, cfg, plants=plants).run()
    assert res.picked == len(plan.targets)
    assert res.total_time_s == pytest.approx(plan.estimated_s, rel=1e-9)
    path = res.path
    for box in plan.keep_outs:
        assert not box.grown(cfg.gripper_radius_m).contains(path[:, 1:4]).any()
    # below the minimum clearance only straight above a weed (the descent, the grasp and the pull)
    low = path[path[:, 3] < cfg.safe_z_m - 1e-9]
    picks = np.array([t.xyz_m[:2] for t in plan.targets])
    d = np.linalg.norm(low[:, None, 1:3] - picks[None], axis=2).min(axis=1)
    assert (d < 1e-9).all()
    # some travel flew lower than the height over every crop: the heights come from the path
    above = path[np.linalg.norm(path[:, None, 1:3] - picks[None], axis=2).min(axis=1) > 0.05]
    assert above[:, 3].min() < plan.travel_z_m - 0.02


def test_picks_are_faster_than_the_issue_floor_with_side_bins():
    rates = [plan_picks(free_weeds_layout(seed), GantryConfig(bins="side")).weeds_per_min for seed in range(4)]
    assert min(rates) >= 12.0
    back = [plan_picks(free_weeds_layout(seed)).weeds_per_min for seed in range(4)]
    assert np.mean(back) >= 11.0


def test_a_version_1_plan_is_still_read_with_its_global_heights():
    plan = plan_picks(free_weeds_layout(0))
    d = plan.to_dict()
    assert PickPlan.from_dict(d) == plan
    old = {k: v for k, v in d.items() if k not in ("approach_z_m", "lift_z_m", "bin_z_m")} | {"version": 1}
    back = PickPlan.from_dict(old)
    assert back.heights(0) == (plan.travel_z_m, plan.carry_z_m)
    assert back.drop_height(plan.bins[0]) == plan.carry_z_m
    with pytest.raises(Exception, match="version 1 or 2"):
        PickPlan.from_dict({**d, "version": 3})
