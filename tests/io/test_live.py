"""The live Foxglove server: a WebSocket client on localhost sees every advertised channel and receives the CDR
bytes of a published message (Foxglove WebSocket protocol: JSON control messages, binary message data)."""

import json
import struct

import numpy as np
import pytest

from sarbot.core.messages import LaserScan
from sarbot.io import rosmsg
from sarbot.io.bag import TOPICS
from sarbot.io.live import LiveServer

ws_client = pytest.importorskip("websockets.sync.client")


@pytest.mark.parametrize(
    "offered",
    [["foxglove.sdk.v1", "foxglove.websocket.v1"], ["foxglove.websocket.v1"], ["foxglove.sdk.v1"]],
    ids=["both", "websocket.v1 only (Lichtblick)", "sdk.v1 only"],
)
def test_client_sees_channels_and_messages(offered: list[str]) -> None:
    live = LiveServer(port=0)
    try:
        assert live.port > 0
        with ws_client.connect(f"ws://127.0.0.1:{live.port}", subprotocols=offered, open_timeout=10) as ws:
            assert ws.subprotocol in offered
            channels: dict[str, dict[str, object]] = {}
            while set(channels) != set(TOPICS):
                msg = json.loads(ws.recv(timeout=10))
                if msg.get("op") == "advertise":
                    channels |= {c["topic"]: c for c in msg["channels"]}
            assert channels["/scan"]["schemaName"] == "sensor_msgs/msg/LaserScan"
            assert channels["/scan"]["encoding"] == "cdr"
            assert channels["/map"]["schemaEncoding"] == "ros2msg"
            ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": 7, "channelId": channels["/scan"]["id"]}]}))
            scan = LaserScan(12.5, 0.0, 0.1, 0.12, 3.5, np.linspace(0.5, 3.0, 36))
            msg = rosmsg.laserscan_msg(scan)
            expected = bytes(rosmsg.TYPESTORE.serialize_cdr(msg, TOPICS["/scan"]))
            got = None
            for _ in range(50):  # the subscription reaches the server asynchronously: publish until one arrives
                live.emit("/scan", 12.5, msg)
                try:
                    frame = ws.recv(timeout=0.2)
                except TimeoutError:
                    continue
                if isinstance(frame, bytes) and frame[0] == 1:
                    got = frame
                    break
            assert got is not None
            sub_id, t_ns = struct.unpack_from("<IQ", got, 1)
            assert sub_id == 7
            assert t_ns == 12_500_000_000
            assert got[13:] == expected
    finally:
        live.close()
