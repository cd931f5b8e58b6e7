"""One frame's detections as the field-map tracker's steps see them (computed once per frame)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rowsight.core.camera import Camera
from rowsight.core.detections import Detections
from rowsight.track.fieldmap.geometry import border_flags

#: A box near the border (within this many margins) that is much smaller than a typical plant along the
#: border's normal is cut by the border even when it does not quite reach it (noisy detectors).
_NEAR_BORDER_MARGINS = 3.0
_SMALL_FRACTION = 0.7


@dataclass(frozen=True, eq=False)
class FrameView:
    """Per-frame geometry of the detections.

    Attributes:
        frame: 1-based frame number of this tracker.
        width_px, height_px: Image size.
        camera: The camera model.
        mpp: Metres per pixel at the image centre (for converting pixel gates).
        t_s: Time stamp (s); dt_s: time since the previous frame (s, > 0).
        xyxy: ``(K, 4)`` detection boxes (pixels).
        centers: ``(K, 2)`` box centres (pixels).
        sizes: ``(K, 2)`` box width and height (pixels).
        g_robot: ``(K, 2)`` box centres on the ground, robot frame (m); NaN where the ray misses the ground.
        valid_g: ``(K,)`` ground point is finite.
        edges: ``(K, 4)`` box cut by the left, top, right, bottom border.
        full: ``(K,)`` box not cut by the border and on the ground (its centre is the plant's).
        scores: ``(K,)`` detection scores.
    """

    frame: int
    width_px: int
    height_px: int
    camera: Camera
    mpp: float
    t_s: float
    dt_s: float
    xyxy: NDArray[np.float64]
    centers: NDArray[np.float64]
    sizes: NDArray[np.float64]
    g_robot: NDArray[np.float64]
    valid_g: NDArray[np.bool_]
    edges: NDArray[np.bool_]
    full: NDArray[np.bool_]
    scores: NDArray[np.float64]

    @property
    def n(self) -> int:
        return len(self.xyxy)

    @staticmethod
    def build(detections: Detections, frame: int, size: tuple[int, int], camera: Camera, t_s: float,
              dt_s: float, margin_px: float, median_size_px: NDArray[np.float64] | None) -> FrameView:
        """Compute the view of *detections*.

        Args:
            detections: This frame's detections.
            frame: Frame number.
            size: ``(width, height)`` of the image.
            camera: Camera model.
            t_s, dt_s: Time stamp and time since the previous frame.
            margin_px: Border margin (pixels) for cut boxes.
            median_size_px: Typical plant box size ``(2,)`` once known (``None`` before): small boxes near the
                border are then cut too.
        """
        W, H = size
        xyxy = detections.xyxy
        centers = (xyxy[:, 0:2] + xyxy[:, 2:4]) * 0.5
        sizes = xyxy[:, 2:4] - xyxy[:, 0:2]
        g = camera.pixel_to_ground(centers) if len(xyxy) else np.zeros((0, 2))
        valid = np.isfinite(g).all(axis=1)
        edges = border_flags(xyxy, W, H, margin_px)
        if len(xyxy) and median_size_px is not None:
            near = border_flags(xyxy, W, H, _NEAR_BORDER_MARGINS * margin_px)
            small = sizes < _SMALL_FRACTION * median_size_px[None, :]
            sx, sy = small[:, 0], small[:, 1]
            edges = edges | (near & np.column_stack([sx, sy, sx, sy]))
        clipped = edges.any(axis=1) if len(xyxy) else np.zeros(0, bool)
        return FrameView(frame, W, H, camera, camera.metres_per_pixel(), t_s, dt_s, xyxy, centers, sizes, g,
                         valid, edges, ~clipped & valid, detections.scores)
