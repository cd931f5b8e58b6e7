"""The crop size prior: absolute floor and the frame's own crop size."""

from __future__ import annotations

import numpy as np
import pytest

from rowsight.core.camera import Camera
from rowsight.core.detections import Detections
from rowsight.detect.crop_filter import CROP_CLASS, WEED_CLASS, SizePrior

CAM = Camera.nadir(1.5, 810, 1080, 1280.0)  # 1.17 mm per pixel


def boxes(sizes_px: list[float], y: float = 500.0) -> Detections:
    """Square detections of the given sides, side by side well inside the image."""
    x = 20.0
    out = []
    for s in sizes_px:
        out.append([x, y, x + s, y + s])
        x += s + 10.0
    return Detections(np.array(out))


@pytest.mark.parametrize(
    "sizes_px, crops",
    [
        ([100, 100, 100, 30, 25], [1, 1, 1, 0, 0]),  # weeds well below the crops' size
        ([40, 40, 42, 12], [1, 1, 1, 0]),  # small crops (5 cm) are kept: the rule follows the crop's size
        ([100, 95, 70, 60], [1, 1, 1, 1]),  # an uneven stand: crops down to 0.55 of the typical one
        ([18, 20, 22], [0, 0, 0]),  # under the 3 cm floor nothing is a crop
    ],
)
def test_crops_are_judged_against_the_frames_own_crop_size(sizes_px, crops):
    d = SizePrior(CAM).classify(boxes(sizes_px), (810, 1080))
    assert (d.class_ids == CROP_CLASS).astype(int).tolist() == crops


def test_the_rule_is_scale_free_where_the_camera_is_only_assumed():
    # the same field imaged twice as coarsely: the absolute floor aside, the same plants are crops
    sizes = [90, 85, 95, 30, 28]
    fine = SizePrior(CAM, min_crop_diameter_m=0.0).classify(boxes(sizes), (810, 1080)).class_ids
    coarse = SizePrior(CAM, min_crop_diameter_m=0.0).classify(boxes([s / 2 for s in sizes]), (810, 1080)).class_ids
    assert fine.tolist() == coarse.tolist() == [CROP_CLASS] * 3 + [WEED_CLASS] * 2


def test_relative_rule_off_is_the_absolute_rule():
    d = SizePrior(CAM, min_crop_diameter_m=0.06, relative_min=0.0).classify(boxes([100, 40]), (810, 1080))
    assert d.class_ids.tolist() == [CROP_CLASS, WEED_CLASS]


def test_few_whole_blobs_give_no_reference():
    # two blobs are too few to say what a crop looks like here: only the absolute floor applies
    d = SizePrior(CAM).classify(boxes([100, 35]), (810, 1080))
    assert d.class_ids.tolist() == [CROP_CLASS, CROP_CLASS]


def test_without_a_camera_no_metric_floor_is_guessed():
    # small plants (20 px) in an uncalibrated image: the 3 cm floor in assumed metres would reject them all
    d = SizePrior(None).classify(boxes([20, 21, 19, 8], y=100.0), (640, 480))
    assert d.class_ids.tolist() == [CROP_CLASS, CROP_CLASS, CROP_CLASS, WEED_CLASS]
