"""ROS bags (ROS 2 sqlite3 and MCAP storage, ROS 1 ``.bag``) read and written with ``rosbags``, no ROS needed.

* :mod:`rowsight.io.bags.reader`: opening a bag (its errors as one line), its topics, decoding
  ``sensor_msgs`` images;
* :mod:`rowsight.io.bags.source`: :class:`~rowsight.io.bags.source.BagSource`, a bag's image topic as a
  :class:`~rowsight.io.sources.FrameSource` (``open_source`` opens bags through it), and
  :class:`~rowsight.io.bags.source.BagTopics`;
* :mod:`rowsight.io.bags.camera_info`: a bag's ``CameraInfo`` (and ``/tf_static``) as a
  :class:`~rowsight.core.camera.Camera`;
* :mod:`rowsight.io.bags.odometry`: a bag's ``nav_msgs/msg/Odometry`` as an
  :class:`~rowsight.io.odometry.OdometryTrack` by frame.

This module stays light (no ``rosbags`` import): :func:`is_bag` only looks at the path.
"""

from __future__ import annotations

from pathlib import Path

#: File name endings of bag files: ROS 2 MCAP and sqlite3 storage, ROS 1.
BAG_SUFFIXES: tuple[str, ...] = (".mcap", ".db3", ".bag")


def is_bag(path: str | Path) -> bool:
    """Whether *path* is a ROS bag: a folder with ``metadata.yaml`` (ROS 2), or a ``.mcap``, ``.db3`` or
    ``.bag`` file. Nothing is opened."""
    p = Path(path)
    if p.is_dir():
        return (p / "metadata.yaml").is_file()
    return p.is_file() and p.suffix.lower() in BAG_SUFFIXES


__all__ = ["BAG_SUFFIXES", "is_bag"]
