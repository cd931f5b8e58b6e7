"""``evaluate_weeding``'s definitions, checked on runs written by hand against a simulated scene's truth."""

from __future__ import annotations

from pathlib import Path

import pytest

from rowsight.apps.simulate import simulate_weeding_scene
from rowsight.eval.weeding import evaluate_weeding
from rowsight.io.weeding_run import write_cycle, write_plan
from rowsight.io.weeding_scene import GroundTruthPlant, read_scene


@pytest.fixture(scope="module")
def scene(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("weeval") / "scene"
    simulate_weeding_scene(path, seed=11)
    return path


def inside(p: GroundTruthPlant) -> bool:
    return 0 <= p.stem_xy_m[0] <= 0.8 and 0 <= p.stem_xy_m[1] <= 0.8


def perfect_plants(gt: list[GroundTruthPlant], weed_copies: int = 1) -> list[dict]:
    out = []
    for p in gt:
        for k in range(weed_copies if p.plant_class == "weed" else 1):
            out.append({"plant_id": 100 * p.id + k, "class": p.plant_class, "p_crop": float(p.is_crop),
                        "xyz_m": [p.stem_xy_m[0], p.stem_xy_m[1], p.soil_z_m], "max_diameter_m": 2 * p.radius_m,
                        "height_m": p.height_m})
    return out


def grasp(p: GroundTruthPlant, t_s: float) -> dict:
    return {"target_id": p.id, "plant_id": p.id, "xyz_m": [p.stem_xy_m[0], p.stem_xy_m[1],
                                                          p.soil_z_m + max(0.5 * p.height_m, 0.011)], "t_s": t_s}


def test_a_perfect_run_scores_perfectly(scene: Path, tmp_path: Path):
    gt = [p for p in read_scene(scene).ground_truth if inside(p)]
    weeds = [p for p in gt if p.plant_class == "weed" and p.height_m >= 0.012]
    write_plan(tmp_path, {"plants": perfect_plants(gt), "targets": [], "excluded": []})
    write_cycle(tmp_path, {"total_s": 60.0, "message": "", "targets": [],
                           "grasps": [grasp(w, 1.0 + k) for k, w in enumerate(weeds)]}, [])
    ev = evaluate_weeding(scene, tmp_path)
    assert ev.plants_detected_pct == 100 and ev.crops_identified_pct == 100 and ev.weeds_identified_pct == 100
    assert ev.weed_overestimation_pct == 0 and ev.extra_fragments == 0 and ev.false_positives == 0
    assert ev.weeds_picked == len(weeds) and ev.crops_damaged == 0
    assert ev.weeds_per_min == pytest.approx(len(weeds))


def test_fragments_count_as_over_estimation(scene: Path, tmp_path: Path):
    gt = [p for p in read_scene(scene).ground_truth if inside(p)]
    n_weeds = sum(p.plant_class == "weed" for p in gt)
    write_plan(tmp_path, {"plants": perfect_plants(gt, weed_copies=2), "targets": [], "excluded": []})
    ev = evaluate_weeding(scene, tmp_path)
    assert ev.weed_overestimation_pct == pytest.approx(100.0) and ev.extra_fragments == n_weeds
    assert ev.weeds_per_min != ev.weeds_per_min  # NaN: the cycle did not run


def test_grasping_a_crop_or_flying_through_it_damages_it(scene: Path, tmp_path: Path):
    gt = [p for p in read_scene(scene).ground_truth if inside(p)]
    crops = [p for p in gt if p.plant_class == "crop" and p.height_m >= 0.03]
    a, b = crops[0], crops[1]
    write_plan(tmp_path, {"plants": perfect_plants(gt), "targets": [], "excluded": []})
    low = b.soil_z_m + 0.5 * b.height_m
    rows = [[0.0, b.stem_xy_m[0], b.stem_xy_m[1], 0.3, 0], [1.0, b.stem_xy_m[0], b.stem_xy_m[1], low, 0],
            [2.0, b.stem_xy_m[0], b.stem_xy_m[1], 0.3, 0]]
    write_cycle(tmp_path, {"total_s": 2.0, "message": "", "targets": [], "grasps": [grasp(a, 0.5)]}, rows)
    ev = evaluate_weeding(scene, tmp_path)
    assert ev.crops_pulled == 1 and set(ev.damaged_crop_ids) == {a.id, b.id}
    assert ev.floors["crops_damaged_pct"] is False
