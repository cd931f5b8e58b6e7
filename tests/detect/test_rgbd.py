"""The RGB-D plant detector: metrics in metres, any camera, missing depth, bad input, a simulated scene."""

from __future__ import annotations

import numpy as np
import pytest

from rowsight.core.camera import Camera
from rowsight.core.errors import InputError
from rowsight.core.plants import Plants
from rowsight.core.rgbd import RGBDImage
from rowsight.detect.rgbd import RGBDDetectorConfig, RGBDPlantDetector, shipped_lettuce_classifier

SOIL = np.array([110, 85, 60], np.uint8)
LEAF = np.array([60, 150, 45], np.uint8)
#: Flat-topped round plants ``(x, y, radius, height)`` in gantry metres.
DISCS = ((0.30, 0.30, 0.04, 0.06), (0.55, 0.35, 0.03, 0.03), (0.40, 0.55, 0.05, 0.10))


def render(camera: Camera, discs: tuple = DISCS, seed: int = 0, noise_m: float = 0.001) -> RGBDImage:
    """A tiny ray caster: soil at z = 0 and flat-topped discs, seen by *camera* (colour + z-depth)."""
    w, h = camera.intrinsics.size
    vv, uu = np.mgrid[0:h, 0:w].astype(np.float64)
    uv = np.column_stack([uu.ravel(), vv.ravel()])
    cam_xyz = camera.T_robot_camera.t_m
    ground = camera.pixel_to_ground(uv)
    z = np.zeros(len(uv))
    for x, y, r, ht in discs:
        xy = cam_xyz[:2] + (ground - cam_xyz[:2]) * (cam_xyz[2] - ht) / cam_xyz[2]  # the ray at z = ht
        hit = (np.hypot(xy[:, 0] - x, xy[:, 1] - y) <= r) & (ht > z)
        z[hit] = ht
    rgb = np.where((z > 0)[:, None], LEAF, SOIL).reshape(h, w, 3).astype(np.uint8)
    depth = (cam_xyz[2] - z).reshape(h, w)  # nadir: z-depth = height difference
    depth = depth + np.random.default_rng(seed).normal(0.0, noise_m, depth.shape)
    return RGBDImage(rgb, depth.astype(np.float32), camera)


def top_camera() -> Camera:
    return Camera.nadir(height_m=1.0, width_px=640, height_px=640, fx_px=700, forward_offset_m=0.42,
                        lateral_offset_m=0.42)


def detector(**kw: object) -> RGBDPlantDetector:
    return RGBDPlantDetector(classifier="none", row_prior=False, **kw)


def test_the_metrics_are_in_metres_in_the_gantry_frame() -> None:
    p = detector().detect(render(top_camera()))
    assert isinstance(p, Plants) and len(p) == 3 and p.frame == "gantry"
    order = np.argsort(p.xyz_m[:, 0])
    truth = np.array(sorted(DISCS))
    np.testing.assert_allclose(p.xyz_m[order, :2], truth[:, :2], atol=0.004)
    np.testing.assert_allclose(p.height_m[order], truth[:, 3], atol=0.004)
    np.testing.assert_allclose(p.top_z_m[order], truth[:, 3], atol=0.005)
    np.testing.assert_allclose(p.soil_z_m, 0.0, atol=0.003)
    np.testing.assert_allclose(p.area_m2[order], np.pi * truth[:, 2] ** 2, rtol=0.06)
    np.testing.assert_allclose(p.min_diameter_m[order], 2 * truth[:, 2], rtol=0.05)
    assert (p.data["depth_reason"] == "").all() and (p.class_ids == 1).all()


def test_the_wrist_camera_sees_the_same_plant_with_the_same_sizes() -> None:
    x, y, r, ht = DISCS[2]
    wrist = Camera.nadir(height_m=0.35, width_px=848, height_px=480, fx_px=447, forward_offset_m=x,
                         lateral_offset_m=y)
    p = detector().detect(render(wrist, noise_m=0.0003))
    assert wrist.metres_per_pixel() < top_camera().metres_per_pixel() / 1.5
    assert len(p) >= 1
    big = int(np.argmax(p.area_m2))
    np.testing.assert_allclose(p.xyz_m[big, :2], (x, y), atol=0.003)
    assert p.height_m[big] == pytest.approx(ht, abs=0.003)
    assert p.area_m2[big] == pytest.approx(np.pi * r**2, rel=0.05)


@pytest.mark.parametrize("holes", ["all", "one plant"])
def test_missing_depth_is_nan_with_a_reason_never_a_crash(holes: str) -> None:
    img = render(top_camera())
    depth = np.array(img.depth_m)
    if holes == "all":
        depth[:] = np.nan
    else:
        depth[img.rgb[..., 1] > 120] = np.nan  # every leaf pixel
        depth[:, :320] = 1.0  # but the left half is fine
    p = detector().detect(RGBDImage(img.rgb, depth, img.camera))
    assert len(p) == 3 and np.isfinite(p.xyz_m[:, :2]).all() and np.isfinite(p.area_m2).all()
    missing = ~np.isfinite(p.height_m)
    assert missing.any()
    assert all(r for r in p.data["depth_reason"][missing])


def test_a_blank_view_is_an_empty_table() -> None:
    cam = Camera.nadir(height_m=1.0, width_px=64, height_px=48, fx_px=60)
    p = detector().detect(RGBDImage(np.full((48, 64, 3), SOIL, np.uint8), np.full((48, 64), 1.0, np.float32), cam))
    assert len(p) == 0


def test_segmentation_by_the_vegetation_index_finds_the_same_plants() -> None:
    p = detector(segmentation="index").detect(render(top_camera()))
    assert len(p) == 3


def test_bad_input_is_one_line() -> None:
    with pytest.raises(InputError) as exc:
        detector().detect(np.zeros((10, 10, 3), np.uint8))  # type: ignore[arg-type]
    assert "\n" not in str(exc.value)
    with pytest.raises(InputError):
        RGBDPlantDetector(classifier="none", no_such_option=1)
    with pytest.raises(InputError):
        RGBDDetectorConfig(segmentation="nope")  # type: ignore[arg-type]


def test_a_classifier_for_another_crop_is_refused() -> None:
    from rowsight.detect.cropweed import shipped_classifier

    carrot = shipped_classifier()
    if carrot is None:
        pytest.skip("the carrot classifier is not installed")
    with pytest.raises(InputError, match="lettuce"):
        RGBDPlantDetector(classifier=str(carrot), crop="lettuce")


def test_end_to_end_on_a_simulated_weeding_scene() -> None:
    weeding = pytest.importorskip("rowsight.sim.weeding")
    if shipped_lettuce_classifier() is None:
        pytest.skip("the lettuce classifier is not installed")
    scene = weeding.draw_scene(3)
    res = RGBDPlantDetector().detect_full(scene.top)
    p = res.plants
    assert len(p) > 0 and np.isfinite(p.xyz_m[:, :2]).all()
    inst = scene.instances.astype(np.int64)
    crops = [q.id for q in scene.plants if q.is_crop and (inst == q.id).sum() >= 200]
    called = {int(lab): int(c) for lab, c in zip(p.data["label"], p.class_ids, strict=True)}
    found = 0
    for cid in crops:
        labs, n = np.unique(res.labels[inst == cid], return_counts=True)
        lab = int(labs[np.argmax(np.where(labs > 0, n, -1))])
        found += lab > 0 and called.get(lab) == 0
    assert found >= 0.8 * len(crops)
    assert np.isfinite(p.height_m).mean() > 0.8
