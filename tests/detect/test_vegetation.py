"""VegetationDetector behaviour: segmentation, plants, merging, options, config."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from rowsight.core.config import build, from_mapping
from rowsight.core.errors import ConfigError, InputError, UnknownNameError
from rowsight.core.frame import Frame
from rowsight.detect.base import DETECTORS, create_detector
from rowsight.detect.vegetation import VegetationDetector, VegetationDetectorConfig
from rowsight.eval.segmentation import mask_counts, mask_iou
from tests.detect.scenes import LEAF_BGR, scene, soil

PLANTS = [(60, 60, 25), (200, 80, 30), (150, 190, 18)]


def frame(img: np.ndarray, **kw: object) -> Frame:
    return Frame(img, 0, 0.0, **kw)  # type: ignore[arg-type]


@pytest.mark.parametrize("scale", [1.0, 0.5])
def test_segment_recovers_the_vegetation(scale: float) -> None:
    img, truth = scene(PLANTS)
    m = VegetationDetector(scale=scale).segment(img)
    assert m.shape == truth.shape and m.dtype == bool
    # every leaf pixel is found; the threshold sits just above the soil, so the 1-px rim of mixed
    # (blurred) pixels around these hard-edged discs counts as vegetation too
    c = mask_counts(m, truth)
    assert c.recall > 0.99
    assert c.precision > 0.88


@pytest.mark.parametrize("scale", [1.0, 0.5])
def test_one_detection_per_plant_with_boxes_at_full_resolution(scale: float) -> None:
    img, _ = scene(PLANTS)
    d = VegetationDetector(scale=scale).detect(frame(img))
    assert len(d) == 3
    order = np.argsort(d.centroids[:, 0])
    expected = np.array([[60 - 25, 60 - 25, 60 + 26, 60 + 26], [150 - 18, 190 - 18, 150 + 19, 190 + 19],
                         [200 - 30, 80 - 30, 200 + 31, 80 + 31]], dtype=float)
    np.testing.assert_allclose(d.xyxy[order], expected, atol=2.5 / scale)
    np.testing.assert_allclose(d.centroids[order], [[60, 60], [150, 190], [200, 80]], atol=1.0)
    np.testing.assert_allclose(d.areas[order], [np.pi * 25**2, np.pi * 18**2, np.pi * 30**2], rtol=0.15)
    assert np.all(d.class_ids == 0)
    assert np.all((d.scores > 0) & (d.scores <= 1))
    assert d.data["clipped"].dtype == bool and not d.data["clipped"].any()
    assert d.data["fragments"].tolist() == [1, 1, 1]


def test_clipped_flags_plants_at_the_border() -> None:
    img, _ = scene([(60, 60, 25), (5, 200, 20), (318, 30, 15)])
    d = VegetationDetector().detect(frame(img))
    assert len(d) == 3
    assert d.data["clipped"].sum() == 2  # two at the border, one inside
    inside = np.argmin(np.abs(d.centroids[:, 0] - 60))
    assert not d.data["clipped"][inside]


def test_instance_masks_when_asked() -> None:
    img, truth = scene(PLANTS)
    d = VegetationDetector(return_masks=True).detect(frame(img))
    assert d.masks is not None and d.masks.shape == (3, *img.shape[:2])
    assert not np.any(d.masks.sum(axis=0) > 1)  # disjoint
    for m, (x1, y1, x2, y2) in zip(d.masks, d.xyxy.astype(int), strict=True):
        ys, xs = np.nonzero(m)
        assert xs.min() >= x1 and xs.max() < x2 and ys.min() >= y1 and ys.max() < y2
    assert mask_iou(d.union_mask(), truth) > 0.9
    empty = VegetationDetector(return_masks=True).detect(frame(soil()))
    assert len(empty) == 0 and empty.masks is not None and empty.masks.shape == (0, *img.shape[:2])


def test_a_detached_leaf_joins_its_plant_and_far_plants_stay_apart() -> None:
    img, _ = scene([(100, 100, 30), (250, 100, 30)])
    cv2.ellipse(img, (100, 143), (6, 4), 0, 0, 360, LEAF_BGR, -1)  # a leaf 8 px below the first plant
    det = VegetationDetector(merge_distance_frac=0.3, close_kernel_px=3, scale=1.0)
    d = det.detect(frame(img))
    assert len(d) == 2
    assert sorted(d.data["fragments"].tolist()) == [1, 2]
    no_merge = VegetationDetector(merge_distance_frac=0.0, close_kernel_px=3, scale=1.0, min_area_px=10)
    assert len(no_merge.detect(frame(img))) == 3


def test_area_limits() -> None:
    img, _ = scene([(60, 60, 25), (200, 80, 6)])
    assert len(VegetationDetector().detect(frame(img))) == 2
    assert len(VegetationDetector(min_area_px=500).detect(frame(img))) == 1
    assert len(VegetationDetector(max_area_px=500).detect(frame(img))) == 1


@pytest.mark.parametrize(
    "kw",
    [
        {"threshold_method": "otsu"},
        {"threshold_method": "fixed"},
        {"threshold_method": "fixed", "fixed_threshold": 60.0},
        {"threshold_method": "hsv"},
        {"threshold_method": "hsv", "illuminance_lux": 30_000.0},
        {"index": "exg"},
        {"index": "exgr"},
        {"index": "cive"},
        {"index": "ndi"},
        {"blur_sigma_px": 0.0, "open_kernel_px": 1, "close_kernel_px": 1},
    ],
)
def test_every_method_finds_the_plants(kw: dict[str, object]) -> None:
    img, truth = scene(PLANTS)
    det = VegetationDetector(**kw)  # type: ignore[arg-type]
    assert mask_iou(det.segment(img), truth) > 0.85
    assert len(det.detect(frame(img))) == 3


def test_ndvi_uses_the_nir_channel() -> None:
    img, truth = scene(PLANTS)
    grey = np.repeat(cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)[..., None], 3, axis=2)  # no colour at all
    nir = np.where(truth, 220, 60).astype(np.uint8)
    det = VegetationDetector(index="ndvi")
    assert mask_iou(det.segment(grey, nir), truth) > 0.9
    assert len(det.detect(frame(grey, nir=nir))) == 3
    with pytest.raises(InputError, match="NIR"):
        det.detect(frame(grey))


def test_illuminance_raises_the_minimum_value() -> None:
    img, _ = scene(PLANTS)
    dim = (img.astype(np.float32) * 0.5).astype(np.uint8)  # V of the leaves ≈ 0.31
    kw = {"threshold_method": "hsv", "hsv_v_min_coeffs": (0.0, 0.0, 0.0, 0.00001)}  # v_min = 1e-5 · klx³
    assert len(VegetationDetector(**kw, illuminance_lux=10_000.0).detect(frame(dim))) == 3  # v_min 0.01
    assert len(VegetationDetector(**kw, illuminance_lux=40_000.0).detect(frame(dim))) == 0  # v_min 0.64


def test_detect_mask_uses_a_given_mask() -> None:
    _, truth = scene(PLANTS)
    d = VegetationDetector().detect_mask(truth)
    assert len(d) == 3 and np.all(d.scores == 1.0)


def test_bad_images() -> None:
    det = VegetationDetector()
    with pytest.raises(InputError, match="uint8 BGR"):
        det.segment(np.zeros((10, 10), np.uint8))


@pytest.mark.parametrize(
    ("kw", "error", "match"),
    [
        ({"index": "greenness"}, UnknownNameError, "known: cive, exg"),
        ({"threshold_method": "magic"}, ConfigError, "known: min_error, otsu"),
        ({"scale": 0.0}, ConfigError, "scale"),
        ({"scale": 1.5}, ConfigError, "scale"),
        ({"min_area_px": 100, "max_area_px": 10}, ConfigError, "max_area_px"),
        ({"hsv_h_range": (0.2, 1.2)}, ConfigError, "h_max"),
        ({"merge_area_ratio": 0.0}, ConfigError, "area_ratio"),
        ({"illuminance_lux": -1.0}, ConfigError, "illuminance"),
    ],
)
def test_bad_parameters_are_config_errors(kw: dict[str, object], error: type, match: str) -> None:
    with pytest.raises(error, match=match):
        VegetationDetector(**kw)  # type: ignore[arg-type]


def test_config_from_yaml_mapping_and_registry() -> None:
    cfg = from_mapping(VegetationDetectorConfig, {"index": "cive", "hsv_h_range": [0.2, 0.45], "scale": 1})
    assert cfg.hsv_h_range == (0.2, 0.45) and cfg.scale == 1.0
    det = build(VegetationDetector, cfg)
    assert det.index == "cive"
    assert DETECTORS.config_class("vegetation") is VegetationDetectorConfig
    assert isinstance(create_detector("vegetation", scale=1.0), VegetationDetector)
    with pytest.raises(ConfigError, match="unknown key 'colour'"):
        from_mapping(VegetationDetectorConfig, {"colour": "green"})


def test_scale_changes_speed_not_the_answer() -> None:
    img, _ = scene(PLANTS, h=480, w=640)
    full = VegetationDetector(scale=1.0).detect(frame(img))
    half = VegetationDetector(scale=0.5).detect(frame(img))
    quarter = VegetationDetector(scale=0.25).detect(frame(img))
    assert len(full) == len(half) == len(quarter) == 3
    np.testing.assert_allclose(np.sort(half.centroids, axis=0), np.sort(full.centroids, axis=0), atol=1.5)
    np.testing.assert_allclose(np.sort(quarter.xyxy, axis=0), np.sort(full.xyxy, axis=0), atol=4.0)


def test_boxes_leave_out_a_pale_halo_but_the_mask_keeps_it() -> None:
    # a vivid plant with a pale green ring around it (mixed leaf-edge and shadow pixels)
    img = soil(240, 320, seed=3)
    cv2.circle(img, (160, 120), 40, (70, 120, 95), -1)  # pale ring out to r = 40
    cv2.circle(img, (160, 120), 30, LEAF_BGR, -1)  # the leaves, r = 30
    f = frame(img)
    tight = VegetationDetector().detect(f)
    loose = VegetationDetector(box_threshold="mask").detect(f)
    assert len(tight) == len(loose) == 1
    w_tight, w_loose = (float(d.xyxy[0, 2] - d.xyxy[0, 0]) for d in (tight, loose))
    assert w_tight == pytest.approx(60.0, abs=3.0) and w_loose > w_tight + 8.0
    assert tight.areas[0] == pytest.approx(loose.areas[0])  # the region (and its area) is the same
    # the segmentation mask keeps the halo either way
    assert VegetationDetector().segment(img)[120, 160 + 35]


def test_an_unknown_box_threshold_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="box_threshold"):
        VegetationDetector(box_threshold="tight")  # type: ignore[arg-type]
