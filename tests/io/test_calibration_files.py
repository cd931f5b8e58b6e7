"""Calibration YAML: OpenCV FileStorage and ROS camera_info, round trips and invalid files."""

from __future__ import annotations

import copy
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
import yaml

from rowsight.core.camera import Camera, CameraIntrinsics
from rowsight.core.errors import CalibrationError
from rowsight.core.transforms import Transform3D
from rowsight.io.calibration import fov_deg, load_camera, load_intrinsics, save_opencv_yaml, save_ros_yaml

INTR = CameraIntrinsics(640, 480, 502.5, 501.25, 318.75, 241.5, (0.11, -0.21, 0.001, -0.002, 0.031))


@pytest.fixture
def camera() -> Camera:
    T = Transform3D.from_xyz_rpy([0.35, -0.05, 1.1], [np.pi, 0.05, -np.pi / 2])
    return Camera(INTR, T)


def assert_same_camera(a: Camera, b: Camera) -> None:
    assert a.intrinsics == b.intrinsics
    np.testing.assert_allclose(a.T_robot_camera.matrix(), b.T_robot_camera.matrix(), atol=1e-9)


# ---------------------------------------------------------------------------------------------- round trips
def test_opencv_yaml_is_readable_by_cv2_filestorage(tmp_path: Path, camera: Camera) -> None:
    path = tmp_path / "calib.yaml"
    save_opencv_yaml(camera, path)
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    try:
        assert fs.isOpened()
        assert int(fs.getNode("image_width").real()) == 640
        assert int(fs.getNode("image_height").real()) == 480
        np.testing.assert_allclose(fs.getNode("camera_matrix").mat(), INTR.K)
        np.testing.assert_allclose(fs.getNode("distortion_coefficients").mat().reshape(-1), INTR.dist)
        T = fs.getNode("T_robot_camera").mat()
        np.testing.assert_allclose(T, camera.T_robot_camera.matrix(), atol=1e-9)
    finally:
        fs.release()


def test_opencv_yaml_round_trip(tmp_path: Path, camera: Camera) -> None:
    save_opencv_yaml(camera, tmp_path / "calib.yaml")
    assert_same_camera(load_camera(tmp_path / "calib.yaml"), camera)


def test_intrinsics_only_file_needs_the_extrinsics_as_argument(tmp_path: Path, camera: Camera) -> None:
    save_opencv_yaml(INTR, tmp_path / "intr.yaml")
    assert load_intrinsics(tmp_path / "intr.yaml") == INTR
    assert_same_camera(load_camera(tmp_path / "intr.yaml", camera.T_robot_camera), camera)
    with pytest.raises(CalibrationError) as exc:
        load_camera(tmp_path / "intr.yaml")
    msg = str(exc.value)
    assert "\n" not in msg and msg.startswith(str(tmp_path / "intr.yaml")) and "'T_robot_camera'" in msg


def test_file_written_by_cv2_filestorage_loads(tmp_path: Path, camera: Camera) -> None:
    path = tmp_path / "cv.yaml"
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    fs.write("calibration_time", "Mon 1 Jan 2024")
    fs.write("image_width", 640)
    fs.write("image_height", 480)
    fs.write("camera_matrix", INTR.K)
    fs.write("distortion_coefficients", np.asarray(INTR.dist).reshape(1, -1))
    fs.write("avg_reprojection_error", 0.21)
    fs.write("T_robot_camera", camera.T_robot_camera.matrix())
    fs.release()
    assert_same_camera(load_camera(path), camera)


def test_ros_camera_info_round_trip(tmp_path: Path, camera: Camera) -> None:
    path = tmp_path / "camera_info.yaml"
    save_ros_yaml(camera, path, camera_name="row_cam")
    doc = yaml.safe_load(path.read_text())
    assert doc["camera_name"] == "row_cam" and doc["distortion_model"] == "plumb_bob"
    assert doc["projection_matrix"]["cols"] == 4
    assert_same_camera(load_camera(path), camera)


ROS_OST_YAML = """\
image_width: 1280
image_height: 720
camera_name: narrow_stereo
camera_matrix:
  rows: 3
  cols: 3
  data: [912.3412, 0.0, 641.0817, 0.0, 910.8762, 362.2209, 0.0, 0.0, 1.0]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [0.1206, -0.2401, 0.0013, -0.0008, 0.0]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
projection_matrix:
  rows: 3
  cols: 4
  data: [925.1, 0.0, 640.2, 0.0, 0.0, 928.4, 361.9, 0.0, 0.0, 0.0, 1.0, 0.0]
"""


def test_hand_written_ros_camera_calibration_file_loads(tmp_path: Path) -> None:
    path = tmp_path / "ost.yaml"
    path.write_text(ROS_OST_YAML)
    intr = load_intrinsics(path)
    assert intr.size == (1280, 720)
    expected = (912.3412, 910.8762, 641.0817, 362.2209)
    assert (intr.fx_px, intr.fy_px, intr.cx_px, intr.cy_px) == pytest.approx(expected)
    assert intr.dist == pytest.approx((0.1206, -0.2401, 0.0013, -0.0008, 0.0))
    cam = load_camera(path, Camera.nadir().T_robot_camera)
    assert cam.intrinsics == intr
    h, v = fov_deg(intr)
    assert 70 < h < 71 and 42 < v < 44


# ---------------------------------------------------------------------------------------------- invalid files
def _base() -> dict[str, Any]:
    return yaml.safe_load(ROS_OST_YAML)


def _mutate(fn: Callable[[dict[str, Any]], None]) -> str:
    doc = copy.deepcopy(_base())
    fn(doc)
    return yaml.safe_dump(doc, sort_keys=False)


def _set(key: str, value: Any) -> Callable[[dict[str, Any]], None]:
    def fn(doc: dict[str, Any]) -> None:
        doc[key] = value
    return fn


def _drop(key: str) -> Callable[[dict[str, Any]], None]:
    def fn(doc: dict[str, Any]) -> None:
        del doc[key]
    return fn


K_OK = [912.3, 0.0, 641.0, 0.0, 910.8, 362.2, 0.0, 0.0, 1.0]


def _mat(key: str, data: list[Any], rows: int = 3, cols: int = 3) -> str:
    """The base file with *key* set to a ``{rows, cols, data}`` matrix."""
    return _mutate(_set(key, {"rows": rows, "cols": cols, "data": data}))


def _K(data: list[Any], rows: int = 3, cols: int = 3) -> str:
    return _mat("camera_matrix", data, rows, cols)


def _T(data: list[float], rows: int = 4, cols: int = 4) -> str:
    return _mat("T_robot_camera", data, rows, cols)


EYE4 = np.eye(4).ravel().tolist()
NOT_ROTATION = [2.0, *EYE4[1:]]
BAD_LAST_ROW = [*EYE4[:14], 1.0, 1.0]

# (id, file text, fragment of the message; each must follow "FILE: expected ")
INVALID: list[tuple[str, str, str]] = [
    ("K 2x3", _K(K_OK[:6], rows=2), "key 'camera_matrix': a 3x3 matrix, got 2x3"),
    ("K nested 2x3", _mutate(_set("camera_matrix", [K_OK[:3], K_OK[3:6]])),
     "key 'camera_matrix': a 3x3 matrix, got 2x3"),
    ("K 6 values", _mutate(_set("camera_matrix", K_OK[:6])),
     "key 'camera_matrix': a 3x3 matrix, got 6 values"),
    ("K rows*cols mismatch", _K(K_OK[:8]), "key 'camera_matrix': 3x3 = 9 values, got 8"),
    ("K zero fx", _K([0.0, *K_OK[1:]]), "key 'camera_matrix': positive focal lengths, got fx=0"),
    ("K negative fy", _K([*K_OK[:4], -5.0, *K_OK[5:]]), "key 'camera_matrix': positive focal lengths"),
    ("K last row", _K([*K_OK[:8], 2.0]), "key 'camera_matrix': a camera matrix"),
    ("K skew", _K([K_OK[0], 3.0, *K_OK[2:]]), "key 'camera_matrix': zero skew"),
    ("K text", _K(["a"] * 9), "key 'camera_matrix': numbers"),
    ("K no data", _mutate(_set("camera_matrix", {"rows": 3, "cols": 3})),
     "key 'camera_matrix' with a 'data' list"),
    ("K empty", _mutate(_set("camera_matrix", None)), "key 'camera_matrix': a matrix, got no value"),
    ("K NaN", _K([float("nan"), *K_OK[1:]]), "key 'camera_matrix': finite values"),
    ("no K", _mutate(_drop("camera_matrix")), "key 'camera_matrix', got none"),
    ("no width", _mutate(_drop("image_width")), "key 'image_width', got none"),
    ("no height", _mutate(_drop("image_height")), "key 'image_height', got none"),
    ("width text", _mutate(_set("image_width", "wide")), "key 'image_width': a positive integer, got 'wide'"),
    ("width negative", _mutate(_set("image_width", -1280)),
     "key 'image_width': a positive integer, got -1280"),
    ("width fraction", _mutate(_set("image_width", 1280.5)), "key 'image_width': a positive integer"),
    ("dist 3", _mat("distortion_coefficients", [0.1, 0.2, 0.3], rows=1),
     "key 'distortion_coefficients': 0, 4, 5, 8, 12 or 14 coefficients, got 3"),
    ("fisheye", _mutate(_set("distortion_model", "equidistant")),
     "key 'distortion_model': plumb_bob or rational_polynomial"),
    ("T not rigid", _T(NOT_ROTATION), "key 'T_robot_camera': a proper rotation matrix"),
    ("T last row", _T(BAD_LAST_ROW), "key 'T_robot_camera': last row 0 0 0 1"),
    ("T 3x3", _T(np.eye(3).ravel().tolist(), 3, 3), "key 'T_robot_camera': a 4x4 matrix, got 3x3"),
    ("no T", ROS_OST_YAML, "key 'T_robot_camera' (4x4 camera pose in the robot frame), got none"),
    ("syntax", "image_width: 640\ncamera_matrix: [1, 2\nimage_height: 480\n",
     "calibration YAML, got a YAML syntax error"),
    ("tab", "image_width: 640\n\timage_height: 480\n", "calibration YAML, got a YAML syntax error (line 2)"),
    ("a list", "- 1\n- 2\n", "a YAML mapping of calibration keys, got list"),
    ("empty file", "", "a YAML mapping of calibration keys, got an empty file"),
]


@pytest.mark.parametrize(("text", "fragment"), [c[1:] for c in INVALID], ids=[c[0] for c in INVALID])
def test_invalid_calibration_is_a_one_line_error_naming_file_and_key(
    tmp_path: Path, text: str, fragment: str
) -> None:
    path = tmp_path / "calib.yaml"
    path.write_text(text)
    with pytest.raises(CalibrationError) as exc:
        load_camera(path)
    msg = str(exc.value)
    assert "\n" not in msg
    assert msg.startswith(f"{path}: expected ")
    assert fragment in msg, msg


def test_opencv_2x3_camera_matrix(tmp_path: Path) -> None:
    path = tmp_path / "calib.yaml"
    save_opencv_yaml(INTR, path)
    old = "rows: 3\n   cols: 3\n   dt: d\n   data: [ 502.5, 0, 318.75, 0, 501.25, 241.5, 0, 0, 1 ]"
    new = "rows: 2\n   cols: 3\n   dt: d\n   data: [ 502.5, 0, 318.75, 0, 501.25, 241.5 ]"
    text = path.read_text().replace(old, new)
    assert "rows: 2" in text
    path.write_text(text)
    with pytest.raises(CalibrationError, match="key 'camera_matrix': a 3x3 matrix, got 2x3"):
        load_intrinsics(path)


def test_missing_calibration_file(tmp_path: Path) -> None:
    with pytest.raises(CalibrationError) as exc:
        load_intrinsics(tmp_path / "none.yaml")
    assert str(exc.value).startswith(f"{tmp_path / 'none.yaml'}: expected a readable calibration YAML file")
