"""Replay ground truth as noisy detections, to test trackers without a detector.

:func:`replay_detections` turns ground-truth boxes (:class:`rowsight.io.mot.MotRecords`, e.g. a
LettuceMOT ``gt.txt``) into per-frame :class:`~rowsight.core.detections.Detections` with the errors a
real detector makes: centre jitter, size jitter, missed plants, false positives and whole frames lost.
The run is deterministic per seed, and frame ``f`` draws from its own stream (seeded by ``(seed, f)``),
so a frame's detections do not depend on how many frames are replayed.

Detection scores carry no information: true and false detections alike draw them uniformly from
``[0.5, 1.0]``. Each detection has a ``"gt_id"`` data column: the ground-truth id it came from, or -1
for a false positive (for tests and analysis; trackers must not use it).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from rowsight.core.boxes import clip_boxes
from rowsight.core.detections import Detections
from rowsight.core.tracks import Tracks
from rowsight.io.mot import MotRecords, tracks_to_mot

_SCORE_RANGE = (0.5, 1.0)


@dataclass(frozen=True)
class ReplayNoise:
    """Detector errors to simulate.

    Attributes:
        jitter_px: Standard deviation (pixels) of the Gaussian error added to each box centre, per axis.
        size_jitter: Standard deviation of the relative Gaussian error of each box's width and height
            (independently): 0.05 scales a side by ``1 + N(0, 0.05)``.
        drop_rate: Probability that a ground-truth box is missed, independently per box and frame.
        fp_per_frame: Mean number of false positives per frame (Poisson), placed uniformly in the image
            with the size of a random ground-truth box.
        frame_drop_rate: Probability that a whole frame has no detections at all (a lost frame).
    """

    jitter_px: float = 3.0
    size_jitter: float = 0.05
    drop_rate: float = 0.05
    fp_per_frame: float = 0.3
    frame_drop_rate: float = 0.0

    def __post_init__(self) -> None:
        for name in ("jitter_px", "size_jitter", "fp_per_frame"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"ReplayNoise.{name} must be >= 0")
        for name in ("drop_rate", "frame_drop_rate"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"ReplayNoise.{name} must be in [0, 1]")


def replay_detections(
    gt: MotRecords,
    noise: ReplayNoise,
    seed: int,
    image_size: tuple[int, int] = (810, 1080),
    num_frames: int | None = None,
) -> dict[int, Detections]:
    """Noisy detections for every frame of a ground truth.

    Args:
        gt: Ground-truth boxes (1-based frames, pixels).
        noise: The errors to simulate.
        seed: Random seed; the same seed gives the same detections.
        image_size: ``(width, height)`` in pixels; boxes are clipped to it and boxes left empty by the
            clipping are dropped.
        num_frames: Frames to produce, ``1..num_frames``; default the last frame of *gt*.

    Returns:
        ``{frame: Detections}`` for every frame ``1..num_frames`` (empty ``Detections`` where there are
        none), with a ``"gt_id"`` column.
    """
    width, height = int(image_size[0]), int(image_size[1])
    last = gt.max_frame() if num_frames is None else int(num_frames)
    rows_of = gt.by_frame()
    sizes = gt.xyxy[:, 2:] - gt.xyxy[:, :2]
    if len(sizes) == 0:
        sizes = np.array([[0.1 * width, 0.1 * height]])
    out: dict[int, Detections] = {}
    for frame in range(1, last + 1):
        rng = np.random.default_rng([int(seed), frame])
        rows = rows_of.get(frame, np.zeros(0, dtype=np.int64))
        # Draw every random number of the frame in a fixed order, whatever is kept afterwards.
        lost = rng.random() < noise.frame_drop_rate
        box = gt.xyxy[rows]
        keep = rng.random(len(rows)) >= noise.drop_rate
        centre = (box[:, :2] + box[:, 2:]) / 2 + rng.normal(0.0, noise.jitter_px, (len(rows), 2))
        scale = np.maximum(1.0 + rng.normal(0.0, noise.size_jitter, (len(rows), 2)), 0.05)
        wh = (box[:, 2:] - box[:, :2]) * scale
        n_fp = int(rng.poisson(noise.fp_per_frame))
        fp_wh = sizes[rng.integers(0, len(sizes), n_fp)] * np.maximum(
            1.0 + rng.normal(0.0, noise.size_jitter, (n_fp, 2)), 0.05
        )
        fp_centre = rng.random((n_fp, 2)) * np.array([width, height])
        scores = rng.uniform(*_SCORE_RANGE, len(rows) + n_fp)
        if lost:
            out[frame] = Detections.empty().with_data(gt_id=np.zeros(0, dtype=np.int64))
            continue
        xyxy = np.concatenate(
            [
                np.column_stack([centre - wh / 2, centre + wh / 2])[keep],
                np.column_stack([fp_centre - fp_wh / 2, fp_centre + fp_wh / 2]),
            ]
        )
        ids = np.concatenate([gt.ids[rows][keep], np.full(n_fp, -1)]).astype(np.int64)
        score = np.concatenate([scores[: len(rows)][keep], scores[len(rows) :]])
        xyxy = clip_boxes(xyxy, width, height)
        visible = (xyxy[:, 2] > xyxy[:, 0]) & (xyxy[:, 3] > xyxy[:, 1])
        out[frame] = Detections(
            xyxy[visible],
            scores=score[visible],
            class_ids=np.zeros(int(visible.sum()), dtype=np.int64),
            data={"gt_id": ids[visible]},
        )
    return out


class _Updatable(Protocol):
    def update(self, detections: Detections) -> Tracks: ...


def run_tracker(tracker: _Updatable, detections: Mapping[int, Detections]) -> MotRecords:
    """Feed the frames of *detections* to ``tracker.update`` in frame order; the tracks as MOT rows.

    Any object with ``update(detections) -> Tracks`` works (every :class:`rowsight.track.Tracker`).
    """
    return tracks_to_mot({f: tracker.update(detections[f]) for f in sorted(detections)})
