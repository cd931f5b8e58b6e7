"""The ROS 2 node's frame logic, without ROS: CDR bytes of an image in, result messages out.

:class:`FramePipeline` is what :mod:`rowsight.ros.node` runs in its subscription callback. It decodes the image
message (``rosbags``' typestore, :func:`rowsight.io.bags.reader.decode_image`), runs the detector and tracker
that ``rowsight track`` builds from the same options (:func:`rowsight.apps.common.build_detector`,
:func:`~rowsight.apps.common.build_tracker`, the ``configs/default.yaml`` layout) and returns the messages of
:func:`rowsight.io.bags.results.result_messages` (``vision_msgs`` detections and tracks, Foxglove annotations,
the field map, odometry) as CDR bytes by topic, which rclpy publishes as they are. Nothing here imports rclpy.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rowsight.apps.common import build_detector, build_tracker, check_detector_name
from rowsight.apps.result_sinks import tracker_pose
from rowsight.core.camera import Camera
from rowsight.core.frame import Frame
from rowsight.detect.base import class_names
from rowsight.io.bags.camera_info import intrinsics_from_camera_info
from rowsight.io.bags.reader import CAMERA_INFO_TYPE, COMPRESSED_TYPE, IMAGE_TYPE, decode_image
from rowsight.io.bags.results import TOPICS, result_messages
from rowsight.io.bags.types import typestore
from rowsight.io.calibration import load_camera
from rowsight.io.overlay import FieldMap, FrameResults
from rowsight.track.base import check_tracker

log = logging.getLogger(__name__)

#: Result kinds the node publishes unless told otherwise (the image is republished only with ``publish_image``).
DEFAULT_KINDS = ("detections", "tracks", "annotations", "field_map", "odometry")


@dataclass(frozen=True)
class NodeSettings:
    """The node's options (the CLI's ``rowsight track`` options, plus topics).

    Attributes:
        image_topic: ``sensor_msgs/msg/Image`` topic, or a ``CompressedImage`` one when it ends in
            ``/compressed``.
        camera_info_topic: ``sensor_msgs/msg/CameraInfo`` topic (default: ``camera_info`` beside the image
            topic); its size is checked against the calibration's.
        detector: Detector name (``crops``, ``vegetation``, ``onnx``).
        tracker: Tracker name (``fieldmap``, ``lettucetrack``, ``sort``), or ``none`` to detect only.
        config: YAML in the layout of ``configs/default.yaml`` (detector and tracker keys).
        camera: Calibration YAML with ``T_robot_camera`` (without it, the tracker assumes the reference rig).
        publish_image: Republish each frame as a JPEG ``CompressedImage`` on ``/rowsight/image``.
        namespace: Prefix of the output topics (``/rowsight``).
    """

    image_topic: str = "/camera/image_raw"
    camera_info_topic: str | None = None
    detector: str = "crops"
    tracker: str = "fieldmap"
    config: Path | None = None
    camera: Path | None = None
    publish_image: bool = False
    namespace: str = "/rowsight"

    @property
    def image_type(self) -> str:
        return COMPRESSED_TYPE if self.image_topic.rstrip("/").endswith("/compressed") else IMAGE_TYPE

    @property
    def info_topic(self) -> str:
        if self.camera_info_topic:
            return self.camera_info_topic
        base = self.image_topic.rstrip("/")
        if base.endswith("/compressed"):
            base = base.rsplit("/", 1)[0]
        return base.rsplit("/", 1)[0] + "/camera_info" if "/" in base.strip("/") else "/camera_info"

    def kinds(self) -> tuple[str, ...]:
        kinds = (("image",) if self.publish_image else ()) + DEFAULT_KINDS
        return tuple(k for k in kinds if self.tracker != "none" or k in ("image", "detections", "annotations"))

    def topic(self, kind: str) -> tuple[str, str]:
        """``(topic, message type)`` of a result kind under :attr:`namespace`."""
        name, msgtype = TOPICS[kind]
        return self.namespace.rstrip("/") + "/" + name.rsplit("/", 1)[-1], msgtype


class FramePipeline:
    """Detect and track the frames of one camera stream, as the node's callbacks call it.

    Args:
        settings: The options; the detector (and the tracker, from the first frame on) are built from them.

    Raises:
        ConfigError: An unknown detector or tracker, or a bad config file (before any frame).
        InputError: A malformed calibration file.
    """

    def __init__(self, settings: NodeSettings) -> None:
        self.settings = settings
        check_detector_name(settings.detector)
        if settings.tracker != "none":
            check_tracker(settings.tracker, images=True)
        self.camera: Camera | None = load_camera(settings.camera) if settings.camera is not None else None
        self.detector = build_detector(settings.detector, self.camera, settings.config)
        self.class_names = class_names(self.detector)
        self.tracker: Any = None
        self.field_map = FieldMap()
        self.frames = 0
        self.skipped = 0
        self._t0_ns: int | None = None
        self._store = typestore()

    def on_camera_info(self, cdr: bytes) -> str | None:
        """A ``CameraInfo`` message (CDR): checked against the calibration; returns a warning or ``None``."""
        msg = self._store.deserialize_cdr(bytes(cdr), CAMERA_INFO_TYPE)
        intr = intrinsics_from_camera_info(msg, self.settings.info_topic)
        if self.camera is None:
            return (f"{self.settings.info_topic}: intrinsics {intr.width_px}x{intr.height_px} px received, but the "
                    "node needs T_robot_camera too: pass --camera calib.yaml (rowsight calibrate --ground writes it)")
        return self.camera.check_image_size(intr.width_px, intr.height_px, self.settings.info_topic)

    def on_image(self, cdr: bytes) -> dict[str, bytes]:
        """One image message (CDR bytes of :attr:`NodeSettings.image_type`) → output topic → CDR bytes.

        A message that does not decode is counted in :attr:`skipped`, logged and answered with nothing.
        """
        msgtype = self.settings.image_type
        try:
            msg = self._store.deserialize_cdr(bytes(cdr), msgtype)
        except Exception as exc:  # rosbags raises several types on bad bytes (struct, index, value errors)
            return self._skip(f"not a {msgtype} ({type(exc).__name__})")
        image = decode_image(msg, msgtype)
        if isinstance(image, str):
            return self._skip(image)
        stamp = msg.header.stamp
        return self.process(image, int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec))

    def _skip(self, reason: str) -> dict[str, bytes]:
        self.skipped += 1
        log.warning("%s: skipped a message: %s", self.settings.image_topic, reason)
        return {}

    def _ensure_tracker(self, image: NDArray[np.uint8]) -> None:
        if self.tracker is not None or self.settings.tracker == "none":
            return
        if self.camera is not None:
            note = self.camera.check_image_size(image.shape[1], image.shape[0], self.settings.image_topic)
            if note is not None:  # a resized view: scale the calibration, as the CLI's apps do
                log.warning("%s", note)
                self.camera = self.camera.scaled_to(image.shape[1], image.shape[0])
        self.tracker = build_tracker(self.settings.tracker, self.camera, self.settings.config)

    def process(self, image: NDArray[np.uint8], t_ns: int) -> dict[str, bytes]:
        """Detect (and track) one decoded ``(H, W, 3)`` BGR image stamped *t_ns*; output topic → CDR bytes."""
        self._ensure_tracker(image)
        if self._t0_ns is None:
            self._t0_ns = t_ns
        t_s = (t_ns - self._t0_ns) / 1e9
        frame = Frame(image, self.frames, t_s, name=f"{self.settings.image_topic}#{self.frames}")
        detections = self.detector.detect(frame)
        tracks = self.tracker.update(detections, image=image, t_s=t_s) if self.tracker is not None else None
        self.frames += 1
        shown = image if self.settings.publish_image else None
        res = FrameResults(self.frames, max(0, t_ns), shown, detections, self.class_names, tracks,
                           T_field_robot=tracker_pose(self.tracker) if self.tracker is not None else None)
        messages = result_messages(res, self.field_map)
        out: dict[str, bytes] = {}
        for kind in self.settings.kinds():
            if kind in messages:
                topic, msgtype = self.settings.topic(kind)
                out[topic] = bytes(self._store.serialize_cdr(messages[kind], msgtype))
        return out


__all__ = ["DEFAULT_KINDS", "FramePipeline", "NodeSettings"]
