"""Boom geometry and its YAML file."""

from __future__ import annotations

import itertools
from pathlib import Path

import pytest

from rowsight.act.spray import Boom, Nozzle, boom_to_mapping, default_boom, load_boom, save_boom
from rowsight.core.errors import InputError

GOOD = """\
valve_open_latency_s: 0.03
valve_close_latency_s: 0.02
min_pulse_s: 0.04
min_gap_s: 0.05
flow_ml_per_s: 6.0
nozzles:
  - {index: 1, x_robot_m: -0.9, y_robot_m: -0.15, footprint_length_m: 0.05, footprint_width_m: 0.3}
  - {index: 0, x_robot_m: -0.9, y_robot_m: 0.15, footprint_length_m: 0.05, footprint_width_m: 0.3}
"""


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "nozzles.yaml"
    p.write_text(text)
    return p


def test_load_sorts_nozzles_and_round_trips(tmp_path: Path) -> None:
    boom = load_boom(_write(tmp_path, GOOD))
    assert boom.indices == (0, 1)
    assert boom.min_gap_s == 0.05 and boom.flow_ml_per_s == 6.0
    assert boom.nozzle(1).y_robot_m == -0.15
    assert load_boom(save_boom(boom, tmp_path / "copy.yaml")) == boom
    assert list(boom_to_mapping(boom))[-1] == "nozzles"


def test_default_boom_sits_behind_the_camera_and_tiles_the_rows() -> None:
    boom = default_boom()
    assert 4 <= len(boom) <= 6
    x0, x1, y0, y1 = boom.extent_robot_m()
    assert x1 < -0.635 and -1.0 < x0  # behind the default camera footprint, ≈ 0.9 m back
    assert y1 - y0 >= 0.9
    g = sorted(boom.nozzles, key=lambda n: n.y_robot_m)
    for a, b in itertools.pairwise(g):  # strips touch, never overlap
        assert b.y_robot_m - a.y_robot_m == pytest.approx(0.5 * (a.footprint_width_m + b.footprint_width_m))
    for row_y in (0.15, -0.15):  # each crop row runs under the middle of one strip
        assert any(abs(n.y_robot_m - row_y) < 1e-9 for n in boom.nozzles)
    assert (boom.valve_open_latency_s, boom.valve_close_latency_s, boom.min_pulse_s) == (0.03, 0.02, 0.04)


@pytest.mark.parametrize(("text", "match"), [
    (GOOD.replace("min_gap_s: 0.05", "min_gap: 0.05"), r"unknown key 'min_gap'"),
    (GOOD.replace("footprint_width_m: 0.3}", "footprint_width_m: 0.3, colour: red}", 1),
     r"nozzles\[0\].*unknown key 'colour'"),
    (GOOD.replace("x_robot_m: -0.9, ", "", 1), r"key 'nozzles\[0\]\.x_robot_m'.*no such key"),
    (GOOD.replace("footprint_length_m: 0.05", "footprint_length_m: -0.05", 1),
     r"key 'nozzles\[0\]\.footprint_length_m': a number > 0, got -0\.05"),
    (GOOD.replace("flow_ml_per_s: 6.0", "flow_ml_per_s: lots"), r"key 'flow_ml_per_s'.*a number, got 'lots'"),
    (GOOD.replace("index: 0", "index: 1"), r"unique nozzle indices, got index 1 twice"),
    (GOOD.replace("index: 0", "index: 1.5"), r"nozzles\[1\]\.index"),
    ("nozzles: []\n", r"key 'nozzles': a non-empty list"),
    ("valve_open_latency_s: 0.03\n", r"key 'nozzles'.*no such key"),
    ("nozzles: [\n", r"YAML"),
    ("- 1\n- 2\n", r"mapping"),
])
def test_bad_files_give_one_line_errors(tmp_path: Path, text: str, match: str) -> None:
    p = _write(tmp_path, text)
    with pytest.raises(InputError, match=match) as err:
        load_boom(p)
    msg = str(err.value)
    assert "\n" not in msg and msg.startswith(str(p))


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="cannot read"):
        load_boom(tmp_path / "nope.yaml")


def test_nozzle_and_boom_validate_directly() -> None:
    with pytest.raises(InputError, match="footprint_width_m"):
        Nozzle(0, 0.0, 0.0, 0.05, 0.0)
    with pytest.raises(InputError, match="nozzles"):
        Boom(())
    with pytest.raises(InputError, match="valve_open_latency_s"):
        Boom((Nozzle(0, 0.0, 0.0, 0.05, 0.3),), valve_open_latency_s=-1.0)
    c = Nozzle(2, -0.9, 0.15, 0.05, 0.3).footprint_corners_robot_m()
    assert c.shape == (4, 2) and c[:, 0].min() == pytest.approx(-0.925) and c[:, 1].max() == pytest.approx(0.3)
