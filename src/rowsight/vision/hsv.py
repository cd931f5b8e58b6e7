"""Paper 002's plant segmentation (Visentin et al. 2023, §2.5 and Fig. 2), sized in metres.

Pipeline of :func:`segment_plants` on one RGB image:

1. **HSV box** (:class:`~rowsight.vision.threshold.HsvRange`, every channel on a ``[0, 1]`` scale; OpenCV's
   8-bit HSV has ``H ∈ [0, 180)`` = degrees / 2 and ``S, V ∈ [0, 255]``, so the box maps as ``H = 180·h``,
   ``S = 255·s``, ``V = 255·v``: :func:`rowsight.vision.threshold.hsv_mask` does it). The minimum S and V
   come from one of three **modes**:

   * ``"fixed"`` — the constant ``s_min`` / ``v_min`` (the paper's averaged thresholds; what its robot
     ran, having no light meter);
   * ``"lux"`` — third-degree polynomials of the illuminance in lux (``s_min_coeffs``, ``v_min_coeffs``,
     ascending powers of **kilolux**, :func:`rowsight.vision.threshold.illuminance_cubic`), the paper's
     illuminance-dependent thresholds (Fig. 8B). The caller passes the measured illuminance; without one
     the image-based estimate is used;
   * ``"estimated"`` — the same polynomials at an illuminance **estimated from the image**
     (:func:`estimate_illuminance`): most robots have no lux sensor (the paper's own limitation, §4.3).

2. **Opening** by a disk of ``open_m`` (the paper's 3 × 3 px), **closing** by a disk of ``close_m``
   (10 × 10 px): both are given in metres on the ground and turned into pixels with the caller's ground
   sampling distance, so the top camera and the wrist camera (three to five times finer) clean the mask
   alike. 3 px and 10 px at the paper's top camera (≈ 1.5 mm/px at 1 m) are 4.5 mm and 15 mm.
3. **Area filter**: components under ``min_area_m2`` are dropped.
4. **Connected components** (8-connected): the fragments.
5. **Distance-and-area merging** (:func:`rowsight.vision.fragments.merge_fragments`, the paper's step):
   a smaller fragment joins its nearest larger neighbour within ``merge_distance_frac`` of the larger one's
   size (at most ``merge_max_distance_m``) when it has at most ``merge_area_ratio`` of its area.

The result (:class:`PlantSegmentation`) keeps both the fragment labels and their plant groups, so a later
step (depth-and-shape merging, :mod:`rowsight.vision.depth_merge`) can regroup them.

**Illuminance from the image** (:func:`estimate_illuminance`). A camera's auto-exposure rarely cancels the
light completely (the simulator's keeps ``(lux / 20 000)^0.3`` of it, like a camera whose exposure time
saturates), so the image's brightness still rises with the illuminance, as a power law. The estimate is
``lux = exp(a + b·ln v50)`` with ``v50`` the median HSV value (``[0, 1]``) of the image's pixels (soil
dominates, so plants barely move it) and ``(a, b)`` = ``exposure_coeffs``, fitted by
:func:`fit_exposure_model` (least squares in log-log). It is a *proxy*: the soil's own brightness varies
(wet, dry, shadowed), so the estimate is good to a factor, which is enough because the thresholds change
slowly with the illuminance. A camera with full auto-exposure has no such signal; there, use ``"fixed"``.

**Defaults.** ``s_min_coeffs``, ``v_min_coeffs`` and ``exposure_coeffs`` were fitted with
``python bench/sim_weeding_perception.py --tune 1000-1039 --json bench/results/sim_weeding_hsv_tuning.json`` on
simulator *tuning* seeds 1000–1039 only (the
best minimum S and V per scene by a grid search against the ground-truth plant mask, then a least-squares
cubic; the exposure model on the same scenes); the report seeds 0–29 were never used. The ``fixed`` minima
are the means of the per-scene best values, as the paper averaged its own. The merge is conservative
(fragments at most a tenth of the larger one, within 10 % of its size and 5 mm): with the looser
``(0.5, 20 mm, 0.25)`` tried first on tuning seeds 1011–1018, weeds between two lettuces chained them into one
blob (the group's box grows with every fragment it absorbs); fragments left apart are the depth-and-shape
merge's job.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from rowsight.core.config import bounded, check_fields
from rowsight.core.errors import InputError
from rowsight.vision.fragments import MergeParams, merge_fragments
from rowsight.vision.morphology import close_mask, connected_components, open_mask, remove_small_areas
from rowsight.vision.threshold import Cubic, HsvRange, hsv_mask, illuminance_cubic

HsvMode = Literal["fixed", "lux", "estimated"]
HSV_MODES: tuple[str, ...] = ("fixed", "lux", "estimated")
#: Largest morphology disk in pixels (larger ones cost seconds per image).
MAX_DISK_PX = 255


@dataclass(frozen=True)
class HsvSegmentationConfig:
    """Parameters of :func:`segment_plants` (see the module docstring for each step).

    Attributes:
        mode: Where the minimum S and V come from: ``"fixed"``, ``"lux"`` or ``"estimated"``.
        h_min, h_max: Hue range (fraction of the circle; green is 0.33). Widening keeps yellower or bluer
            leaves (and soil tints).
        s_min, v_min: The fixed minima (``mode="fixed"``). Raising them drops pale or dark leaf pixels.
        s_max, v_max: Maxima (the paper fixes both at 1.0).
        s_min_coeffs, v_min_coeffs: Cubics of the illuminance (kilolux powers) giving the minima.
        exposure_coeffs: ``(a, b)`` of the image-based illuminance ``exp(a + b·ln v50)``.
        open_m: Opening disk diameter on the ground, metres. Raising it removes larger specks (and thin
            blades).
        close_m: Closing disk diameter, metres. Raising it joins leaves further apart (and, too large,
            neighbouring plants).
        min_area_m2: Components smaller than this on the ground are dropped, m².
        merge_distance_frac: Distance-and-area merge reach, fraction of the larger fragment's equivalent
            diameter; 0 disables it.
        merge_max_distance_m: Cap on the merge gap, metres.
        merge_area_ratio: Largest area ratio smaller/larger that may merge. Lowering it keeps similar-sized
            neighbours apart.
    """

    mode: HsvMode = "estimated"
    h_min: float = bounded(0.15, ge=0.0, le=1.0)
    h_max: float = bounded(0.50, ge=0.0, le=1.0)
    s_min: float = bounded(0.3655, ge=0.0, le=1.0)
    s_max: float = bounded(1.0, ge=0.0, le=1.0)
    v_min: float = bounded(0.312, ge=0.0, le=1.0)
    v_max: float = bounded(1.0, ge=0.0, le=1.0)
    s_min_coeffs: Cubic = (0.35076, 6.9835e-3, -3.0128e-4, 2.8079e-6)
    v_min_coeffs: Cubic = (0.23389, 4.4066e-4, 1.8972e-4, -1.9697e-6)
    exposure_coeffs: tuple[float, float] = (12.153, 2.6789)
    open_m: float = bounded(0.0045, ge=0.0, le=0.2, unit="m")
    close_m: float = bounded(0.015, ge=0.0, le=0.5, unit="m")
    min_area_m2: float = bounded(2e-5, ge=0.0, le=1.0, unit="m²")
    merge_distance_frac: float = bounded(0.1, ge=0.0, le=10.0)
    merge_max_distance_m: float = bounded(0.005, ge=0.0, le=1.0, unit="m")
    merge_area_ratio: float = bounded(0.1, gt=0.0, le=1.0)

    def __post_init__(self) -> None:
        check_fields(self)
        if self.mode not in HSV_MODES:
            raise InputError("HsvSegmentationConfig.mode", f"one of {', '.join(HSV_MODES)}", repr(self.mode))
        if len(self.s_min_coeffs) != 4 or len(self.v_min_coeffs) != 4 or len(self.exposure_coeffs) != 2:
            raise InputError("HsvSegmentationConfig", "4 coefficients per cubic and 2 exposure coefficients",
                             f"{len(self.s_min_coeffs)}, {len(self.v_min_coeffs)}, {len(self.exposure_coeffs)}")
        coeffs = (*self.s_min_coeffs, *self.v_min_coeffs, *self.exposure_coeffs)
        if not all(math.isfinite(float(c)) for c in coeffs):
            raise InputError("HsvSegmentationConfig", "finite coefficients", "NaN or inf")
        HsvRange(self.h_min, self.h_max, self.s_min, self.s_max, self.v_min, self.v_max)


@dataclass(frozen=True, eq=False)
class PlantSegmentation:
    """A segmented image: fragments and the plants they were merged into.

    Attributes:
        labels: ``(H, W)`` int32 plant map, 0 = soil, plant ``k`` has label ``k + 1``.
        fragment_labels: ``(H, W)`` int32 fragment map (before merging), 0 = soil, fragment ``i`` = ``i + 1``.
        groups: ``(F,)`` int64 plant of each fragment (``labels == groups[fragment_labels - 1] + 1``).
        mask: ``(H, W)`` bool thresholded mask before the morphology (for features and diagnostics).
        hsv_range: The HSV box used (``None`` for a mask given by the caller).
        illuminance_lux: The illuminance the minima were taken at (NaN in ``"fixed"`` mode).
        illuminance_source: ``"sensor"``, ``"estimated"`` or ``"none"``.
        disks_px: ``(open, close)`` disk diameters used, pixels.
    """

    labels: NDArray[np.int32]
    fragment_labels: NDArray[np.int32]
    groups: NDArray[np.int64]
    mask: NDArray[np.bool_]
    hsv_range: HsvRange | None
    illuminance_lux: float
    illuminance_source: str
    disks_px: tuple[int, int]

    @property
    def n_plants(self) -> int:
        return int(self.groups.max()) + 1 if len(self.groups) else 0

    @property
    def n_fragments(self) -> int:
        return len(self.groups)


def _check_rgb(image_rgb: NDArray[np.uint8], where: str) -> None:
    a = np.asarray(image_rgb)
    if a.dtype != np.uint8 or a.ndim != 3 or a.shape[2] != 3 or a.shape[0] < 1 or a.shape[1] < 1:
        raise InputError(where, "an (H, W, 3) uint8 RGB image", f"{a.dtype} of shape {a.shape}")


def _check_gsd(metres_per_pixel: float, where: str) -> float:
    g = float(metres_per_pixel)
    if not (math.isfinite(g) and 1e-6 <= g <= 0.5):
        raise InputError(where, "a ground sampling distance in [1e-6, 0.5] m/px", repr(metres_per_pixel))
    return g


def median_value(image_rgb: NDArray[np.uint8], step: int = 4) -> float:
    """Median HSV value ``max(R, G, B) / 255`` of every *step*-th pixel (both axes), in ``[0, 1]``."""
    _check_rgb(image_rgb, "median_value")
    sub = np.asarray(image_rgb)[::step, ::step]
    return float(np.median(sub.max(axis=2))) / 255.0


def estimate_illuminance(image_rgb: NDArray[np.uint8], exposure_coeffs: tuple[float, float]) -> float:
    """The scene illuminance in lux estimated from the image: ``exp(a + b·ln v50)`` (see the module docstring).

    Args:
        image_rgb: ``(H, W, 3)`` uint8 RGB image taken at the fixed exposure the coefficients were fitted for.
        exposure_coeffs: ``(a, b)`` from :func:`fit_exposure_model`.

    Returns:
        Lux, clipped to ``[0, 200 000]``.
    """
    a, b = (float(c) for c in exposure_coeffs)
    v = max(median_value(image_rgb), 1.0 / 255.0)
    return float(np.clip(math.exp(min(a + b * math.log(v), 50.0)), 0.0, 200_000.0))


def fit_exposure_model(v50: ArrayLike, lux: ArrayLike) -> tuple[float, float]:
    """Least-squares ``(a, b)`` of ``ln(lux) = a + b·ln(v50)`` from calibration images.

    Args:
        v50: ``(K,)`` median values (:func:`median_value`) of *K* ≥ 2 images.
        lux: ``(K,)`` their measured illuminances (> 0 lux).
    """
    v = np.asarray(v50, dtype=np.float64).reshape(-1)
    y = np.asarray(lux, dtype=np.float64).reshape(-1)
    if len(v) != len(y) or len(v) < 2 or not (y > 0).all() or not (v > 0).all() or np.ptp(v) <= 0:
        raise InputError("fit_exposure_model", "≥ 2 pairs of distinct positive brightness and positive lux",
                         f"{len(v)} and {len(y)} values")
    b, a = np.polyfit(np.log(v), np.log(y), 1)
    return float(a), float(b)


def hsv_range_for(config: HsvSegmentationConfig, image_rgb: NDArray[np.uint8] | None = None,
                  illuminance_lux: float | None = None) -> tuple[HsvRange, float, str]:
    """The HSV box to use, with the illuminance it was taken at and where that came from.

    Args:
        config: The segmentation config (its ``mode`` decides).
        image_rgb: The image (needed for the estimate when no illuminance is given in ``"lux"`` /
            ``"estimated"`` mode).
        illuminance_lux: A measured illuminance (used in ``"lux"`` mode; ignored in the others).

    Returns:
        ``(range, lux, source)``: lux is NaN and source ``"none"`` in ``"fixed"`` mode.
    """
    c = config
    if c.mode == "fixed":
        return HsvRange(c.h_min, c.h_max, c.s_min, c.s_max, c.v_min, c.v_max), float("nan"), "none"
    if c.mode == "lux" and illuminance_lux is not None:
        lux, source = float(illuminance_lux), "sensor"
        if not (math.isfinite(lux) and lux >= 0):
            raise InputError("illuminance", "a finite illuminance >= 0 lux", repr(illuminance_lux))
    else:
        if image_rgb is None:
            raise InputError("hsv_range_for", "an image to estimate the illuminance from", "none")
        lux, source = estimate_illuminance(image_rgb, c.exposure_coeffs), "estimated"
    s_min = min(float(illuminance_cubic(lux, c.s_min_coeffs)), c.s_max)
    v_min = min(float(illuminance_cubic(lux, c.v_min_coeffs)), c.v_max)
    return HsvRange(c.h_min, c.h_max, s_min, c.s_max, v_min, c.v_max), lux, source


def threshold_hsv(image_rgb: NDArray[np.uint8], hsv_range: HsvRange) -> NDArray[np.bool_]:
    """``(H, W)`` bool: pixels of an RGB image inside *hsv_range* (``[0, 1]`` scales, see the module docstring)."""
    _check_rgb(image_rgb, "threshold_hsv")
    return hsv_mask(cv2.cvtColor(np.ascontiguousarray(image_rgb), cv2.COLOR_RGB2BGR), hsv_range)


def disk_px(size_m: float, metres_per_pixel: float) -> int:
    """A disk diameter in metres as pixels at *metres_per_pixel* (rounded, at least 1, at most 255)."""
    return int(min(max(round(size_m / metres_per_pixel), 1), MAX_DISK_PX))


def _int32(labels: NDArray[np.integer]) -> NDArray[np.int32]:
    return np.asarray(labels, dtype=np.int32)


def clean_and_merge(mask: NDArray[np.generic], metres_per_pixel: float,
                    config: HsvSegmentationConfig = HsvSegmentationConfig()) -> PlantSegmentation:
    """Steps 2–5 of the module docstring on a vegetation *mask* (from HSV or any other threshold).

    Args:
        mask: ``(H, W)`` bool vegetation mask.
        metres_per_pixel: Ground sampling distance of the image (metres per pixel at the soil).
        config: Sizes and merge parameters.

    Returns:
        The segmentation (``hsv_range`` ``None``, illuminance NaN, source ``"none"``).
    """
    gsd = _check_gsd(metres_per_pixel, "clean_and_merge")
    m = np.asarray(mask)
    if m.ndim != 2:
        raise InputError("clean_and_merge", "an (H, W) mask", f"shape {m.shape}")
    m = m.astype(bool, copy=False)
    d_open, d_close = disk_px(config.open_m, gsd), disk_px(config.close_m, gsd)
    cleaned = close_mask(open_mask(m, d_open), d_close) if m.any() else m.copy()
    cleaned = remove_small_areas(cleaned, config.min_area_m2 / gsd**2)
    comps = connected_components(cleaned)
    params = MergeParams(config.merge_distance_frac, config.merge_max_distance_m / gsd, config.merge_area_ratio)
    groups = merge_fragments(comps.xyxy, comps.areas_px, params)
    frag = _int32(comps.labels)
    lut = np.concatenate([[0], groups + 1]).astype(np.int32)
    return PlantSegmentation(lut[frag], frag, groups, m, None, float("nan"), "none", (d_open, d_close))


def segment_plants(image_rgb: NDArray[np.uint8], metres_per_pixel: float,
                   config: HsvSegmentationConfig = HsvSegmentationConfig(),
                   illuminance_lux: float | None = None) -> PlantSegmentation:
    """Paper 002's segmentation of *image_rgb* into plants (the module docstring's five steps).

    Args:
        image_rgb: ``(H, W, 3)`` uint8 **RGB** image.
        metres_per_pixel: Its ground sampling distance (``Camera.metres_per_pixel()``), metres/pixel.
        config: Thresholds, sizes and merge parameters.
        illuminance_lux: Measured illuminance (``mode="lux"``), or ``None``.

    Returns:
        :class:`PlantSegmentation`.

    Raises:
        InputError: Not an RGB uint8 image, or an implausible pixel size or illuminance.
    """
    _check_rgb(image_rgb, "segment_plants")
    rng, lux, source = hsv_range_for(config, image_rgb, illuminance_lux)
    seg = clean_and_merge(threshold_hsv(image_rgb, rng), metres_per_pixel, config)
    return PlantSegmentation(seg.labels, seg.fragment_labels, seg.groups, seg.mask, rng, lux, source, seg.disks_px)


def redder_than_soil(image_rgb: NDArray[np.uint8], vegetation: NDArray[np.bool_], k: float = 3.0,
                     step: int = 4, blur_px: float = 0.0) -> NDArray[np.bool_]:
    """``(H, W)`` bool: pixels outside *vegetation* clearly redder than the soil (the stems of purslane-like weeds).

    The colour mask keeps green leaves; the red or purple stems that join a purslane's leaflet clusters are not
    green, and they lie flat on the soil, so depth does not see them either. In CIELAB a stem has a larger ``a*``
    (red–green axis) than the soil: a pixel is "redder" when its ``a*`` exceeds the soil's median by *k* robust
    standard deviations (1.4826 · MAD of every *step*-th soil pixel), after a Gaussian blur of *blur_px* (σ,
    pixels) that averages the colour noise of dim light along the 2–3 px wide stems. Raising *k* keeps only
    vivid stems (and fewer reddish clods). The defaults were chosen on simulator tuning seeds 1020–1039 (k 3, 4, 5;
    blur 0 or 0.7 px): k = 3 without blur left the fewest extra weed fragments.

    Args:
        image_rgb: ``(H, W, 3)`` uint8 RGB image.
        vegetation: ``(H, W)`` bool plant mask (excluded, and not counted as soil).
        k: Threshold in robust standard deviations of the soil's ``a*``.
        step: Subsampling of the soil statistics.
        blur_px: Gaussian σ in pixels applied to ``a*`` first (0: none).
    """
    _check_rgb(image_rgb, "redder_than_soil")
    veg = np.asarray(vegetation, dtype=bool)
    if veg.shape != image_rgb.shape[:2]:
        raise InputError("redder_than_soil", f"a vegetation mask of shape {image_rgb.shape[:2]}", str(veg.shape))
    a = cv2.cvtColor(np.ascontiguousarray(image_rgb), cv2.COLOR_RGB2LAB)[..., 1].astype(np.float32)
    if blur_px > 0:
        a = cv2.GaussianBlur(a, (0, 0), blur_px)
    soil = a[::step, ::step][~veg[::step, ::step]]
    if soil.size < 16:
        return np.zeros(veg.shape, bool)
    med = float(np.median(soil))
    spread = max(1.4826 * float(np.median(np.abs(soil - med))), 1.0)
    return (a > med + k * spread) & ~veg


__all__ = [
    "HSV_MODES",
    "HsvMode",
    "HsvSegmentationConfig",
    "PlantSegmentation",
    "clean_and_merge",
    "disk_px",
    "estimate_illuminance",
    "fit_exposure_model",
    "hsv_range_for",
    "median_value",
    "redder_than_soil",
    "segment_plants",
    "threshold_hsv",
]
