"""The fertilizing arm: DH/YAML/URDF building, FK/IK round trips, reach and joint-limit reasons."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from rowsight.act.fertilize.arm import ArmModel, default_arm
from rowsight.core.errors import InputError


@pytest.fixture(scope="module")
def arm() -> ArmModel:
    return default_arm()


def test_the_shipped_arm_is_a_5_dof_arm_of_about_1_m_reach(arm: ArmModel):
    assert arm.n_joints == 5
    assert arm.joint_names == ("base_yaw", "shoulder", "elbow", "wrist_pitch", "wrist_roll")
    assert 0.95 <= arm.reach_m <= 1.05
    assert np.allclose(arm.fk(arm.home_q_rad).t_m[:2], [0.0, 0.05], atol=1e-9)  # straight up, nozzle bent


@pytest.mark.parametrize("seed", range(8))
def test_fk_ik_round_trip_from_a_nearby_seed(arm: ArmModel, seed: int):
    rng = np.random.default_rng(seed)
    q = rng.uniform(0.6 * arm.lower_rad, 0.6 * arm.upper_rad)
    T = arm.fk(q)
    res = arm.ik(T.t_m, T.R[:, 2], q + rng.normal(0, 0.15, arm.n_joints))
    assert res.ok, res.reason
    assert res.position_error_m < 1e-3 and res.direction_error_rad < math.radians(0.5)
    assert arm.within_limits(res.q_rad)
    assert np.allclose(arm.fk(res.q_rad).t_m, T.t_m, atol=1e-3)


@pytest.mark.parametrize(("xyz", "direction"), [
    ((0.40, 0.10, -0.30), (0.0, 0.0, -1.0)),
    ((0.40, 0.10, -0.30), (0.2, 0.1, -1.0)),
    ((0.30, -0.30, -0.35), (-0.1, 0.1, -1.0)),
    ((-0.40, -0.05, -0.30), (0.0, 0.0, -1.0)),
    ((0.20, 0.00, 0.70), (0.0, 0.0, 1.0)),
])
def test_reachable_points_solve_to_a_millimetre_with_the_direction(arm: ArmModel, xyz, direction):
    res = arm.ik(xyz, direction)
    assert res.ok, res.reason
    assert res.position_error_m < 1e-3
    d = np.asarray(direction) / np.linalg.norm(direction)
    assert float(arm.fk(res.q_rad).R[:, 2] @ d) > math.cos(math.radians(0.5))


@pytest.mark.parametrize(("xyz", "reason"), [
    ((1.10, 0.30, -0.30), "out of reach: 1.21 m > 1.01 m"),
    ((0.00, 0.00, 1.30), "out of reach: 1.20 m > 1.01 m"),
])
def test_a_point_beyond_reach_is_reported(arm: ArmModel, xyz, reason):
    res = arm.ik(xyz, (0, 0, -1))
    assert not res.ok and res.reason == reason


def test_a_point_that_needs_a_joint_past_its_limit_names_the_joint(arm: ArmModel):
    res = arm.ik((0.20, 0.0, -0.80), (0, 0, -1))  # far below the shoulder: the shoulder folds past -135°
    assert not res.ok
    assert res.reason.startswith("joint 2 limit (shoulder")
    assert arm.within_limits(res.q_rad), "the best pose found is still inside the limits"


def test_a_narrow_limit_is_reported_not_exceeded(tmp_path: Path):
    text = Path(__file__).parents[2].joinpath("src/rowsight/configs/arm_robolink5.yaml").read_text()
    p = tmp_path / "arm.yaml"
    p.write_text(text.replace("limits_deg: [-150, 150]", "limits_deg: [-20, 20]"))
    arm = ArmModel.from_yaml(p)
    res = arm.ik((0.0, 0.45, -0.30), (0, 0, -1))  # 90° to the left: the base yaw cannot turn there
    assert not res.ok and res.reason.startswith("joint 1 limit")


@pytest.mark.parametrize(("edit", "expected"), [
    (("format: rowsight-arm", "format: other"), "format 'rowsight-arm'"),
    (("limits_deg: [-150, 150]", "limits_deg: [150, -150]"), "lower < upper"),
    (("d_m: 0.10", "d_m: .nan"), "finite number"),
    (("d_m: 0.10", "dd_m: 0.10"), "with keys"),
])
def test_bad_arm_files_are_refused_with_one_line(tmp_path: Path, edit, expected):
    text = Path(__file__).parents[2].joinpath("src/rowsight/configs/arm_robolink5.yaml").read_text()
    p = tmp_path / "arm.yaml"
    p.write_text(text.replace(*edit, 1))
    with pytest.raises(InputError, match=expected):
        ArmModel.from_yaml(p)


URDF = """<?xml version="1.0"?>
<robot name="two">
  <link name="base"/><link name="l1"/><link name="l2"/><link name="tip"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="0 0 0.1" rpy="0 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
  <joint name="t" type="fixed"><parent link="l2"/><child link="tip"/><origin xyz="0 0 0.5" rpy="0 0 0"/></joint>
</robot>
"""


def test_a_urdf_arm_builds_and_solves_positions(tmp_path: Path):
    p = tmp_path / "two.urdf"
    p.write_text(URDF)
    arm = ArmModel.from_urdf(p, base_elements=["base"])
    assert arm.n_joints == 2 and math.isclose(arm.reach_m, 0.5, abs_tol=1e-9)
    q = np.array([0.5, 0.7])
    T = arm.fk(q)
    res = arm.ik(T.t_m, T.R[:, 2], [0.3, 0.5])
    assert res.ok, res.reason
    assert np.allclose(res.q_rad, q, atol=1e-3)
