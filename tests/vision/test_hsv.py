"""Paper 002's HSV segmentation: thresholds against illuminance, the estimate, sizes in metres, bad input."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from rowsight.core.errors import InputError
from rowsight.vision.hsv import (
    HsvSegmentationConfig,
    disk_px,
    estimate_illuminance,
    fit_exposure_model,
    hsv_range_for,
    median_value,
    segment_plants,
    threshold_hsv,
)

SOIL = (110, 85, 60)
LEAF = (70, 150, 50)


def field_image(scale: int = 1, gap_m: float = 0.006, gsd_m: float = 0.0015, soil: tuple = SOIL,
                leaf: tuple = LEAF) -> np.ndarray:
    """Soil with one 'plant' of two 30 mm leaves *gap_m* apart and one 20 mm plant 60 mm away (RGB)."""
    px = gsd_m / scale
    h = w = round(0.2 / px)
    img = np.full((h, w, 3), soil, np.uint8)
    r = round(0.015 / px)
    c = (round(0.05 / px), round(0.08 / px))
    cv2.circle(img, c, r, leaf, -1)
    cv2.circle(img, (c[0] + 2 * r + round(gap_m / px), c[1]), r, leaf, -1)
    cv2.circle(img, (c[0] + round(0.06 / px), round(0.16 / px)), round(0.01 / px), leaf, -1)
    return img


@pytest.mark.parametrize(("lux", "s_min", "v_min"), [
    (0.0, 0.40, 0.10),
    (10_000.0, 0.40 - 0.01 * 10, 0.10 + 0.002 * 100),
    (50_000.0, 0.40 - 0.01 * 50, 0.10 + 0.002 * 2500),
])
def test_the_minima_follow_the_cubics_of_the_illuminance(lux: float, s_min: float, v_min: float) -> None:
    cfg = HsvSegmentationConfig(mode="lux", s_min_coeffs=(0.40, -0.01, 0.0, 0.0), v_min_coeffs=(0.10, 0.0, 0.002, 0.0))
    rng, used, source = hsv_range_for(cfg, None, lux)
    assert source == "sensor" and used == lux
    assert rng.s_min == pytest.approx(np.clip(s_min, 0, 1))
    assert rng.v_min == pytest.approx(np.clip(v_min, 0, 1))
    assert (rng.h_min, rng.h_max, rng.s_max, rng.v_max) == (cfg.h_min, cfg.h_max, 1.0, 1.0)


def test_fixed_mode_ignores_the_light_and_estimated_mode_reads_the_image() -> None:
    cfg = HsvSegmentationConfig(mode="fixed", s_min=0.33, v_min=0.22)
    rng, lux, source = hsv_range_for(cfg, None, 80_000.0)
    assert (rng.s_min, rng.v_min, source) == (0.33, 0.22, "none") and math.isnan(lux)
    est = HsvSegmentationConfig(mode="estimated", exposure_coeffs=(math.log(20_000.0), 1 / 0.3),
                                s_min_coeffs=(0.5, -0.005, 0, 0))
    dark, bright = field_image(soil=(60, 45, 30)), field_image(soil=(160, 125, 90))
    lo, hi = hsv_range_for(est, dark)[1], hsv_range_for(est, bright)[1]
    assert lo < hi
    assert hsv_range_for(est, bright, 1.0)[2] == "estimated"  # a sensor reading is used only in "lux" mode
    assert hsv_range_for(est, dark)[0].s_min > hsv_range_for(est, bright)[0].s_min


@pytest.mark.parametrize("exponent", [0.25, 0.3, 0.5])
def test_the_exposure_model_recovers_a_power_law(exponent: float) -> None:
    lux = np.array([2000.0, 5000, 20000, 60000])
    v = 0.4 * (lux / 20000.0) ** exponent
    a, b = fit_exposure_model(v, lux)
    assert b == pytest.approx(1 / exponent)
    img = np.full((8, 8, 3), round(255 * v[2]), np.uint8)
    assert estimate_illuminance(img, (a, b)) == pytest.approx(20000, rel=0.02)


def test_the_opencv_scales_map_from_zero_one() -> None:
    cfg = HsvSegmentationConfig(mode="fixed", h_min=0.25, h_max=0.42, s_min=0.5, v_min=0.5)
    rng = hsv_range_for(cfg)[0]
    px = np.array([[[0, 200, 0], [200, 0, 0], [100, 160, 100], [0, 100, 0]]], np.uint8)  # green, red, pale, dark
    assert threshold_hsv(px, rng).tolist() == [[True, False, False, False]]


@pytest.mark.parametrize(("size_m", "gsd", "px"), [(0.0045, 0.0015, 3), (0.015, 0.0015, 10), (0.015, 0.0003, 50),
                                                   (0.0001, 0.0015, 1)])
def test_disks_are_given_in_metres(size_m: float, gsd: float, px: int) -> None:
    assert disk_px(size_m, gsd) == px


@pytest.mark.parametrize("scale", [1, 2, 4])
def test_the_same_scene_at_another_pixel_size_gives_the_same_plants(scale: int) -> None:
    img = field_image(scale)
    seg = segment_plants(img, 0.0015 / scale, HsvSegmentationConfig(mode="fixed"))
    assert seg.n_plants == 2  # the two leaves 6 mm apart are closed into one plant at every resolution
    assert seg.disks_px == (disk_px(0.0045, 0.0015 / scale), disk_px(0.015, 0.0015 / scale))
    assert median_value(img) == pytest.approx(110 / 255, abs=0.01)


def test_a_blank_image_has_no_plants() -> None:
    seg = segment_plants(np.full((50, 60, 3), SOIL, np.uint8), 0.0015)
    assert seg.n_plants == 0 and seg.labels.shape == (50, 60) and not seg.labels.any()


@pytest.mark.parametrize(("image", "gsd"), [
    (np.zeros((10, 10), np.uint8), 0.0015),
    (np.zeros((10, 10, 3), np.float32), 0.0015),
    (np.zeros((10, 10, 3), np.uint8), 0.0),
    (np.zeros((10, 10, 3), np.uint8), float("nan")),
])
def test_bad_input_is_one_line(image: np.ndarray, gsd: float) -> None:
    with pytest.raises(InputError) as exc:
        segment_plants(image, gsd)
    assert "\n" not in str(exc.value)


@pytest.mark.parametrize("kwargs", [{"mode": "auto"}, {"s_min": 1.5}, {"s_min_coeffs": (0.1, 0.0)},
                                    {"open_m": -1.0}])
def test_bad_config_is_refused(kwargs: dict) -> None:
    with pytest.raises(Exception) as exc:
        HsvSegmentationConfig(**kwargs)
    assert "\n" not in str(exc.value)


def test_red_stems_on_soil_are_found_and_leaves_are_not() -> None:
    from rowsight.vision.hsv import redder_than_soil

    rng = np.random.default_rng(0)
    img = np.clip(np.full((80, 120, 3), SOIL, np.float64) + rng.normal(0, 2, (80, 120, 3)), 0, 255).astype(np.uint8)
    cv2.line(img, (10, 40), (110, 40), (150, 40, 40), 2)  # a red stem
    cv2.circle(img, (60, 15), 8, LEAF, -1)
    veg = np.zeros((80, 120), bool)
    veg[5:26, 50:71] = True
    stems = redder_than_soil(img, veg)
    assert stems[39:42, 15:105].mean() > 0.6
    assert not stems[veg].any()
    assert stems[55:, :].mean() < 0.01
    with pytest.raises(InputError):
        redder_than_soil(img, veg[:10])
