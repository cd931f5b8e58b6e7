"""Command-line options shared by every command that reads a SOURCE: the topics of a ROS bag.

Each command puts ``topic: TopicOption = None, depth_topic: DepthTopicOption = None, odometry_topic:
OdometryTopicOption = None`` right after its ``source`` argument and hands :func:`bag_topics` of them to its
application. Nothing here imports ``rosbags`` (``--help`` stays fast).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Annotated

import typer

if TYPE_CHECKING:
    from rowsight.io.bags.source import BagTopics

#: Help of a SOURCE argument's bag forms (appended to each command's own SOURCE help).
BAG_SOURCE_HELP = "or a ROS bag (a ROS 2 folder with metadata.yaml, a .mcap, .db3 or ROS 1 .bag file; --topic)"

TopicOption = Annotated[str | None, typer.Option(
    "--topic", help="A bag's image topic (sensor_msgs/msg/Image or CompressedImage); default: its only one.")]
DepthTopicOption = Annotated[str | None, typer.Option(
    "--depth-topic", help="A bag's depth image topic (16UC1 mm or 32FC1 m), aligned with each frame by time.")]
OdometryTopicOption = Annotated[str | None, typer.Option(
    "--odometry-topic", help="A bag's nav_msgs/msg/Odometry topic: the odometry at each image's time.")]


def bag_topics(topic: str | None, depth_topic: str | None, odometry_topic: str | None) -> BagTopics | None:
    """The bag topics named on the command line, or ``None`` when none is."""
    if topic is None and depth_topic is None and odometry_topic is None:
        return None
    from rowsight.io.bags.source import BagTopics

    return BagTopics(image=topic, depth=depth_topic, odometry=odometry_topic)


__all__ = ["BAG_SOURCE_HELP", "DepthTopicOption", "OdometryTopicOption", "TopicOption", "bag_topics"]
