"""Spray-once counts: how many tracker ids each ground-truth plant received.

A sprayer treats a plant once per tracker id it sees on it (the LettuceTrack paper): a plant that
leaves the image and comes back under a new id is sprayed twice, one id that jumps from plant to plant
leaves the second plant unsprayed (the ledger already holds that id as treated). HOTA and IDF1 fold these
failures into one score; this module counts them per plant.

Rules (the matching, steps 1–2, is one frame at a time, independent of ids and of every other frame):

1. IoU between every ground-truth box and every tracker box of the frame (``rowsight.core.boxes.box_iou``).
2. Pairs with ``IoU < iou_threshold`` are forbidden; among the rest the Hungarian algorithm
   (``rowsight.core.assignment.assign_max_matches``, i.e. ``scipy.optimize.linear_sum_assignment`` on ``1 − IoU``)
   picks the one-to-one assignment with the most pairs and, among those, the largest total IoU. With the
   default 0.5 this is the gate TrackEval's CLEAR metrics and MOTChallenge preprocessing use.
3. A tracker id *covers* a plant when it was matched to it in at least ``min_frames`` frames.
4. A *merged* id covers two or more plants. The sprayer treats each id once, so a merged id treats only
   the **first** plant it covered: the one it was first matched to (earliest frame; ties to the lowest
   plant id); the ledger marks the others as already treated and they get nothing from it. The ids that
   *treat* a plant are its covering ids less the merged ids that went to another plant first.
5. Counts come from the treating ids: one → ``sprayed_once``, two or more → ``sprayed_multiple``, none →
   ``missed``. A tracker that gives every one of N plants the same id scores 1 sprayed once and N − 1
   missed (``lost_to_merged_ids``: missed plants that a merged id covered).

Rows with a negative id (detections, not tracks) are ignored on both sides. Repeated ``(frame, id)`` rows
do not change the result: a repeated ground-truth row can only add an unmatched box, a repeated tracker row
only another box of an id already seen in that frame.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rowsight.core.assignment import assign_max_matches
from rowsight.core.boxes import box_iou
from rowsight.core.errors import InputError
from rowsight.io.mot import MotRecords

_EPS = float(np.finfo(float).eps)


@dataclass(frozen=True)
class SprayOnceCounts:
    """Per-plant id coverage of one sequence (or several, see :meth:`combine`).

    Attributes:
        plants: Ground-truth plants (distinct ids ≥ 0).
        sprayed_once: Plants treated by exactly one tracker id (treated exactly once).
        sprayed_multiple: Plants treated by two or more tracker ids (treated again).
        duplicates: Extra treatments: the sum over plants of ``max(treating ids - 1, 0)``.
        missed: Plants no tracker id treats (never treated): covered by none, or only by merged ids that
            treated another plant first.
        merged_ids: Tracker ids covering two or more different plants (one id, several plants: the
            ledger marks the later plants as already treated).
        lost_to_merged_ids: The missed plants that some merged id covered (missed because of a merge).
        ids_per_plant: Ground-truth id → sorted tracker ids covering it, merged ones included (``[]`` when
            none). Empty in a combination of several sequences, where plant ids are not unique.
        plants_per_merged_id: Tracker id → sorted ground-truth ids, for the merged ids only. Empty in a
            combination of several sequences.
        first_plant_per_merged_id: Merged tracker id → the one plant it treats. Empty in a combination.
    """

    plants: int
    sprayed_once: int
    sprayed_multiple: int
    duplicates: int
    missed: int
    merged_ids: int
    lost_to_merged_ids: int = 0
    ids_per_plant: dict[int, list[int]] = field(default_factory=dict)
    plants_per_merged_id: dict[int, list[int]] = field(default_factory=dict)
    first_plant_per_merged_id: dict[int, int] = field(default_factory=dict)

    @property
    def sprayed_once_rate(self) -> float:
        """Fraction (0–1) of plants treated exactly once; 1.0 when there are no plants."""
        return self.sprayed_once / self.plants if self.plants else 1.0

    def as_dict(self) -> dict[str, Any]:
        """Plain ``dict`` (JSON-ready apart from integer keys of the detail maps)."""
        return {
            "plants": self.plants,
            "sprayed_once": self.sprayed_once,
            "sprayed_multiple": self.sprayed_multiple,
            "duplicates": self.duplicates,
            "missed": self.missed,
            "merged_ids": self.merged_ids,
            "lost_to_merged_ids": self.lost_to_merged_ids,
            "ids_per_plant": {k: list(v) for k, v in self.ids_per_plant.items()},
            "plants_per_merged_id": {k: list(v) for k, v in self.plants_per_merged_id.items()},
            "first_plant_per_merged_id": dict(self.first_plant_per_merged_id),
        }

    @staticmethod
    def combine(parts: Iterable[SprayOnceCounts]) -> SprayOnceCounts:
        """Sum the counts of several sequences; the per-id detail maps are left empty."""
        items = list(parts)
        return SprayOnceCounts(
            plants=sum(p.plants for p in items),
            sprayed_once=sum(p.sprayed_once for p in items),
            sprayed_multiple=sum(p.sprayed_multiple for p in items),
            duplicates=sum(p.duplicates for p in items),
            missed=sum(p.missed for p in items),
            merged_ids=sum(p.merged_ids for p in items),
            lost_to_merged_ids=sum(p.lost_to_merged_ids for p in items),
        )


def _match_frame(
    gt_xyxy: np.ndarray, tr_xyxy: np.ndarray, iou_threshold: float = 0.5
) -> tuple[np.ndarray, np.ndarray]:
    """One frame's one-to-one matching of ground-truth and tracker boxes.

    Args:
        gt_xyxy: ``(N, 4)`` ground-truth boxes, pixels.
        tr_xyxy: ``(M, 4)`` tracker boxes, pixels.
        iou_threshold: Smallest IoU (0–1] a matched pair may have. Raising it demands tighter boxes and
            turns loose matches into misses.

    Returns:
        ``(rows, cols)``: int arrays of equal length indexing *gt_xyxy* and *tr_xyxy*.
    """
    iou = box_iou(gt_xyxy, tr_xyxy)
    cost = np.where(iou > 0.0, 1.0 - iou, np.inf)  # boxes that do not touch never match
    a = assign_max_matches(cost, max_cost=1.0 - iou_threshold + _EPS)
    return a.rows, a.cols


def spray_once_counts(
    gt: MotRecords, tracks: MotRecords, iou_threshold: float = 0.5, min_frames: int = 1
) -> SprayOnceCounts:
    """Count, per ground-truth plant, the tracker ids that covered it (see the module docstring).

    Args:
        gt: Ground-truth rows (frame, plant id, box in pixels). Only ids ≥ 0 are plants.
        tracks: Tracker rows (frame, track id, box in pixels). Rows with ids < 0 are ignored.
        iou_threshold: Smallest IoU (0–1] for a ground-truth/tracker match in a frame. Raising it turns
            loose boxes into misses (more ``missed``, fewer ``duplicates``); lowering it lets an id that
            drifts onto a neighbour count for it (more ``merged_ids``).
        min_frames: Frames (≥ 1) an id must be matched to a plant before it counts as covering it.
            Raising it ignores brief spurious matches (fewer ``duplicates``/``merged_ids``) but can turn a
            briefly seen plant into a miss.

    Returns:
        The counts and per-plant detail.

    Raises:
        InputError: *iou_threshold* outside (0, 1] or *min_frames* < 1.
    """
    if not 0.0 < float(iou_threshold) <= 1.0:
        raise InputError("spray_once_counts", "iou_threshold in (0, 1]", repr(iou_threshold))
    if int(min_frames) != min_frames or min_frames < 1:
        raise InputError("spray_once_counts", "an integer min_frames >= 1", repr(min_frames))
    gt = gt.select(gt.ids >= 0)
    tracks = tracks.select(tracks.ids >= 0)
    plant_ids = np.unique(gt.ids)

    tr_rows = tracks.by_frame()
    matched: list[np.ndarray] = []  # (K, 3) frame, plant id, track id
    for frame, gi in gt.by_frame().items():
        ti = tr_rows.get(frame)
        if ti is None:
            continue
        r, c = _match_frame(gt.xyxy[gi], tracks.xyxy[ti], iou_threshold)
        if len(r):
            matched.append(np.column_stack([np.full(len(r), frame), gt.ids[gi[r]], tracks.ids[ti[c]]]))

    ids_per_plant: dict[int, list[int]] = {int(p): [] for p in plant_ids}
    plants_per_id: dict[int, list[tuple[int, int]]] = {}  # track id → (first matched frame, plant id)
    if matched:
        triples = np.unique(np.concatenate(matched), axis=0)  # one count per frame for each pair
        pairs, first, frames = np.unique(triples[:, 1:], axis=0, return_index=True, return_counts=True)
        for (plant, track), i, n in zip(pairs.tolist(), first.tolist(), frames.tolist(), strict=True):
            if n >= min_frames:
                ids_per_plant[plant].append(track)
                plants_per_id.setdefault(track, []).append((int(triples[i, 0]), plant))

    merged = {t: sorted(p for _, p in fp) for t, fp in sorted(plants_per_id.items()) if len(fp) >= 2}
    first_plant = {t: min(plants_per_id[t])[1] for t in merged}
    treating = {p: [t for t in ids if t not in merged or first_plant[t] == p] for p, ids in ids_per_plant.items()}
    n_ids = np.array([len(v) for v in treating.values()], dtype=np.int64)
    lost = sum(1 for p, ids in treating.items() if not ids and ids_per_plant[p])
    return SprayOnceCounts(
        plants=len(plant_ids),
        sprayed_once=int(np.sum(n_ids == 1)),
        sprayed_multiple=int(np.sum(n_ids >= 2)),
        duplicates=int(np.sum(np.maximum(n_ids - 1, 0))),
        missed=int(np.sum(n_ids == 0)),
        merged_ids=len(merged),
        lost_to_merged_ids=lost,
        ids_per_plant={k: sorted(v) for k, v in ids_per_plant.items()},
        plants_per_merged_id=merged,
        first_plant_per_merged_id=first_plant,
    )
