"""Plant instances split in a metric top view: vegetation points from depth rasterised on a ground grid.

A tilted camera sees a tall plant in front of a smaller one behind it as one blob: the front canopy hides the
back plant's near half, and in the image the two join along a long occlusion edge with no neck. Seen from
above, the same leaves are two round canopies that touch at most. :func:`topview_instances` therefore puts
every vegetation pixel with a depth at its horizontal position ``(x, y)`` (robot frame, metres), marks the
occupied cells of a ``cell_m`` grid, closes the small gaps left by the sampling (far pixels are a few
millimetres apart), opens at a metric diameter (thin leaves of weeds leaning on a crop go), and splits the
occupancy at its necks (:func:`rowsight.vision.instances.split_touching`, all sizes in metres). Each pixel then
takes its cell's instance.

**Heights.** Where two canopies overlap by more than a few centimetres their top-view outline has no neck
left, but their leaf tips still meet low: a leaf droops towards its tip. With the points' heights above the
soil, a *canopy height model* (the highest point per cell, smoothed over the empty cells) gives each plant a
*core*, the canopy at least ``core_height_m`` high with its holes filled (a cupped rosette is low at its
centre); each instance of the outline split is split again at the necks of the core. A small plant beside a
big one has a shallower seed than the big plant a few centimetres away, so a small ``peak_window_m`` keeps its
seed (the seeds are still thinned to ``min_spacing_m`` and every split passes the neck test).

**The view's edge.** A plant cut by the image border leaves a sliver in view; measured against soil on every
side it is too thin for a seed, joins its whole neighbour, and the joined instance — touching the border — is
dropped with it. Given the boundary of the view (``view_xy_m``), the cells beyond it are *unknown*: the sliver's
depth is measured only against soil that was seen, as if the plant went on, and it splits off at its neck.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from rowsight.core.arrays import frozen
from rowsight.core.errors import InputError
from rowsight.vision.instances import distance_to_soil, split_touching
from rowsight.vision.morphology import close_mask, disk, fill_small_holes, open_mask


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
                      neck_ratio: float = 0.7, max_cells: int = 4_000_000,
                      height_m: NDArray[np.floating] | None = None, height_neck_ratio: float = 0.0,
                      core_height_m: float = 0.02, height_sigma_m: float = 0.01,
                      peak_window_m: float | None = None, core_min_peak_m: float | None = None,
                      view_xy_m: NDArray[np.floating] | None = None) -> TopViewInstances:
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
        height_m: ``(N,)`` height of each point above the soil, metres, or ``None``. With it (and
            ``height_neck_ratio > 0``) each instance of the outline split is split again at the necks of its
            *core* (module docstring): canopies that overlap so far that their outline has no neck still
            meet where their leaf tips lie low.
        height_neck_ratio: Neck test of the core split (as *neck_ratio*, on the core's distance to its edge).
            Raising it splits shallower waists; 0 turns the core split off.
        core_height_m: The core is the canopy at least this high above the soil (holes inside filled).
            Raising it opens necks between plants whose touching leaves stand higher, and shrinks low flat
            plants until they drop out of the split (they then stay with their neighbour).
        height_sigma_m: Gaussian smoothing of the canopy height model, metres (fills the cells without a
            point; higher also flattens small leaf bumps).
        peak_window_m: Half-width of the window a seed of the core split must be the deepest of, metres
            (``None``: *min_spacing_m*; see :func:`~rowsight.vision.instances.split_touching`).
        core_min_peak_m: Least inscribed radius of a seed of the core split, metres (``None``: *min_peak_m*).
            Higher keeps a partly hidden plant, whose visible core is thin and lobed, in one piece.
        view_xy_m: ``(K, 2)`` the boundary of what the camera sees (the image border's points, in order), or
            ``None``. Cells outside it are *unknown*, not soil: a plant cut by the border is measured as if it
            went on beyond it, so its seed is as deep as its visible width allows and it splits from a whole
            neighbour at their neck instead of joining it (the joined instance would touch the border and be
            dropped with it). ``None`` treats everything off the points as soil.

    Raises:
        InputError: Bad shapes or parameters, or a grid over *max_cells*.
    """
    p = np.asarray(xy_m, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 2:
        raise InputError("topview_instances", "points of shape (N, 2)", f"shape {p.shape}")
    if height_m is not None and np.shape(height_m) != (len(p),):
        raise InputError("topview_instances", f"heights of shape ({len(p)},)", f"shape {np.shape(height_m)}")
    if not (math.isfinite(cell_m) and cell_m > 0):
        raise InputError("topview_instances", "cell_m > 0", repr(cell_m))
    x, y = p[:, 0], p[:, 1]  # column by column: a reduction over the short axis of (N, 2) is slow
    ok = np.isfinite(x) & np.isfinite(y)
    if height_m is not None:
        ok &= np.isfinite(np.asarray(height_m, np.float64))
    out = np.zeros(len(p), np.int32)
    if not ok.any():
        return TopViewInstances(out, np.zeros(len(p), np.int64), np.zeros((1, 1), np.int32), np.zeros(2), cell_m, 0)
    x, y = x[ok], y[ok]
    pad = 2 * (open_m + close_m) + 2 * cell_m
    lo = np.array([x.min(), y.min()]) - pad
    ci = ((x - lo[0]) / cell_m).astype(np.int64)
    ri = ((y - lo[1]) / cell_m).astype(np.int64)
    cols, rows = int(ci.max()) + 1 + int(pad / cell_m), int(ri.max()) + 1 + int(pad / cell_m)
    if rows * cols > max_cells:
        raise InputError("topview_instances", f"a top view of at most {max_cells} cells", f"{rows}x{cols}")
    flat = ri * cols + ci
    occ = np.zeros(rows * cols, bool)
    occ[flat] = True
    occ = occ.reshape(rows, cols)
    d_close = 2 * round(close_m / cell_m / 2) + 1
    if d_close >= 3:
        occ = close_mask(occ, d_close)
    d_open = 2 * round(open_m / cell_m / 2) + 1
    if d_open >= 3:
        occ = open_mask(occ, d_open)
    unknown = None if view_xy_m is None else _outside_view(view_xy_m, lo, cell_m, (rows, cols), max(d_close, 3))
    inst = split_touching(occ, min_distance_px=min_spacing_m / cell_m, min_peak_px=min_peak_m / cell_m,
                          neck_ratio=neck_ratio, distance=_distance(occ, unknown))
    if height_m is not None and height_neck_ratio > 0 and len(inst):
        chm = canopy_height_model(flat, np.asarray(height_m, np.float64)[ok], (rows, cols), height_sigma_m / cell_m)
        core = fill_small_holes(occ & (chm >= core_height_m), rows * cols)  # every enclosed hole
        core_peak = min_peak_m if core_min_peak_m is None else core_min_peak_m
        window = None if peak_window_m is None else peak_window_m / cell_m
        inst = split_touching(occ, min_distance_px=min_spacing_m / cell_m, min_peak_px=core_peak / cell_m,
                              neck_ratio=height_neck_ratio, components=inst, distance=_distance(core, unknown),
                              peak_window_px=window)
    grid = np.asarray(inst.labels).astype(np.int32)
    out[ok] = grid.reshape(-1)[flat]
    cells = np.zeros(len(p), np.int64)
    cells[ok] = flat
    return TopViewInstances(out, cells, grid, lo, cell_m, len(inst))


def _outside_view(view_xy_m: NDArray[np.floating], lo: NDArray[np.float64], cell_m: float,
                  shape: tuple[int, int], grow_cells: int) -> NDArray[np.bool_] | None:
    """``shape`` bool: the grid cells outside the polygon *view_xy_m*, grown by a disc of *grow_cells*
    (the gap the closing fills: a sliver of soil cells between the border's points and the plant's cells is
    rounding, not soil); ``None`` if the polygon has no area."""
    v = np.asarray(view_xy_m, dtype=np.float64).reshape(-1, 2)
    v = v[np.isfinite(v).all(axis=1)]
    if len(v) < 3:
        return None
    inside = np.zeros(shape, np.uint8)
    cv2.fillPoly(inside, [np.round((v - lo) / cell_m - 0.5).astype(np.int32).reshape(-1, 1, 2)], 1)
    return cv2.dilate((inside == 0).view(np.uint8), disk(grow_cells)) > 0


def _distance(mask: NDArray[np.bool_], unknown: NDArray[np.bool_] | None) -> NDArray[np.float32]:
    """Distance to the nearest soil cell within *mask* (0 outside it); *unknown* cells are not soil."""
    if unknown is None:
        return distance_to_soil(mask)
    d = distance_to_soil(mask | unknown)
    d[~mask] = 0.0
    return d


def canopy_height_model(flat: NDArray[np.int64], height_m: NDArray[np.float64], shape: tuple[int, int],
                        sigma_cells: float) -> NDArray[np.float64]:
    """``shape`` canopy height model: the highest point of each cell (points at flat cell indices *flat*, heights
    *height_m*), smoothed by a Gaussian of *sigma_cells* normalised by the cells that hold a point (an empty
    cell takes its neighbours' height instead of 0). Cells with no point within about 2σ are 0."""
    top = np.full(shape[0] * shape[1], -np.inf)
    np.maximum.at(top, flat, height_m)
    have = np.isfinite(top)
    top = np.where(have, np.maximum(top, 0.0), 0.0).reshape(shape).astype(np.float32)
    w = have.reshape(shape).astype(np.float32)
    if sigma_cells > 0:
        k = 2 * math.ceil(2 * sigma_cells) + 1
        num = cv2.GaussianBlur(top, (k, k), sigma_cells, borderType=cv2.BORDER_CONSTANT)
        den = cv2.GaussianBlur(w, (k, k), sigma_cells, borderType=cv2.BORDER_CONSTANT)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(den > 0.05, num / den, 0.0).astype(np.float64)
    return top.astype(np.float64)


def _touches_other_label(labels: NDArray[np.integer]) -> NDArray[np.bool_]:
    """``(H, W)`` whether each labelled pixel has a 4-neighbour of another non-zero label (False off the labels)."""
    lab = np.asarray(labels)
    if lab.dtype == np.uint16 or (lab.size and 0 <= lab.min() and lab.max() < 65535):
        # grey morphology over the 4-neighbourhood: a larger neighbour shows in the dilation; a smaller non-zero
        # one in the erosion of labels − 1, where 0 wraps to the largest value and so never wins
        u = lab.astype(np.uint16, copy=False)
        cross = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))
        um1 = u - np.uint16(1)
        return ((cv2.dilate(u, cross) > u) | (cv2.erode(um1, cross) < um1)) & (u > 0)
    diff = np.zeros(lab.shape, bool)
    dv = (lab[1:] != lab[:-1]) & (lab[1:] > 0) & (lab[:-1] > 0)
    dh = (lab[:, 1:] != lab[:, :-1]) & (lab[:, 1:] > 0) & (lab[:, :-1] > 0)
    diff[1:] |= dv
    diff[:-1] |= dv
    diff[:, 1:] |= dh
    diff[:, :-1] |= dh
    return diff


def largest_part_per_label(labels: NDArray[np.integer], n: int) -> NDArray[np.int32]:
    """*labels* ``(H, W)`` with each label ``1..n`` kept only in its largest 4-connected part (others set to 0)."""
    lab = np.asarray(labels).astype(np.int32)
    body = (lab > 0) & ~_touches_other_label(labels)  # cut so that the parts of different labels never join
    ncc, cc = cv2.connectedComponents(body.view(np.uint8), connectivity=4)  # (with stats it is 5x slower)
    if ncc <= 1:
        return np.where(body, lab, 0)
    nz = np.flatnonzero(body)
    part = cc.reshape(-1)[nz]
    area = np.bincount(part, minlength=ncc).astype(np.int64)
    first = np.zeros(ncc, np.int64)
    first[part] = nz  # any pixel of each part
    part_lab = lab.reshape(-1)[first]
    part_lab[0] = 0
    area[0] = -1
    order = np.lexsort((-area, part_lab))  # by label, largest first
    pl = part_lab[order]
    firsts = order[np.r_[True, pl[1:] != pl[:-1]]]
    lut = np.zeros(ncc, np.int32)
    lut[firsts] = part_lab[firsts]
    lut[0] = 0
    return np.take(lut, cc)
