"""Plant instances split in a metric top view: vegetation points from depth rasterised on a ground grid.

A tilted camera sees a tall plant in front of a smaller one behind it as one blob: the front canopy hides the
back plant's near half, and in the image the two join along a long occlusion edge with no neck. Seen from
above, the same leaves are two round canopies that touch at most. :func:`topview_instances` therefore puts
every vegetation pixel with a depth at its horizontal position ``(x, y)`` (robot frame, metres), marks the
occupied cells of a ``cell_m`` grid, closes the small gaps left by the sampling (far pixels are a few
millimetres apart), opens at a metric diameter (thin leaves of weeds leaning on a crop go), and splits the
occupancy at its necks (:func:`rowsight.vision.instances.split_touching`, all sizes in metres). Each pixel then
takes its cell's instance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from rowsight.core.arrays import frozen
from rowsight.core.errors import InputError
from rowsight.vision.instances import split_touching
from rowsight.vision.morphology import close_mask, open_mask


@dataclass(frozen=True, eq=False)
class TopViewInstances:
    """Instances of the top view and of the points.

    Attributes:
        point_labels: ``(N,)`` int32 instance of each input point (0 = none: removed by the opening).
        point_cells: ``(N,)`` int64 flat index of each point's cell in :attr:`grid_labels` (0 for NaN points,
            whose label is 0).
        grid_labels: ``(rows, cols)`` instance per cell; row ``r``, col ``c`` is the cell whose lower corner is
            ``origin_xy_m + (c, r) · cell_m``.
        origin_xy_m: ``(2,)`` the grid's lower corner, metres.
        cell_m: Cell size, metres.
        n: Number of instances (labels ``1..n``).
    """

    point_labels: NDArray[np.int32]
    point_cells: NDArray[np.int64]
    grid_labels: NDArray[np.int32]
    origin_xy_m: NDArray[np.float64]
    cell_m: float
    n: int

    def __post_init__(self) -> None:
        for name in ("point_labels", "point_cells", "grid_labels", "origin_xy_m"):
            object.__setattr__(self, name, frozen(np.asarray(getattr(self, name))))


def topview_instances(xy_m: NDArray[np.floating], *, cell_m: float = 0.005, close_m: float = 0.015,
                      open_m: float = 0.025, min_spacing_m: float = 0.15, min_peak_m: float = 0.02,
                      neck_ratio: float = 0.7, max_cells: int = 4_000_000) -> TopViewInstances:
    """Split vegetation points into plants in a top view (module docstring).

    Args:
        xy_m: ``(N, 2)`` horizontal positions of vegetation points, metres (NaN rows are ignored: label 0).
        cell_m: Grid cell, metres.
        close_m: Closing diameter that fills the sampling gaps, metres.
        open_m: Opening diameter that removes thin attachments (weed leaves), metres.
        min_spacing_m: Least distance between two plant centres, metres.
        min_peak_m: Least inscribed radius of a plant's seed, metres.
        neck_ratio: Neck test of :func:`~rowsight.vision.instances.split_touching`.
        max_cells: Refuse grids larger than this (a point cloud spread over hectares is an input error).

    Raises:
        InputError: Bad shapes or parameters, or a grid over *max_cells*.
    """
    p = np.asarray(xy_m, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 2:
        raise InputError("topview_instances", "points of shape (N, 2)", f"shape {p.shape}")
    if not (math.isfinite(cell_m) and cell_m > 0):
        raise InputError("topview_instances", "cell_m > 0", repr(cell_m))
    ok = np.isfinite(p).all(axis=1)
    out = np.zeros(len(p), np.int32)
    if int(ok.sum()) == 0:
        return TopViewInstances(out, np.zeros(len(p), np.int64), np.zeros((1, 1), np.int32), np.zeros(2), cell_m, 0)
    q = p[ok]
    pad = 2 * (open_m + close_m) + 2 * cell_m
    lo = q.min(axis=0) - pad
    ij = ((q - lo) / cell_m).astype(np.int64)
    cols, rows = int(ij[:, 0].max()) + 1 + int(pad / cell_m), int(ij[:, 1].max()) + 1 + int(pad / cell_m)
    if rows * cols > max_cells:
        raise InputError("topview_instances", f"a top view of at most {max_cells} cells", f"{rows}x{cols}")
    flat = ij[:, 1] * cols + ij[:, 0]
    occ = np.zeros(rows * cols, bool)
    occ[flat] = True
    occ = occ.reshape(rows, cols)
    d_close = 2 * round(close_m / cell_m / 2) + 1
    if d_close >= 3:
        occ = close_mask(occ, d_close)
    d_open = 2 * round(open_m / cell_m / 2) + 1
    if d_open >= 3:
        occ = open_mask(occ, d_open)
    inst = split_touching(occ, min_distance_px=min_spacing_m / cell_m, min_peak_px=min_peak_m / cell_m,
                          neck_ratio=neck_ratio)
    grid = np.asarray(inst.labels).astype(np.int32)
    out[ok] = grid.reshape(-1)[flat]
    cells = np.zeros(len(p), np.int64)
    cells[ok] = flat
    return TopViewInstances(out, cells, grid, lo, cell_m, len(inst))


def largest_part_per_label(labels: NDArray[np.integer], n: int) -> NDArray[np.int32]:
    """*labels* ``(H, W)`` with each label ``1..n`` kept only in its largest 4-connected part (others set to 0)."""
    lab = np.asarray(labels).astype(np.int32)
    # pixels touching another label are cut so that the parts of different labels never join
    diff = np.zeros(lab.shape, bool)
    dv = (lab[1:] != lab[:-1]) & (lab[1:] > 0) & (lab[:-1] > 0)
    dh = (lab[:, 1:] != lab[:, :-1]) & (lab[:, 1:] > 0) & (lab[:, :-1] > 0)
    diff[1:] |= dv
    diff[:-1] |= dv
    diff[:, 1:] |= dh
    diff[:, :-1] |= dh
    body = (lab > 0) & ~diff
    ncc, cc = cv2.connectedComponents(body.view(np.uint8), connectivity=4)
    if ncc <= 1:
        return np.where(body, lab, 0)
    flat_cc, flat_lab = cc.reshape(-1), lab.reshape(-1)
    first = np.zeros(ncc, np.int64)
    nz = np.flatnonzero(flat_cc)
    first[flat_cc[nz]] = nz  # any pixel of each part
    part_lab = flat_lab[first]
    part_lab[0] = 0
    area = np.bincount(flat_cc, minlength=ncc).astype(np.int64)
    area[0] = -1
    order = np.lexsort((-area, part_lab))  # by label, largest first
    keep = np.zeros(ncc, bool)
    pl = part_lab[order]
    firsts = order[np.r_[True, pl[1:] != pl[:-1]]]
    keep[firsts] = True
    keep[0] = False
    return np.where(keep[cc], lab, 0)
