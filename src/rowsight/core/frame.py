"""``Frame``: one image from a source, with its time stamp and optional odometry."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rowsight.core.errors import InputError
from rowsight.core.transforms import Pose2D


@dataclass(frozen=True)
class Odometry:
    """Wheel (or other) odometry at a frame.

    Attributes:
        T_odom_robot: Robot pose in the odometry frame (metres, radians). Only differences between frames
            are used, so the odometry frame's origin is arbitrary.
        speed_mps: Signed forward speed (negative when reversing), or NaN when unknown.
    """

    T_odom_robot: Pose2D
    speed_mps: float = math.nan


@dataclass(frozen=True, eq=False)
class Frame:
    """One image and what is known about when and where it was taken.

    Attributes:
        image: ``(H, W, 3)`` uint8 BGR image (OpenCV channel order).
        index: 0-based position of the frame in its source.
        t_s: Time stamp in seconds (source clock).
        odometry: Wheel odometry at this frame, if the source has it.
        nir: Optional ``(H, W)`` near-infrared channel (uint8 or float), for NDVI.
        name: Where the frame came from (file name or ``"video:123"``), for messages.
    """

    image: NDArray[np.uint8]
    index: int
    t_s: float
    odometry: Odometry | None = None
    nir: NDArray[np.generic] | None = None
    name: str = ""

    def __post_init__(self) -> None:
        img = self.image
        if not isinstance(img, np.ndarray) or img.dtype != np.uint8 or img.ndim != 3 or img.shape[2] != 3:
            got = f"{getattr(img, 'dtype', type(img).__name__)} {getattr(img, 'shape', '')}"
            raise InputError(self.name or None, "an (H, W, 3) uint8 BGR image", got)
        if self.nir is not None and self.nir.shape != img.shape[:2]:
            raise InputError(self.name or None, f"a NIR channel of shape {img.shape[:2]}", str(self.nir.shape))
        if not math.isfinite(self.t_s):
            raise InputError(self.name or None, "a finite time stamp", repr(self.t_s))

    @property
    def size(self) -> tuple[int, int]:
        """``(width_px, height_px)``."""
        return (self.image.shape[1], self.image.shape[0])


def frame_time_s(index: int, frame_rate_hz: float) -> float:
    """The time stamp of frame *index* (0-based) of a source with a fixed rate, seconds since its first frame.

    Times are whole nanoseconds, as a ROS bag's are: ``round(index · 1e9 / rate) / 1e9``. So a folder of
    frames and a bag of the same frames stamped at that rate (``t0 + round(index · 1e9 / rate)`` ns) give the
    same ``t_s`` to the last bit, at any rate (30 Hz included, whose 33 333 333.3 ns step is no whole number), and
    a tracker fed either gives the same result.

    Args:
        index: 0-based frame index.
        frame_rate_hz: Frames per second (> 0).
    """
    return round(index * 1e9 / frame_rate_hz) / 1e9
