"""Small ROS bags written with rosbags' own writers (ROS 2 MCAP, ROS 2 sqlite3, ROS 1), for the bag tests.

:class:`BagBuilder` collects messages (images of any encoding, CompressedImage, CameraInfo, Odometry,
``/tf_static``) and :meth:`BagBuilder.write` writes them to one storage; the same builder writes the same
messages to every storage, so tests run as tables over storages.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

#: Storages a builder writes: ROS 2 MCAP (a folder), ROS 2 sqlite3 (a folder), ROS 1 (a .bag file).
STORAGES: tuple[str, ...] = ("mcap", "sqlite3", "ros1")
T0_NS = 1_700_000_000_000_000_000


def _typestore(storage: str) -> Any:
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    if storage != "ros1":
        return get_typestore(Stores.ROS2_HUMBLE)
    ts = get_typestore(Stores.ROS1_NOETIC)  # Noetic's store lacks tf2_msgs: /tf_static's type, as ROS 1 defines it
    ts.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms", "tf2_msgs/msg/TFMessage"))
    return ts


def _time(ts: Any, t_ns: int) -> Any:
    return ts.types["builtin_interfaces/msg/Time"](sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000)


def _header(ts: Any, storage: str, t_ns: int, frame_id: str) -> Any:
    H = ts.types["std_msgs/msg/Header"]
    if storage == "ros1":
        return H(seq=0, stamp=_time(ts, t_ns), frame_id=frame_id)
    return H(stamp=_time(ts, t_ns), frame_id=frame_id)


#: ``sensor_msgs/msg/Image`` encodings → (dtype, channels).
ENCODING_LAYOUT: dict[str, tuple[type, int]] = {
    "rgb8": (np.uint8, 3), "bgr8": (np.uint8, 3), "mono8": (np.uint8, 1), "rgba8": (np.uint8, 4),
    "bgra8": (np.uint8, 4), "mono16": (np.uint16, 1), "16UC1": (np.uint16, 1), "32FC1": (np.float32, 1),
    "yuv422": (np.uint8, 2),
}


def image_fields(pixels: NDArray[Any], encoding: str, pad_bytes: int = 0, bigendian: bool = False
                 ) -> dict[str, Any]:
    """The fields of a ``sensor_msgs/msg/Image`` holding *pixels* (``(H, W)`` or ``(H, W, C)``), rows padded by
    *pad_bytes* and multi-byte values in big-endian order when asked."""
    h, w = pixels.shape[:2]
    arr = pixels.astype(pixels.dtype.newbyteorder(">" if bigendian else "<"))
    rows = arr.reshape(h, -1).view(np.uint8).reshape(h, -1)
    step = rows.shape[1] + pad_bytes
    data = np.zeros((h, step), np.uint8)
    data[:, : rows.shape[1]] = rows
    return {"height": h, "width": w, "encoding": encoding, "is_bigendian": int(bigendian), "step": step,
            "data": data.reshape(-1)}


@dataclass
class BagBuilder:
    """Messages to write: ``(topic, msgtype, t_ns, make(typestore, storage) -> message)``.

    Attributes:
        messages: What :meth:`write` writes, in this order (log time ``t_ns``).
    """

    messages: list[tuple[str, str, int, Any]] = field(default_factory=list)

    def add(self, topic: str, msgtype: str, t_ns: int, make: Any) -> BagBuilder:
        self.messages.append((topic, msgtype, t_ns, make))
        return self

    def image(self, topic: str, t_ns: int, pixels: NDArray[Any], encoding: str, *, stamp_ns: int | None = None,
              frame_id: str = "camera_optical_frame", pad_bytes: int = 0, bigendian: bool = False) -> BagBuilder:
        """A ``sensor_msgs/msg/Image`` (header stamp *stamp_ns*, default the log time)."""
        fields_ = image_fields(pixels, encoding, pad_bytes, bigendian)

        def make(ts: Any, storage: str) -> Any:
            hdr = _header(ts, storage, t_ns if stamp_ns is None else stamp_ns, frame_id)
            return ts.types["sensor_msgs/msg/Image"](header=hdr, **fields_)

        return self.add(topic, "sensor_msgs/msg/Image", t_ns, make)

    def compressed(self, topic: str, t_ns: int, data: bytes, fmt: str = "jpeg", *,
                   stamp_ns: int | None = None) -> BagBuilder:
        """A ``sensor_msgs/msg/CompressedImage`` holding *data* (an encoded file's bytes, or junk)."""
        def make(ts: Any, storage: str) -> Any:
            hdr = _header(ts, storage, t_ns if stamp_ns is None else stamp_ns, "camera_optical_frame")
            return ts.types["sensor_msgs/msg/CompressedImage"](header=hdr, format=fmt,
                                                               data=np.frombuffer(data, np.uint8).copy())

        return self.add(topic, "sensor_msgs/msg/CompressedImage", t_ns, make)

    def camera_info(self, topic: str, t_ns: int, K: NDArray[np.float64], size: tuple[int, int],
                    dist: tuple[float, ...] = (), model: str = "plumb_bob",
                    frame_id: str = "camera_optical_frame") -> BagBuilder:
        """A ``sensor_msgs/msg/CameraInfo`` with camera matrix *K* and image *size* ``(W, H)``."""
        def make(ts: Any, storage: str) -> Any:
            P = np.column_stack([K, np.zeros(3)]).reshape(-1)
            names = ("D", "K", "R", "P") if storage == "ros1" else ("d", "k", "r", "p")
            roi = ts.types["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0,
                                                               do_rectify=False)
            mats = dict(zip(names, (np.asarray(dist, np.float64), np.asarray(K, np.float64).reshape(-1),
                                    np.eye(3).reshape(-1), P), strict=True))
            return ts.types["sensor_msgs/msg/CameraInfo"](
                header=_header(ts, storage, t_ns, frame_id), height=size[1], width=size[0], distortion_model=model,
                binning_x=0, binning_y=0, roi=roi, **mats)

        return self.add(topic, "sensor_msgs/msg/CameraInfo", t_ns, make)

    def odometry(self, topic: str, t_ns: int, x_m: float, y_m: float, yaw_rad: float, speed_mps: float = 0.0
                 ) -> BagBuilder:
        """A ``nav_msgs/msg/Odometry`` at ``(x, y, yaw)`` moving at *speed_mps*."""
        def make(ts: Any, storage: str) -> Any:
            T = ts.types
            pose = T["geometry_msgs/msg/Pose"](
                position=T["geometry_msgs/msg/Point"](x=x_m, y=y_m, z=0.0),
                orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(yaw_rad / 2),
                                                              w=math.cos(yaw_rad / 2)))
            v = T["geometry_msgs/msg/Vector3"]
            twist = T["geometry_msgs/msg/Twist"](linear=v(x=speed_mps, y=0.0, z=0.0), angular=v(x=0.0, y=0.0, z=0.0))
            return T["nav_msgs/msg/Odometry"](
                header=_header(ts, storage, t_ns, "odom"), child_frame_id="base_link",
                pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
                twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=np.zeros(36)))

        return self.add(topic, "nav_msgs/msg/Odometry", t_ns, make)

    def tf_static(self, t_ns: int, transforms: list[tuple[str, str, NDArray[np.float64]]]) -> BagBuilder:
        """``/tf_static`` with ``(parent, child, T_parent_child 4x4)`` transforms."""
        from scipy.spatial.transform import Rotation

        def make(ts: Any, storage: str) -> Any:
            T = ts.types
            out = []
            for parent, child, M in transforms:
                q = Rotation.from_matrix(M[:3, :3]).as_quat()
                tf = T["geometry_msgs/msg/Transform"](
                    translation=T["geometry_msgs/msg/Vector3"](x=M[0, 3], y=M[1, 3], z=M[2, 3]),
                    rotation=T["geometry_msgs/msg/Quaternion"](x=q[0], y=q[1], z=q[2], w=q[3]))
                out.append(T["geometry_msgs/msg/TransformStamped"](header=_header(ts, storage, t_ns, parent),
                                                                   child_frame_id=child, transform=tf))
            return T["tf2_msgs/msg/TFMessage"](transforms=out)

        return self.add("/tf_static", "tf2_msgs/msg/TFMessage", t_ns, make)

    def write(self, path: Path, storage: str) -> Path:
        """Write the messages to *path* (a new folder for ROS 2, a ``.bag`` file for ROS 1); returns the bag."""
        ts = _typestore(storage)
        if storage == "ros1":
            from rosbags.rosbag1 import Writer as Writer1

            bag = path.with_suffix(".bag")
            writer: Any = Writer1(bag)
        else:
            from rosbags.rosbag2 import StoragePlugin, Writer

            bag = path
            plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
            writer = Writer(bag, version=9, storage_plugin=plugin)
        with writer:
            conns: dict[str, Any] = {}
            for topic, msgtype, t_ns, make in self.messages:
                if topic not in conns:
                    conns[topic] = writer.add_connection(topic, msgtype, typestore=ts)
                msg = make(ts, storage)
                data = ts.serialize_ros1(msg, msgtype) if storage == "ros1" else ts.serialize_cdr(msg, msgtype)
                writer.write(conns[topic], t_ns, data)
        return bag


def noise_image(width: int = 32, height: int = 24, seed: int = 0) -> NDArray[np.uint8]:
    """A ``(H, W, 3)`` uint8 BGR image of noise (every pixel tells the channels apart)."""
    return np.random.default_rng(seed).integers(0, 256, (height, width, 3), dtype=np.uint8)


def png_bytes(image: NDArray[Any]) -> bytes:
    ok, buf = cv2.imencode(".png", image)
    assert ok
    return buf.tobytes()

