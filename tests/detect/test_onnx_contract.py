"""The detector contract (``test_contract.py``) for the ``onnx`` detector, on built models of every layout.

A learned detector's answers are its weights', so the synthetic plant scenes of ``test_contract.py`` do not
apply; what does: boxes inside the image and valid on every image size (portrait and landscape, the padding on
either axis), scores in ``[0, 1]``, the frame untouched, determinism across instances, masks inside their boxes,
and nothing found when the model finds nothing.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rowsight.core.frame import Frame
from rowsight.detect.base import create_detector
from rowsight.detect.onnx.letterbox import box_masks
from tests.detect.onnx_builders import constant_model, names_meta, rows, v5_output, v8_output
from tests.detect.test_contract import SIZE_IDS, SIZES, assert_same, check_valid

INPUT = 640
NAMES = ["carrot", "weed", "lettuce"]


def _grid() -> tuple[np.ndarray, np.ndarray]:
    """A 5 × 5 grid of boxes over the whole input (some in the padding of any non-square image), random scores."""
    rng = np.random.default_rng(7)
    c = np.linspace(40, 600, 5)
    cx, cy = np.meshgrid(c, c)
    boxes = np.column_stack([cx.ravel(), cy.ravel(), rng.uniform(40, 160, 25), rng.uniform(40, 160, 25)])
    return boxes, rng.uniform(0, 1, (25, len(NAMES)))


def _model(path: Path, kind: str, seg: bool, empty: bool = False) -> Path:
    boxes, scores = _grid()
    scores = scores * 0 if empty else scores
    n = 1000
    coefs = np.ones((25, 1)) if seg else None
    if kind == "v8":
        pred = v8_output(rows(boxes, scores, coefs=coefs, n=n))
    else:
        pred = v5_output(rows(boxes, scores, objectness=np.full(25, 0.9), coefs=coefs, n=n))
    outputs = {"output0": pred}
    if seg:
        outputs["output1"] = np.full((1, 1, 160, 160), 10.0)  # a mask over the whole box
    return constant_model(path, outputs, input_shape=(1, 3, INPUT, INPUT), metadata=names_meta(NAMES))


@pytest.fixture(scope="module", params=["v8", "v5", "v8-seg", "v5-seg"])
def model(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Path:
    kind, _, seg = request.param.partition("-")
    return _model(tmp_path_factory.mktemp("onnx") / f"{request.param}.onnx", kind, bool(seg))


def _image(size: tuple[int, int], seed: int = 0) -> np.ndarray:
    w, h = size
    return np.random.default_rng(seed).integers(0, 255, (h, w, 3), dtype=np.uint8)


@pytest.mark.parametrize("size", SIZES, ids=SIZE_IDS)
def test_boxes_inside_image_and_valid(model: Path, size: tuple[int, int]) -> None:
    d = create_detector("onnx", model=model).detect(Frame(_image(size), 0, 0.0))
    check_valid(d, size)
    assert len(d) >= 5
    assert set(d.class_ids.tolist()) <= {0, 1, 2}


@pytest.mark.parametrize("size", SIZES, ids=SIZE_IDS)
def test_frame_not_mutated_and_deterministic(model: Path, size: tuple[int, int]) -> None:
    img = _image(size, 3)
    nir = np.full(img.shape[:2], 200, np.uint8)
    frame = Frame(img, 0, 0.0, nir=nir)
    before, nir_before = img.copy(), nir.copy()
    det = create_detector("onnx", model=model, return_masks=True)
    a, b = det.detect(frame), det.detect(frame)
    np.testing.assert_array_equal(frame.image, before)
    np.testing.assert_array_equal(frame.nir, nir_before)
    assert_same(a, b)
    assert_same(a, create_detector("onnx", model=model, return_masks=True).detect(frame))


@pytest.mark.parametrize("size", SIZES, ids=SIZE_IDS)
def test_masks_lie_in_their_boxes(model: Path, size: tuple[int, int]) -> None:
    w, h = size
    det = create_detector("onnx", model=model, return_masks=True)
    d = det.detect(Frame(_image(size), 0, 0.0))
    assert d.masks is not None and d.masks.shape == (len(d), h, w)
    assert not (d.masks & ~box_masks(d.xyxy, (h, w))).any()
    if det.model.layout.nm:  # a segmentation model's full-box masks fill their boxes but for the resampling
        for box, mask in zip(d.xyxy, d.masks, strict=True):
            ys, xs = np.nonzero(mask)
            assert len(xs), "empty mask"
            step = 1.0 / det.model.input_hw[0] * max(h, w) + 1  # one input pixel, in image pixels
            np.testing.assert_allclose([xs.min(), ys.min(), xs.max() + 1, ys.max() + 1], box, atol=step)
    assert_same(d.without_masks(), create_detector("onnx", model=model).detect(Frame(_image(size), 0, 0.0)))


@pytest.mark.parametrize("kind", ["v8", "v5"])
def test_nothing_found_gives_no_detections(tmp_path: Path, kind: str) -> None:
    m = _model(tmp_path / "m.onnx", kind, seg=True, empty=True)
    for masks in (False, True):
        d = create_detector("onnx", model=m, return_masks=masks).detect(Frame(_image((640, 480)), 0, 0.0))
        assert len(d) == 0
        assert d.masks is None or d.masks.shape == (0, 480, 640)
