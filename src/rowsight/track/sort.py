"""SORT: Kalman prediction, IoU cost and Hungarian assignment (Bewley et al., 2016).

An image-plane baseline. Each track is a constant-velocity box filter (:mod:`rowsight.track.kalman`);
every frame the filters predict, the predicted boxes are matched to the detections on IoU
(:func:`rowsight.core.boxes.box_iou`, :func:`rowsight.track.assignment.assign`), matched filters are
corrected, unmatched detections start new tracks, and tracks unmatched for more than ``max_age`` frames
are dropped. As in the reference implementation, a track is reported only in frames where it was
matched, and only once it has been matched ``min_hits`` frames in a row (or during the first
``min_hits`` frames of the run); the reported box is the corrected filter box.

Differences from the reference code: ids come from a per-instance counter starting at 1 (the reference
uses a class-wide counter), and the assignment (:func:`~rowsight.track.assignment.assign` on
``-IoU`` gated at ``-iou_threshold``) maximises the IoU of the kept pairs, with a pair kept only when
``IoU >= iou_threshold``, where the reference maximises the IoU over all pairs and then drops the weak
ones; the two differ only in rare crowded configurations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rowsight.core.assignment import assign
from rowsight.core.boxes import box_iou
from rowsight.core.camera import Camera
from rowsight.core.detections import Detections
from rowsight.core.frame import Odometry
from rowsight.core.tracks import Tracks
from rowsight.track.base import TRACKERS
from rowsight.track.kalman import BoxKalman


@dataclass(frozen=True)
class SortTrackerConfig:
    """Settings of :class:`SortTracker` (mirrors its constructor, less ``camera``)."""

    max_age: int = 1
    min_hits: int = 3
    iou_threshold: float = 0.3


@TRACKERS.register("sort", config=SortTrackerConfig)
class SortTracker:
    """Simple Online and Realtime Tracking in the image plane.

    Args:
        camera: Accepted for the common tracker interface; unused.
        max_age: Frames a track survives without a match. Raising it bridges missed detections (at the
            cost of ghosts following plants that left); 1 is SORT's default.
        min_hits: Consecutive matched frames before a track is reported. Raising it suppresses
            one-frame false positives but hides new plants longer.
        iou_threshold: Least IoU between a predicted box and a detection for them to match. Lowering
            it follows faster motion; raising it avoids swapping neighbours.
    """

    def __init__(
        self,
        camera: Camera | None = None,
        max_age: int = 1,
        min_hits: int = 3,
        iou_threshold: float = 0.3,
    ) -> None:
        if max_age < 0 or min_hits < 0:
            raise ValueError("max_age and min_hits must be >= 0")
        if not 0.0 <= iou_threshold <= 1.0:
            raise ValueError("iou_threshold must be in [0, 1]")
        self.camera = camera
        self.max_age = int(max_age)
        self.min_hits = int(min_hits)
        self.iou_threshold = float(iou_threshold)
        self._kf = BoxKalman()
        self._ids = np.zeros(0, dtype=np.int64)
        self._time_since_update = np.zeros(0, dtype=np.int64)
        self._hit_streak = np.zeros(0, dtype=np.int64)
        self._next_id = 1
        self._frame_count = 0

    def update(
        self,
        detections: Detections,
        image: NDArray[np.uint8] | None = None,
        odometry: Odometry | None = None,
        t_s: float | None = None,
    ) -> Tracks:
        """Associate this frame's detections with the tracks; see :class:`rowsight.track.base.Tracker`.

        Returns:
            The confirmed tracks matched in this frame, with ``det_index`` set and the corrected boxes.
        """
        self._frame_count += 1
        kf = self._kf
        predicted = kf.predict()
        # A predicted frame breaks the hit streak of tracks that were not matched last frame.
        self._hit_streak[self._time_since_update > 0] = 0
        self._time_since_update += 1

        boxes = detections.xyxy
        result = assign(-box_iou(predicted, boxes), max_cost=-self.iou_threshold)
        rows, cols = result.rows, result.cols
        kf.update(rows, boxes[cols])
        self._time_since_update[rows] = 0
        self._hit_streak[rows] += 1

        new = result.unmatched_cols
        det_of_track = np.full(len(self._ids), -1, dtype=np.int64)
        det_of_track[rows] = cols
        if len(new):
            kf.add(boxes[new])
            n_new = len(new)
            self._ids = np.concatenate([self._ids, np.arange(self._next_id, self._next_id + n_new)])
            self._next_id += n_new
            self._time_since_update = np.concatenate([self._time_since_update, np.zeros(n_new, np.int64)])
            self._hit_streak = np.concatenate([self._hit_streak, np.zeros(n_new, np.int64)])
            det_of_track = np.concatenate([det_of_track, new])

        report = (self._time_since_update < 1) & (
            (self._hit_streak >= self.min_hits) | (self._frame_count <= self.min_hits)
        )
        out = np.flatnonzero(report)
        tracks = Tracks(
            ids=self._ids[out],
            xyxy=kf.boxes(out),
            scores=detections.scores[det_of_track[out]],
            det_index=det_of_track[out],
            class_ids=detections.class_ids[det_of_track[out]],  # reported tracks are matched this frame
        )

        alive = self._time_since_update <= self.max_age
        if not alive.all():
            kf.keep(alive)
            self._ids = self._ids[alive]
            self._time_since_update = self._time_since_update[alive]
            self._hit_streak = self._hit_streak[alive]
        return tracks
