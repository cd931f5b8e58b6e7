"""Adaptive merging of mask fragments into plants (paper 002, Visentin et al. 2023, §2.5).

The paper: "we perform an adaptive merging of the non-connected clusters using the relative distance and
the area as discriminants. For each cluster we compute the nearest neighbor and merge the smaller into
the larger if within a certain distance". The distance and its threshold are not given; rowsight's
reading:

* **distance** between two fragments = the Euclidean gap between their bounding boxes (0 when the boxes
  touch or overlap). It is cheap, and for leaves of one plant spread around its centre it measures how
  far apart they are better than centroid distance does.
* **threshold** scales with the *larger* fragment's size: fragment ``j`` (smaller) joins fragment ``i``
  (larger) when ``gap(i, j) <= distance_frac · d_i`` (capped at ``max_distance_px``), with
  ``d_i = 2·sqrt(area_i / π)`` the equivalent-disc diameter of ``i``. A big plant thus gathers its
  stray leaves from further away than a small weed does, and two small weeds far apart stay separate.
* **area**: the smaller fragment must have at most ``area_ratio`` times the larger one's area, so two
  similar-sized neighbouring plants (``area_ratio < 1``) are not fused.
* each fragment only looks at its **nearest** neighbour; accepted pairs are unioned (so a chain
  small → medium → large ends in one plant), and the pass is repeated on the merged groups (union
  boxes, summed areas) until nothing changes.

Everything is vectorised NumPy over fragments (never over pixels); the nearest-neighbour search uses
exact pairwise box gaps in blocks (fragments are few after the area filter).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components as graph_components

from rowsight.core.boxes import as_xyxy
from rowsight.core.errors import InputError

_BLOCK = 1024


@dataclass(frozen=True)
class MergeParams:
    """Parameters of :func:`merge_fragments`.

    Attributes:
        distance_frac: Gap allowed, as a fraction of the larger fragment's equivalent diameter. Raising
            it merges stray leaves from further away (and, too high, neighbouring plants); 0 disables
            merging.
        max_distance_px: Upper bound on the allowed gap in pixels (``None``: no bound).
        area_ratio: The smaller fragment may have at most this fraction of the larger one's area (in
            ``(0, 1]``). Lowering it keeps similar-sized neighbours apart.
        max_iter: Maximum number of merge passes.
    """

    distance_frac: float = 0.5
    max_distance_px: float | None = None
    area_ratio: float = 1.0
    max_iter: int = 8

    def __post_init__(self) -> None:
        if self.distance_frac < 0:
            raise InputError(None, "merge distance_frac >= 0", repr(self.distance_frac))
        if not 0 < self.area_ratio <= 1:
            raise InputError(None, "merge area_ratio in (0, 1]", repr(self.area_ratio))
        if self.max_distance_px is not None and self.max_distance_px < 0:
            raise InputError(None, "merge max_distance_px >= 0 or None", repr(self.max_distance_px))


def box_gaps(a: ArrayLike, b: ArrayLike) -> NDArray[np.float64]:
    """Pairwise Euclidean gaps ``(N, M)`` between boxes *a* ``(N, 4)`` and *b* ``(M, 4)`` (0 if touching)."""
    a, b = as_xyxy(a), as_xyxy(b)
    dx = np.maximum(0.0, np.maximum(a[:, None, 0], b[None, :, 0]) - np.minimum(a[:, None, 2], b[None, :, 2]))
    dy = np.maximum(0.0, np.maximum(a[:, None, 1], b[None, :, 1]) - np.minimum(a[:, None, 3], b[None, :, 3]))
    return np.hypot(dx, dy)


def _nearest(xyxy: NDArray[np.float64]) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """Index and gap of each box's nearest other box (ties → lowest index)."""
    n = len(xyxy)
    nn = np.zeros(n, dtype=np.int64)
    gap = np.full(n, np.inf)
    for s in range(0, n, _BLOCK):
        g = box_gaps(xyxy[s : s + _BLOCK], xyxy)
        rows = np.arange(g.shape[0])
        g[rows, rows + s] = np.inf
        nn[s : s + _BLOCK] = np.argmin(g, axis=1)
        gap[s : s + _BLOCK] = g[rows, nn[s : s + _BLOCK]]
    return nn, gap


def _group_boxes(xyxy: NDArray[np.float64], groups: NDArray[np.int64], k: int) -> NDArray[np.float64]:
    out = np.empty((k, 4))
    out[:, :2] = np.inf
    out[:, 2:] = -np.inf
    np.minimum.at(out[:, 0], groups, xyxy[:, 0])
    np.minimum.at(out[:, 1], groups, xyxy[:, 1])
    np.maximum.at(out[:, 2], groups, xyxy[:, 2])
    np.maximum.at(out[:, 3], groups, xyxy[:, 3])
    return out


def merge_fragments(
    xyxy: ArrayLike, areas_px: ArrayLike, params: MergeParams = MergeParams()
) -> NDArray[np.int64]:
    """Group fragments into plants (see the module docstring for the rule).

    Args:
        xyxy: ``(N, 4)`` fragment boxes in pixels.
        areas_px: ``(N,)`` fragment areas in pixels².
        params: The merge rule's parameters.

    Returns:
        ``(N,)`` int64 group id of each fragment, ``0 … K−1``, numbered in order of each group's first
        fragment (deterministic).
    """
    boxes = as_xyxy(xyxy)
    areas = np.asarray(areas_px, dtype=np.float64).reshape(-1)
    n = len(boxes)
    if len(areas) != n:
        raise InputError(None, f"{n} fragment areas", str(len(areas)))
    groups = np.arange(n, dtype=np.int64)
    if n < 2 or params.distance_frac <= 0:
        return groups
    k = n
    g_boxes, g_areas = boxes, areas
    for _ in range(params.max_iter):
        nn, gap = _nearest(g_boxes)
        me = np.arange(k)
        big = np.where(g_areas[nn] > g_areas[me], nn, me)
        big = np.where(g_areas[nn] == g_areas[me], np.minimum(nn, me), big)
        small = np.where(big == me, nn, me)
        limit = params.distance_frac * 2.0 * np.sqrt(g_areas[big] / np.pi)
        if params.max_distance_px is not None:
            limit = np.minimum(limit, params.max_distance_px)
        ok = (gap <= limit) & (g_areas[small] <= params.area_ratio * g_areas[big])
        if not ok.any():
            break
        graph = coo_matrix((np.ones(int(ok.sum())), (big[ok], small[ok])), shape=(k, k))
        k_new, lab = graph_components(graph, directed=False)
        if k_new == k:
            break
        lab = _first_seen_order(lab.astype(np.int64))
        groups = lab[groups]
        g_boxes = _group_boxes(g_boxes, lab, k_new)
        g_areas = np.bincount(lab, weights=g_areas, minlength=k_new)
        k = k_new
    return _first_seen_order(groups)


def _first_seen_order(labels: NDArray[np.int64]) -> NDArray[np.int64]:
    """Renumber labels ``0 … K−1`` in order of first appearance."""
    _, first, inverse = np.unique(labels, return_index=True, return_inverse=True)
    order = np.argsort(np.argsort(first, kind="stable"), kind="stable")
    return order[inverse].astype(np.int64)
