"""Trajectory variants of a ground truth, and the image motion a ground truth implies.

A tracker benchmark built on one recorded trajectory (LettuceMOT B&F1: forward along two rows, then
back) can be tuned to that one case. The functions here make new, equally valid ground truths from it:
played backwards, with frames skipped, started in the middle, seen through a smaller window, mirrored,
with stops and extra reversals. Every function is pure: it takes :class:`~rowsight.io.mot.MotRecords`
and the image size and returns a :class:`Trajectory` (new records, image size, frame count, name);
plant ids are never changed, so a plant seen twice is still one plant, and frames are renumbered
``1..num_frames`` without gaps.

:func:`gt_image_motion` estimates the per-frame image translation from the ground-truth boxes themselves
(the median displacement of the plants seen whole in two consecutive frames). Integrated, it places a
field-fixed point (a weed) in every frame without odometry; :mod:`rowsight.sim.replay` uses it.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rowsight.core.boxes import clip_boxes, touches_border
from rowsight.io.mot import MotRecords

ImageSize = tuple[int, int]


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A ground truth to replay: boxes, the image they live in and the sequence length.

    Attributes:
        name: Short name for tables and command lines (``"reversed"``, ``"sub2"``, …).
        gt: Ground-truth rows, frames ``1..num_frames`` (a frame may have no rows).
        image_size: ``(width, height)`` in pixels.
        num_frames: Frames in the sequence (frames without rows count).
    """

    name: str
    gt: MotRecords
    image_size: ImageSize
    num_frames: int


@dataclass(frozen=True, eq=False)
class GtImageMotion:
    """Image translation of the field between frames, estimated from ground-truth boxes.

    Attributes:
        step_px: ``(T, 2)`` displacement ``(du, dv)`` in pixels from frame ``f - 1`` to frame ``f`` in row
            ``f - 1`` (row 0 is zero). Where no plant is seen whole in both frames the step is
            interpolated from the nearest measured ones.
        offset_px: ``(T, 2)`` cumulative sum of *step_px*: a point fixed in the field that is at image
            position ``p`` in frame 1 is at ``p + offset_px[f - 1]`` in frame ``f``.
        measured: ``(T,)`` bool, whether ``step_px`` of that row was measured (row 0 is False).
    """

    step_px: NDArray[np.float64]
    offset_px: NDArray[np.float64]
    measured: NDArray[np.bool_]


def gt_image_motion(
    gt: MotRecords, image_size: ImageSize, num_frames: int | None = None, margin_px: float = 2.0
) -> GtImageMotion:
    """Per-frame image translation of the field, from the boxes of the ground truth.

    The step from frame ``f - 1`` to ``f`` is the per-axis median displacement of the centres of the
    plants present in both frames whose boxes keep at least *margin_px* from every image border in both
    (a box cut by the border moves its centre as it is cut). Steps with no such plant are linearly
    interpolated from the measured ones (held constant past the ends; zero if none is measured).
    A repeated ``(frame, id)`` row uses its first box.

    Args:
        gt: Ground-truth rows (1-based frames, pixels).
        image_size: ``(width, height)`` in pixels.
        num_frames: Sequence length; default the last frame of *gt*.
        margin_px: Distance (pixels) a box must keep from the border to count as whole. Raising it
            ignores more of the partly visible plants (fewer, cleaner measurements).

    Returns:
        The steps, their integral and which steps were measured.
    """
    width, height = int(image_size[0]), int(image_size[1])
    n = gt.max_frame() if num_frames is None else int(num_frames)
    step = np.zeros((max(n, 0), 2))
    measured = np.zeros(max(n, 0), dtype=bool)
    b = gt.xyxy
    whole = ~touches_border(b, width, height, margin_px)
    centres: dict[int, dict[int, NDArray[np.float64]]] = {}
    for f, rows in gt.by_frame().items():
        seen: dict[int, NDArray[np.float64]] = {}
        for r in rows[whole[rows]]:
            seen.setdefault(int(gt.ids[r]), (b[r, :2] + b[r, 2:]) / 2)
        centres[f] = seen
    for f in range(2, n + 1):
        a, c = centres.get(f - 1, {}), centres.get(f, {})
        common = sorted(set(a) & set(c))
        if common:
            step[f - 1] = np.median(np.array([c[i] - a[i] for i in common]), axis=0)
            measured[f - 1] = True
    known = np.flatnonzero(measured)
    if len(known):
        gaps = np.flatnonzero(~measured[1:]) + 1
        for axis in (0, 1):
            step[gaps, axis] = np.interp(gaps, known, step[known, axis])
    step.setflags(write=False)
    offset = np.cumsum(step, axis=0)
    offset.setflags(write=False)
    measured.setflags(write=False)
    return GtImageMotion(step, offset, measured)


def turnaround_frame(gt: MotRecords, image_size: ImageSize, num_frames: int | None = None) -> int:
    """The frame where the robot is farthest along its first direction of travel (1-based).

    The travel axis is the image axis with the larger total motion (:func:`gt_image_motion`); the first
    direction is the sign of the motion summed over the first tenth of the sequence. On LettuceMOT B&F1
    this is the frame where the forward pass turns into the reverse one. A sequence that never turns
    back returns its last frame.
    """
    motion = gt_image_motion(gt, image_size, num_frames)
    if len(motion.offset_px) == 0:
        return 1
    axis = int(np.argmax(np.abs(motion.step_px).sum(axis=0)))
    head = motion.step_px[: max(len(motion.step_px) // 10, 2), axis].sum()
    sign = 1.0 if head >= 0 else -1.0
    return int(np.argmax(sign * motion.offset_px[:, axis])) + 1


def remap_frames(
    gt: MotRecords, image_size: ImageSize, source_frames: Sequence[int], name: str = "remapped"
) -> Trajectory:
    """A new sequence whose frame ``i`` (1-based) shows the rows of frame ``source_frames[i - 1]``.

    Every temporal variant is one of these: reversal, sub-sampling, crops, stops, concatenations.

    Args:
        gt: Ground-truth rows.
        image_size: ``(width, height)`` in pixels (unchanged).
        source_frames: ``(T,)`` 1-based frames of *gt*, in the new order; repeats are allowed (a stop).
        name: The trajectory's name.

    Returns:
        Frames ``1..T``; ids, boxes, scores, classes and visibility copied from the source rows.

    Raises:
        ValueError: A source frame below 1.
    """
    src = np.asarray(source_frames, dtype=np.int64).reshape(-1)
    if len(src) and src.min() < 1:
        raise ValueError("source frames are 1-based")
    rows_of = gt.by_frame()
    none = np.zeros(0, dtype=np.int64)
    picks = [rows_of.get(int(f), none) for f in src]
    rows = np.concatenate([none, *picks])
    frame = np.concatenate([none, *(np.full(len(p), i + 1, dtype=np.int64) for i, p in enumerate(picks))])
    out = MotRecords(frame, gt.ids[rows], gt.xyxy[rows], gt.scores[rows], gt.classes[rows], gt.visibility[rows])
    return Trajectory(name, out, (int(image_size[0]), int(image_size[1])), len(src))


def _length(gt: MotRecords, num_frames: int | None) -> int:
    return gt.max_frame() if num_frames is None else int(num_frames)


def identity(gt: MotRecords, image_size: ImageSize, num_frames: int | None = None) -> Trajectory:
    """The ground truth as it is (name ``"original"``)."""
    return remap_frames(gt, image_size, range(1, _length(gt, num_frames) + 1), "original")


def time_reversed(gt: MotRecords, image_size: ImageSize, num_frames: int | None = None) -> Trajectory:
    """The sequence played backwards: new frame ``i`` is old frame ``T + 1 - i`` (name ``"reversed"``)."""
    n = _length(gt, num_frames)
    return remap_frames(gt, image_size, range(n, 0, -1), "reversed")


def subsampled(
    gt: MotRecords, image_size: ImageSize, every: int, phase: int = 0, num_frames: int | None = None
) -> Trajectory:
    """Every *every*-th frame, starting at frame ``1 + phase`` (name ``"sub{every}"``): a faster robot or
    a slower camera; plants move *every* times as far between frames.

    Raises:
        ValueError: ``every < 1`` or *phase* outside ``[0, every)``.
    """
    if every < 1 or not 0 <= phase < every:
        raise ValueError("subsampled needs every >= 1 and 0 <= phase < every")
    n = _length(gt, num_frames)
    name = f"sub{every}" if phase == 0 else f"sub{every}p{phase}"
    return remap_frames(gt, image_size, range(1 + phase, n + 1, every), name)


def time_cropped(
    gt: MotRecords, image_size: ImageSize, start: int, stop: int | None = None, name: str | None = None,
    num_frames: int | None = None,
) -> Trajectory:
    """Frames ``start..stop`` (inclusive, 1-based; *stop* default the last), renumbered from 1: the tracker
    starts with plants already in view (name default ``"from{start}"``).

    Raises:
        ValueError: ``start < 1`` or ``stop < start``.
    """
    n = _length(gt, num_frames)
    stop = n if stop is None else int(stop)
    if start < 1 or stop < start:
        raise ValueError("time_cropped needs 1 <= start <= stop")
    return remap_frames(gt, image_size, range(int(start), stop + 1), name or f"from{start}")


def segments(
    gt: MotRecords, image_size: ImageSize, pieces: Sequence[tuple[int, int]], name: str = "segments"
) -> Trajectory:
    """Concatenated pieces ``(first, last)`` of the sequence, each played forward (``first <= last``) or
    backward (``first > last``), both ends included: reversals anywhere, as many as wanted."""
    src: list[int] = []
    for a, b in pieces:
        step = 1 if b >= a else -1
        src.extend(range(int(a), int(b) + step, step))
    return remap_frames(gt, image_size, src, name)


def with_stops(
    gt: MotRecords, image_size: ImageSize, stops: Sequence[tuple[int, int]], name: str = "stops",
    num_frames: int | None = None,
) -> Trajectory:
    """The sequence with the robot standing still: each ``(frame, n)`` in *stops* shows that frame
    ``n`` more times (the same boxes, as a stopped camera sees)."""
    extra = {int(f): int(k) for f, k in stops}
    if any(k < 0 for k in extra.values()):
        raise ValueError("a stop repeats a frame n >= 0 times")
    src: list[int] = []
    for f in range(1, _length(gt, num_frames) + 1):
        src.extend([f] * (1 + extra.get(f, 0)))
    return remap_frames(gt, image_size, src, name)


def mirrored(
    gt: MotRecords, image_size: ImageSize, axis: str, num_frames: int | None = None
) -> Trajectory:
    """The images flipped: ``axis="x"`` left–right (``u → W − u``), ``"y"`` top–bottom (``v → H − v``;
    the robot's motion in the image reverses). Names ``"mirror_x"``/``"mirror_y"``.

    Raises:
        ValueError: *axis* is not ``"x"`` or ``"y"``.
    """
    if axis not in ("x", "y"):
        raise ValueError("axis must be 'x' or 'y'")
    width, height = int(image_size[0]), int(image_size[1])
    b = gt.xyxy.copy()
    if axis == "x":
        b[:, [0, 2]] = width - gt.xyxy[:, [2, 0]]
    else:
        b[:, [1, 3]] = height - gt.xyxy[:, [3, 1]]
    out = MotRecords(gt.frame, gt.ids, b, gt.scores, gt.classes, gt.visibility)
    return Trajectory(f"mirror_{axis}", out, (width, height), _length(gt, num_frames))


def spatially_cropped(
    gt: MotRecords,
    image_size: ImageSize,
    window: tuple[int, int, int, int],
    min_visible: float = 0.3,
    name: str = "crop",
    num_frames: int | None = None,
) -> Trajectory:
    """What a camera with a smaller field of view would see: the window ``(x0, y0, x1, y1)`` of the image.

    Boxes are shifted into the window and clipped to it; a box keeping less than *min_visible* of its
    area is removed (MOTChallenge ground truth drops such barely visible objects). Visibility becomes
    the kept fraction (times the old visibility where that was in ``(0, 1]``).

    Args:
        gt: Ground-truth rows.
        image_size: ``(width, height)`` of the source images, pixels.
        window: ``(x0, y0, x1, y1)`` pixels inside the image, ``x0 < x1``, ``y0 < y1``.
        min_visible: Smallest kept area fraction (0–1). Raising it removes more border-cut plants (they
            appear later and leave sooner).
        name: The trajectory's name.
        num_frames: Sequence length; default the last frame of *gt*.

    Returns:
        The cropped sequence; its image size is the window's.

    Raises:
        ValueError: The window is empty or leaves the image, or *min_visible* is outside [0, 1].
    """
    x0, y0, x1, y1 = (int(v) for v in window)
    if not (0 <= x0 < x1 <= image_size[0] and 0 <= y0 < y1 <= image_size[1]):
        raise ValueError(f"window {window} must lie inside the {image_size[0]}x{image_size[1]} image")
    if not 0.0 <= min_visible <= 1.0:
        raise ValueError("min_visible must be in [0, 1]")
    width, height = x1 - x0, y1 - y0
    shifted = gt.xyxy - np.array([x0, y0, x0, y0], dtype=np.float64)
    clipped = clip_boxes(shifted, width, height)
    area = np.prod(gt.xyxy[:, 2:] - gt.xyxy[:, :2], axis=1)
    kept_area = np.prod(np.maximum(clipped[:, 2:] - clipped[:, :2], 0.0), axis=1)
    frac = np.divide(kept_area, area, out=np.zeros(len(gt)), where=area > 0)
    keep = (kept_area > 0) & (frac >= min_visible)
    old = gt.visibility
    vis = np.where((old > 0) & (old <= 1), old * frac, frac)
    out = MotRecords(gt.frame[keep], gt.ids[keep], clipped[keep], gt.scores[keep], gt.classes[keep], vis[keep])
    return Trajectory(name, out, (width, height), _length(gt, num_frames))


#: Names of :func:`standard_trajectories`, in table order.
STANDARD_NAMES = (
    "original", "reversed", "sub2", "sub3", "late_start", "from_turn", "crop_upper", "crop_left",
    "mirror_x", "mirror_y", "stops", "zigzag", "rev_fwd_rev",
)


def standard_trajectories(
    gt: MotRecords, image_size: ImageSize, num_frames: int | None = None
) -> dict[str, Trajectory]:
    """Every variant the benchmark replays, built from one ground truth (lengths ``T``, width ``W``,
    height ``H``; ``turn`` from :func:`turnaround_frame`):

    * ``original``: as recorded. ``reversed``: played backwards.
    * ``sub2``, ``sub3``: every 2nd / 3rd frame (plants move 2× / 3× as far per frame).
    * ``late_start``: the first ``T // 5`` frames dropped (plants in view at the first frame).
    * ``from_turn``: starts at the turnaround (plants in view; only the second pass).
    * ``crop_upper``: the upper two thirds of the image (plants are in view for fewer frames).
    * ``crop_left``: the left two thirds of the width (the right lane is cut by the border).
    * ``mirror_x``, ``mirror_y``: flipped left–right / top–bottom.
    * ``stops``: ``T // 25`` repeated frames at 25 %, 50 % (near the turn on B&F1) and 75 % of the run.
    * ``zigzag``: forward to 40 %, back to 25 %, forward to 70 %, back to 60 %, forward to the end:
      short reversals with plants in view.
    * ``rev_fwd_rev``: the sequence backwards, forwards, backwards (three times as long).

    Returns:
        ``{name: trajectory}`` in the order of :data:`STANDARD_NAMES`.
    """
    n = _length(gt, num_frames)
    w, h = int(image_size[0]), int(image_size[1])

    def at(frac: float) -> int:
        return min(max(round(frac * n), 1), n)

    turn = turnaround_frame(gt, image_size, n)
    hold = max(n // 25, 1)
    build: dict[str, Callable[[], Trajectory]] = {
        "original": lambda: identity(gt, image_size, n),
        "reversed": lambda: time_reversed(gt, image_size, n),
        "sub2": lambda: subsampled(gt, image_size, 2, num_frames=n),
        "sub3": lambda: subsampled(gt, image_size, 3, num_frames=n),
        "late_start": lambda: time_cropped(gt, image_size, n // 5 + 1, name="late_start", num_frames=n),
        "from_turn": lambda: time_cropped(gt, image_size, turn, name="from_turn", num_frames=n),
        "crop_upper": lambda: spatially_cropped(gt, image_size, (0, 0, w, 2 * h // 3), name="crop_upper",
                                                num_frames=n),
        "crop_left": lambda: spatially_cropped(gt, image_size, (0, 0, 2 * w // 3, h), name="crop_left",
                                               num_frames=n),
        "mirror_x": lambda: mirrored(gt, image_size, "x", n),
        "mirror_y": lambda: mirrored(gt, image_size, "y", n),
        "stops": lambda: with_stops(gt, image_size, [(at(0.25), hold), (at(0.5), hold), (at(0.75), hold)],
                                    num_frames=n),
        "zigzag": lambda: segments(gt, image_size, [(1, at(0.4)), (at(0.4) - 1, at(0.25)),
                                                    (at(0.25) + 1, at(0.7)), (at(0.7) - 1, at(0.6)),
                                                    (at(0.6) + 1, n)], "zigzag"),
        "rev_fwd_rev": lambda: segments(gt, image_size, [(n, 1), (2, n), (n - 1, 1)], "rev_fwd_rev"),
    }
    return {name: build[name]() for name in STANDARD_NAMES}
