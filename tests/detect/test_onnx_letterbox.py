"""Letterboxing as the YOLO exporters do it (scale, ultralytics' padding split, grey 114, RGB CHW / 255) and its
inverse for boxes and masks."""

from __future__ import annotations

import numpy as np
import pytest

from rowsight.detect.onnx.letterbox import (
    PAD_VALUE,
    box_masks,
    boxes_to_image,
    letterbox_geometry,
    letterbox_image,
    masks_to_image,
)


@pytest.mark.parametrize(
    ("image_hw", "input_hw", "scale", "resized", "pads"),
    [
        # (h, w) → r = min(H_in/h, W_in/w), (round(h r), round(w r)), (top, bottom, left, right)
        ((50, 100), (64, 64), 0.64, (32, 64), (16, 16, 0, 0)),
        ((45, 100), (64, 64), 0.64, (29, 64), (17, 18, 0, 0)),  # odd padding 35: the extra pixel after
        ((100, 45), (64, 64), 0.64, (64, 29), (0, 0, 17, 18)),
        ((64, 64), (64, 64), 1.0, (64, 64), (0, 0, 0, 0)),
        ((30, 40), (64, 64), 1.6, (48, 64), (8, 8, 0, 0)),  # upscaled, as the exporters' predictors do
        ((480, 640), (640, 640), 1.0, (480, 640), (80, 80, 0, 0)),
        ((1080, 1920), (640, 640), 1 / 3, (360, 640), (140, 140, 0, 0)),
        ((1080, 810), (640, 640), 640 / 1080, (640, 480), (0, 0, 80, 80)),
        ((50, 100), (48, 64), 0.64, (32, 64), (8, 8, 0, 0)),  # a non-square input
    ],
)
def test_geometry(image_hw, input_hw, scale, resized, pads) -> None:
    lb = letterbox_geometry(image_hw, input_hw)
    assert lb.scale == pytest.approx(scale)
    assert lb.resized_hw == resized
    assert (lb.top, lb.bottom, lb.left, lb.right) == pads
    assert lb.top + lb.bottom + resized[0] == input_hw[0] and lb.left + lb.right + resized[1] == input_hw[1]


def test_tensor_is_rgb_chw_over_255_with_grey_padding() -> None:
    image = np.empty((45, 100, 3), np.uint8)
    image[:] = (10, 20, 30)  # BGR
    before = image.copy()
    blob, lb = letterbox_image(image, (64, 64))
    np.testing.assert_array_equal(image, before)  # the image is not modified
    assert blob.shape == (1, 3, 64, 64) and blob.dtype == np.float32 and blob.flags.c_contiguous
    inner = blob[0, :, lb.top:lb.top + 29, :]
    for channel, value in enumerate((30, 20, 10)):  # R, G, B
        np.testing.assert_array_equal(inner[channel], np.float32(value) / np.float32(255))
    pad = np.concatenate([blob[0, :, :17], blob[0, :, 46:]], axis=1)
    assert pad.shape[1] == 17 + 18
    np.testing.assert_array_equal(pad, np.float32(PAD_VALUE) / np.float32(255))


def test_half_precision_input() -> None:
    blob, _ = letterbox_image(np.zeros((50, 100, 3), np.uint8), (64, 64), np.float16)
    assert blob.dtype == np.float16


@pytest.mark.parametrize("image_hw", [(50, 100), (45, 100), (100, 45), (1080, 810)])
def test_boxes_map_back_to_the_image(image_hw) -> None:
    lb = letterbox_geometry(image_hw, (64, 64))
    h, w = image_hw
    boxes = np.array([[0.1 * w, 0.2 * h, 0.5 * w, 0.9 * h], [0.0, 0.0, w, h]])
    sy, sx = lb.resized_hw[0] / h, lb.resized_hw[1] / w
    forward = boxes * [sx, sy, sx, sy] + [lb.left, lb.top, lb.left, lb.top]
    np.testing.assert_allclose(boxes_to_image(forward, lb), boxes, atol=1e-9)


def test_boxes_are_clipped_to_the_image() -> None:
    lb = letterbox_geometry((50, 100), (64, 64))  # padding rows 0..15 and 48..63
    got = boxes_to_image(np.array([[-10.0, 0.0, 70.0, 20.0], [10.0, 2.0, 20.0, 12.0]]), lb)
    np.testing.assert_allclose(got, [[0.0, 0.0, 100.0, 6.25], [15.625, 0.0, 31.25, 0.0]])


def test_masks_map_back_exactly_at_twice_the_size() -> None:
    lb = letterbox_geometry((64, 128), (64, 64))  # r = 0.5, 16 padding rows above and below
    m = np.zeros((1, 64, 64), bool)
    m[0, 20:36, 8:40] = True  # rows 20..35 of the input = rows 4..19 of the image part
    out = masks_to_image(m, lb)
    expected = np.zeros((64, 128), bool)
    expected[8:40, 16:80] = True
    np.testing.assert_array_equal(out[0], expected)


def test_box_masks_use_the_exporters_pixel_rule() -> None:
    m = box_masks(np.array([[1.5, 0.0, 4.0, 2.0]]), (3, 6))
    # column c with 1.5 <= c < 4, row r with 0 <= r < 2
    np.testing.assert_array_equal(m[0].astype(int), [[0, 0, 1, 1, 0, 0], [0, 0, 1, 1, 0, 0], [0] * 6])
