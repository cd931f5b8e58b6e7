"""Contract tests every registered tracker must pass (trackers added later are covered too).

``NAMES`` is every tracker in the registry after ``load_builtin_trackers()`` (``fieldmap``,
``lettucetrack``, ``sort`` today); every test below runs for each of them. Each frame's output is checked
by :func:`check_tracks`: a ``Tracks``, ids unique in the frame, and ``det_index`` either -1 (a predicted
box) or a valid index into *that frame's* detections, no detection claimed by two tracks, and the track's
box overlapping the detection it claims.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from rowsight.core.boxes import box_iou
from rowsight.core.camera import Camera
from rowsight.core.config import config_defaults, constructor_defaults
from rowsight.core.detections import Detections
from rowsight.core.errors import InputError
from rowsight.core.frame import Frame
from rowsight.core.tracks import Tracks
from rowsight.detect.base import create_detector
from rowsight.sim.topdown import TopDownSimulator
from rowsight.track.base import TRACKERS, Tracker, create_tracker, load_builtin_trackers
from tests.conftest import make_detections
from tests.track.fields import back_and_forth, detections, ground_truth, make_field

load_builtin_trackers()
NAMES = TRACKERS.names()


def check_tracks(tracks: Tracks, detections: Detections) -> None:
    """The per-frame output contract: *tracks* returned for this frame's *detections*."""
    assert isinstance(tracks, Tracks)
    assert len(np.unique(tracks.ids)) == len(tracks)
    di = tracks.det_index
    assert np.all((di == -1) | ((di >= 0) & (di < len(detections)))), (di.tolist(), len(detections))
    matched = di[di >= 0]
    assert len(np.unique(matched)) == len(matched), f"one detection claimed by several tracks: {di.tolist()}"
    if len(matched):
        iou = box_iou(tracks.xyxy[di >= 0], detections.xyxy[matched]).diagonal()
        assert np.all(iou > 0), f"tracks do not overlap the detections they claim: IoU {iou.round(3).tolist()}"


def run(tracker: Tracker, frames: list[Detections], **kw: object) -> list[Tracks]:
    out = [tracker.update(d, t_s=i / 30.0, **kw) for i, d in enumerate(frames)]
    for d, t in zip(frames, out, strict=True):
        check_tracks(t, d)
    return out


def steady_plant(
    n: int = 40, start: tuple[float, float] = (300.0, 150.0), step: float = 12.0
) -> list[Detections]:
    return [make_detections([(start[0], start[1] + step * i)], size=100.0) for i in range(n)]


@pytest.fixture(scope="module")
def field_frames() -> list[Detections]:
    gt = ground_truth(make_field(plants_per_lane=8, seed=3), back_and_forth(40, 30, 20.0))
    dets = detections(gt, seed=3)
    return [dets[f] for f in sorted(dets)]


@pytest.fixture(scope="module")
def sim_frames() -> tuple[Camera, list[Frame], list[Detections]]:
    """Every 9th frame of a seeded simulator run (forward, stop, reverse): real images and odometry."""
    run = TopDownSimulator().run("back-and-forth", seed=0)
    frames = [run.frame(i) for i in range(0, len(run), 9)]
    detector = create_detector("crops", camera=run.camera)
    return run.camera, frames, [detector.detect(f) for f in frames]


def test_builtin_trackers_are_registered():
    assert {"fieldmap", "lettucetrack", "sort"} <= set(NAMES)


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
def test_ids_unique_and_det_index_valid_in_each_frame(name, field_frames):
    out = run(create_tracker(name), field_frames)  # run() applies check_tracks to every frame
    assert sum(int((t.det_index >= 0).sum()) for t in out) > 0.5 * sum(len(d) for d in field_frames)


@pytest.mark.parametrize("name", NAMES)
def test_det_index_refers_to_this_frames_detections(name, field_frames):
    # the frame's detections reversed and thinned: det_index must index *this* list, not an earlier one
    frames = [d[np.arange(len(d))[::-1][: max(len(d) - i % 3, 0)]] for i, d in enumerate(field_frames)]
    out = run(create_tracker(name), frames)
    assert any(np.any(t.det_index >= 0) for t in out)


@pytest.mark.parametrize("name", NAMES)
def test_contract_on_simulated_images_with_camera_and_odometry(name, sim_frames):
    camera, frames, dets = sim_frames
    tracker = create_tracker(name, camera=camera)
    out = []
    for f, d in zip(frames, dets, strict=True):
        t = tracker.update(d, image=f.image, odometry=f.odometry, t_s=f.t_s)
        check_tracks(t, d)
        out.append(t)
    assert any(np.any(t.det_index >= 0) for t in out)  # contract, not accuracy: 9-frame jumps are hard


def test_check_tracks_rejects_bad_det_index():
    # the check itself can fail: an index past the frame's detections, or onto a box far away
    dets = make_detections([(100.0, 100.0), (400.0, 400.0)])
    good = Tracks(np.array([1, 2]), dets.xyxy, det_index=np.array([0, -1]))
    check_tracks(good, dets)
    for det_index in ([2, -1], [1, -1], [0, 0]):
        with pytest.raises(AssertionError):
            check_tracks(Tracks(np.array([1, 2]), dets.xyxy, det_index=np.array(det_index)), dets)
    with pytest.raises(InputError, match="det_index"):  # below -1 is refused by Tracks itself
        Tracks(np.array([1, 2]), dets.xyxy, det_index=np.array([-2, -1]))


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
        check_tracks(tracker.update(d, image=image, t_s=i / 30.0), d)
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
        check_tracks(t1, d)
        check_tracks(t2, d)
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
