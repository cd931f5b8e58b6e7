"""Strips scene folders: what is written reads back; every malformed piece is one InputError naming its file."""

from __future__ import annotations

import json
import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from rowsight.core.camera import Camera
from rowsight.core.errors import InputError
from rowsight.core.georaster import GeoRaster
from rowsight.core.transforms import Pose2D, Transform3D
from rowsight.io.ms_map import read_ms_map, write_ms_map
from rowsight.io.strips_scene import (
    CLASS_NAMES,
    SMALL_DIAMETER_M,
    FrameImages,
    GroundTruthStripPlant,
    StripsFrame,
    plant_class,
    read_strips_scene,
    write_strips_frame,
    write_strips_scene,
)

W, H = 64, 48


def tilted_camera() -> Camera:
    cam = Camera.nadir(1.4, W, H, 55.0)
    pitch = math.radians(30)
    Ry = np.array([[math.cos(-pitch), 0, math.sin(-pitch)], [0, 1, 0], [-math.sin(-pitch), 0, math.cos(-pitch)]])
    return Camera(cam.intrinsics, Transform3D(Ry @ cam.T_robot_camera.R, np.array([-0.45, 0.0, 1.4])))


def images(seed: int) -> FrameImages:
    rng = np.random.default_rng(seed)
    depth = rng.uniform(1.3, 2.0, (H, W)).astype(np.float32)
    depth[0, 0] = np.nan
    return FrameImages(rng.integers(0, 256, (H, W, 3), dtype=np.uint8), rng.uniform(0, 0.6, (H, W)).astype(np.float32),
                       rng.uniform(0, 0.3, (H, W)).astype(np.float32), depth)


PLANT = GroundTruthStripPlant(1, "small_red_cabbage", "red_cabbage", (0.5, 0.7), 0.1, 0.05, 0.8, False, 0, 1)


def write_scene(folder: Path, *, simulated: bool = True, depth: bool = True) -> Path:
    frames = [StripsFrame(i, f"{i:06d}", 2.0 * i, Pose2D(0.5 + 0.4 * i, 1.0, 0.01)) for i in range(2)]
    ms = GeoRaster(np.full((5, 6), 0.3, np.float32), 0.01, (0.0, 0.05))
    write_strips_scene(folder, camera=tilted_camera(), T_robot_arm=Transform3D(np.eye(3), np.array([0.35, 0, 0.55])),
                       frames=frames, seed=3 if simulated else None, depth=depth, ms_map=ms,
                       gt_plants=[PLANT] if simulated else None,
                       gt_T_field_map=Pose2D(0.02, -0.01, 0.01) if simulated else None, illuminance_lux=20000.0,
                       extra={"strips": [{"index": 0}]})
    for fr in frames:
        img = images(fr.index)
        if not depth:
            img = FrameImages(img.rgb, img.nir, img.red, None)
        inst = np.zeros((H, W), np.uint16) if simulated else None
        cls = np.zeros((H, W), np.uint8) if simulated else None
        write_strips_frame(folder, fr.stem, img, instances=inst, classes=cls)
    return folder


def test_a_written_scene_reads_back(tmp_path):
    scene = read_strips_scene(write_scene(tmp_path / "s"))
    assert scene.simulated and scene.seed == 3 and scene.illuminance_lux == 20000.0
    assert [f.stem for f in scene.frames] == ["000000", "000001"]
    assert scene.frames[1].T_field_robot == Pose2D(0.9, 1.0, 0.01)
    np.testing.assert_allclose(scene.camera.T_robot_camera.matrix(), tilted_camera().T_robot_camera.matrix(),
                               atol=1e-9)
    np.testing.assert_allclose(scene.T_robot_arm.t_m, [0.35, 0, 0.55])
    img, want = scene.load(1), images(1)
    assert np.array_equal(img.rgb, want.rgb)
    np.testing.assert_allclose(img.nir, want.nir, atol=6e-5)
    np.testing.assert_allclose(img.red, want.red, atol=6e-5)
    assert np.isnan(img.depth_m[0, 0]) and np.nanmax(np.abs(img.depth_m - want.depth_m)) <= 6e-4
    assert scene.gt_plants == (PLANT,) and scene.gt_T_field_map == Pose2D(0.02, -0.01, 0.01)
    inst, cls = scene.gt_labels(0)
    assert inst.dtype == np.uint16 and cls.dtype == np.uint8 and inst.shape == (H, W)
    assert scene.ms_map is not None and scene.ms_map.values[0, 0] == pytest.approx(0.3)


def test_a_real_scene_has_no_ground_truth_and_depth_can_be_left_out(tmp_path):
    scene = read_strips_scene(write_scene(tmp_path / "r", simulated=False, depth=False))
    assert not scene.simulated and scene.gt_plants == () and scene.gt_T_field_map is None
    assert scene.load(0).depth_m is None and scene.load(0).nir is not None
    with pytest.raises(InputError, match="ground-truth"):
        scene.gt_labels(0)


def test_the_ms_map_round_trips_with_no_data(tmp_path):
    v = np.linspace(-0.9, 0.95, 12, dtype=np.float32).reshape(3, 4)
    v[1, 2] = np.nan
    back = read_ms_map(write_ms_map(tmp_path / "m", GeoRaster(v, 0.02, (1.5, -2.0))))
    assert back.m_per_px == 0.02 and back.origin_xy_m == (1.5, -2.0) and back.frame == "map"
    np.testing.assert_allclose(back.values, v, atol=6e-5)
    assert np.isnan(back.values[1, 2])


@pytest.mark.parametrize("species, diameter_m, expected", [
    ("cabbage", 0.30, "cabbage"), ("cabbage", 0.20, "small_cabbage"), ("red_cabbage", 0.26, "red_cabbage"),
    ("red_cabbage", 0.249, "small_red_cabbage"), ("cabbage", SMALL_DIAMETER_M, "cabbage"),
])
def test_classes_follow_species_and_the_metric_diameter(species, diameter_m, expected):
    assert plant_class(species, diameter_m / 2) == expected and expected in CLASS_NAMES


def test_class_names_agree_with_the_characterizer():
    characterize = pytest.importorskip("rowsight.detect.characterize")
    assert characterize.CLASS_NAMES == CLASS_NAMES and characterize.SMALL_DIAMETER_M == SMALL_DIAMETER_M


def _edit_json(path: Path, change) -> None:
    doc = json.loads(path.read_text())
    change(doc)
    path.write_text(json.dumps(doc))


@pytest.mark.parametrize("what, edit, file, fragment", [
    ("format", lambda d: d.update(format="other"), "scene.json", "format"),
    ("version", lambda d: d.update(version=2), "scene.json", "version"),
    ("stem", lambda d: d["frames"][0].update(stem="../x"), "scene.json", "stem"),
    ("time order", lambda d: d["frames"][1].update(t_s=-1.0), "scene.json", "t_s"),
    ("pose", lambda d: d["frames"][0].update(T_field_robot=[0, "a", 0]), "scene.json", "T_field_robot"),
    ("arm", lambda d: d.update(T_robot_arm=[[1, 0], [0, 1]]), "scene.json", "T_robot_arm"),
    ("band folder", lambda d: d["bands"].update(nir="nothere"), "nothere", "bands.nir"),
    ("seed", lambda d: d.update(seed=-4), "scene.json", "seed"),
])
def test_bad_scene_json_is_one_line_naming_the_file(tmp_path, what, edit, file, fragment):
    folder = write_scene(tmp_path / "s")
    _edit_json(folder / "scene.json", edit)
    with pytest.raises(InputError) as exc:
        read_strips_scene(folder)
    msg = str(exc.value)
    assert file in msg and fragment in msg and len(msg.splitlines()) == 1, msg


@pytest.mark.parametrize("path, content, fragment", [
    ("gt/plants.json", '[{"id": 0}]', "plant 0"),
    ("gt/plants.json", "{", "valid JSON"),
    ("gt/plants.json", '[{"id": 1, "class": "kale", "species": "cabbage", "centre_xy_field_m": [0, 0], '
                       '"radius_m": 0.1, "height_m": 0.1, "ndvi": 0.5, "needs_fertilizer": false, "strip": 0, '
                       '"row": 0}]', "plant 0"),
    ("ms_map/map.json", '{"m_per_px": -1, "origin_xy_m": [0, 0]}', "m_per_px"),
    ("gt/T_field_map.json", '{"x_m": 0}', "map's pose"),
    ("calib.yaml", "%YAML:1.0\n---\nimage_width: 4\n", "calib.yaml"),
])
def test_bad_side_files_are_one_line_naming_the_file(tmp_path, path, content, fragment):
    folder = write_scene(tmp_path / "s")
    (folder / path).write_text(content)
    with pytest.raises(InputError) as exc:
        read_strips_scene(folder)
    msg = str(exc.value)
    assert Path(path).name in msg and fragment in msg and len(msg.splitlines()) == 1, msg


@pytest.mark.parametrize("path, image, fragment", [
    ("rgb/000000.png", np.zeros((H, W + 1, 3), np.uint8), "64x48"),
    ("nir/000000.png", np.zeros((H, W, 3), np.uint8), "uint16"),
    ("depth/000000.png", np.zeros((H, W), np.uint8), "uint16"),
])
def test_bad_images_are_refused_when_loaded(tmp_path, path, image, fragment):
    folder = write_scene(tmp_path / "s")
    cv2.imwrite(str(folder / path), image)
    scene = read_strips_scene(folder)
    with pytest.raises(InputError) as exc:
        scene.load(0)
    assert path.split("/")[-1] in str(exc.value) and fragment in str(exc.value)
    with pytest.raises(InputError, match="frame index"):
        scene.load(5)


def test_a_missing_scene_json_is_refused(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        read_strips_scene(tmp_path)
