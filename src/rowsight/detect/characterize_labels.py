"""Per-label helpers of the plant characterizer: colour means, the labels' interiors, their boxes.

Labels are ``(H, W)`` integer images, 0 the background and ``1..n`` the plants.
"""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray

from rowsight.vision.chroma import lab_ab


def label_means(labels: NDArray[np.integer], n: int, *values: NDArray[np.floating]) -> list[NDArray[np.float64]]:
    """Per-label means ``(n,)`` of each value image over labels ``1..n`` (NaN for an empty label)."""
    lab = labels.reshape(-1)
    sel = lab > 0
    idx = lab[sel].astype(np.int64) - 1
    cnt = np.bincount(idx, minlength=n)[:n].astype(np.float64)
    out = []
    for v in values:
        sums = np.bincount(idx, weights=v.reshape(-1)[sel].astype(np.float64), minlength=n)[:n]
        out.append(np.divide(sums, cnt, out=np.full(n, np.nan), where=cnt > 0))
    return out


def lab_means(labels: NDArray[np.integer], n: int, rgb: NDArray[np.uint8]) -> list[NDArray[np.float64]]:
    """Per-label means ``(n,)`` of ``a*`` and ``b*`` (:func:`~rowsight.vision.chroma.lab_ab`) of the ``(H, W, 3)``
    RGB image *rgb* over labels ``1..n``, as :func:`label_means` of the Lab planes: the same per-pixel
    conversion, done only for the labelled pixels (a third of the image, a third of the time)."""
    lab = labels.reshape(-1)
    sel = np.flatnonzero(lab > 0)
    if not len(sel):
        return [np.full(n, np.nan), np.full(n, np.nan)]
    a, b = lab_ab(np.take(rgb.reshape(-1, 3), sel, axis=0).reshape(1, -1, 3))  # one row: OpenCV's fast path
    idx = lab[sel].astype(np.int64) - 1
    cnt = np.bincount(idx, minlength=n)[:n].astype(np.float64)
    out = []
    for v in (a, b):
        sums = np.bincount(idx, weights=v.reshape(-1).astype(np.float64), minlength=n)[:n]
        out.append(np.divide(sums, cnt, out=np.full(n, np.nan), where=cnt > 0))
    return out


def inner_labels(labels: NDArray[np.integer]) -> NDArray[np.integer]:
    """*labels* without the pixels next to another label or the soil (the mixed colours at leaf edges)."""
    from scipy import ndimage

    if labels.dtype == np.uint16:
        lo = cv2.erode(labels, np.ones((3, 3), np.uint8))
        hi = cv2.dilate(labels, np.ones((3, 3), np.uint8))
    else:
        lo, hi = ndimage.grey_erosion(labels, size=3), ndimage.grey_dilation(labels, size=3)
    return np.where(lo == hi, labels, 0)


def label_boxes(labels: NDArray[np.integer], n: int) -> NDArray[np.int64]:
    """``(n, 4)`` int64 ``[x0, y0, x1, y1)`` of each label 1..n (x1 <= x0 for an absent label)."""
    from scipy import ndimage

    out = np.zeros((n, 4), dtype=np.int64)
    for i, sl in enumerate(ndimage.find_objects(labels, max_label=n)):
        if sl is not None:
            out[i] = (sl[1].start, sl[0].start, sl[1].stop, sl[0].stop)
    return out
