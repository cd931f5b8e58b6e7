"""Opening ROS bags with ``rosbags`` and decoding ``sensor_msgs`` images, every failure as one line.

:func:`open_bag` opens any bag ``rosbags.highlevel.AnyReader`` reads (a ROS 2 folder with ``metadata.yaml``, a
``.mcap`` or ``.db3`` file, a ROS 1 ``.bag``); a missing, corrupt or truncated bag, or unreadable metadata,
raises :class:`~rowsight.core.errors.InputError` naming the bag, never a traceback from inside ``rosbags``.
Reading messages goes through :func:`bag_errors`, which does the same for a bag that breaks part way.

Decoders return the image or the reason it could not be decoded (a short phrase: the frame is then counted
and skipped, never fatal):

* :func:`decode_image`: ``sensor_msgs/msg/Image`` (``rgb8``, ``bgr8``, ``mono8``, ``rgba8``, ``bgra8``,
  ``mono16``, ``8UC1``, ``8UC3``; row padding ``step`` and ``is_bigendian`` respected) or
  ``sensor_msgs/msg/CompressedImage`` (JPEG, PNG… through ``cv2.imdecode``) → ``(H, W, 3)`` uint8 BGR;
* :func:`decode_depth`: ``16UC1`` (millimetres) or ``32FC1`` (metres) → ``(H, W)`` float32 metres, NaN where
  the sensor gave none (0, or not finite).
"""

from __future__ import annotations

import sqlite3
import struct
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import cv2
import numpy as np
from numpy.typing import NDArray

from rowsight.core.errors import InputError
from rowsight.io.bags import BAG_SUFFIXES, is_bag
from rowsight.io.images import decode_bytes

if TYPE_CHECKING:
    from rosbags.highlevel import AnyReader

#: Message types a bag's images may have.
IMAGE_TYPE = "sensor_msgs/msg/Image"
COMPRESSED_TYPE = "sensor_msgs/msg/CompressedImage"
IMAGE_TYPES: tuple[str, ...] = (IMAGE_TYPE, COMPRESSED_TYPE)
CAMERA_INFO_TYPE = "sensor_msgs/msg/CameraInfo"
ODOMETRY_TYPE = "nav_msgs/msg/Odometry"
TF_TYPE = "tf2_msgs/msg/TFMessage"

#: ``sensor_msgs/msg/Image`` colour encodings: name → (dtype, channels, OpenCV conversion to BGR or ``None``).
COLOUR_ENCODINGS: dict[str, tuple[type, int, int | None]] = {
    "bgr8": (np.uint8, 3, None),
    "8UC3": (np.uint8, 3, None),
    "rgb8": (np.uint8, 3, cv2.COLOR_RGB2BGR),
    "mono8": (np.uint8, 1, cv2.COLOR_GRAY2BGR),
    "8UC1": (np.uint8, 1, cv2.COLOR_GRAY2BGR),
    "rgba8": (np.uint8, 4, cv2.COLOR_RGBA2BGR),
    "bgra8": (np.uint8, 4, cv2.COLOR_BGRA2BGR),
    "mono16": (np.uint16, 1, cv2.COLOR_GRAY2BGR),
}
#: Depth encodings: name → (dtype, metres per unit).
DEPTH_ENCODINGS: dict[str, tuple[type, float]] = {"16UC1": (np.uint16, 1e-3), "32FC1": (np.float32, 1.0)}
_EXPECTED_BAG = "a ROS bag (a folder with metadata.yaml, or a .mcap, .db3 or .bag file) rosbags can read"


@dataclass(frozen=True)
class TopicInfo:
    """One topic of a bag.

    Attributes:
        name: Topic name (``/camera/image_raw``).
        msgtype: Message type (``sensor_msgs/msg/Image``; ROS 1 types are named the ROS 2 way).
        count: Messages on it.
    """

    name: str
    msgtype: str
    count: int

    def describe(self) -> str:
        return f"{self.name} ({self.msgtype}, {self.count} messages)"


def _rosbags_errors() -> tuple[type[BaseException], ...]:
    """The exceptions ``rosbags`` raises on a bad bag (with the low-level ones its storage readers let through)."""
    from rosbags.highlevel.anyreader import AnyReaderError
    from rosbags.rosbag1 import ReaderError as Reader1Error
    from rosbags.rosbag2 import ReaderError as Reader2Error
    from rosbags.serde import SerdeError
    from rosbags.typesys import TypesysError

    return (AnyReaderError, Reader1Error, Reader2Error, SerdeError, TypesysError, sqlite3.Error, struct.error,
            EOFError, ValueError, IndexError, KeyError, AssertionError, UnicodeDecodeError, OSError)


def _reason(exc: BaseException) -> str:
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text if len(text) <= 200 else text[:197] + "..."


@contextmanager
def bag_errors(path: Path, doing: str = "a readable bag") -> Iterator[None]:
    """Turn what ``rosbags`` raises inside the block into one :class:`InputError` naming *path*."""
    try:
        yield
    except InputError:
        raise
    except _rosbags_errors() as exc:
        raise InputError(path, doing, f"{type(exc).__name__}: {_reason(exc)}") from None


def _default_typestore(path: Path) -> Any:
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS1_NOETIC if path.suffix.lower() == ".bag" else Stores.ROS2_HUMBLE)


@contextmanager
def open_bag(path: str | Path) -> Iterator[AnyReader]:
    """An open ``AnyReader`` on the bag at *path* (message definitions from the bag; ROS 2 Humble's or ROS 1
    Noetic's when it has none).

    Raises:
        InputError: Not a bag, or one ``rosbags`` cannot open (one line naming the bag and the reason).
    """
    p = Path(path)
    if not p.exists():
        raise InputError(p, _EXPECTED_BAG, "no such file or folder")
    if not is_bag(p):
        got = "a folder without metadata.yaml" if p.is_dir() else f"a {p.suffix or 'suffix-less'} file"
        raise InputError(p, f"{_EXPECTED_BAG} ({', '.join(BAG_SUFFIXES)})", got)
    from rosbags.highlevel import AnyReader

    with bag_errors(p):
        reader = AnyReader([p], default_typestore=_default_typestore(p))
        reader.open()
    try:
        yield reader
    finally:
        with bag_errors(p):
            reader.close()


def bag_topics(reader: AnyReader) -> dict[str, TopicInfo]:
    """Every topic of an open bag, by name."""
    return {name: TopicInfo(name, str(info.msgtype), int(info.msgcount)) for name, info in reader.topics.items()}


def topics_of_type(topics: dict[str, TopicInfo], msgtypes: tuple[str, ...]) -> list[TopicInfo]:
    """The topics whose type is one of *msgtypes*, by name."""
    return sorted((t for t in topics.values() if t.msgtype in msgtypes), key=lambda t: t.name)


def describe_topics(topics: list[TopicInfo]) -> str:
    """``"/a (sensor_msgs/msg/Image, 60 messages), /b (…)"``, or ``"none"``."""
    return ", ".join(t.describe() for t in topics) or "none"


def stamp_ns(msg: Any) -> int:
    """A message's ``header.stamp`` in nanoseconds (0 when unset)."""
    stamp = msg.header.stamp
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def _raw_pixels(msg: Any, dtype: type, channels: int) -> NDArray[Any] | str:
    """A ``sensor_msgs/msg/Image``'s pixels as ``(H, W, C)`` of *dtype*, honouring ``step`` and
    ``is_bigendian``, or why not."""
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    item = np.dtype(dtype).itemsize
    row = w * channels * item
    if h <= 0 or w <= 0:
        return f"an empty {w}x{h} image"
    if step < row:
        return f"step {step} shorter than a row ({w} px x {channels * item} bytes)"
    data = np.frombuffer(memoryview(msg.data), dtype=np.uint8) if not isinstance(msg.data, np.ndarray) \
        else msg.data.view(np.uint8).reshape(-1)
    need = step * (h - 1) + row
    if data.size < need:
        return f"{data.size} bytes of data for {w}x{h} px with step {step} (at least {need})"
    if data.size < step * h:  # the last row's padding left out
        data = np.concatenate([data, np.zeros(step * h - data.size, np.uint8)])
    rows = data[: step * h].reshape(h, step)[:, :row]
    order = ">" if int(msg.is_bigendian) and item > 1 else "<"
    pixels = np.ascontiguousarray(rows).view(np.dtype(dtype).newbyteorder(order)).reshape(h, w, channels)
    return pixels.astype(np.dtype(dtype).newbyteorder("="), copy=False)


def decode_image(msg: Any, msgtype: str) -> NDArray[np.uint8] | str:
    """An ``Image`` or ``CompressedImage`` message → ``(H, W, 3)`` uint8 BGR, or the reason it cannot be."""
    if msgtype == COMPRESSED_TYPE:
        return decode_bytes(np.asarray(msg.data, dtype=np.uint8).reshape(-1), empty="an empty CompressedImage",
                            what=f"{msg.format or 'compressed'} data")
    enc = str(msg.encoding)
    if enc in DEPTH_ENCODINGS:
        return f"a depth encoding {enc!r} on the image topic (give it as --depth-topic)"
    if enc not in COLOUR_ENCODINGS:
        return f"unknown encoding {enc!r} (known: {', '.join(COLOUR_ENCODINGS)})"
    dtype, channels, conversion = COLOUR_ENCODINGS[enc]
    pixels = _raw_pixels(msg, dtype, channels)
    if isinstance(pixels, str):
        return pixels
    if pixels.dtype == np.uint16:
        pixels = (pixels >> 8).astype(np.uint8)
    img = pixels[:, :, 0] if channels == 1 else pixels
    return np.ascontiguousarray(img if conversion is None else cv2.cvtColor(img, conversion))


def decode_depth(msg: Any, msgtype: str) -> NDArray[np.float32] | str:
    """A depth ``Image`` (``16UC1`` millimetres, ``32FC1`` metres) → ``(H, W)`` float32 metres (NaN: none)."""
    if msgtype != IMAGE_TYPE:
        return f"a {msgtype} (depth needs a sensor_msgs/msg/Image, 16UC1 or 32FC1)"
    enc = str(msg.encoding)
    if enc not in DEPTH_ENCODINGS:
        return f"depth encoding {enc!r} (known: {', '.join(DEPTH_ENCODINGS)})"
    dtype, scale = DEPTH_ENCODINGS[enc]
    pixels = _raw_pixels(msg, dtype, 1)
    if isinstance(pixels, str):
        return pixels
    depth = pixels[:, :, 0].astype(np.float32) * np.float32(scale)
    depth[~np.isfinite(depth) | (depth <= 0)] = np.nan
    return depth


__all__ = [
    "COLOUR_ENCODINGS",
    "DEPTH_ENCODINGS",
    "IMAGE_TYPES",
    "TopicInfo",
    "bag_errors",
    "bag_topics",
    "decode_depth",
    "decode_image",
    "describe_topics",
    "open_bag",
    "stamp_ns",
    "topics_of_type",
]
