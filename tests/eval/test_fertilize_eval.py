"""eval.fertilize on runs built from a simulated scene's own ground truth: known answers."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rowsight.apps.simulate import simulate_strips_scene
from rowsight.eval.fertilize import complete_views, evaluate_fertilize
from rowsight.io.fertilize_run import append_observations, read_fertilize_run, write_summary, write_treatments
from rowsight.io.strips_scene import StripsScene, read_strips_scene
from rowsight.sim.strips import StripsSceneConfig

SMALL = StripsSceneConfig(width_px=640, height_px=480, fx_px=550.0)


@pytest.fixture(scope="module")
def scene(tmp_path_factory: pytest.TempPathFactory) -> StripsScene:
    out = tmp_path_factory.mktemp("strips") / "scene"
    simulate_strips_scene(out, seed=11, frames=2, config=SMALL)
    return read_strips_scene(out)


def _write_run(run: Path, scene: StripsScene, radius_scale: float = 1.0, dx_m: float = 0.0, wrong_every: int = 0,
               drop_every: int = 0, treat: str = "none") -> None:
    run.mkdir(parents=True, exist_ok=True)
    gt = {p.id: p for p in scene.gt_plants}
    T_arm_robot = scene.T_robot_arm.inverse()
    n = 0
    for k, fr in enumerate(scene.frames):
        rows = []
        for pid in sorted(complete_views(scene, k)):
            p = gt.get(pid)
            if p is None:
                continue
            n += 1
            if drop_every and n % drop_every == 0:
                continue
            xy_r = fr.T_field_robot.inverse().apply(np.asarray(p.centre_xy_field_m)).reshape(2)
            a = T_arm_robot.apply(np.r_[xy_r, 0.0]).reshape(3)
            cls = "red_cabbage" if (wrong_every and n % wrong_every == 0 and p.plant_class != "red_cabbage") \
                else p.plant_class
            rows.append({"frame": fr.index, "stem": fr.stem, "plant_id": pid, "class": cls,
                         "x_arm_m": a[0] + dx_m, "y_arm_m": a[1], "z_arm_m": 0.0,
                         "radius_m": p.radius_m * radius_scale, "radius_sd_m": 0.002, "centre_sd_m": 0.002,
                         "x_field_m": p.centre_xy_field_m[0], "y_field_m": p.centre_xy_field_m[1],
                         "height_m": p.height_m, "ndvi": p.ndvi, "ndvi_source": "bands",
                         "needs": p.needs_fertilizer, "complete": True})
        append_observations(run, rows)
    treated = []
    if treat != "none":
        for p in scene.gt_plants:
            if p.needs_fertilizer or treat == "all":
                treated.append({"plant_id": p.id, "frame": 0, "status": "sprayed",
                                "dose_ml": 200.0 * np.pi * p.radius_m**2, "x_field_m": p.centre_xy_field_m[0],
                                "y_field_m": p.centre_xy_field_m[1], "radius_m": p.radius_m, "t_s": 0.0})
    write_treatments(run, treated)
    write_summary(run, {"timing": {"characterize_ms_median": 20.0, "characterize_ms_p90": 25.0,
                                   "wall_ms_per_frame": 80.0},
                        "dose_ml_per_m2": 200.0, "reach_m": 1e9})


def test_a_perfect_run_scores_perfectly(scene: StripsScene, tmp_path: Path) -> None:
    _write_run(tmp_path, scene, treat="needing")
    ev = evaluate_fertilize(scene, read_fertilize_run(tmp_path))
    assert ev.plant_views > 0 and ev.recall == 1.0 and ev.precision == 1.0
    assert ev.class_accuracy == 1.0
    assert ev.e_R_pct == pytest.approx(0.0, abs=1e-3) and ev.e_X_pct == pytest.approx(0.0, abs=1e-3)
    assert ev.plants_needing_treated == ev.plants_needing and ev.plants_treated_not_needing == 0
    assert ev.applied_vs_needed_pct == pytest.approx(100.0, rel=1e-4) and ev.treated_twice == 0
    assert all(ev.floors.values())


@pytest.mark.parametrize("scale", [0.9, 1.05])
def test_radius_error_is_the_pooled_relative_error(scene: StripsScene, tmp_path: Path, scale: float) -> None:
    _write_run(tmp_path, scene, radius_scale=scale)
    ev = evaluate_fertilize(scene, read_fertilize_run(tmp_path))
    assert ev.e_R_pct == pytest.approx(100 * abs(1 - scale), rel=1e-3)
    assert ev.floors["e_R_pct"] is False


def test_an_x_offset_gives_e_x_and_leaves_y(scene: StripsScene, tmp_path: Path) -> None:
    _write_run(tmp_path, scene, dx_m=0.01)
    ev = evaluate_fertilize(scene, read_fertilize_run(tmp_path))
    assert ev.e_X_mm == pytest.approx(10.0, rel=1e-3) and ev.e_Y_mm == pytest.approx(0.0, abs=1e-3)


def test_missed_and_misclassified_plants_lower_accuracy(scene: StripsScene, tmp_path: Path) -> None:
    _write_run(tmp_path / "drop", scene, drop_every=4)
    _write_run(tmp_path / "wrong", scene, wrong_every=3)
    drop = evaluate_fertilize(scene, read_fertilize_run(tmp_path / "drop"))
    wrong = evaluate_fertilize(scene, read_fertilize_run(tmp_path / "wrong"))
    assert drop.recall < 1.0 and drop.class_accuracy == pytest.approx(drop.recall)
    assert drop.class_accuracy_matched == 1.0
    assert wrong.class_accuracy < 1.0 and wrong.recall == 1.0


def test_treating_every_plant_counts_those_without_need(scene: StripsScene, tmp_path: Path) -> None:
    _write_run(tmp_path, scene, treat="all")
    ev = evaluate_fertilize(scene, read_fertilize_run(tmp_path))
    assert ev.plants_treated_not_needing == sum(not p.needs_fertilizer for p in scene.gt_plants)
    assert ev.applied_ml > ev.needed_ml
