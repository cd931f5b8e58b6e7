"""The reference rig: the one home of the numbers rowsight assumes when nothing says otherwise.

These are the LettuceMOT set-up (a downward camera 1.5 m above the ground, a 1280 px focal length, portrait
810 × 1080 px images at 30 Hz, plants about 100 px across). Code that falls back on them imports them from
here, so that a reader finds every assumption in one place; commands that act on the world (``spray``)
never fall back on them silently (see ``rowsight.apps.common.resolve_camera``).
"""

from __future__ import annotations

#: Height of the reference camera's optical centre above the ground, metres.
RIG_CAMERA_HEIGHT_M = 1.5
#: Focal length of the reference camera, pixels.
RIG_FOCAL_PX = 1280.0
#: Image width of the reference camera, pixels.
RIG_IMAGE_WIDTH_PX = 810
#: Image height of the reference camera, pixels.
RIG_IMAGE_HEIGHT_PX = 1080
#: Ground sampling distance of the reference camera at its height, metres per pixel (≈ 1.17 mm).
RIG_METRES_PER_PIXEL = RIG_CAMERA_HEIGHT_M / RIG_FOCAL_PX
#: Typical plant size in the reference images (box side), pixels.
RIG_PLANT_SIZE_PX = 100.0
#: Frame rate assumed when neither the source nor the caller gives one, Hz.
DEFAULT_FRAME_RATE_HZ = 30.0

__all__ = [
    "DEFAULT_FRAME_RATE_HZ",
    "RIG_CAMERA_HEIGHT_M",
    "RIG_FOCAL_PX",
    "RIG_IMAGE_HEIGHT_PX",
    "RIG_IMAGE_WIDTH_PX",
    "RIG_METRES_PER_PIXEL",
    "RIG_PLANT_SIZE_PX",
]
