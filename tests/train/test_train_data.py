"""Training data, augmentation and target assignment (no PyTorch needed)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from rowsight.core.errors import InputError
from rowsight.train.augment import AugmentConfig, augment, prescale
from rowsight.train.data import CARROT, CLASS_NAMES, WEED, Sample, fold_of, label_instances
from rowsight.train.fit import SIZE_BANDS, assign, level_shapes
from rowsight.train.model import STRIDES


def make_sample(boxes: list[tuple[int, int, int, int]], size: tuple[int, int] = (200, 300),
                source: str = "sim") -> Sample:
    """A brown image with one green rectangle per box (class lettuce)."""
    h, w = size
    img = np.full((h, w, 3), (40, 70, 110), np.uint8)
    for x0, y0, x1, y1 in boxes:
        img[y0:y1, x0:x1] = (40, 200, 60)
    xyxy = np.array(boxes, np.float64).reshape(-1, 4)
    return Sample(img, xyxy, np.full(len(boxes), CLASS_NAMES.index("lettuce"), np.int64), source, "t")


def test_class_names_have_weed_and_carrot() -> None:
    assert CLASS_NAMES[WEED] == "weed" and CLASS_NAMES[CARROT] == "carrot"
    assert len(set(CLASS_NAMES)) == len(CLASS_NAMES)


def test_sample_rejects_mismatched_boxes() -> None:
    with pytest.raises(InputError):
        Sample(np.zeros((4, 4, 3), np.uint8), np.zeros((2, 4)), np.zeros(1, np.int64), "sim", "x")


@pytest.mark.parametrize(
    ("pixels", "join", "expected"),
    [
        # two weed blobs 2 px apart join with a 5 px closing, stay apart with 1 px
        ([(1, 10, 10, 20, 20), (1, 22, 10, 32, 20)], 5, [(WEED, (10, 10, 32, 20))]),
        ([(1, 10, 10, 20, 20), (1, 22, 10, 32, 20)], 1, [(WEED, (10, 10, 20, 20)), (WEED, (22, 10, 32, 20))]),
        # a carrot and a weed touching are two plants of two classes
        ([(2, 40, 40, 60, 60), (1, 60, 40, 70, 60)], 5, [(WEED, (60, 40, 70, 60)), (CARROT, (40, 40, 60, 60))]),
    ],
)
def test_label_instances(pixels: list[tuple[int, int, int, int, int]], join: int,
                         expected: list[tuple[int, tuple[int, int, int, int]]]) -> None:
    lab = np.zeros((100, 100), np.uint8)
    for v, x0, y0, x1, y1 in pixels:
        lab[y0:y1, x0:x1] = v
    boxes, cls = label_instances(lab, join, min_area_px=10)
    got = sorted((int(c), tuple(int(v) for v in b)) for b, c in zip(boxes, cls, strict=True))
    assert got == sorted(expected)


def test_label_instances_drops_specks() -> None:
    lab = np.zeros((50, 50), np.uint8)
    lab[5:7, 5:7] = 1
    boxes, cls = label_instances(lab, 3, min_area_px=10)
    assert boxes.shape == (0, 4) and cls.shape == (0,)


@pytest.mark.parametrize(("i", "k", "fold"), [(0, 2, 0), (1, 2, 1), (5, 3, 2), (6, 3, 0)])
def test_fold_of(i: int, k: int, fold: int) -> None:
    assert fold_of(i, k) == fold


def test_prescale_scales_boxes_and_labels() -> None:
    s = make_sample([(100, 50, 200, 150)], size=(400, 600))
    s = Sample(s.image_bgr, s.xyxy, s.class_ids, "skopje", "t", np.ones((400, 600), np.uint8))
    p = prescale(s, 300)
    assert p.image_bgr.shape == (200, 300, 3) and p.labels is not None and p.labels.shape == (200, 300)
    np.testing.assert_allclose(p.xyxy, [[50, 25, 100, 75]])
    assert prescale(s, 1000) is s


@pytest.mark.parametrize("seed", range(8))
def test_augment_boxes_follow_the_plants(seed: int) -> None:
    """Whatever the flips, turns, zoom and crop, every kept box holds green pixels up to its edges."""
    s = make_sample([(20, 30, 80, 90), (150, 100, 260, 180)])
    cfg = AugmentConfig(crop_px=128, input_px=256, red_leaf_p=0.0, film_p=0.0, blur_p=0.0, noise_p=0.0,
                        hue_deg=0.0, saturation=(1.0, 1.0), value=(1.0, 1.0))
    img, boxes, cls = augment(s, cfg, np.random.default_rng(seed))
    assert img.shape == (128, 128, 3) and len(boxes) == len(cls)
    green = (img[..., 1] > 150) & (img[..., 2] < 100)
    for x0, y0, x1, y1 in np.round(boxes).astype(int):
        inner = green[y0 + 1:y1 - 1, x0 + 1:x1 - 1]
        assert inner.size and inner.mean() > 0.9
    # green left without a box belongs to plants the crop cut (dropped when under a third is left)
    covered = np.zeros_like(green)
    for x0, y0, x1, y1 in np.round(boxes).astype(int):
        covered[y0 - 1:y1 + 1, x0 - 1:x1 + 1] = True
    n, lab = cv2.connectedComponents((green & ~covered).astype(np.uint8))
    for j in range(1, n):
        ys, xs = np.nonzero(lab == j)
        assert ys.min() == 0 or xs.min() == 0 or ys.max() == 127 or xs.max() == 127


def test_red_leaf_recolour_keeps_boxes_and_reddens_crops() -> None:
    s = make_sample([(20, 30, 80, 90)])
    cfg = AugmentConfig(crop_px=320, input_px=300, zoom=(1.0, 1.0), red_leaf_p=1.0, film_p=0.0, blur_p=0.0,
                        noise_p=0.0, hue_deg=0.0, saturation=(1.0, 1.0), value=(1.0, 1.0))
    img, boxes, _ = augment(s, cfg, np.random.default_rng(3))
    x0, y0, x1, y1 = np.round(boxes[0]).astype(int)
    leaf = img[y0 + 2:y1 - 2, x0 + 2:x1 - 2].reshape(-1, 3).astype(int)
    assert (leaf[:, 2] > leaf[:, 1]).mean() > 0.9  # R > G: red leaves


def test_assign_marks_centre_cells_of_each_plant() -> None:
    side = 128
    boxes = np.array([[10.0, 10.0, 40.0, 40.0], [60.0, 20.0, 124.0, 120.0]])
    cls = np.array([1, 5])
    ct, bt, pos = assign(boxes, cls, side, len(CLASS_NAMES), 2.5)
    n = sum(h * w for h, w in level_shapes(side))
    assert ct.shape == (n, len(CLASS_NAMES)) and bt.shape == (n, 4) and pos.shape == (n,)
    # the small plant (30 px) is on stride 8 only; its centre cell (25 // 8 = 3, 3) is positive
    h3, w3 = level_shapes(side)[0]
    assert pos[3 * w3 + 3] and ct[3 * w3 + 3, 1] == 1.0
    np.testing.assert_allclose(bt[3 * w3 + 3], boxes[0])
    # the large plant (100 px) is on strides 16 and 32 (bands overlap), never on stride 8
    assert SIZE_BANDS[0][1] <= 100 < SIZE_BANDS[1][1]
    assert not (ct[: h3 * w3, 5] > 0).any() and (ct[h3 * w3:, 5] > 0).any()
    # positives have exactly one class; negatives none
    assert (ct[pos].sum(axis=1) == 1).all() and (ct[~pos].sum(axis=1) == 0).all()
    assert len(STRIDES) == len(level_shapes(side))


def test_assign_smaller_plant_wins_a_shared_cell() -> None:
    boxes = np.array([[0.0, 0.0, 60.0, 60.0], [20.0, 20.0, 40.0, 40.0]])
    ct, _bt, pos = assign(boxes, np.array([0, 5]), 64, len(CLASS_NAMES), 2.5)
    w3 = level_shapes(64)[0][1]
    centre = 3 * w3 + 3  # cell (3, 3) at stride 8: centre (28, 28), inside both
    assert pos[centre] and ct[centre, 5] == 1.0 and ct[centre, 0] == 0.0


def test_choose_thresholds_picks_the_best_f1_on_the_given_images(tmp_path) -> None:  # type: ignore[no-untyped-def]
    pytest.importorskip("onnxruntime")
    pytest.importorskip("onnx")
    from rowsight.train.command import CONF_GRID, NMS_GRID, choose_thresholds
    from tests.detect.onnx_builders import v8_model

    # a 64×64 model with one box at 0.9 and a false one at 0.42: on a 64×64 image with that one plant, the best
    # score threshold drops the false box (any threshold ≥ 0.42)
    m = v8_model(tmp_path / "m.onnx", [[32, 32, 32, 16], [8, 8, 8, 8]], [[0.9, 0.0], [0.42, 0.0]], names=["a", "b"])
    s = Sample(np.zeros((64, 64, 3), np.uint8), np.array([[16.0, 24.0, 48.0, 40.0]]), np.zeros(1, np.int64), "cwfid",
               "x")
    rec, f1 = choose_thresholds(m, [s])
    assert f1 == 1.0 and rec["agnostic_nms"] is True
    assert rec["conf_threshold"] in CONF_GRID and rec["conf_threshold"] >= 0.42 and rec["iou_threshold"] in NMS_GRID
