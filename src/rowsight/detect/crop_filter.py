"""Crop versus everything else by size: the simplest prior that separates a planted crop from weeds.

Crops in a bed were planted together and have similar sizes; most weeds are smaller. A detection whose
equivalent diameter on the ground is below ``min_crop_diameter_m``, or below ``relative_min`` times the
frame's typical crop size (:meth:`SizePrior.reference_diameter_m`: the area-weighted median blob
diameter), is labelled a weed (class 1). The relative rule follows the crop as it grows and keeps working
when the camera's scale is only assumed; the absolute one rejects specks in frames with few plants. Boxes
cut by the image border are judged by their longer side, so a crop half out of view stays a crop.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rowsight.core.boxes import touches_border
from rowsight.core.camera import Camera
from rowsight.core.config import bounded, check_fields
from rowsight.core.detections import Detections
from rowsight.core.rig import RIG_METRES_PER_PIXEL
from rowsight.vision.stats import weighted_median

CROP_CLASS = 0
WEED_CLASS = 1
#: Fewest whole (not border-cut) blobs a frame needs for its own crop-size reference.
_MIN_REFERENCE_BLOBS = 3


@dataclass(frozen=True)
class SizePriorConfig:
    """Parameters of :class:`SizePrior` (mirrors its constructor, ``camera`` aside)."""

    min_crop_diameter_m: float = bounded(0.03, ge=0.0, le=10.0, unit="m")
    relative_min: float = bounded(0.55, ge=0.0, le=10.0)
    max_crop_diameter_m: float | None = bounded(None, gt=0.0, le=100.0, unit="m")
    border_margin_px: float = bounded(8.0, ge=0.0, le=1e4, unit="px")

    def __post_init__(self) -> None:
        check_fields(self)


class SizePrior:
    """Labels detections crop (0) or weed (1) by their size on the ground.

    Args:
        camera: Converts pixels to metres (ground sampling distance at the image centre). ``None``: the scale
            is unknown, so the absolute floor is not applied (only the relative rule), and the metric sizes
            reported assume the default downward camera (1.5 m, 1280 px focal length: 1.17 mm per pixel).
        min_crop_diameter_m: Smallest crop, as the diameter of a disc of the same area. Raising it rejects
            more weeds and small crops alike.
        relative_min: Smallest crop as a fraction of the frame's typical crop diameter (0 disables the
            relative rule). Raising it rejects larger weeds and the smallest crops of an uneven stand.
        max_crop_diameter_m: Largest crop (``None``: no limit); larger blobs (merged canopy) are not crops.
        border_margin_px: Boxes this close to the image edge are partial views, judged by their longer side.
    """

    def __init__(self, camera: Camera | None = None, min_crop_diameter_m: float = 0.03, relative_min: float = 0.55,
                 max_crop_diameter_m: float | None = None, border_margin_px: float = 8.0) -> None:
        SizePriorConfig(min_crop_diameter_m, relative_min, max_crop_diameter_m, border_margin_px)  # the bounds
        self.camera = camera
        self.min_crop_diameter_m = min_crop_diameter_m
        self.relative_min = relative_min
        self.max_crop_diameter_m = max_crop_diameter_m
        self.border_margin_px = border_margin_px

    def _mpp(self) -> float:
        return self.camera.metres_per_pixel() if self.camera is not None else RIG_METRES_PER_PIXEL

    def classify(self, detections: Detections, image_size: tuple[int, int] | None = None) -> Detections:
        """A copy of *detections* with ``class_ids`` set (0 crop, 1 weed).

        Args:
            detections: Detections of one image.
            image_size: ``(width_px, height_px)``; needed to recognise border-cut boxes (default: the
                camera's image size).
        """
        if len(detections) == 0:
            return detections
        if image_size is None and self.camera is not None:
            image_size = self.camera.intrinsics.size
        b = detections.xyxy
        w, h = b[:, 2] - b[:, 0], b[:, 3] - b[:, 1]
        area = detections.areas if detections.masks is not None else w * h * (np.pi / 4.0)
        diam = 2.0 * np.sqrt(np.maximum(area, 0.0) / np.pi) * self._mpp()
        cut = np.zeros(len(b), dtype=bool)
        if image_size is not None:
            cut = touches_border(b, image_size[0], image_size[1], self.border_margin_px)
            diam = np.where(cut, np.maximum(w, h) * self._mpp(), diam)
        # without a camera the metres are a guess: only the scale-free relative rule applies then
        floor = self.min_crop_diameter_m if self.camera is not None else 0.0
        crop = diam >= max(floor, self.relative_min * self.reference_diameter_m(diam, cut))
        if self.max_crop_diameter_m is not None:
            crop &= diam <= self.max_crop_diameter_m
        return Detections(
            detections.xyxy, detections.scores, np.where(crop, CROP_CLASS, WEED_CLASS), detections.masks,
            detections.centroids, detections.areas, detections.data,
        )

    def reference_diameter_m(self, diam_m: np.ndarray, cut: np.ndarray) -> float:
        """The frame's typical crop size: the area-weighted median diameter of the blobs not cut by the
        border (half the vegetation area lies in blobs at least this large: crops, which dominate the area
        of a bed even when weeds outnumber them). 0 with fewer than ``_MIN_REFERENCE_BLOBS`` such blobs."""
        d = diam_m[~cut]
        if len(d) < _MIN_REFERENCE_BLOBS:
            return 0.0
        return weighted_median(d, d**2)

    def crops(self, detections: Detections, image_size: tuple[int, int] | None = None) -> Detections:
        """Only the detections classified as crops."""
        d = self.classify(detections, image_size)
        return d[d.class_ids == CROP_CLASS]
