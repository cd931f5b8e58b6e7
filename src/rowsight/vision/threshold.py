"""Thresholds that turn a greenness image (or an HSV image) into a vegetation mask.

Index thresholds work on the uint8 greenness image of :func:`rowsight.vision.indices.index_u8`
(255 = most vegetation-like); a pixel is vegetation when its level is **strictly above** the threshold.

* :func:`otsu_threshold` — Otsu (1979): maximises the between-class variance. It assumes classes of
  similar spread and size; with a little vegetation on a lot of soil it lands too high (misses leaf edges).
* :func:`min_error_threshold` — Kittler & Illingworth (1986) minimum-error thresholding: fits two
  Gaussians with their own weights and variances and picks the level that minimises the classification
  error. It handles unequal class sizes and spreads (small plants on narrow-spread soil), so it is
  rowsight's default.
* a fixed level (:func:`fixed_level`), and
* :func:`hsv_mask` — ranges on hue, saturation and value, with the minimum saturation and value
  optionally a cubic polynomial of the scene illuminance (:func:`illuminance_cubic`), as in
  Visentin et al. 2023 (paper 002).

**HSV scales.** Ranges are given as in paper 002, every channel in ``[0, 1]`` (hue as a fraction of the
full circle, 0.333 = 120° = green). They are mapped to OpenCV's 8-bit HSV (``cv2.COLOR_BGR2HSV``:
``H ∈ [0, 180)`` = degrees / 2, ``S, V ∈ [0, 255]``) as ``H = 180·h``, ``S = 255·s``, ``V = 255·v``; the
lower bounds are rounded up and the upper bounds down, so a pixel is kept exactly when its value, mapped
back to ``[0, 1]``, lies inside the closed range. A hue range with ``h_min > h_max`` wraps through 0
(reds).

**Illuminance-dependent minimum S and V (paper 002, §4.2).** The paper grid-searched the six HSV bounds on
840 field images, found hue and the maxima constant over the day (maxima fixed at 1.0), and fitted a
third-degree polynomial of the illuminance to the minimum saturation and the minimum value. Its fitted
coefficients are only shown in a figure (Fig. 8B) that is not in the text, so rowsight's default
coefficients are constant (a flat polynomial equal to the fixed thresholds); calibrate yours with
:func:`fit_illuminance_cubic` from (lux, best minimum) pairs. The polynomial variable is the
illuminance in **kilolux** (``x = lux / 1000``, daylight spans about 0–120 klx), which keeps the
coefficients of a cubic well-conditioned: ``m(x) = c0 + c1·x + c2·x² + c3·x³``, clipped to ``[0, 1]``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from rowsight.core.errors import InputError

ThresholdMethod = Literal["min_error", "otsu", "fixed", "hsv"]
THRESHOLD_METHODS: tuple[str, ...] = ("min_error", "otsu", "fixed", "hsv")

Cubic = tuple[float, float, float, float]


# ------------------------------------------------------------------------------------------ histograms
def histogram_u8(image_u8: NDArray[np.uint8], mask: NDArray[np.uint8] | None = None) -> NDArray[np.float64]:
    """256-bin histogram ``(256,)`` float64 of a uint8 image (optionally only where *mask* ≠ 0)."""
    if image_u8.dtype != np.uint8:
        raise InputError(None, "a uint8 image", str(image_u8.dtype))
    h = cv2.calcHist([np.ascontiguousarray(image_u8)], [0], mask, [256], [0, 256])
    return h.reshape(256).astype(np.float64)


def _class_moments(
    hist: NDArray[np.float64],
) -> tuple[NDArray[np.float64], ...]:
    """Weights, means and variances of the classes ``[0, t]`` and ``(t, 255]`` for every ``t``."""
    total = hist.sum()
    p = hist / total
    levels = np.arange(256, dtype=np.float64)
    w0 = np.cumsum(p)
    m0 = np.cumsum(p * levels)
    s0 = np.cumsum(p * levels * levels)
    w1 = 1.0 - w0
    with np.errstate(divide="ignore", invalid="ignore"):
        mu0 = m0 / w0
        mu1 = (m0[-1] - m0) / w1
        v0 = s0 / w0 - mu0 * mu0
        v1 = (s0[-1] - s0) / w1 - mu1 * mu1
    return w0, w1, mu0, mu1, v0, v1


def otsu_from_histogram(hist: ArrayLike) -> float:
    """Otsu's level ``t`` (class 1 = levels ``> t``) from a 256-bin histogram; 0 for a constant image."""
    h = np.asarray(hist, dtype=np.float64).reshape(256)
    if h.sum() <= 0:
        return 0.0
    w0, w1, mu0, mu1, _, _ = _class_moments(h)
    between = np.where((w0 > 0) & (w1 > 0), w0 * w1 * (mu0 - mu1) ** 2, -1.0)
    between = np.nan_to_num(between, nan=-1.0)
    if between.max() <= 0:
        return 0.0
    return float(np.argmax(between))


def min_error_from_histogram(hist: ArrayLike, min_weight: float = 1e-4) -> float:
    """Kittler–Illingworth minimum-error level from a 256-bin histogram.

    Minimises ``J(t) = 1 + 2[w0 ln σ0 + w1 ln σ1] − 2[w0 ln w0 + w1 ln w1]`` over ``t`` (class 0: levels
    ``≤ t``, class 1: levels ``> t``), the error of a two-Gaussian fit.

    Args:
        hist: ``(256,)`` histogram (counts).
        min_weight: Each class must hold at least this fraction of the pixels, and a class's variance
            is floored at 1/12 level² (one quantisation step), so a near-empty or single-level tail
            cannot win. Raising it forbids very small vegetation fractions.

    Returns:
        The level ``t``; Otsu's level when no ``t`` qualifies (e.g. a two-level image).
    """
    h = np.asarray(hist, dtype=np.float64).reshape(256)
    if h.sum() <= 0:
        return 0.0
    w0, w1, _, _, v0, v1 = _class_moments(h)
    ok = (w0 >= min_weight) & (w1 >= min_weight) & np.isfinite(v0) & np.isfinite(v1)
    if not ok.any():
        return otsu_from_histogram(h)
    v0 = np.maximum(np.where(ok, v0, 1.0), 1.0 / 12.0)
    v1 = np.maximum(np.where(ok, v1, 1.0), 1.0 / 12.0)
    a0 = np.where(ok, w0, 0.5)
    a1 = np.where(ok, w1, 0.5)
    j = 1.0 + (a0 * np.log(v0) + a1 * np.log(v1)) - 2.0 * (a0 * np.log(a0) + a1 * np.log(a1))
    j = np.where(ok, j, np.inf)
    return float(np.argmin(j))


def otsu_threshold(image_u8: NDArray[np.uint8]) -> float:
    """Otsu's level of a uint8 greenness image ``(H, W)``: vegetation is ``image > level``."""
    return otsu_from_histogram(histogram_u8(image_u8))


def min_error_threshold(image_u8: NDArray[np.uint8]) -> float:
    """Kittler–Illingworth minimum-error level of a uint8 greenness image ``(H, W)``."""
    return min_error_from_histogram(histogram_u8(image_u8))


def fixed_level(value: float) -> float:
    """A fixed greenness level (identity, for symmetry with the automatic methods); ``> level`` is kept."""
    return float(value)


def auto_level(
    image_u8: NDArray[np.uint8], method: Literal["min_error", "otsu"], floor: float | None = None
) -> float:
    """Automatic level of *image_u8* ``(H, W)`` uint8, raised to *floor* (greenness units) if given."""
    hist = histogram_u8(image_u8)
    level = min_error_from_histogram(hist) if method == "min_error" else otsu_from_histogram(hist)
    return max(level, floor) if floor is not None else level


def apply_level(image_u8: NDArray[np.uint8], level: float) -> NDArray[np.bool_]:
    """``(H, W)`` bool mask ``image_u8 > level`` (fractional levels allowed)."""
    t = math.floor(level)
    if t < 0:
        return np.ones(image_u8.shape, dtype=bool)
    if t >= 255:
        return np.zeros(image_u8.shape, dtype=bool)
    _, m = cv2.threshold(image_u8, t, 1, cv2.THRESH_BINARY)
    return m.view(bool)


# ------------------------------------------------------------------------------------------ HSV
@dataclass(frozen=True)
class HsvRange:
    """Closed HSV box, every channel in ``[0, 1]`` (hue: fraction of the circle).

    ``h_min > h_max`` wraps through hue 0. Widening any bound keeps more pixels.
    """

    h_min: float = 0.14
    h_max: float = 0.50
    s_min: float = 0.30
    s_max: float = 1.0
    v_min: float = 0.25
    v_max: float = 1.0

    def __post_init__(self) -> None:
        for name in ("h_min", "h_max", "s_min", "s_max", "v_min", "v_max"):
            v = getattr(self, name)
            if not (0.0 <= v <= 1.0) or not math.isfinite(v):
                raise InputError(None, f"HsvRange.{name} in [0, 1]", repr(v))
        if self.s_min > self.s_max or self.v_min > self.v_max:
            got = f"S {self.s_min}..{self.s_max}, V {self.v_min}..{self.v_max}"
            raise InputError(None, "HSV minima <= maxima", got)

    def opencv_bounds(self) -> list[tuple[NDArray[np.uint8], NDArray[np.uint8]]]:
        """``cv2.inRange`` ``(lower, upper)`` pairs on OpenCV 8-bit HSV (two pairs when hue wraps)."""

        def lo(x: float, full: float) -> int:
            return int(min(max(math.ceil(x * full - 1e-9), 0), 255))

        def hi(x: float, full: float, top: int) -> int:
            return int(min(max(math.floor(x * full + 1e-9), 0), top))

        s0, s1 = lo(self.s_min, 255), hi(self.s_max, 255, 255)
        v0, v1 = lo(self.v_min, 255), hi(self.v_max, 255, 255)
        h0, h1 = lo(self.h_min, 180), hi(self.h_max, 180, 179)
        if self.h_min <= self.h_max:
            spans = [(min(h0, 179), h1)]
        else:
            spans = [(min(h0, 179), 179), (0, h1)]
        return [
            (np.array([a, s0, v0], dtype=np.uint8), np.array([b, s1, v1], dtype=np.uint8)) for a, b in spans
        ]


def hsv_mask(image_bgr: NDArray[np.uint8], hsv_range: HsvRange) -> NDArray[np.bool_]:
    """``(H, W)`` bool: pixels of a BGR uint8 image inside *hsv_range* (see the module note on scales)."""
    hsv = cv2.cvtColor(image_bgr, cv2.COLOR_BGR2HSV)
    out: NDArray[np.uint8] | None = None
    for lower, upper in hsv_range.opencv_bounds():
        m = cv2.inRange(hsv, lower, upper)
        out = m if out is None else cv2.bitwise_or(out, m)
    assert out is not None
    return out > 0


def illuminance_cubic(
    illuminance_lux: float | ArrayLike, coeffs: Sequence[float]
) -> float | NDArray[np.float64]:
    """``c0 + c1·x + c2·x² + c3·x³`` with ``x = lux / 1000`` (kilolux), clipped to ``[0, 1]``.

    Args:
        illuminance_lux: Scene illuminance in lux (scalar or array), ``>= 0``.
        coeffs: ``(c0, c1, c2, c3)`` in ascending powers of kilolux.

    Returns:
        The bound (S or V, in ``[0, 1]``); a float for a scalar input.
    """
    c = tuple(float(v) for v in coeffs)
    if len(c) != 4:
        raise InputError(None, "4 cubic coefficients (c0, c1, c2, c3)", str(len(c)))
    x = np.asarray(illuminance_lux, dtype=np.float64) / 1000.0
    if np.any(~np.isfinite(x)) or np.any(x < 0):
        raise InputError(None, "a finite illuminance >= 0 lux", repr(illuminance_lux))
    y = np.clip(c[0] + x * (c[1] + x * (c[2] + x * c[3])), 0.0, 1.0)
    return float(y) if y.ndim == 0 else y


def fit_illuminance_cubic(illuminance_lux: ArrayLike, best_min: ArrayLike) -> Cubic:
    """Least-squares cubic ``(c0, c1, c2, c3)`` (kilolux powers) through calibration pairs.

    Args:
        illuminance_lux: ``(K,)`` measured illuminances in lux, ``K >= 4``.
        best_min: ``(K,)`` best minimum S (or V) in ``[0, 1]`` found at each illuminance (e.g. by a grid
            search against hand-labelled masks, as paper 002 did).

    Returns:
        Coefficients for :func:`illuminance_cubic`.
    """
    x = np.asarray(illuminance_lux, dtype=np.float64).reshape(-1) / 1000.0
    y = np.asarray(best_min, dtype=np.float64).reshape(-1)
    if len(x) != len(y) or len(x) < 4:
        raise InputError(None, "at least 4 (lux, value) pairs of equal length", f"{len(x)} and {len(y)}")
    c3, c2, c1, c0 = np.polyfit(x, y, 3)
    return (float(c0), float(c1), float(c2), float(c3))


def illuminance_hsv_range(
    illuminance_lux: float | None,
    base: HsvRange,
    s_min_coeffs: Sequence[float],
    v_min_coeffs: Sequence[float],
) -> HsvRange:
    """The HSV range to use at *illuminance_lux*: *base* with its ``s_min``/``v_min`` from the cubics.

    With ``illuminance_lux=None`` (no light meter) *base* is returned unchanged (the paper's fixed
    thresholding). Hue and the maxima never change with illuminance. A minimum above its maximum is
    lowered to the maximum.
    """
    if illuminance_lux is None:
        return base
    s_min = min(float(illuminance_cubic(illuminance_lux, s_min_coeffs)), base.s_max)
    v_min = min(float(illuminance_cubic(illuminance_lux, v_min_coeffs)), base.v_max)
    return HsvRange(base.h_min, base.h_max, s_min, base.s_max, v_min, base.v_max)
