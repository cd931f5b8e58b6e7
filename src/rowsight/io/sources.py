"""Frame sources: video files, image folders and MOTChallenge sequences behind one iterable.

:func:`open_source` picks the kind from the path and returns a :class:`FrameSource`::

    with open_source("field.mp4") as src:
        for frame in src:          # rowsight.core.frame.Frame, BGR uint8, 0-based index, t_s
            ...
        print(src.stats)           # frames yielded and skipped, by reason

Bad input that makes the whole source unusable (missing path, unreadable video, empty folder, broken
``seqinfo.ini``) raises a one-line :class:`~rowsight.core.errors.InputError` when the source is opened.
Problems with single frames (a file that does not decode, an image of another size, a video that ends
early) are never fatal: the frame is skipped, counted in :attr:`FrameSource.stats` and logged as a
warning (the first few of each kind individually, then one summary at the end of the iteration).

Kinds are implemented in :mod:`rowsight.io.video`, :mod:`rowsight.io.images` and (ROS bags, with an aligned
depth image per frame through :meth:`FrameSource.iter_with_depth`) :mod:`rowsight.io.bags.source`.
"""

from __future__ import annotations

import logging
import math
from abc import ABC, abstractmethod
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass, fields
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING, ClassVar, NamedTuple, Self

import numpy as np
from numpy.typing import NDArray

from rowsight.core.errors import InputError
from rowsight.core.frame import Frame, frame_time_s
from rowsight.core.rig import DEFAULT_FRAME_RATE_HZ as DEFAULT_FRAME_RATE_HZ  # re-exported for the sources
from rowsight.io.odometry import OdometryTrack, read_odometry_csv

if TYPE_CHECKING:
    from rowsight.io.bags.source import BagTopics
    from rowsight.io.mot import SeqInfo

log = logging.getLogger(__name__)

#: Individual warnings logged per skip reason and iteration before they are only summarised.
MAX_WARNINGS_PER_REASON = 3
#: Highest frame rate accepted from the caller, Hz.
MAX_FRAME_RATE_HZ = 1000.0


@dataclass
class SourceStats:
    """What one pass over a source produced.

    Attributes:
        frames: Frames yielded.
        undecodable: Files (or video frames) that failed to decode; skipped.
        not_image: Files in an image folder without an image extension; skipped when listing.
        size_mismatch: Images whose size differs from the first frame's; skipped.
        depth_missing: Frames of an RGB-D source (a bag with a depth topic) without a usable depth image within
            the tolerance; the frame is kept, its depth is ``None``.
    """

    frames: int = 0
    undecodable: int = 0
    not_image: int = 0
    size_mismatch: int = 0
    depth_missing: int = 0

    def skipped(self) -> int:
        """Total number of skipped inputs (all reasons)."""
        return self.undecodable + self.not_image + self.size_mismatch

    def as_dict(self) -> dict[str, int]:
        return {f.name: int(getattr(self, f.name)) for f in fields(self)}


class RawFrame(NamedTuple):
    """One item from a source before validation (internal protocol between the base class and kinds).

    Attributes:
        index: 0-based frame index.
        name: Short name for ``Frame.name`` (file name, ``"clip.mp4:12"``).
        image: The decoded image, or ``None`` when decoding failed.
        reason: Why decoding failed (``None`` when it did not).
        where: Full location for messages (path, or path and frame).
        t_s: The frame's time stamp (s) when the kind has its own clock (bags); ``None``: ``index / rate``.
        depth: ``(H, W)`` float32 depth image aligned with the frame, metres (bags with a depth topic).
    """

    index: int
    name: str
    image: NDArray[np.uint8] | None
    reason: str | None
    where: str
    t_s: float | None = None
    depth: NDArray[np.float32] | None = None


def _load_odometry(odometry: OdometryTrack | str | Path | None) -> OdometryTrack | None:
    if odometry is None or isinstance(odometry, OdometryTrack):
        return odometry
    return read_odometry_csv(odometry)


class FrameSource(ABC):
    """An iterable, re-iterable source of :class:`~rowsight.core.frame.Frame` objects.

    Each ``iter()`` starts again from the first frame and resets :attr:`stats` (except ``not_image``,
    which is counted when a folder is listed). Use it as a context manager (or call :meth:`close`) to
    release open video files.

    Attributes:
        kind: ``"video"``, ``"images"`` or ``"mot"``.
        path: The file or folder the frames come from.
        num_frames: Number of frames announced (video container count, number of image files), or
            ``None`` when unknown. Frames actually yielded are in ``stats.frames``.
        frame_rate_hz: Rate used for time stamps: ``t_s = index / frame_rate_hz`` in whole nanoseconds
            (:func:`rowsight.core.frame.frame_time_s`).
        image_size: ``(width_px, height_px)`` once known (videos: when opened; folders: after the first
            decoded image; MOT: ``seqinfo.ini``'s size until then).
        seqinfo: The parsed ``seqinfo.ini`` of a MOT sequence, else ``None``.
        names: Image file names in frame order (folders and MOT sequences), else ``None``.
        odometry: The odometry attached to frames (``Frame.odometry``), or ``None``.
        stats: Counts of the current (or last) pass.
    """

    kind: ClassVar[str] = ""

    def __init__(
        self,
        path: Path,
        *,
        frame_rate_hz: float,
        odometry: OdometryTrack | str | Path | None = None,
    ) -> None:
        self.path = path
        self.frame_rate_hz = float(frame_rate_hz)
        self.num_frames: int | None = None
        self.image_size: tuple[int, int] | None = None
        self.seqinfo: SeqInfo | None = None
        self.names: list[str] | None = None
        self.odometry = _load_odometry(odometry)
        self.stats = SourceStats()
        self._reference_size: tuple[int, int] | None = None

    @staticmethod
    def _check_rate(frame_rate_hz: float | None) -> float | None:
        """Validate an explicit frame rate (``None`` passes through)."""
        if frame_rate_hz is None:
            return None
        try:
            rate = float(frame_rate_hz)
        except (TypeError, ValueError):
            rate = math.nan
        if not math.isfinite(rate) or rate <= 0:
            raise InputError("frame_rate_hz", "a positive frame rate in Hz", repr(frame_rate_hz))
        if rate > MAX_FRAME_RATE_HZ:
            raise InputError("frame_rate_hz", f"a frame rate up to {MAX_FRAME_RATE_HZ:g} Hz", repr(frame_rate_hz))
        return rate

    # ------------------------------------------------------------------ kinds implement these
    @abstractmethod
    def _iter_raw(self, start_index: int = 0) -> Iterator[RawFrame]:
        """Yield every frame position from *start_index* on, in order, decoded or not (earlier ones are
        passed over without decoding where the kind allows)."""

    def _first_size(self, size: tuple[int, int], name: str) -> None:  # noqa: B027 - optional hook
        """Called with the first decoded image's ``(W, H)`` when no reference size is set yet."""

    def close(self) -> None:  # noqa: B027 - nothing to release by default
        """Release open files (videos). Iterating again reopens them."""

    # ------------------------------------------------------------------ iteration
    def __iter__(self) -> Iterator[Frame]:
        return self.iter_from(0)

    def iter_from(self, start_index: int = 0) -> Iterator[Frame]:
        """Iterate the frames whose index is at least *start_index* (resuming a run); earlier image files
        are not decoded. The first yielded frame's size becomes the reference size."""
        for frame, _ in self.iter_with_depth(start_index):
            yield frame

    def iter_with_depth(self, start_index: int = 0
                        ) -> Iterator[tuple[Frame, NDArray[np.float32] | None]]:
        """:meth:`iter_from` with each frame's aligned ``(H, W)`` float32 depth image in metres (``None`` for
        kinds without depth, or a frame whose depth is missing)."""
        not_image = self.stats.not_image
        self.stats = stats = SourceStats(not_image=not_image)
        warned: Counter[str] = Counter()

        def warn(reason: str, msg: str, *args: object) -> None:
            warned[reason] += 1
            if warned[reason] <= MAX_WARNINGS_PER_REASON:
                log.warning(msg, *args)
            if warned[reason] == MAX_WARNINGS_PER_REASON:
                log.warning("%s: further %s warnings are summarised at the end", self.path, reason)

        for raw in self._iter_raw(start_index):
            if raw.image is None:
                stats.undecodable += 1
                warn("undecodable", "%s: skipped, could not decode it: %s", raw.where, raw.reason)
                continue
            size = (int(raw.image.shape[1]), int(raw.image.shape[0]))
            if self._reference_size is None:
                self._first_size(size, raw.name)
                self._reference_size = size
                self.image_size = size
            elif size != self._reference_size:
                stats.size_mismatch += 1
                warn("size_mismatch", "%s: expected %dx%d px (the first frame's size), got %dx%d px; skipped",
                     raw.where, *self._reference_size, *size)
                continue
            odo = self.odometry.at_frame(raw.index) if self.odometry is not None else None
            stats.frames += 1
            t_s = raw.t_s if raw.t_s is not None else frame_time_s(raw.index, self.frame_rate_hz)
            yield Frame(raw.image, raw.index, t_s, odometry=odo, name=raw.name), raw.depth
        if any(n > MAX_WARNINGS_PER_REASON for n in warned.values()):
            log.warning("%s: yielded %d frame(s), skipped %d undecodable and %d of another size",
                        self.path, stats.frames, stats.undecodable, stats.size_mismatch)

    # ------------------------------------------------------------------ context manager
    def __enter__(self) -> Self:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    def __repr__(self) -> str:
        return (f"{type(self).__name__}(kind={self.kind!r}, path={str(self.path)!r}, "
                f"num_frames={self.num_frames}, frame_rate_hz={self.frame_rate_hz:g}, "
                f"image_size={self.image_size})")


_MOT_MARKERS = ("img1", "gt", "det")


def open_source(
    path: str | Path,
    *,
    frame_rate_hz: float | None = None,
    odometry: OdometryTrack | str | Path | None = None,
    topic: str | None = None,
    depth_topic: str | None = None,
    odometry_topic: str | None = None,
    topics: BagTopics | None = None,
) -> FrameSource:
    """Open a video file, an image folder, a single image, a MOTChallenge sequence folder or a ROS bag.

    Detection, in order:

    * a ROS bag (:func:`rowsight.io.bags.is_bag`: a folder with ``metadata.yaml``, a ``.mcap``, ``.db3`` or
      ``.bag`` file) → ``"bag"`` (:class:`rowsight.io.bags.source.BagSource`);
    * a folder with ``seqinfo.ini`` (or the ``seqinfo.ini`` file itself) → ``"mot"``;
    * a folder with ``img1/``, ``gt/`` or ``det/`` but no ``seqinfo.ini`` → :class:`InputError` naming
      the missing ``seqinfo.ini``;
    * any other folder → ``"images"``;
    * a file with an image extension → ``"images"`` (one frame);
    * any other file → ``"video"``.

    Args:
        path: The file or folder.
        frame_rate_hz: Frame rate for time stamps; when given it overrides the video container's rate
            and ``seqinfo.ini``'s ``frameRate``. Default: the source's own rate, else 30 Hz.
        odometry: An :class:`~rowsight.io.odometry.OdometryTrack` or the path of an odometry CSV;
            ``Frame.odometry`` is then set from it by frame index. A MOT sequence's own
            ``odometry.csv`` is not attached automatically: pass it here.
        topic: A bag's image topic (``sensor_msgs/msg/Image`` or ``CompressedImage``); default: its only one.
        depth_topic: A bag's depth image topic (``16UC1`` mm or ``32FC1`` m), aligned with each frame.
        odometry_topic: A bag's ``nav_msgs/msg/Odometry`` topic: ``Frame.odometry`` at each image's time.
        topics: The three above as one :class:`~rowsight.io.bags.source.BagTopics` (not with them).

    Raises:
        InputError: The path is missing, or the source is unusable as a whole (see module docs); topics for a
            source that is not a bag.
    """
    # Imported here: the kind modules import this module for FrameSource.
    from rowsight.io.bags import is_bag
    from rowsight.io.images import ImageFolderSource, MotSequenceSource, is_image_file
    from rowsight.io.video import VideoSource

    p = Path(path)
    if is_bag(p):
        from rowsight.io.bags.source import BagSource, BagTopics

        if topics is not None and (topic, depth_topic, odometry_topic) != (None, None, None):
            raise InputError(p, "bag topics as topics= or as topic=/depth_topic=/odometry_topic=", "both")
        chosen = topics or BagTopics(image=topic, depth=depth_topic, odometry=odometry_topic)
        return BagSource(p, topics=chosen, frame_rate_hz=frame_rate_hz, odometry=odometry)
    given = [n for n, v in (("--topic", topic), ("--depth-topic", depth_topic),
                            ("--odometry-topic", odometry_topic)) if v is not None]
    if topics is not None and topics.any():
        given.append("bag topics")
    if given and p.exists():
        raise InputError(p, f"a ROS bag for {given[0]} (a folder with metadata.yaml, a .mcap, .db3 or .bag file)",
                         "another kind of source")
    if p.is_dir():
        if (p / "seqinfo.ini").exists():
            return MotSequenceSource(p, frame_rate_hz=frame_rate_hz, odometry=odometry)
        markers = [m for m in _MOT_MARKERS if (p / m).is_dir()]
        if markers:
            raise InputError(p / "seqinfo.ini",
                             f"a MOTChallenge seqinfo.ini (the folder has {markers[0]}/)", "no such file")
        return ImageFolderSource(p, frame_rate_hz=frame_rate_hz, odometry=odometry)
    if p.is_file():
        if p.name.lower() == "seqinfo.ini":
            return MotSequenceSource(p.parent, frame_rate_hz=frame_rate_hz, odometry=odometry)
        if is_image_file(p):
            return ImageFolderSource(p, frame_rate_hz=frame_rate_hz, odometry=odometry)
        return VideoSource(p, frame_rate_hz=frame_rate_hz, odometry=odometry)
    if not p.exists():
        raise InputError(p, "a video file, an image folder or a MOTChallenge sequence folder",
                         "no such file or folder")
    raise InputError(p, "a regular file or a folder", "something else")
