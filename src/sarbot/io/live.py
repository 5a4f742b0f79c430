"""Live view (``sarbot run --live``): a Foxglove WebSocket server (``foxglove-sdk``) publishing the mission's ROS 2
messages as they happen, bound to 127.0.0.1 by default.

Each topic is a channel with ``cdr`` message encoding and its ``ros2msg`` schema (the same bytes a bag holds), so
Foxglove decodes the standard types (map, scan, TF, plan, camera, hazard markers) without any sarbot code. Open
Foxglove, "Open connection", ``ws://127.0.0.1:8765``.

foxglove-sdk's server speaks the ``foxglove.sdk.v1`` subprotocol only; Lichtblick (the open Foxglove Studio) and
older Foxglove Studio builds offer only ``foxglove.websocket.v1``, which is the same protocol under its older
name (Foxglove's stated position). So the SDK's server listens on an internal loopback port, and a small relay
(:class:`_Relay`, ``websockets``) on the user's port accepts either name and passes every frame through unchanged.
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
        self.server = foxglove.start_server(name="sarbot", host="127.0.0.1", port=0, context=self._ctx)
        self._relay = _Relay(host, port, int(self.server.port))
        self.port = self._relay.port

    def emit(self, topic: str, t_s: float, msg: Any) -> None:
        cdr = TYPESTORE.serialize_cdr(msg, self._types[topic])
        self._channels[topic].log(bytes(cdr), log_time=stamp_ns(t_s))

    def close(self, complete: bool = True) -> None:
        self._relay.close()
        self.server.stop()


SUBPROTOCOLS = ("foxglove.sdk.v1", "foxglove.websocket.v1")  # the same protocol, its new and its old name


class _Relay:
    """A WebSocket relay on ``host:port`` (0: any free port) to the SDK's server on ``127.0.0.1:upstream``, in a
    thread of its own: a client offering either subprotocol name is accepted and talks to the SDK's server."""

    def __init__(self, host: str, port: int, upstream: int) -> None:
        import asyncio
        import threading

        self._loop = asyncio.new_event_loop()
        self._upstream = f"ws://127.0.0.1:{upstream}"
        ready = threading.Event()
        failure: list[BaseException] = []

        def run() -> None:
            asyncio.set_event_loop(self._loop)
            try:
                self._server = self._loop.run_until_complete(self._start(host, port))
            except BaseException as exc:  # the port taken, say: raised in the caller's thread
                failure.append(exc)
                ready.set()
                return
            ready.set()
            self._loop.run_forever()

        self._thread = threading.Thread(target=run, name="sarbot-live-relay", daemon=True)
        self._thread.start()
        ready.wait(10)
        if failure:
            raise OSError(f"live view: cannot listen on {host}:{port}: {failure[0]}")
        self.port = int(self._server.sockets[0].getsockname()[1])

    async def _start(self, host: str, port: int) -> Any:
        from websockets.asyncio.server import serve

        return await serve(self._handle, host, port, subprotocols=list(SUBPROTOCOLS), max_size=None)  # type: ignore[arg-type]

    async def _handle(self, client: Any) -> None:
        import asyncio

        from websockets.asyncio.client import connect
        from websockets.exceptions import ConnectionClosed

        async with connect(self._upstream, subprotocols=[SUBPROTOCOLS[0]], max_size=None) as upstream:  # type: ignore[list-item]

            async def pump(src: Any, dst: Any) -> None:
                try:
                    async for frame in src:
                        await dst.send(frame)
                except ConnectionClosed:
                    pass
                finally:
                    await dst.close()

            await asyncio.gather(pump(client, upstream), pump(upstream, client))

    def close(self) -> None:
        async def stop() -> None:
            self._server.close()
            await self._server.wait_closed()

        if self._loop.is_running():
            import asyncio

            asyncio.run_coroutine_threadsafe(stop(), self._loop).result(timeout=10)
            self._loop.call_soon_threadsafe(self._loop.stop)
        self._thread.join(timeout=10)
