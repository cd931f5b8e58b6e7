"""A ROS bag's image topic as a frame source: :class:`BagSource` (kind ``"bag"``) and :class:`BagTopics`.

Frames are the image topic's messages in **log-time order** (the order the bag recorded them), one frame per
message: ``Frame.index`` is the message's position on the topic, so it stays aligned with frame numbers
(``index + 1``) even when a message is skipped.

Time stamps: each image's time is its ``header.stamp``; when any image on the topic has a zero stamp (a driver
that leaves it unset) every image's log time is used instead, so one bag never mixes two clocks. The absolute
times (nanoseconds) are :attr:`BagSource.time_ns` and ``Frame.t_s`` is **relative to the topic's first
image**: ``t_s = (time_ns[index] - time_ns[0]) / 1e9`` (the first frame is at 0 s, like a folder's or a
video's). ``frame_rate_hz`` is the median rate of the images' times unless given.

Images (``sensor_msgs/msg/Image`` and ``CompressedImage``) are decoded by :mod:`rowsight.io.bags.reader`; one
that fails to decode, or has an unknown encoding, is counted in ``stats.undecodable`` and skipped with a
warning naming why (a topic whose every image has an unknown encoding is refused when the source is opened).

With a depth topic (``16UC1`` millimetres or ``32FC1`` metres), each frame gets the depth image whose time is
nearest its own within ``depth_tolerance_s`` (:meth:`~rowsight.io.sources.FrameSource.iter_with_depth`); a
frame without one (none near enough, undecodable, another size) keeps ``None`` and is counted in
``stats.depth_missing``. With an odometry topic, ``Frame.odometry`` is its pose at each image's time
(:mod:`rowsight.io.bags.odometry`).

Reading a bag once per topic indexes it (log times and stamps); the index is cached per process while the bag
is unchanged, so re-opening the same bag (the feed does) costs no second pass.
"""

from __future__ import annotations

import functools
import logging
from collections import deque
from collections.abc import Iterator
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rowsight.core.errors import InputError
from rowsight.io.bags.reader import (
    COLOUR_ENCODINGS,
    COMPRESSED_TYPE,
    IMAGE_TYPES,
    TopicInfo,
    bag_errors,
    bag_topics,
    decode_depth,
    decode_image,
    describe_topics,
    open_bag,
    stamp_ns,
    topics_of_type,
)
from rowsight.io.odometry import OdometryTrack
from rowsight.io.sources import DEFAULT_FRAME_RATE_HZ, FrameSource, RawFrame

log = logging.getLogger(__name__)

#: Largest time between a frame and the depth image given to it, seconds (default of ``depth_tolerance_s``).
DEPTH_TOLERANCE_S = 0.02
#: Individual "no depth" warnings per pass before they are only counted.
_MAX_DEPTH_WARNINGS = 3


@dataclass(frozen=True)
class BagTopics:
    """The topics of a bag a run reads (``None``: chosen from the bag, or not used).

    Attributes:
        image: The image topic (``--topic``); ``None``: the bag's only image topic.
        depth: A depth image topic aligned with the images (``--depth-topic``).
        odometry: A ``nav_msgs/msg/Odometry`` topic (``--odometry-topic``).
        camera_info: The ``sensor_msgs/msg/CameraInfo`` topic; ``None``: the one beside the image topic, else
            the bag's only one.
    """

    image: str | None = None
    depth: str | None = None
    odometry: str | None = None
    camera_info: str | None = None

    def any(self) -> bool:
        """Whether any topic is named."""
        return any(getattr(self, f.name) is not None for f in fields(self))


@dataclass(frozen=True, eq=False)
class TopicIndex:
    """Where a topic's messages are and when they were taken (read-only arrays of length N, log-time order).

    Attributes:
        topic: The topic and its type.
        log_ns: ``(N,)`` int64 log (receive) times, nanoseconds.
        stamp_ns: ``(N,)`` int64 ``header.stamp`` times, nanoseconds (0 where unset or unreadable).
        encodings: The ``encoding`` (``Image``) or ``format`` (``CompressedImage``) of each message.
        size: ``(width_px, height_px)`` of the first ``Image`` message, or ``None``.
    """

    topic: TopicInfo
    log_ns: NDArray[np.int64]
    stamp_ns: NDArray[np.int64]
    encodings: tuple[str, ...]
    size: tuple[int, int] | None

    @property
    def time_ns(self) -> NDArray[np.int64]:
        """The clock of the topic: header stamps, or log times when any stamp is 0 (module docs)."""
        return self.stamp_ns if len(self.stamp_ns) and np.all(self.stamp_ns > 0) else self.log_ns


def _header_of(reader: Any, con: Any, raw: bytes) -> tuple[int, str, tuple[int, int] | None]:
    """``(stamp_ns, encoding or format, size)`` of one message; ``(0, "", None)`` when it does not deserialize."""
    try:
        msg = reader.deserialize(raw, con.msgtype)
    except Exception:
        return 0, "", None
    if con.msgtype == COMPRESSED_TYPE:
        return stamp_ns(msg), str(msg.format), None
    return stamp_ns(msg), str(getattr(msg, "encoding", "")), (int(msg.width), int(msg.height))


@functools.lru_cache(maxsize=16)
def _cached_index(path: str, topic: str, _changed: tuple[int, int]) -> TopicIndex:
    p = Path(path)
    with open_bag(p) as reader, bag_errors(p, f"a bag readable to its end (indexing {topic})"):
        info = bag_topics(reader)[topic]
        conns = [c for c in reader.connections if c.topic == topic]
        log_ns: list[int] = []
        stamps: list[int] = []
        encodings: list[str] = []
        size: tuple[int, int] | None = None
        for con, t, raw in reader.messages(conns):
            s, enc, sz = _header_of(reader, con, raw)
            log_ns.append(int(t))
            stamps.append(s)
            encodings.append(enc)
            size = size or sz
    return TopicIndex(info, np.asarray(log_ns, np.int64), np.asarray(stamps, np.int64), tuple(encodings), size)


def _changed_key(p: Path) -> tuple[int, int]:
    """``(mtime_ns, size)`` of a bag file, or of the folder's files together: a changed bag is indexed again."""
    files = sorted(f for f in p.iterdir() if f.is_file()) if p.is_dir() else [p]
    stats = [f.stat() for f in files]
    return (max((s.st_mtime_ns for s in stats), default=0), sum(s.st_size for s in stats))


def topic_index(path: Path, topic: str) -> TopicIndex:
    """The index of *topic* in the bag at *path* (one pass over its messages; cached while the bag is unchanged)."""
    return _cached_index(str(path.resolve()), topic, _changed_key(path))


def choose_image_topic(path: Path, topics: dict[str, TopicInfo], wanted: str | None, exclude: tuple[str, ...] = ()
                       ) -> TopicInfo:
    """The image topic a run reads: *wanted* (checked), else the bag's only image topic.

    Raises:
        InputError: *wanted* is not in the bag or not an image topic; no image topic; several and none named
            (each message lists the bag's image topics with their types).
    """
    if wanted is not None:
        return _check_topic(path, topics, wanted, "--topic", IMAGE_TYPES, "image")
    images = [t for t in topics_of_type(topics, IMAGE_TYPES) if t.name not in exclude]
    if not images:
        others = describe_topics(sorted(topics.values(), key=lambda t: t.name))
        raise InputError(path, "an image topic (sensor_msgs/msg/Image or CompressedImage)",
                         f"none; its topics: {others}")
    if len(images) > 1:
        raise InputError(path, "--topic naming one of its image topics", f"several: {describe_topics(images)}")
    log.info("%s: reading its only image topic %s", path, images[0].describe())
    return images[0]


def _check_topic(path: Path, topics: dict[str, TopicInfo], name: str, flag: str, msgtypes: tuple[str, ...],
                 kinds: str | None = None) -> TopicInfo:
    """The topic *name* of one of *msgtypes* (called *kinds* in messages: default the types), or a one-line
    refusal listing the bag's topics of those types."""
    listing = describe_topics(topics_of_type(topics, msgtypes))
    kinds = kinds or " or ".join(msgtypes)
    if name not in topics:
        raise InputError(path, f"{_article(kinds)} {kinds} topic {name} ({flag})",
                         f"no such topic; its {kinds} topics: {listing}")
    if topics[name].msgtype not in msgtypes:
        raise InputError(path, f"{_article(kinds)} {kinds} topic as {name} ({flag})",
                         f"{topics[name].describe()}; its {kinds} topics: {listing}")
    return topics[name]


def _article(word: str) -> str:
    return "an" if word[:1].lower() in "aeiou" else "a"


def nearest_within(t_ns: NDArray[np.int64], candidates_ns: NDArray[np.int64], tolerance_ns: int
                   ) -> NDArray[np.int64]:
    """For each time in *t_ns*, the position of the nearest of *candidates_ns* within *tolerance_ns*, else −1.

    Args:
        t_ns: ``(N,)`` times, nanoseconds.
        candidates_ns: ``(M,)`` times, nanoseconds, any order.
        tolerance_ns: Largest accepted distance.

    Returns:
        ``(N,)`` int64 positions into *candidates_ns* (the earlier one on a tie), −1 where none is near enough.
    """
    out = np.full(len(t_ns), -1, dtype=np.int64)
    if not len(candidates_ns) or not len(t_ns):
        return out
    order = np.argsort(candidates_ns, kind="stable")
    sorted_ns = candidates_ns[order]
    right = np.clip(np.searchsorted(sorted_ns, t_ns), 0, len(sorted_ns) - 1)
    left = np.clip(right - 1, 0, len(sorted_ns) - 1)
    d_left, d_right = np.abs(t_ns - sorted_ns[left]), np.abs(sorted_ns[right] - t_ns)
    best = np.where(d_left <= d_right, left, right)
    near = np.minimum(d_left, d_right) <= tolerance_ns
    out[near] = order[best[near]]
    return out


class BagSource(FrameSource):
    """Frames of a ROS bag's image topic (see the module docs).

    Args:
        path: The bag: a ROS 2 folder with ``metadata.yaml``, a ``.mcap`` or ``.db3`` file, or a ROS 1 ``.bag``.
        topics: The topics to read (default: the only image topic, no depth, no odometry).
        frame_rate_hz: The source's nominal rate (``frame_rate_hz``); time stamps always come from the bag.
        odometry: Odometry attached to frames by index (a CSV or a track); not together with an odometry topic.
        depth_tolerance_s: Largest time between a frame and its depth image.

    Attributes:
        topic: The image topic read.
        time_ns: ``(N,)`` int64 absolute time of each image (its header stamp, or its log time; module docs).
        log_ns: ``(N,)`` int64 log time of each image.

    Raises:
        InputError: The bag cannot be read (corrupt, truncated, unreadable metadata); a topic that is missing or
            of the wrong type (the message lists the bag's topics of the right type); several image topics and
            none named; no image topic; an image topic whose every image has an unknown encoding; odometry both
            as a file and as a topic.
    """

    kind = "bag"

    def __init__(
        self,
        path: str | Path,
        *,
        topics: BagTopics | None = None,
        frame_rate_hz: float | None = None,
        odometry: OdometryTrack | str | Path | None = None,
        depth_tolerance_s: float = DEPTH_TOLERANCE_S,
    ) -> None:
        p = Path(path)
        self.topics = topics or BagTopics()
        with open_bag(p) as reader:
            listed = bag_topics(reader)
        info = choose_image_topic(p, listed, self.topics.image, exclude=(self.topics.depth or "",))
        self.topic = info.name
        self.index = topic_index(p, info.name)
        self.time_ns = self.index.time_ns
        self.log_ns = self.index.log_ns
        self._check_encodings(p, info)
        rate = self._check_rate(frame_rate_hz) or _median_rate(self.time_ns)
        if self.topics.odometry is not None:
            if odometry is not None:
                raise InputError(p, "odometry from a file or from --odometry-topic", "both")
            from rowsight.io.bags.odometry import bag_odometry

            _check_topic(p, listed, self.topics.odometry, "--odometry-topic", ("nav_msgs/msg/Odometry",))
            odometry = bag_odometry(p, self.topics.odometry, self.time_ns)
        super().__init__(p, frame_rate_hz=rate, odometry=odometry)
        self.num_frames = len(self.time_ns)
        self.image_size = self.index.size
        self.names = None
        self._depth: TopicIndex | None = None
        self._depth_of = np.full(self.num_frames, -1, dtype=np.int64)
        if self.topics.depth is not None:
            _check_topic(p, listed, self.topics.depth, "--depth-topic", IMAGE_TYPES)
            self._depth = topic_index(p, self.topics.depth)
            self._depth_of = nearest_within(self.time_ns, self._depth.time_ns, round(depth_tolerance_s * 1e9))

    def _check_encodings(self, p: Path, info: TopicInfo) -> None:
        if info.msgtype == COMPRESSED_TYPE or not self.index.encodings:
            return
        known = [e in COLOUR_ENCODINGS for e in self.index.encodings]
        if not any(known):
            found = sorted(set(self.index.encodings))
            raise InputError(p, f"images on {info.name} in an encoding rowsight decodes "
                             f"({', '.join(COLOUR_ENCODINGS)})", f"every image in {', '.join(repr(e) for e in found)}")

    @property
    def t0_ns(self) -> int:
        """Absolute time of the first image (``Frame.t_s = 0``), nanoseconds."""
        return int(self.time_ns[0]) if len(self.time_ns) else 0

    def t_s_of(self, index: int) -> float:
        """``Frame.t_s`` of the image at *index* (seconds since the first image)."""
        return (int(self.time_ns[index]) - self.t0_ns) / 1e9

    def _iter_raw(self, start_index: int = 0) -> Iterator[RawFrame]:
        n = self.num_frames
        start = max(int(start_index), 0)
        if start >= n:
            return
        needed = self._depth_of[start:]
        first_log = int(self.log_ns[start])
        if self._depth is not None and np.any(needed >= 0):
            first_log = min(first_log, int(self._depth.log_ns[needed[needed >= 0]].min()))
        with open_bag(self.path) as reader, bag_errors(self.path, "a bag readable to its end"):
            conns = [c for c in reader.connections if c.topic == self.topic]
            dconns = [c for c in reader.connections if self._depth is not None and c.topic == self._depth.topic.name]
            yield from self._merge(reader, reader.messages(conns + dconns, start=first_log), start, first_log)
        if self._depth is not None and self.stats.depth_missing > _MAX_DEPTH_WARNINGS:
            log.warning("%s: %d frame(s) without depth from %s", self.path, self.stats.depth_missing,
                        self._depth.topic.name)

    def _merge(self, reader: Any, messages: Iterator[tuple[Any, int, bytes]], start: int, first_log: int
               ) -> Iterator[RawFrame]:
        """Images from *start* on, each with its depth image once that has been read (log-time order in, frame
        order out: an image waits for a depth image logged after it)."""
        pos = int(np.searchsorted(self.log_ns, first_log, side="left"))
        dpos = int(np.searchsorted(self._depth.log_ns, first_log, side="left")) if self._depth is not None else 0
        last_use = {int(j): i for i, j in enumerate(self._depth_of) if j >= 0 and i >= start}
        depths: dict[int, NDArray[np.float32] | str] = {}
        pending: deque[RawFrame] = deque()
        for con, _, raw in messages:
            if con.topic == self.topic:
                pos += 1
                if pos - 1 >= start:
                    pending.append(self._raw(reader, con, raw, pos - 1))
            else:
                dpos += 1
                if dpos - 1 in last_use:
                    depths[dpos - 1] = self._decode_depth(reader, con, raw)
            while pending and (self._depth_of[pending[0].index] < 0 or int(self._depth_of[pending[0].index]) in depths):
                yield self._with_depth(pending.popleft(), depths, last_use)
        while pending:
            yield self._with_depth(pending.popleft(), depths, last_use)

    def _raw(self, reader: Any, con: Any, raw: bytes, index: int) -> RawFrame:
        where = f"{self.path}:{self.topic}:message {index}"
        name = f"{index + 1:06d}"
        t_s = self.t_s_of(index)
        try:
            msg = reader.deserialize(raw, con.msgtype)
        except Exception as exc:
            return RawFrame(index, name, None, f"a message that does not deserialize ({type(exc).__name__})", where,
                            t_s)
        image = decode_image(msg, con.msgtype)
        if isinstance(image, str):
            return RawFrame(index, name, None, image, where, t_s)
        return RawFrame(index, name, image, None, where, t_s)

    def _decode_depth(self, reader: Any, con: Any, raw: bytes) -> NDArray[np.float32] | str:
        try:
            msg = reader.deserialize(raw, con.msgtype)
        except Exception as exc:
            return f"a message that does not deserialize ({type(exc).__name__})"
        return decode_depth(msg, con.msgtype)

    def _with_depth(self, frame: RawFrame, depths: dict[int, NDArray[np.float32] | str],
                    last_use: dict[int, int]) -> RawFrame:
        j = int(self._depth_of[frame.index])
        depth = depths.get(j, "no depth image read") if j >= 0 else "no depth image within the tolerance"
        if j >= 0 and last_use.get(j) == frame.index:
            depths.pop(j, None)
        if self._depth is None or frame.image is None:
            return frame
        if not isinstance(depth, str) and depth.shape != frame.image.shape[:2]:
            depth = f"a depth image of {depth.shape[1]}x{depth.shape[0]} px for a {frame.image.shape[1]}x" \
                    f"{frame.image.shape[0]} px frame"
        if isinstance(depth, str):
            self.stats.depth_missing += 1
            if self.stats.depth_missing <= _MAX_DEPTH_WARNINGS:
                log.warning("%s: no depth from %s: %s", frame.where, self._depth.topic.name, depth)
            return frame
        return frame._replace(depth=depth)


def _median_rate(time_ns: NDArray[np.int64]) -> float:
    """The images' rate from the median positive interval of their times (the default rate without two)."""
    dt = np.diff(time_ns.astype(np.int64)).astype(np.float64) / 1e9  # int differences: ns exact
    dt = dt[dt > 0]
    return float(1.0 / np.median(dt)) if len(dt) else DEFAULT_FRAME_RATE_HZ


__all__ = ["DEPTH_TOLERANCE_S", "BagSource", "BagTopics", "TopicIndex", "choose_image_topic", "nearest_within",
           "topic_index"]
