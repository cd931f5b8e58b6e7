"""Spray-once counts: per-plant tracker ids under per-frame Hungarian matching at IoU ≥ 0.5."""

from __future__ import annotations

import numpy as np
import pytest

from rowsight.core.errors import InputError
from rowsight.eval.spray_once import SprayOnceCounts, spray_once_counts
from rowsight.io.mot import MotRecords

SIDE_PX = 40.0


def records(rows: list[tuple[float, ...]]) -> MotRecords:
    """Rows ``(frame, id, cx, cy)`` → square boxes of side ``SIDE_PX`` (pixels)."""
    if not rows:
        return MotRecords.empty()
    a = np.asarray(rows, dtype=float)
    h = SIDE_PX / 2
    xyxy = np.column_stack([a[:, 2] - h, a[:, 3] - h, a[:, 2] + h, a[:, 3] + h])
    return MotRecords(a[:, 0], a[:, 1], xyxy, np.ones(len(a)), np.ones(len(a)), np.ones(len(a)))


def plant(pid: int, x: float, frames: range | list[int], *, dx: float = 0.0) -> list[tuple[float, ...]]:
    """A plant at column *x* (px) moving 15 px/frame down the image, optionally shifted by *dx* px."""
    return [(f, pid, x + dx, 10.0 + 15.0 * f) for f in frames]


ALL = range(1, 21)
TWO = plant(1, 100, ALL) + plant(2, 300, ALL)

FIELDS = ("plants", "sprayed_once", "sprayed_multiple", "duplicates", "missed", "merged_ids", "lost_to_merged_ids")
SWITCH = plant(11, 100, range(1, 11)) + plant(13, 100, range(11, 21)) + plant(12, 300, ALL)
REENTRY_GT = plant(1, 100, [*range(1, 9), *range(14, 21)]) + plant(2, 300, ALL)
REENTRY_TR = plant(11, 100, range(1, 9)) + plant(21, 100, range(14, 21)) + plant(12, 300, ALL)
HANDOVER_GT = plant(1, 100, range(1, 11)) + plant(2, 300, range(11, 21))
HANDOVER_TR = plant(7, 100, range(1, 11)) + plant(7, 300, range(11, 21))
OFFSET = plant(11, 100, ALL, dx=20) + plant(12, 300, ALL)
# five plants coming into view one after another (columns 60 px apart), every one given the same id 9
STAGGERED_GT = [r for k in range(5) for r in plant(k + 1, 60 + 60 * k, range(1 + 3 * k, 9 + 3 * k))]
STAGGERED_TR = [(f, 9, *xy) for f, _, *xy in STAGGERED_GT]
CASES = {
    # name: (gt rows, track rows, expected FIELDS)
    "perfect": (TWO, plant(11, 100, ALL) + plant(12, 300, ALL), (2, 2, 0, 0, 0, 0, 0)),
    "id switch halfway": (TWO, SWITCH, (2, 1, 1, 1, 0, 0, 0)),
    "re-entry with a new id": (REENTRY_GT, REENTRY_TR, (2, 1, 1, 1, 0, 0, 0)),
    "one id over two plants (hand-over)": (HANDOVER_GT, HANDOVER_TR, (2, 1, 0, 0, 1, 1, 1)),
    "ids swap between two plants": (TWO, plant(7, 100, range(1, 11)) + plant(7, 300, range(11, 21))
                                    + plant(8, 300, range(1, 11)) + plant(8, 100, range(11, 21)),
                                    (2, 2, 0, 0, 0, 2, 0)),
    "an id jumps onto a plant with its own id": (TWO, plant(7, 100, range(1, 11)) + plant(7, 300, range(11, 21))
                                                 + plant(8, 300, range(1, 11)), (2, 2, 0, 0, 0, 1, 0)),
    "one id on every plant, one after another": (STAGGERED_GT, STAGGERED_TR, (5, 1, 0, 0, 4, 1, 4)),
    "one id on both plants in the same frames": (TWO, plant(7, 100, ALL) + plant(7, 300, ALL),
                                                 (2, 1, 0, 0, 1, 1, 1)),
    "three ids on one plant": (plant(1, 100, ALL), plant(5, 100, range(1, 6)) + plant(6, 100, range(6, 12))
                               + plant(8, 100, range(12, 21)), (1, 0, 1, 2, 0, 0, 0)),
    "empty tracks": (TWO, [], (2, 0, 0, 0, 2, 0, 0)),
    "boxes too far off (IoU 1/3)": (TWO, OFFSET, (2, 1, 0, 0, 1, 0, 0)),
    "no ground truth": ([], plant(11, 100, ALL), (0, 0, 0, 0, 0, 0, 0)),
}


@pytest.mark.parametrize("name", list(CASES))
def test_counts_table(name: str) -> None:
    gt_rows, tr_rows, expected = CASES[name]
    c = spray_once_counts(records(gt_rows), records(tr_rows))
    assert dict(zip(FIELDS, (getattr(c, k) for k in FIELDS), strict=True)) == dict(
        zip(FIELDS, expected, strict=True))
    assert c.sprayed_once + c.sprayed_multiple + c.missed == c.plants


def test_details_name_the_ids() -> None:
    gt_rows, tr_rows, _ = CASES["id switch halfway"]
    c = spray_once_counts(records(gt_rows), records(tr_rows))
    assert c.ids_per_plant == {1: [11, 13], 2: [12]}
    gt_rows, tr_rows, _ = CASES["one id over two plants (hand-over)"]
    c = spray_once_counts(records(gt_rows), records(tr_rows))
    assert c.plants_per_merged_id == {7: [1, 2]}
    assert c.first_plant_per_merged_id == {7: 1}  # plant 2 gets nothing from id 7: the ledger holds it treated
    assert c.ids_per_plant == {1: [7], 2: [7]}


@pytest.mark.parametrize(("frames_2", "treated"), [
    (range(12, 21), 1),  # id 7 reaches plant 1 (frame 5) before plant 2
    (range(2, 21), 2),  # plant 2 first
    (range(5, 21), 1),  # both from frame 5: the lower plant id
])
def test_a_merged_id_treats_the_plant_it_covered_first(frames_2: range, treated: int) -> None:
    """Id 7 covers plant 1 from frame 5 and plant 2 from ``frames_2[0]`` (two boxes of id 7 in a frame)."""
    c = spray_once_counts(records(plant(1, 100, ALL) + plant(2, 300, ALL)),
                          records(plant(7, 100, range(5, 21)) + plant(7, 300, frames_2)))
    assert c.first_plant_per_merged_id == {7: treated}
    assert (c.sprayed_once, c.missed, c.lost_to_merged_ids) == (1, 1, 1)


@pytest.mark.parametrize(
    ("min_frames", "ids"),
    [(1, [11, 13]), (2, [11, 13]), (3, [11]), (21, [])],
)
def test_min_frames_ignores_brief_matches(min_frames: int, ids: list[int]) -> None:
    """Id 13 holds plant 1 for two frames only; id 11 for the other eighteen."""
    tracks = plant(11, 100, [*range(1, 10), *range(12, 21)]) + plant(13, 100, [10, 11])
    c = spray_once_counts(records(plant(1, 100, ALL)), records(tracks), min_frames=min_frames)
    assert c.ids_per_plant[1] == ids
    assert c.missed == (1 if not ids else 0)


@pytest.mark.parametrize(("iou_threshold", "matched"), [(0.3, True), (0.5, False)])
def test_iou_threshold_gates_matches(iou_threshold: float, matched: bool) -> None:
    """A 20 px shift of a 40 px box gives IoU 1/3."""
    c = spray_once_counts(records(plant(1, 100, ALL)), records(plant(11, 100, ALL, dx=20)),
                          iou_threshold=iou_threshold)
    assert c.sprayed_once == int(matched)


def test_matching_is_one_to_one_per_frame() -> None:
    """Two tracker boxes on one plant: only the better one matches; the other id never counts."""
    tracks = plant(11, 100, ALL) + plant(12, 100, ALL, dx=8)  # IoU 1 and 0.67
    c = spray_once_counts(records(plant(1, 100, ALL)), records(tracks))
    assert c.ids_per_plant == {1: [11]}


def test_repeated_rows_and_negative_ids_change_nothing() -> None:
    gt_rows, tr_rows, _ = CASES["id switch halfway"]
    clean = spray_once_counts(records(gt_rows), records(tr_rows))
    noisy_gt = records([*gt_rows, gt_rows[3]])
    noisy_tr = records([*tr_rows, tr_rows[5], (4, -1, 300, 70)])
    assert spray_once_counts(noisy_gt, noisy_tr) == clean


@pytest.mark.parametrize("kwargs", [{"iou_threshold": 0.0}, {"iou_threshold": 1.5}, {"min_frames": 0},
                                    {"min_frames": 1.5}])
def test_bad_parameters_are_input_errors(kwargs: dict) -> None:
    with pytest.raises(InputError):
        spray_once_counts(records(TWO), records(TWO), **kwargs)


def test_combine_sums_counts() -> None:
    a = spray_once_counts(*(records(r) for r in CASES["id switch halfway"][:2]))
    b = spray_once_counts(*(records(r) for r in CASES["empty tracks"][:2]))
    h = spray_once_counts(*(records(r) for r in CASES["one id over two plants (hand-over)"][:2]))
    c = SprayOnceCounts.combine([a, b, h])
    assert (c.plants, c.sprayed_once, c.duplicates, c.missed, c.merged_ids, c.lost_to_merged_ids) == (6, 2, 1, 3, 1, 1)
    assert c.ids_per_plant == {}
    assert c.as_dict()["plants"] == 6
    assert a.sprayed_once_rate == 0.5
