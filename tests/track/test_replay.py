"""Replay of ground truth as noisy detections: determinism, completeness, noise statistics."""

from __future__ import annotations

import numpy as np
import pytest

from rowsight.core.boxes import box_centers
from rowsight.io.mot import MotRecords, detections_to_mot, read_mot, tracks_to_mot, write_mot
from rowsight.sim.replay import ReplayNoise, replay_detections, run_tracker
from rowsight.track.sort import SortTracker
from tests.conftest import shared_data

QUIET = ReplayNoise(jitter_px=0.0, size_jitter=0.0, drop_rate=0.0, fp_per_frame=0.0)


def grid_gt(frames: int = 200, per_frame: int = 12) -> MotRecords:
    """Boxes well inside an 810 × 1080 image, so clipping never touches the statistics."""
    rng = np.random.default_rng(42)
    c = np.column_stack([rng.uniform(150, 660, per_frame), rng.uniform(150, 930, per_frame)])
    wh = rng.uniform(80, 120, (per_frame, 2))
    frame = np.repeat(np.arange(1, frames + 1), per_frame)
    ids = np.tile(np.arange(1, per_frame + 1), frames)
    boxes = np.tile(np.column_stack([c - wh / 2, c + wh / 2]), (frames, 1))
    return MotRecords(frame, ids, boxes, np.ones(len(frame)))


def truth_of(gt: MotRecords, frame: int, ids: np.ndarray) -> np.ndarray:
    rows = gt.by_frame()[frame]
    lookup = {int(i): r for i, r in zip(gt.ids[rows], rows, strict=True)}
    return gt.xyxy[[lookup[int(i)] for i in ids]]


def test_same_seed_same_detections_other_seed_differs():
    gt = grid_gt(30)
    a, b, c = (replay_detections(gt, ReplayNoise(), s) for s in (7, 7, 8))
    assert all(np.array_equal(a[f].xyxy, b[f].xyxy) and np.array_equal(a[f].scores, b[f].scores) for f in a)
    assert any(len(a[f]) != len(c[f]) or not np.allclose(a[f].xyxy, c[f].xyxy) for f in a)


def test_a_frame_does_not_depend_on_how_many_are_replayed():
    gt = grid_gt(30)
    short = replay_detections(gt, ReplayNoise(), 3, num_frames=10)
    long = replay_detections(gt, ReplayNoise(), 3)
    assert all(np.array_equal(short[f].xyxy, long[f].xyxy) for f in short)


@pytest.mark.parametrize(
    "noise, box_sum, score_sum, count",
    [
        (ReplayNoise(), 1247919.0824668477, 437.1128164204795, 585),
        (ReplayNoise(jitter_px=6, frame_drop_rate=0.1, fp_per_frame=2), 1333019.6941880945, 468.85168923260716, 632),
    ],
)
def test_white_noise_replays_what_it_always_did(noise, box_sum, score_sum, count):
    """Golden values from the replay before the field models were added (same seed, same draws)."""
    out = replay_detections(grid_gt(50), noise, 3)
    assert sum(len(d) for d in out.values()) == count
    assert sum(float(d.xyxy.sum()) for d in out.values()) == pytest.approx(box_sum, rel=1e-12)
    assert sum(float(d.scores.sum()) for d in out.values()) == pytest.approx(score_sum, rel=1e-12)


def test_every_frame_is_present():
    gt = MotRecords(np.array([2, 5]), np.array([1, 1]), np.array([[10.0, 10, 50, 50]] * 2), np.ones(2))
    out = replay_detections(gt, QUIET, 0, num_frames=8)
    assert sorted(out) == list(range(1, 9))
    assert [len(out[f]) for f in out] == [0, 1, 0, 0, 1, 0, 0, 0]


def test_no_noise_reproduces_the_ground_truth():
    gt = grid_gt(5)
    out = replay_detections(gt, QUIET, 0)
    for f, d in out.items():
        assert np.allclose(d.xyxy, truth_of(gt, f, d.data["gt_id"]))
        assert np.all((d.scores >= 0.5) & (d.scores <= 1.0))


def test_noise_statistics_match_the_request():
    gt = grid_gt(400)
    noise = ReplayNoise(
        jitter_px=4.0, size_jitter=0.08, drop_rate=0.1, fp_per_frame=0.5, frame_drop_rate=0.05
    )
    out = replay_detections(gt, noise, 1)
    lost = [f for f, d in out.items() if len(d) == 0]
    assert len(lost) / len(out) == pytest.approx(0.05, abs=0.025)
    kept = [f for f in out if f not in lost]
    centre_err, size_err, n_true, n_fp = [], [], 0, 0
    for f in kept:
        d = out[f]
        true = d.data["gt_id"] >= 0
        n_true += int(true.sum())
        n_fp += int((~true).sum())
        t = truth_of(gt, f, d.data["gt_id"][true])
        centre_err.append(box_centers(d.xyxy[true]) - box_centers(t))
        size_err.append((d.xyxy[true, 2:] - d.xyxy[true, :2]) / (t[:, 2:] - t[:, :2]) - 1.0)
    centre_err, size_err = np.concatenate(centre_err), np.concatenate(size_err)
    assert np.abs(centre_err.mean(axis=0)).max() < 0.2
    assert centre_err.std(axis=0) == pytest.approx([4.0, 4.0], rel=0.05)
    assert size_err.std(axis=0) == pytest.approx([0.08, 0.08], rel=0.05)
    assert 1 - n_true / (12 * len(kept)) == pytest.approx(0.1, abs=0.01)
    assert n_fp / len(kept) == pytest.approx(0.5, abs=0.08)


def test_false_positives_are_plausible_boxes_inside_the_image():
    gt = grid_gt(300)
    out = replay_detections(gt, ReplayNoise(fp_per_frame=2.0), 2, image_size=(810, 1080))
    fp = np.concatenate([d.xyxy[d.data["gt_id"] < 0] for d in out.values()])
    allb = np.concatenate([d.xyxy for d in out.values()])
    assert len(fp) > 400
    assert np.all(allb[:, [0, 2]] >= 0) and np.all(allb[:, [0, 2]] <= 810)
    assert np.all(allb[:, [1, 3]] >= 0) and np.all(allb[:, [1, 3]] <= 1080)
    assert np.all(allb[:, 2] > allb[:, 0]) and np.all(allb[:, 3] > allb[:, 1])
    c = box_centers(fp)
    assert c[:, 0].mean() == pytest.approx(405, abs=40) and c[:, 1].mean() == pytest.approx(540, abs=50)
    assert np.median(fp[:, 2] - fp[:, 0]) < 130  # sized like plants (clipped at the edges)


def test_boxes_are_clipped_and_empty_ones_dropped():
    gt = MotRecords(np.array([1, 1]), np.array([1, 2]), np.array([[-30.0, 500, 40, 560], [900, 10, 950, 60]]),
                    np.ones(2))
    d = replay_detections(gt, QUIET, 0, image_size=(810, 1080))[1]
    assert d.data["gt_id"].tolist() == [1]
    assert d.xyxy[0].tolist() == [0.0, 500.0, 40.0, 560.0]


def test_mot_round_trip(tmp_path):
    gt = grid_gt(10)
    dets = replay_detections(gt, ReplayNoise(), 0)
    rec = detections_to_mot(dets)
    assert np.all(rec.ids == -1) and len(rec) == sum(len(d) for d in dets.values())
    write_mot(tmp_path / "det.txt", rec, kind="det")
    back = read_mot(tmp_path / "det.txt")
    assert np.allclose(back.xyxy, rec.xyxy[np.lexsort((rec.ids, rec.frame))], atol=0.01)
    tracks = run_tracker(SortTracker(), dets)
    assert len(tracks) and np.all(tracks.ids > 0)
    assert len(tracks_to_mot({})) == 0


@pytest.mark.parametrize("field, value", [("jitter_px", -1.0), ("drop_rate", 1.5), ("frame_drop_rate", -0.1)])
def test_invalid_noise(field, value):
    with pytest.raises(ValueError):
        ReplayNoise(**{field: value})


@pytest.mark.data
def test_lettucemot_replay_covers_every_frame():
    gt = read_mot(shared_data("lettucemot", "BF1", "gt.txt"))
    out = replay_detections(gt, ReplayNoise(), 0)
    assert sorted(out) == list(range(1, 541))
    n = sum(len(d) for d in out.values())
    # 4547 boxes, 5 % missed, 0.3 false positives per frame
    assert n == pytest.approx(4547 * 0.95 + 540 * 0.3, rel=0.03)
