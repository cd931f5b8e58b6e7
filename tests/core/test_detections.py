import numpy as np
import pytest

from rowsight.core.detections import Detections
from rowsight.core.errors import InputError
from tests.conftest import make_detections


def test_defaults_and_derived_columns():
    d = make_detections([(10, 20), (100, 50)], size=10)
    assert len(d) == 2
    np.testing.assert_allclose(d.centroids, [[10, 20], [100, 50]])
    np.testing.assert_allclose(d.areas, [100, 100])
    np.testing.assert_array_equal(d.scores, [1, 1])
    np.testing.assert_array_equal(d.class_ids, [0, 0])


def test_arrays_are_read_only():
    d = make_detections([(10, 20)])
    with pytest.raises(ValueError):
        d.xyxy[0, 0] = 5


def test_constructor_copies_input():
    boxes = np.array([[0.0, 0.0, 10.0, 10.0]])
    d = Detections(boxes)
    boxes[0, 0] = 3
    assert d.xyxy[0, 0] == 0


@pytest.mark.parametrize(
    "index, expected",
    [
        (0, [1]),
        (slice(1, 3), [2, 3]),
        (np.array([True, False, True]), [1, 3]),
        (np.array([2, 0]), [3, 1]),
        ([1], [2]),
    ],
)
def test_indexing_keeps_rows_together(index, expected):
    d = make_detections([(10, 10), (50, 50), (90, 90)], tag=[1, 2, 3])
    sub = d[index]
    np.testing.assert_array_equal(sub.data["tag"], expected)
    assert len(sub.xyxy) == len(expected)


def test_masks_drive_centroids_and_areas():
    masks = np.zeros((1, 20, 20), dtype=bool)
    masks[0, 2:6, 10:14] = True
    d = Detections([[10, 2, 14, 6]], masks=masks)
    np.testing.assert_allclose(d.centroids, [[11.5, 3.5]])
    assert d.areas[0] == 16
    assert d.union_mask().sum() == 16
    assert d[np.array([False])].masks.shape == (0, 20, 20)


def test_empty_and_merge():
    e = Detections.empty()
    assert len(e) == 0 and e.xyxy.shape == (0, 4)
    a = make_detections([(10, 10)], tag=[1])
    b = make_detections([(20, 20), (30, 30)], tag=[2, 3])
    m = Detections.merge([a, b])
    assert len(m) == 3
    np.testing.assert_array_equal(m.data["tag"], [1, 2, 3])
    assert len(Detections.merge([])) == 0


def test_merge_rejects_mismatched_data_keys():
    with pytest.raises(InputError):
        Detections.merge([make_detections([(1, 1)], a=[1]), make_detections([(1, 1)], b=[1])])


@pytest.mark.parametrize(
    "kwargs",
    [
        {"xyxy": [[10, 10, 5, 20]]},  # inverted
        {"xyxy": [[0, 0, np.nan, 1]]},
        {"xyxy": [[0, 0, 1, 1]], "scores": [0.5, 0.5]},
        {"xyxy": [[0, 0, 1, 1]], "masks": np.zeros((2, 4, 4), bool)},
        {"xyxy": [[0, 0, 1, 1]], "data": {"x": [1, 2]}},
    ],
)
def test_validation(kwargs):
    with pytest.raises(InputError):
        Detections(**kwargs)


def test_with_data_does_not_touch_original():
    d = make_detections([(10, 10)])
    d2 = d.with_data(lane=[1])
    assert "lane" not in d.data and d2.data["lane"][0] == 1
