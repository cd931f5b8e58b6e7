import numpy as np
import pytest

from rowsight.core.camera import Camera, CameraIntrinsics
from rowsight.core.errors import CalibrationError
from rowsight.core.transforms import Transform3D


def test_nadir_geometry_matches_pinhole():
    cam = Camera.nadir(height_m=1.5, width_px=810, height_px=1080, fx_px=1280)
    assert cam.metres_per_pixel() == pytest.approx(1.5 / 1280)
    # principal point looks at the point below the camera
    np.testing.assert_allclose(cam.pixel_to_ground([[404.5, 539.5]]), [[0.0, 0.0]], atol=1e-12)
    # forward (robot +x) is up in the image, left (robot +y) is left in the image
    uv = cam.ground_to_pixel([[0.1, 0.0], [0.0, 0.1]])
    assert uv[0, 1] < 539.5 and uv[1, 0] < 404.5


@pytest.mark.parametrize("dist", [(), (0.05, -0.02, 0.001, -0.001, 0.01)])
@pytest.mark.parametrize("yaw", [0.0, 0.3])
def test_pixel_ground_round_trip(dist, yaw):
    base = Camera.nadir(height_m=1.2, forward_offset_m=0.4, yaw_rad=yaw)
    intr = CameraIntrinsics(810, 1080, 1280, 1275, 400, 545, dist)
    cam = base.with_intrinsics(intr)
    uv = np.array([[10.0, 20.0], [400.0, 500.0], [800.0, 1070.0]])
    back = cam.ground_to_pixel(cam.pixel_to_ground(uv))
    np.testing.assert_allclose(back, uv, atol=1e-3)


def test_tilted_camera_ray_above_horizon_is_nan():
    # camera looking forward, 20° below the horizon: the top rows of the image see the sky
    R_forward = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    c, s = np.cos(np.radians(20.0)), np.sin(np.radians(20.0))
    R = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]]) @ R_forward
    cam = Camera(CameraIntrinsics(640, 480, 500, 500, 319.5, 239.5), Transform3D(R, [0, 0, 1.0]))
    g = cam.pixel_to_ground([[320, 5], [320, 400]])
    assert np.isnan(g[0]).all()
    assert g[1, 0] > 0  # in front of the robot


def test_homography_matches_projection():
    cam = Camera.nadir(yaw_rad=0.2, forward_offset_m=0.3)
    xy = np.array([[0.3, 0.1], [0.5, -0.2]])
    h = cam.ground_homography() @ np.column_stack([xy, np.ones(2)]).T
    np.testing.assert_allclose((h[:2] / h[2]).T, cam.ground_to_pixel(xy), atol=1e-9)


def test_footprint_is_a_rectangle_for_nadir():
    cam = Camera.nadir(height_m=1.5, fx_px=1280)
    fp = cam.footprint_robot_m(points_per_edge=1)
    assert fp[:, 0].max() - fp[:, 0].min() == pytest.approx(1079 * 1.5 / 1280)
    assert fp[:, 1].max() - fp[:, 1].min() == pytest.approx(809 * 1.5 / 1280)


def test_scaled_intrinsics():
    intr = CameraIntrinsics(800, 600, 1000, 1000, 399.5, 299.5)
    half = intr.scaled(0.5)
    assert half.size == (400, 300)
    assert half.cx_px == pytest.approx(199.5)


@pytest.mark.parametrize(
    "args",
    [
        (0, 480, 500, 500, 320, 240),
        (640, 480, -1, 500, 320, 240),
        (640, 480, 500, 0, 320, 240),
        (640, 480, 500, 500, float("nan"), 240),
        (640, 480, 500, 500, 320, 240, (0.1, 0.2, 0.3)),
    ],
)
def test_invalid_intrinsics(args):
    with pytest.raises(CalibrationError):
        CameraIntrinsics(*args)
