"""Per-plant features: shapes, scale invariance, what they tell apart, and bad input."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from rowsight.core.errors import InputError
from rowsight.vision.plant_features import FEATURE_NAMES, plant_features

COL = {n: i for i, n in enumerate(FEATURE_NAMES)}


def scene(scale: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A soil image with a broad green disc (left) and a thin-leaved green star (right), their mask and boxes."""
    h, w = 120 * scale, 240 * scale
    img = np.full((h, w, 3), (60, 80, 110), np.uint8)
    mask = np.zeros((h, w), np.uint8)
    cv2.circle(mask, (60 * scale, 60 * scale), 30 * scale, 1, -1)
    for a in np.linspace(0, np.pi, 6, endpoint=False):
        d = 32 * scale * np.array([np.cos(a), np.sin(a)])
        c = np.array([180 * scale, 60 * scale])
        p, q = (c - d).astype(int), (c + d).astype(int)
        cv2.line(mask, (int(p[0]), int(p[1])), (int(q[0]), int(q[1])), 1, max(2 * scale, 1))
    img[mask > 0] = (40, 160, 60)
    boxes = np.array([[28, 28, 92, 92], [146, 26, 214, 94]], np.float64) * scale
    return img, mask.astype(bool), boxes


def test_one_row_per_box_in_the_named_columns() -> None:
    img, mask, boxes = scene()
    f = plant_features(img, mask, boxes)
    assert f.values.shape == (2, len(FEATURE_NAMES)) and f.values.dtype == np.float32
    assert f.vegetation_px.tolist() == [int(mask[28:92, 28:92].sum()), int(mask[26:94, 146:214].sum())]
    assert np.isfinite(f.values).all()
    assert len(plant_features(img, mask, np.zeros((0, 4)))) == 0


def test_thin_leaves_are_told_from_a_broad_leaf() -> None:
    img, mask, boxes = scene()
    disc, star = plant_features(img, mask, boxes).values
    assert disc[COL["depth_peak_rel"]] > 2 * star[COL["depth_peak_rel"]]
    assert disc[COL["solidity"]] > 0.9 > star[COL["solidity"]]
    assert disc[COL["compactness"]] > star[COL["compactness"]]
    assert star[COL["perimeter_rel"]] > disc[COL["perimeter_rel"]]


def test_shape_features_do_not_depend_on_the_image_scale() -> None:
    a = plant_features(*scene(2)).values
    b = plant_features(*scene(4)).values
    for name in ("box_fill", "box_aspect", "solidity", "depth_peak_rel", "log_area_rel"):
        np.testing.assert_allclose(a[:, COL[name]], b[:, COL[name]], atol=0.08, err_msg=name)


def test_colour_is_relative_to_the_frames_vegetation() -> None:
    img, mask, boxes = scene()
    img[mask & (np.arange(img.shape[1]) < 120)[None, :]] = (60, 60, 170)  # the disc turns red
    disc, star = plant_features(img, mask, boxes).values
    assert disc[COL["lab_a_rel"]] > 0 > star[COL["lab_a_rel"]]


def test_a_box_without_vegetation_gets_zero_mask_features() -> None:
    img, mask, boxes = scene()
    f = plant_features(img, mask, np.vstack([boxes, [[100, 0, 120, 20]]]))
    empty = f.values[2]
    assert f.vegetation_px[2] == 0 and (empty[1:] == 0).all() and empty[0] < f.values[:2, 0].min()


@pytest.mark.parametrize(("image", "mask"), [
    (np.zeros((10, 10), np.uint8), np.zeros((10, 10), bool)),
    (np.zeros((10, 10, 3), np.float32), np.zeros((10, 10), bool)),
    (np.zeros((10, 10, 3), np.uint8), np.zeros((10, 12), bool)),
])
def test_bad_input_is_one_line(image: np.ndarray, mask: np.ndarray) -> None:
    with pytest.raises(InputError) as exc:
        plant_features(image, mask, [[0, 0, 5, 5]])
    assert "\n" not in str(exc.value)
