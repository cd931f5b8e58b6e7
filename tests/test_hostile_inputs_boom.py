"""Hostile boom geometry: NaN or negative latencies and widths, latencies in milliseconds, and a boom that the
camera never sees a plant in front of (ahead of or beside the camera's view), refused with one line."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from rowsight.act.spray.boom import Boom, Nozzle, default_boom, load_boom, save_boom
from rowsight.core.camera import Camera
from rowsight.core.errors import InputError


def _boom_file(tmp_path: Path, **changes: object) -> Path:
    text = save_boom(default_boom(), tmp_path / "boom.yaml").read_text()
    for key, value in changes.items():
        lines = text.splitlines()
        lines = [f"{key}: {value}" if ln.startswith(f"{key}:") else ln for ln in lines]
        text = "\n".join(lines) + "\n"
    (tmp_path / "boom.yaml").write_text(text)
    return tmp_path / "boom.yaml"


@pytest.mark.parametrize(
    ("key", "value", "fragment"),
    [
        ("valve_open_latency_s", ".nan", "key 'valve_open_latency_s': a finite number, got nan"),
        ("valve_close_latency_s", "-0.01", "key 'valve_close_latency_s': a number >= 0, got -0.01"),
        ("valve_open_latency_s", "30", "key 'valve_open_latency_s': a number up to 2 s, got 30.0"),
        ("min_pulse_s", ".inf", "key 'min_pulse_s': a finite number, got inf"),
        ("flow_ml_per_s", "1e9", "key 'flow_ml_per_s': a number up to 10000 ml/s"),
    ],
)
def test_bad_timing_is_one_line_naming_file_and_key(tmp_path: Path, key: str, value: str, fragment: str) -> None:
    p = _boom_file(tmp_path, **{key: value})
    with pytest.raises(InputError) as exc:
        load_boom(p)
    msg = str(exc.value)
    assert "\n" not in msg and msg.startswith(f"{p}: expected ") and fragment in msg, msg


@pytest.mark.parametrize(
    ("field", "value", "fragment"),
    [
        ("footprint_width_m", math.nan, "footprint_width_m: a number > 0"),
        ("footprint_width_m", -0.3, "footprint_width_m: a number > 0"),
        ("footprint_length_m", 1e6, "footprint_length_m: a number up to 10 m"),
        ("x_robot_m", math.inf, "x_robot_m: a finite number"),
        ("y_robot_m", 500.0, "y_robot_m: a number within ±20 m"),
    ],
)
def test_bad_nozzles(field: str, value: float, fragment: str) -> None:
    args = {"index": 0, "x_robot_m": -0.9, "y_robot_m": 0.0, "footprint_length_m": 0.05,
            "footprint_width_m": 0.3, field: value}
    with pytest.raises(InputError, match=fragment):
        Nozzle(**args)  # type: ignore[arg-type]


def _boom(x: float, y: float = 0.0, length: float = 0.05) -> Boom:
    return Boom((Nozzle(0, -0.9, 0.0, 0.05, 0.3), Nozzle(1, x, y, length, 0.3)))


FOOTPRINT = Camera.nadir().footprint_robot_m()  # x from -0.635 to 0.635 m, y from -0.474 to 0.474 m


def test_the_default_boom_is_behind_the_default_camera() -> None:
    default_boom().check_camera_footprint(FOOTPRINT, reaction_distance_m=0.5)


def test_a_nozzle_ahead_of_the_camera_view_is_refused() -> None:
    with pytest.raises(InputError) as exc:
        _boom(x=1.0).check_camera_footprint(FOOTPRINT, source="boom.yaml")
    msg = str(exc.value)
    assert msg.startswith("boom.yaml: expected nozzle 1 behind the camera's view") and msg.endswith("got 1.02 m")


def test_a_nozzle_inside_the_view_needs_the_reaction_distance() -> None:
    boom = _boom(x=0.4)  # inside the view: seen 0.21 m before it reaches the nozzle
    boom.check_camera_footprint(FOOTPRINT)
    with pytest.raises(InputError, match=r"less the reaction distance 0\.5 m"):
        boom.check_camera_footprint(FOOTPRINT, reaction_distance_m=0.5)


def test_a_nozzle_beside_the_camera_view_is_refused() -> None:
    with pytest.raises(InputError, match="nozzle 1 across the camera's view"):
        _boom(x=-0.9, y=1.0).check_camera_footprint(FOOTPRINT)


def test_footprint_with_rays_above_the_horizon_and_degenerate_ones() -> None:
    fp = np.vstack([FOOTPRINT, [[np.nan, np.nan]]])
    default_boom().check_camera_footprint(fp)
    with pytest.raises(InputError, match="a camera footprint on the ground"):
        default_boom().check_camera_footprint(np.full((4, 2), np.nan))
    with pytest.raises(InputError, match="reaction_distance_m"):
        default_boom().check_camera_footprint(FOOTPRINT, reaction_distance_m=math.nan)
