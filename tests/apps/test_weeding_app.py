"""The weeding app end to end on simulated patches: files, scores, resume, real scenes, config, bad input."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from rowsight.apps.simulate import simulate_weeding_scene
from rowsight.apps.weed import run_weeding
from rowsight.apps.weeding_config import SHIPPED_WEEDING_CONFIG, load_weeding_settings, render_weeding_yaml
from rowsight.core.errors import ConfigError, InputError
from rowsight.eval.weeding import FLOORS, evaluate_weeding
from rowsight.io.weeding_run import CYCLE_FILE, PATH_FILE, PLAN_FILE, read_weeding_run
from rowsight.io.weeding_scene import read_scene, write_scene


@pytest.fixture(scope="module")
def scene(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("weeding") / "scene"
    simulate_weeding_scene(path, seed=7)
    return path


@pytest.fixture(scope="module")
def run(scene: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("weeding") / "run"
    run_weeding(scene, out, video=True)
    return out


def test_a_run_writes_its_files_and_they_read_back(run: Path):
    for name in (PLAN_FILE, CYCLE_FILE, PATH_FILE, "overlay.png", "cycle.mp4", "report.html", "ledger.db"):
        assert (run / name).is_file(), name
    rec = read_weeding_run(run)
    plan = json.loads((run / PLAN_FILE).read_text())
    assert len(rec.plants) == len(plan["plants"]) > 0
    weeds = {p.plant_id for p in rec.plants if p.cls == "weed"}
    planned = {t["plant_id"] for t in plan["targets"]} | {e["plant_id"] for e in plan["excluded"]}
    assert planned == weeds, "every weed is either a target or excluded with a reason"
    assert all(e["reason"] for e in plan["excluded"])
    assert len(rec.path_txyz) > 0 and rec.total_s > 0
    assert all(g.t_s <= rec.total_s for g in rec.grasps)


def test_the_evaluation_scores_the_run(scene: Path, run: Path):
    ev = evaluate_weeding(scene, run)
    assert ev.crops > 0 and ev.weeds > 0
    assert 0 <= ev.weeds_picked <= min(ev.weeds, ev.grasps)
    assert ev.grasps == len(read_weeding_run(run).grasps)
    assert set(ev.floors) == set(FLOORS)
    assert ev.crops_pulled == 0, "no crop is ever pulled on this patch"


def test_a_second_invocation_resumes_and_picks_nothing_twice(scene: Path, run: Path, tmp_path: Path):
    out = tmp_path / "again"
    shutil.copytree(run, out)
    before = read_weeding_run(out)
    res = run_weeding(scene, out, video=False)
    assert res.cycle is not None and res.cycle.resumed and not res.cycle.grasps
    after = read_weeding_run(out)
    assert [g.plant_id for g in after.grasps] == [g.plant_id for g in before.grasps]
    assert after.total_s == pytest.approx(before.total_s)


def test_a_real_scene_is_planned_but_never_run_on_the_simulated_gantry(scene: Path, tmp_path: Path):
    sim = read_scene(scene)
    real = tmp_path / "real"
    write_scene(real, top=sim.top, wrist_intrinsics=sim.wrist_intrinsics, T_tool_camera=sim.T_tool_camera,
                crop=sim.crop)
    res = run_weeding(real, tmp_path / "out", video=False)
    assert res.cycle is None and "planned only" in res.message
    assert (tmp_path / "out" / PLAN_FILE).is_file() and not (tmp_path / "out" / CYCLE_FILE).exists()
    with pytest.raises(InputError, match="ground truth"):
        evaluate_weeding(real, tmp_path / "out")


def test_the_grbl_gantry_needs_a_wrist_camera(scene: Path, tmp_path: Path):
    with pytest.raises(InputError, match="wrist camera"):
        run_weeding(scene, tmp_path / "out", gantry="grbl", video=False)


def test_shipped_weeding_yaml_is_generated_and_loads_to_the_defaults(tmp_path: Path):
    assert SHIPPED_WEEDING_CONFIG.read_text() == render_weeding_yaml()
    s = load_weeding_settings(SHIPPED_WEEDING_CONFIG)
    assert s == type(s)(s.detector, s.gantry, True)
    assert s.detector == type(s.detector)() and s.gantry == type(s.gantry)()


@pytest.mark.parametrize("text, match", [
    ("detector:\n  segmentaton: hsv\n", "unknown key 'segmentaton'"),
    ("gantry:\n  max_speed_xy_mps: -1\n", "max_speed_xy_mps"),
    ("gantri: {}\n", "unknown section 'gantri'"),
    ("gantry: 3\n", "expected a mapping under 'gantry'"),
])
def test_bad_weeding_config_is_refused_in_one_line(tmp_path: Path, text: str, match: str):
    p = tmp_path / "w.yaml"
    p.write_text(text)
    with pytest.raises(ConfigError, match=match):
        load_weeding_settings(p)


def test_a_config_file_changes_the_gantry(scene: Path, tmp_path: Path):
    p = tmp_path / "w.yaml"
    p.write_text("gantry:\n  bins: side\n")
    res = run_weeding(scene, tmp_path / "out", config_path=p, video=False, strategy="nearest")
    plan = json.loads((tmp_path / "out" / PLAN_FILE).read_text())
    assert res.strategy == "nearest" and len(plan["bins_xy_m"]) > 0


def rowsight(*args: object) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "rowsight", *map(str, args)], capture_output=True, text=True)


def test_cli_weed_and_eval_weeding(scene: Path, tmp_path: Path):
    out = rowsight("weed", scene, "--out", tmp_path / "r", "--no-video")
    assert out.returncode == 0, out.stderr
    assert "weeds to pick" in out.stdout
    out = rowsight("eval", "weeding", "--gt", scene, "--run", tmp_path / "r", "--json", tmp_path / "m.json")
    assert out.returncode == 0, out.stderr
    m = json.loads((tmp_path / "m.json").read_text())
    for key in ("crops_damaged_pct", "weeds_picked_pct", "weeds_per_min", "weed_overestimation_pct",
                "plants_detected_pct", "crops_identified_pct", "weeds_identified_pct"):
        assert key in m


@pytest.mark.parametrize("args, needle", [
    (("weed", "/nonexistent/scene", "--out", "OUT"), "scene"),
    (("weed", "SCENE", "--out", "OUT", "--strategy", "fastest"), "--strategy"),
    (("eval", "weeding", "--gt", "SCENE", "--run", "/nonexistent/run"), "plan.json"),
    (("demo", "--app", "harvest", "--out", "OUT"), "--app"),
])
def test_cli_bad_input_is_one_line_and_exit_2(scene: Path, tmp_path: Path, args: tuple[str, ...], needle: str):
    real = [str(scene) if a == "SCENE" else str(tmp_path / "o") if a == "OUT" else a for a in args]
    out = rowsight(*real)
    assert out.returncode == 2, out.stdout + out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:") and needle in lines[0]


@pytest.mark.slow
def test_killed_mid_patch_it_resumes_and_no_grasp_is_lost_or_repeated(scene: Path, tmp_path: Path):
    import os
    import signal
    import time

    from rowsight.io.weeding_run import GRASP_LOG

    out = tmp_path / "killed"
    proc = subprocess.Popen([sys.executable, "-m", "rowsight", "weed", str(scene), "--out", str(out), "--no-video"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        log = out / GRASP_LOG
        if log.is_file() and log.read_text().count("\n") >= 1:
            break
        time.sleep(0.05)
    if proc.poll() is not None:
        pytest.skip("the run ended before it could be killed")
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert not (out / CYCLE_FILE).exists()
    first = [json.loads(line)["plant_id"] for line in (out / GRASP_LOG).read_text().splitlines() if line.endswith("}")]
    res = run_weeding(scene, out, video=False)
    assert res.cycle is not None and res.cycle.resumed
    rec = read_weeding_run(out)
    ids = [g.plant_id for g in rec.grasps]
    assert ids[: len(first)] == first, "the killed invocation's grasps are kept"
    assert len(ids) == len(set(ids)), "no weed grasped twice"
    from rowsight.act.ledger import open_ledger

    with open_ledger(f"sqlite:///{out / 'ledger.db'}", read_only=True) as ledger:
        assert ledger.check().ok
