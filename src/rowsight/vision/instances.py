"""Plant instances of touching canopies: distance transform, peaks, marker-controlled watershed, neck test.

When two round plants touch, the vegetation mask joins them into one connected component shaped like a
figure eight. Its Euclidean distance transform (each pixel's distance to the nearest soil pixel) has a
peak at each plant's centre (the plant's inscribed radius) and a *saddle* on the ridge between them
whose height is half the width of the "neck" where the canopies meet. :func:`split_touching` splits a
component only where such a neck exists:

1. **Distance transform** (``cv2.distanceTransform``, exact L2) of the mask. Pixels outside the image
   count as vegetation (a plant cut by the border keeps its depth at the cut).
2. **Peaks**: pixels equal to the maximum of the distance within a ``(2r + 1) × (2r + 1)`` window,
   ``r = ceil(min_distance_px)``, and at least ``min_peak_px`` deep. A connected plateau of such pixels
   is one peak; of two peaks of one component closer than ``min_distance_px`` (Chebyshev distance) only
   the deeper is kept.
3. **Watershed** (:func:`skimage.segmentation.watershed`): a component with two or more peaks is flooded
   from them, as markers, over the inverted distance inside the component only. Regions meet along the
   valleys of the inverted distance, i.e. the narrowest places between the peaks.
4. **Neck test**: the saddle between two adjacent regions is the highest distance on their shared
   boundary. Two regions stay apart only if that saddle is at most ``neck_ratio`` times the lower of
   their two peaks *and* at least 1 px below it; otherwise they are merged (the most weakly separated
   pair first, the merged region keeping the deeper peak and the higher saddle to each neighbour) until
   every remaining pair is separated by a neck. An elongated or lobed plant has peaks joined by ridges
   that barely dip, so it stays one instance; two discs joined by a narrow waist are split along it.

The result is a :class:`~rowsight.vision.morphology.Components` of *instances*: every component that is
not split is one instance, with its own stats; instances are numbered in the order of the components
they come from (:func:`instance_parents` gives each one's component).
"""

from __future__ import annotations

import heapq
import math

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from rowsight.core.errors import InputError
from rowsight.vision.morphology import Components, connected_components

#: 8-connected neighbour offsets ``(dy, dx)`` that visit each pixel pair once.
_PAIRS = ((0, 1), (1, 0), (1, 1), (1, -1))


def _check(mask: NDArray[np.generic], min_distance_px: float, min_peak_px: float, neck_ratio: float) -> None:
    if np.ndim(mask) != 2:
        raise InputError(None, "an (H, W) mask", f"shape {np.shape(mask)}")
    for name, value in (("min_distance_px", min_distance_px), ("min_peak_px", min_peak_px)):
        if not (math.isfinite(value) and value >= 0):
            raise InputError(None, f"{name} >= 0", repr(value))
    if not (math.isfinite(neck_ratio) and 0.0 <= neck_ratio <= 1.0):
        raise InputError(None, "neck_ratio in [0, 1]", repr(neck_ratio))


def component_depths(distance: NDArray[np.float32], components: Components) -> NDArray[np.float64]:
    """``(N,)`` depth of each component: its largest :func:`distance_to_soil` (px; the radius of the largest
    disc that fits inside it)."""
    lab = np.asarray(components.labels)
    on = lab > 0
    depth = np.zeros(len(components) + 1)
    np.maximum.at(depth, lab[on].astype(np.intp), distance[on].astype(np.float64))
    return depth[1:]


def distance_to_soil(mask: NDArray[np.generic]) -> NDArray[np.float32]:
    """``(H, W)`` float32 exact Euclidean distance (px) of each mask pixel to the nearest non-mask pixel.

    0 off the mask; pixels outside the image count as mask (a component cut by the border is not thinned
    at the cut).

    The same mask always gives the same bits. OpenCV's exact transform can differ in the last float32 bit
    from call to call (its square root takes a vector or a scalar path depending on where the buffer lies in
    memory), and a one-bit tie decides which of two equal peaks is a seed. The squared distances of an exact
    transform are integers, so they are recovered by rounding and their square roots taken by NumPy.
    """
    m = np.ascontiguousarray(np.asarray(mask) != 0).view(np.uint8)
    d = cv2.distanceTransform(m, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    np.multiply(d, d, out=d)
    np.rint(d, out=d)
    return np.sqrt(d, out=d)


def _peak_mask(dist: NDArray[np.float32], min_distance_px: float, min_peak_px: float) -> NDArray[np.bool_]:
    """Local maxima of *dist* over a ``(2r + 1)²`` window that are at least *min_peak_px* (and > 0) deep."""
    r = max(1, math.ceil(min_distance_px))
    dil = cv2.dilate(dist, np.ones((2 * r + 1, 2 * r + 1), np.uint8))
    return (dist >= dil) & (dist >= max(min_peak_px, 1e-6))


def _component_peaks(
    peak_comp: NDArray[np.int64], peak_h: NDArray[np.float64], peak_yx: NDArray[np.float64], min_distance_px: float
) -> dict[int, NDArray[np.int64]]:
    """Peaks (0-based indices) of each component that keeps two or more, deepest first.

    Args:
        peak_comp: ``(P,)`` component index (0-based) of each peak; -1 for a peak outside every component
            (a given distance map may be deep where the mask is not, e.g. in a filled hole): never a seed.
        peak_h: ``(P,)`` depth of each peak (px).
        peak_yx: ``(P, 2)`` one pixel ``(row, col)`` of each peak (its deepest).
        min_distance_px: Of two peaks of one component closer than this (Chebyshev, px) only the deeper is
            kept (ties: the first in label order).
    """
    out: dict[int, NDArray[np.int64]] = {}
    order = np.lexsort((np.arange(len(peak_comp)), -peak_h, peak_comp))  # by component, deepest first
    starts = np.flatnonzero(np.r_[True, np.diff(peak_comp[order]) != 0])
    for s, e in zip(starts.tolist(), np.r_[starts[1:], len(order)].tolist(), strict=True):
        if e - s < 2 or peak_comp[order[s]] < 0:
            continue
        kept: list[int] = []
        kept_yx = np.empty((e - s, 2))
        for p in order[s:e].tolist():
            if not kept or np.abs(kept_yx[: len(kept)] - peak_yx[p]).max(axis=1).min() >= min_distance_px:
                kept_yx[len(kept)] = peak_yx[p]
                kept.append(p)
        if len(kept) >= 2:
            out[int(peak_comp[order[s]])] = np.asarray(kept, dtype=np.int64)
    return out


def _flood(dist: NDArray[np.float32], inside: NDArray[np.bool_], markers: NDArray[np.uint16]) -> NDArray[np.uint16]:
    """Watershed of the inverted *dist* from *markers* (1…K), restricted to *inside*; 0 outside
    (:func:`skimage.segmentation.watershed`): regions meet along the valleys of the inverted distance, the
    necks between touching plants. The flood is 8-connected, as the components are: a 4-connected one would
    leave the pixels joined to the rest by a corner only unlabelled (they then fell to the first part, whose
    stats did not count them)."""
    from skimage.segmentation import watershed

    lab = watershed(-dist, markers.astype(np.int32), mask=inside, connectivity=2)
    return np.where(inside, lab, 0).astype(np.uint16)


def _saddles(regions: NDArray[np.uint16], dist: NDArray[np.float32], k: int) -> NDArray[np.float64]:
    """``(K, K)`` saddle heights: the highest ``min(dist)`` over 8-adjacent pixel pairs of two regions
    (``-inf`` for regions that do not touch)."""
    sad = np.full((k + 1, k + 1), -np.inf)
    flat = sad.reshape(-1)  # a view: ufunc.at is much faster with one flat index than with an index tuple
    h, w = regions.shape
    for dy, dx in _PAIRS:
        y0, y1 = 0, h - dy
        x0, x1 = max(0, -dx), w - max(0, dx)
        a = regions[y0:y1, x0:x1]
        b = regions[y0 + dy : y1 + dy, x0 + dx : x1 + dx]
        edge = (a != b) & (a > 0) & (b > 0)
        if not edge.any():
            continue
        la, lb = a[edge].astype(np.intp), b[edge].astype(np.intp)
        ht = np.minimum(dist[y0:y1, x0:x1][edge], dist[y0 + dy : y1 + dy, x0 + dx : x1 + dx][edge])
        np.maximum.at(flat, la * (k + 1) + lb, ht)
        np.maximum.at(flat, lb * (k + 1) + la, ht)
    return sad[1:, 1:]


def _separated(saddle: float, hi: float, hj: float, neck_ratio: float) -> bool:
    """Whether a saddle of height *saddle* between peaks *hi* and *hj* is a neck (see :func:`split_touching`)."""
    low = min(hi, hj)
    return saddle <= min(neck_ratio * low, low - 1.0)


def _merge_regions(peaks: NDArray[np.float64], sad: NDArray[np.float64], neck_ratio: float) -> NDArray[np.int64]:
    """Group regions until every touching pair is separated by a neck; ``(K,)`` group ids ``0 … G−1``.

    Args:
        peaks: ``(K,)`` depth of each region's peak (px).
        sad: ``(K, K)`` saddle heights (:func:`_saddles`; ``-inf`` for regions that do not touch).
        neck_ratio: See :func:`split_touching`.

    The pair with the highest ``saddle / lower peak`` that is not a neck merges first (the merged region keeps
    the deeper peak and, towards each neighbour, the higher saddle); a heap of the pairs keeps this
    ``O(E log E)`` in the ``E`` touching pairs.
    """
    k = len(peaks)
    h = [float(v) for v in peaks]
    nbr: list[dict[int, float]] = [{} for _ in range(k)]
    for i, j in zip(*np.nonzero(np.triu(np.isfinite(sad), 1)), strict=True):
        nbr[int(i)][int(j)] = nbr[int(j)][int(i)] = float(sad[i, j])
    parent = list(range(k))
    heap: list[tuple[float, int, int]] = []

    def push(i: int, j: int) -> None:
        if not _separated(nbr[i][j], h[i], h[j], neck_ratio):
            heapq.heappush(heap, (-nbr[i][j] / max(min(h[i], h[j]), 1e-9), min(i, j), max(i, j)))

    for i in range(k):
        for j in nbr[i]:
            if i < j:
                push(i, j)
    while heap:
        neg, i, j = heapq.heappop(heap)
        if parent[i] != i or parent[j] != j or j not in nbr[i]:
            continue  # a pair of which one side was merged away: its successor pair was pushed then
        if neg != -nbr[i][j] / max(min(h[i], h[j]), 1e-9):
            continue  # stale score (a peak or saddle changed since; the current one was pushed)
        parent[j] = i
        h[i] = max(h[i], h[j])
        for n, sv in nbr[j].items():
            if n != i:
                nbr[i][n] = max(nbr[i].get(n, -math.inf), sv)
                nbr[n][i] = nbr[i][n]
            del nbr[n][j]
        nbr[j] = {}
        for n in nbr[i]:
            push(i, n)
    roots = np.array([_root(parent, i) for i in range(k)])
    _, dense = np.unique(roots, return_inverse=True)
    return dense.astype(np.int64)


def _root(parent: list[int], i: int) -> int:
    while parent[i] != i:
        i = parent[i]
    return i


def _split_component(
    dist: NDArray[np.float32], comp_labels: NDArray[np.integer], box: NDArray[np.float64], label: int,
    peak_labels: NDArray[np.integer], peaks: NDArray[np.int64], heights: NDArray[np.float64], neck_ratio: float,
) -> tuple[tuple[slice, slice], NDArray[np.int32]] | None:
    """Sub-instance labels (1…G, 0 elsewhere) of one component in its box crop, or ``None`` if it stays whole.

    Args:
        dist: ``(H, W)`` distance transform of the mask.
        comp_labels: ``(H, W)`` component label image.
        box: The component's ``[x1, y1, x2, y2]`` box (pixel edges).
        label: The component's label in *comp_labels*.
        peak_labels: ``(H, W)`` label image of the peak plateaus.
        peaks: Labels (in *peak_labels*) of the component's kept peaks.
        heights: Their depths (px).
        neck_ratio: See :func:`split_touching`.
    """
    x1, y1, x2, y2 = (int(v) for v in box)
    sl = (slice(y1, y2), slice(x1, x2))
    inside = comp_labels[sl] == label
    d = dist[sl]
    plab = peak_labels[sl]
    lut = np.zeros(int(plab.max()) + 1, dtype=np.uint16)
    lut[peaks] = np.arange(1, len(peaks) + 1, dtype=np.uint16)
    markers = np.where(inside, lut[plab], 0).astype(np.uint16)
    regions = _flood(d, inside, markers)
    groups = _merge_regions(heights, _saddles(regions, d, len(peaks)), neck_ratio)
    if groups.max() == 0:
        return None
    glut = np.r_[0, groups + 1].astype(np.int32)
    return sl, glut[regions]


def _crop_stats(sub: NDArray[np.int32], sl: tuple[slice, slice]) -> tuple[NDArray[np.float64], ...]:
    """Areas ``(G,)``, boxes ``(G, 4)`` and centroids ``(G, 2)`` of labels 1…G of a crop at *sl*."""
    g = int(sub.max())
    ys, xs = np.nonzero(sub)
    lab = sub[ys, xs] - 1
    areas = np.bincount(lab, minlength=g).astype(np.float64)
    cx = np.bincount(lab, weights=xs, minlength=g) / areas + sl[1].start
    cy = np.bincount(lab, weights=ys, minlength=g) / areas + sl[0].start
    boxes = np.array([(s[1].start + sl[1].start, s[0].start + sl[0].start, s[1].stop + sl[1].start,
                       s[0].stop + sl[0].start) for s in ndimage.find_objects(sub, max_label=g)], dtype=np.float64)
    return areas, boxes.reshape(-1, 4), np.column_stack([cx, cy])


def split_touching(
    mask: NDArray[np.generic],
    min_distance_px: float,
    min_peak_px: float,
    neck_ratio: float = 0.7,
    components: Components | None = None,
    distance: NDArray[np.float32] | None = None,
    peak_window_px: float | None = None,
) -> Components:
    """Split the connected components of a cleaned mask into plant instances where canopies touch.

    See the module docstring for the method.

    Args:
        mask: ``(H, W)`` bool vegetation mask (uint8 0/1 accepted), already cleaned (opened/closed).
        min_distance_px: Smallest distance (px, Chebyshev) between two plant centres. Raising it merges
            peaks further apart (fewer, larger instances; two small touching plants may stay one);
            lowering it lets closer peaks count (more candidate splits, all still subject to the neck test).
        min_peak_px: Depth a peak needs (px): the distance from the plant's centre to the nearest soil,
            i.e. the radius of the largest disc inside it. Raising it ignores thicker lobes and small
            plants leaning on big ones (they stay part of their neighbour); lowering it lets thinner
            parts become plants of their own. Peaks below it are not seeds, so a speck or a leaf tip never
            splits off.
        neck_ratio: In ``[0, 1]``: two peaks are separate plants only if the saddle between them is at
            most this fraction of the lower peak (and at least 1 px below it). Lowering it demands a
            narrower waist (fewer splits; 0 never splits); raising it splits shallower waists (1 splits at
            every peak that is at least 1 px above its saddle, cutting lobed and elongated plants).
        components: The mask's :func:`~rowsight.vision.morphology.connected_components` (8-connected),
            if already computed; ``None`` computes them.
        distance: The mask's :func:`distance_to_soil` ``(H, W)``, if already computed; ``None`` computes it.
        peak_window_px: Half-width of the window a peak must be the maximum of (``None``: *min_distance_px*).
            A big plant within *min_distance_px* of a small neighbour's centre is deeper there than the
            small plant's own peak, so the full window drops the small plant's seed; a smaller window keeps it
            (the peaks are then still thinned to *min_distance_px* apart, deepest first, and each split must
            pass the neck test).

    Returns:
        The instances: ``labels`` ``(H, W)`` (uint16 when it fits, else int32; 0 background), ``areas_px``
        ``(N,)``, ``xyxy`` ``(N, 4)`` on pixel edges and ``centroids`` ``(N, 2)`` ``(u, v)``, numbered
        in the order of the components they come from. A component that is not split keeps its stats.

    Raises:
        InputError: The mask is not 2-D, or a parameter is out of range.
    """
    _check(mask, min_distance_px, min_peak_px, neck_ratio)
    comps = components if components is not None else connected_components(mask)
    n = len(comps)
    if n == 0 or neck_ratio <= 0.0:
        return comps
    dist = distance_to_soil(mask) if distance is None else np.asarray(distance, dtype=np.float32)
    if dist.shape != np.shape(mask):
        raise InputError(None, f"a distance map of shape {np.shape(mask)}", f"shape {dist.shape}")
    window = min_distance_px if peak_window_px is None else peak_window_px
    peak_labels, npk = ndimage.label(_peak_mask(dist, window, min_peak_px), structure=np.ones((3, 3)))
    if npk < 2:
        return comps
    ys, xs = np.nonzero(peak_labels)  # peak pixels are few; a plateau's pixels share one depth
    _, first = np.unique(peak_labels[ys, xs], return_index=True)
    peak_yx = np.column_stack([ys[first], xs[first]]).astype(np.int64)
    peak_h = dist[peak_yx[:, 0], peak_yx[:, 1]].astype(np.float64)
    peak_comp = comps.labels[peak_yx[:, 0], peak_yx[:, 1]].astype(np.int64) - 1
    splits = {}
    for c, kept in _component_peaks(peak_comp, peak_h, peak_yx.astype(np.float64), min_distance_px).items():
        res = _split_component(dist, comps.labels, comps.xyxy[c], c + 1, peak_labels, kept + 1, peak_h[kept],
                               neck_ratio)
        if res is not None:
            splits[c] = res
    if not splits:
        return comps
    return _assemble(comps, splits)


def _assemble(
    comps: Components, splits: dict[int, tuple[tuple[slice, slice], NDArray[np.int32]]]
) -> Components:
    """The instance :class:`Components`: unsplit components as they are, split ones replaced by their parts."""
    n = len(comps)
    counts = np.ones(n, dtype=np.int64)
    for c, (_, sub) in splits.items():
        counts[c] = int(sub.max())
    first = np.cumsum(counts) - counts  # 0-based index of each component's first instance
    total = int(counts.sum())
    lut = np.zeros(n + 1, dtype=np.int32)
    lut[1:] = first + 1
    labels = lut[comps.labels]
    areas = np.repeat(comps.areas_px, counts)
    xyxy = np.repeat(comps.xyxy, counts, axis=0)
    cents = np.repeat(comps.centroids, counts, axis=0)
    for c, (sl, sub) in splits.items():
        part = sub > 0
        labels[sl][part] = sub[part] + first[c]
        a, b, ce = _crop_stats(sub, sl)
        rows = slice(int(first[c]), int(first[c]) + len(a))
        areas[rows], xyxy[rows], cents[rows] = a, b, ce
    if total < np.iinfo(np.uint16).max:
        labels = labels.astype(np.uint16)
    return Components(labels, areas, xyxy, cents)


def instance_parents(instances: Components, components: Components) -> NDArray[np.int64]:
    """``(N,)`` index (0-based) of the component of *components* each instance of *instances* lies in.

    Args:
        instances: :func:`split_touching`'s result.
        components: The components it split (same ``(H, W)`` label shape).
    """
    parents = np.zeros(len(instances), dtype=np.int64)
    li = np.asarray(instances.labels).ravel()
    lc = np.asarray(components.labels).ravel()
    on = li > 0
    parents[li[on].astype(np.int64) - 1] = lc[on].astype(np.int64) - 1
    return parents
