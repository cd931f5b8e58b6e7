"""Annotated-video sink (MP4 through OpenCV)."""

from __future__ import annotations

from pathlib import Path
from types import TracebackType

import cv2
import numpy as np
from numpy.typing import NDArray

from rowsight.core.errors import InputError
from rowsight.core.rig import DEFAULT_FRAME_RATE_HZ


class VideoSink:
    """Writes BGR frames to an MP4 file; the first frame fixes the size (later ones are resized).

    Args:
        path: Output file (``.mp4``).
        fps: Frame rate of the file.
        max_width_px: Frames wider than this are scaled down (keeps files small).
    """

    def __init__(self, path: str | Path, fps: float = DEFAULT_FRAME_RATE_HZ, max_width_px: int = 810) -> None:
        self.path = Path(path)
        self.fps = fps
        self.max_width_px = max_width_px
        self._writer: cv2.VideoWriter | None = None
        self._size: tuple[int, int] | None = None
        self.frames = 0

    def write(self, image: NDArray[np.uint8]) -> None:
        img = image
        if self._size is None:
            h, w = img.shape[:2]
            if w > self.max_width_px:
                h, w = round(h * self.max_width_px / w), self.max_width_px
            self._size = (w - w % 2, h - h % 2)
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._writer = cv2.VideoWriter(str(self.path), cv2.VideoWriter_fourcc(*"mp4v"), self.fps, self._size)
            if not self._writer.isOpened():
                raise InputError(self.path, "a writable MP4 video file", "OpenCV could not open a writer")
        if (img.shape[1], img.shape[0]) != self._size:
            img = cv2.resize(img, self._size, interpolation=cv2.INTER_AREA)
        assert self._writer is not None
        self._writer.write(img)
        self.frames += 1

    def close(self) -> None:
        if self._writer is not None:
            self._writer.release()
            self._writer = None

    def __enter__(self) -> VideoSink:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()
