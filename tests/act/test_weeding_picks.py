"""Pick points, every exclusion reason, keep-out geometry (property test over random layouts), the config."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rowsight.act.weeding import (
    EXCLUSION_CODES,
    GantryConfig,
    KeepOut,
    MotionModel,
    SimulatedGantry,
    WristObservation,
    keep_outs,
    pick_points,
    plan_picks,
    plan_waypoints,
)
from rowsight.act.weeding.fsm import TargetMachine
from rowsight.act.weeding.picks import path_conflicts, segment_hits_box, travel_height
from rowsight.core.errors import ConfigError
from tests.act.test_weeding_builders import NAN, FakeWrist, crop_grid, fake_capture, make_plants, random_layout


@pytest.mark.parametrize(("soil", "h", "z"), [(0.0, 0.08, 0.04), (0.02, 0.10, 0.07), (-0.03, 0.06, 0.0)])
def test_pick_z_is_the_mean_of_soil_and_plant_top(soil, h, z):
    p = make_plants([{"x": 0.4, "y": 0.3, "soil": soil, "h": h}])
    xyz = pick_points(p)[0]
    assert xyz[:2].tolist() == [0.4, 0.3]
    assert xyz[2] == pytest.approx(z)
    plan = plan_picks(p)
    assert plan.targets[0].xyz_m == pytest.approx((0.4, 0.3, z))


CROP = {"x": 0.40, "y": 0.40, "crop": True, "d": 0.10, "h": 0.12, "id": 1}  # keep-out x, y in [0.33, 0.47]


@pytest.mark.parametrize(("weed", "code", "text"), [
    ({"x": 0.4, "y": 0.1, "h": NAN}, "no_depth", "no depth"),
    ({"x": 0.4, "y": 0.1, "soil": NAN}, "no_depth", "no depth"),
    ({"x": 0.9, "y": 0.1}, "outside_workspace", "outside the workspace"),
    ({"x": 0.4, "y": -0.05}, "outside_workspace", "outside the workspace"),
    ({"x": 0.4, "y": 0.1, "h": 0.01}, "too_low", "below the minimum height: 10 mm < 15 mm"),
    ({"x": 0.4, "y": 0.1, "soil": -0.30, "h": 0.1}, "z_unreachable", "outside the z travel"),
    ({"x": 0.4, "y": 0.1, "soil": 0.30, "h": 0.2}, "z_unreachable", "outside the z travel"),
    ({"x": 0.46, "y": 0.4, "d": 0.02}, "under_canopy", "under the canopy of crop 1"),  # base inside the box
    ({"x": 0.4, "y": 0.4, "d": 0.02}, "under_canopy", "under the canopy of crop 1"),   # right under it
    ({"x": 0.48, "y": 0.4, "d": 0.01}, "keep_out", "keep-out of crop 1"),             # jaws (20 mm) reach it
])
def test_every_exclusion_reason(weed, code, text):
    plan = plan_picks(make_plants([CROP, {**weed, "id": 7}]))
    assert plan.targets == ()
    (exc,) = plan.excluded
    assert (exc.plant_id, exc.code) == (7, code)
    assert text in exc.reason
    assert code in EXCLUSION_CODES


def test_a_weed_just_clear_of_the_jaws_is_a_target():
    plan = plan_picks(make_plants([CROP, {"x": 0.50, "y": 0.4, "d": 0.01, "id": 7}]))  # 30 mm > 20 mm jaws
    assert [t.plant_id for t in plan.targets] == [7]


def test_a_crop_too_tall_to_pass_over_blocks_every_pick():
    tall = {**CROP, "h": 0.40}
    plan = plan_picks(make_plants([tall, {"x": 0.1, "y": 0.1, "id": 7}]))
    assert plan.targets == () and plan.excluded[0].code == "travel_blocked"


def test_keep_out_box_and_travel_height():
    cfg = GantryConfig(keep_out_margin_m=0.02)
    p = make_plants([CROP, {**CROP, "id": 2, "x": 0.1, "h": NAN}])
    a, b = keep_outs(p, cfg)
    assert a.lo[:2] == pytest.approx((0.33, 0.33)) and a.hi == pytest.approx((0.47, 0.47, 0.14))
    assert b.hi[2] == pytest.approx(cfg.unknown_crop_height_m + cfg.keep_out_margin_m)  # no depth: assumed height
    assert travel_height(cfg, (a,)) == pytest.approx(0.15)  # over the crop, 10 mm clear
    assert travel_height(cfg, ()) == cfg.safe_z_m
    assert travel_height(cfg, (KeepOut(3, (0, 0, -1), (1, 1, 0.3)),)) == pytest.approx(0.31)


@pytest.mark.parametrize(("a", "b", "hit"), [
    ((0, 0, 0.5), (1, 1, 0.5), False),        # level, above
    ((0.5, 0.5, 0.5), (0.5, 0.5, 0.0), True),  # vertical into it
    ((0.0, 0.5, 0.1), (1.0, 0.5, 0.1), True),  # level through it
    ((0.0, 0.9, 0.1), (1.0, 0.9, 0.1), False),  # level beside it
    ((0.0, 0.0, 0.3), (0.8, 0.8, 0.3), True),  # diagonal grazing the top face (closed box)
])
def test_segment_box(a, b, hit):
    assert segment_hits_box(a, b, (0.3, 0.3, -1.0), (0.7, 0.7, 0.3)) is hit


@pytest.mark.parametrize("seed", range(12))
def test_no_path_point_enters_a_keep_out_over_random_layouts(seed):
    """The executed (ruckig-sampled) tool path, refinements included, never enters a crop volume."""
    rng = np.random.default_rng(100 + seed)
    rows = [{**c, "x": c["x"] + rng.uniform(-0.04, 0.04), "y": c["y"] + rng.uniform(-0.04, 0.04),
             "h": rng.uniform(0.05, 0.3), "d": rng.uniform(0.04, 0.12)} for c in crop_grid()]
    for i in range(14):
        rows.append({"x": rng.uniform(0, 0.8), "y": rng.uniform(0, 0.8), "d": rng.uniform(0.005, 0.04),
                     "h": rng.uniform(0.05, 0.12), "id": 300 + i})
    plants = make_plants(rows)
    cfg = GantryConfig(path_sample_s=0.01)
    plan = plan_picks(plants, cfg, "optimised")
    assert len(plan.targets) + len(plan.excluded) == 14 and not plan.path_problems
    pts, _ = plan_waypoints(plan, cfg)
    assert path_conflicts(pts, plan.keep_outs, cfg.gripper_radius_m) == []
    # the wrist camera shifts every pick point by up to 30 mm: the machine re-checks the refined points
    answers = {}
    for t in plan.targets:
        dx, dy = rng.uniform(-0.02, 0.02, size=2)
        answers[t.plant_id] = WristObservation("weed", (t.xyz_m[0] + dx, t.xyz_m[1] + dy, t.xyz_m[2]))
    drv = SimulatedGantry(gantry=cfg)
    fsm = TargetMachine(drv, FakeWrist(answers), fake_capture, cfg, plan, lambda t, xyz: True)
    drv.move_to((*cfg.home_xyz_m[:2], plan.travel_z_m))
    drv.wait(10.0)
    for t, b in zip(plan.targets, plan.bins, strict=True):
        fsm.run(t, cfg.bins_xy_m[b], b)
    path = drv.path
    assert len(path) > 100
    for box in plan.keep_outs:
        inside = box.grown(cfg.gripper_radius_m).contains(path[:, 1:4])
        assert not inside.any(), f"tool inside the keep-out of crop {box.plant_id} at {path[inside][0]}"


def test_random_layouts_exclude_weeds_under_canopies():
    plan = plan_picks(random_layout(1))
    codes = {e.code for e in plan.excluded}
    assert "under_canopy" in codes and plan.targets


def test_config_defaults_are_the_papers_and_validated():
    cfg = GantryConfig()
    assert cfg.max_speed_xy_mps == 0.5 and cfg.min_plant_height_m == 0.015 and cfg.bins == "side"
    back = GantryConfig(bins="back")
    assert len(back.bins_xy_m) == 3 and all(x < back.workspace_x_m[0] for x, _ in back.bins_xy_m)
    side = GantryConfig(bins="side")
    assert all(y < 0 or y > 0.8 for _, y in side.bins_xy_m)
    assert GantryConfig.from_mapping({"bins": "custom", "custom_bins_xy_m": [[0.85 - 0.1, -0.05]]}).bins_xy_m == \
        ((0.75, -0.05),)


@pytest.mark.parametrize(("mapping", "text"), [
    ({"speed": 1.0}, "unknown key 'speed'"),
    ({"max_speed_xy_mps": 0.0}, "max_speed_xy_mps"),
    ({"max_speed_z_mps": math.inf}, "max_speed_z_mps"),
    ({"bins": "front"}, "bins"),
    ({"bins": "custom"}, "at least one bin"),
    ({"bins": "custom", "custom_bins_xy_m": [[2.0, 0.0]]}, "inside the travel range"),
    ({"safe_z_m": 0.5}, "safe_z_m"),
    ({"workspace_x_m": [0.0, 1.0]}, "inside travel_x_m"),
    ({"home_xyz_m": [0.0, 0.0, 1.0]}, "home_xyz_m"),
])
def test_config_rejects(mapping, text):
    with pytest.raises(ConfigError, match=text.replace("(", r"\(")):
        GantryConfig.from_mapping(mapping)


def test_motion_model_is_per_instance():
    a, b = MotionModel(GantryConfig()), MotionModel(GantryConfig(max_speed_xy_mps=0.25))
    assert b.duration((0, 0, 0.3), (0.8, 0, 0.3)) > a.duration((0, 0, 0.3), (0.8, 0, 0.3))
