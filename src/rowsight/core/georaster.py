"""``GeoRaster``: a north-up-style raster of one value per cell in a planar metric frame.

The cell at ``(col 0, row 0)`` has its centre at ``origin_xy_m``; ``+col`` is ``+x`` and ``+row`` is ``-y``
(image rows run towards ``-y``, as a map drawn with ``+y`` up). Values are float32 with NaN = no data.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from rowsight.core.arrays import frozen
from rowsight.core.errors import InputError


@dataclass(frozen=True, eq=False)
class GeoRaster:
    """A raster in a metric frame.

    Attributes:
        values: ``(H, W)`` float32, NaN = no data (read-only).
        m_per_px: Cell size, metres (> 0).
        origin_xy_m: Frame ``(x, y)`` of the centre of cell ``(col 0, row 0)``, metres.
        frame: Name of the frame the raster lives in (``"map"`` for an earlier survey).
    """

    values: NDArray[np.float32]
    m_per_px: float
    origin_xy_m: tuple[float, float]
    frame: str = "map"

    def __post_init__(self) -> None:
        v = np.asarray(self.values, dtype=np.float32)
        if v.ndim != 2 or v.shape[0] < 1 or v.shape[1] < 1:
            raise InputError(None, "GeoRaster values of shape (H, W)", f"shape {v.shape}")
        m = float(self.m_per_px)
        if not (math.isfinite(m) and m > 0):
            raise InputError(None, "GeoRaster.m_per_px: a finite positive cell size", repr(self.m_per_px))
        o = tuple(float(c) for c in self.origin_xy_m)
        if len(o) != 2 or not all(math.isfinite(c) for c in o):
            raise InputError(None, "GeoRaster.origin_xy_m: finite (x, y)", repr(self.origin_xy_m))
        object.__setattr__(self, "values", frozen(np.ascontiguousarray(v)))
        object.__setattr__(self, "m_per_px", m)
        object.__setattr__(self, "origin_xy_m", o)

    @property
    def shape(self) -> tuple[int, int]:
        """``(H, W)`` cells."""
        return (int(self.values.shape[0]), int(self.values.shape[1]))

    def xy_to_px(self, xy_m: ArrayLike) -> NDArray[np.float64]:
        """Frame points ``(N, 2)`` metres → fractional ``(col, row)`` ``(N, 2)`` (cell centres are integers)."""
        xy = np.asarray(xy_m, dtype=np.float64).reshape(-1, 2)
        return np.column_stack([(xy[:, 0] - self.origin_xy_m[0]) / self.m_per_px,
                                (self.origin_xy_m[1] - xy[:, 1]) / self.m_per_px])

    def px_to_xy(self, colrow_px: ArrayLike) -> NDArray[np.float64]:
        """``(col, row)`` ``(N, 2)`` → frame points ``(N, 2)`` metres (the inverse of :meth:`xy_to_px`)."""
        cr = np.asarray(colrow_px, dtype=np.float64).reshape(-1, 2)
        return np.column_stack([self.origin_xy_m[0] + cr[:, 0] * self.m_per_px,
                                self.origin_xy_m[1] - cr[:, 1] * self.m_per_px])

    def extent_xy_m(self) -> tuple[float, float, float, float]:
        """``(x_min, x_max, y_min, y_max)`` of the cells' outer edges, metres."""
        h, w = self.shape
        half = self.m_per_px / 2
        x0, y0 = self.origin_xy_m
        return (x0 - half, x0 + (w - 1) * self.m_per_px + half, y0 - (h - 1) * self.m_per_px - half, y0 + half)

    def sample(self, xy_m: ArrayLike, *, interpolation: str = "linear") -> NDArray[np.float32]:
        """Values at frame points ``(N, 2)`` → ``(N,)`` float32; NaN outside the raster or where a cell used is NaN.

        Args:
            xy_m: Points in the raster's frame, metres.
            interpolation: ``"linear"`` (bilinear between the four nearest cell centres; any NaN among them
                gives NaN) or ``"nearest"``.
        """
        if interpolation not in ("linear", "nearest"):
            raise InputError(None, "interpolation 'linear' or 'nearest'", repr(interpolation))
        cr = self.xy_to_px(xy_m)
        out = np.full(len(cr), np.nan, np.float32)
        if len(cr) == 0:
            return out
        h, w = self.shape
        if interpolation == "nearest":
            c, r = np.rint(cr[:, 0]), np.rint(cr[:, 1])
            ok = np.isfinite(c) & np.isfinite(r) & (c >= 0) & (c < w) & (r >= 0) & (r < h)
            out[ok] = self.values[r[ok].astype(np.intp), c[ok].astype(np.intp)]
            return out
        maps = cr.astype(np.float32).reshape(-1, 1, 2)
        ok = np.isfinite(cr).all(axis=1) & (cr[:, 0] >= -0.5) & (cr[:, 0] <= w - 0.5) & \
            (cr[:, 1] >= -0.5) & (cr[:, 1] <= h - 0.5)
        # clamp half a cell at the border onto the edge cells; NaN propagates through the bilinear weights
        clamped = np.column_stack([np.clip(cr[:, 0], 0, w - 1), np.clip(cr[:, 1], 0, h - 1)]).astype(np.float32)
        maps = np.where(ok[:, None], clamped, 0).reshape(-1, 1, 2).astype(np.float32)
        vals = cv2.remap(self.values, maps, None, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE).reshape(-1)
        c0, r0 = np.floor(maps[:, 0, 0]).astype(np.intp), np.floor(maps[:, 0, 1]).astype(np.intp)
        c1, r1 = np.minimum(c0 + 1, w - 1), np.minimum(r0 + 1, h - 1)
        nan = np.isnan(self.values)
        bad = nan[r0, c0] | nan[r0, c1] | nan[r1, c0] | nan[r1, c1]
        out[ok] = np.where(bad[ok], np.nan, vals[ok])
        return out


__all__ = ["GeoRaster"]
