"""The live camera of a run the console is attached to: the latest JPEG, handed over between threads."""

from __future__ import annotations

import threading

import cv2
import numpy as np

from rowsight.core.errors import InputError


class LatestFrame:
    """Holds the newest camera frame as JPEG bytes; the run's thread puts, the console's threads get.

    Args:
        quality: JPEG quality (1–100).
    """

    def __init__(self, quality: int = 80) -> None:
        if not 1 <= int(quality) <= 100:
            raise InputError(None, "a JPEG quality from 1 to 100", repr(quality))
        self.quality = int(quality)
        self._lock = threading.Lock()
        self._jpeg: bytes | None = None
        self.frames = 0

    def put_image(self, image_bgr: np.ndarray) -> None:
        """Encode an ``(H, W, 3)`` uint8 BGR image (overlays already drawn) and keep it as the latest."""
        ok, buf = cv2.imencode(".jpg", image_bgr, [cv2.IMWRITE_JPEG_QUALITY, self.quality])
        if ok:
            self.put_jpeg(buf.tobytes())

    def put_jpeg(self, jpeg: bytes) -> None:
        """Keep already encoded JPEG bytes as the latest frame."""
        with self._lock:
            self._jpeg = bytes(jpeg)
            self.frames += 1

    def get(self) -> bytes | None:
        """The latest JPEG, None before the first frame."""
        with self._lock:
            return self._jpeg


__all__ = ["LatestFrame"]
