"""The message types rowsight writes: ROS 2 Humble's own, plus ``vision_msgs`` and ``foxglove_msgs``.

ROS 2 Humble's typestore (:mod:`rosbags.typesys`) has ``sensor_msgs``, ``nav_msgs``, ``visualization_msgs``
and ``std_msgs``; the two packages that are not part of ROS's core are registered here from their ``.msg``
text: ``vision_msgs`` as released for Humble (4.x: ``Detection2D.id``, its own ``Pose2D`` with a ``Point2D``
position) and ``foxglove_msgs`` (the image annotations Foxglove draws over an image). Field names and order
are those of the public message definitions, so ROS tools and Foxglove decode what rowsight writes (the
definitions also travel inside every bag).
"""

from __future__ import annotations

from functools import cache
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from rosbags.typesys.store import Typestore

#: ``vision_msgs`` (ROS 2 Humble, 4.x): type name → message definition.
VISION_MSGS: dict[str, str] = {
    "vision_msgs/msg/Point2D": "float64 x\nfloat64 y\n",
    "vision_msgs/msg/Pose2D": "vision_msgs/Point2D position\nfloat64 theta\n",
    "vision_msgs/msg/BoundingBox2D": "vision_msgs/Pose2D center\nfloat64 size_x\nfloat64 size_y\n",
    "vision_msgs/msg/ObjectHypothesis": "string class_id\nfloat64 score\n",
    "vision_msgs/msg/ObjectHypothesisWithPose": (
        "vision_msgs/ObjectHypothesis hypothesis\ngeometry_msgs/PoseWithCovariance pose\n"),
    "vision_msgs/msg/Detection2D": (
        "std_msgs/Header header\nvision_msgs/ObjectHypothesisWithPose[] results\n"
        "vision_msgs/BoundingBox2D bbox\nstring id\n"),
    "vision_msgs/msg/Detection2DArray": "std_msgs/Header header\nvision_msgs/Detection2D[] detections\n",
}

#: ``foxglove_msgs`` image annotations: type name → message definition.
FOXGLOVE_MSGS: dict[str, str] = {
    "foxglove_msgs/msg/Point2": "float64 x\nfloat64 y\n",
    "foxglove_msgs/msg/Color": "float64 r\nfloat64 g\nfloat64 b\nfloat64 a\n",
    "foxglove_msgs/msg/CircleAnnotation": (
        "builtin_interfaces/Time timestamp\nfoxglove_msgs/Point2 position\nfloat64 diameter\nfloat64 thickness\n"
        "foxglove_msgs/Color fill_color\nfoxglove_msgs/Color outline_color\n"),
    "foxglove_msgs/msg/PointsAnnotation": (
        "builtin_interfaces/Time timestamp\nuint8 UNKNOWN=0\nuint8 POINTS=1\nuint8 LINE_LOOP=2\n"
        "uint8 LINE_STRIP=3\nuint8 LINE_LIST=4\nuint8 type\nfoxglove_msgs/Point2[] points\n"
        "foxglove_msgs/Color outline_color\nfoxglove_msgs/Color[] outline_colors\nfoxglove_msgs/Color fill_color\n"
        "float64 thickness\n"),
    "foxglove_msgs/msg/TextAnnotation": (
        "builtin_interfaces/Time timestamp\nfoxglove_msgs/Point2 position\nstring text\nfloat64 font_size\n"
        "foxglove_msgs/Color text_color\nfoxglove_msgs/Color background_color\n"),
    "foxglove_msgs/msg/ImageAnnotations": (
        "foxglove_msgs/CircleAnnotation[] circles\nfoxglove_msgs/PointsAnnotation[] points\n"
        "foxglove_msgs/TextAnnotation[] texts\n"),
}


@cache
def typestore() -> Typestore:
    """ROS 2 Humble's typestore with :data:`VISION_MSGS` and :data:`FOXGLOVE_MSGS` registered (one per process).

    Returns:
        The typestore: ``typestore().types["vision_msgs/msg/Detection2DArray"]`` is the message class,
        ``serialize_cdr``/``deserialize_cdr`` convert messages and CDR bytes.
    """
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    types = {}
    for defs in (VISION_MSGS, FOXGLOVE_MSGS):
        for name, text in defs.items():
            types.update(get_types_from_msg(text, name))
    store.register(types)
    return store


def msgdef(msgtype: str) -> str:
    """The ``ros2msg`` text of *msgtype* with its dependencies (the schema a bag or a live channel carries)."""
    text, _ = typestore().generate_msgdef(msgtype, ros_version=2)
    return text
