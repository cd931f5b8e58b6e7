"""``rowsight calibrate``: camera intrinsics from checkerboard or ChArUco views, T_robot_camera from a ground view."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from rowsight.cli.progress import progress_bar


def calibrate(
    images: Annotated[Path, typer.Argument(help="Board views: an image folder, a video, or a bag (--topic).")],
    out: Annotated[Path, typer.Option("--out", help="OpenCV calibration YAML to write (calib.yaml).")],
    board: Annotated[str, typer.Option(help="Target: checkerboard or charuco.")] = "checkerboard",
    cols: Annotated[int, typer.Option(help="Checkerboard: inner corners along a row; charuco: squares along a "
                                           "row.")] = 9,
    rows: Annotated[int, typer.Option(help="Checkerboard: inner corners along a column; charuco: squares along "
                                           "a column.")] = 6,
    square_m: Annotated[float, typer.Option(help="Side of one square, metres.")] = 0.025,
    marker_m: Annotated[float | None, typer.Option(help="Charuco: side of one marker, metres.")] = None,
    dictionary: Annotated[str, typer.Option(help="Charuco: OpenCV ArUco dictionary.")] = "DICT_4X4_50",
    ros_out: Annotated[Path | None, typer.Option(help="Also write a ROS camera_info YAML here.")] = None,
    picture: Annotated[Path | None, typer.Option(help="Reprojection picture (default: reprojection.png beside "
                                                      "--out).")] = None,
    ground: Annotated[Path | None, typer.Option(help="An image of the board lying face up on the ground under "
                                                     "the robot: writes T_robot_camera (needs "
                                                     "--board-origin-robot).")] = None,
    board_origin_robot: Annotated[str | None, typer.Option(help="X_M,Y_M[,YAW_DEG]: the ground board's origin in "
                                                                "the robot frame (x forward, y left) and its x "
                                                                "axis from robot x, counter-clockwise.")] = None,
    topic: Annotated[str | None, typer.Option(help="Image topic when IMAGES is a bag.")] = None,
    step: Annotated[int, typer.Option(help="Use every STEP-th frame (videos, bags).")] = 1,
    max_views: Annotated[int, typer.Option(help="At most this many views (spread evenly over those found).")] = 40,
    dist_coeffs: Annotated[int, typer.Option(help="Distortion coefficients: 4, 5 (plumb_bob) or 8 "
                                                  "(rational_polynomial).")] = 5,
    camera_name: Annotated[str, typer.Option(help="camera_name in the ROS YAML.")] = "camera",
) -> None:
    """Calibrate a camera from board views; print the RMS reprojection error overall and per image (outliers
    flagged); write OpenCV and ROS YAML (with T_robot_camera given a ground view) and reprojection.png.

    Example: rowsight calibrate views/ --board charuco --cols 8 --rows 6 --square-m 0.03 --marker-m 0.022
    --out calib.yaml --ros-out camera_info.yaml --ground ground.png --board-origin-robot 0.9,0.2,90
    """
    from rowsight.apps.calibrate import GroundTarget, parse_board_origin, run_calibrate
    from rowsight.core.errors import InputError
    from rowsight.vision.calibration import BoardSpec

    spec = BoardSpec(board, cols, rows, square_m, marker_m, dictionary)
    target = None
    if (ground is None) != (board_origin_robot is None):
        raise InputError("--ground" if ground is None else "--board-origin-robot",
                         "--ground and --board-origin-robot together", "only one of them")
    if ground is not None and board_origin_robot is not None:
        target = GroundTarget(ground, *parse_board_origin(board_origin_robot))
    with progress_bar("finding the board") as progress:
        res = run_calibrate(images, spec, out, ros_out=ros_out, picture=picture, ground=target, topic=topic,
                            step=step, max_views=max_views, dist_coeffs=dist_coeffs, camera_name=camera_name,
                            progress=progress)
    for line in res.lines():
        typer.echo(line)
