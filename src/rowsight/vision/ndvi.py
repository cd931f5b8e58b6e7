"""NDVI from registered red and near-infrared reflectance bands, its vegetation mask and per-plant statistics.

``NDVI = (NIR − Red) / (NIR + Red)`` on reflectances (any common scale). Green and red (anthocyanin-rich)
leaves alike reflect strongly in the NIR and absorb red, so NDVI separates both from soil where colour
indices such as ExG miss red cabbage. :func:`ndvi_image` gives NaN where the bands give no value
(a missing or non-positive sum, non-finite input). :func:`ndvi_vegetation` thresholds it with Otsu's level
clamped to a plausible range; :func:`label_stats` gives per-label means and low quantiles in one sort.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from rowsight.core.arrays import frozen
from rowsight.core.errors import InputError

#: Default clamp of the automatic NDVI threshold: bare soil is ≈ 0.05–0.25, living leaves ≈ 0.5–0.9.
NDVI_LEVEL_RANGE: tuple[float, float] = (0.25, 0.55)


def ndvi_image(nir: ArrayLike, red: ArrayLike) -> NDArray[np.float32]:
    """``(H, W)`` float32 NDVI of two registered bands; NaN where ``NIR + Red <= 0`` or a value is not finite.

    Args:
        nir: ``(H, W)`` near-infrared reflectance (any numeric dtype, the same scale as *red*).
        red: ``(H, W)`` red-band reflectance.

    Raises:
        InputError: The bands are not 2-D or differ in shape.
    """
    n = np.asarray(nir, dtype=np.float32)
    r = np.asarray(red, dtype=np.float32)
    if n.ndim != 2 or n.shape != r.shape:
        raise InputError("ndvi_image", "two (H, W) bands of one shape", f"nir {n.shape}, red {r.shape}")
    n, r = np.ascontiguousarray(n), np.ascontiguousarray(r)
    s = cv2.add(n, r)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = cv2.divide(cv2.subtract(n, r), s)
        bad = ~(s > 0)  # also NaN sums
    if bad.any():
        out[bad] = np.nan
    return out


def _uniform_histogram(v: NDArray[np.float64], bins: int, lo: float, hi: float
                       ) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """``np.histogram(v, bins, range=(lo, hi))`` of values already in ``[lo, hi]``, bin for bin (the same
    index arithmetic and edge corrections), by one ``bincount`` instead of NumPy's general path (3× faster)."""
    edges = np.linspace(lo, hi, bins + 1)
    idx = ((v - lo) * (bins / (hi - lo))).astype(np.intp)
    idx[idx == bins] -= 1
    idx[v < edges[idx]] -= 1
    idx[(v >= edges[idx + 1]) & (idx != bins - 1)] += 1
    return np.bincount(idx, minlength=bins), edges


def otsu_level(values: NDArray[np.floating], lo: float = -1.0, hi: float = 1.0, bins: int = 256) -> float:
    """Otsu's threshold of the finite *values* in ``[lo, hi]`` (histogram of *bins* cells); NaN when fewer than 2."""
    v = np.asarray(values, dtype=np.float64).reshape(-1)
    v = v[np.isfinite(v)]
    if v.size < 2:
        return math.nan
    hist, edges = _uniform_histogram(np.clip(v, lo, hi), bins, lo, hi)
    centres = (edges[:-1] + edges[1:]) / 2
    w = hist.astype(np.float64)
    w0 = np.cumsum(w)
    w1 = w0[-1] - w0
    m = np.cumsum(w * centres)
    mu0 = np.divide(m, w0, out=np.zeros_like(m), where=w0 > 0)
    mu1 = np.divide(m[-1] - m, w1, out=np.zeros_like(m), where=w1 > 0)
    between = w0 * w1 * (mu0 - mu1) ** 2
    k = int(np.argmax(between))
    return float(edges[k + 1])


def ndvi_vegetation(
    ndvi: NDArray[np.floating], level_range: tuple[float, float] = NDVI_LEVEL_RANGE, step: int = 2,
    low_level: float | None = None,
) -> tuple[NDArray[np.bool_], float]:
    """Vegetation mask of an NDVI image: above Otsu's level of every *step*-th pixel, clamped to *level_range*.

    The clamp keeps a soil-only view empty (Otsu would split soil noise) and a view full of canopy whole
    (Otsu would split leaves from leaves).

    With *low_level* below that level the threshold is a hysteresis: pixels above *low_level* are kept where
    their 8-connected component of such pixels holds a pixel above the level (the pale leaf tips of a plant
    with a low NDVI, grown from its confident core; soil specks above *low_level* alone stay out).

    Returns:
        ``(mask, level)``: ``(H, W)`` bool (NaN pixels are not vegetation) and the (high) level used.
    """
    lo, hi = level_range
    if not (math.isfinite(lo) and math.isfinite(hi) and -1.0 <= lo <= hi <= 1.0):
        raise InputError("ndvi_vegetation", "level_range with -1 <= lo <= hi <= 1", repr(level_range))
    a = np.asarray(ndvi)
    level = otsu_level(a[::step, ::step])
    level = lo if not math.isfinite(level) else min(max(level, lo), hi)
    with np.errstate(invalid="ignore"):
        high = a > level
        if low_level is None or not low_level < level:
            return high, level
        low = a > low_level
    try:  # 16-bit labels halve the labelling's time; OpenCV refuses them past 65535 components
        n, comp = cv2.connectedComponents(low.view(np.uint8), connectivity=8, ltype=cv2.CV_16U)
    except cv2.error:
        n, comp = cv2.connectedComponents(low.view(np.uint8), connectivity=8)
    if comp.dtype == np.uint16:  # which components hold a high pixel: a histogram of the labels kept on *high*
        # (the labels times the mask, then an unmasked histogram: 2x faster than a masked one, 4x than a gather)
        seeded = cv2.calcHist([comp * high], [0], None, [n], [0, n]).reshape(-1) > 0
    else:
        seeded = np.zeros(n, bool)
        seeded[comp[high]] = True
    seeded[0] = False
    unseeded = np.flatnonzero(~seeded[1:]) + 1
    if len(unseeded) <= 8:  # few soil specks: clear them from *low* (much cheaper than a full lookup)
        out = low.copy()
        for k in unseeded.tolist():
            out &= comp != k
        return out, level
    if n <= 256:  # a byte lookup table: a third of the time of a gather
        lut = np.zeros(256, np.uint8)
        lut[:n] = seeded
        return cv2.LUT(comp.astype(np.uint8), lut).view(bool), level
    return np.take(seeded, comp), level


@dataclass(frozen=True, eq=False)
class LabelStats:
    """Statistics of one value image over labels ``1..N``.

    Attributes:
        count: ``(N,)`` int64 finite values per label.
        mean: ``(N,)`` float64 mean (NaN for a label without values).
        p10: ``(N,)`` float64 10th percentile (linear interpolation; NaN without values).
        median: ``(N,)`` float64 median.
    """

    count: NDArray[np.int64]
    mean: NDArray[np.float64]
    p10: NDArray[np.float64]
    median: NDArray[np.float64]

    def __post_init__(self) -> None:
        for name in ("count", "mean", "p10", "median"):
            object.__setattr__(self, name, frozen(np.array(getattr(self, name))))

    def __len__(self) -> int:
        return len(self.count)


def _quantile_sorted(vals: NDArray[np.float64], starts: NDArray[np.int64], counts: NDArray[np.int64],
                     q: float) -> NDArray[np.float64]:
    out = np.full(len(counts), np.nan)
    has = counts > 0
    pos = starts[has] + q * (counts[has] - 1)
    lo = np.floor(pos).astype(np.int64)
    hi = np.minimum(lo + 1, starts[has] + counts[has] - 1)
    frac = pos - lo
    out[has] = vals[lo] * (1 - frac) + vals[hi] * frac
    return out


def _label_value_order(lv: NDArray[np.int64], vv: NDArray[np.floating], n_labels: int) -> NDArray[np.intp]:
    """By label, then value, as ``np.lexsort((vv, lv))`` up to the order of equal values (which are equal): a value
    sort, then a stable (radix) label sort."""
    order = np.argsort(vv)
    key = lv[order].astype(np.uint16) if n_labels < 65536 else lv[order]
    return order[np.argsort(key, kind="stable")]


def label_stats(values: ArrayLike, labels: ArrayLike, n_labels: int) -> LabelStats:
    """Per-label count, mean, 10th percentile and median of the finite *values* (one sort, vectorised).

    Args:
        values: ``(H, W)`` (or any shape) float values, NaN = none (e.g. :func:`ndvi_image`).
        labels: Integer labels of the same shape; 0 = background, ``1..n_labels`` = plants.
        n_labels: Number of labels N.

    Raises:
        InputError: Shapes differ or *n_labels* is negative.
    """
    v = np.asarray(values, dtype=np.float64)
    lab = np.asarray(labels)
    if v.shape != lab.shape:
        raise InputError("label_stats", f"labels of the values' shape {v.shape}", f"shape {lab.shape}")
    if n_labels < 0:
        raise InputError("label_stats", "n_labels >= 0", repr(n_labels))
    sel = (lab > 0) & (lab <= n_labels) & np.isfinite(v)
    lv = lab[sel].astype(np.int64) - 1
    vv = v[sel]
    order = _label_value_order(lv, vv, n_labels)
    lv, vv = lv[order], vv[order]
    counts = np.bincount(lv, minlength=n_labels).astype(np.int64)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
    sums = np.bincount(lv, weights=vv, minlength=n_labels)
    mean = np.divide(sums, counts, out=np.full(n_labels, np.nan), where=counts > 0)
    return LabelStats(counts, mean, _quantile_sorted(vv, starts, counts, 0.10),
                      _quantile_sorted(vv, starts, counts, 0.5))
