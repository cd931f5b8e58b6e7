"""Vegetation indices: known pixel values, ranges, the uint8 greenness map, the registry."""

from __future__ import annotations

import numpy as np
import pytest

from rowsight.core.errors import InputError, UnknownNameError
from rowsight.vision.indices import INDICES, compute_index, index_names, index_spec, index_u8


def px(b: int, g: int, r: int) -> np.ndarray:
    return np.array([[[b, g, r]]], dtype=np.uint8)


@pytest.mark.parametrize(
    ("name", "bgr", "expected"),
    [
        ("exg", (50, 100, 50), 0.5),  # g = .5, r = b = .25
        ("exg", (0, 255, 0), 2.0),
        ("exg", (255, 0, 255), -1.0),
        ("exg", (0, 0, 0), 0.0),  # black: defined as 0
        ("exg", (80, 80, 80), 0.0),  # grey
        ("exg_rgb", (50, 100, 50), 100.0),
        ("exg_rgb", (0, 255, 0), 510.0),
        ("exg_rgb", (255, 0, 255), -510.0),
        ("exgr", (50, 100, 50), 0.65),  # 3·.5 − 2.4·.25 − .25
        ("exgr", (0, 255, 0), 3.0),
        ("exgr", (0, 0, 255), -2.4),
        ("exgr", (0, 0, 0), 0.0),
        ("cive", (0, 0, 0), 18.78745),
        ("cive", (50, 100, 50), 0.441 * 50 - 0.811 * 100 + 0.385 * 50 + 18.78745),
        ("cive", (0, 255, 0), 18.78745 - 0.811 * 255),
        ("ndi", (50, 100, 50), 1 / 3),
        ("ndi", (0, 0, 200), -1.0),
        ("ndi", (9, 0, 0), 0.0),  # G + R = 0
    ],
)
def test_known_pixel_values(name: str, bgr: tuple[int, int, int], expected: float) -> None:
    assert compute_index(name, px(*bgr))[0, 0] == pytest.approx(expected, abs=1e-4)


@pytest.mark.parametrize(
    ("red", "nir", "expected"), [(50, 150, 0.5), (100, 100, 0.0), (0, 0, 0.0), (200, 0, -1.0)]
)
def test_ndvi_known_values(red: int, nir: int, expected: float) -> None:
    v = compute_index("ndvi", px(10, 20, red), np.array([[nir]], dtype=np.uint8))
    assert v[0, 0] == pytest.approx(expected, abs=1e-6)


def test_ndvi_needs_nir_of_the_image_shape() -> None:
    with pytest.raises(InputError, match="NIR"):
        compute_index("ndvi", px(1, 2, 3))
    with pytest.raises(InputError, match="shape"):
        compute_index("ndvi", px(1, 2, 3), np.zeros((2, 2), dtype=np.uint8))


@pytest.mark.parametrize("name", ["exg", "exg_rgb", "exgr", "cive", "ndi", "ndvi"])
def test_values_stay_in_documented_range_and_u8_is_monotone(name: str, rng: np.random.Generator) -> None:
    img = rng.integers(0, 256, (64, 64, 3), dtype=np.uint8)
    nir = rng.integers(0, 256, (64, 64), dtype=np.uint8)
    spec = index_spec(name)
    v = compute_index(name, img, nir)
    assert v.dtype == np.float32 and v.shape == (64, 64)
    assert v.min() >= spec.lo - 1e-4 and v.max() <= spec.hi + 1e-4
    u8 = index_u8(name, img, nir)
    assert u8.dtype == np.uint8 and u8.shape == (64, 64)
    # greenness grows with vegetation-likeness whatever the index polarity (up to rounding)
    green = v if spec.vegetation_high else -v
    order = np.argsort(green.ravel(), kind="stable")
    assert np.all(np.diff(u8.ravel()[order].astype(int)) >= -1)
    np.testing.assert_allclose(u8, np.clip(spec.to_u8(v), 0, 255), atol=1.0)


@pytest.mark.parametrize("name", ["exg", "exg_rgb", "exgr", "cive", "ndi", "ndvi"])
def test_u8_map_ends_and_inverse(name: str) -> None:
    spec = index_spec(name)
    most, least = (spec.hi, spec.lo) if spec.vegetation_high else (spec.lo, spec.hi)
    assert spec.to_u8(most) == pytest.approx(255.0)
    assert spec.to_u8(least) == pytest.approx(0.0)
    assert spec.from_u8(spec.to_u8(0.123)) == pytest.approx(0.123)


def test_registry_lists_and_rejects() -> None:
    assert set(index_names()) == {"exg", "exg_rgb", "exgr", "cive", "ndi", "ndvi"}
    assert INDICES.get("exg") is not None
    with pytest.raises(UnknownNameError, match=r"unknown vegetation index 'exgg'; known: cive, exg"):
        compute_index("exgg", px(1, 2, 3))
    with pytest.raises(UnknownNameError, match="known"):
        index_spec("nope")


@pytest.mark.parametrize("bad", [np.zeros((4, 4), np.uint8), np.zeros((4, 4, 3), np.float32), "img"])
def test_bad_images_are_input_errors(bad: object) -> None:
    with pytest.raises(InputError, match="uint8 BGR"):
        index_u8("exg_rgb", bad)  # type: ignore[arg-type]
    with pytest.raises(InputError, match="uint8 BGR"):
        compute_index("exg", bad)  # type: ignore[arg-type]


def test_inputs_are_not_modified(rng: np.random.Generator) -> None:
    img = rng.integers(0, 256, (8, 8, 3), dtype=np.uint8)
    before = img.copy()
    for name in ("exg", "exg_rgb", "exgr", "cive", "ndi"):
        compute_index(name, img)
        index_u8(name, img)
    np.testing.assert_array_equal(img, before)
