"""A camera 1.4 m up, pitched 30° forward from nadir (paper 001's mount): projections against hand-computed values."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rowsight.core.camera import Camera, CameraIntrinsics
from rowsight.core.transforms import Transform3D

H, PITCH, F = 1.4, math.radians(30.0), 1100.0
CX, CY = 639.5, 479.5
S, C = math.sin(PITCH), math.cos(PITCH)
# camera axes in the robot frame: z (optical) forward-down, x (image right) = robot right (-y), y = z × x
R_ROBOT_CAMERA = np.column_stack([[0.0, -1.0, 0.0], [-C, 0.0, -S], [S, 0.0, -C]])


@pytest.fixture(scope="module")
def camera() -> Camera:
    return Camera(CameraIntrinsics(1280, 960, F, F, CX, CY), Transform3D(R_ROBOT_CAMERA, np.array([0.0, 0.0, H])))


@pytest.mark.parametrize(("uv", "xy"), [
    ((CX, CY), (H * math.tan(PITCH), 0.0)),                                       # the principal ray
    ((CX, CY - 200), (H * math.tan(PITCH + math.atan(200 / F)), 0.0)),            # 200 px up: farther ahead
    ((CX, CY + 300), (H * math.tan(PITCH - math.atan(300 / F)), 0.0)),            # 300 px down: nearer
    ((CX + 300, CY), (H * math.tan(PITCH), -300 / F * H / C)),                     # 300 px right: robot right
    ((CX - 150, CY), (H * math.tan(PITCH), 150 / F * H / C)),
])
def test_pixels_meet_the_ground_where_trigonometry_says(camera: Camera, uv, xy) -> None:
    got = camera.pixel_to_ground(np.array([uv]))[0]
    assert got == pytest.approx(xy, abs=1e-9)
    assert camera.project(np.array([[*xy, 0.0]]))[0] == pytest.approx(uv, abs=1e-6)


def test_the_depth_of_the_principal_ground_point_is_the_slant_range(camera: Camera) -> None:
    p = camera.backproject(np.array([[CX, CY]]), np.array([H / C]))[0]
    assert p == pytest.approx((H * math.tan(PITCH), 0.0, 0.0), abs=1e-9)


def test_a_leaf_above_the_soil_projects_farther_on_the_ground_plane(camera: Camera) -> None:
    """Why a tilted camera needs the leaves' height: a leaf tip 0.1 m up, 1.0 m ahead, lands on the ground plane
    at 1.0 · H / (H − 0.1) when its pixel is projected to z = 0 (similar triangles through the optical centre)."""
    uv = camera.project(np.array([[1.0, 0.0, 0.1]]))
    assert camera.pixel_to_ground(uv)[0, 0] == pytest.approx(1.0 * H / (H - 0.1), rel=1e-9)
