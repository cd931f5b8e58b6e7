"""LettuceTrack on synthetic lane layouts: lanes, features, forward tracking, re-identification."""

from __future__ import annotations

import numpy as np
import pytest

from rowsight.core.config import from_mapping
from rowsight.io.mot import read_mot
from rowsight.sim.replay import ReplayNoise, replay_detections
from rowsight.track.base import create_tracker
from rowsight.track.lettucetrack import LettuceTrackConfig, LettuceTracker, neighbour_features
from rowsight.track.sort import SortTracker
from tests.conftest import shared_data
from tests.track.fields import back_and_forth, detections, forward, ground_truth, id_map, make_field

DETECTOR_NOISE = ReplayNoise()  # 3 px, 5 % size, 5 % missed, 0.3 false positives per frame


def owners(seen: dict[int, list[int]]) -> dict[int, set[int]]:
    """Tracker id -> ground-truth plants it was given to."""
    out: dict[int, set[int]] = {}
    for g, ids in seen.items():
        for i in ids:
            out.setdefault(i, set()).add(g)
    return out


def test_registered_and_built_from_config():
    t = create_tracker("lettucetrack", num_lanes=1)
    assert isinstance(t, LettuceTracker) and t.num_lanes == 1
    cfg = from_mapping(LettuceTrackConfig, {"image_size": [640, 480], "new_id_threshold": 0.25})
    assert cfg.image_size == (640, 480) and cfg.new_id_threshold == 0.25


def test_feature_of_a_middle_plant_follows_eq3():
    # One lane: plants above (w 40, h 50), middle, below (w 80, h 100); a fourth at the bottom edge.
    boxes = np.array([
        [80.0, 75.0, 120.0, 125.0],
        [90.0, 290.0, 110.0, 310.0],
        [60.0, 550.0, 140.0, 650.0],
        [80.0, 1040.0, 120.0, 1080.0],
    ])
    upper, lower, f = neighbour_features(boxes, np.zeros(4, dtype=np.int64), (0.01, 0.02, 1.0, 2.0), 1080)
    assert upper.tolist() == [-1, 0, 1, 2] and lower.tolist() == [1, 2, 3, -1]
    assert f[1] == pytest.approx([0.01 * 200, 0.02 * 300, 40 / 80, 2.0 * 50 / 100])
    assert np.isnan(f[[0, 3]]).all()
    assert np.isnan(f[2]).all()  # its lower neighbour is cut by the image edge


def test_features_stay_within_a_lane():
    boxes = np.array([[0, 20, 10, 30], [500, 100, 510, 110], [0, 200, 10, 210], [0, 400, 10, 410]], float)
    upper, lower, f = neighbour_features(boxes, np.array([0, 1, 0, 0]), height_px=1000)
    assert upper.tolist() == [-1, -1, 0, 2] and lower.tolist() == [2, -1, 3, -1]
    assert not np.isnan(f[2]).any() and np.isnan(f[[0, 1, 3]]).all()


def test_two_lanes_are_told_apart():
    field = make_field(seed=2)
    gt = ground_truth(field, forward(60))
    dets = detections(gt, seed=2)
    tracker = LettuceTracker()
    lane_of = {}
    for f in sorted(dets):
        t = tracker.update(dets[f])
        for g, lane in zip(dets[f].data["gt_id"][t.det_index], t.data["lane"], strict=True):
            lane_of.setdefault(int(g), []).append(int(lane))
    for g, lanes in lane_of.items():
        assert set(lanes) == {int(field.lanes[field.ids == g][0])}


@pytest.mark.parametrize("seed", [0, 1])
def test_forward_motion_keeps_ids(seed):
    gt = ground_truth(make_field(seed=seed), forward(100))
    seen = id_map(LettuceTracker(), detections(gt, seed=seed))
    assert len(seen) == len(np.unique(gt.ids))
    assert sum(len(v) > 1 for v in seen.values()) <= 1  # at most a sliver at the top in frame 1
    assert all(len(g) == 1 for g in owners(seen).values())  # no id shared by two plants


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_back_and_forth_reidentifies_plants(seed):
    gt = ground_truth(make_field(seed=seed), back_and_forth())
    dets = detections(gt, seed=seed)
    lt, sort = id_map(LettuceTracker(), dets), id_map(SortTracker(), dets)
    plants = len(np.unique(gt.ids))
    lt_ids = len(owners(lt))
    assert lt_ids <= plants + 1
    assert lt_ids < len(owners(sort)) - plants // 2  # SORT gives the revisited plants new ids
    assert sum(len(g) > 1 for g in owners(lt).values()) <= 1


@pytest.mark.parametrize("seed", [0, 1])
def test_back_and_forth_with_detector_noise(seed):
    gt = ground_truth(make_field(seed=seed), back_and_forth())
    dets = detections(gt, DETECTOR_NOISE, seed=seed)
    lt, sort = owners(id_map(LettuceTracker(), dets)), owners(id_map(SortTracker(), dets))
    plants = len(np.unique(gt.ids))
    assert len(lt) <= plants + 4
    assert len(lt) < len(sort) - plants // 2


def test_standing_still_keeps_ids():
    offsets = np.concatenate([forward(40), np.full(40, 39 * 20.0), 39 * 20.0 + forward(30)])
    gt = ground_truth(make_field(seed=4), offsets)
    seen = id_map(LettuceTracker(), detections(gt, seed=4))
    assert sum(len(v) > 1 for v in seen.values()) <= 1


@pytest.mark.parametrize("lanes_x, num_lanes", [((400.0,), 1), ((150.0, 400.0, 650.0), 3)])
def test_other_lane_counts(lanes_x, num_lanes):
    field = make_field(plants_per_lane=10, lanes_x=lanes_x, seed=5)
    gt = ground_truth(field, back_and_forth(80, 80, 22.0))
    dets = detections(gt, seed=5)
    lt = owners(id_map(LettuceTracker(num_lanes=num_lanes), dets))
    plants = len(np.unique(gt.ids))
    assert len(lt) <= plants + 1
    assert sum(len(g) > 1 for g in lt.values()) <= 1


def test_false_positives_never_get_ids():
    gt = ground_truth(make_field(seed=6), forward(80))
    dets = detections(gt, ReplayNoise(jitter_px=1.0, drop_rate=0.0, fp_per_frame=1.0), seed=6)
    tracker = LettuceTracker()
    reported_fp = 0
    for f in sorted(dets):
        t = tracker.update(dets[f])
        reported_fp += int(np.sum(dets[f].data["gt_id"][t.det_index] < 0))
    assert reported_fp <= 3  # only while everything is reported in the first min_hits frames


def test_invalid_parameters():
    with pytest.raises(ValueError):
        LettuceTracker(num_lanes=0)
    with pytest.raises(ValueError):
        LettuceTracker(feature_momentum=0.0)


@pytest.mark.data
def test_lettucemot_bf1_replay_has_few_duplicate_ids():
    gt = read_mot(shared_data("lettucemot", "BF1", "gt.txt"))
    dets = replay_detections(gt, DETECTOR_NOISE, 0)
    lt = owners(id_map(LettuceTracker(), dets))
    sort = owners(id_map(SortTracker(), dets))
    plants = len(np.unique(gt.ids))
    assert len(lt) <= plants + 5
    assert len(sort) > plants + 30
