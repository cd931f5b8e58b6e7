"""A bag's ``nav_msgs/msg/Odometry`` topic as an :class:`~rowsight.io.odometry.OdometryTrack` by frame.

Each message gives the robot's pose in its odometry frame (``pose.pose``: position x, y in metres and the
orientation quaternion, whose yaw about z is taken) and its forward speed (``twist.twist.linear.x``, m/s, in the
robot frame as ``nav_msgs`` defines it). The pose at each image's time is interpolated linearly between the two
messages around it (the yaw unwrapped first); an image before the first or after the last message gets no
odometry (no extrapolation). Times are the messages' header stamps, or their log times when any stamp is 0 —
the same rule as the images' (:mod:`rowsight.io.bags.source`). The track is checked like an odometry CSV
(:func:`rowsight.io.odometry.check_odometry`: time order, plausible speeds and turn rates).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from rowsight.core.errors import InputError
from rowsight.io.bags.reader import ODOMETRY_TYPE, bag_errors, open_bag, stamp_ns
from rowsight.io.odometry import OdometryTrack, check_odometry


def yaw_from_quaternion(x: float, y: float, z: float, w: float) -> float:
    """The rotation about z (radians, in ``(-π, π]``) of a unit quaternion ``(x, y, z, w)`` (ZYX Euler yaw)."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def read_odometry_messages(path: Path, topic: str) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """``(N,)`` int64 times (ns) and ``(N, 4)`` rows ``x_m, y_m, yaw_rad, speed_mps`` of every message on *topic*,
    by time.

    Raises:
        InputError: The bag cannot be read, or *topic* holds no ``nav_msgs/msg/Odometry``.
    """
    rows: list[tuple[float, float, float, float]] = []
    stamps: list[int] = []
    logs: list[int] = []
    with open_bag(path) as reader, bag_errors(path, f"a bag readable to its end (odometry {topic})"):
        conns = [c for c in reader.connections if c.topic == topic]
        if not conns or any(c.msgtype != ODOMETRY_TYPE for c in conns):
            raise InputError(path, f"{ODOMETRY_TYPE} messages on {topic}", "none")
        for con, t, raw in reader.messages(conns):
            msg = reader.deserialize(raw, con.msgtype)
            pose, q = msg.pose.pose, msg.pose.pose.orientation
            stamps.append(stamp_ns(msg))
            logs.append(int(t))
            rows.append((float(pose.position.x), float(pose.position.y),
                         yaw_from_quaternion(q.x, q.y, q.z, q.w), float(msg.twist.twist.linear.x)))
    if not rows:
        raise InputError(path, f"at least one {ODOMETRY_TYPE} message on {topic}", "none")
    t_ns = np.asarray(stamps if all(s > 0 for s in stamps) else logs, dtype=np.int64)
    order = np.argsort(t_ns, kind="stable")
    return t_ns[order], np.asarray(rows, dtype=np.float64)[order]


def bag_odometry(path: Path, topic: str, image_time_ns: NDArray[np.int64]) -> OdometryTrack:
    """The odometry on *topic* at each image's time, by frame (frame ``k`` is the image at index ``k − 1``).

    Args:
        path: The bag.
        topic: Its ``nav_msgs/msg/Odometry`` topic.
        image_time_ns: ``(N,)`` int64 absolute time of each image (``BagSource.time_ns``), nanoseconds.

    Returns:
        The track: frames whose time lies within the odometry's span, ``t_s`` relative to the first image
        (as ``Frame.t_s``).

    Raises:
        InputError: An unreadable bag, no odometry messages, or odometry that fails
            :func:`~rowsight.io.odometry.check_odometry` (named as ``BAG:TOPIC``).
    """
    odo_ns, a = read_odometry_messages(path, topic)
    origin = int(odo_ns[0])  # times as seconds since the first message: float64 keeps nanoseconds there
    t = (image_time_ns.astype(np.int64) - origin) / 1e9
    t_odo = (odo_ns - origin) / 1e9
    inside = (t >= t_odo[0]) & (t <= t_odo[-1])
    frames = np.flatnonzero(inside) + 1
    ti = t[inside]
    x = np.interp(ti, t_odo, a[:, 0])
    y = np.interp(ti, t_odo, a[:, 1])
    yaw = np.interp(ti, t_odo, np.unwrap(a[:, 2]))
    yaw = (yaw + math.pi) % (2 * math.pi) - math.pi
    speed = np.interp(ti, t_odo, a[:, 3])
    t0 = int(image_time_ns[0]) if len(image_time_ns) else 0
    t_s = (image_time_ns[inside].astype(np.int64) - t0) / 1e9
    track = OdometryTrack(frames.astype(np.int64), t_s, x, y, yaw, speed)
    check_odometry(track, f"{path}:{topic}")
    return track


__all__ = ["bag_odometry", "read_odometry_messages", "yaw_from_quaternion"]
