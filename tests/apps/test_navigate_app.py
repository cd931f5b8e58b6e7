"""The navigate app closed loop in a small rendered corridor: files, metrics that re-evaluate, refusals."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rowsight.apps.navigate import evaluate_run, run_navigate
from rowsight.core.errors import InputError
from rowsight.eval.nav import NAV_COLUMNS, evaluate_nav_table, read_nav_table
from rowsight.io.tum import read_tum

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, object]:
    cfg = tmp_path_factory.mktemp("cfg") / "small.yaml"
    cfg.write_text("run: {width_px: 240}\n")
    out = tmp_path_factory.mktemp("nav") / "run"
    result = run_navigate(out, seed=2, distance_m=2.0, config_path=cfg, json_out=out.parent / "m.json")
    return out, result


def test_the_run_writes_every_file(run) -> None:
    out, result = run
    for name in ("nav.csv", "truth.txt", "metrics.json", "report.html", "navigate.mp4"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    assert (out / "nav.csv").read_text().splitlines()[0] == ",".join(NAV_COLUMNS)
    doc = json.loads((out / "metrics.json").read_text())
    for key in ("distance_m", "lateral_rmse_m", "heading_rmse_deg", "interventions"):
        assert key in doc
    assert json.loads((out.parent / "m.json").read_text()) == doc
    assert "navigate seed 2" in result.summary()


def test_the_metrics_are_those_of_the_written_steps(run) -> None:
    out, result = run
    table = read_nav_table(out / "nav.csv")
    again = evaluate_nav_table(table)
    assert again.as_dict() == result.metrics.as_dict()
    assert evaluate_run(out) == again.summary()
    truth = read_tum(out / "truth.txt")
    assert len(truth) == len(table["t_s"])
    np.testing.assert_allclose(truth.xyz_m[:, :2], np.column_stack([table["x_m"], table["y_m"]]), atol=1e-5)


def test_the_robot_drove_the_requested_distance_or_says_why_not(run) -> None:
    _, result = run
    m = result.metrics
    assert m.distance_m >= 1.9 or m.interventions > 0
    assert m.steps == result.frames and m.duration_s > 0


def test_a_bad_distance_is_one_line() -> None:
    with pytest.raises(InputError, match="--distance"):
        run_navigate("/tmp/never", distance_m=-1.0)


def test_navigate_without_sim_refuses_with_exit_2(tmp_path: Path) -> None:
    proc = subprocess.run([sys.executable, "-m", "rowsight", "navigate", "--out", str(tmp_path / "x")],
                          capture_output=True, text=True, check=False)
    assert proc.returncode == 2 and "--sim" in proc.stderr and "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


def test_a_console_stop_in_the_ledger_halts_the_robot(tmp_path: Path) -> None:
    from rowsight.act.ledger import open_ledger

    url = f"sqlite:///{tmp_path / 'ledger.db'}"
    cfg = tmp_path / "small.yaml"
    cfg.write_text("run: {width_px: 240}\n")
    frames: list[int] = []

    def operator(results: object) -> None:  # presses stop on the console after the fifth frame
        frames.append(1)
        if len(frames) == 5:
            with open_ledger(url) as led:
                led.record_event("control", "stop", field="north", detail="console")

    res = run_navigate(tmp_path / "run", seed=2, distance_m=2.0, config_path=cfg, video=False, on_frame=operator,
                       ledger=url, field="north")
    assert res.frames == 6 and len(frames) == 5  # seen at the next frame's poll, before it is handed on
    assert res.stopped_by_console is not None and "halted" in res.stopped_by_console
    assert "stopped by the console" in res.summary()
    with open_ledger(url) as led:
        assert ("control", "stop") in [(e.kind, e.name) for e in led.events(field="north")]


def test_the_row_lost_alarm_is_recorded_once_per_loss(tmp_path: Path) -> None:
    from types import SimpleNamespace

    from rowsight.act.ledger import open_ledger
    from rowsight.apps.navigate import _LedgerLink

    url = f"sqlite:///{tmp_path / 'ledger.db'}"
    open_ledger(url).close()
    link = _LedgerLink(url, "north")
    for k, alarm in enumerate([False, True, True, True, False, True, False]):
        assert link.step(0.1 * k, SimpleNamespace(alarm=alarm), 0.05 * k) is False
    link.close()
    with open_ledger(url) as led:
        got = led.events(field="north", kind="alarm")
    assert [e.name for e in got] == ["row_lost", "row_lost"]
    assert "0.10 s" in got[0].detail and "0.50 s" in got[1].detail


def test_the_supervisor_lifts_the_robot_past_an_obstacle_it_touched() -> None:
    """Re-placed on the centre line where an obstacle stands across it, the robot is put down just past it (the
    closed loop would otherwise re-place it onto the obstacle for ever); where the centre line is clear, it is put
    down where asked."""
    from rowsight.apps.navigate import _centre_pose, _replace_on_centre
    from tests.sim.test_corridor_builders import small_world

    world = small_world(9, obstacle_probability=1.0)
    s_obs = float(world.obstacle.s_m)
    assert world.clearance_m(_centre_pose(world, s_obs)) < 0
    pose = _replace_on_centre(world, s_obs)
    s_new = float(world.line.locate([[pose.x_m, pose.y_m]])[0][0])
    assert world.clearance_m(pose) >= 0 and s_obs < s_new < s_obs + 1.0
    clear_s = float(world.entrance_s_m) + 1.0
    assert abs(s_obs - clear_s) > 1.5
    assert _replace_on_centre(world, clear_s) == _centre_pose(world, clear_s)
