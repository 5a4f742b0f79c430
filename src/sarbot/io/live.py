"""Live view (``sarbot run --live``): a Foxglove WebSocket server (``foxglove-sdk``) publishing the mission's ROS 2
messages as they happen, bound to 127.0.0.1 by default.

Each topic is a channel with ``cdr`` message encoding and its ``ros2msg`` schema (the same bytes a bag holds), so
Foxglove decodes the standard types (map, scan, TF, plan, camera, hazard markers) without any sarbot code. Open
Foxglove, "Open connection", ``ws://127.0.0.1:8765``.
"""

from __future__ import annotations

from typing import Any

from sarbot.io.bag import TOPICS
from sarbot.io.rosmsg import TYPESTORE, stamp_ns


class LiveServer:
    def __init__(self, host: str = "127.0.0.1", port: int = 8765, topics: dict[str, str] | None = None) -> None:
        import foxglove

        self._ctx = foxglove.Context()
        self._channels: dict[str, Any] = {}
        self._types = dict(topics or TOPICS)
        for topic, msgtype in self._types.items():
            msgdef, _ = TYPESTORE.generate_msgdef(msgtype, ros_version=2)
            schema = foxglove.Schema(name=msgtype, encoding="ros2msg", data=msgdef.encode())
            self._channels[topic] = foxglove.Channel(topic, schema=schema, message_encoding="cdr", context=self._ctx)
        self.server = foxglove.start_server(name="sarbot", host=host, port=port, context=self._ctx)
        self.port = int(self.server.port)

    def emit(self, topic: str, t_s: float, msg: Any) -> None:
        cdr = TYPESTORE.serialize_cdr(msg, self._types[topic])
        self._channels[topic].log(bytes(cdr), log_time=stamp_ns(t_s))

    def close(self, complete: bool = True) -> None:
        self.server.stop()
