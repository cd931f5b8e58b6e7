"""Box-level detection metrics: precision, recall and F1 at an IoU threshold."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass

import numpy as np

from rowsight.core.assignment import assign_max_matches
from rowsight.core.boxes import box_iou
from rowsight.core.detections import Detections
from rowsight.io.mot import MotRecords


@dataclass(frozen=True)
class DetectionMetrics:
    """Detection counts and rates over a sequence (boxes matched one-to-one at ``iou >= iou_threshold``)."""

    tp: int
    fp: int
    fn: int
    precision: float
    recall: float
    f1: float
    mean_iou: float
    frames: int
    iou_threshold: float

    def as_dict(self) -> dict[str, float | int]:
        return asdict(self)


def evaluate_detections(
    gt: MotRecords,
    detections: Mapping[int, Detections],
    iou_threshold: float = 0.5,
    min_visibility: float = 0.0,
) -> DetectionMetrics:
    """Match detections to ground-truth boxes frame by frame (Hungarian on ``1 − IoU``).

    Args:
        gt: Ground truth; frames are 1-based.
        detections: Detections keyed by 1-based frame number. Frames absent from the mapping are
            not evaluated (their ground truth does not count as missed).
        iou_threshold: Minimum IoU for a match. Raising it demands tighter boxes.
        min_visibility: Ground-truth boxes less visible than this (MOT column 9, when ≥ 0) are ignored:
            neither required (no false negative) nor penalised when detected (no false positive).

    Returns:
        Totals over all evaluated frames.
    """
    by_frame = gt.by_frame()
    tp = fp = fn = 0
    ious: list[float] = []
    for frame, det in detections.items():
        rows = by_frame.get(int(frame), np.zeros(0, dtype=np.int64))
        g = gt.xyxy[rows]
        vis = gt.visibility[rows]
        ignore = (vis >= 0) & (vis < min_visibility)
        iou = box_iou(g, det.xyxy)
        a = assign_max_matches(1.0 - iou, max_cost=1.0 - iou_threshold)
        matched_ignored = ignore[a.rows]
        tp += int((~matched_ignored).sum())
        ious.extend(iou[a.rows[~matched_ignored], a.cols[~matched_ignored]].tolist())
        fn += int((~ignore[a.unmatched_rows]).sum())
        # unmatched detections that overlap an ignored GT box are not false positives
        um = a.unmatched_cols
        if len(um) and ignore.any():
            overlap_ignored = (iou[ignore][:, um] >= iou_threshold).any(axis=0)
            um = um[~overlap_ignored]
        fp += len(um)
    precision = tp / (tp + fp) if tp + fp else 1.0
    recall = tp / (tp + fn) if tp + fn else 1.0
    f1 = 2 * precision * recall / (precision + recall) if precision + recall else 0.0
    return DetectionMetrics(
        tp, fp, fn, precision, recall, f1, float(np.mean(ious)) if ious else 0.0, len(detections), iou_threshold
    )
