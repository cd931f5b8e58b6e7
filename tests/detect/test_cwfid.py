"""Data-backed: the default detector on the 40 CWFID images in ../shared/data (skipped when absent)."""

from __future__ import annotations

import numpy as np
import pytest

from rowsight.detect.vegetation import VegetationDetector
from rowsight.eval.segmentation import mask_iou, read_cwfid
from rowsight.vision.indices import index_u8
from rowsight.vision.threshold import apply_level, otsu_threshold
from tests.conftest import shared_data

pytestmark = [pytest.mark.data, pytest.mark.slow]


def test_default_vegetation_iou_on_cwfid() -> None:
    samples = list(read_cwfid(shared_data("cwfid")))
    assert len(samples) == 40
    det = VegetationDetector()
    ours, naive = [], []
    for s in samples:
        img = s.image()
        ours.append(mask_iou(det.segment(img), s.vegetation))
        g = index_u8("exg_rgb", img)
        naive.append(mask_iou(apply_level(g, otsu_threshold(g)), s.vegetation))
    assert np.mean(ours) >= 0.90
    assert min(ours) >= 0.85
    assert np.mean(ours) > np.mean(naive) + 0.03  # clearly better than ExG + Otsu (≈ 0.87)
