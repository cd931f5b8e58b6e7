"""Contract tests run over every registered detector (detectors registered later are covered too).

Every detector, on every image size in ``SIZES`` (portrait and landscape):

* returns ``Detections`` with finite boxes inside the image, scores in ``[0, 1]``, finite centroids and
  areas;
* finds nothing on plant-free images (soil, black, white) and exactly one box on one clear plant;
* leaves the frame (image and NIR channel) untouched and is deterministic, also across instances;
* gives masks that match its boxes when asked for them (a ``return_masks`` option, possibly nested in
  a sub-configuration);
* has a frozen config dataclass that mirrors its constructor (``camera`` aside).

Detectors whose constructor takes a ``camera`` get ``Camera.nadir`` for the image size (1.5 m, 1280 px
focal length, ≈ 1.17 mm per pixel), and plants are sized in metres through that camera.
"""

from __future__ import annotations

import dataclasses
import inspect
from typing import Any

import numpy as np
import pytest

from rowsight.core.boxes import box_iou
from rowsight.core.camera import Camera
from rowsight.core.config import config_defaults, constructor_defaults
from rowsight.core.detections import Detections
from rowsight.core.frame import Frame
from rowsight.detect.base import DETECTORS, Detector, create_detector
from tests.detect.scenes import scene, soil

create_detector("vegetation")  # imports (registers) the built-in detectors, as every caller would
#: Detectors whose answers come from model weights: they need a model file and the synthetic scenes below say
#: nothing about them; ``test_onnx_contract.py`` holds them to the same contract with built models.
WEIGHTED = {"onnx"}
NAMES = [n for n in DETECTORS.names() if n not in WEIGHTED]

#: ``(width_px, height_px)``: VGA, the simulator's portrait 810×1080, full HD, each both ways round.
SIZES = [(640, 480), (480, 640), (810, 1080), (1080, 810), (1920, 1080), (1080, 1920)]
SIZE_IDS = [f"{w}x{h}" for w, h in SIZES]

#: A clear crop plant, as a disc diameter on the ground (the ``crops`` size prior keeps ≥ 6 cm).
PLANT_DIAMETER_M = 0.12


def test_the_builtin_detectors_are_registered() -> None:
    assert {"vegetation", "crops"} <= set(NAMES)


# ---------------------------------------------------------------------------------------- builders
def _camera(size: tuple[int, int]) -> Camera:
    w, h = size
    return Camera.nadir(width_px=w, height_px=h)


def _takes_camera(name: str) -> bool:
    return "camera" in inspect.signature(DETECTORS.get(name)).parameters


def _masks_option(config: type | None) -> dict[str, Any] | None:
    """Constructor kwargs that ask *config*'s component for masks (``None``: it has no such option)."""
    if config is None or not dataclasses.is_dataclass(config):
        return None
    defaults = config_defaults(config)
    if "return_masks" in defaults:
        return {"return_masks": True}
    for key, value in defaults.items():  # a nested component configuration (crops → vegetation)
        nested = _masks_option(type(value)) if dataclasses.is_dataclass(value) else None
        if nested is not None:
            return {key: dataclasses.replace(value, **nested)}
    return None


def build(name: str, size: tuple[int, int], masks: bool = False) -> Detector:
    kwargs: dict[str, Any] = {"camera": _camera(size)} if _takes_camera(name) else {}
    if masks:
        option = _masks_option(DETECTORS.config_class(name))
        if option is None:
            pytest.skip(f"{name} has no option to return masks")
        kwargs.update(option)
    return create_detector(name, **kwargs)


def _radius_px(size: tuple[int, int], diameter_m: float) -> int:
    return round(diameter_m / 2.0 / _camera(size).metres_per_pixel())


def one_plant(size: tuple[int, int], seed: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """A clear plant in the middle of the image; returns the image and its true box (pixel edges)."""
    w, h = size
    r = _radius_px(size, PLANT_DIAMETER_M)
    img, _ = scene([(w // 2, h // 2, r)], h=h, w=w, seed=seed)
    return img, np.array([w // 2 - r, h // 2 - r, w // 2 + r + 1, h // 2 + r + 1], np.float64)


def several_plants(size: tuple[int, int], seed: int = 0) -> np.ndarray:
    """Plants of 8–14 cm spread over the image, two of them cut by the right and bottom borders."""
    w, h = size
    r = [_radius_px(size, d) for d in (0.08, 0.10, 0.14, 0.12, 0.10)]
    plants = [
        (int(0.2 * w), int(0.2 * h), r[0]),
        (int(0.7 * w), int(0.3 * h), r[1]),
        (int(0.4 * w), int(0.7 * h), r[2]),
        (w - r[3] // 2, int(0.55 * h), r[3]),  # half out of view on the right
        (int(0.8 * w), h - r[4] // 3, r[4]),  # mostly out of view at the bottom
    ]
    img, _ = scene(plants, h=h, w=w, seed=seed)
    return img


def check_valid(d: Detections, size: tuple[int, int]) -> None:
    w, h = size
    assert isinstance(d, Detections)
    for arr in (d.xyxy, d.scores, d.centroids, d.areas):
        assert np.isfinite(arr).all()
    assert np.all(d.xyxy[:, 0] >= 0) and np.all(d.xyxy[:, 2] <= w)
    assert np.all(d.xyxy[:, 1] >= 0) and np.all(d.xyxy[:, 3] <= h)
    assert np.all(d.xyxy[:, 2] > d.xyxy[:, 0]) and np.all(d.xyxy[:, 3] > d.xyxy[:, 1])
    assert np.all(d.scores >= 0) and np.all(d.scores <= 1)
    assert np.all(d.areas > 0)


def assert_same(a: Detections, b: Detections) -> None:
    np.testing.assert_array_equal(a.xyxy, b.xyxy)
    np.testing.assert_array_equal(a.scores, b.scores)
    np.testing.assert_array_equal(a.class_ids, b.class_ids)
    np.testing.assert_array_equal(a.centroids, b.centroids)
    np.testing.assert_array_equal(a.areas, b.areas)
    assert (a.masks is None) == (b.masks is None)
    if a.masks is not None:
        np.testing.assert_array_equal(a.masks, b.masks)
    assert sorted(a.data) == sorted(b.data)
    for key in a.data:
        np.testing.assert_array_equal(a.data[key], b.data[key])


# ---------------------------------------------------------------------------------------- contract
@pytest.fixture(params=NAMES)
def name(request: pytest.FixtureRequest) -> str:
    return request.param


@pytest.fixture(params=SIZES, ids=SIZE_IDS)
def size(request: pytest.FixtureRequest) -> tuple[int, int]:
    return request.param


@pytest.mark.parametrize("background", ["soil", "black", "white"])
def test_no_plants_no_detections(name: str, size: tuple[int, int], background: str) -> None:
    w, h = size
    image = {"soil": lambda: soil(h, w, seed=2), "black": lambda: np.zeros((h, w, 3), np.uint8),
             "white": lambda: np.full((h, w, 3), 255, np.uint8)}[background]()
    d = build(name, size).detect(Frame(image, 0, 0.0))
    assert isinstance(d, Detections)
    assert len(d) == 0


def test_one_clear_plant_gives_one_detection(name: str, size: tuple[int, int]) -> None:
    img, truth = one_plant(size)
    d = build(name, size).detect(Frame(img, 0, 0.0))
    check_valid(d, size)
    assert len(d) == 1, d
    assert box_iou(d.xyxy, truth[None])[0, 0] >= 0.8, (d.xyxy, truth)


def test_boxes_inside_image_and_valid(name: str, size: tuple[int, int]) -> None:
    d = build(name, size).detect(Frame(several_plants(size), 0, 0.0))
    check_valid(d, size)
    assert len(d) >= 3  # the three plants in full view at least


def test_frame_not_mutated_and_deterministic(name: str, size: tuple[int, int]) -> None:
    img = several_plants(size, seed=3)
    nir = np.full(img.shape[:2], 200, np.uint8)
    frame = Frame(img, 0, 0.0, nir=nir)
    before, nir_before = img.copy(), nir.copy()
    det = build(name, size)
    a = det.detect(frame)
    b = det.detect(frame)
    np.testing.assert_array_equal(frame.image, before)
    np.testing.assert_array_equal(frame.nir, nir_before)
    assert_same(a, b)
    # a fresh instance gives the same answer (no hidden state between frames)
    assert_same(a, build(name, size).detect(frame))


def test_masks_match_boxes(name: str, size: tuple[int, int]) -> None:
    w, h = size
    d = build(name, size, masks=True).detect(Frame(several_plants(size), 0, 0.0))
    check_valid(d, size)
    assert len(d) >= 3
    assert d.masks is not None and d.masks.shape == (len(d), h, w)
    for box, mask, area, centroid in zip(d.xyxy, d.masks, d.areas, d.centroids, strict=True):
        ys, xs = np.nonzero(mask)
        assert len(xs), "empty mask"
        tight = np.array([xs.min(), ys.min(), xs.max() + 1, ys.max() + 1], np.float64)  # pixel edges
        np.testing.assert_allclose(box, tight, atol=1.0)
        assert area == pytest.approx(mask.sum())
        assert box[0] <= centroid[0] <= box[2] and box[1] <= centroid[1] <= box[3]
    # asking for masks changes nothing else
    assert_same(d.without_masks(), build(name, size).detect(Frame(several_plants(size), 0, 0.0)).without_masks())
    # no detections: an empty mask stack of the image's size, or no masks at all
    e = build(name, size, masks=True).detect(Frame(soil(h, w, seed=2), 0, 0.0))
    assert len(e) == 0
    assert e.masks is None or e.masks.shape == (0, h, w)


@pytest.mark.parametrize("name", DETECTORS.names())
def test_config_mirrors_constructor(name: str) -> None:
    cfg = DETECTORS.config_class(name)
    assert cfg is not None, f"{name} registered without a config class"
    assert dataclasses.is_dataclass(cfg)
    assert cfg.__dataclass_params__.frozen  # type: ignore[attr-defined]
    ctor = constructor_defaults(DETECTORS.get(name))
    if "camera" in ctor:  # runtime geometry, not configuration
        assert ctor.pop("camera") is None
    assert config_defaults(cfg) == ctor
