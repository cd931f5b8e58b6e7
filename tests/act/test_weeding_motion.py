"""Ruckig move times against the analytic profiles; sampled moves stay on their segment."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rowsight.act.weeding import GantryConfig, MotionModel, trapezoid_time


def _model(v: float, a: float, j: float) -> MotionModel:
    return MotionModel(GantryConfig(max_speed_xy_mps=v, max_accel_xy_mps2=a, max_jerk_xy_mps3=j))


@pytest.mark.parametrize(("d", "v", "a"), [
    (0.6, 0.5, 1.5),    # cruise reached
    (0.1, 0.5, 1.5),    # triangular: never at full speed
    (0.8, 0.5, 0.5),
    (0.02, 0.5, 10.0),
])
def test_single_axis_time_equals_the_trapezoid_with_unbounded_jerk(d, v, a):
    m = _model(v, a, 1e9)
    assert m.duration((0, 0, 0.3), (d, 0, 0.3)) == pytest.approx(trapezoid_time(d, v, a), rel=1e-4)


@pytest.mark.parametrize(("d", "v", "a", "j"), [(0.6, 0.5, 1.5, 15.0), (0.8, 0.4, 1.0, 5.0)])
def test_single_axis_time_equals_the_jerk_limited_profile(d, v, a, j):
    m = _model(v, a, j)
    assert m.duration((0, 0, 0.3), (0, d, 0.3)) == pytest.approx(trapezoid_time(d, v, a, j), rel=1e-6)


def test_z_is_slower_and_a_synchronised_move_takes_its_slowest_axis():
    m = MotionModel(GantryConfig())
    tz = m.duration((0.2, 0.2, 0.25), (0.2, 0.2, 0.05))
    tx = m.duration((0.2, 0.2, 0.25), (0.4, 0.2, 0.25))
    assert tz > tx  # 0.2 m at 0.2 m/s vs 0.2 m at 0.5 m/s
    both = m.duration((0.2, 0.2, 0.25), (0.4, 0.2, 0.05))
    assert both == pytest.approx(max(tz, tx), rel=1e-6)


def test_moves_are_symmetric_and_zero_length_moves_take_no_time():
    m = MotionModel(GantryConfig())
    a, b = (0.1, 0.7, 0.25), (0.6, 0.05, 0.25)
    assert m.duration(a, b) == pytest.approx(m.duration(b, a), rel=1e-9)
    assert m.duration(a, a) == 0.0


def test_sampled_moves_stay_on_the_straight_segment():
    m = MotionModel(GantryConfig())
    a, b = np.array([0.05, 0.7, 0.25]), np.array([0.7, 0.1, 0.25])
    mv = m.move(a, b)
    s = mv.sample(0.01)
    assert s[0, 0] == 0.0 and s[-1, 0] == pytest.approx(mv.duration_s)
    assert np.allclose(s[0, 1:], a) and np.allclose(s[-1, 1:], b)
    assert np.allclose(s[:, 3], 0.25)  # level move stays level
    u = (b - a) / np.linalg.norm(b - a)
    off = (s[:, 1:] - a) - np.outer((s[:, 1:] - a) @ u, u)
    assert np.abs(off).max() < 1e-6  # phase synchronisation: on the line
    v = np.abs(np.diff(s[:, 1:3], axis=0)) / 0.01
    assert v.max() <= 0.5 + 1e-6


def test_the_analytic_reference_refuses_regimes_it_does_not_model():
    with pytest.raises(Exception, match="long enough"):
        trapezoid_time(0.001, 0.5, 1.5, 15.0)
    assert trapezoid_time(0.0, 0.5, 1.5) == 0.0
    assert math.isclose(trapezoid_time(0.6, 0.5, 1.5), 0.6 / 0.5 + 0.5 / 1.5)
