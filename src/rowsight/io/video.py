"""Video files as a frame source (OpenCV ``VideoCapture``, FFmpeg backend)."""

from __future__ import annotations

import logging
import math
from collections.abc import Iterator
from pathlib import Path

import cv2

from rowsight.core.errors import InputError
from rowsight.io.images import as_bgr8
from rowsight.io.odometry import OdometryTrack
from rowsight.io.sources import DEFAULT_FRAME_RATE_HZ, FrameSource, RawFrame

log = logging.getLogger(__name__)

_MAX_PLAUSIBLE_FPS = 1000.0


def _capture(path: Path) -> cv2.VideoCapture:
    cap = cv2.VideoCapture(str(path), cv2.CAP_FFMPEG)
    if not cap.isOpened():
        cap.release()
        cap = cv2.VideoCapture(str(path))
    return cap


class VideoSource(FrameSource):
    """Frames of a video file, decoded in order.

    ``t_s = index / frame_rate_hz`` where the rate is *frame_rate_hz* when given, else the container's
    ``CAP_PROP_FPS``, else 30 Hz (with a warning). The file is opened (and its first frame decoded) when
    the source is created, so an unreadable file fails early; every iteration reopens it.

    A video that stops before the frame count its container announced (a truncated file) yields the
    frames it can and logs ``clip.avi: read 11 of 30 frames the container announced; the file may be
    truncated``. OpenCV does not tell a corrupt frame from the end of the stream, so reading stops at
    the first frame that fails.

    Args:
        path: The video file.
        frame_rate_hz: Overrides the container's frame rate.
        odometry: Odometry attached to frames by index.

    Raises:
        InputError: The file is missing, is not a video OpenCV can open (including an MP4 cut short
            before its index), or has no decodable frame.
    """

    kind = "video"

    def __init__(
        self,
        path: str | Path,
        *,
        frame_rate_hz: float | None = None,
        odometry: OdometryTrack | str | Path | None = None,
    ) -> None:
        p = Path(path)
        rate = self._check_rate(frame_rate_hz)
        if not p.is_file():
            raise InputError(p, "a video file", "no such file" if not p.exists() else "not a regular file")
        cap = _capture(p)
        try:
            if not cap.isOpened():
                size = p.stat().st_size
                raise InputError(p, "a video file OpenCV can open", f"an unreadable file ({size} bytes: "
                                 "not a video, or cut short before its index)")
            fps = float(cap.get(cv2.CAP_PROP_FPS))
            count = cap.get(cv2.CAP_PROP_FRAME_COUNT)
            ok, first = cap.read()
            if not ok or first is None:
                raise InputError(p, "a video with at least one decodable frame", "none")
        finally:
            cap.release()
        self.container_fps = fps if math.isfinite(fps) and 0 < fps <= _MAX_PLAUSIBLE_FPS else None
        if rate is None:
            if self.container_fps is None:
                log.warning("%s: the container gives no usable frame rate (%r); assuming %g Hz "
                            "(pass frame_rate_hz)", p, fps, DEFAULT_FRAME_RATE_HZ)
                rate = DEFAULT_FRAME_RATE_HZ
            else:
                rate = self.container_fps
        super().__init__(p, frame_rate_hz=rate, odometry=odometry)
        self.num_frames = int(count) if math.isfinite(count) and count >= 1 else None
        self.image_size = (int(first.shape[1]), int(first.shape[0]))
        self._reference_size = self.image_size
        self._open: set[cv2.VideoCapture] = set()

    def _iter_raw(self, start_index: int = 0) -> Iterator[RawFrame]:
        cap = _capture(self.path)
        if not cap.isOpened():
            cap.release()
            raise InputError(self.path, "a video file OpenCV can open", "an unreadable file (it changed?)")
        self._open.add(cap)
        index = 0
        try:
            while index < start_index and cap.grab():  # pass over earlier frames without decoding them
                index += 1
            while True:
                ok, img = cap.read()
                if not ok or img is None:
                    break
                yield RawFrame(index, f"{self.path.name}:{index}", as_bgr8(img), None,
                               f"{self.path}:frame {index}")
                index += 1
            closed_early = cap not in self._open  # close() was called while iterating
        finally:
            cap.release()
            self._open.discard(cap)
        if not closed_early and self.num_frames is not None and index < self.num_frames:
            log.warning("%s: read %d of %d frames the container announced; the file may be truncated",
                        self.path, index, self.num_frames)

    def close(self) -> None:
        """Release captures still open by unfinished iterations."""
        for cap in list(self._open):
            cap.release()
        self._open.clear()
