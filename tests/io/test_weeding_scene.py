"""Weeding scene folders: write/read round trip, one-line errors naming the file, and the grasp rule."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest

from rowsight.core.camera import R_ROBOT_CAMERA_NADIR, Camera, CameraIntrinsics
from rowsight.core.errors import InputError
from rowsight.core.rgbd import RGBDImage
from rowsight.core.transforms import Transform3D
from rowsight.io.weeding_scene import (
    ABOVE_PLANT,
    BELOW_LEAVES,
    NOTHING_IN_REACH,
    PULLED,
    GroundTruthPlant,
    plant_at_grasp,
    read_scene,
    write_scene,
)

W, H = 64, 48
PLANTS = (
    GroundTruthPlant(1, "crop", "lettuce", (0.40, 0.40), 0.06, 0.10, 0.002, 1, 120),
    GroundTruthPlant(2, "weed", "grass", (0.47, 0.40), 0.05, 0.08, -0.003, 3, 20),
)


def _top() -> RGBDImage:
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 256, (H, W, 3), dtype=np.uint8)
    depth = rng.uniform(0.9, 1.0, (H, W)).astype(np.float32)
    depth[5, 7] = np.nan
    return RGBDImage(rgb, depth, Camera.nadir(1.0, W, H, 40.0, forward_offset_m=0.4, lateral_offset_m=0.4))


def _write(folder: Path, gt: bool = True) -> Path:
    instances = np.zeros((H, W), np.uint16)
    instances[10:20, 10:20] = 1
    instances[30:32, 40:44] = 2
    classes = np.where(instances == 1, 2, np.where(instances == 2, 1, 0)).astype(np.uint8)
    return write_scene(
        folder, top=_top(), wrist_intrinsics=CameraIntrinsics(848, 480, 447.0, 447.0, 423.5, 239.5),
        T_tool_camera=Transform3D(R_ROBOT_CAMERA_NADIR, np.array([0.0, 0.04, 0.25])), crop="lettuce",
        seed=7 if gt else None, illuminance_lux=12000.0 if gt else None, ground_truth=PLANTS if gt else None,
        instances=instances if gt else None, classes=classes if gt else None,
    )


def test_round_trip_keeps_images_cameras_and_truth(tmp_path):
    top = _top()
    scene = read_scene(_write(tmp_path / "s"))
    assert (scene.seed, scene.crop, scene.illuminance_lux, scene.simulated) == (7, "lettuce", 12000.0, True)
    np.testing.assert_array_equal(scene.top.rgb, top.rgb)
    ok = np.isfinite(top.depth_m)
    np.testing.assert_array_equal(np.isfinite(scene.top.depth_m), ok)
    assert np.abs(scene.top.depth_m[ok] - top.depth_m[ok]).max() <= 0.0005 + 1e-6
    np.testing.assert_allclose(scene.top.camera.T_robot_camera.matrix(), top.camera.T_robot_camera.matrix())
    assert scene.top.camera.intrinsics == top.camera.intrinsics
    assert scene.ground_truth == PLANTS
    assert scene.instances is not None and scene.instances[15, 15] == 1 and scene.classes[15, 15] == 2
    cam = scene.wrist_camera((0.4, 0.4, 0.05))
    np.testing.assert_allclose(cam.T_robot_camera.t_m, [0.4, 0.44, 0.30])


def test_a_real_scene_has_no_truth_and_no_world(tmp_path):
    scene = read_scene(_write(tmp_path / "real", gt=False) / "scene.json")
    assert not scene.simulated and scene.ground_truth is None and scene.world_path is None
    assert scene.instances is None and scene.seed is None and scene.illuminance_lux is None


def test_writing_twice_gives_the_same_bytes(tmp_path):
    a, b = _write(tmp_path / "a"), _write(tmp_path / "b")
    for f in sorted(p.relative_to(a) for p in a.rglob("*") if p.is_file()):
        assert (a / f).read_bytes() == (b / f).read_bytes(), f


def _edit_json(folder: Path, change: Any) -> Path:
    p = folder / "scene.json"
    doc = json.loads(p.read_text())
    change(doc)
    p.write_text(json.dumps(doc))
    return p


def _pose(x: float, y: float, z: float, up: bool) -> list[list[float]]:
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0]) @ R_ROBOT_CAMERA_NADIR if up else R_ROBOT_CAMERA_NADIR
    T[:3, 3] = (x, y, z)
    return T.tolist()


def _set(path: tuple[str, ...], value: Any) -> Any:
    def change(doc: dict[str, Any]) -> None:
        d = doc
        for k in path[:-1]:
            d = d[k]
        d[path[-1]] = value
    return change


@pytest.mark.parametrize(
    "breakage, culprit, fragment",
    [
        (lambda f: (f / "scene.json").unlink(), "scene.json", "no such file"),
        (lambda f: (f / "scene.json").write_text("{not json"), "scene.json", "valid JSON"),
        (lambda f: _edit_json(f, _set(("format",), "something-else")), "scene.json", "format"),
        (lambda f: _edit_json(f, _set(("version",), 2)), "scene.json", "version 1"),
        (lambda f: _edit_json(f, _set(("top_camera", "T_gantry_camera"), [[1, 0, 0, 0]] * 3)), "scene.json", "4x4"),
        (lambda f: _edit_json(f, _set(("top_camera", "T_gantry_camera"), np.diag([2.0, 2, 2, 1]).tolist())),
         "scene.json", "rotation"),
        (lambda f: _edit_json(f, _set(("wrist_camera", "T_tool_camera"), "eye")), "scene.json", "4x4"),
        (lambda f: _edit_json(f, _set(("top_camera", "T_gantry_camera"), _pose(0.0, 0.0, -0.5, up=False))),
         "scene.json", "above the ground"),
        (lambda f: _edit_json(f, _set(("top_camera", "T_gantry_camera"), _pose(0.4, 0.4, 1.0, up=True))),
         "scene.json", "looking down"),
        (lambda f: (f / "scene.json").write_text(" " * (9 * 1024 * 1024)), "scene.json", "bytes"),
        (lambda f: _edit_json(f, _set(("top_camera", "intrinsics", "fx_px"), -3)), "scene.json", "intrinsics"),
        (lambda f: _edit_json(f, _set(("top_camera", "intrinsics", "width_px"), 64.5)), "scene.json", "width_px"),
        (lambda f: _edit_json(f, _set(("top_camera", "intrinsics", "height_px"), 96)), "rgb.png", "64x96"),
        (lambda f: _edit_json(f, _set(("top_camera", "rgb"), "../../etc/x.png")), "scene.json", "inside the scene"),
        (lambda f: _edit_json(f, _set(("illuminance_lux",), "bright")), "scene.json", "illuminance_lux"),
        (lambda f: cv2.imwrite(str(f / "top" / "depth.png"), np.zeros((H, W + 2), np.uint16)), "depth.png",
         f"{W}x{H}"),
        (lambda f: cv2.imwrite(str(f / "top" / "depth.png"), np.zeros((H, W), np.uint8)), "depth.png", "16-bit"),
        (lambda f: (f / "top" / "rgb.png").write_bytes(b"not a png"), "rgb.png", "decode"),
        (lambda f: (f / "gt" / "plants.json").write_text('[{"id": 1}]'), "plants.json", "plant 0"),
        (lambda f: (f / "gt" / "plants.json").write_text(json.dumps([PLANTS[0].to_json()])), "instances.png",
         "unknown id 2"),
        (lambda f: _edit_json(f, _set(("world",), "world.npz")), "world.npz", "no such file"),
    ],
)
def test_bad_scenes_give_one_line_naming_the_file(tmp_path, breakage, culprit, fragment):
    folder = _write(tmp_path / "s")
    breakage(folder)
    with pytest.raises(InputError) as err:
        read_scene(folder)
    msg = str(err.value)
    assert culprit in msg and fragment in msg and "\n" not in msg, msg


@pytest.mark.parametrize(
    "xyz, plant_id, pulled, reason",
    [
        ((0.40, 0.40, 0.05), 1, True, PULLED),  # at the crop's stem, between 10 mm and its top
        ((0.40, 0.40, 0.002 + 0.010), 1, True, PULLED),  # just at the lowest grasp height
        ((0.40, 0.40, 0.008), 1, False, BELOW_LEAVES),  # jaws in the soil below the leaves' base
        ((0.40, 0.40, 0.13), 1, False, ABOVE_PLANT),  # closing over the plant
        ((0.47, 0.40, 0.03), 2, True, PULLED),
        ((0.445, 0.40, 0.05), 2, True, PULLED),  # nearer the grass's stem (25 mm) than the crop's (45 mm)
        ((0.40, 0.433, 0.05), 1, True, PULLED),  # 33 mm: within 20 mm + 0.25 × 60 mm of the crop
        ((0.40, 0.44, 0.05), None, False, NOTHING_IN_REACH),  # 40 mm: beyond 35 mm
        ((0.10, 0.10, 0.05), None, False, NOTHING_IN_REACH),
    ],
)
def test_grasp_rule(xyz, plant_id, pulled, reason):
    out = plant_at_grasp(PLANTS, xyz)
    assert (out.plant_id, out.pulled, out.reason) == (plant_id, pulled, reason)


def test_grasp_rule_refuses_a_bad_point():
    with pytest.raises(InputError):
        plant_at_grasp(PLANTS, (0.1, float("nan"), 0.0))
