"""Decoding raw YOLO outputs (pure NumPy): layout detection from shapes, scores, class-wise NMS, masks."""

from __future__ import annotations

import numpy as np
import pytest

from rowsight.core.errors import InputError
from rowsight.detect.onnx.layouts import check_outputs, decode, detect_layout, instance_masks, nms
from tests.detect.onnx_builders import rows, v5_output, v8_output


@pytest.mark.parametrize(
    ("shapes", "nc", "kind", "classes", "nm"),
    [
        ([(1, 84, 8400)], 80, "v8", 80, 0),
        ([(1, 84, 8400)], None, "v8", 80, 0),
        ([(1, 25200, 85)], 80, "v5", 80, 0),
        ([(1, 25200, 85)], None, "v5", 80, 0),
        ([(1, 116, 8400), (1, 32, 160, 160)], 80, "v8", 80, 32),
        ([(1, 116, 8400), (1, 32, 160, 160)], None, "v8", 80, 32),  # nm from the prototypes
        ([(1, 32, 160, 160), (1, 116, 8400)], None, "v8", 80, 32),  # outputs in either order
        ([(1, 25200, 117), (1, 32, 160, 160)], None, "v5", 80, 32),
        ([(1, 6, 12)], 2, "v8", 2, 0),
        ([(1, 12, 7)], 2, "v5", 2, 0),
        ([(1, 5, 7)], 2, "v5", 2, 0),  # fewer anchors than channels: the class count decides
        ([(1, 6, 5)], 2, "v8", 2, 0),
        ([(1, 6, 7)], 2, "v8", 2, 0),  # both fit: the shorter axis is the channel axis
    ],
)
def test_layout_from_shapes(shapes, nc, kind, classes, nm) -> None:
    names = [f"out{i}" for i in range(len(shapes))]
    lay = detect_layout(shapes, names, nc, "m.onnx")
    assert (lay.kind, lay.nc, lay.nm) == (kind, classes, nm)
    assert len(shapes[lay.pred_index]) == 3
    assert (lay.proto_index is None) == (nm == 0)


@pytest.mark.parametrize(
    ("shapes", "nc", "fragment"),
    [
        ([(1, 3, 2)], None, "output 'out0' of shape (1, 3, 2)"),  # too few channels for one class
        ([(1, 4, 8400)], None, "at least one class"),
        ([(1, 6, 6)], None, "much shorter"),  # square: channels-first or last?
        ([(1, 84, 8400)], 3, "3 class scores"),  # names count does not fit
        ([(1, 116, 8400), (1, 16, 160, 160)], 80, "80 class scores+16 mask coefficients"),  # proto count
        ([(84, 8400)], None, "YOLO output"),  # wrong rank
        ([(1, 84, 8400), (1, 84, 8400)], None, "YOLO output"),  # two prediction outputs
        ([(1, 84, 8400), (1, 32, 160, 160), (1, 32, 80, 80)], None, "YOLO output"),
        ([(2, 84, 8400)], None, "batch of 1"),
        ([], None, "no outputs"),
    ],
)
def test_unknown_layouts_are_refused(shapes, nc, fragment) -> None:
    with pytest.raises(InputError) as exc:
        detect_layout(shapes, [f"out{i}" for i in range(len(shapes))], nc, "m.onnx")
    msg = str(exc.value)
    assert msg.startswith("m.onnx: expected") and "\n" not in msg and fragment in msg, msg


def _layout(outputs, nc):
    return detect_layout([o.shape for o in outputs], [f"o{i}" for i in range(len(outputs))], nc)


def test_v8_decoding() -> None:
    pred = rows([[32, 32, 32, 16], [10, 12, 4, 8], [40, 40, 10, 10]], [[0.9, 0.1], [0.2, 0.3], [0.1, 0.2]])
    outs = [v8_output(pred)]
    c = decode(outs, _layout(outs, 2), conf_threshold=0.25)
    np.testing.assert_allclose(c.xyxy, [[16, 24, 48, 40], [8, 8, 12, 16]])
    np.testing.assert_allclose(c.scores, [0.9, 0.3], rtol=1e-6)
    assert c.class_ids.tolist() == [0, 1] and c.coefs.shape == (2, 0)


def test_v5_scores_are_objectness_times_class() -> None:
    pred = rows([[32, 32, 32, 16], [10, 12, 4, 8], [40, 40, 10, 10]], [[0.9, 0.1], [0.5, 0.8], [1.0, 0.0]],
                objectness=[0.5, 1.0, 0.2])
    outs = [v5_output(pred)]
    c = decode(outs, _layout(outs, 2), conf_threshold=0.25)
    # 0.5 × 0.9 = 0.45 (class 0), 1.0 × 0.8 = 0.8 (class 1), 0.2 × 1.0 = 0.2 (below the threshold)
    np.testing.assert_allclose(c.scores, [0.8, 0.45], rtol=1e-6)
    assert c.class_ids.tolist() == [1, 0]
    np.testing.assert_allclose(c.xyxy, [[8, 8, 12, 16], [16, 24, 48, 40]])


def test_bad_rows_are_dropped() -> None:
    pred = rows([[10, 10, 4, 4], [10, 10, 0, 4], [np.nan, 10, 4, 4], [10, 10, 4, 4]], [[0.9], [0.9], [0.9], [np.inf]])
    outs = [v8_output(pred)]
    c = decode(outs, _layout(outs, 1), conf_threshold=0.25)
    assert len(c) == 1 and c.scores[0] == pytest.approx(0.9)


@pytest.mark.parametrize(
    ("boxes", "scores", "classes", "kept"),
    [
        # same class, IoU 0.6 > 0.45: the lower one goes
        ([[0, 0, 10, 10], [0, 2, 10, 12]], [0.9, 0.8], [0, 0], [0]),
        # different classes never suppress each other
        ([[0, 0, 10, 10], [0, 2, 10, 12]], [0.9, 0.8], [0, 1], [0, 1]),
        # same class, IoU 1/3 <= 0.45: both kept
        ([[0, 0, 10, 10], [0, 5, 10, 15]], [0.8, 0.9], [0, 0], [1, 0]),
        # a chain: 1 is suppressed by 0; 2 overlaps only 1 (IoU 0.67) and 0 by 0.43, so it stays
        ([[0, 0, 10, 10], [0, 2, 10, 12], [0, 4, 10, 14]], [0.9, 0.8, 0.7], [0, 0, 0], [0, 2]),
        # equal scores: the earlier box stays
        ([[0, 0, 10, 10], [0, 0, 10, 10]], [0.5, 0.5], [0, 0], [0]),
    ],
)
def test_classwise_nms(boxes, scores, classes, kept) -> None:
    keep = nms(np.array(boxes, float), np.array(scores), np.array(classes), iou_threshold=0.45, max_detections=300)
    assert keep.tolist() == kept


def test_nms_keeps_at_most_max_detections() -> None:
    boxes = np.array([[i * 20.0, 0, i * 20.0 + 10, 10] for i in range(10)])
    keep = nms(boxes, np.linspace(1, 0.1, 10), np.zeros(10, np.int64), 0.45, 3)
    assert keep.tolist() == [0, 1, 2]


def test_instance_masks_are_cropped_to_the_box() -> None:
    protos = np.full((1, 2, 16, 16), -10.0, np.float32)
    protos[0, 0, :, :8] = 10.0  # channel 0: the left half of the image
    protos[0, 1] = 10.0  # channel 1: everywhere
    boxes = np.array([[8.0, 20.0, 40.0, 36.0], [8.0, 20.0, 40.0, 36.0]])
    m = instance_masks(np.array([[1.0, 0.0], [0.0, 1.0]], np.float32), protos, boxes, (64, 64))
    assert m.shape == (2, 64, 64)
    left = np.zeros((64, 64), bool)
    left[20:36, 8:32] = True  # the 4x upsampled step lands at column 32
    whole = np.zeros((64, 64), bool)
    whole[20:36, 8:40] = True
    np.testing.assert_array_equal(m[0], left)
    np.testing.assert_array_equal(m[1], whole)


def test_outputs_that_do_not_match_the_layout_are_refused() -> None:
    outs = [v8_output(rows([[1, 1, 1, 1]], [[0.5, 0.5]]))]
    lay = _layout(outs, 2)
    check_outputs(outs, lay, "m.onnx")
    with pytest.raises(InputError, match=r"m\.onnx: expected outputs of the model's layout"):
        check_outputs([np.zeros((1, 7, 12), np.float32)], lay, "m.onnx")
