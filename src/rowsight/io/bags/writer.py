"""``BagWriter``: results written as a new ROS 2 bag (one MCAP file, or a rosbag2 folder with sqlite3 storage).

Messages are CDR-serialised with :func:`rowsight.io.bags.types.typestore` and written by ``rosbags``; every
topic carries its ``ros2msg`` definition, so ROS 2, ``rosbags`` and Foxglove decode the bag without rowsight.

A bag closed without messages (a run that failed before its first frame) is removed. What a crash leaves (an
exception inside the ``with`` block closes the bag properly; only SIGKILL or power loss count here):

- ``PATH.mcap``: the file is written as ``PATH.mcap.partial/PATH.mcap.partial.mcap`` and moved to ``PATH.mcap``
  when the writer closes. The MCAP storage writes a chunk every 1 MiB, so a crash leaves that file with every
  complete chunk but without its summary: ``mcap recover`` (the MCAP CLI) rebuilds a readable file from it. The
  leftover ``.partial`` folder makes the next run with the same path refuse, rather than overwrite it.
- a folder (sqlite3 storage): messages are committed every :data:`COMMIT_EVERY` writes; a crash leaves the
  committed ones in ``PATH/PATH.db3`` without ``metadata.yaml`` (``ros2 bag reindex`` writes it).
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path
from types import TracebackType
from typing import Any

from rowsight.core.errors import InputError
from rowsight.io.bags.types import typestore

#: sqlite3 storage: commit after this many messages (what a crash can lose at most).
COMMIT_EVERY = 256
#: rosbag2 metadata version written (the oldest that ``rosbags`` writes).
BAG_VERSION = 8


def bag_kind(path: str | Path) -> str:
    """``"mcap"`` for a ``*.mcap`` path, ``"sqlite3"`` for a path without a suffix (a bag folder).

    Raises:
        InputError: Any other suffix (``.bag``: rowsight writes ROS 2 bags only).
    """
    p = Path(path)
    if p.suffix.lower() == ".mcap":
        return "mcap"
    if not p.suffix:
        return "sqlite3"
    raise InputError(p, "a .mcap file or a folder path without a suffix (a ROS 2 bag with sqlite3 storage)",
                     f"the suffix {p.suffix!r}")


class BagWriter:
    """A new ROS 2 bag: register topics with :meth:`add_topic`, then :meth:`write` messages in time order.

    Use it as a context manager; leaving the block (also by an exception) closes the bag.

    Args:
        path: ``*.mcap`` (one MCAP file) or a folder path without a suffix (sqlite3 storage).

    Raises:
        InputError: A path with another suffix, or one that exists (rowsight never overwrites a bag), or the
            ``.partial`` folder a crashed run left.
    """

    def __init__(self, path: str | Path) -> None:
        from rosbags.rosbag2 import StoragePlugin, Writer

        self.path = Path(path)
        self.kind = bag_kind(self.path)
        if self.path.exists():
            raise InputError(self.path, "a new bag path", "it exists already (rowsight never overwrites a bag)")
        self._staging = self.path.with_name(self.path.name + ".partial") if self.kind == "mcap" else self.path
        if self._staging.exists():
            raise InputError(self.path, "a new bag path", f"{self._staging} exists (an interrupted run left it: "
                             "recover it with `mcap recover` or remove it)")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        plugin = StoragePlugin.MCAP if self.kind == "mcap" else StoragePlugin.SQLITE3
        self._writer = Writer(self._staging, version=BAG_VERSION, storage_plugin=plugin)
        self._writer.open()
        self._connections: dict[str, Any] = {}
        self._msgtypes: dict[str, str] = {}
        self.counts: dict[str, int] = {}
        self._uncommitted = 0
        self._closed = False

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    @property
    def topics(self) -> dict[str, str]:
        """Topic → message type name, in the order they were added."""
        return dict(self._msgtypes)

    def add_topic(self, topic: str, msgtype: str) -> None:
        """Register *topic* with the message type *msgtype* (e.g. ``"vision_msgs/msg/Detection2DArray"``).

        Raises:
            ValueError: The topic is registered already with another type, or the type is unknown.
        """
        if topic in self._msgtypes:
            if self._msgtypes[topic] != msgtype:
                raise ValueError(f"topic {topic} is {self._msgtypes[topic]}, not {msgtype}")
            return
        if msgtype not in typestore().types:
            raise ValueError(f"unknown message type {msgtype}")
        self._connections[topic] = self._writer.add_connection(topic, msgtype, typestore=typestore())
        self._msgtypes[topic] = msgtype
        self.counts[topic] = 0

    def write(self, topic: str, t_ns: int, msg: Any) -> None:
        """Write one message (a ``typestore()`` message object) on *topic* at log time *t_ns* (nanoseconds).

        Raises:
            KeyError: *topic* was not added.
            ValueError: A negative time.
        """
        if t_ns < 0:
            raise ValueError(f"bag times are nanoseconds >= 0, got {t_ns}")
        conn = self._connections[topic]
        self._writer.write(conn, int(t_ns), typestore().serialize_cdr(msg, self._msgtypes[topic]))
        self.counts[topic] += 1
        self._uncommitted += 1
        if self._uncommitted >= COMMIT_EVERY:
            self._commit()

    def _commit(self) -> None:
        """sqlite3 storage: make the messages so far durable (the MCAP storage writes its chunks itself)."""
        self._uncommitted = 0
        conn = getattr(self._writer.storage, "conn", None)
        if conn is not None:
            conn.commit()

    def close(self) -> None:
        """Finish the bag (summary, ``metadata.yaml``); a ``.mcap`` is moved to its path. A bag without messages
        (a run refused before its first frame) is removed, so that the same command can run again. Idempotent."""
        if self._closed:
            return
        self._closed = True
        self._writer.close()
        if not any(self.counts.values()):
            shutil.rmtree(self._staging)
            return
        if self.kind == "mcap":
            inner = self._staging / f"{self._staging.name}.mcap"
            os.replace(inner, self.path)
            shutil.rmtree(self._staging)
