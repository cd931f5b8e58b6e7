"""One frame feed: a source's frames with their detections and odometry, for every application.

A :class:`FrameFeed` joins

* a **source**: a video, an image folder, a MOTChallenge sequence folder, a ROS bag (its topics as
  :class:`~rowsight.io.bags.source.BagTopics`), or a folder with detections only (no images: a ``det/det.txt``
  or an explicit detection file);
* **detections**: a MOTChallenge detection file, or an injected detector (anything with
  ``detect(frame) -> Detections``; the feed never builds one, so ``io`` needs no detector code);
* **odometry**: an :class:`~rowsight.io.odometry.OdometryTrack`, by frame;
* **depth**: the aligned depth image of RGB-D sources (a ROS bag with a depth topic), else ``None``,

and yields one typed :class:`FeedItem` per frame, in frame order, from any frame on (:meth:`FrameFeed.iter_from`,
for resuming). Frame numbers are 1-based, as in MOTChallenge files (frame *k* is the source's index *k − 1*).

Counts that come from input are bounded: a detection file naming a frame past ``seqLength`` (or, without a
``seqinfo.ini``, past :data:`MAX_FEED_FRAMES`) is refused with one line instead of feeding millions of empty
frames.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Protocol

import numpy as np
from numpy.typing import NDArray

from rowsight.core.detections import Detections
from rowsight.core.errors import InputError
from rowsight.core.frame import Frame, Odometry, frame_time_s
from rowsight.core.rig import DEFAULT_FRAME_RATE_HZ
from rowsight.io.background import background
from rowsight.io.bags import is_bag
from rowsight.io.mot import MotRecords, SeqInfo, read_mot, read_seqinfo
from rowsight.io.odometry import OdometryTrack
from rowsight.io.sources import SourceStats, open_source

if TYPE_CHECKING:
    from rowsight.io.bags.source import BagTopics

#: The most frames a detections-only feed without ``seqinfo.ini`` may announce (about 9 h at 30 Hz).
MAX_FEED_FRAMES = 1_000_000
#: The most frames a feed may decode ahead.
MAX_PREFETCH = 64


class FrameDetector(Protocol):
    """What the feed needs of a detector (``rowsight.detect.base.Detector`` has it)."""

    def detect(self, frame: Frame) -> Detections:
        """This frame's detections, in pixels of its image."""
        ...


@dataclass(frozen=True, eq=False)
class FeedItem:
    """One frame of a :class:`FrameFeed`.

    Attributes:
        frame: 1-based frame number.
        t_s: Time stamp, seconds (the source's clock; the odometry's, or frame / rate, without images).
        frame_obj: The decoded frame (image, index, name), or ``None`` for a detections-only feed.
        detections: This frame's detections (from the file, or the injected detector).
        odometry: Wheel odometry at this frame, when the feed has any.
        depth: ``(H, W)`` float32 depth image aligned with the frame, metres (NaN: none), for RGB-D sources (a bag
            with a depth topic); ``None`` otherwise, or when the frame's depth is missing.
    """

    frame: int
    t_s: float
    frame_obj: Frame | None
    detections: Detections
    odometry: Odometry | None
    depth: NDArray[np.float32] | None = None

    @property
    def image(self) -> NDArray[np.uint8] | None:
        """The ``(H, W, 3)`` BGR image, or ``None`` without one."""
        return self.frame_obj.image if self.frame_obj is not None else None


def source_has_images(source: Path) -> bool:
    """Whether *source* (video, image folder, MOTChallenge folder, ROS bag) has images, rather than detections only.

    Raises:
        InputError: *source* does not exist.
    """
    if not source.exists():
        raise InputError(source, "a video file, an image folder, a MOTChallenge sequence folder or a ROS bag",
                         "no such path")
    if is_bag(source):
        return True
    if source.is_file():
        return source.suffix.lower() not in (".txt", ".csv")
    if (source / "seqinfo.ini").is_file():
        info = read_seqinfo(source)
        d = source / info.im_dir
        return d.is_dir() and any(d.iterdir())
    from rowsight.io.images import iter_image_files

    return next(iter(iter_image_files(source)), None) is not None


def detections_by_frame(rec: MotRecords, num_frames: int | None = None) -> dict[int, Detections]:
    """MOTChallenge detection rows → ``Detections`` for every 1-based frame (empty where none)."""
    return dict(iter_detections(rec, num_frames))


def iter_detections(rec: MotRecords, num_frames: int | None = None) -> Iterator[tuple[int, Detections]]:
    """``(frame, Detections)`` for every 1-based frame, built one at a time (long sequences hold no per-frame
    objects: that keeps the garbage collector's work flat)."""
    n = max(num_frames or 0, rec.max_frame())
    groups = rec.by_frame()
    for f in range(1, n + 1):
        yield f, _detections_at(rec, groups, f)


def _detections_at(rec: MotRecords, groups: dict[int, NDArray[np.int64]], f: int) -> Detections:
    rows = groups.get(f)
    return Detections(rec.xyxy[rows], scores=rec.scores[rows]) if rows is not None else Detections.empty()


class FrameFeed:
    """Frames of one source with their detections and odometry (see the module docs).

    Args:
        source: Video, image folder, MOTChallenge sequence folder, or a folder with detections only.
        detections: A MOTChallenge detection file (or already read records); ``None`` uses the sequence's
            ``det/det.txt`` when there is one, else *detector* on the images.
        detector: Runs on each image when there is no detection file.
        odometry: Wheel odometry by frame.
        use_images: Decode the images even when detections come from a file (trackers with image
            ego-motion want them); ``False`` reads detections alone when a file has them.
        prefetch: Decode (and detect) up to this many frames ahead of the caller, while it works on the
            current one: decoding and detection run in two worker threads (OpenCV releases the interpreter
            lock while it decodes and filters); 0: everything in the caller's thread. The items and their order
            are the same either way.
        topics: A bag's topics (image, depth, odometry); with an odometry topic and no *odometry*, the feed's
            odometry is the bag's at each image's time.

    Raises:
        InputError: *source* is missing; neither images nor a detection file; a detection file naming
            frames past the sequence; (when iterating) a detector is needed and none was given.
    """

    def __init__(
        self,
        source: str | Path,
        detections: str | Path | MotRecords | None = None,
        detector: FrameDetector | None = None,
        odometry: OdometryTrack | None = None,
        use_images: bool = True,
        prefetch: int = 0,
        topics: BagTopics | None = None,
    ) -> None:
        if isinstance(prefetch, bool) or int(prefetch) != prefetch or not 0 <= prefetch <= MAX_PREFETCH:
            raise InputError(None, f"a prefetch of 0..{MAX_PREFETCH} frames", repr(prefetch))
        self.prefetch = int(prefetch)
        self.source = Path(source)
        self.has_images = source_has_images(self.source)
        det_file = Path(detections) if isinstance(detections, str | Path) else None
        if detections is None and (self.source / "det" / "det.txt").is_file():
            det_file = self.source / "det" / "det.txt"
        if det_file is None and detections is None and not self.has_images:
            raise InputError(self.source, "images, a det/det.txt, or --detections", "none of them")
        self.detections_from = str(det_file) if det_file is not None else (
            "records" if isinstance(detections, MotRecords) else "detector")
        self.seqinfo: SeqInfo | None = (read_seqinfo(self.source) if self.source.is_dir()
                                        and (self.source / "seqinfo.ini").is_file() else None)
        rec = detections if isinstance(detections, MotRecords) else (read_mot(det_file) if det_file else None)
        self._records = rec
        self._groups = rec.by_frame() if rec is not None else {}
        #: Runs on each image when there is no detection file (may be set after construction: a detector is
        #: often built with the camera, whose assumed image size comes from the feed).
        self.detector = detector if rec is None else None
        self.topics = topics
        self.odometry = odometry
        if topics is not None and topics.any() and not is_bag(self.source):
            raise InputError(self.source, "a ROS bag for --topic, --depth-topic or --odometry-topic",
                             "another kind of source")
        self.reads_images = self.has_images and (use_images or rec is None)
        self.frame_rate_hz = self.seqinfo.frame_rate_hz if self.seqinfo is not None else DEFAULT_FRAME_RATE_HZ
        self.stats = SourceStats()
        self.total_frames: int | None = self._detection_frames() if not self.reads_images else None
        if self.reads_images:
            self.total_frames = self.seqinfo.seq_length if self.seqinfo is not None else None
        if is_bag(self.source):  # its topics checked, its rate, length and odometry known before the first frame
            with open_source(self.source, topics=topics, odometry=odometry) as src:
                self.frame_rate_hz, self.total_frames = src.frame_rate_hz, src.num_frames
                self.odometry = src.odometry

    def _detection_frames(self) -> int:
        """Frames of a detections-only feed, bounded by the sequence (or :data:`MAX_FEED_FRAMES`)."""
        last = self._records.max_frame() if self._records is not None else 0
        if self.seqinfo is not None:
            if last > self.seqinfo.seq_length:
                raise InputError(self.detections_from, f"detections for frames 1..{self.seqinfo.seq_length} "
                                 "(seqinfo.ini's seqLength)", f"a row for frame {last}")
            return self.seqinfo.seq_length
        if last > MAX_FEED_FRAMES:
            raise InputError(self.detections_from, f"frame numbers up to {MAX_FEED_FRAMES:,} without a "
                             "seqinfo.ini", f"a row for frame {last:,}")
        return last

    @property
    def image_size(self) -> tuple[int, int] | None:
        """``(width_px, height_px)`` of the images: ``seqinfo.ini``'s, else the source's first image's; ``None``
        for a detections-only folder without ``seqinfo.ini``."""
        if self.seqinfo is not None:
            return (self.seqinfo.width_px, self.seqinfo.height_px)
        if not self.has_images:
            return None
        with open_source(self.source, topics=self.topics) as src:
            if src.image_size is None:
                first = next(iter(src), None)
                return None if first is None else (int(first.image.shape[1]), int(first.image.shape[0]))
            return src.image_size

    def __iter__(self) -> Iterator[FeedItem]:
        return self.iter_from(1)

    def iter_from(self, start: int = 1) -> Iterator[FeedItem]:
        """The items of frames ``start, start + 1, …`` (1-based); earlier images are not decoded.

        A resumed tracker wants the frame *before* its resume point to prime its image ego-motion: ask for
        ``iter_from(resume_frame - 1)``.
        """
        start = max(int(start), 1)
        if self.reads_images:
            yield from (self._prefetched(start) if self.prefetch else self._from_source(start))
            return
        assert self.total_frames is not None
        for f in range(start, self.total_frames + 1):
            odo = self.odometry.at_frame(f - 1) if self.odometry is not None else None
            t = self.odometry.t_at_frame(f - 1) if self.odometry is not None else None
            yield FeedItem(f, t if t is not None else frame_time_s(f - 1, self.frame_rate_hz), None,
                           self._file_detections(f), odo)

    def _file_detections(self, f: int) -> Detections:
        assert self._records is not None
        return _detections_at(self._records, self._groups, f)

    @property
    def needs_detector(self) -> bool:
        """Whether detections come from a detector (there is no detection file)."""
        return self._records is None

    def _frames(self, start: int) -> Iterator[tuple[Frame, NDArray[np.float32] | None]]:
        """Decoded frames from index ``start - 1`` on, each with its depth (the source's frame rate, length and
        stats land here)."""
        with open_source(self.source, topics=self.topics) as src:
            self.frame_rate_hz = src.frame_rate_hz
            self.total_frames = src.num_frames
            try:
                yield from src.iter_with_depth(start - 1)
            finally:
                self.stats = src.stats

    def _item(self, frame_depth: tuple[Frame, NDArray[np.float32] | None]) -> FeedItem:
        frame, depth = frame_depth
        f = frame.index + 1
        if self._records is not None:
            dets = self._file_detections(f)
        else:
            assert self.detector is not None
            dets = self.detector.detect(frame)
        odo = self.odometry.at_frame(frame.index) if self.odometry is not None else None
        return FeedItem(f, frame.t_s, frame, dets, odo, depth)

    def _check_detections(self) -> None:
        if self._records is None and self.detector is None:
            raise InputError(self.source, "a detector or a detection file for a source without one", "neither")

    def _from_source(self, start: int) -> Iterator[FeedItem]:
        """Decoding and detection in the caller's thread."""
        self._check_detections()
        return _mapped(self._item, self._frames(start))

    def _prefetched(self, start: int) -> Iterator[FeedItem]:
        """Decoding and detection in two worker threads, each up to *prefetch* frames ahead of the next stage
        (a three-stage pipeline: decode → detect → the caller); their errors are raised here."""
        self._check_detections()
        frames = background(self._frames(start), self.prefetch, "rowsight-decode")
        if self.detector is None:  # detections from a file: decoding is the only stage worth a thread
            return _mapped(self._item, frames)
        return background(_mapped(self._item, frames), self.prefetch, "rowsight-detect")


_FrameDepth = tuple[Frame, NDArray[np.float32] | None]


def _mapped(fn: Callable[[_FrameDepth], FeedItem], frames: Iterator[_FrameDepth]) -> Iterator[FeedItem]:
    """``fn`` over *frames*, closing *frames* (and so its thread) when closed itself."""
    try:
        for frame in frames:
            yield fn(frame)
    finally:
        close = getattr(frames, "close", None)
        if close is not None:
            close()


__all__ = [
    "MAX_FEED_FRAMES",
    "MAX_PREFETCH",
    "FeedItem",
    "FrameDetector",
    "FrameFeed",
    "detections_by_frame",
    "iter_detections",
    "source_has_images",
]
