"""Ground truth: boxes hold the plants, ids persist, revisits see the same ids, boxes match the pixels."""

from __future__ import annotations

import numpy as np
import pytest

from rowsight.sim.topdown import CROP
from tests.sim.conftest import cached_run, small_sim


@pytest.mark.parametrize("scenario", ["straight", "back-and-forth", "stop-and-go", "leave-reenter"])
def test_projected_plant_centre_lies_in_its_box(scenario: str) -> None:
    run = cached_run(scenario)
    cam, plants = run.camera, run.plants
    W, H = cam.intrinsics.width_px, cam.intrinsics.height_px
    checked = 0
    for i in range(0, len(run), 7):
        t = run.truth(i)
        rows = np.array([plants.index_of(int(pid)) for pid in t.ids], dtype=np.int64)
        if len(rows) == 0:
            continue
        xy_robot = t.T_field_robot.inverse().apply(plants.xy_field_m[rows])
        uv = cam.ground_to_pixel(xy_robot) + 0.5  # pixel-edge convention, like the boxes
        full = t.visibility > 0.999
        inside = (
            (uv[:, 0] >= t.xyxy[:, 0])
            & (uv[:, 0] <= t.xyxy[:, 2])
            & (uv[:, 1] >= t.xyxy[:, 1])
            & (uv[:, 1] <= t.xyxy[:, 3])
        )
        assert inside[full].all()
        assert np.all(t.xyxy[:, [0, 2]] >= 0) and np.all(t.xyxy[:, [0, 2]] <= W)
        assert np.all(t.xyxy[:, [1, 3]] >= 0) and np.all(t.xyxy[:, [1, 3]] <= H)
        assert np.all((t.visibility > 0) & (t.visibility <= 1))
        # Fully visible crop boxes are about the size of the leaf disc.
        r_px = plants.radius_m[rows] / cam.metres_per_pixel()
        w = t.xyxy[:, 2] - t.xyxy[:, 0]
        crop = full & (t.class_ids == CROP)
        assert np.all(w[crop] <= 2 * r_px[crop] + 1.5) and np.all(w[crop] >= 1.6 * r_px[crop])
        checked += int(full.sum())
    assert checked > 10


def test_ids_are_persistent_and_unique_per_frame(straight_run) -> None:
    first_seen: dict[int, tuple[float, float]] = {}
    plants = straight_run.plants
    for i in range(len(straight_run)):
        t = straight_run.truth(i)
        assert len(set(t.ids.tolist())) == len(t.ids)
        for pid in t.ids.tolist():
            k = plants.index_of(pid)
            first_seen.setdefault(pid, (plants.x_field_m[k], plants.y_field_m[k]))
            assert first_seen[pid] == (plants.x_field_m[k], plants.y_field_m[k])
    crop_ids = plants.ids[plants.class_ids == CROP]
    assert np.all(np.diff(crop_ids) > 0) and crop_ids[0] == 1  # crops are 1… in order of x


def test_partially_visible_plants_are_listed_with_their_visible_fraction(straight_run) -> None:
    vis = np.concatenate([straight_run.truth(i).crops().visibility for i in range(len(straight_run))])
    assert np.any(vis < 0.5) and np.any(vis == 1.0)


def test_back_and_forth_sees_the_same_plants_again() -> None:
    run = cached_run("back-and-forth")
    v = run.trajectory.speed_mps
    turn = int(np.flatnonzero(v < 0)[0])
    before = {pid for i in range(turn) for pid in run.truth(i).crops().ids.tolist()}
    after = {pid for i in range(turn, len(run)) for pid in run.truth(i).crops().ids.tolist()}
    assert len(before) >= 10
    assert len(before & after) >= 0.8 * len(before)  # reversing past the start sees (nearly) all again
    assert run.trajectory.x_m[-1] < run.trajectory.x_m[0]  # ends behind where it started


def test_leave_reenter_has_a_gap_without_crops_then_revisits_and_finds_new_plants() -> None:
    run = cached_run("leave-reenter")
    counts = np.array([len(run.truth(i).crops()) for i in range(len(run))])
    empty = np.flatnonzero(counts == 0)
    assert len(empty) >= 30
    gap0, gap1 = int(empty[0]), int(empty[-1])
    assert np.all(counts[gap0 : gap1 + 1] == 0)  # one contiguous stretch
    before = {pid for i in range(gap0) for pid in run.truth(i).crops().ids.tolist()}
    after = {pid for i in range(gap1 + 1, len(run)) for pid in run.truth(i).crops().ids.tolist()}
    assert len(before & after) >= 5  # previously seen plants reappear with the same ids
    assert len(after - before) >= 3  # and new ones further along the row


def test_boxes_are_the_bounding_boxes_of_the_rendered_leaves() -> None:
    """On the noise-free ground image, the green pixels of each isolated crop fill its box."""
    sim = small_sim(width_px=405, height_px=540, fx_px=640.0, weed_density_per_m2=0.0)
    run = sim.run("straight", seed=5, frames=3)
    img = run.ground_image(1).astype(np.int32)
    b, g, r = img[..., 0], img[..., 1], img[..., 2]
    green = (2 * g - r - b) > 40
    t = run.truth(1).crops()
    checked = 0
    for box, vis in zip(t.xyxy, t.visibility, strict=True):
        if vis < 1.0:
            continue
        x1, y1, x2, y2 = box
        pad = 6
        c0, r0 = max(int(x1) - pad, 0), max(int(y1) - pad, 0)
        sub = green[r0 : int(np.ceil(y2)) + pad, c0 : int(np.ceil(x2)) + pad]
        ys, xs = np.nonzero(sub)
        found = np.array([xs.min() + c0, ys.min() + r0, xs.max() + 1 + c0, ys.max() + 1 + r0])
        assert np.abs(found - box).max() <= 1.5, (found, box)
        checked += 1
    assert checked >= 3


def test_truth_as_detections(straight_run) -> None:
    t = straight_run.truth(0)
    d = t.as_detections()
    assert len(d) == len(t)
    np.testing.assert_array_equal(d.data["id"], t.ids)
    assert set(d.class_ids.tolist()) <= {0, 1}
