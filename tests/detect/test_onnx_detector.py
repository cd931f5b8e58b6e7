"""The ``onnx`` detector end to end on tiny constant-output ONNX models run by ONNX Runtime.

The test image is 100 × 50 (w × h), fitted into the 64 × 64 input at r = 0.64 with 16 rows of padding above
and below: an input box ``[x1, y1, x2, y2]`` is the image box ``[x1 / 0.64, (y1 - 16) / 0.64, ...]``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from rowsight.core.errors import InputError
from rowsight.core.frame import Frame
from rowsight.detect.base import DETECTORS, class_names, create_detector
from rowsight.detect.onnx import CROP_WEED_NAMES, OnnxDetector
from rowsight.detect.onnx import detector as detector_module
from tests.detect.onnx_builders import (
    constant_model,
    names_meta,
    rows,
    v5_model,
    v5_output,
    v8_model,
    v8_output,
)

NAMES = ["carrot", "weed", "lettuce"]
#: Input boxes (cx, cy, w, h) and the image boxes they must give (hand-computed, see the module docstring).
BOX_A, IMAGE_A = [32, 32, 32, 16], [25.0, 12.5, 75.0, 37.5]  # input [16, 24, 48, 40]
BOX_B, IMAGE_B = [12, 28, 8, 8], [12.5, 12.5, 25.0, 25.0]  # input [8, 24, 16, 32]
BOX_C, IMAGE_C = [56, 44, 16, 8], [75.0, 37.5, 100.0, 50.0]  # input [48, 40, 64, 48]


def frame(h: int = 50, w: int = 100) -> Frame:
    rng = np.random.default_rng(0)
    return Frame(rng.integers(0, 255, (h, w, 3), dtype=np.uint8), 0, 0.0)


def test_registered_with_a_config_and_lazy_onnxruntime() -> None:
    import subprocess
    import sys

    assert "onnx" in DETECTORS.names() and DETECTORS.config_class("onnx") is not None
    code = "import sys, rowsight.detect.base as b; b.load_builtin_detectors(); print('onnxruntime' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True).stdout.strip() == "False"


def test_v8_boxes_in_original_image_coordinates(tmp_path: Path) -> None:
    m = v8_model(tmp_path / "m.onnx", [BOX_A, BOX_B, BOX_C], [[0.9, 0.0, 0.1], [0.1, 0.6, 0.0], [0.0, 0.0, 0.4]],
                 names=NAMES)
    d = OnnxDetector(m).detect(frame())
    np.testing.assert_allclose(d.xyxy, [IMAGE_A, IMAGE_B, IMAGE_C])
    np.testing.assert_allclose(d.scores, [0.9, 0.6, 0.4], rtol=1e-6)
    assert d.class_ids.tolist() == [0, 1, 2] and d.data["model_class"].tolist() == [0, 1, 2]
    np.testing.assert_allclose(d.areas, [50 * 25, 12.5 * 12.5, 25 * 12.5])
    assert d.masks is None


def test_v5_boxes_and_objectness(tmp_path: Path) -> None:
    m = v5_model(tmp_path / "m.onnx", [BOX_A, BOX_B, BOX_C], [0.5, 1.0, 0.2], [[0.9, 0.0, 0.1], [0.1, 0.6, 0.0],
                                                                              [0.0, 0.0, 1.0]], names=NAMES)
    d = OnnxDetector(m).detect(frame())
    # scores: 0.5 × 0.9, 1.0 × 0.6; C: 0.2 × 1.0 is under the 0.25 threshold
    np.testing.assert_allclose(d.xyxy, [IMAGE_B, IMAGE_A])
    np.testing.assert_allclose(d.scores, [0.6, 0.45], rtol=1e-6)
    assert d.class_ids.tolist() == [1, 0]


def test_classwise_nms_end_to_end(tmp_path: Path) -> None:
    shifted = [33, 32, 32, 16]  # IoU with BOX_A ≈ 0.94
    m = v8_model(tmp_path / "m.onnx", [BOX_A, shifted, shifted], [[0.9, 0, 0], [0.8, 0, 0], [0, 0.7, 0]], names=NAMES)
    d = OnnxDetector(m).detect(frame())
    assert d.class_ids.tolist() == [0, 1]  # the carrot at 0.8 is suppressed, the weed on it is not
    np.testing.assert_allclose(d.scores, [0.9, 0.7], rtol=1e-6)
    assert len(OnnxDetector(m, iou_threshold=1.0).detect(frame())) == 3
    assert len(OnnxDetector(m, max_detections=1).detect(frame())) == 1
    assert len(OnnxDetector(m, conf_threshold=0.85).detect(frame())) == 1


def test_boxes_in_the_padding_are_dropped(tmp_path: Path) -> None:
    m = v8_model(tmp_path / "m.onnx", [[32, 6, 20, 8], BOX_A], [[0.9, 0, 0], [0.8, 0, 0]], names=NAMES)  # rows 2..10
    d = OnnxDetector(m).detect(frame())
    np.testing.assert_allclose(d.xyxy, [IMAGE_A])


@pytest.mark.parametrize(
    "metadata",
    [
        {"names": "{0: 'carrot', 1: 'weed', 2: 'lettuce'}"},  # ultralytics: a Python dict literal
        {"names": json.dumps(NAMES)},
        {"names": json.dumps({"0": "carrot", "1": "weed", "2": "lettuce"})},
    ],
    ids=["dict-literal", "json-list", "json-dict"],
)
def test_names_from_metadata(tmp_path: Path, metadata: dict[str, str]) -> None:
    out = v8_output(rows([BOX_A], [[0.9, 0, 0]]))
    det = OnnxDetector(constant_model(tmp_path / "m.onnx", {"output0": out}, metadata=metadata))
    assert det.class_names == tuple(NAMES) == det.model_names
    assert class_names(det) == tuple(NAMES)


@pytest.mark.parametrize(
    ("file_name", "text"),
    [
        ("names.txt", "carrot\nweed\n\n  lettuce  \n"),
        ("data.yaml", "path: ../data\ntrain: images/train\nnc: 3\nnames: [carrot, weed, lettuce]\n"),
        ("data.yml", "names:\n  0: carrot\n  1: weed\n  2: lettuce\n"),
        ("names.yaml", "- carrot\n- weed\n- lettuce\n"),
        ("names.json", json.dumps(NAMES)),
        ("names2.json", json.dumps({"names": {"0": "carrot", "1": "weed", "2": "lettuce"}})),
    ],
)
def test_names_from_a_file_override_the_metadata(tmp_path: Path, file_name: str, text: str) -> None:
    m = v8_model(tmp_path / "m.onnx", [BOX_A], [[0.9, 0, 0]], names=["a", "b", "c"])
    (tmp_path / file_name).write_text(text)
    assert OnnxDetector(m, names=tmp_path / file_name).class_names == tuple(NAMES)


def test_without_names_classes_are_numbered(tmp_path: Path) -> None:
    m = v8_model(tmp_path / "m.onnx", [BOX_A], [[0.9, 0, 0]])
    assert OnnxDetector(m).class_names == ("class0", "class1", "class2")


@pytest.mark.parametrize("crop", ["carrot", "CARROT", " Carrot "])
def test_crop_and_weed(tmp_path: Path, crop: str) -> None:
    m = v8_model(tmp_path / "m.onnx", [BOX_A, BOX_B, BOX_C], [[0.9, 0, 0], [0, 0.6, 0], [0, 0, 0.4]],
                 names=["Carrot", "weed", "lettuce"])
    det = OnnxDetector(m, crop=crop)
    d = det.detect(frame())
    assert det.class_names == CROP_WEED_NAMES == ("crop", "weed")
    assert d.class_ids.tolist() == [0, 1, 1]  # the lettuce is a weed in a carrot field
    assert d.data["model_class"].tolist() == [0, 1, 2]
    np.testing.assert_allclose(d.scores, [0.9, 0.6, 0.4], rtol=1e-6)  # confidence per plant = its score


def test_unknown_crop_is_refused_listing_the_names(tmp_path: Path) -> None:
    m = v8_model(tmp_path / "m.onnx", [BOX_A], [[0.9, 0, 0]], names=NAMES)
    with pytest.raises(InputError) as exc:
        OnnxDetector(m, crop="potato")
    msg = str(exc.value)
    assert "\n" not in msg and msg.startswith(str(m)) and "carrot, weed, lettuce" in msg and "'potato'" in msg


def _seg_outputs(kind: str) -> dict[str, np.ndarray]:
    """Two instances over BOX_A: class 0 with prototype 0 (the left half of the input), class 1 with prototype 1
    (everywhere)."""
    protos = np.full((1, 2, 16, 16), -10.0, np.float32)
    protos[0, 0, :, :8] = 10.0
    protos[0, 1] = 10.0
    coefs = [[1.0, 0.0], [0.0, 1.0]]
    if kind == "v8":
        pred = v8_output(rows([BOX_A, BOX_A], [[0.9, 0.0], [0.0, 0.8]], coefs=coefs))
    else:
        pred = v5_output(rows([BOX_A, BOX_A], [[0.9, 0.0], [0.0, 0.8]], objectness=[1.0, 1.0], coefs=coefs))
    return {"output0": pred, "output1": protos}


@pytest.mark.parametrize("kind", ["v8", "v5"])
def test_segmentation_masks(tmp_path: Path, kind: str) -> None:
    m = constant_model(tmp_path / "m.onnx", _seg_outputs(kind), metadata=names_meta(["carrot", "weed"]))
    det = OnnxDetector(m, return_masks=True)
    assert det.model.layout.nm == 2 and det.model.layout.kind == kind
    # a 128 × 64 image: r = 0.5, 16 padding rows; input box [16, 24, 48, 40] → image [32, 16, 96, 48]
    d = det.detect(frame(64, 128))
    np.testing.assert_allclose(d.xyxy, [[32, 16, 96, 48], [32, 16, 96, 48]])
    assert d.masks is not None and d.masks.shape == (2, 64, 128)
    left = np.zeros((64, 128), bool)
    left[16:48, 32:64] = True  # input columns 16..31 (the prototype's step at input column 32)
    whole = np.zeros((64, 128), bool)
    whole[16:48, 32:96] = True
    np.testing.assert_array_equal(d.masks[0], left)
    np.testing.assert_array_equal(d.masks[1], whole)
    # asking for masks changes nothing else
    plain = OnnxDetector(m).detect(frame(64, 128))
    np.testing.assert_array_equal(plain.xyxy, d.xyxy)
    np.testing.assert_array_equal(plain.areas, d.areas)
    np.testing.assert_array_equal(plain.centroids, d.centroids)


def test_detection_model_masks_are_the_vegetation_in_the_box(tmp_path: Path) -> None:
    from rowsight.detect.vegetation import VegetationDetector

    image = np.full((50, 100, 3), (60, 80, 110), np.uint8)  # soil
    image[20:30, 30:60] = (40, 180, 50)  # a green leaf: in box A (x 25..75, y 12.5..37.5), partly in box B
    image[20:30, 5:10] = (40, 180, 50)  # green outside both boxes
    f = Frame(image, 0, 0.0)
    m = v8_model(tmp_path / "m.onnx", [BOX_A, BOX_B], [[0.9, 0, 0], [0, 0.6, 0]], names=NAMES)
    d = OnnxDetector(m, return_masks=True).detect(f)
    veg = VegetationDetector().segment(image)
    assert d.masks is not None
    for box, mask in zip(d.xyxy, d.masks, strict=True):
        inside = np.zeros_like(veg)
        inside[int(np.ceil(box[1])):int(np.ceil(box[3])), int(np.ceil(box[0])):int(np.ceil(box[2]))] = True
        np.testing.assert_array_equal(mask, veg & inside)
    assert d.masks[0].any() and not d.masks[:, :, :10].any()


def test_deterministic_and_frame_untouched(tmp_path: Path) -> None:
    m = constant_model(tmp_path / "m.onnx", _seg_outputs("v8"), metadata=names_meta(["carrot", "weed"]))
    f = frame(64, 128)
    before = f.image.copy()
    a = OnnxDetector(m, return_masks=True).detect(f)
    b = OnnxDetector(m, return_masks=True).detect(f)
    np.testing.assert_array_equal(f.image, before)
    for x, y in ((a.xyxy, b.xyxy), (a.scores, b.scores), (a.class_ids, b.class_ids), (a.masks, b.masks)):
        np.testing.assert_array_equal(x, y)


def test_empty_result_has_the_same_columns(tmp_path: Path) -> None:
    m = v8_model(tmp_path / "m.onnx", [BOX_A], [[0.1, 0, 0]], names=NAMES)
    d = OnnxDetector(m, return_masks=True).detect(frame())
    assert len(d) == 0 and d.masks is not None and d.masks.shape == (0, 50, 100) and list(d.data) == ["model_class"]


def test_shipped_model_missing_is_one_line(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(detector_module, "SHIPPED_MODEL", ("models", "no-such-model.onnx"))
    with pytest.raises(InputError) as exc:
        create_detector("onnx")
    msg = str(exc.value)
    assert "\n" not in msg and "no-such-model.onnx" in msg and "none is installed" in msg and "--model" in msg


def test_the_shipped_model_is_found(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from importlib import resources

    models = Path(str(resources.files("rowsight"))) / "models"
    if (models / "plants.onnx").is_file():
        det = OnnxDetector()  # the real one: it loads and runs
        assert det.class_names and len(det.detect(frame())) >= 0
        return
    # no shipped model in this tree: a stand-in in a package of our own exercises the lookup
    pkg = tmp_path / "fakepkg"
    (pkg / "models").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    v8_model(pkg / "models" / "plants.onnx", [BOX_A], [[0.9, 0, 0]], names=NAMES)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(detector_module, "SHIPPED_PACKAGE", "fakepkg")
    assert OnnxDetector().class_names == tuple(NAMES)


def test_agnostic_nms_keeps_one_class_per_plant(tmp_path: Path) -> None:
    shifted = [33, 32, 32, 16]  # IoU with BOX_A ≈ 0.94
    m = v8_model(tmp_path / "m.onnx", [BOX_A, shifted], [[0.9, 0, 0], [0, 0.7, 0]], names=NAMES)
    assert OnnxDetector(m).detect(frame()).class_ids.tolist() == [0, 1]  # class-wise: both
    d = OnnxDetector(m, agnostic_nms=True).detect(frame())
    assert d.class_ids.tolist() == [0]  # the better box of the one plant


def _recommending(path: Path, rec: object) -> Path:
    meta = names_meta(NAMES) | {"rowsight": json.dumps({"recommended": rec})}
    shifted = [33, 32, 32, 16]
    return constant_model(path, {"output0": v8_output(rows([BOX_A, shifted], [[0.9, 0, 0], [0, 0.7, 0]]))},
                          metadata=meta)


def test_the_models_recommended_thresholds_apply_unless_given(tmp_path: Path) -> None:
    m = _recommending(tmp_path / "m.onnx", {"conf_threshold": 0.8, "iou_threshold": 0.3, "agnostic_nms": True})
    det = OnnxDetector(m)
    assert (det.conf_threshold, det.iou_threshold, det.agnostic_nms) == (0.8, 0.3, True)
    assert det.detect(frame()).class_ids.tolist() == [0]
    given = OnnxDetector(m, conf_threshold=0.5, agnostic_nms=False)
    assert (given.conf_threshold, given.iou_threshold, given.agnostic_nms) == (0.5, 0.3, False)
    assert given.detect(frame()).class_ids.tolist() == [0, 1]
    plain = OnnxDetector(v8_model(tmp_path / "p.onnx", [BOX_A], [[0.9, 0, 0]], names=NAMES))
    assert (plain.conf_threshold, plain.iou_threshold, plain.agnostic_nms) == (0.25, 0.45, False)


@pytest.mark.parametrize("rec", [{"conf_threshold": 2.0}, {"agnostic_nms": "yes"}, {"iou_threshold": True}, [1]])
def test_a_malformed_recommendation_is_one_line(tmp_path: Path, rec: object) -> None:
    with pytest.raises(InputError, match="recommended"):
        OnnxDetector(_recommending(tmp_path / "m.onnx", rec))


def test_the_shipped_model_loads_with_its_classes_and_thresholds() -> None:
    """The model in the wheel: its class names, its 640 px input and the thresholds it recommends."""
    det = OnnxDetector()
    assert det.model.input_hw == (640, 640)
    assert {"carrot", "lettuce", "weed"} <= set(det.class_names)
    assert det.agnostic_nms is True and 0 < det.conf_threshold < 1 and 0 < det.iou_threshold < 1
    f = frame(480, 640)
    d = det.detect(f)
    assert (d.xyxy[:, [0, 2]] <= 640).all() and (d.xyxy[:, [1, 3]] <= 480).all() and (d.xyxy >= 0).all()
    assert OnnxDetector(crop="carrot").class_names == CROP_WEED_NAMES
