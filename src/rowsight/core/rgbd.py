"""``RGBDImage``: one colour image with its aligned metric depth and the camera that took both."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rowsight.core.arrays import frozen
from rowsight.core.camera import Camera
from rowsight.core.errors import InputError


@dataclass(frozen=True, eq=False)
class RGBDImage:
    """A colour image, its depth aligned to the same pixels, and the calibrated camera.

    Attributes:
        rgb: ``(H, W, 3)`` uint8, **RGB** channel order.
        depth_m: ``(H, W)`` float32 z-depth along the optical axis, metres; NaN where the sensor gave none
            (holes, out of range). A raw sensor's 0 ("no depth") must become NaN when it is read.
        camera: The camera (intrinsics of these pixels and ``T_robot_camera``; in the weeding app the
            "robot" frame is the gantry frame). Its size must equal the images'.
        t_s: Capture time, seconds.
        source: Where it came from (a path or a device name), for messages.
    """

    rgb: NDArray[np.uint8]
    depth_m: NDArray[np.float32]
    camera: Camera
    t_s: float = 0.0
    source: str = ""

    def __post_init__(self) -> None:
        rgb = np.asarray(self.rgb)
        depth = np.asarray(self.depth_m, dtype=np.float32)
        where = self.source or None
        if rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3:
            raise InputError(where, "an (H, W, 3) uint8 RGB image", f"{rgb.dtype} of shape {rgb.shape}")
        if depth.shape != rgb.shape[:2]:
            raise InputError(where, f"a depth image of the colour image's size {rgb.shape[:2]}",
                             f"shape {depth.shape}")
        if not isinstance(self.camera, Camera):
            raise InputError(where, "a Camera", type(self.camera).__name__)
        w, h = self.camera.intrinsics.size
        if (h, w) != rgb.shape[:2]:
            raise InputError(where, f"images of the camera's size {w}x{h} px",
                             f"{rgb.shape[1]}x{rgb.shape[0]} px")
        if np.any(depth[np.isfinite(depth)] <= 0):
            raise InputError(where, "positive depths (NaN for none)", "zero or negative values")
        object.__setattr__(self, "rgb", frozen(np.array(rgb)))
        object.__setattr__(self, "depth_m", frozen(np.array(depth)))

    @property
    def size(self) -> tuple[int, int]:
        """``(width, height)`` in pixels."""
        return int(self.rgb.shape[1]), int(self.rgb.shape[0])

    @property
    def bgr(self) -> NDArray[np.uint8]:
        """The colour image in OpenCV's BGR order (a new array)."""
        return np.ascontiguousarray(self.rgb[:, :, ::-1])

    def points_m(self) -> NDArray[np.float64]:
        """Every pixel's point in the robot (gantry) frame, ``(H, W, 3)`` metres; NaN rows where no depth."""
        return self.camera.depth_to_points(self.depth_m)

    def valid_fraction(self) -> float:
        """Fraction of pixels with a depth."""
        return float(np.isfinite(self.depth_m).mean())
