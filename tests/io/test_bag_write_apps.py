"""``--out-bag`` of ``rows``, ``vo``, ``navigate --sim`` and ``fertilize``: the bag holds what their own files hold."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from rowsight.cli.main import app
from tests.io.results_builders import check_navigate_commands, read_bag


@pytest.fixture(scope="module")
def corridor(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from rowsight.apps.simulate_corridor import simulate_corridor_sequence

    seq = tmp_path_factory.mktemp("corridor") / "seq"
    simulate_corridor_sequence(seq, seed=0, frames=5)
    return seq


def test_rows_and_vo_cli_bags_hold_their_tables(corridor: Path, tmp_path: Path) -> None:
    """``rowsight rows`` and ``rowsight vo`` with ``--out-bag``: the row estimates are rows.csv's, the odometry is
    vo.txt's poses (frame ``odom``), the annotations carry the rows as open polylines."""
    from rowsight.io.row_table import read_row_table
    from rowsight.io.tum import read_tum

    cam = ["--camera", str(corridor / "calib.yaml")]
    for cmd, out, extra in (("rows", "rows.csv", ["--detector", "corridor", "--fps", "30"]), ("vo", "vo.txt", [])):
        res = CliRunner().invoke(app, [cmd, str(corridor / "rgb"), *cam, "--out", str(tmp_path / out), *extra,
                                       "--out-bag", str(tmp_path / f"{cmd}.mcap")])
        assert res.exit_code == 0, res.output
    _, rows = read_bag(tmp_path / "rows.mcap")
    table = read_row_table(tmp_path / "rows.csv")
    got = np.array([m.data[:2] for _, m in rows["/rowsight/row_estimate"]])
    np.testing.assert_allclose(got, np.column_stack([table.heading_rad, table.offset_m]), atol=1e-4)
    assert len(rows["/rowsight/annotations"]) == len(rows["/rowsight/image"]) == 5
    _, vo = read_bag(tmp_path / "vo.mcap")
    traj = read_tum(tmp_path / "vo.txt")
    xy = np.array([[m.pose.pose.position.x, m.pose.pose.position.y] for _, m in vo["/rowsight/odometry"]])
    np.testing.assert_allclose(xy, traj.xyz_m[:, :2], atol=1e-5)
    assert {m.header.frame_id for _, m in vo["/rowsight/odometry"]} == {"odom"}


def test_navigate_cli_bag_holds_the_true_path(tmp_path: Path) -> None:
    """``rowsight navigate --sim --out-bag``: one image and one field pose per step, the poses those of truth.txt;
    one row estimate and one steering command per step, nav.csv's values."""
    from rowsight.io.tum import read_tum

    cfg = tmp_path / "small.yaml"
    cfg.write_text("run: {width_px: 160}\n")
    res = CliRunner().invoke(app, ["navigate", "--sim", "--seed", "2", "--distance", "0.5", "--config", str(cfg),
                                   "--no-video", "--out", str(tmp_path / "run"), "--out-bag", str(tmp_path / "n.mcap")])
    assert res.exit_code == 0, res.output
    _, msgs = read_bag(tmp_path / "n.mcap")
    truth = read_tum(tmp_path / "run" / "truth.txt")
    xy = np.array([[m.pose.pose.position.x, m.pose.pose.position.y] for _, m in msgs["/rowsight/odometry"]])
    np.testing.assert_allclose(xy, truth.xyz_m[:, :2], atol=1e-5)
    assert len(msgs["/rowsight/image"]) == len(truth) > 1
    check_navigate_commands(tmp_path / "run", msgs)


def test_fertilize_cli_bag_marks_the_fertilized_plants(tmp_path: Path) -> None:
    """``rowsight fertilize --out-bag``: one image, detections and pose per stop; the field map ends with the
    plants treatments.csv says were sprayed marked treated."""
    from rowsight.apps.simulate import simulate_strips_scene

    scene = tmp_path / "scene"
    simulate_strips_scene(scene, seed=1, frames=2)
    res = CliRunner().invoke(app, ["fertilize", str(scene), "--out", str(tmp_path / "run"), "--no-video",
                                   "--out-bag", str(tmp_path / "f.mcap")])
    assert res.exit_code == 0, res.output
    with (tmp_path / "run" / "treatments.csv").open() as f:
        sprayed = {int(r["plant_id"]) for r in csv.DictReader(f) if r["status"] == "sprayed"}
    _, msgs = read_bag(tmp_path / "f.mcap")
    status: dict[int, str] = {}
    for _, a in msgs["/rowsight/field_map"]:
        status.update({m.id: m.text for m in a.markers})
    assert {pid for pid, s in status.items() if s == "treated"} == sprayed
    assert len(msgs["/rowsight/image"]) == len(msgs["/rowsight/odometry"]) == 2
