"""ROS 2 bags (rosbag2 folders, MCAP storage) written and read with the ``rosbags`` library.

:class:`BagWriter` writes CDR-serialised ROS 2 messages on the standard topics (:data:`TOPICS`) into a rosbag2
folder with ``metadata.yaml``; it writes into a hidden ``.<name>.partial`` folder and moves the bag on close, so
an interrupted run never leaves a half bag under the requested name. :func:`read_messages`
iterates a bag (ours or anyone's) as (topic, time_s, message) in log-time order.
"""

from __future__ import annotations

import shutil
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

from rosbags.rosbag2 import Reader, StoragePlugin, Writer

from sarbot.io.rosmsg import TYPESTORE, stamp_ns

TOPICS: dict[str, str] = {
    "/scan": "sensor_msgs/msg/LaserScan",
    "/odom": "nav_msgs/msg/Odometry",
    "/tf": "tf2_msgs/msg/TFMessage",
    "/tf_static": "tf2_msgs/msg/TFMessage",
    "/map": "nav_msgs/msg/OccupancyGrid",
    "/plan": "nav_msgs/msg/Path",
    "/cmd_vel": "geometry_msgs/msg/Twist",
    "/camera/image_raw/compressed": "sensor_msgs/msg/CompressedImage",
    "/camera/camera_info": "sensor_msgs/msg/CameraInfo",
    "/hazards": "visualization_msgs/msg/MarkerArray",
    "/ground_truth/odom": "nav_msgs/msg/Odometry",  # simulator truth, for evaluation only
}


SHARED_TOPICS = ("/tf", "/tf_static")  # a team's robots share these (their frames carry the robot's namespace)


def team_topics(robots: int) -> dict[str, str]:
    """The topics of a team's recording: each robot's under ``/robot_K``, the tf topics and the team's /map."""
    out = {t: ty for t, ty in TOPICS.items() if t in SHARED_TOPICS or t == "/map"}
    for k in range(robots):
        out |= {f"/robot_{k}{t}": ty for t, ty in TOPICS.items() if t not in SHARED_TOPICS}
    return out


class BagError(ValueError):
    """A bag that cannot be read or written; the message names the path (and the missing topics)."""


class BagWriter:
    """A rosbag2 (MCAP) being written. Use as a context manager or call :meth:`close`."""

    def __init__(self, path: str | Path, topics: dict[str, str] | None = None) -> None:
        self.path = Path(path)
        if self.path.exists():
            raise BagError(f"{self.path}: already exists; choose another bag path")
        # rosbags names the storage file after the folder: write <parent>/.<name>.partial/<name>, move it on close
        self._tmpdir = self.path.parent / f".{self.path.name}.partial"
        if self._tmpdir.exists():
            shutil.rmtree(self._tmpdir)
        self._tmpdir.mkdir(parents=True)
        self._partial = self._tmpdir / self.path.name
        self._writer = Writer(self._partial, version=9, storage_plugin=StoragePlugin.MCAP)
        self._writer.open()
        self._conns = {
            t: self._writer.add_connection(t, ty, typestore=TYPESTORE) for t, ty in (topics or TOPICS).items()
        }
        self.counts = dict.fromkeys(self._conns, 0)
        self._closed = False

    def write(self, topic: str, t_s: float, msg: Any) -> None:
        conn = self._conns[topic]
        self._writer.write(conn, stamp_ns(t_s), TYPESTORE.serialize_cdr(msg, conn.msgtype))
        self.counts[topic] += 1

    def write_raw(self, topic: str, t_s: float, cdr: bytes) -> None:
        self._writer.write(self._conns[topic], stamp_ns(t_s), cdr)
        self.counts[topic] += 1

    def close(self, complete: bool = True) -> Path:
        """Finish the bag and return where it lies: ``path``, or ``<path>.partial`` when the recording did not
        complete (the mission that wrote it crashed), so that a crashed recording is never taken for a whole one."""
        dest = self.path if complete else self.path.with_name(self.path.name + ".partial")
        if self._closed:
            return dest
        self._closed = True
        self._writer.close()
        if dest.exists():
            shutil.rmtree(dest)
        self._partial.replace(dest)
        self._tmpdir.rmdir()
        return dest

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _open(path: str | Path) -> Reader:
    p = Path(path)
    if not p.exists():
        raise BagError(f"{p}: no such bag")
    try:
        reader = Reader(p)
        reader.open()
    except Exception as exc:  # rosbags raises its own errors for unreadable folders/files
        raise BagError(f"{p}: not a readable rosbag2 bag: {exc}") from exc
    return reader


def read_messages(path: str | Path, topics: Iterable[str] | None = None) -> Iterator[tuple[str, float, Any]]:
    """(topic, log time s, deserialised message) of the wanted topics, in log-time order."""
    reader = _open(path)
    try:
        want = set(topics) if topics is not None else None
        conns = [c for c in reader.connections if want is None or c.topic in want]
        for conn, t_ns, raw in reader.messages(connections=conns):
            try:
                msg = TYPESTORE.deserialize_cdr(raw, conn.msgtype)
            except Exception as exc:  # rosbags raises several types (SerdeError, struct.error, Overflow...)
                raise BagError(
                    f"{path}: {conn.topic} message at {t_ns * 1e-9:.3f} s cannot be decoded as {conn.msgtype}: "
                    f"{type(exc).__name__}: {exc}"
                ) from None
            yield conn.topic, t_ns * 1e-9, msg
    finally:
        reader.close()


def bag_topics(path: str | Path) -> dict[str, tuple[str, int]]:
    """topic -> (message type, message count)."""
    reader = _open(path)
    try:
        return {t: (info.msgtype or "", info.msgcount) for t, info in reader.topics.items()}
    finally:
        reader.close()
