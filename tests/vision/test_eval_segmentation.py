"""Segmentation metrics, plant matching and the CWFID reader (on made-up files)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from rowsight.core.errors import InputError
from rowsight.eval.segmentation import (
    PlantMetrics,
    mask_counts,
    mask_iou,
    match_plants,
    polygon_boxes,
    read_cwfid,
    read_cwfid_annotation,
    vegetation_boxes,
)


@pytest.mark.parametrize(
    ("a", "b", "iou"),
    [
        ([[1, 1, 0, 0]], [[1, 1, 0, 0]], 1.0),
        ([[1, 1, 0, 0]], [[0, 1, 1, 0]], 1 / 3),
        ([[1, 0, 0, 0]], [[0, 0, 0, 1]], 0.0),
        ([[0, 0, 0, 0]], [[0, 0, 0, 0]], 1.0),
    ],
)
def test_mask_iou(a, b, iou: float) -> None:
    assert mask_iou(np.array(a, bool), np.array(b, bool)) == pytest.approx(iou)


def test_mask_counts_and_shape_check() -> None:
    c = mask_counts(np.array([[1, 1, 0, 0]], bool), np.array([[0, 1, 1, 0]], bool))
    assert (c.tp, c.fp, c.fn, c.tn) == (1, 1, 1, 1)
    assert c.iou == pytest.approx(1 / 3) and c.precision == 0.5 and c.recall == 0.5
    with pytest.raises(InputError):
        mask_iou(np.zeros((2, 2)), np.zeros((2, 3)))


def test_match_plants_hungarian_one_to_one() -> None:
    gt = [[0, 0, 10, 10], [20, 0, 30, 10], [100, 100, 110, 110]]
    det = [[0, 0, 10, 10], [1, 0, 11, 10], [20, 0, 31, 10], [200, 200, 210, 210]]
    m, rows, cols = match_plants(det, gt)
    assert (m.tp, m.fp, m.fn) == (2, 2, 1)
    assert sorted(zip(rows.tolist(), cols.tolist(), strict=True)) == [(0, 0), (2, 1)]
    assert m.precision == 0.5 and m.recall == pytest.approx(2 / 3)
    assert 0.9 < m.mean_iou <= 1.0


def test_match_plants_threshold_and_empty() -> None:
    half = [[0, 0, 10, 10]], [[5, 0, 15, 10]]  # IoU 1/3
    assert match_plants(*half, iou_threshold=0.5)[0].tp == 0
    assert match_plants(*half, iou_threshold=0.3)[0].tp == 1
    m = match_plants(np.zeros((0, 4)), np.zeros((0, 4)))[0]
    assert (m.tp, m.fp, m.fn, m.precision, m.recall) == (0, 0, 0, 1.0, 1.0)
    with pytest.raises(InputError):
        match_plants([], [], iou_threshold=0.0)


def test_plant_metrics_pool() -> None:
    a = PlantMetrics.from_counts(2, 1, 0, [0.8, 0.6], 0.5)
    b = PlantMetrics.from_counts(1, 0, 2, [0.9], 0.5)
    p = a + b
    assert (p.tp, p.fp, p.fn) == (3, 1, 2)
    assert p.mean_iou == pytest.approx((0.8 + 0.6 + 0.9) / 3)
    assert p.f1 == pytest.approx(2 * 0.75 * 0.6 / 1.35)


def test_polygon_and_vegetation_boxes() -> None:
    poly = np.array([[2.0, 2.0], [12.0, 2.0], [12.0, 8.0], [2.0, 8.0]])
    assert polygon_boxes([poly], 10, 20).tolist() == [[2.0, 2.0, 10.0, 9.0]]  # clipped to the width
    veg = np.zeros((20, 20), bool)
    veg[4:6, 5:9] = True
    veg[15, 15] = True  # outside the polygon
    assert vegetation_boxes([poly], veg).tolist() == [[5.0, 4.0, 9.0, 6.0]]
    empty = np.zeros((20, 20), bool)
    assert vegetation_boxes([poly], empty).tolist() == [[2.0, 2.0, 13.0, 9.0]]  # falls back to the polygon


def write_fake_cwfid(root: Path) -> None:
    for sub in ("images", "masks", "annotations"):
        (root / sub).mkdir(parents=True)
    img = np.zeros((20, 30, 3), np.uint8)
    mask = np.full((20, 30), 255, np.uint8)
    mask[5:10, 5:10] = 0
    for name in ("001", "004"):
        cv2.imwrite(str(root / "images" / f"{name}_image.png"), img)
        cv2.imwrite(str(root / "masks" / f"{name}_mask.png"), mask)
    (root / "annotations" / "001_annotation.yaml").write_text(
        "filename: 001_image.png\nannotation:\n"
        "- type: crop\n  points:\n    x: [4.0, 10.0, 10.0, 4.0]\n    y: [4.0, 4.0, 10.0, 10.0]\n"
        "- type: weed\n  points:\n    x: [20.0, 25.0, 22.0]\n    y: [2.0, 2.0, 8.0]\n"
    )


def test_read_cwfid(tmp_path: Path) -> None:
    write_fake_cwfid(tmp_path)
    samples = list(read_cwfid(tmp_path))
    assert [s.name for s in samples] == ["001", "004"]
    s = samples[0]
    assert s.vegetation.sum() == 25 and s.vegetation[7, 7]  # 0 = vegetation
    assert s.kinds == ("crop", "weed") and s.polygons[1].shape == (3, 2)
    assert s.image().shape == (20, 30, 3)
    np.testing.assert_array_equal(s.plant_boxes()[0], [5, 5, 10, 10])
    np.testing.assert_array_equal(s.plant_boxes(tight=False)[0], [4, 4, 11, 11])
    assert samples[1].polygons == ()


def test_read_cwfid_errors(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no images"):
        list(read_cwfid(tmp_path))
    bad = tmp_path / "bad.yaml"
    bad.write_text("annotation:\n- type: crop\n  points:\n    x: [1.0, 2.0]\n    y: [1.0]\n")
    with pytest.raises(InputError, match="as many x as y"):
        read_cwfid_annotation(bad)
    bad.write_text("annotation:\n- type: crop\n")
    with pytest.raises(InputError, match="points"):
        read_cwfid_annotation(bad)
