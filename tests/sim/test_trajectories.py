"""Trajectory variants of a ground truth and the image motion it implies (rowsight.sim.trajectories)."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.typing import NDArray

from rowsight.core.boxes import clip_boxes
from rowsight.io.mot import MotRecords, read_mot
from rowsight.sim.trajectories import (
    STANDARD_NAMES,
    gt_image_motion,
    identity,
    mirrored,
    remap_frames,
    segments,
    spatially_cropped,
    standard_trajectories,
    subsampled,
    time_cropped,
    time_reversed,
    turnaround_frame,
    with_stops,
)
from tests.conftest import shared_data

SIZE = (810, 1080)


def forward_back_steps(frames: int = 120, turn: int = 70, fwd: float = 20.0, back: float = -24.0,
                       lateral: float = 0.5) -> NDArray[np.float64]:
    """``(frames, 2)`` image steps: plants move down the image by *fwd* px/frame, then up by *back*."""
    v = np.where(np.arange(frames) < turn, fwd, back).astype(float)
    v[0] = 0.0
    u = np.full(frames, lateral)
    u[0] = 0.0
    return np.column_stack([u, v])


def moving_field_gt(steps: NDArray[np.float64] | None = None, lanes: tuple[float, ...] = (250.0, 520.0),
                    spacing: float = 260.0, per_lane: int = 12, image_size: tuple[int, int] = SIZE
                    ) -> MotRecords:
    """Plants on a rigid field seen by a camera whose image moves by *steps* ``(T, 2)`` per frame.

    Boxes are clipped to the image and left out when outside it. Ids are 1-based, lane by lane.
    """
    steps = forward_back_steps() if steps is None else steps
    rng = np.random.default_rng(3)
    xy, wh = [], []
    for lane, x in enumerate(lanes):
        for k in range(per_lane):
            xy.append((x + rng.uniform(-10, 10), 950.0 - lane * 120.0 - k * spacing))
            wh.append(rng.uniform(85, 115, 2))
    xy_a, wh_a = np.array(xy), np.array(wh)
    offset = np.cumsum(steps, axis=0)
    frame, ids, boxes = [], [], []
    for f, off in enumerate(offset, start=1):
        c = xy_a + off
        b = clip_boxes(np.column_stack([c - wh_a / 2, c + wh_a / 2]), *image_size)
        vis = (b[:, 2] > b[:, 0]) & (b[:, 3] > b[:, 1])
        frame.append(np.full(int(vis.sum()), f))
        ids.append(np.flatnonzero(vis) + 1)
        boxes.append(b[vis])
    return MotRecords(np.concatenate(frame), np.concatenate(ids), np.concatenate(boxes),
                      np.ones(sum(len(i) for i in ids)))


def rows_at(gt: MotRecords, frame: int) -> set[tuple[int, tuple[float, ...]]]:
    rows = gt.by_frame().get(frame, np.zeros(0, dtype=np.int64))
    return {(int(gt.ids[r]), tuple(np.round(gt.xyxy[r], 6))) for r in rows}


GT = moving_field_gt()
T = GT.max_frame()


def test_builder_sees_plants_in_every_frame():
    assert T == 120 and all(rows_at(GT, f) for f in range(1, T + 1))


# ---- every standard variant -----------------------------------------------------------------------


@pytest.mark.parametrize("name", STANDARD_NAMES)
def test_standard_variant_keeps_ids_and_numbers_frames_from_one(name):
    traj = standard_trajectories(GT, SIZE)[name]
    assert traj.name == name
    frames = traj.gt.frames()
    assert frames.min() == 1 and traj.gt.max_frame() == traj.num_frames
    assert np.array_equal(frames, np.arange(1, traj.num_frames + 1))  # contiguous: every frame has plants
    assert set(np.unique(traj.gt.ids)) <= set(np.unique(GT.ids))
    w, h = traj.image_size
    assert np.all(traj.gt.xyxy[:, [0, 2]] >= 0) and np.all(traj.gt.xyxy[:, [0, 2]] <= w)
    assert np.all(traj.gt.xyxy[:, [1, 3]] >= 0) and np.all(traj.gt.xyxy[:, [1, 3]] <= h)


def test_standard_names_are_the_table_order():
    assert list(standard_trajectories(GT, SIZE)) == list(STANDARD_NAMES)


@pytest.mark.parametrize(
    "name, length",
    [("original", T), ("reversed", T), ("sub2", 60), ("sub3", 40), ("late_start", T - T // 5),
     ("stops", T + 3 * (T // 25)), ("rev_fwd_rev", 3 * T - 2), ("mirror_y", T), ("crop_left", T)],
)
def test_standard_variant_lengths(name, length):
    assert standard_trajectories(GT, SIZE)[name].num_frames == length


# ---- temporal variants --------------------------------------------------------------------------


def test_identity_is_the_ground_truth():
    traj = identity(GT, SIZE)
    assert all(rows_at(traj.gt, f) == rows_at(GT, f) for f in range(1, T + 1))


def test_time_reversed_plays_backwards():
    traj = time_reversed(GT, SIZE)
    assert traj.num_frames == T
    assert all(rows_at(traj.gt, i) == rows_at(GT, T + 1 - i) for i in range(1, T + 1))


@pytest.mark.parametrize("every, phase, first_sources", [(2, 0, [1, 3, 5]), (3, 0, [1, 4, 7]), (2, 1, [2, 4, 6])])
def test_subsampled_keeps_every_kth_frame(every, phase, first_sources):
    traj = subsampled(GT, SIZE, every, phase)
    assert traj.num_frames == len(range(1 + phase, T + 1, every))
    for i, src in enumerate(first_sources, start=1):
        assert rows_at(traj.gt, i) == rows_at(GT, src)
    assert traj.name == (f"sub{every}" if phase == 0 else f"sub{every}p{phase}")


def test_time_cropped_starts_with_plants_in_view():
    traj = time_cropped(GT, SIZE, 50, 80)
    assert traj.num_frames == 31 and traj.name == "from50"
    assert rows_at(traj.gt, 1) == rows_at(GT, 50) and rows_at(traj.gt, 31) == rows_at(GT, 80)
    assert traj.gt.max_frame() == 31


def test_stops_repeat_frames():
    traj = with_stops(GT, SIZE, [(10, 4), (60, 2)])
    assert traj.num_frames == T + 6
    assert all(rows_at(traj.gt, i) == rows_at(GT, 10) for i in range(10, 15))
    assert rows_at(traj.gt, 15) == rows_at(GT, 11)
    assert all(rows_at(traj.gt, i) == rows_at(GT, 60) for i in range(64, 67))
    assert rows_at(traj.gt, T + 6) == rows_at(GT, T)


def test_segments_reverse_and_go_on():
    traj = segments(GT, SIZE, [(1, 5), (4, 2), (3, 6)])
    assert traj.num_frames == 5 + 3 + 4
    sources = [1, 2, 3, 4, 5, 4, 3, 2, 3, 4, 5, 6]
    assert all(rows_at(traj.gt, i) == rows_at(GT, s) for i, s in enumerate(sources, start=1))


def test_remap_keeps_empty_frames_in_the_count():
    traj = remap_frames(GT, SIZE, [1, 500, 2])  # frame 500 has no rows
    assert traj.num_frames == 3 and sorted(traj.gt.frames().tolist()) == [1, 3]


@pytest.mark.parametrize(
    "call",
    [lambda: subsampled(GT, SIZE, 0), lambda: subsampled(GT, SIZE, 2, 2), lambda: time_cropped(GT, SIZE, 0),
     lambda: time_cropped(GT, SIZE, 50, 10), lambda: remap_frames(GT, SIZE, [0, 1]),
     lambda: with_stops(GT, SIZE, [(3, -1)]), lambda: mirrored(GT, SIZE, "z"),
     lambda: spatially_cropped(GT, SIZE, (0, 0, 900, 100)), lambda: spatially_cropped(GT, SIZE, (10, 0, 10, 5)),
     lambda: spatially_cropped(GT, SIZE, (0, 0, 100, 100), min_visible=1.5)],
)
def test_invalid_variants_are_refused(call):
    with pytest.raises(ValueError):
        call()


# ---- spatial variants ---------------------------------------------------------------------------

ONE = MotRecords(np.ones(4, dtype=np.int64), np.array([1, 2, 3, 4]),
                 np.array([[100.0, 100, 200, 200], [350, 100, 450, 200], [380, 300, 480, 400], [10, 10, 50, 50]]),
                 np.ones(4), visibility=np.array([1.0, 1.0, -1.0, 0.5]))


@pytest.mark.parametrize(
    "window, min_visible, expect",
    [
        # plant 2 keeps 50 of 100 px width (0.5), plant 3 keeps 20 (0.2: removed at 0.3)
        ((0, 0, 400, 1080), 0.3, {1: ([100, 100, 200, 200], 1.0), 2: ([350, 100, 400, 200], 0.5),
                                  4: ([10, 10, 50, 50], 0.5)}),
        ((0, 0, 400, 1080), 0.1, {1: ([100, 100, 200, 200], 1.0), 2: ([350, 100, 400, 200], 0.5),
                                  3: ([380, 300, 400, 400], 0.2), 4: ([10, 10, 50, 50], 0.5)}),
        # shifted window: boxes move by (-150, -150); plant 1 keeps 50 × 50 of 100 × 100 (0.25: removed)
        ((150, 150, 810, 1080), 0.3, {2: ([200, 0, 300, 50], 0.5), 3: ([230, 150, 330, 250], 1.0)}),
        ((150, 150, 810, 1080), 0.2, {1: ([0, 0, 50, 50], 0.25), 2: ([200, 0, 300, 50], 0.5),
                                      3: ([230, 150, 330, 250], 1.0)}),
    ],
)
def test_spatial_crop_shifts_clips_and_drops_barely_visible(window, min_visible, expect):
    traj = spatially_cropped(ONE, SIZE, window, min_visible)
    assert traj.image_size == (window[2] - window[0], window[3] - window[1])
    got = {int(i): (b.tolist(), float(v)) for i, b, v in zip(traj.gt.ids, traj.gt.xyxy, traj.gt.visibility,
                                                             strict=True)}
    assert got.keys() == expect.keys()
    for i, (box, vis) in expect.items():
        assert got[i][0] == pytest.approx(box) and got[i][1] == pytest.approx(vis)


def test_spatial_crop_of_a_moving_field_keeps_frames_and_ids():
    traj = spatially_cropped(GT, SIZE, (0, 0, 540, 1080))
    assert traj.num_frames == T and set(np.unique(traj.gt.ids)) <= set(np.unique(GT.ids))
    # the lane at x ≈ 520 is cut by the window's right edge: its boxes end at 540
    assert np.any(np.isclose(traj.gt.xyxy[:, 2], 540.0))


@pytest.mark.parametrize("axis, cols, extent", [("x", [0, 2], 810), ("y", [1, 3], 1080)])
def test_mirror_flips_boxes_and_twice_is_identity(axis, cols, extent):
    m = mirrored(ONE, SIZE, axis)
    assert m.name == f"mirror_{axis}" and np.array_equal(m.gt.ids, ONE.ids)
    assert np.allclose(m.gt.xyxy[:, cols], extent - ONE.xyxy[:, cols[::-1]])
    other = [c for c in range(4) if c not in cols]
    assert np.allclose(m.gt.xyxy[:, other], ONE.xyxy[:, other])
    assert np.allclose(mirrored(m.gt, SIZE, axis).gt.xyxy, ONE.xyxy)


def test_mirror_y_reverses_the_image_motion():
    m = mirrored(GT, SIZE, "y")
    assert np.allclose(gt_image_motion(m.gt, SIZE).step_px[:, 1], -gt_image_motion(GT, SIZE).step_px[:, 1])


# ---- image motion from ground truth -------------------------------------------------------------


def test_image_motion_recovers_the_steps_and_ignores_border_cut_boxes():
    steps = forward_back_steps()
    motion = gt_image_motion(GT, SIZE)
    assert motion.step_px.shape == (T, 2) and motion.measured[1:].all() and not motion.measured[0]
    assert np.allclose(motion.step_px, steps)
    assert np.allclose(motion.offset_px, np.cumsum(steps, axis=0))


def test_image_motion_interpolates_frames_without_whole_plants():
    steps = forward_back_steps()
    gt = GT.select(~np.isin(GT.frame, [30, 31, 32]))  # three frames without any box
    motion = gt_image_motion(gt, SIZE, num_frames=T)
    assert not motion.measured[29:33].any()
    assert np.allclose(motion.step_px, steps)  # constant speed there: interpolation is exact


def test_image_motion_of_no_plants_is_zero():
    motion = gt_image_motion(MotRecords.empty(), SIZE, num_frames=5)
    assert motion.step_px.shape == (5, 2) and not motion.step_px.any() and not motion.measured.any()


@pytest.mark.parametrize("turn", [40, 70, 100])
def test_turnaround_frame(turn):
    gt = moving_field_gt(forward_back_steps(turn=turn))
    assert turnaround_frame(gt, SIZE) == turn


def test_turnaround_of_a_one_way_run_is_its_end():
    gt = moving_field_gt(forward_back_steps(turn=500))
    assert turnaround_frame(gt, SIZE) == T


@pytest.mark.data
def test_lettucemot_bf1_goes_forward_then_back():
    gt = read_mot(shared_data("lettucemot", "BF1", "gt.txt"))
    motion = gt_image_motion(gt, SIZE)
    turn = turnaround_frame(gt, SIZE)
    assert 250 < turn < 330
    assert np.median(motion.step_px[: turn - 20, 1]) > 15 and np.median(motion.step_px[turn + 20 :, 1]) < -15
    trajs = standard_trajectories(gt, SIZE)
    assert trajs["from_turn"].num_frames == 540 - turn + 1
