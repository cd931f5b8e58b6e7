"""rowsight calibrate: synthetic board views through a known camera → intrinsics, T_robot_camera, files, errors."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from rowsight.apps.calibrate import GroundTarget, parse_board_origin, run_calibrate
from rowsight.core.errors import CalibrationError, InputError
from rowsight.core.transforms import Transform3D
from rowsight.io.calibration import load_camera, load_intrinsics
from rowsight.vision.calibration import BoardDetector, BoardSpec, board_on_ground, outlier_views

SIZE = (640, 480)
K = np.array([[620.0, 0.0, 322.0], [0.0, 610.0, 236.0], [0.0, 0.0, 1.0]])
DIST = np.array([-0.12, 0.05, 0.001, -0.0008, 0.0])
SQUARE_PX = 40  # texture pixels per square


def checker_texture(board: BoardSpec, margin_px: int = 40) -> tuple[np.ndarray, np.ndarray]:
    """A checkerboard texture and the texture pixel (centre convention) of the board origin."""
    w, h = (board.cols + 1) * SQUARE_PX + 2 * margin_px, (board.rows + 1) * SQUARE_PX + 2 * margin_px
    tex = np.full((h, w), 255, np.uint8)
    for j in range(board.rows + 1):
        for i in range(board.cols + 1):
            if (i + j) % 2 == 0:
                y, x = margin_px + j * SQUARE_PX, margin_px + i * SQUARE_PX
                tex[y:y + SQUARE_PX, x:x + SQUARE_PX] = 0
    return tex, np.array([margin_px + SQUARE_PX - 0.5, margin_px + SQUARE_PX - 0.5])


def charuco_texture(board: BoardSpec, margin_px: int = 40) -> tuple[np.ndarray, np.ndarray]:
    size = (board.cols * SQUARE_PX + 2 * margin_px, board.rows * SQUARE_PX + 2 * margin_px)
    return board.charuco_board().generateImage(size, marginSize=margin_px), np.array([margin_px - 0.5] * 2)


def render(board: BoardSpec, T_camera_board: Transform3D, dist: np.ndarray = DIST) -> np.ndarray:
    """The board seen through K, *dist* at *T_camera_board* (every pixel's ray meets the board plane)."""
    tex, origin = (checker_texture if board.kind == "checkerboard" else charuco_texture)(board)
    w, h = SIZE
    vv, uu = np.mgrid[0:h, 0:w].astype(np.float32)
    xn = cv2.undistortPoints(np.stack([uu.ravel(), vv.ravel()], 1).reshape(-1, 1, 2), K, dist).reshape(-1, 2)
    Hn = np.column_stack([T_camera_board.R[:, 0], T_camera_board.R[:, 1], T_camera_board.t_m])
    b = np.column_stack([xn, np.ones(len(xn))]) @ np.linalg.inv(Hn).T
    ppm = SQUARE_PX / board.square_m
    mx = (b[:, 0] / b[:, 2] * ppm + origin[0]).reshape(h, w).astype(np.float32)
    my = (b[:, 1] / b[:, 2] * ppm + origin[1]).reshape(h, w).astype(np.float32)
    img = cv2.remap(tex, mx, my, cv2.INTER_LINEAR, borderValue=170)
    return cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)


def view_poses(board: BoardSpec, n: int, seed: int = 0) -> list[Transform3D]:
    """Board poses in front of the camera, tilted up to ~25°, the board near the image centre."""
    rng = np.random.default_rng(seed)
    centre = np.array([(board.cols - 1) / 2, (board.rows - 1) / 2, 0.0]) * board.square_m
    if board.kind == "charuco":
        centre = np.array([board.cols / 2, board.rows / 2, 0.0]) * board.square_m
    out = []
    for _ in range(n):
        R = Transform3D.from_xyz_rpy([0, 0, 0], [*rng.uniform(-0.45, 0.45, 2), rng.uniform(-0.3, 0.3)]).R
        t = np.array([*rng.uniform(-0.03, 0.03, 2), rng.uniform(0.42, 0.52)]) - R @ centre
        out.append(Transform3D(R, t))
    return out


def write_views(folder: Path, board: BoardSpec, n: int = 6, seed: int = 0) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    for k, T in enumerate(view_poses(board, n, seed)):
        cv2.imwrite(str(folder / f"view{k:02d}.png"), render(board, T))
    return folder


CHECKER = BoardSpec("checkerboard", 7, 5, 0.03)
CHARUCO = BoardSpec("charuco", 7, 5, 0.03, 0.022, "DICT_4X4_50")


@pytest.mark.parametrize("board", [CHECKER, CHARUCO], ids=["checkerboard", "charuco"])
def test_recovers_intrinsics(tmp_path, board):
    views = write_views(tmp_path / "views", board)
    res = run_calibrate(views, board, tmp_path / "calib.yaml", ros_out=tmp_path / "camera_info.yaml")
    k = res.calibration.intrinsics
    assert k.fx_px == pytest.approx(K[0, 0], rel=0.015)
    assert k.fy_px == pytest.approx(K[1, 1], rel=0.015)
    assert k.cx_px == pytest.approx(K[0, 2], abs=4.0)
    assert k.cy_px == pytest.approx(K[1, 2], abs=4.0)
    assert res.calibration.rms_px < 0.3
    assert len(res.calibration.views) == 6 and not res.calibration.outliers.any()
    for path in (tmp_path / "calib.yaml", tmp_path / "camera_info.yaml"):
        assert load_intrinsics(path) == k
    pic = cv2.imread(str(tmp_path / "reprojection.png"))
    assert pic is not None and pic.shape[1] >= 480
    assert any("RMS reprojection error" in line for line in res.lines())


CHECKER_ORIENTED = BoardSpec("checkerboard", 8, 5, 0.03)  # one even, one odd count: no half-turn ambiguity


@pytest.mark.parametrize(("board", "yaw_deg"), [(CHARUCO, -90.0), (CHARUCO, 90.0), (CHECKER_ORIENTED, -90.0),
                                                (CHECKER_ORIENTED, 90.0)],
                         ids=["charuco", "charuco-turned", "checkerboard", "checkerboard-turned"])
def test_ground_view_gives_T_robot_camera(tmp_path, board, yaw_deg):
    views = write_views(tmp_path / "views", board)
    # the camera 0.4 m above the ground looking straight down, image top forwards, 0.3 m ahead of the robot origin;
    # the board turned both ways round: the origin must be found from the pattern, not from OpenCV's corner order
    T_robot_camera = Transform3D(np.array([[0.0, -1, 0], [-1, 0, 0], [0, 0, -1]]), np.array([0.3, 0.05, 0.4]))
    origin = (0.45, 0.15) if yaw_deg < 0 else (0.15, -0.05)
    T_robot_board = board_on_ground(*origin, math.radians(yaw_deg))
    cv2.imwrite(str(tmp_path / "ground.png"), render(board, T_robot_camera.inverse() @ T_robot_board))
    target = GroundTarget(tmp_path / "ground.png", *origin, yaw_deg)
    res = run_calibrate(views, board, tmp_path / "out" / "calib.yaml", ros_out=tmp_path / "out" / "ros.yaml",
                        ground=target)
    assert res.ground_rms_px is not None and res.ground_rms_px < 0.5
    for path in ("calib.yaml", "ros.yaml"):
        cam = load_camera(tmp_path / "out" / path)
        assert np.allclose(cam.T_robot_camera.t_m, T_robot_camera.t_m, atol=0.01)
        assert np.allclose(cam.T_robot_camera.R, T_robot_camera.R, atol=0.02)
    assert (tmp_path / "out" / "reprojection.png").is_file()


def test_too_few_views_names_the_images(tmp_path):
    views = write_views(tmp_path / "views", CHECKER, n=2)
    cv2.imwrite(str(views / "blank.png"), np.full((480, 640, 3), 128, np.uint8))
    with pytest.raises(InputError, match=r"at least 3 images, got 2 \(found in: view00.png, view01.png; "
                                         r"not found in: blank.png\)"):
        run_calibrate(views, CHECKER, tmp_path / "calib.yaml")
    assert not (tmp_path / "calib.yaml").exists()


def test_ground_view_without_board(tmp_path):
    views = write_views(tmp_path / "views", CHECKER_ORIENTED, n=4)
    cv2.imwrite(str(tmp_path / "ground.png"), np.full((480, 640, 3), 128, np.uint8))
    with pytest.raises(InputError, match=r"ground.png: expected the board .* lying on the ground, got no board found"):
        run_calibrate(views, CHECKER_ORIENTED, tmp_path / "calib.yaml",
                      ground=GroundTarget(tmp_path / "ground.png", 0, 0))


def test_ground_view_refuses_a_half_turn_symmetric_checkerboard(tmp_path):
    views = write_views(tmp_path / "views", CHECKER, n=4)
    with pytest.raises(InputError, match=r"--ground: expected a ChArUco board, or a checkerboard with one even and "
                                         r"one odd count .* got a checkerboard 7x5"):
        run_calibrate(views, CHECKER, tmp_path / "calib.yaml", ground=GroundTarget(tmp_path / "ground.png", 0, 0))
    assert not (tmp_path / "calib.yaml").exists()


def test_ground_view_of_another_size(tmp_path):
    views = write_views(tmp_path / "views", CHECKER_ORIENTED, n=4)
    cv2.imwrite(str(tmp_path / "ground.png"), np.full((240, 320, 3), 128, np.uint8))
    with pytest.raises(CalibrationError, match="calibrated size 640x480 px, got 320x240 px"):
        run_calibrate(views, CHECKER_ORIENTED, tmp_path / "calib.yaml",
                      ground=GroundTarget(tmp_path / "ground.png", 0, 0))


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"kind": "circles", "cols": 7, "rows": 5, "square_m": 0.03}, "--board: expected checkerboard or charuco"),
    ({"kind": "checkerboard", "cols": 1, "rows": 5, "square_m": 0.03}, "--cols: expected inner corners"),
    ({"kind": "checkerboard", "cols": 7, "rows": 5, "square_m": -1.0}, "--square-m"),
    ({"kind": "charuco", "cols": 7, "rows": 5, "square_m": 0.03}, "--marker-m"),
    ({"kind": "charuco", "cols": 7, "rows": 5, "square_m": 0.03, "marker_m": 0.04}, "--marker-m"),
    ({"kind": "charuco", "cols": 7, "rows": 5, "square_m": 0.03, "marker_m": 0.02, "dictionary": "DICT_9"},
     "--dictionary"),
    ({"kind": "charuco", "cols": 12, "rows": 12, "square_m": 0.03, "marker_m": 0.02, "dictionary": "DICT_4X4_50"},
     "at least 72 markers"),
])
def test_bad_board_options(kwargs, match):
    with pytest.raises(InputError, match=match):
        BoardSpec(**kwargs)


@pytest.mark.parametrize(("text", "expected"), [("0.8,0.1", (0.8, 0.1, 0.0)), ("1, -0.2, 90", (1.0, -0.2, 90.0))])
def test_parse_board_origin(text, expected):
    assert parse_board_origin(text) == expected


@pytest.mark.parametrize("text", ["1", "a,b", "1,2,3,4", "nan,0", "1000,0"])
def test_parse_board_origin_refuses(text):
    with pytest.raises(InputError, match="--board-origin-robot"):
        parse_board_origin(text)


def test_outliers_flag_the_odd_view():
    assert outlier_views(np.array([0.1, 0.12, 0.11, 1.5])).tolist() == [False, False, False, True]
    assert not outlier_views(np.array([0.1, 0.25, 0.11])).any()  # under OUTLIER_MIN_PX


def test_detector_finds_no_board_in_noise():
    img = np.random.default_rng(0).integers(0, 255, (480, 640, 3), dtype=np.uint8)
    assert BoardDetector(CHECKER).detect(img) is None
    assert BoardDetector(CHARUCO).detect(img) is None


def run_cli(*args: object) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "rowsight", "calibrate", *map(str, args)], capture_output=True,
                          text=True)


def test_cli_prints_the_errors_per_image(tmp_path):
    views = write_views(tmp_path / "views", CHECKER, n=4)
    out = run_cli(views, "--cols", 7, "--rows", 5, "--square-m", 0.03, "--out", tmp_path / "c.yaml")
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert any(line.startswith("RMS reprojection error") for line in lines)
    assert sum(line.strip().startswith("view0") for line in lines) == 4
    assert load_intrinsics(tmp_path / "c.yaml").width_px == 640


@pytest.mark.parametrize(("args", "match"), [
    (("--ground", "g.png"), "--board-origin-robot: expected --ground and --board-origin-robot together"),
    (("--board", "charuco"), "--marker-m: expected the side of a ChArUco marker"),
])
def test_cli_bad_options_one_line(tmp_path, args, match):
    out = run_cli(tmp_path, "--out", tmp_path / "c.yaml", *args)
    assert out.returncode == 2
    assert out.stderr.strip().splitlines() == [f"error: {out.stderr.strip()[7:]}"] and match in out.stderr


def test_max_views_spreads_the_views_used(tmp_path):
    views = write_views(tmp_path / "views", CHECKER, n=8, seed=3)
    res = run_calibrate(views, CHECKER, tmp_path / "calib.yaml", max_views=3)
    names = [v.name for v in res.calibration.views]
    assert len(names) == 3 and names[0] == "view00.png" and names[-1] in ("view06.png", "view07.png")
