"""Contract tests every registered tracker must pass (trackers added later are covered too)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from rowsight.core.config import config_defaults, constructor_defaults
from rowsight.core.detections import Detections
from rowsight.core.tracks import Tracks
from rowsight.track.base import TRACKERS, Tracker, create_tracker, load_builtin_trackers
from tests.conftest import make_detections
from tests.track.fields import back_and_forth, detections, ground_truth, make_field

load_builtin_trackers()
NAMES = TRACKERS.names()


def run(tracker: Tracker, frames: list[Detections], **kw: object) -> list[Tracks]:
    return [tracker.update(d, t_s=i / 30.0, **kw) for i, d in enumerate(frames)]


def steady_plant(
    n: int = 40, start: tuple[float, float] = (300.0, 150.0), step: float = 12.0
) -> list[Detections]:
    return [make_detections([(start[0], start[1] + step * i)], size=100.0) for i in range(n)]


@pytest.fixture(scope="module")
def field_frames() -> list[Detections]:
    gt = ground_truth(make_field(plants_per_lane=8, seed=3), back_and_forth(40, 30, 20.0))
    dets = detections(gt, seed=3)
    return [dets[f] for f in sorted(dets)]


def test_builtin_trackers_are_registered():
    assert {"sort", "lettucetrack"} <= set(NAMES)


@pytest.mark.parametrize("name", NAMES)
def test_empty_frames_give_empty_tracks(name):
    for t in run(create_tracker(name), [Detections.empty()] * 5):
        assert isinstance(t, Tracks)
        assert len(t) == 0


@pytest.mark.parametrize("name", NAMES)
def test_one_plant_moving_steadily_keeps_one_id(name):
    out = run(create_tracker(name), steady_plant())
    ids = {int(i) for t in out for i in t.ids}
    assert len(ids) == 1
    assert sum(len(t) for t in out) >= 30  # reported in most frames
    for t in out:
        assert np.all(t.det_index[t.det_index >= 0] == 0)


@pytest.mark.parametrize("name", NAMES)
def test_ids_unique_within_each_frame(name, field_frames):
    for t in run(create_tracker(name), field_frames):
        assert len(np.unique(t.ids)) == len(t)
        assert np.all(t.det_index < 10_000)


@pytest.mark.parametrize("name", NAMES)
def test_ids_are_not_reused_after_a_track_dies(name):
    # Plant A moves down the left of the image, nothing is seen for 60 frames, then plant B moves up
    # the right part. B's detections must not get A's id (a tracker may still report A as predicted).
    a = steady_plant(25, start=(150.0, 100.0), step=15.0)
    b = steady_plant(25, start=(650.0, 900.0), step=-15.0)
    out = run(create_tracker(name), a + [Detections.empty()] * 60 + b)
    ids_a = {int(i) for t in out[:25] for i in t.ids}
    ids_b = {int(i) for t in out[85:] for i in t.ids[t.det_index >= 0]}
    assert ids_a and ids_b
    assert not ids_a & ids_b


@pytest.mark.parametrize("name", NAMES)
def test_inputs_are_not_modified(name, field_frames):
    rng = np.random.default_rng(0)
    image = rng.integers(0, 255, (1080, 810, 3), dtype=np.uint8)
    image_copy = image.copy()
    before = [(d.xyxy.copy(), d.scores.copy(), d.centroids.copy()) for d in field_frames]
    tracker = create_tracker(name)
    for i, d in enumerate(field_frames[:30]):
        tracker.update(d, image=image, t_s=i / 30.0)
    assert np.array_equal(image, image_copy)
    for d, (xyxy, scores, cen) in zip(field_frames, before, strict=False):
        assert np.array_equal(d.xyxy, xyxy)
        assert np.array_equal(d.scores, scores)
        assert np.array_equal(d.centroids, cen)


@pytest.mark.parametrize("name", NAMES)
def test_deterministic(name, field_frames):
    a = run(create_tracker(name), field_frames)
    b = run(create_tracker(name), field_frames)
    for ta, tb in zip(a, b, strict=True):
        assert np.array_equal(ta.ids, tb.ids)
        assert np.allclose(ta.xyxy, tb.xyxy)
        assert np.array_equal(ta.det_index, tb.det_index)


@pytest.mark.parametrize("name", NAMES)
def test_instances_do_not_share_id_counters(name, field_frames):
    alone = run(create_tracker(name), field_frames)
    first, second = create_tracker(name), create_tracker(name)
    for i, (d, expected) in enumerate(zip(field_frames, alone, strict=True)):
        t1 = first.update(d, t_s=i / 30.0)
        t2 = second.update(d, t_s=i / 30.0)
        assert np.array_equal(t1.ids, expected.ids)
        assert np.array_equal(t2.ids, expected.ids)


@pytest.mark.parametrize("name", NAMES)
def test_config_mirrors_constructor(name):
    factory = TRACKERS.get(name)
    config = TRACKERS.config_class(name)
    assert config is not None, f"{name} registered without a config class"
    assert dataclasses.is_dataclass(config)
    assert config.__dataclass_params__.frozen
    ctor = constructor_defaults(factory)
    assert "camera" in ctor and ctor.pop("camera") is None
    assert config_defaults(config) == ctor
