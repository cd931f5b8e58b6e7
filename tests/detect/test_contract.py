"""Contract tests run over every registered detector."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import rowsight.detect.vegetation  # noqa: F401  (registers the built-in detectors)
from rowsight.core.config import config_defaults, constructor_defaults
from rowsight.core.detections import Detections
from rowsight.core.frame import Frame
from rowsight.detect.base import DETECTORS, Detector, create_detector
from tests.detect.scenes import scene, soil

NAMES = DETECTORS.names()
PLANTS = [(60, 60, 25), (200, 80, 30), (150, 190, 18), (310, 120, 20)]  # the last one is cut by the border


def test_the_default_detector_is_registered() -> None:
    assert "vegetation" in NAMES


@pytest.fixture(params=NAMES)
def detector(request: pytest.FixtureRequest) -> Detector:
    return create_detector(request.param)


@pytest.mark.parametrize(
    "image",
    [np.zeros((120, 160, 3), np.uint8), np.full((120, 160, 3), 255, np.uint8), soil(120, 160)],
    ids=["black", "white", "soil"],
)
def test_no_plants_no_detections(detector: Detector, image: np.ndarray) -> None:
    d = detector.detect(Frame(image, 0, 0.0))
    assert isinstance(d, Detections)
    assert len(d) == 0


def test_boxes_inside_image_and_valid(detector: Detector) -> None:
    img, _ = scene(PLANTS)
    d = detector.detect(Frame(img, 0, 0.0))
    assert isinstance(d, Detections)
    assert len(d) >= 1
    h, w = img.shape[:2]
    assert np.all(d.xyxy[:, [0, 2]] >= 0) and np.all(d.xyxy[:, [0, 2]] <= w)
    assert np.all(d.xyxy[:, [1, 3]] >= 0) and np.all(d.xyxy[:, [1, 3]] <= h)
    assert np.all(d.scores >= 0) and np.all(d.scores <= 1)


def test_frame_not_mutated_and_deterministic(detector: Detector) -> None:
    img, _ = scene(PLANTS, seed=3)
    nir = np.full(img.shape[:2], 200, np.uint8)
    frame = Frame(img, 0, 0.0, nir=nir)
    before, nir_before = img.copy(), nir.copy()
    a = detector.detect(frame)
    b = detector.detect(frame)
    np.testing.assert_array_equal(frame.image, before)
    np.testing.assert_array_equal(frame.nir, nir_before)
    np.testing.assert_array_equal(a.xyxy, b.xyxy)
    np.testing.assert_array_equal(a.scores, b.scores)
    assert sorted(a.data) == sorted(b.data)
    # a fresh instance gives the same answer (no hidden state between frames)
    c = create_detector(_name_of(detector)).detect(frame)
    np.testing.assert_array_equal(a.xyxy, c.xyxy)


def _name_of(detector: Detector) -> str:
    for name in NAMES:
        if isinstance(detector, DETECTORS.get(name)):  # type: ignore[arg-type]
            return name
    raise AssertionError(detector)


@pytest.mark.parametrize("name", NAMES)
def test_config_mirrors_constructor(name: str) -> None:
    cfg = DETECTORS.config_class(name)
    if cfg is None:
        pytest.skip(f"{name} has no config class")
    assert dataclasses.is_dataclass(cfg)
    assert cfg.__dataclass_params__.frozen  # type: ignore[attr-defined]
    assert config_defaults(cfg) == constructor_defaults(DETECTORS.get(name))
