"""Per-plant shape, colour and texture features for telling the crop from everything else.

One row of :data:`FEATURE_NAMES` per plant box, computed from the image and its vegetation mask (the pixels of
the mask inside the box are the plant's). Every feature is *relative* so that one classifier serves cameras of
different resolution, height and colour response (CWFID's false-colour images and true-RGB ones alike):

* **size**: ``log_area_rel`` — log of the plant's vegetation area over the median of the frame's plants (a
  row's crop plants are alike in size; weeds are smaller or bigger);
* **shape** (scale-free): box fill, box aspect (short / long side), compactness ``4πA/P²``, solidity (area
  over convex-hull area), the inscribed-radius peak and mean over ``√A`` (leaf thickness: a feathery carrot
  is thin everywhere, a broad leaf is not), perimeter over ``√A``, and the log of the number of fragments;
* **colour**: CIELAB mean (L, a, b) *minus the frame's vegetation mean* (measured at quarter resolution) and
  CIELAB standard deviation; HSV mean minus the frame's and hue spread (a species' tint against the frame's
  average green);
* **texture**: mean absolute Laplacian of the grey image over the plant, over its mean grey (fine leaflets
  are busier than smooth leaves).

A box with no vegetation pixel (a red-leaf plant the greenness mask misses, a box in shadow) gets zeros for
its mask features and ``log_area_rel`` of the smallest area (one pixel); it is still classified.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from rowsight.core.boxes import clip_boxes
from rowsight.core.errors import InputError
from rowsight.vision.indices import check_image

#: Version of the feature definitions; a classifier trained on another version is refused.
FEATURES_VERSION = 3

#: Feature names, in column order.
FEATURE_NAMES: tuple[str, ...] = (
    "log_area_rel", "box_fill", "box_aspect", "compactness", "solidity", "depth_peak_rel", "depth_mean_rel",
    "log_fragments", "perimeter_rel",
    "lab_l_rel", "lab_a_rel", "lab_b_rel", "lab_l_std", "lab_a_std", "lab_b_std",
    "hsv_h_rel", "hsv_s_rel", "hsv_v_rel", "hsv_h_std",
    "laplacian_rel",
)


@dataclass(frozen=True, eq=False)
class PlantFeatures:
    """Features of a frame's plants.

    Attributes:
        values: ``(N, F)`` float32, one row per plant box, columns :data:`FEATURE_NAMES`.
        vegetation_px: ``(N,)`` int64 vegetation pixels inside each box.
    """

    values: NDArray[np.float32]
    vegetation_px: NDArray[np.int64]

    def __post_init__(self) -> None:
        if self.values.ndim != 2 or self.values.shape[1] != len(FEATURE_NAMES) \
                or self.vegetation_px.shape != (self.values.shape[0],):
            raise InputError("PlantFeatures", f"(N, {len(FEATURE_NAMES)}) values and (N,) pixel counts",
                             f"{self.values.shape} and {self.vegetation_px.shape}")

    def __len__(self) -> int:
        return int(self.values.shape[0])


def _shape(m: NDArray[np.uint8], area: int) -> list[float]:
    """Box fill … perimeter (the shape block of :data:`FEATURE_NAMES`) of a non-empty box mask."""
    bh, bw = m.shape
    contours, _ = cv2.findContours(m, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    perimeter = sum(cv2.arcLength(c, True) for c in contours) + 1e-6
    hull = cv2.contourArea(cv2.convexHull(np.vstack(contours))) if contours else 0.0
    depth = cv2.distanceTransform(np.pad(m, 1), cv2.DIST_L2, 3)[1:-1, 1:-1]
    root = float(np.sqrt(area))
    fragments = cv2.connectedComponents(m, connectivity=8)[0] - 1
    return [area / (bh * bw), min(bh, bw) / max(bh, bw), float(min(4 * np.pi * area / perimeter ** 2, 1.0)),
            float(min(area / max(hull, 1.0), 1.0)), float(depth.max()) / root, float(depth[m > 0].mean()) / root,
            float(np.log(max(fragments, 1))), perimeter / root]


#: Scale of the image the frame's reference colour is measured on (a mean over its vegetation).
REFERENCE_SCALE = 0.25


def _reference_colour(image_bgr: NDArray[np.uint8], veg_u8: NDArray[np.uint8]) -> tuple[NDArray[np.float64], ...]:
    """Mean CIELAB and HSV of the frame's vegetation (of the whole frame when it has none), on a reduced image."""
    small = cv2.resize(image_bgr, None, fx=REFERENCE_SCALE, fy=REFERENCE_SCALE, interpolation=cv2.INTER_AREA)
    mask = cv2.resize(veg_u8, (small.shape[1], small.shape[0]), interpolation=cv2.INTER_NEAREST)
    ref = mask if cv2.countNonZero(mask) else None
    return (np.array(cv2.mean(cv2.cvtColor(small, cv2.COLOR_BGR2LAB), ref)[:3]),
            np.array(cv2.mean(cv2.cvtColor(small, cv2.COLOR_BGR2HSV), ref)[:3]))


def _colour(image_bgr: NDArray[np.uint8], box: tuple[int, int, int, int], sel: NDArray[np.uint8],
            ref_lab: NDArray[np.float64], ref_hsv: NDArray[np.float64]) -> list[float]:
    """The colour and texture block of :data:`FEATURE_NAMES` of one plant (its box's pixels in *sel*)."""
    x1, y1, x2, y2 = box
    h, w = image_bgr.shape[:2]
    px1, py1, px2, py2 = max(x1 - 1, 0), max(y1 - 1, 0), min(x2 + 1, w), min(y2 + 1, h)  # 1 px for the Laplacian
    patch = image_bgr[py1:py2, px1:px2]
    inner = (slice(y1 - py1, y1 - py1 + (y2 - y1)), slice(x1 - px1, x1 - px1 + (x2 - x1)))
    lab = cv2.cvtColor(patch, cv2.COLOR_BGR2LAB)[inner]
    hsv = cv2.cvtColor(patch, cv2.COLOR_BGR2HSV)[inner]
    grey_p = cv2.cvtColor(patch, cv2.COLOR_BGR2GRAY)
    lap = cv2.convertScaleAbs(cv2.Laplacian(grey_p, cv2.CV_16S))[inner]  # |Laplacian| (saturated at 255)
    m_lab, s_lab = cv2.meanStdDev(lab, mask=sel)
    m_hsv, s_hsv = cv2.meanStdDev(hsv, mask=sel)
    texture = cv2.mean(lap, sel)[0] / (cv2.mean(grey_p[inner], sel)[0] + 1.0)
    return [*(m_lab.ravel() - ref_lab), *s_lab.ravel(), *(m_hsv.ravel() - ref_hsv), float(s_hsv[0, 0]), texture]


#: Longer image side the features are computed at (larger images are reduced first: the features are relative).
WORK_PX = 720


def plant_features(image_bgr: NDArray[np.uint8], vegetation: ArrayLike, xyxy: ArrayLike,
                   work_px: int | None = WORK_PX) -> PlantFeatures:
    """Features of the plants in *xyxy* (see the module docstring).

    Args:
        image_bgr: ``(H, W, 3)`` uint8 BGR image (not modified).
        vegetation: ``(H, W)`` bool vegetation mask of the image (e.g.
            :meth:`rowsight.detect.vegetation.VegetationDetector.segment`).
        xyxy: ``(N, 4)`` plant boxes in pixels (clipped to the image).
        work_px: Longer side of the working image: a larger image, its mask and the boxes are reduced to it
            first (``None``: full resolution). Lower is faster (about its square) and loses the finest leaves;
            a classifier must be used at the size it was trained at (its metadata's features version says so).

    Returns:
        :class:`PlantFeatures` with ``N`` rows (``vegetation_px`` at the working resolution).

    Raises:
        InputError: Mismatched shapes.
    """
    veg = np.asarray(vegetation, dtype=bool)
    boxes = np.asarray(xyxy, dtype=np.float64).reshape(-1, 4)
    check_image(image_bgr, "plant_features")
    h, w = image_bgr.shape[:2]
    if veg.shape != (h, w):
        raise InputError("plant_features", f"an ({h}, {w}) vegetation mask", f"shape {veg.shape}")
    n = len(boxes)
    values = np.zeros((n, len(FEATURE_NAMES)), np.float32)
    if n == 0:
        return PlantFeatures(values, np.zeros(0, np.int64))
    if work_px is not None and max(h, w) > work_px:
        f = work_px / max(h, w)
        size = (max(round(w * f), 1), max(round(h * f), 1))
        image_bgr = cv2.resize(image_bgr, size, interpolation=cv2.INTER_AREA)
        veg = cv2.resize(veg.view(np.uint8), size, interpolation=cv2.INTER_NEAREST).astype(bool)
        boxes = boxes * np.array([size[0] / w, size[1] / h] * 2)
        h, w = image_bgr.shape[:2]
    b = np.round(clip_boxes(boxes, w, h)).astype(np.int64)
    veg_u8 = veg.view(np.uint8)
    ref_lab, ref_hsv = _reference_colour(image_bgr, veg_u8)
    areas = np.array([cv2.countNonZero(veg_u8[y1:y2, x1:x2]) if x2 > x1 and y2 > y1 else 0
                      for x1, y1, x2, y2 in b], np.int64)
    median = float(np.median(areas[areas > 0])) if (areas > 0).any() else 1.0
    for i, (x1, y1, x2, y2) in enumerate(b):
        values[i, 0] = np.log(max(int(areas[i]), 1) / median)
        if areas[i] == 0:
            continue
        sel = veg_u8[y1:y2, x1:x2]
        values[i, 1:9] = _shape(sel, int(areas[i]))
        values[i, 9:20] = _colour(image_bgr, (x1, y1, x2, y2), sel, ref_lab, ref_hsv)
    return PlantFeatures(values, areas)


__all__ = ["FEATURES_VERSION", "FEATURE_NAMES", "PlantFeatures", "plant_features"]
