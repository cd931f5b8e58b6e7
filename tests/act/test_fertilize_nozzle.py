"""The nozzle's circle: clearance from the canopy, aim at the drip line, dose ∝ area, speed, valve timing."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rowsight.act.fertilize.config import FertilizeConfig
from rowsight.act.fertilize.nozzle import Canopy, circle_path, dose_ml, valve_commands


@pytest.mark.parametrize(("centre", "radius", "height"), [
    ((0.35, 0.15, -0.55), 0.10, 0.15),
    ((0.20, -0.30, -0.55), 0.05, 0.05),
    ((0.50, 0.00, -0.50), 0.18, 0.30),
])
@pytest.mark.parametrize("cfg", [FertilizeConfig(), FertilizeConfig(radial_clearance_m=0.0, vertical_clearance_m=0.04)])
def test_the_circle_never_enters_the_canopy_and_lands_on_the_drip_line(centre, radius, height, cfg):
    c = Canopy(centre, radius, height)
    p = circle_path(c, cfg, max_speed_mps=10.0)
    assert p.reason == ""
    assert (c.distance(p.tip_xyz_m) >= cfg.clearance_m - 1e-9).all()
    body = p.tip_xyz_m - cfg.tool_body_m * p.direction
    assert (c.segment_distance(p.tip_xyz_m, body) >= cfg.clearance_m - 1e-9).all()
    assert p.clearance_m >= cfg.clearance_m - 1e-9 and p.jet_clearance_m >= -1e-9
    ring = np.hypot(p.aim_xyz_m[:, 0] - centre[0], p.aim_xyz_m[:, 1] - centre[1])
    assert np.allclose(ring, radius) and np.allclose(p.aim_xyz_m[:, 2], centre[2])
    assert np.allclose(p.tip_xyz_m[0], p.tip_xyz_m[-1]), "one full circle"
    start_dir = p.tip_xyz_m[0, :2] - np.asarray(centre[:2])
    assert float(start_dir @ -np.asarray(centre[:2])) > 0, "the circle starts on the side facing the arm"


def test_a_canopy_wider_than_the_clearance_allows_is_refused():
    cfg = FertilizeConfig(radial_clearance_m=0.0, vertical_clearance_m=0.0, clearance_m=0.02)
    p = circle_path(Canopy((0.4, 0.0, -0.55), 0.1, 0.1), cfg, 10.0)
    assert p.reason.startswith("leaves in the way")


@pytest.mark.parametrize("rate", [100.0, 200.0, 400.0])
def test_the_dose_is_proportional_to_the_canopy_area_and_a_higher_rate_lengthens_the_circle(rate):
    cfg = FertilizeConfig(dose_ml_per_m2=rate, min_dose_ml=0.0)
    small, big = (circle_path(Canopy((0.4, 0.0, -0.55), r, 0.1), cfg, 10.0) for r in (0.05, 0.10))
    assert math.isclose(big.dose_ml / small.dose_ml, 4.0, rel_tol=1e-9)
    assert math.isclose(small.dose_ml, rate * math.pi * 0.05**2, rel_tol=1e-9)
    assert math.isclose(big.duration_s, big.dose_ml / cfg.flow_ml_per_s, rel_tol=1e-9)
    assert math.isclose(dose_ml(0.1, cfg), big.dose_ml)


def test_a_circle_too_fast_for_the_arm_is_slowed_with_a_lower_flow_or_refused():
    cfg = FertilizeConfig(flow_ml_per_s=20.0, min_flow_ml_per_s=0.5)
    c = Canopy((0.4, 0.0, -0.55), 0.10, 0.1)
    p = circle_path(c, cfg, max_speed_mps=0.2)
    assert p.reason == "" and p.speed_mps <= 0.2 + 1e-9
    assert math.isclose(p.flow_ml_per_s * p.duration_s, p.dose_ml, rel_tol=1e-9)
    assert p.flow_ml_per_s < cfg.flow_ml_per_s
    slow = circle_path(c, FertilizeConfig(flow_ml_per_s=20.0, min_flow_ml_per_s=5.0), max_speed_mps=0.05)
    assert slow.reason.startswith("arm too slow")


@pytest.mark.parametrize(("arrive", "duration", "latency", "expected"), [
    (2.0, 3.0, 0.05, (1.95, 4.95)),
    (2.0, 3.0, 0.0, (2.0, 5.0)),
    (0.5, 1.0, 0.2, (0.3, 1.3)),
])
def test_valve_commands_are_sent_latency_early(arrive, duration, latency, expected):
    assert np.allclose(valve_commands(arrive, duration, latency), expected)
