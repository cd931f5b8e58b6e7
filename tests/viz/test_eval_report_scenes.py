"""``--report PATH`` of ``rowsight eval fertilize`` and ``rowsight eval weeding``: runs written by hand against a
small simulated scene's ground truth (the builders of tests/eval), checked like every other eval report."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from rowsight.apps.simulate import simulate_strips_scene, simulate_weeding_scene
from rowsight.io.strips_scene import read_strips_scene
from rowsight.io.weeding_run import write_cycle, write_plan
from rowsight.io.weeding_scene import read_scene
from tests.eval.test_fertilize_eval import SMALL
from tests.eval.test_fertilize_eval import _write_run as write_fertilize_run
from tests.eval.test_weeding_eval import grasp, inside, perfect_plants
from tests.viz.test_eval_report import check_report, invoke


@pytest.fixture(scope="module")
def scenes(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """A two-stop strips scene (fertilize) and a weeding patch, both small."""
    root = tmp_path_factory.mktemp("scenes")
    simulate_strips_scene(root / "strips", seed=11, frames=2, config=SMALL)
    simulate_weeding_scene(root / "patch", seed=11)
    return {"strips": root / "strips", "patch": root / "patch"}


def test_eval_fertilize_writes_a_self_contained_report(scenes: dict[str, Path], tmp_path: Path) -> None:
    strips = scenes["strips"]
    write_fertilize_run(tmp_path / "run", read_strips_scene(strips), radius_scale=1.1, wrong_every=4, treat="need")
    command = ("eval", "fertilize", "--gt", str(strips), "--run", str(tmp_path / "run"))
    out = invoke(*command, "--json", tmp_path / "m.json", "--report", tmp_path / "r.html")
    j = json.loads((tmp_path / "m.json").read_text())
    assert f"e_R {j['e_R_pct']:.2f} %" in out
    page = check_report(tmp_path / "r.html", command, [f"{j['class_accuracy']:.3f}", f"{j['e_R_pct']:.2f} %",
                                                       f"{j['applied_ml']:.0f} ml applied", "red_cabbage", "missed"])
    assert page.count('class="ok"') + page.count('class="fail"') == len(j["floors"])


def test_eval_weeding_writes_a_self_contained_report(scenes: dict[str, Path], tmp_path: Path) -> None:
    patch = scenes["patch"]
    gt = [p for p in read_scene(patch).ground_truth if inside(p)]
    weeds = [p for p in gt if p.plant_class == "weed" and p.height_m >= 0.012]
    write_plan(tmp_path / "run", {"plants": perfect_plants(gt, weed_copies=2), "targets": [], "excluded": []})
    write_cycle(tmp_path / "run", {"total_s": 60.0, "message": "", "targets": [],
                                   "grasps": [grasp(w, 1.0 + k) for k, w in enumerate(weeds[1:])]}, [])
    command = ("eval", "weeding", "--gt", str(patch), "--run", str(tmp_path / "run"))
    invoke(*command, "--json", tmp_path / "m.json", "--report", tmp_path / "r.html")
    j = json.loads((tmp_path / "m.json").read_text())
    check_report(tmp_path / "r.html", command, [f"{j['weeds_picked']} of {j['weeds']}",
                                                f"{j['weed_overestimation_pct']:+.1f} %",
                                                f"{j['weeds_per_min']:.1f}", "weeds identified"])
