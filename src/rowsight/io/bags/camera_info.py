"""A bag's ``sensor_msgs/msg/CameraInfo`` (and ``/tf_static``) as the run's camera.

The CameraInfo topic is the one named, else the one beside the image topic (``<namespace>/camera_info``, the
image topic's namespace or one above it: ``/cam/image_raw`` and ``/cam/image_raw/compressed`` both find
``/cam/camera_info``), else the bag's only one; several and none beside the image topic are refused, listing
them. Its first message gives the intrinsics: ``K``, the distortion ``D`` (``plumb_bob`` or
``rational_polynomial``, OpenCV's pinhole model; others are refused), ``width`` and ``height``.

CameraInfo has no extrinsic. ``T_robot_camera`` comes from ``/tf_static`` (``tf2_msgs/msg/TFMessage``) when
it holds a chain of transforms from ``base_footprint`` — REP-105's frame on the ground under the robot, which
rowsight's robot frame is — to the CameraInfo's ``header.frame_id``. A chain from ``base_link`` alone is not
enough: REP-105 puts ``base_link`` anywhere on the robot's body, so its height above the ground (and with it
every metric distance on the ground) would be a guess; it is reported (:attr:`BagCamera.note`), not used.
That frame is, by ``sensor_msgs``' definition, the camera's **optical** frame (x right, y down, z along the
view): exactly rowsight's camera frame (OpenCV's), so the chain's transform *is* ``T_robot_camera``; a frame
whose name does not say ``optical`` is warned about (a body frame, x forward, would put the camera sideways).
Without such a chain the bag gives intrinsics only: no camera, and the application's own rules decide
(``--camera``, ``--assume-camera``; ``spray`` refuses) — geometry is never guessed.
"""

from __future__ import annotations

import logging
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rowsight.core.camera import Camera, CameraIntrinsics
from rowsight.core.errors import CalibrationError, InputError
from rowsight.core.transforms import Transform3D
from rowsight.io.bags.reader import (
    CAMERA_INFO_TYPE,
    TF_TYPE,
    TopicInfo,
    bag_errors,
    bag_topics,
    describe_topics,
    open_bag,
    topics_of_type,
)
from rowsight.io.bags.source import BagTopics, choose_image_topic

log = logging.getLogger(__name__)

#: Robot frames a camera chain may start from: frames on the ground under the robot (REP-105).
ROBOT_FRAMES: tuple[str, ...] = ("base_footprint",)
#: Robot frames that are no ground frame: a chain from one of them is reported, never used.
BODY_FRAMES: tuple[str, ...] = ("base_link",)
#: Distortion models of OpenCV's pinhole model.
DISTORTION_MODELS: tuple[str, ...] = ("plumb_bob", "rational_polynomial")


@dataclass(frozen=True)
class BagCamera:
    """What a bag says about its camera.

    Attributes:
        intrinsics: From the CameraInfo.
        camera: With ``T_robot_camera`` from ``/tf_static``, or ``None`` (intrinsics only).
        topic: The CameraInfo topic.
        frame_id: The CameraInfo's optical frame.
        robot_frame: The frame the chain starts from (``base_footprint``), or ``None``.
        note: Why there is no camera when there is none (for the user's warning).
    """

    intrinsics: CameraIntrinsics
    camera: Camera | None
    topic: str
    frame_id: str
    robot_frame: str | None
    note: str = ""


def _field(msg: Any, name: str) -> Any:
    """A CameraInfo field by its ROS 2 name (``k``) or its ROS 1 name (``K``)."""
    return getattr(msg, name) if hasattr(msg, name) else getattr(msg, name.upper())


def intrinsics_from_camera_info(msg: Any, where: str) -> CameraIntrinsics:
    """A ``sensor_msgs/msg/CameraInfo`` message → :class:`CameraIntrinsics`.

    Raises:
        CalibrationError: An uncalibrated (zero) or skewed ``K``, a distortion model OpenCV's pinhole model does
            not have, or a bad size (one line naming *where*).
    """
    K = np.asarray(_field(msg, "k"), dtype=np.float64).reshape(-1)
    dist = np.asarray(_field(msg, "d"), dtype=np.float64).reshape(-1)
    model = str(msg.distortion_model).strip().lower()
    if K.size != 9 or not np.all(np.isfinite(K)) or K[0] <= 0 or K[4] <= 0:
        raise CalibrationError(where, "a calibrated CameraInfo (K with positive focal lengths)", str(K.tolist()))
    if abs(K[1]) > 1e-6 * K[0] or not np.allclose(K[6:], [0.0, 0.0, 1.0]) or K[3] != 0.0:
        raise CalibrationError(where, "a camera matrix [fx 0 cx; 0 fy cy; 0 0 1] without skew", str(K.tolist()))
    if dist.size and np.any(dist != 0) and model not in DISTORTION_MODELS:
        raise CalibrationError(where, f"distortion_model {' or '.join(DISTORTION_MODELS)} (OpenCV's pinhole model)",
                               repr(str(msg.distortion_model)))
    try:
        return CameraIntrinsics(int(msg.width), int(msg.height), float(K[0]), float(K[4]), float(K[2]),
                                float(K[5]), tuple(dist.tolist()))
    except InputError as exc:
        raise CalibrationError(where, exc.expected, exc.got) from None


def choose_camera_info_topic(path: Path, topics: dict[str, TopicInfo], image_topic: str, wanted: str | None
                             ) -> TopicInfo | None:
    """The CameraInfo topic beside *image_topic* (module docs), or ``None`` when the bag has none.

    Raises:
        InputError: *wanted* missing or not a CameraInfo; several CameraInfo topics, none beside the image topic.
    """
    infos = topics_of_type(topics, (CAMERA_INFO_TYPE,))
    if wanted is not None:
        if wanted not in topics or topics[wanted].msgtype != CAMERA_INFO_TYPE:
            raise InputError(path, f"a {CAMERA_INFO_TYPE} topic {wanted}", f"its CameraInfo topics: "
                             f"{describe_topics(infos)}")
        return topics[wanted]
    names = {t.name: t for t in infos}
    ns = image_topic.rstrip("/")
    while "/" in ns:
        ns = ns.rsplit("/", 1)[0]
        if f"{ns}/camera_info" in names:
            return names[f"{ns}/camera_info"]
    if len(infos) > 1:
        raise InputError(path, f"one CameraInfo topic beside {image_topic} (<namespace>/camera_info)",
                         f"several elsewhere: {describe_topics(infos)}; pass --camera")
    return infos[0] if infos else None


def _transform(tf: Any) -> Transform3D:
    from scipy.spatial.transform import Rotation

    q, t = tf.rotation, tf.translation
    R = Rotation.from_quat([q.x, q.y, q.z, q.w]).as_matrix()
    # axis-aligned mountings (the usual case) come out of the quaternion with 1e-16 residues: exact 0 and ±1,
    # as a calibration file writes them, so the same camera gives the same numbers whichever way it came
    snapped = np.round(R)
    R = np.where(np.abs(R - snapped) < 1e-12, snapped, R)
    return Transform3D(R, np.array([t.x, t.y, t.z], dtype=np.float64))


def static_transforms(reader: Any) -> dict[tuple[str, str], Transform3D]:
    """Every ``/tf_static`` transform of an open bag: ``(parent, child)`` → ``T_parent_child`` (the last wins)."""
    edges: dict[tuple[str, str], Transform3D] = {}
    conns = [c for c in reader.connections if c.msgtype == TF_TYPE and c.topic.rstrip("/").endswith("tf_static")]
    if not conns:  # (no connections would read every message)
        return edges
    for con, _, raw in reader.messages(conns):
        for ts in reader.deserialize(raw, con.msgtype).transforms:
            edges[(ts.header.frame_id.lstrip("/"), ts.child_frame_id.lstrip("/"))] = _transform(ts.transform)
    return edges


def chain(edges: dict[tuple[str, str], Transform3D], source: str, target: str) -> Transform3D | None:
    """``T_source_target`` through the transform tree *edges* (walked both ways), or ``None`` without a path."""
    links: dict[str, list[tuple[str, Transform3D]]] = {}
    for (parent, child), T in edges.items():
        links.setdefault(parent, []).append((child, T))
        links.setdefault(child, []).append((parent, T.inverse()))
    best: dict[str, Transform3D] = {source: Transform3D.identity()}
    todo = deque([source])
    while todo:
        frame = todo.popleft()
        if frame == target:
            return best[frame]
        for nxt, T in links.get(frame, []):
            if nxt not in best:
                best[nxt] = best[frame] @ T
                todo.append(nxt)
    return None


def bag_camera(path: str | Path, topics: BagTopics | None = None, *, min_depression_deg: float | None = None
               ) -> BagCamera | None:
    """The camera a bag describes (module docs), or ``None`` when it has no CameraInfo.

    Args:
        path: The bag.
        topics: The run's topics (the image topic decides which CameraInfo sits beside it).
        min_depression_deg: Passed to :class:`Camera` (navigation's forward cameras pass a lower one).

    Raises:
        InputError: An unreadable bag, an ambiguous CameraInfo topic, an invalid CameraInfo or ``T_robot_camera``
            (a camera below the ground or not looking at it: one line naming the bag and the topic).
    """
    p = Path(path)
    topics = topics or BagTopics()
    with open_bag(p) as reader, bag_errors(p, "a bag with a readable CameraInfo and /tf_static"):
        listed = bag_topics(reader)
        image = choose_image_topic(p, listed, topics.image, exclude=(topics.depth or "",))
        info = choose_camera_info_topic(p, listed, image.name, topics.camera_info)
        if info is None:
            return None
        con = next(c for c in reader.connections if c.topic == info.name)
        first = next(iter(reader.messages([con])), None)
        if first is None:
            return None
        msg = reader.deserialize(first[2], con.msgtype)
        where = f"{p}:{info.name}"
        intr = intrinsics_from_camera_info(msg, where)
        frame_id = str(msg.header.frame_id).lstrip("/")
        edges = static_transforms(reader)
    for robot in ROBOT_FRAMES:
        T = chain(edges, robot, frame_id) if frame_id else None
        if T is None:
            continue
        if "optical" not in frame_id:
            log.warning("%s: CameraInfo frame %r is taken as the camera's optical frame (x right, y down, z ahead), "
                        "as sensor_msgs defines it", where, frame_id)
        kw = {} if min_depression_deg is None else {"min_depression_deg": min_depression_deg}
        try:
            cam = Camera(intr, T, **kw)
        except InputError as exc:
            raise CalibrationError(f"{where} + /tf_static {robot} → {frame_id}", f"T_robot_camera: {exc.expected}",
                                   exc.got) from None
        return BagCamera(intr, cam, info.name, frame_id, robot)
    to = frame_id or "its (empty) frame_id"
    body = [b for b in BODY_FRAMES if frame_id and chain(edges, b, frame_id) is not None]
    note = (f"/tf_static has no chain from {' or '.join(ROBOT_FRAMES)} to {to}"
            + (f" (only from {body[0]}, whose height above the ground REP-105 leaves open: add the "
               f"{ROBOT_FRAMES[0]} → {body[0]} transform, or pass --camera)" if body else ""))
    return BagCamera(intr, None, info.name, frame_id, None, note)


__all__ = ["BODY_FRAMES", "DISTORTION_MODELS", "ROBOT_FRAMES", "BagCamera", "bag_camera", "chain",
           "choose_camera_info_topic", "intrinsics_from_camera_info", "static_transforms"]
