"""Scenarios (registry and contract), driving and wheel odometry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rowsight.core.errors import UnknownNameError
from rowsight.core.transforms import Pose2D, wrap_angle
from rowsight.sim.topdown import SCENARIOS, ScenarioContext
from rowsight.sim.topdown.motion import Path, drive
from tests.sim.conftest import small_sim


def test_unknown_scenario_is_rejected_with_the_known_names() -> None:
    with pytest.raises(UnknownNameError) as exc:
        small_sim().run("zigzag")
    msg = str(exc.value)
    assert "zigzag" in msg
    for name in ("straight", "back-and-forth", "stop-and-go", "leave-reenter"):
        assert name in msg


def _ctx(frames: int | None) -> ScenarioContext:
    return ScenarioContext((-0.15, 0.15), 0.08, 0.8, (0.35, 0.45), 30.0, frames)


@pytest.mark.parametrize("name", SCENARIOS.names())
@pytest.mark.parametrize("frames", [None, 90])
def test_every_scenario_drives_inside_the_speed_band(name: str, frames: int | None) -> None:
    rng = np.random.default_rng(0)
    plan = SCENARIOS.create(name).plan(_ctx(frames), rng)
    tr = drive(
        plan,
        frame_rate_hz=30.0,
        frames=frames,
        speed_range_mps=(0.35, 0.45),
        lateral_drift_m=0.02,
        heading_wobble_rad=0.008,
        rng=rng,
    )
    if frames is not None:
        assert len(tr) == frames
    else:
        assert 150 <= len(tr) <= 2000
    assert np.all(np.abs(tr.speed_mps) <= 0.45 + 1e-9)
    step = np.hypot(np.diff(tr.x_m), np.diff(tr.y_m)) * 30.0
    assert np.all(step < 0.5)  # no jumps: at most the top speed plus drift
    np.testing.assert_allclose(tr.t_s, np.arange(len(tr)) / 30.0)
    cruising = np.abs(tr.speed_mps) > 0.3
    assert cruising.mean() > 0.4


def test_straight_run_follows_the_row_with_small_drift_and_wobble() -> None:
    run = small_sim().run("straight", seed=2)
    tr = run.trajectory
    assert 280 <= len(tr) <= 320  # ≈ 4 m at ≈ 0.4 m/s
    assert np.abs(tr.y_m).max() < 0.1
    assert np.abs(np.asarray(wrap_angle(tr.yaw_rad))).max() < 0.06
    assert np.std(tr.y_m) > 1e-4 and np.std(tr.yaw_rad) > 1e-4  # not a perfect line


def test_stop_and_go_stops() -> None:
    tr = small_sim().run("stop-and-go", seed=1).trajectory
    stopped = np.abs(tr.speed_mps) < 1e-9
    starts = np.flatnonzero(np.diff(stopped.astype(int)) == 1)
    assert len(starts) == 3
    assert np.all(np.diff(tr.x_m)[stopped[:-1] & stopped[1:]] == 0)  # standing still


def test_path_arcs_are_continuous() -> None:
    path = Path(Pose2D(1.0, 2.0, 0.3)).line(1.0).arc(0.5, math.pi / 2).line(0.5).arc(0.4, -math.pi)
    s = np.linspace(-0.5, path.length_m + 0.5, 2001)
    x, y, yaw = path.poses(s)
    ds = np.hypot(np.diff(x), np.diff(y))
    np.testing.assert_allclose(ds, np.diff(s), rtol=1e-6, atol=1e-9)  # unit speed along the path
    assert yaw[-1] == pytest.approx(0.3 + math.pi / 2 - math.pi)


@pytest.mark.parametrize("scenario", ["straight", "back-and-forth", "leave-reenter"])
def test_odometry_stays_within_the_configured_noise(scenario: str) -> None:
    sim = small_sim(
        odometry_scale_error=0.01, odometry_distance_noise=0.02, odometry_yaw_noise_rad_per_sqrt_m=0.005
    )
    run = sim.run(scenario, seed=4)
    tr, od = run.trajectory, run.odometry
    assert abs(od.scale - 1.0) <= 0.03 + 1e-12
    start = tr.pose(0)
    path_len = float(np.sum(np.hypot(np.diff(tr.x_m), np.diff(tr.y_m))))
    for i in range(25, len(tr), 25):
        pred = start @ od.pose(i)  # odometry starts at the identity at frame 0
        true = tr.pose(i)
        travelled = float(np.sum(np.hypot(np.diff(tr.x_m[: i + 1]), np.diff(tr.y_m[: i + 1]))))
        yaw_bound = 5 * 0.005 * math.sqrt(travelled)  # 5 σ of the heading random walk
        assert abs(float(wrap_angle(pred.yaw_rad - true.yaw_rad))) <= yaw_bound
        step = travelled / i
        pos_bound = (
            3 * 0.01 * travelled  # the scale error is clipped at 3 σ
            + 5 * 0.02 * step * math.sqrt(i)  # per-frame noise averages out
            + yaw_bound * travelled  # heading error swings the path
        )
        assert math.hypot(pred.x_m - true.x_m, pred.y_m - true.y_m) <= pos_bound
    assert path_len > 1.0
    speed_err = np.abs(od.speed_mps[1:] - tr.speed_mps[1:])
    assert np.median(speed_err) < 0.02


def test_noise_free_odometry_equals_the_true_motion() -> None:
    sim = small_sim(
        odometry_scale_error=0.0, odometry_distance_noise=0.0, odometry_yaw_noise_rad_per_sqrt_m=0.0
    )
    run = sim.run("leave-reenter", seed=1, frames=400)
    start = run.trajectory.pose(0)
    for i in (50, 200, 399):
        pred, true = start @ run.odometry.pose(i), run.trajectory.pose(i)
        assert pred.x_m == pytest.approx(true.x_m, abs=1e-9) and pred.y_m == pytest.approx(true.y_m, abs=1e-9)
        assert float(wrap_angle(pred.yaw_rad - true.yaw_rad)) == pytest.approx(0.0, abs=1e-9)
