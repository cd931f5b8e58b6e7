"""Odometry CSV files and ``OdometryTrack``."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from rowsight.core.errors import InputError
from rowsight.core.transforms import Pose2D
from rowsight.io.odometry import OdometryTrack, read_odometry_csv, write_odometry_csv

HEADER = "frame,t_s,x_odom_m,y_odom_m,yaw_odom_rad,speed_mps"


def write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "odometry.csv"
    p.write_text(text)
    return p


def test_read_and_look_up_by_0_based_index(tmp_path: Path) -> None:
    rows = "1,0.0,0.0,0.0,0.0,0.5\n2,0.1,0.05,0.01,0.02,0.5\n\n# comment\n3,0.2,0.1,0.02,0.04,-0.25\n"
    p = write(tmp_path, f"{HEADER}\n{rows}")
    track = read_odometry_csv(p)
    assert len(track) == 3
    assert track.frame.tolist() == [1, 2, 3]
    odo = track.at_frame(1)  # file frame 2
    assert odo is not None
    assert odo.T_odom_robot.as_tuple() == pytest.approx((0.05, 0.01, 0.02))
    assert odo.speed_mps == pytest.approx(0.5)
    assert track.at_frame(2).speed_mps == pytest.approx(-0.25)  # type: ignore[union-attr]
    assert track.at_frame(3) is None and track.at_frame(-1) is None
    assert track.t_at_frame(2) == pytest.approx(0.2)


def test_speed_is_optional_columns_may_be_reordered_and_extra_ones_ignored(tmp_path: Path) -> None:
    text = "note,yaw_odom_rad,frame,x_odom_m,y_odom_m,t_s\na,0.1,5,1.0,2.0,0.5\nb,0.2,4,0.9,2.0,0.4"
    p = write(tmp_path, text)
    track = read_odometry_csv(p)
    assert track.frame.tolist() == [4, 5]  # sorted by frame
    odo = track.at_frame(4)
    assert odo is not None and odo.T_odom_robot.as_tuple() == pytest.approx((1.0, 2.0, 0.1))
    assert math.isnan(odo.speed_mps)


def test_empty_speed_cell_is_unknown(tmp_path: Path) -> None:
    track = read_odometry_csv(write(tmp_path, f"{HEADER}\n1,0,0,0,0,\n2,0.1,0,0,0,nan\n"))
    assert np.isnan(track.speed_mps).all()  # type: ignore[arg-type]


def test_write_read_round_trip(tmp_path: Path) -> None:
    poses = [Pose2D(0.1 * k, -0.01 * k, 0.003 * k) for k in range(5)]
    speeds = [0.5, 0.5, math.nan, -0.5, 0.0]
    track = OdometryTrack.from_poses(np.arange(1, 6), np.arange(5) / 30.0, poses, speeds)
    p = tmp_path / "sub" / "odo.csv"
    write_odometry_csv(p, track)
    back = read_odometry_csv(p)
    assert back.frame.tolist() == track.frame.tolist()
    for name in ("t_s", "x_odom_m", "y_odom_m", "yaw_odom_rad", "speed_mps"):
        np.testing.assert_allclose(getattr(back, name), getattr(track, name), equal_nan=True)


def test_header_only_is_an_empty_track(tmp_path: Path) -> None:
    track = read_odometry_csv(write(tmp_path, HEADER + "\n"))
    assert len(track) == 0 and track.at_frame(0) is None


def test_decreasing_time_is_an_error_naming_file_and_line(tmp_path: Path) -> None:
    # time going backwards used to be a warning, and the spray app stopped later without naming the file
    path = write(tmp_path, f"{HEADER}\n1,0.2,0,0,0,0\n2,0.1,0,0,0,0\n")
    with pytest.raises(InputError, match=r"odometry\.csv:3: expected t_s increasing.*time going backwards"):
        read_odometry_csv(path)


@pytest.mark.parametrize(
    ("text", "where", "fragments"),
    [
        ("frame,t_s,x_odom_m,y_odom_m\n1,0,0,0\n", ":1:", ["column 'yaw_odom_rad'", "got columns frame,t_s"]),
        (f"{HEADER}\n1,0,0,0,0,0\n2,0.1,abc,0,0,0\n", ":3:", ["a number in column 'x_odom_m'", "got 'abc'"]),
        (f"{HEADER}\n1,0,0,0,,0\n", ":2:", ["column 'yaw_odom_rad'", "got ''"]),
        (f"{HEADER}\n1,0,0,inf,0,0\n", ":2:", ["a finite number in column 'y_odom_m'"]),
        (f"{HEADER}\n1,nan,0,0,0,0\n", ":2:", ["a finite number in column 't_s'"]),
        (f"{HEADER}\n1,0,0,0,0,fast\n", ":2:", ["column 'speed_mps'"]),
        (f"{HEADER}\n0,0,0,0,0,0\n", ":2:", ["a 1-based integer in column 'frame'", "got '0'"]),
        (f"{HEADER}\n1.5,0,0,0,0,0\n", ":2:", ["a 1-based integer in column 'frame'"]),
        (f"{HEADER}\n1,0,0,0,0,0\n1,0.1,0,0,0,0\n", ":3:", ["each frame once", "again (first on line 2)"]),
        (f"{HEADER}\n1,0,0,0,0\n", ":2:", ["6 comma-separated values", "got 5"]),
        ("", "", ["an odometry CSV with the header frame,t_s", "got an empty file"]),
    ],
)
def test_bad_csv_is_a_one_line_input_error_naming_file_line_and_column(
    tmp_path: Path, text: str, where: str, fragments: list[str]
) -> None:
    p = write(tmp_path, text)
    with pytest.raises(InputError) as exc:
        read_odometry_csv(p)
    msg = str(exc.value)
    assert "\n" not in msg
    assert msg.startswith(f"{p}{where}")
    for fragment in fragments:
        assert fragment in msg


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no such file"):
        read_odometry_csv(tmp_path / "none.csv")


@pytest.mark.parametrize(
    ("kwargs", "fragment"),
    [
        ({"frame": [1, 1]}, "frame 1 repeated"),
        ({"frame": [0, 1]}, "1-based"),
        ({"x_odom_m": [0.0, math.nan]}, "finite OdometryTrack.x_odom_m"),
        ({"t_s": [0.0]}, "t_s of length 2"),
    ],
)
def test_track_validates_its_arrays(kwargs: dict[str, list[float]], fragment: str) -> None:
    cols: dict[str, list[float]] = {"frame": [1, 2], "t_s": [0.0, 0.1], "x_odom_m": [0.0, 0.1],
                                    "y_odom_m": [0.0, 0.0], "yaw_odom_rad": [0.0, 0.0]}
    cols.update(kwargs)
    with pytest.raises(InputError, match=fragment):
        OdometryTrack(**cols)  # type: ignore[arg-type]


def test_track_arrays_are_read_only() -> None:
    track = OdometryTrack([2, 1], [0.1, 0.0], [1.0, 0.0], [0.0, 0.0], [0.0, 0.0])
    assert track.frame.tolist() == [1, 2] and track.x_odom_m.tolist() == [0.0, 1.0]
    with pytest.raises(ValueError):
        track.x_odom_m[0] = 5.0
