"""Hostile inputs to the io layer: det.txt rows that would hang or be misparsed, calibration files that are
bombs or put the camera under the ground, odometry in the wrong units or running backwards, and images
that are grey, 16-bit, with alpha or broken. Each gives one line naming the file (and line), or works."""

from __future__ import annotations

import math
import time
from pathlib import Path

import cv2
import numpy as np
import pytest

from rowsight.core.camera import Camera
from rowsight.core.errors import CalibrationError, InputError
from rowsight.io.calibration import load_camera, load_intrinsics, save_opencv_yaml, save_ros_yaml
from rowsight.io.images import read_image
from rowsight.io.mot import MAX_FRAME_NUMBER, read_mot, read_seqinfo, read_sequence_mot
from rowsight.io.odometry import (
    MAX_SPEED_MPS,
    OdometryTrack,
    check_odometry,
    read_odometry_csv,
    write_odometry_csv,
)
from rowsight.io.sources import open_source


def _one_line(exc: BaseException) -> str:
    msg = str(exc)
    assert "\n" not in msg and len(msg) < 500, msg
    return msg


# ---------------------------------------------------------------------------------------------------- det.txt
ROW = "{f},-1,10,20,30,40,0.9,-1,-1,-1"


def _det(tmp_path: Path, rows: list[str]) -> Path:
    p = tmp_path / "det.txt"
    p.write_text("\n".join(rows) + "\n")
    return p


def test_rows_of_different_lengths_with_equal_comma_totals_are_read_row_by_row(tmp_path: Path) -> None:
    # 10 + 8 + 12 values: 27 commas = 3 rows × 9, which the fast path took for a uniform 10-column file
    # (the third row's values then became frame 500, id 500)
    p = _det(tmp_path, ["1,-1,10,20,30,40,0.9,-1,-1,-1", "2,-1,11,21,31,41,0.8,-1",
                        "500,-1,12,22,32,42,0.7,-1,-1,-1,0,0"])
    rec = read_mot(p)
    assert rec.frame.tolist() == [1, 2, 500]
    assert rec.ids.tolist() == [-1, -1, -1]
    np.testing.assert_allclose(rec.xyxy[2], [12, 22, 44, 64])
    np.testing.assert_allclose(rec.scores, [0.9, 0.8, 0.7])


def test_a_frame_far_beyond_any_sequence_is_refused_at_once_with_its_line(tmp_path: Path) -> None:
    rows = [ROW.format(f=f) for f in range(1, 301)] + [ROW.format(f=99_999_999)]
    p = _det(tmp_path, rows)
    t0 = time.perf_counter()
    with pytest.raises(InputError) as exc:
        read_mot(p)
    assert time.perf_counter() - t0 < 2.0
    msg = _one_line(exc.value)
    assert msg.startswith(f"{p}:301: expected frame numbers up to {MAX_FRAME_NUMBER}")
    assert msg.endswith("got 99999999")


def test_frames_beyond_seq_length_are_refused(tmp_path: Path) -> None:
    p = _det(tmp_path, [ROW.format(f=1), ROW.format(f=300), ROW.format(f=301)])
    assert len(read_sequence_mot(p, 301)) == 3
    with pytest.raises(InputError) as exc:
        read_sequence_mot(p, 300)
    assert _one_line(exc.value) == f"{p}:3: expected frame numbers up to 300 (seqLength in seqinfo.ini), got 301"


@pytest.mark.parametrize(
    ("row", "fragment"),
    [
        ("1,-1,10,20,-30,40,0.9", "non-negative width and height, got -30, 40"),
        ("1,-1,10,20,nan,40,0.9", "a finite number in column 5 (width), got 'nan'"),
        ("1,-1,10,20,30,inf,0.9", "a finite number in column 6 (height), got 'inf'"),
        ("1,-1,10,abc,30,40,0.9", "a number in column 4 (top), got 'abc'"),
        ("x,-1,10,20,30,40,0.9", "a number in column 1 (frame), got 'x'"),
        ("1,1e30,10,20,30,40,0.9", "an id within"),
        ("1,-1,1e300,20,30,40,0.9", "box values (left, top, width, height) within"),
        ("1,-1,10,20", "at least 6 comma-separated values"),
    ],
)
def test_bad_cells_are_line_numbered_errors(tmp_path: Path, row: str, fragment: str) -> None:
    p = _det(tmp_path, [ROW.format(f=1), row])
    with pytest.raises(InputError) as exc:
        read_mot(p)
    msg = _one_line(exc.value)
    assert msg.startswith(f"{p}:2: expected "), msg
    assert fragment in msg, msg


@pytest.mark.parametrize(("key", "value"), [("seqLength", "99999999"), ("imWidth", "100000"),
                                            ("frameRate", "1e9")])
def test_seqinfo_sizes_are_bounded(tmp_path: Path, key: str, value: str) -> None:
    keys = {"seqLength": "300", "imWidth": "810", "imHeight": "1080", "frameRate": "30", key: value}
    (tmp_path / "seqinfo.ini").write_text("[Sequence]\n" + "".join(f"{k}={v}\n" for k, v in keys.items()))
    with pytest.raises(InputError, match=rf"seqinfo\.ini: expected key '{key}' at most"):
        read_seqinfo(tmp_path)


# ------------------------------------------------------------------------------------------------ calibration
def _bomb(key: str) -> str:
    lines = ["l0: &l0 [1, 1, 1, 1, 1, 1, 1, 1, 1]"]
    lines += [f"l{i}: &l{i} [{', '.join([f'*l{i - 1}'] * 9)}]" for i in range(1, 9)]
    return "\n".join(lines) + f"\n{key}: *l8\n"


def test_yaml_bomb_in_a_calibration_is_refused_naming_the_file(tmp_path: Path) -> None:
    p = tmp_path / "calib.yaml"
    p.write_text(_bomb("image_width"))
    t0 = time.perf_counter()
    with pytest.raises(CalibrationError) as exc:
        load_intrinsics(p)
    assert time.perf_counter() - t0 < 5.0
    msg = _one_line(exc.value)
    assert msg.startswith(f"{p}: expected a YAML document") and "alias" in msg


def test_exponent_numbers_in_a_calibration_are_numbers(tmp_path: Path) -> None:
    p = tmp_path / "calib.yaml"
    save_ros_yaml(Camera.nadir(width_px=1000, height_px=1000), p)
    p.write_text(p.read_text().replace("image_width: 1000", "image_width: 1e3"))
    assert load_intrinsics(p).width_px == 1000


def _with_T(tmp_path: Path, T: np.ndarray, layout: str) -> Path:
    p = tmp_path / f"calib_{layout}.yaml"
    cam = Camera.nadir(width_px=640, height_px=480, fx_px=500.0)
    (save_opencv_yaml if layout == "opencv" else save_ros_yaml)(cam, p)
    good = ", ".join(f"{v:.10g}" for v in cam.T_robot_camera.matrix().reshape(-1))
    bad = ", ".join(f"{v:.10g}" for v in T.reshape(-1))
    text = p.read_text()
    if layout == "opencv":
        text = text.replace(f"data: [ {good} ]", f"data: [ {bad} ]")
    else:
        import yaml

        doc = yaml.safe_load(text)
        doc["T_robot_camera"]["data"] = T.reshape(-1).tolist()
        text = yaml.safe_dump(doc)
    p.write_text(text)
    return p


@pytest.mark.parametrize("layout", ["opencv", "ros"])
@pytest.mark.parametrize(
    ("z", "R", "fragment"),
    [
        (0.0, None, "got z = 0 m (on or below the ground)"),
        (-1.0, None, "got z = -1 m (on or below the ground)"),
        (1.0, np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]]), "a camera looking down"),
    ],
    ids=["height 0", "below ground", "horizontal"],
)
def test_calibration_with_a_camera_that_cannot_see_the_ground(
    tmp_path: Path, layout: str, z: float, R: np.ndarray | None, fragment: str
) -> None:
    T = Camera.nadir().T_robot_camera.matrix()
    T[2, 3] = z
    if R is not None:
        T[:3, :3] = R
    p = _with_T(tmp_path, T, layout)
    with pytest.raises(CalibrationError) as exc:
        load_camera(p)
    msg = _one_line(exc.value)
    assert msg.startswith(f"{p}: expected key 'T_robot_camera': "), msg
    assert fragment in msg


@pytest.mark.parametrize(
    ("old", "new", "fragment"),
    [
        ("rows: 3\n  cols: 3\n  data: [", "rows: '3'\n  cols: 3\n  data: [", "integer rows and cols"),
        ("rows: 3\n  cols: 3\n  data: [", "rows: 3.5\n  cols: 3\n  data: [", "integer rows and cols"),
        ("image_height: 480", "image_height: .nan", "key 'image_height': a positive integer"),
        ("image_height: 480", "image_height: 1e9", "key 'image_height': a positive integer up to"),
        ("image_height: 480", "image_height: [480]", "key 'image_height': a positive integer"),
    ],
)
def test_ros_layout_wrong_types(tmp_path: Path, old: str, new: str, fragment: str) -> None:
    import yaml

    p = tmp_path / "calib.yaml"
    save_ros_yaml(Camera.nadir(width_px=640, height_px=480, fx_px=500.0), p)
    doc = yaml.safe_load(p.read_text())
    text = yaml.safe_dump(doc, default_flow_style=None, sort_keys=False)
    assert old in text, text
    p.write_text(text.replace(old, new, 1))
    with pytest.raises(CalibrationError) as exc:
        load_camera(p)
    msg = _one_line(exc.value)
    assert msg.startswith(f"{p}: expected ") and fragment in msg, msg


@pytest.mark.parametrize(
    ("data", "fragment"),
    [
        ("[ 500, 0, 319.5, 0, 500, 239.5, 0, 0, .nan ]", "key 'camera_matrix': finite values"),
        ("[ 500, 0, 319.5, 0, 500, 239.5, 0, 0 ]", "key 'camera_matrix': 3x3 = 9 values, got 8"),
        ("[ -500, 0, 319.5, 0, 500, 239.5, 0, 0, 1 ]", "positive focal lengths"),
        ("[ a, 0, 319.5, 0, 500, 239.5, 0, 0, 1 ]", "key 'camera_matrix': numbers"),
        ("[ [500, 0], 319.5, 0, 500, 239.5, 0, 0, 1 ]", "key 'camera_matrix'"),
    ],
)
def test_opencv_layout_malformed_matrices(tmp_path: Path, data: str, fragment: str) -> None:
    p = tmp_path / "calib.yaml"
    save_opencv_yaml(Camera.nadir(width_px=640, height_px=480, fx_px=500.0), p)
    lines = p.read_text().splitlines()
    k = lines.index("camera_matrix: !!opencv-matrix")
    lines[k + 4] = f"   data: {data}"
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(CalibrationError) as exc:
        load_camera(p)
    msg = _one_line(exc.value)
    assert msg.startswith(f"{p}: expected ") and fragment in msg, msg


# --------------------------------------------------------------------------------------------------- odometry
HEADER = "frame,t_s,x_odom_m,y_odom_m,yaw_odom_rad,speed_mps"


def _odo(tmp_path: Path, yaw: np.ndarray, *, x_scale: float = 1.0, t_scale: float = 1.0,
         speed: float = 0.4) -> Path:
    n = len(yaw)
    t = np.arange(n) / 30.0
    x = speed * t * x_scale
    rows = [f"{i + 1},{t[i] * t_scale:.6f},{x[i]:.6f},0,{yaw[i]:.6f},{speed:.3f}" for i in range(n)]
    p = tmp_path / "odometry.csv"
    p.write_text(HEADER + "\n" + "\n".join(rows) + "\n")
    return p


def test_radians_with_a_wrap_around_are_accepted(tmp_path: Path) -> None:
    yaw = np.arange(120) * (0.5 / 30.0) + 3.0  # 0.5 rad/s through +π
    wrapped = (yaw + np.pi) % (2 * np.pi) - np.pi
    track = read_odometry_csv(_odo(tmp_path, wrapped))
    assert len(track) == 120


@pytest.mark.parametrize(
    "yaw_deg",
    [np.arange(60) * (10.0 / 30.0),  # turning at 10°/s, written in degrees
     np.random.default_rng(0).normal(0.0, 0.3, 60),  # driving straight with 0.3° heading jitter
     np.arange(60) * (90.0 / 30.0) + 100.0],  # far beyond 2π
    ids=["turn", "jitter", "large"],
)
def test_yaw_in_degrees_is_refused_with_file_and_line(tmp_path: Path, yaw_deg: np.ndarray) -> None:
    p = _odo(tmp_path, yaw_deg)
    with pytest.raises(InputError) as exc:
        read_odometry_csv(p)
    msg = _one_line(exc.value)
    assert msg.startswith(f"{p}:") and "yaw_odom_rad in radians" in msg


def test_degrees_hint_names_the_likely_mistake(tmp_path: Path) -> None:
    with pytest.raises(InputError, match=r"odometry\.csv:3: .*\(yaw in degrees\? the column is yaw_odom_rad\)"):
        read_odometry_csv(_odo(tmp_path, np.arange(60) * (10.0 / 30.0)))


@pytest.mark.parametrize(
    ("kwargs", "fragment"),
    [
        ({"x_scale": 1000.0}, "positions in metres moving at most"),  # millimetres
        ({"t_scale": 1000.0}, "t_s in seconds"),  # milliseconds
        ({"speed": 40.0}, f"speed_mps within ±{MAX_SPEED_MPS:g} m/s"),
    ],
    ids=["millimetres", "milliseconds", "speed"],
)
def test_implausible_units_are_refused(tmp_path: Path, kwargs: dict, fragment: str) -> None:
    p = _odo(tmp_path, np.zeros(30), **kwargs)
    with pytest.raises(InputError) as exc:
        read_odometry_csv(p)
    msg = _one_line(exc.value)
    assert msg.startswith(f"{p}:") and fragment in msg, msg


def test_time_going_backwards_names_the_line_even_in_unsorted_files(tmp_path: Path) -> None:
    p = tmp_path / "odometry.csv"
    p.write_text(f"{HEADER}\n3,0.2,0.02,0,0,0.1\n1,0.0,0,0,0,0.1\n2,0.3,0.01,0,0,0.1\n")
    with pytest.raises(InputError) as exc:
        read_odometry_csv(p)
    msg = _one_line(exc.value)
    # sorted by frame: frame 3 (line 2, t 0.2) follows frame 2 (line 4, t 0.3)
    assert msg.startswith(f"{p}:2: expected t_s increasing with the frame number (frame 3 after frame 2)")
    assert "on line 4: time going backwards" in msg


def test_time_standing_still_is_refused(tmp_path: Path) -> None:
    p = tmp_path / "odometry.csv"
    p.write_text(f"{HEADER}\n1,0.0,0,0,0,0\n2,0.0,0,0,0,0\n")
    with pytest.raises(InputError, match=r"odometry\.csv:3: .*time standing still"):
        read_odometry_csv(p)


def test_written_odometry_reads_back(tmp_path: Path) -> None:
    t = np.arange(50) / 30.0
    track = OdometryTrack(np.arange(1, 51), t, 0.4 * t, np.zeros(50), 0.2 * t, np.full(50, 0.4))
    check_odometry(track)
    write_odometry_csv(tmp_path / "o.csv", track)
    assert len(read_odometry_csv(tmp_path / "o.csv")) == 50


def test_check_odometry_without_a_file_names_the_frame() -> None:
    t = np.arange(5) / 30.0
    track = OdometryTrack(np.arange(1, 6), t, np.zeros(5), np.zeros(5), np.array([0, 0, 0, 30.0, 30.0]))
    with pytest.raises(InputError, match=r"^odometry frame 4: expected yaw_odom_rad in radians"):
        check_odometry(track)


# ----------------------------------------------------------------------------------------------------- images
def test_grey_16bit_and_alpha_images_decode_to_bgr8(tmp_path: Path) -> None:
    grey = np.full((20, 30), 128, np.uint8)
    deep = np.zeros((20, 30, 3), np.uint16)
    deep[..., 1] = 60000
    alpha = np.zeros((20, 30, 4), np.uint8)
    alpha[..., 1], alpha[..., 3] = 200, 10
    for name, img in (("grey", grey), ("deep", deep), ("alpha", alpha)):
        cv2.imwrite(str(tmp_path / f"{name}.png"), img)
        out = read_image(tmp_path / f"{name}.png")
        assert out.dtype == np.uint8 and out.shape == (20, 30, 3), name
    assert read_image(tmp_path / "grey.png")[0, 0].tolist() == [128, 128, 128]
    assert read_image(tmp_path / "deep.png")[0, 0].tolist() == [0, 60000 >> 8, 0]
    assert read_image(tmp_path / "alpha.png")[0, 0].tolist() == [0, 200, 0]


def test_undecodable_frames_are_counted_and_skipped(tmp_path: Path) -> None:
    img = np.zeros((16, 16, 3), np.uint8)
    img[..., 1] = 200
    for i in (1, 3):
        cv2.imwrite(str(tmp_path / f"{i:03d}.png"), img)
    (tmp_path / "002.png").write_bytes(b"not a png at all")
    (tmp_path / "004.png").write_bytes(b"")
    with open_source(tmp_path) as src:
        frames = list(src)
        assert [f.index for f in frames] == [0, 2]
        assert src.stats.undecodable == 2 and src.stats.frames == 2


def test_grey_images_reach_the_detector_as_three_channels(tmp_path: Path) -> None:
    cv2.imwrite(str(tmp_path / "001.png"), np.full((16, 16), 90, np.uint8))
    with open_source(tmp_path) as src:
        frame = next(iter(src))
    assert frame.image.shape == (16, 16, 3)
    assert math.isfinite(frame.t_s)


@pytest.mark.parametrize("rate", [1e9, math.inf, -1.0])
def test_frame_rate_is_bounded(tmp_path: Path, rate: float) -> None:
    cv2.imwrite(str(tmp_path / "001.png"), np.zeros((8, 8, 3), np.uint8))
    with pytest.raises(InputError, match="frame_rate_hz: expected a"):
        open_source(tmp_path, frame_rate_hz=rate)
