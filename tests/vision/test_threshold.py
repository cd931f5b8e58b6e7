"""Thresholds: Otsu, minimum error, fixed, HSV boxes and paper 002's illuminance cubic."""

from __future__ import annotations

import numpy as np
import pytest

from rowsight.core.errors import InputError
from rowsight.vision.threshold import (
    HsvRange,
    apply_level,
    auto_level,
    fit_illuminance_cubic,
    fixed_level,
    histogram_u8,
    hsv_mask,
    illuminance_cubic,
    illuminance_hsv_range,
    min_error_from_histogram,
    min_error_threshold,
    otsu_from_histogram,
    otsu_threshold,
)


def two_class_image(
    rng: np.random.Generator, frac: float, mu0: float, sd0: float, mu1: float, sd1: float, n: int = 40_000
) -> tuple[np.ndarray, np.ndarray]:
    """A 1-row uint8 image: a fraction *frac* of class 1, the rest class 0 (Gaussian levels)."""
    k = int(n * frac)
    truth = np.zeros(n, dtype=bool)
    truth[:k] = True
    vals = np.where(truth, rng.normal(mu1, sd1, n), rng.normal(mu0, sd0, n))
    return np.clip(np.round(vals), 0, 255).astype(np.uint8).reshape(1, -1), truth.reshape(1, -1)


@pytest.mark.parametrize("method", [otsu_threshold, min_error_threshold])
@pytest.mark.parametrize(("mu0", "mu1"), [(60, 180), (120, 160), (20, 90)])
def test_balanced_classes_are_split_between_the_means(method, mu0: float, mu1: float, rng) -> None:
    img, truth = two_class_image(rng, 0.5, mu0, 5, mu1, 5)
    t = method(img)
    assert mu0 + 5 < t < mu1 - 5
    assert np.mean(apply_level(img, t) == truth) > 0.99


def test_min_error_handles_a_small_broad_vegetation_class_better_than_otsu(rng) -> None:
    # 8 % vegetation with a broad spread on narrow soil: Otsu lands high and misses the faint leaves
    img, truth = two_class_image(rng, 0.08, 128, 2.5, 165, 15)
    t_otsu, t_met = otsu_threshold(img), min_error_threshold(img)
    err = {name: np.mean(apply_level(img, t) != truth) for name, t in (("otsu", t_otsu), ("met", t_met))}
    assert t_met < t_otsu
    assert err["met"] < err["otsu"]
    assert err["met"] < 0.01


@pytest.mark.parametrize("fn", [otsu_from_histogram, min_error_from_histogram])
def test_degenerate_histograms(fn) -> None:
    assert fn(np.zeros(256)) == 0.0
    h = np.zeros(256)
    h[100] = 50
    assert 0.0 <= fn(h) <= 255.0  # constant image: no crash
    h[200] = 50
    assert 100 <= fn(h) < 200  # two levels: split between them


def test_histogram_rejects_non_uint8() -> None:
    with pytest.raises(InputError, match="uint8"):
        histogram_u8(np.zeros((2, 2), np.float32))  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("level", "kept"), [(-1.0, 4), (0.0, 3), (99.5, 2), (100.0, 1), (254.9, 1), (255.0, 0)]
)
def test_apply_level_is_strictly_above(level: float, kept: int) -> None:
    img = np.array([[0, 99, 100, 255]], dtype=np.uint8)
    m = apply_level(img, level)
    assert m.dtype == bool and int(m.sum()) == kept


def test_fixed_and_floor() -> None:
    assert fixed_level(42) == 42.0
    img = np.full((10, 10), 128, np.uint8)
    img[0, :3] = 129
    assert auto_level(img, "otsu", floor=140.0) == 140.0
    assert auto_level(img, "min_error") < 129


# ------------------------------------------------------------------------------------------ HSV
def bgr(b: int, g: int, r: int) -> np.ndarray:
    return np.array([[[b, g, r]]], dtype=np.uint8)


@pytest.mark.parametrize(
    ("pixel", "kept"),
    [
        ((40, 160, 60), True),  # leaf green
        ((60, 200, 180), True),  # yellow-green lettuce (hue ≈ 66°)
        ((60, 92, 128), False),  # brown soil (hue ≈ 28°)
        ((100, 100, 100), False),  # grey: no saturation
        ((10, 40, 15), False),  # dark green: V = 0.16 < 0.25
        ((200, 60, 40), False),  # blue
    ],
)
def test_hsv_default_box(pixel: tuple[int, int, int], kept: bool) -> None:
    assert bool(hsv_mask(bgr(*pixel), HsvRange())[0, 0]) is kept


def test_hsv_scale_mapping_to_opencv() -> None:
    (lo, hi), = HsvRange(h_min=1 / 6, h_max=0.5, s_min=0.2, s_max=1.0, v_min=0.1, v_max=1.0).opencv_bounds()
    assert lo.tolist() == [30, 51, 26]  # H = 180·h, S, V = 255·x, lower bounds rounded up
    assert hi.tolist() == [90, 255, 255]
    # h = 1.0 maps to 179, OpenCV's largest 8-bit hue
    (_, hi_full), = HsvRange(h_min=0.0, h_max=1.0).opencv_bounds()
    assert hi_full[0] == 179


def test_hue_range_wraps_through_zero() -> None:
    reds = HsvRange(h_min=0.95, h_max=0.05, s_min=0.3, v_min=0.2)
    assert len(reds.opencv_bounds()) == 2
    assert hsv_mask(bgr(20, 20, 200), reds)[0, 0]  # red
    assert not hsv_mask(bgr(20, 200, 20), reds)[0, 0]  # green


@pytest.mark.parametrize(
    "kw", [{"h_min": -0.1}, {"s_max": 1.5}, {"v_min": 0.9, "v_max": 0.5}, {"s_min": float("nan")}]
)
def test_hsv_range_validation(kw: dict[str, float]) -> None:
    with pytest.raises(InputError):
        HsvRange(**kw)


@pytest.mark.parametrize(
    ("lux", "coeffs", "expected"),
    [
        (0.0, (0.2, 0.0, 0.0, 0.0), 0.2),
        (50_000.0, (0.2, 0.0, 0.0, 0.0), 0.2),  # flat (rowsight's default)
        (10_000.0, (0.1, 0.01, 0.001, 0.0001), 0.4),  # 0.1 + 0.01·10 + 0.001·100 + 0.0001·1000
        (2_000.0, (0.0, 0.0, 0.0, 0.05), 0.4),  # pure cubic: 0.05 · 2³
        (100_000.0, (0.0, 0.1, 0.0, 0.0), 1.0),  # clipped to 1
        (10_000.0, (0.1, -0.05, 0.0, 0.0), 0.0),  # clipped to 0
    ],
)
def test_illuminance_cubic(lux: float, coeffs: tuple[float, ...], expected: float) -> None:
    assert illuminance_cubic(lux, coeffs) == pytest.approx(expected)


def test_illuminance_cubic_arrays_and_errors() -> None:
    y = illuminance_cubic(np.array([0.0, 1000.0]), (0.1, 0.1, 0.0, 0.0))
    np.testing.assert_allclose(y, [0.1, 0.2])
    with pytest.raises(InputError, match="illuminance"):
        illuminance_cubic(-5.0, (0, 0, 0, 0))
    with pytest.raises(InputError, match="4 cubic"):
        illuminance_cubic(5.0, (0, 0, 0))


def test_fit_recovers_a_cubic() -> None:
    truth = (0.35, -0.01, 0.0002, -0.000001)  # stays inside [0, 1] over 0.5–110 klx
    lux = np.linspace(500, 110_000, 30)
    fitted = fit_illuminance_cubic(lux, illuminance_cubic(lux, truth))
    np.testing.assert_allclose(fitted, truth, rtol=1e-6, atol=1e-9)
    with pytest.raises(InputError):
        fit_illuminance_cubic([1, 2, 3], [0.1, 0.2, 0.3])


def test_illuminance_changes_only_the_minimum_s_and_v() -> None:
    base = HsvRange(h_min=0.2, h_max=0.45, s_min=0.3, s_max=0.9, v_min=0.2, v_max=0.95)
    assert illuminance_hsv_range(None, base, (0.5, 0, 0, 0), (0.5, 0, 0, 0)) == base
    r = illuminance_hsv_range(20_000.0, base, (0.1, 0.01, 0.0, 0.0), (0.05, 0.0, 0.001, 0.0))
    assert (r.h_min, r.h_max, r.s_max, r.v_max) == (base.h_min, base.h_max, base.s_max, base.v_max)
    assert r.s_min == pytest.approx(0.3)
    assert r.v_min == pytest.approx(0.45)
    # a minimum above its maximum is lowered to it
    assert illuminance_hsv_range(1000.0, base, (0.99, 0, 0, 0), (0.0, 0, 0, 0)).s_min == pytest.approx(0.9)
