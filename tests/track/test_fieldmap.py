"""The field-map tracker: one id per plant through reversals, gaps and border crossings."""

import math

import numpy as np
import pytest

from rowsight.core.camera import Camera
from rowsight.core.detections import Detections
from rowsight.core.frame import Odometry
from rowsight.core.transforms import Pose2D
from rowsight.eval.mot import evaluate_mot
from rowsight.io.mot import read_mot
from rowsight.sim.replay import ReplayNoise, replay_detections, run_tracker
from rowsight.track.egomotion import ImageEgoMotion, odometry_delta
from rowsight.track.fieldmap import FieldMapTracker
from rowsight.track.fieldmap.relocalize import relocalize, relocalize_any_heading
from rowsight.track.registration import fit_rigid_2d
from tests.conftest import shared_data
from tests.track.fields import back_and_forth, detections, forward, ground_truth, id_map, make_field


def test_forward_keeps_one_id_per_plant():
    field = make_field(seed=1)
    ids = id_map(FieldMapTracker(), detections(ground_truth(field, forward(120))))
    assert ids and all(len(v) == 1 for v in ids.values())
    assert len({v[0] for v in ids.values()}) == len(ids)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_back_and_forth_reidentifies_every_plant(seed):
    field = make_field(seed=seed)
    ids = id_map(FieldMapTracker(), detections(ground_truth(field, back_and_forth())))
    assert all(len(v) == 1 for v in ids.values()), {k: v for k, v in ids.items() if len(v) > 1}


def test_noisy_detections_still_give_one_id_per_plant():
    field = make_field(seed=3)
    gt = ground_truth(field, back_and_forth())
    dets = detections(gt, ReplayNoise(jitter_px=3.0, size_jitter=0.05, drop_rate=0.05, fp_per_frame=0.3), seed=4)
    ids = id_map(FieldMapTracker(), dets)
    assert sum(len(v) - 1 for v in ids.values()) == 0


def test_gap_without_detections_is_bridged_by_odometry():
    # the robot drives on blind for 40 frames (no detections at all), odometry says how far
    field = make_field(seed=5)
    offsets = forward(160)
    gt = ground_truth(field, offsets)
    dets = detections(gt)
    cam = Camera.nadir()
    mpp = cam.metres_per_pixel()
    tr = FieldMapTracker(camera=cam)
    seen: dict[int, set[int]] = {}
    for f in sorted(dets):
        d = dets[f] if not 60 <= f < 100 else Detections.empty()
        odo = Odometry(Pose2D(offsets[f - 1] * mpp, 0.0, 0.0))  # plants move down = robot moves forward
        t = tr.update(d, odometry=odo)
        if len(d) and "gt_id" in d.data:
            real = t.det_index >= 0
            for g, i in zip(d.data["gt_id"][t.det_index[real]], t.ids[real], strict=True):
                seen.setdefault(int(g), set()).add(int(i))
    assert all(len(v) == 1 for v in seen.values()), seen


def test_ids_are_never_reused_and_counters_are_per_instance():
    field = make_field(seed=6)
    dets = detections(ground_truth(field, forward(80)))
    a, b = FieldMapTracker(), FieldMapTracker()
    ids_a = set()
    for f in sorted(dets):
        ta = a.update(dets[f])
        ids_a |= set(ta.ids.tolist())
        b.update(dets[f])
    assert min(ids_a) == 1
    assert b.state_dict()["next_id"] == a.state_dict()["next_id"]  # b counted on its own from 1


def test_border_cut_boxes_do_not_move_the_map():
    # a plant sliding out at the bottom: its cut box must not drag the mapped centre with it
    field = make_field(seed=7)
    dets = detections(ground_truth(field, forward(70)))
    tr = FieldMapTracker()
    first_full: dict[int, np.ndarray] = {}
    for f in sorted(dets):
        t = tr.update(dets[f])
        for i, xy, box in zip(t.ids, t.xy_field_m, t.xyxy, strict=True):
            if box[3] < 1070 and box[1] > 10:
                first_full.setdefault(int(i), xy.copy())
    m = tr.map
    for r in m.confirmed_rows():
        i = int(m.ids[r])
        if i in first_full:
            assert np.linalg.norm(m.xy_field_m[r] - first_full[i]) < 0.01, i


def test_state_dict_round_trip_continues_identically():
    field = make_field(seed=8)
    dets = detections(ground_truth(field, back_and_forth()), ReplayNoise(2.0, 0.03, 0.03, 0.2), seed=1)
    frames = sorted(dets)
    ref = FieldMapTracker()
    out_ref = [ref.update(dets[f]) for f in frames]
    a = FieldMapTracker()
    for f in frames[:100]:
        a.update(dets[f])
    b = FieldMapTracker()
    b.load_state_dict(a.state_dict(), resume_sigma_m=None)
    for k, f in enumerate(frames[100:], start=100):
        t = b.update(dets[f])
        np.testing.assert_array_equal(t.ids, out_ref[k].ids)
        np.testing.assert_allclose(t.xyxy, out_ref[k].xyxy, atol=1e-9)


def test_relocalize_finds_an_irregular_constellation_and_refuses_a_periodic_one():
    rng = np.random.default_rng(0)
    xs = np.arange(0, 6.0, 0.32)
    irregular = np.column_stack([np.concatenate([xs, xs]) + rng.normal(0, 0.03, 2 * len(xs)),
                                 np.repeat([-0.15, 0.15], len(xs))])
    truth = Pose2D(2.5, 0.02, 0.01)
    view = irregular[(irregular[:, 0] > 2.0) & (irregular[:, 0] < 3.2)]
    det = truth.inverse().apply(view)
    res = relocalize(det, irregular, Pose2D(2.2, 0.0, 0.0), search_radius_m=0.6, tol_m=0.015)
    assert res.ok and abs(res.T_field_robot.x_m - 2.5) < 0.01
    periodic = np.column_stack([np.concatenate([xs, xs]), np.repeat([-0.15, 0.15], len(xs))])
    view = periodic[(periodic[:, 0] > 2.0) & (periodic[:, 0] < 3.2)]
    res = relocalize(truth.inverse().apply(view), periodic, Pose2D(2.2, 0.0, 0.0), search_radius_m=0.6)
    assert not res.ok and res.reason == "ambiguous"


def test_rigid_fit_recovers_a_transform():
    rng = np.random.default_rng(1)
    src = rng.normal(size=(10, 2))
    T = Pose2D(0.3, -0.2, 0.4)
    est = fit_rigid_2d(src, T.apply(src))
    assert est.as_tuple() == pytest.approx(T.as_tuple(), abs=1e-9)


def test_image_egomotion_recovers_a_ground_shift():
    rng = np.random.default_rng(2)
    cam = Camera.nadir()
    big = (rng.random((1400, 1100)) * 255).astype(np.uint8)
    big = np.dstack([big] * 3)
    import cv2

    big = cv2.GaussianBlur(big, (0, 0), 3)
    vo = ImageEgoMotion(cam)
    shift_px = 16  # the ground moves down the image: the robot drove forward
    vo.update(np.ascontiguousarray(big[100:1180, 100:910]))
    res = vo.update(np.ascontiguousarray(big[100 - shift_px:1180 - shift_px, 100:910]))
    assert res.ok
    assert res.T_prev_curr.x_m == pytest.approx(shift_px * cam.metres_per_pixel(), abs=0.002)
    assert abs(res.T_prev_curr.y_m) < 0.002 and abs(res.T_prev_curr.yaw_rad) < 0.005


def test_odometry_delta():
    a = Odometry(Pose2D(1.0, 2.0, math.pi / 2))
    b = Odometry(Pose2D(1.0, 2.5, math.pi / 2))
    d = odometry_delta(a, b)
    assert d.ok and d.T_prev_curr.x_m == pytest.approx(0.5) and abs(d.T_prev_curr.y_m) < 1e-12
    assert not odometry_delta(None, b).ok


@pytest.mark.data
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_lettucemot_bf1_replay_meets_the_floors(seed):
    gt = read_mot(shared_data("lettucemot", "BF1", "gt.txt"))
    n = gt.max_frame()
    dets = replay_detections(gt, ReplayNoise(3.0, 0.05, 0.05, 0.3), seed, num_frames=n)
    m = evaluate_mot(gt, run_tracker(FieldMapTracker(), dets), num_frames=n)
    assert m.spray.duplicates == 0
    assert m.idf1 >= 97.0
    assert m.hota >= 85.0


def test_any_heading_search_finds_a_turned_robot_and_refuses_symmetric_rows():
    rng = np.random.default_rng(3)
    pts = rng.uniform([0, -0.5], [4, 0.5], (40, 2))  # an irregular scatter of plants
    truth = Pose2D(2.0, 0.1, 2.4)  # the robot came back turned by more than 130 degrees
    view = pts[np.linalg.norm(pts - [2.0, 0.1], axis=1) < 0.6]
    res = relocalize_any_heading(truth.inverse().apply(view), pts, (1.0, 0.0), search_radius_m=4.0, tol_m=0.01)
    assert res.ok
    assert res.T_field_robot.as_tuple() == pytest.approx(truth.as_tuple(), abs=1e-6)
    xs = np.arange(0, 4.0, 0.3)
    rows = np.column_stack([np.concatenate([xs, xs]), np.repeat([-0.15, 0.15], len(xs))])
    view = rows[np.abs(rows[:, 0] - 2.0) < 0.5]
    res = relocalize_any_heading(truth.inverse().apply(view), rows, (1.0, 0.0), search_radius_m=4.0)
    assert not res.ok and res.reason == "ambiguous"


@pytest.mark.data
@pytest.mark.parametrize(
    "trajectory, floors",
    [("reversed", True), ("late_start", True), ("mirror_y", True), ("stops", True), ("sub2", False),
     ("zigzag", True)],
)
def test_other_trajectories_of_bf1_keep_one_id_per_plant(trajectory, floors):
    # trajectories made from the real one (a report seed: never tuned on); at the recorded frame rate the
    # issue's floors hold, at twice the speed (sub2) only the spray-once promise is asserted
    from rowsight.sim.trajectories import standard_trajectories

    gt = read_mot(shared_data("lettucemot", "BF1", "gt.txt"))
    traj = standard_trajectories(gt, (810, 1080), gt.max_frame())[trajectory]
    dets = replay_detections(traj.gt, ReplayNoise(3.0, 0.05, 0.05, 0.3), 7, traj.image_size, traj.num_frames)
    cam = Camera.nadir(width_px=traj.image_size[0], height_px=traj.image_size[1])
    m = evaluate_mot(traj.gt, run_tracker(FieldMapTracker(camera=cam), dets), num_frames=traj.num_frames)
    assert m.spray.duplicates == 0 and m.spray.merged_ids == 0
    if floors:
        assert m.idf1 >= 97.0 and m.hota >= 85.0
