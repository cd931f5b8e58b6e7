"""Geometry helpers of the field-map tracker: border-aware box costs, visibility, partial-view centres."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from rowsight.core.camera import Camera
from rowsight.core.transforms import Pose2D


def translate_fit(base: Pose2D, src_robot: NDArray[np.float64], dst_field: NDArray[np.float64],
                   w: NDArray[np.float64]) -> Pose2D:
    """Keep *base*'s heading; choose the translation that best maps *src_robot* onto *dst_field*."""
    rot = Pose2D(0.0, 0.0, base.yaw_rad).apply(src_robot)
    t = ((dst_field - rot) * w[:, None]).sum(axis=0) / w.sum()
    return Pose2D(float(t[0]), float(t[1]), base.yaw_rad)


def border_flags(xyxy: NDArray[np.float64], W: int, H: int, margin: float) -> NDArray[np.bool_]:
    """``(N, 4)`` bool: the box touches the left, top, right, bottom image edge."""
    return np.concatenate([xyxy[:, 0:2] <= margin, xyxy[:, 2:4] >= np.array([W - margin, H - margin])], axis=1)


def box_cost(det: NDArray[np.float64], edges: NDArray[np.bool_], pred: NDArray[np.float64],
              size_weight: NDArray[np.float64]) -> NDArray[np.float64]:
    """``(K, M)`` pixel distance between detections and predicted (unclipped) plant boxes.

    Per axis: an unclipped detection compares centre and (half-weighted) size; a detection cut by one
    image edge compares only its inner edge; a thin slice cut on the other axis compares only its centre
    along this axis (a chord of a round plant is narrower than the plant).

    Args:
        det: ``(K, 4)`` detection boxes.
        edges: ``(K, 4)`` border flags of the detections (see :func:`border_flags`).
        pred: ``(M, 4)`` predicted full boxes.
        size_weight: ``(M,)`` weight of the size difference (0 while a plant's size is not known yet).
    """
    K, M = len(det), len(pred)
    if K == 0 or M == 0:
        return np.zeros((K, M))
    d_lo, d_hi = det[:, None, 0:2], det[:, None, 2:4]  # (K, 1, 2): x and y axes together
    p_lo, p_hi = pred[None, :, 0:2], pred[None, :, 2:4]  # (1, M, 2)
    centre = np.abs((d_lo + d_hi) - (p_lo + p_hi)) * 0.5
    d = centre + size_weight[None, :, None] * np.abs((d_hi - d_lo) - (p_hi - p_lo))
    if edges.any():
        cut_lo, cut_hi = edges[:, None, 0:2], edges[:, None, 2:4]
        # a slice cut on the other axis: its extent along this axis is a chord of the plant
        cut_any = (cut_lo | cut_hi)[:, :, ::-1]
        vis_other = (d_hi - d_lo)[:, :, ::-1]
        full_other = (p_hi - p_lo)[:, :, ::-1]
        d = np.where(cut_any & (vis_other < 0.5 * full_other), centre, d)
        d = np.where(cut_lo & ~cut_hi, np.abs(d_hi - p_hi), d)
        d = np.where(cut_hi & ~cut_lo, np.abs(d_lo - p_lo), d)
        d = np.where(cut_lo & cut_hi, 0.0, d)
    return d.sum(axis=2)


def visible_fraction(boxes: NDArray[np.float64], W: int, H: int) -> NDArray[np.float64]:
    """``(N,)`` fraction of each box's area inside the ``W × H`` image."""
    w = boxes[:, 2] - boxes[:, 0]
    h = boxes[:, 3] - boxes[:, 1]
    vw = np.maximum(np.minimum(boxes[:, 2], W) - np.maximum(boxes[:, 0], 0), 0.0)
    vh = np.maximum(np.minimum(boxes[:, 3], H) - np.maximum(boxes[:, 1], 0), 0.0)
    full = w * h
    return np.where(full > 0, vw * vh / np.maximum(full, 1e-9), 0.0)


def inferred_ground(cam: Camera, boxes: NDArray[np.float64], edges: NDArray[np.bool_],
                     sizes_px: NDArray[np.float64]) -> NDArray[np.float64]:
    """Ground points ``(N, 2)`` of border-cut boxes' plants, from their uncut edges and expected sizes.

    Args:
        cam: The camera.
        boxes: ``(N, 4)`` cut boxes.
        edges: ``(N, 4)`` border flags (left, top, right, bottom).
        sizes_px: ``(N, 2)`` expected full width and height.
    """
    b = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    e = np.asarray(edges, dtype=bool).reshape(-1, 4)
    wh = np.asarray(sizes_px, dtype=np.float64).reshape(-1, 2)
    cu = (b[:, 0] + b[:, 2]) / 2
    cv = (b[:, 1] + b[:, 3]) / 2
    cu = np.where(e[:, 0] & ~e[:, 2], b[:, 2] - wh[:, 0] / 2, np.where(e[:, 2] & ~e[:, 0], b[:, 0] + wh[:, 0] / 2, cu))
    cv = np.where(e[:, 1] & ~e[:, 3], b[:, 3] - wh[:, 1] / 2, np.where(e[:, 3] & ~e[:, 1], b[:, 1] + wh[:, 1] / 2, cv))
    return cam.pixel_to_ground(np.column_stack([cu, cv]))
