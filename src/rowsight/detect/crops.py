"""``crops``: the vegetation detector followed by the size prior — plants of the crop only."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from rowsight.core.camera import Camera
from rowsight.core.config import bounded, check_fields
from rowsight.core.detections import Detections
from rowsight.core.errors import ConfigError
from rowsight.core.frame import Frame
from rowsight.detect.base import DETECTORS
from rowsight.detect.crop_filter import SizePrior
from rowsight.detect.vegetation import VegetationDetector, VegetationDetectorConfig


@dataclass(frozen=True)
class CropDetectorConfig:
    """Parameters of :class:`CropDetector` (mirrors its constructor, ``camera`` aside)."""

    vegetation: VegetationDetectorConfig = field(default_factory=VegetationDetectorConfig)
    min_crop_diameter_m: float = bounded(0.03, ge=0.0, le=10.0, unit="m")
    relative_min: float = bounded(0.55, ge=0.0, le=10.0)
    max_crop_diameter_m: float | None = bounded(None, gt=0.0, le=100.0, unit="m")

    def __post_init__(self) -> None:
        check_fields(self)
        if not isinstance(self.vegetation, VegetationDetectorConfig):
            raise ConfigError(f"CropDetectorConfig.vegetation: expected a VegetationDetectorConfig, got "
                              f"{type(self.vegetation).__name__}")


@DETECTORS.register("crops", config=CropDetectorConfig)
class CropDetector:
    """Vegetation segmentation, then crops kept by size (see :class:`~rowsight.detect.crop_filter.SizePrior`).

    Args:
        camera: For the size prior's metres per pixel (``None``: the default downward camera).
        vegetation: Configuration of the vegetation detector.
        min_crop_diameter_m: Smallest crop (equivalent diameter on the ground); smaller blobs are weeds.
        relative_min: Smallest crop as a fraction of the frame's typical crop diameter (see
            :class:`~rowsight.detect.crop_filter.SizePrior`); 0 keeps only the absolute rule.
        max_crop_diameter_m: Largest crop (``None``: no limit).
    """

    def __init__(self, camera: Camera | None = None,
                 vegetation: VegetationDetectorConfig = VegetationDetectorConfig(),
                 min_crop_diameter_m: float = 0.03, relative_min: float = 0.55,
                 max_crop_diameter_m: float | None = None) -> None:
        CropDetectorConfig(vegetation, min_crop_diameter_m, relative_min, max_crop_diameter_m)  # the bounds
        self.vegetation = VegetationDetector(**{f.name: getattr(vegetation, f.name)
                                                for f in dataclasses.fields(vegetation)})
        self.prior = SizePrior(camera, min_crop_diameter_m, relative_min, max_crop_diameter_m)

    def segment(self, image_bgr: NDArray[np.uint8], nir: NDArray[np.generic] | None = None) -> NDArray[np.bool_]:
        """The vegetation mask (crops and weeds), as :meth:`VegetationDetector.segment`."""
        return self.vegetation.segment(image_bgr, nir)

    def detect(self, frame: Frame) -> Detections:
        """Crop plants in *frame* (class 0)."""
        return self.prior.crops(self.vegetation.detect(frame), frame.size)
