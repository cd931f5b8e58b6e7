"""Binary morphology and connected components on vegetation masks.

Masks are ``(H, W)`` bool arrays (uint8 0/1 is accepted too); every function returns a new bool array
and never modifies its input. OpenCV does the work on zero-copy ``uint8`` views of the bool masks.
Paper 002 (Visentin et al. 2023) cleans its HSV mask with an opening by a 3×3 disk (removes sparse
noise), a closing by a 10×10 disk (fills holes and joins leaf gaps) and an area filter; these are
:func:`open_mask`, :func:`close_mask` and :func:`remove_small_areas`.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np
from numpy.typing import NDArray

from rowsight.core.errors import InputError


def _u8(mask: NDArray[np.generic]) -> NDArray[np.uint8]:
    m = np.asarray(mask)
    if m.ndim != 2:
        raise InputError(None, "an (H, W) mask", f"shape {m.shape}")
    if m.dtype == bool:
        return np.ascontiguousarray(m).view(np.uint8)
    if m.dtype == np.uint8:
        return (m > 0).view(np.uint8) if m.max(initial=0) > 1 else np.ascontiguousarray(m)
    return (m != 0).view(np.uint8)


def _bool(m: NDArray[np.uint8]) -> NDArray[np.bool_]:
    return m.view(bool)


@lru_cache(maxsize=64)
def _disk_cached(diameter_px: int) -> NDArray[np.uint8]:
    d = diameter_px
    c = np.arange(d) - (d - 1) / 2.0
    r = (d - 1) / 2.0 + 0.25
    k = ((c[:, None] ** 2 + c[None, :] ** 2) <= r * r).astype(np.uint8)
    k.setflags(write=False)
    return k


def disk(diameter_px: int) -> NDArray[np.uint8]:
    """Disk structuring element ``(d, d)`` uint8, symmetric under flips and transposition.

    Keeps the pixels whose centres lie within ``(d − 1) / 2 + 0.25`` px of the kernel centre: 3 → a
    plus sign (the usual 3×3 disk), 10 → a round 10×10 disk (paper 002's closing). OpenCV's
    ``MORPH_ELLIPSE`` is not used because its kernels are lopsided (e.g. 5×5 and all even sizes).
    """
    if diameter_px < 1:
        raise InputError(None, "a disk diameter >= 1 px", str(diameter_px))
    return _disk_cached(int(diameter_px)).copy()


def scaled_diameter(diameter_px: int, scale: float) -> int:
    """Kernel diameter to use at an image scaled by *scale* (rounded, at least 1; 1 means no-op)."""
    if diameter_px <= 1:
        return 1
    return max(1, round(diameter_px * scale))


def _pair(m: NDArray[np.uint8], d: int, first: int, second: int) -> NDArray[np.uint8]:
    """``second(first(m))`` by the disk of diameter *d*, anchored so even sizes do not shift the shape."""
    k = _disk_cached(d)
    a = (d // 2, d // 2)
    b = (d - 1 - d // 2, d - 1 - d // 2)
    ops = {0: cv2.erode, 1: cv2.dilate}
    return ops[second](ops[first](m, k, anchor=a), k, anchor=b)


def open_mask(mask: NDArray[np.generic], diameter_px: int = 3) -> NDArray[np.bool_]:
    """Opening (erode then dilate) by a disk of *diameter_px*: removes specks thinner than the disk.

    Raising *diameter_px* removes larger specks but also thin leaves; 1 (or less) is a no-op.
    """
    m = _u8(mask)
    if diameter_px <= 1:
        return _bool(m.copy())
    return _bool(_pair(m, int(diameter_px), 0, 1))


def close_mask(mask: NDArray[np.generic], diameter_px: int = 10) -> NDArray[np.bool_]:
    """Closing (dilate then erode) by a disk of *diameter_px*: fills holes and gaps narrower than it.

    Raising *diameter_px* joins leaves further apart (and, too large, neighbouring plants); 1 is a no-op.
    Pixels outside the image count as background, so shapes at the border are not grown into it.
    """
    m = _u8(mask)
    if diameter_px <= 1:
        return _bool(m.copy())
    pad = int(diameter_px)
    big = cv2.copyMakeBorder(m, pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=0)
    out = _pair(big, int(diameter_px), 1, 0)
    return _bool(np.ascontiguousarray(out[pad:-pad, pad:-pad]))


@dataclass(frozen=True, eq=False)
class Components:
    """Connected components of a mask (background excluded).

    Attributes:
        labels: ``(H, W)`` label image (uint16 when it fits, else int32); 0 = background, component ``i``
            has label ``i + 1``.
        areas_px: ``(N,)`` float64 pixel counts.
        xyxy: ``(N, 4)`` float64 boxes ``[x1, y1, x2, y2]`` on pixel *edges* (``x2 = x + width``).
        centroids: ``(N, 2)`` float64 ``(u, v)`` pixel centroids.
    """

    labels: NDArray[np.integer]
    areas_px: NDArray[np.float64]
    xyxy: NDArray[np.float64]
    centroids: NDArray[np.float64]

    def __len__(self) -> int:
        return len(self.areas_px)


def connected_components(mask: NDArray[np.generic], connectivity: int = 8) -> Components:
    """Label a mask with ``cv2.connectedComponentsWithStats``.

    Args:
        mask: ``(H, W)`` bool mask.
        connectivity: 8 (diagonal neighbours join) or 4.
    """
    if connectivity not in (4, 8):
        raise InputError(None, "connectivity 4 or 8", str(connectivity))
    m = _u8(mask)
    h, w = m.shape
    # 16-bit labels are markedly faster; safe when even a worst-case mask cannot exceed 65535 labels
    # (8-connected: one per 2×2 cell; 4-connected: a checkerboard, one per 2 pixels).
    bound = ((h + 1) // 2) * ((w + 1) // 2) if connectivity == 8 else (h * w + 1) // 2
    ltype = cv2.CV_16U if bound < 65535 else cv2.CV_32S
    _, labels, stats, cents = cv2.connectedComponentsWithStats(m, connectivity=connectivity, ltype=ltype)
    st = stats[1:].astype(np.float64)
    xyxy = np.column_stack([st[:, 0], st[:, 1], st[:, 0] + st[:, 2], st[:, 1] + st[:, 3]])
    return Components(labels, st[:, cv2.CC_STAT_AREA].copy(), xyxy.reshape(-1, 4), cents[1:].reshape(-1, 2))


def remove_small_areas(
    mask: NDArray[np.generic],
    min_area_px: float,
    max_area_px: float | None = None,
    connectivity: int = 8,
) -> NDArray[np.bool_]:
    """Drop connected components smaller than *min_area_px* (and larger than *max_area_px*).

    Args:
        mask: ``(H, W)`` bool mask.
        min_area_px: Components with fewer pixels are removed. Raising it drops larger blobs (and small
            plants); 0 keeps everything.
        max_area_px: Components with more pixels are removed (``None``: no upper limit).
        connectivity: 8 or 4.
    """
    m = _u8(mask)
    if min_area_px <= 1 and max_area_px is None:
        return _bool(m.copy())
    _, labels, stats, _ = cv2.connectedComponentsWithStats(m, connectivity=connectivity)
    area = stats[:, cv2.CC_STAT_AREA]
    keep = area >= min_area_px
    if max_area_px is not None:
        keep &= area <= max_area_px
    keep[0] = False
    return keep[labels]


def fill_small_holes(mask: NDArray[np.generic], max_hole_px: float) -> NDArray[np.bool_]:
    """Fill background regions of at most *max_hole_px* pixels enclosed by the mask.

    Holes are 4-connected background components that do not touch the image border. Raising
    *max_hole_px* fills larger gaps (and, too large, soil enclosed by a plant's leaves); 0 is a no-op.
    """
    m = _u8(mask)
    if max_hole_px <= 0:
        return _bool(m.copy())
    inv = np.ascontiguousarray(1 - m)
    n, labels = cv2.connectedComponents(inv, connectivity=4)  # areas by bincount: with stats it is 5x slower
    area = np.bincount(labels.reshape(-1), minlength=n)
    fill = area <= max_hole_px
    for edge in (labels[0], labels[-1], labels[:, 0], labels[:, -1]):  # a region touching the border is no hole
        fill[edge] = False
    fill[0] = False  # label 0 of the inverse is the mask itself
    return _bool(m.copy()) | np.take(fill, labels)
