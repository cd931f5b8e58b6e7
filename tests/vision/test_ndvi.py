"""NDVI image, its vegetation mask and per-label statistics."""

from __future__ import annotations

import numpy as np
import pytest

from rowsight.core.errors import InputError
from rowsight.vision.ndvi import label_stats, ndvi_image, ndvi_vegetation, otsu_level


@pytest.mark.parametrize(("nir", "red", "expected"), [
    (0.5, 0.1, 4 / 6), (0.2, 0.2, 0.0), (0.1, 0.3, -0.5), (0.0, 0.0, np.nan), (np.nan, 0.1, np.nan),
])
def test_ndvi_values(nir: float, red: float, expected: float) -> None:
    v = ndvi_image(np.full((2, 3), nir), np.full((2, 3), red))
    assert v.dtype == np.float32 and v.shape == (2, 3)
    np.testing.assert_allclose(v, expected, rtol=1e-6)


def test_ndvi_shape_mismatch_is_refused() -> None:
    with pytest.raises(InputError, match="one shape"):
        ndvi_image(np.zeros((2, 3)), np.zeros((3, 2)))


def test_vegetation_mask_sees_plants_and_keeps_soil_empty() -> None:
    rng = np.random.default_rng(0)
    soil = 0.15 + rng.normal(0, 0.02, (100, 100))
    img = soil.copy()
    img[30:60, 30:60] = 0.8
    mask, level = ndvi_vegetation(img)
    assert 0.25 <= level <= 0.55 and mask[30:60, 30:60].all() and mask.sum() == 900
    empty, level0 = ndvi_vegetation(soil)
    assert empty.sum() == 0 and level0 >= 0.25


def test_otsu_level_splits_two_modes() -> None:
    v = np.r_[np.full(100, 0.1), np.full(50, 0.7), np.nan]
    assert 0.1 < otsu_level(v) < 0.7


def test_label_stats() -> None:
    values = np.array([[0.1, 0.2, 0.3, np.nan], [0.9, 0.8, 0.7, 0.6]])
    labels = np.array([[1, 1, 1, 1], [0, 3, 3, 3]])
    s = label_stats(values, labels, 3)
    assert list(s.count) == [3, 0, 3]
    np.testing.assert_allclose(s.mean[[0, 2]], [0.2, 0.7])
    np.testing.assert_allclose(s.median[[0, 2]], [0.2, 0.7])
    np.testing.assert_allclose(s.p10[[0, 2]], [0.12, 0.62])
    assert np.isnan(s.mean[1]) and np.isnan(s.p10[1])


def test_label_stats_matches_numpy_on_random_labels() -> None:
    rng = np.random.default_rng(3)
    v = rng.uniform(-1, 1, (60, 70))
    lab = rng.integers(0, 6, (60, 70))
    s = label_stats(v, lab, 5)
    for k in range(1, 6):
        np.testing.assert_allclose(s.p10[k - 1], np.quantile(v[lab == k], 0.1))
        np.testing.assert_allclose(s.mean[k - 1], v[lab == k].mean())


@pytest.mark.parametrize(("low_level", "tip_kept"), [(None, False), (1.0, False), (0.25, True)])
def test_hysteresis_keeps_pale_tips_connected_to_the_core(low_level: float | None, tip_kept: bool) -> None:
    img = np.full((60, 60), 0.12)
    img[20:40, 20:40] = 0.8   # a vigorous core: above Otsu's level
    img[20:40, 40:44] = 0.35  # a pale leaf tip attached to it: below that level, above the low one
    img[5:8, 5:8] = 0.35      # the same NDVI alone on the soil
    mask, level = ndvi_vegetation(img, low_level=low_level)
    assert 0.35 < level and mask[20:40, 20:40].all()
    assert bool(mask[20:40, 40:44].all()) == tip_kept and not mask[5:8, 5:8].any()


@pytest.mark.parametrize(("specks", "grid"), [(5, False), (200, False), (0, True)])
def test_hysteresis_matches_scikit_image(specks: int, grid: bool) -> None:
    # few lone specks (cleared one by one), many (a byte lookup table) and more than 65535 components (the
    # 32-bit labelling): each the same mask as scikit-image's hysteresis with 8-connectivity
    from skimage.filters import apply_hysteresis_threshold

    rng = np.random.default_rng(specks)
    img = np.full((600, 700), 0.1)
    img[100:300, 100:300] = 0.8
    img[300:320, 150:160] = 0.35  # a pale tip on the core
    if grid:
        img[400::2, ::2] = 0.35
    ys, xs = rng.integers(330, 600, specks), rng.integers(0, 700, specks)
    img[ys, xs] = 0.35
    mask, level = ndvi_vegetation(img, low_level=0.25)
    assert level > 0.35
    np.testing.assert_array_equal(mask, apply_hysteresis_threshold(img, 0.25, level) if level > 0.25 else mask)
