"""SORT: the reference behaviours of max_age, min_hits and iou_threshold."""

from __future__ import annotations

import numpy as np
import pytest

from rowsight.core.config import from_mapping
from rowsight.core.detections import Detections
from rowsight.track.base import create_tracker
from rowsight.track.sort import SortTracker, SortTrackerConfig
from tests.conftest import make_detections
from tests.track.fields import detections, forward, ground_truth, id_map, make_field


def plant_at(i: int, x: float = 200.0, y0: float = 100.0, step: float = 10.0) -> Detections:
    return make_detections([(x, y0 + step * i)], size=80.0)


def test_registered_and_built_from_config():
    t = create_tracker("sort", max_age=2)
    assert isinstance(t, SortTracker) and t.max_age == 2
    cfg = from_mapping(SortTrackerConfig, {"min_hits": 1})
    assert cfg == SortTrackerConfig(min_hits=1)


def test_everything_is_reported_during_the_first_min_hits_frames():
    t = SortTracker(min_hits=3)
    for i in range(3):
        out = t.update(plant_at(i))
        assert out.ids.tolist() == [1]


@pytest.mark.parametrize("min_hits", [1, 3, 5])
def test_a_later_plant_is_reported_after_min_hits_matches(min_hits):
    t = SortTracker(min_hits=min_hits)
    for i in range(10):
        t.update(plant_at(i))
    first_seen = None
    for i in range(10, 25):
        d = Detections.merge([plant_at(i), make_detections([(600.0, 100.0 + 10 * (i - 10))], size=80.0)])
        out = t.update(d)
        if 1 in out.det_index.tolist() and first_seen is None:
            first_seen = i
    # Born at frame 10, matched on the next min_hits frames.
    assert first_seen == 10 + min_hits


@pytest.mark.parametrize("gap, max_age, same_id", [(1, 1, True), (2, 1, False), (3, 3, True), (4, 3, False)])
def test_max_age_bridges_short_gaps_only(gap, max_age, same_id):
    t = SortTracker(max_age=max_age, min_hits=1)
    ids_before = {int(i) for k in range(10) for i in t.update(plant_at(k)).ids}
    for _ in range(gap):
        assert len(t.update(Detections.empty())) == 0  # a predicted track is not reported
    ids_after = {int(i) for k in range(10 + gap, 20 + gap) for i in t.update(plant_at(k)).ids}
    assert ids_before == {1}
    assert (ids_after == {1}) is same_id


def test_hit_streak_restarts_after_a_miss():
    t = SortTracker(max_age=1, min_hits=3)
    for k in range(10):
        t.update(plant_at(k))
    t.update(Detections.empty())
    reported = [len(t.update(plant_at(k))) for k in range(11, 16)]
    assert reported == [0, 0, 1, 1, 1]  # matched again, but reported once matched min_hits in a row


def test_a_jump_beyond_the_iou_threshold_starts_a_new_track():
    t = SortTracker(min_hits=1)
    for k in range(5):
        t.update(plant_at(k))
    jumped = make_detections([(200.0 + 70.0, 150.0)], size=80.0)  # IoU with the prediction ~0.07
    assert len(t.update(jumped)) == 0  # the old track is unmatched, the new one not yet confirmed
    out = t.update(jumped)
    assert len(out) == 1 and out.ids.tolist() == [2]


def test_det_index_points_at_the_matched_detection():
    t = SortTracker(min_hits=1)
    for k in range(5):
        d = make_detections([(600.0, 100.0 + 10 * k), (200.0, 100.0 + 10 * k)], size=80.0)
        out = t.update(d)
    assert set(out.det_index.tolist()) == {0, 1}
    for i, di in zip(out.ids, out.det_index, strict=True):
        assert np.allclose(out.xyxy[out.ids == i], d.xyxy[di], atol=2.0)


def test_forward_field_keeps_one_id_per_plant():
    gt = ground_truth(make_field(seed=1), forward(80))
    seen = id_map(SortTracker(), detections(gt, seed=1))
    # A plant cut to a sliver at the top edge in the first frames may be picked up twice.
    assert sum(len(v) == 1 for v in seen.values()) >= len(seen) - 1


def test_invalid_parameters():
    with pytest.raises(ValueError):
        SortTracker(iou_threshold=1.5)
    with pytest.raises(ValueError):
        SortTracker(max_age=-1)
