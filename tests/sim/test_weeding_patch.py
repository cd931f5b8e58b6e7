"""The simulated patch: the wrist camera re-renders the scene's world consistently; plants come out when pulled."""

from __future__ import annotations

import time

import numpy as np
import pytest

from rowsight.core.errors import InputError
from rowsight.io.weeding_scene import BELOW_LEAVES, NOTHING_IN_REACH, PULLED, WeedingScene, read_scene, write_scene
from rowsight.sim.weeding import SimulatedPatch, simulate_weeding


@pytest.fixture(scope="module")
def scene(tmp_path_factory) -> WeedingScene:
    return simulate_weeding(5, out=tmp_path_factory.mktemp("patch") / "s5")


def _targets(scene: WeedingScene) -> list:
    """Plants inside the workspace that the top camera sees well, one crop and the rosette weeds."""
    ok = [p for p in scene.ground_truth if 0.05 < p.stem_xy_m[0] < 0.75 and 0.05 < p.stem_xy_m[1] < 0.75]
    crop = max((p for p in ok if p.is_crop), key=lambda p: p.pixels)
    weeds = [p for p in ok if p.kind == "broadleaf" and p.pixels > 150]
    return [crop, *weeds[:2]]


def _around(img: np.ndarray, uv: np.ndarray, r: int = 3) -> np.ndarray:
    u, v = (round(float(c)) for c in uv)
    return img[max(v - r, 0):v + r + 1, max(u - r, 0):u + r + 1]


def test_the_wrist_camera_shows_a_plant_where_the_top_camera_does(scene):
    patch = SimulatedPatch.from_scene(scene)
    for plant in _targets(scene):
        top_of_plant = [*plant.stem_xy_m, plant.soil_z_m + 0.8 * plant.height_m]
        assert plant.id in _around(scene.instances, scene.top.camera.project([top_of_plant])[0])
        cam = patch.camera_at((plant.stem_xy_m[0], plant.stem_xy_m[1], plant.soil_z_m + plant.height_m + 0.03))
        image = patch.capture(cam.T_robot_camera)
        uv = cam.project([top_of_plant])[0]
        assert plant.id in _around(patch.instances(cam.T_robot_camera), uv)
        rgb = _around(image.rgb, uv).reshape(-1, 3).astype(int)
        assert np.median(rgb[:, 1] - rgb[:, 0]) > 10, rgb.mean(axis=0)  # green leaves
        assert image.camera.intrinsics == scene.wrist_intrinsics and image.size == (848, 480)


def test_wrist_depth_of_the_soil_matches_the_world(scene):
    patch = SimulatedPatch.from_scene(scene)
    cam = patch.camera_at((0.4, 0.4, 0.06))
    image = patch.capture(cam.T_robot_camera)
    soil = (patch.instances(cam.T_robot_camera) == 0) & np.isfinite(image.depth_m)
    assert 0.6 < soil.mean()
    vv, uu = np.nonzero(soil)
    pts = cam.backproject(np.column_stack([uu, vv])[::50].astype(float), image.depth_m[vv, uu][::50])
    g = patch.world.grid
    z = patch.world.z_m[np.rint((pts[:, 1] - g.y0_m) / g.cell_m).astype(int),
                        np.rint((pts[:, 0] - g.x0_m) / g.cell_m).astype(int)]
    err = pts[:, 2] - z
    assert np.percentile(np.abs(err), 50) < 0.001 and np.percentile(np.abs(err), 90) < 0.004


def test_captures_are_deterministic_and_fresh_noise_each_time(scene):
    a, b = SimulatedPatch.from_scene(scene), SimulatedPatch.from_scene(scene.path)
    pose = a.camera_at((0.3, 0.5, 0.08)).T_robot_camera
    first, again = a.capture(pose), b.capture(pose)
    np.testing.assert_array_equal(first.rgb, again.rgb)
    np.testing.assert_array_equal(first.depth_m, again.depth_m)
    assert not np.array_equal(first.rgb, a.capture(pose).rgb)


def test_removed_plants_no_longer_show_and_ids_stay(scene):
    patch = SimulatedPatch.from_scene(scene)
    crop = _targets(scene)[0]
    cam = patch.camera_at((crop.stem_xy_m[0], crop.stem_xy_m[1], crop.soil_z_m + crop.height_m + 0.03))
    before = patch.instances(cam.T_robot_camera)
    others = set(np.unique(before).tolist()) - {0, crop.id}
    patch.remove(crop.id)
    after = patch.instances(cam.T_robot_camera)
    assert crop.id not in after and others <= set(np.unique(after).tolist())
    assert crop.id not in {p.id for p in patch.plants}
    with pytest.raises(InputError):
        patch.remove(crop.id)


def test_pull_follows_the_grasp_rule_and_removes_only_pulled_plants(scene):
    patch = SimulatedPatch.from_scene(scene)
    weed = next(p for p in _targets(scene) if not p.is_crop)
    x, y = weed.stem_xy_m
    low = patch.pull((x, y, weed.soil_z_m + 0.005))
    assert (low.plant_id, low.pulled, low.reason) == (weed.id, False, BELOW_LEAVES)
    assert weed.id in {p.id for p in patch.plants}
    hit = patch.pull((x, y, weed.soil_z_m + 0.5 * weed.height_m))
    assert (hit.plant_id, hit.pulled, hit.reason) == (weed.id, True, PULLED)
    assert weed.id not in {p.id for p in patch.plants}
    again = patch.pull((x, y, weed.soil_z_m + 0.5 * weed.height_m))
    assert again.plant_id != weed.id
    assert patch.pull((0.4, 1.3, 0.02)).reason == NOTHING_IN_REACH


def test_a_real_scene_has_no_patch(scene, tmp_path):
    real = write_scene(tmp_path / "real", top=scene.top, wrist_intrinsics=scene.wrist_intrinsics,
                       T_tool_camera=scene.T_tool_camera)
    with pytest.raises(InputError, match="simulated"):
        SimulatedPatch.from_scene(read_scene(real))


def test_a_damaged_world_file_is_one_line_naming_it(scene, tmp_path):
    import shutil

    copy = tmp_path / "copy"
    shutil.copytree(scene.path, copy)
    (copy / "world.npz").write_bytes(b"PK\x03\x04 not really a zip")
    with pytest.raises(InputError) as err:
        SimulatedPatch.from_scene(copy)
    assert "world.npz" in str(err.value) and "\n" not in str(err.value)


def test_a_wrist_capture_takes_a_fraction_of_a_second(scene):
    patch = SimulatedPatch.from_scene(scene)
    pose = patch.camera_at((0.4, 0.4, 0.05)).T_robot_camera
    patch.capture(pose)
    t0 = time.process_time()
    patch.capture(pose)
    assert time.process_time() - t0 < 1.5  # ≈ 0.2-0.3 s on one core; generous for loaded CI machines
