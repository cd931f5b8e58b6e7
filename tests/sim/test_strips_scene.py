"""The strips simulator: deterministic per seed, ground truth consistent with the images, the camera and the map."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from rowsight.io.strips_scene import CLASS_NAMES, SMALL_DIAMETER_M, WEED_CODE, class_code, read_strips_scene
from rowsight.sim.strips import StripsSceneConfig, draw_strips, simulate_strips

# a quarter of the rig's image with a quarter of its focal length: the same footprint, quick renders
SMALL = StripsSceneConfig(width_px=320, height_px=240, fx_px=275.0, frames=2)

_SCENES: dict[tuple[int, bool], Path] = {}


@pytest.fixture(scope="module")
def scenes(tmp_path_factory):
    def get(seed: int, depth: bool = True) -> Path:
        if (seed, depth) not in _SCENES:
            out = tmp_path_factory.mktemp(f"strips{seed}{depth}")
            simulate_strips(seed, SMALL, out=out, depth=depth)
            _SCENES[(seed, depth)] = out
        return _SCENES[(seed, depth)]
    return get


def _files(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_the_same_seed_gives_the_same_bytes_and_another_seed_another_field(scenes, tmp_path):
    again = simulate_strips(1, SMALL, out=tmp_path / "again").path
    assert _files(scenes(1)) == _files(again)
    other = _files(scenes(2))
    assert other["rgb/000000.png"] != _files(again)["rgb/000000.png"]


@pytest.mark.parametrize("seed", [1, 2])
def test_instance_pixels_lie_on_their_plant(scenes, seed):
    scene = read_strips_scene(scenes(seed))
    plants = {p.id: p for p in scene.gt_plants}
    seen = 0
    for i, fr in enumerate(scene.frames):
        inst, _ = scene.gt_labels(i)
        depth = scene.load(i).depth_m
        vv, uu = np.nonzero((inst > 0) & np.isfinite(depth))
        pts = scene.camera.backproject(np.column_stack([uu, vv]), depth[vv, uu])
        xy = fr.T_field_robot.apply(pts[:, :2])
        for pid in np.unique(inst[vv, uu]):
            p = plants[int(pid)]
            d = np.hypot(*(xy[inst[vv, uu] == pid] - p.centre_xy_field_m).T)
            assert np.median(d) < p.radius_m and np.percentile(d, 95) < p.radius_m + 0.02, (pid, d.max())
            seen += 1
    assert seen >= 5


@pytest.mark.parametrize("seed", [1, 2])
def test_classes_follow_radius_and_species_in_the_truth_and_the_images(scenes, seed):
    scene = read_strips_scene(scenes(seed))
    for p in scene.gt_plants:
        small = 2 * p.radius_m < SMALL_DIAMETER_M
        assert p.plant_class == ("small_" if small else "") + p.species
    codes = {p.id: class_code(p.plant_class) for p in scene.gt_plants}
    inst, cls = scene.gt_labels(0)
    for pid in np.unique(inst[inst > 0]):
        assert set(np.unique(cls[inst == pid]).tolist()) == {codes[int(pid)]}
    assert set(np.unique(cls[inst == 0]).tolist()) <= {0, WEED_CODE}
    assert {p.plant_class for p in scene.gt_plants} == set(CLASS_NAMES)


def test_radius_is_the_meshs_largest_horizontal_reach_and_stays_off_the_threshold():
    drawn = draw_strips(4, SMALL)
    for m in drawn.meshes[:40]:
        reach = np.hypot(m.tris[..., 0] - m.spec.xy_m[0], m.tris[..., 1] - m.spec.xy_m[1]).max()
        assert reach == pytest.approx(m.spec.radius_m, abs=1e-9)
        assert m.tris[..., 2].max() == pytest.approx(m.spec.height_m, abs=1e-9) and m.tris[..., 2].min() >= 0
    radii = np.array([p.radius_m for p in drawn.plants])
    assert np.abs(2 * radii - SMALL_DIAMETER_M).min() >= SMALL.threshold_margin_m - 1e-6
    assert radii.min() < 0.1 and radii.max() > 0.16
    xy = np.array([p.centre_xy_field_m for p in drawn.plants])
    gap = np.hypot(*(xy[:, None] - xy[None]).transpose(2, 0, 1)) - radii[:, None] - radii[None]
    np.fill_diagonal(gap, 1.0)
    assert (gap < 0).any()  # some neighbours touch


def test_the_camera_written_is_the_drawn_tilted_one(scenes):
    scene = read_strips_scene(scenes(1))
    cam = scene.camera
    axis = cam.T_robot_camera.R[:, 2]
    tilt = math.degrees(math.acos(-axis[2]))
    assert SMALL.pitch_deg[0] - 2 <= tilt <= SMALL.pitch_deg[1] + 2 and axis[0] > 0
    assert SMALL.camera_height_m[0] <= cam.T_robot_camera.t_m[2] <= SMALL.camera_height_m[1]
    drawn = draw_strips(1, SMALL)
    np.testing.assert_allclose(cam.T_robot_camera.matrix(), drawn.camera.T_robot_camera.matrix(), atol=1e-8)
    np.testing.assert_allclose(cam.intrinsics.dist_array[:1], drawn.camera.intrinsics.dist_array[:1], atol=1e-9)


def test_bands_have_realistic_reflectance_and_needy_plants_a_lower_ndvi(scenes):
    scene = read_strips_scene(scenes(2))
    img = scene.load(0)
    inst, cls = scene.gt_labels(0)
    soil = cls == 0
    assert 0.08 < np.median(img.red[soil]) < 0.4 and 0.1 < np.median(img.nir[soil]) < 0.45
    leaf = inst > 0
    assert np.median(img.red[leaf]) < 0.12 and np.median(img.nir[leaf]) > 0.2
    ndvi = np.array([p.ndvi for p in scene.gt_plants])
    needy = np.array([p.needs_fertilizer for p in scene.gt_plants])
    assert needy.any() and (~needy).any() and ndvi[needy].mean() < ndvi[~needy].mean() - 0.05


def test_the_map_registers_to_the_field_with_the_true_pose(scenes):
    scene = read_strips_scene(scenes(1))
    assert scene.gt_T_field_map is not None and scene.ms_map is not None
    T = scene.gt_T_field_map
    assert math.hypot(T.x_m, T.y_m) <= SMALL.map_offset_m * math.sqrt(2) and abs(T.yaw_rad) <= math.radians(1.5)
    big = [p for p in scene.gt_plants if p.radius_m > 0.1]
    centres = np.array([p.centre_xy_field_m for p in big])
    on = scene.ms_map.sample(T.inverse().apply(centres))
    off = scene.ms_map.sample(T.inverse().apply(centres + np.array([0.0, 0.23])))  # between rows: soil
    assert np.nanmedian(on) > 0.4 and np.nanmedian(off) < 0.25
    ndvi = np.array([p.ndvi for p in big])
    assert np.nanmean(np.abs(on - ndvi)) < 0.15 and not np.allclose(on, ndvi)


def test_no_depth_leaves_depth_out(scenes):
    scene = read_strips_scene(scenes(3, depth=False))
    assert not (scene.path / "depth").exists() and scene.load(0).depth_m is None and scene.load(0).nir is not None
