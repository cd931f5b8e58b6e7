"""rowsight as a ROS 2 node (rclpy, ROS 2 Humble or newer; imported only when the node runs).

::

    python -m rowsight.ros.node --image-topic /camera/image_raw --camera calib.yaml --config my.yaml

It subscribes to the image topic (raw ``sensor_msgs/msg/Image``, or ``CompressedImage`` for a topic ending in
``/compressed``) and the camera's ``camera_info``, runs the detector and tracker ``rowsight track`` would run with
the same options and config file, and publishes ``/rowsight/detections`` and ``/rowsight/tracks``
(``vision_msgs/msg/Detection2DArray``), ``/rowsight/annotations`` (``foxglove_msgs/msg/ImageAnnotations``),
``/rowsight/field_map`` (``visualization_msgs/msg/MarkerArray``), ``/rowsight/odometry`` and, with
``--publish-image``, ``/rowsight/image``. The frame logic is :class:`rowsight.ros.pipeline.FramePipeline`: messages
travel as CDR bytes (rclpy's raw subscriptions and serialized publishing), so the node holds no conversion code.
An output type the ROS installation lacks (``vision_msgs``, ``foxglove_msgs``) is left out with a warning.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from rowsight.core.errors import RowsightError

RCLPY_MISSING = "rclpy not found: source your ROS 2 setup (rowsight's node needs ROS 2 Humble or newer)"


class RosMissingError(RowsightError):
    """rclpy (ROS 2) is not importable."""


def require_rclpy() -> Any:
    """The ``rclpy`` module.

    Raises:
        RosMissingError: :data:`RCLPY_MISSING`.
    """
    try:
        import rclpy
    except ImportError:
        raise RosMissingError(RCLPY_MISSING) from None
    return rclpy


def parse_args(argv: list[str] | None = None) -> Any:
    """The node's command line (``rowsight track``'s detector and tracker options, plus topics)."""
    from rowsight.ros.pipeline import NodeSettings

    d = NodeSettings()
    p = argparse.ArgumentParser(prog="python -m rowsight.ros.node", description=__doc__.split("\n\n")[0])
    p.add_argument("--image-topic", default=d.image_topic, help="Image topic (…/compressed: CompressedImage).")
    p.add_argument("--camera-info-topic", default=None, help="CameraInfo topic (default: camera_info beside "
                                                             "the image topic).")
    p.add_argument("--detector", default=d.detector, help="crops, vegetation or onnx (as rowsight track).")
    p.add_argument("--tracker", default=d.tracker, help="fieldmap, lettucetrack, sort, or none (detect only).")
    p.add_argument("--config", type=Path, default=None, help="YAML in the layout of configs/default.yaml.")
    p.add_argument("--camera", type=Path, default=None, help="Calibration YAML with T_robot_camera.")
    p.add_argument("--publish-image", action="store_true", help="Republish the frames on /rowsight/image.")
    p.add_argument("--namespace", default=d.namespace, help="Prefix of the output topics.")
    a = p.parse_args(argv)
    return NodeSettings(a.image_topic, a.camera_info_topic, a.detector, a.tracker, a.config, a.camera,
                        a.publish_image, a.namespace)


def _message_class(msgtype: str) -> Any | None:
    from rosidl_runtime_py.utilities import get_message

    try:
        return get_message(msgtype)
    except (AttributeError, ModuleNotFoundError, ValueError):
        return None


def make_node(rclpy: Any, settings: Any) -> Any:
    """The rclpy node running a :class:`~rowsight.ros.pipeline.FramePipeline` built from *settings*."""
    from rclpy.node import Node
    from rclpy.qos import qos_profile_sensor_data

    from rowsight.ros.pipeline import FramePipeline

    pipeline = FramePipeline(settings)

    class RowsightNode(Node):  # type: ignore[misc]
        def __init__(self) -> None:
            super().__init__("rowsight")
            self.pipeline = pipeline
            self.pubs: dict[str, Any] = {}
            for kind in settings.kinds():
                topic, msgtype = settings.topic(kind)
                cls = _message_class(msgtype)
                if cls is None:
                    self.get_logger().warning(f"{msgtype} is not installed: {topic} is not published")
                    continue
                self.pubs[topic] = self.create_publisher(cls, topic, 10)
            image_cls, info_cls = _message_class(settings.image_type), _message_class("sensor_msgs/msg/CameraInfo")
            self.create_subscription(image_cls, settings.image_topic, self.on_image, qos_profile_sensor_data,
                                     raw=True)
            self.create_subscription(info_cls, settings.info_topic, self.on_info, 1, raw=True)
            self.info_checked = False

        def on_info(self, cdr: bytes) -> None:
            if self.info_checked:
                return
            self.info_checked = True
            try:
                note = self.pipeline.on_camera_info(cdr)
            except RowsightError as exc:
                note = str(exc)
            if note:
                self.get_logger().warning(" ".join(note.split()))

        def on_image(self, cdr: bytes) -> None:
            try:
                out = self.pipeline.on_image(cdr)
            except RowsightError as exc:
                self.get_logger().error(" ".join(str(exc).split()))
                return
            for topic, data in out.items():
                if topic in self.pubs:
                    self.pubs[topic].publish(data)

    return RowsightNode()


def main(argv: list[str] | None = None) -> int:
    """Run the node until interrupted; a user error (no rclpy, a bad option or file) → one line, exit 2."""
    try:
        settings = parse_args(argv)
        rclpy = require_rclpy()
        rclpy.init(args=None)
        node = make_node(rclpy, settings)
    except RowsightError as exc:
        sys.stderr.write(f"error: {' '.join(str(exc).split())}\n")
        return 2
    try:
        rclpy.spin(node)
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
