"""Axis-aligned box helpers (the one home of IoU and box conversions).

Boxes are ``xyxy``: ``(N, 4)`` float arrays ``[x1, y1, x2, y2]`` in pixels, ``x2 >= x1``, ``y2 >= y1``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray


def as_xyxy(boxes: ArrayLike) -> NDArray[np.float64]:
    """View *boxes* as an ``(N, 4)`` float64 array."""
    return np.asarray(boxes, dtype=np.float64).reshape(-1, 4)


def xywh_to_xyxy(xywh: ArrayLike) -> NDArray[np.float64]:
    """``[left, top, width, height]`` → ``[x1, y1, x2, y2]``."""
    b = np.asarray(xywh, dtype=np.float64).reshape(-1, 4)
    return np.column_stack([b[:, 0], b[:, 1], b[:, 0] + b[:, 2], b[:, 1] + b[:, 3]])


def xyxy_to_xywh(xyxy: ArrayLike) -> NDArray[np.float64]:
    """``[x1, y1, x2, y2]`` → ``[left, top, width, height]``."""
    b = as_xyxy(xyxy)
    return np.column_stack([b[:, 0], b[:, 1], b[:, 2] - b[:, 0], b[:, 3] - b[:, 1]])


def box_centers(xyxy: ArrayLike) -> NDArray[np.float64]:
    """Centres ``(N, 2)`` of boxes."""
    b = as_xyxy(xyxy)
    return np.column_stack([(b[:, 0] + b[:, 2]) * 0.5, (b[:, 1] + b[:, 3]) * 0.5])


def box_areas(xyxy: ArrayLike) -> NDArray[np.float64]:
    b = as_xyxy(xyxy)
    return np.clip(b[:, 2] - b[:, 0], 0, None) * np.clip(b[:, 3] - b[:, 1], 0, None)


def box_iou(a: ArrayLike, b: ArrayLike) -> NDArray[np.float64]:
    """Pairwise IoU ``(N, M)`` between boxes *a* ``(N, 4)`` and *b* ``(M, 4)``; 0 where both are empty."""
    a, b = as_xyxy(a), as_xyxy(b)
    if len(a) == 0 or len(b) == 0:
        return np.zeros((len(a), len(b)))
    ix1 = np.maximum(a[:, None, 0], b[None, :, 0])
    iy1 = np.maximum(a[:, None, 1], b[None, :, 1])
    ix2 = np.minimum(a[:, None, 2], b[None, :, 2])
    iy2 = np.minimum(a[:, None, 3], b[None, :, 3])
    inter = np.clip(ix2 - ix1, 0, None) * np.clip(iy2 - iy1, 0, None)
    union = box_areas(a)[:, None] + box_areas(b)[None, :] - inter
    with np.errstate(divide="ignore", invalid="ignore"):
        iou = np.where(union > 0, inter / union, 0.0)
    return iou


def clip_boxes(xyxy: ArrayLike, width_px: int, height_px: int) -> NDArray[np.float64]:
    """Clip boxes to the image ``[0, width] × [0, height]``."""
    b = as_xyxy(xyxy).copy()
    b[:, [0, 2]] = np.clip(b[:, [0, 2]], 0, width_px)
    b[:, [1, 3]] = np.clip(b[:, [1, 3]], 0, height_px)
    return b


def touches_border(
    xyxy: ArrayLike, width_px: int, height_px: int, margin_px: float = 1.0
) -> NDArray[np.bool_]:
    """``(N,)`` bool: the box reaches within *margin_px* of an image edge (likely clipped)."""
    b = as_xyxy(xyxy)
    return (
        (b[:, 0] <= margin_px)
        | (b[:, 1] <= margin_px)
        | (b[:, 2] >= width_px - margin_px)
        | (b[:, 3] >= height_px - margin_px)
    )
