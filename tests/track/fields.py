"""Synthetic row-crop fields seen by a downward camera, for tracker tests.

Plants stand in lanes along the image's vertical axis at irregular spacing, so the neighbour geometry of
each plant is its own; the camera moves along the row by a given offset per frame (positive: plants move
down the image, as on LettuceMOT's forward pass).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rowsight.core.boxes import clip_boxes
from rowsight.core.detections import Detections
from rowsight.io.mot import MotRecords
from rowsight.sim.replay import ReplayNoise, replay_detections

IMAGE_SIZE = (810, 1080)


@dataclass(frozen=True)
class Field:
    """Plants of a field: ``(P,)`` ids (1-based), lanes, ``(P, 2)`` row positions ``(x, y)`` and sizes."""

    ids: NDArray[np.int64]
    lanes: NDArray[np.int64]
    xy: NDArray[np.float64]
    wh: NDArray[np.float64]


def make_field(
    plants_per_lane: int = 14,
    lanes_x: tuple[float, ...] = (230.0, 480.0),
    spacing_px: tuple[float, float] = (240.0, 320.0),
    seed: int = 0,
) -> Field:
    """Plants from the bottom of the first image upwards (more negative ``y``), lanes staggered."""
    rng = np.random.default_rng(seed)
    ids, lanes, xy, wh = [], [], [], []
    for lane, x in enumerate(lanes_x):
        y = 950.0 - lane * 130.0
        for _ in range(plants_per_lane):
            xy.append((x + rng.uniform(-15, 15), y))
            wh.append((rng.uniform(80, 120), rng.uniform(80, 120)))
            lanes.append(lane)
            y -= rng.uniform(*spacing_px)
    order = np.argsort(-np.asarray(xy)[:, 1], kind="stable")  # ids in the order the robot meets them
    ids = np.arange(1, len(xy) + 1)
    return Field(ids, np.asarray(lanes)[order], np.asarray(xy, float)[order], np.asarray(wh, float)[order])


def ground_truth(field: Field, offsets_px: NDArray[np.float64]) -> MotRecords:
    """Visible plant boxes (clipped to the image) for camera offsets ``(T,)``; frames 1..T."""
    w, h = IMAGE_SIZE
    frame, ids, boxes = [], [], []
    for f, off in enumerate(offsets_px, start=1):
        c = field.xy + np.array([0.0, off])
        b = clip_boxes(np.column_stack([c - field.wh / 2, c + field.wh / 2]), w, h)
        vis = (b[:, 3] - b[:, 1] >= 4) & (b[:, 2] - b[:, 0] >= 4)
        frame += [f] * int(vis.sum())
        ids += field.ids[vis].tolist()
        boxes.append(b[vis])
    return MotRecords(np.asarray(frame), np.asarray(ids), np.concatenate(boxes), np.ones(len(frame)))


def forward(frames: int = 100, speed_px: float = 20.0) -> NDArray[np.float64]:
    return np.arange(frames) * speed_px


def back_and_forth(
    out_frames: int = 110, back_frames: int = 100, speed_px: float = 22.0
) -> NDArray[np.float64]:
    """Forward, a few frames' stop, then reverse to the start."""
    fwd = np.arange(out_frames) * speed_px
    stop = np.full(5, fwd[-1])
    back = fwd[-1] - np.arange(1, back_frames + 1) * (fwd[-1] / back_frames)
    return np.concatenate([fwd, stop, back])


def detections(
    gt: MotRecords, noise: ReplayNoise | None = None, seed: int = 0
) -> dict[int, Detections]:
    """Replayed detections (default: 1 px jitter, 2 % size, no misses or false positives)."""
    noise = noise or ReplayNoise(jitter_px=1.0, size_jitter=0.02, drop_rate=0.0, fp_per_frame=0.0)
    return replay_detections(gt, noise, seed, image_size=IMAGE_SIZE, num_frames=gt.max_frame())


def id_map(tracker, dets: dict[int, Detections]) -> dict[int, list[int]]:
    """Run *tracker*; for each ground-truth id, the tracker ids given to it, in order of first use."""
    seen: dict[int, list[int]] = {}
    for f in sorted(dets):
        t = tracker.update(dets[f])
        real = t.det_index >= 0  # boxes a tracker predicted without a detection carry no ground-truth id
        gt_ids = dets[f].data["gt_id"][t.det_index[real]].tolist()
        for g, i in zip(gt_ids, t.ids[real].tolist(), strict=True):
            if g >= 0 and i not in seen.setdefault(g, []):
                seen[g].append(i)
    return seen
