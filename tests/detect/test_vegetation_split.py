"""VegetationDetector's optional split of touching plants (``split_touching``), end to end on drawn images."""

from __future__ import annotations

import numpy as np
import pytest

from rowsight.core.config import from_mapping
from rowsight.core.errors import ConfigError
from rowsight.core.frame import Frame
from rowsight.detect.crops import CropDetector
from rowsight.detect.vegetation import VegetationDetector, VegetationDetectorConfig, regroup
from rowsight.vision.morphology import Components
from rowsight.vision.stats import weighted_median
from tests.detect.scenes import scene

#: Two green discs of radius 40 on brown soil whose canopies overlap (centres 78 px apart). After the mask
#: cleanup (blur, threshold, closing) the neck between them is 0.41–0.45 of their depth: wider than the
#: A-tuned default ``split_neck_ratio`` 0.3 allows, so these split at 0.6.
OVERLAPPING = [(141, 120, 40), (219, 120, 40)]
#: Two discs of radius 60 with a 2 px soil gap that the closing bridges (one blob): neck 0.20–0.25 of their
#: depth, split by the defaults.
BRIDGED = [(119, 120, 60), (241, 120, 60)]
SPLIT_06 = {"split_touching": True, "split_neck_ratio": 0.6, "split_min_peak_frac": 0.8}


def frame(img: np.ndarray) -> Frame:
    return Frame(img, 0, 0.0)


def _centre_in(box: np.ndarray, cx: float, cy: float) -> bool:
    return bool(box[0] <= cx <= box[2] and box[1] <= cy <= box[3])


@pytest.mark.parametrize(
    ("plants", "options", "count"),
    [
        (OVERLAPPING, {}, 1),  # off by default: one blob, one box
        (OVERLAPPING, {"split_touching": False}, 1),
        (OVERLAPPING, SPLIT_06, 2),
        (OVERLAPPING, {**SPLIT_06, "scale": 1.0}, 2),
        (OVERLAPPING, {"split_touching": True}, 1),  # the neck is wider than the default 0.3 allows
        (OVERLAPPING, {**SPLIT_06, "split_neck_ratio": 0.0}, 1),
        (BRIDGED, {}, 1),
        (BRIDGED, {"split_touching": True}, 2),
        (BRIDGED, {"split_touching": True, "scale": 1.0}, 2),
    ],
)
def test_two_touching_discs(plants: list[tuple[int, int, int]], options: dict[str, object], count: int) -> None:
    img, _ = scene(plants, w=360)
    d = VegetationDetector(**options).detect(frame(img))
    assert len(d) == count
    if count == 2:
        order = np.argsort(d.xyxy[:, 0])
        for (cx, cy, r), box in zip(plants, d.xyxy[order], strict=True):
            assert _centre_in(box, cx, cy)
            assert box[3] - box[1] == pytest.approx(2 * r + 1, abs=3)  # each box spans one disc's height
        # cut at the neck: at scale 0.5 the full-resolution box refinement may move an edge by up to 3 px
        # (past the working-resolution pixel at the cut) into the neighbour's leaves
        left, right = d.xyxy[order]
        neck_u = (plants[0][0] + plants[1][0]) / 2
        assert left[2] == pytest.approx(neck_u, abs=6) and right[0] == pytest.approx(neck_u, abs=6)
        # the parts share the blob's pixels
        whole = VegetationDetector(**{**options, "split_touching": False}).detect(frame(img))
        assert len(whole) == 1 and d.areas.sum() == whole.areas[0]
    else:
        assert _centre_in(d.xyxy[0], *plants[0][:2]) and _centre_in(d.xyxy[0], *plants[1][:2])


@pytest.mark.parametrize(
    ("plants", "count"),
    [
        ([(160, 120, 40)], 1),  # one round plant
        ([(120, 120, 40), (250, 120, 40)], 2),  # two plants that do not touch
        ([(160, 120, 40), (160 + 44, 120, 12)], 1),  # a plant with a small lobe (far shallower than the plant)
    ],
)
@pytest.mark.parametrize("options", [{"split_touching": True}, SPLIT_06])
def test_split_leaves_single_plants_alone(
    plants: list[tuple[int, int, int]], count: int, options: dict[str, object]
) -> None:
    img, _ = scene(plants, w=360)
    off = VegetationDetector().detect(frame(img))
    on = VegetationDetector(**options).detect(frame(img))
    assert len(off) == count
    np.testing.assert_array_equal(on.xyxy, off.xyxy)
    np.testing.assert_array_equal(on.areas, off.areas)


def test_split_with_masks_and_the_mask_path() -> None:
    img, truth = scene(OVERLAPPING, w=360)
    d = VegetationDetector(**SPLIT_06, return_masks=True).detect(frame(img))
    assert d.masks is not None and d.masks.shape == (2, 240, 360)
    assert not (d.masks[0] & d.masks[1]).any()
    for (cx, cy, _), m in zip(OVERLAPPING, d.masks[np.argsort(d.xyxy[:, 0])], strict=True):
        assert m[cy, cx]
    assert len(VegetationDetector(**SPLIT_06).detect_mask(truth)) == 2
    assert len(VegetationDetector().detect_mask(truth)) == 1


def test_crops_detector_passes_the_option_through() -> None:
    img, _ = scene(BRIDGED, w=360)
    on = CropDetector(vegetation=VegetationDetectorConfig(split_touching=True)).detect(frame(img))
    off = CropDetector().detect(frame(img))
    assert (len(on), len(off)) == (2, 1)


def test_config_and_bounds() -> None:
    cfg = from_mapping(VegetationDetectorConfig, {"split_touching": True, "split_neck_ratio": 0.5})
    assert cfg.split_touching and cfg.split_neck_ratio == 0.5
    assert VegetationDetectorConfig().split_touching is False
    with pytest.raises(ConfigError, match="split_neck_ratio"):
        from_mapping(VegetationDetectorConfig, {"split_neck_ratio": 1.5})
    with pytest.raises(ConfigError, match="split_min_peak_px"):
        VegetationDetector(split_min_peak_px=float("nan"))


def _instances(boxes: list[list[float]], areas: list[float]) -> Components:
    b = np.asarray(boxes, dtype=np.float64)
    cents = np.column_stack([(b[:, 0] + b[:, 2]) / 2, (b[:, 1] + b[:, 3]) / 2])
    return Components(np.zeros((1, 1), np.uint16), np.asarray(areas, np.float64), b, cents)


def test_regroup_gives_fragments_to_the_nearest_part() -> None:
    # plant 0: component 0 split into two parts (left, right) plus a leaf (component 1) right of the right
    # part; plant 1: component 2, not split
    inst = _instances(
        [[0, 0, 40, 40], [40, 0, 80, 40], [84, 10, 90, 16], [200, 0, 220, 20]], [1200, 1200, 30, 400]
    )
    parents = np.array([0, 0, 1, 2])
    groups = regroup(inst, parents, np.array([0, 0, 0, 1]), np.arange(4))
    assert groups.tolist() == [0, 2, 2, 1]  # the right part is a new plant and takes the leaf


def test_regroup_keeps_plants_whose_largest_component_is_whole() -> None:
    # a small fragment (component 1) split in two, inside a plant whose largest component (0) is whole
    inst = _instances([[0, 0, 60, 60], [62, 0, 66, 4], [66, 0, 70, 4]], [3000, 12, 12])
    groups = regroup(inst, np.array([0, 1, 1]), np.array([0, 0, 0]), np.arange(3))
    assert groups.tolist() == [0, 0, 0]


@pytest.mark.parametrize(
    ("values", "weights", "expected"),
    [([3.0, 1.0, 2.0], [1.0, 1.0, 1.0], 2.0), ([1.0, 10.0], [1.0, 5.0], 10.0), ([], [], 0.0), ([4.0], [0.0], 0.0)],
)
def test_weighted_median(values: list[float], weights: list[float], expected: float) -> None:
    assert weighted_median(np.asarray(values), np.asarray(weights)) == expected
