"""Optional Foxglove bridge (``pip install platoonlab[foxglove]``): the live topics for Foxglove.

:class:`FoxgloveBridge` subscribes to every vehicle topic on the platoon's
:class:`~platoonlab.runtime.bus.Bus` (messages verified by their HMAC first) and republishes
the very CDR bytes on a foxglove-sdk WebSocket server, one channel per key expression, named
like the bag topic (``/platoon/<id>/vehicle/<i>/state``), message encoding ``cdr`` and schema
``ros2msg`` (the definition rosbags writes into our MCAP bags), so Foxglove decodes them
exactly as it decodes a recorded bag. The server binds ``127.0.0.1`` unless told otherwise.
"""

from __future__ import annotations

import threading
from typing import Any

from platoonlab.errors import ConfigError
from platoonlab.io import msgs
from platoonlab.runtime import keys
from platoonlab.runtime.bus import Bus, Received

DEFAULT_PORT = 8766  # next to the GCS page's 8765


def _sdk() -> Any:
    try:
        import foxglove
    except ImportError:
        raise ConfigError(
            "foxglove: the Foxglove bridge needs foxglove-sdk (pip install 'platoonlab[foxglove]')"
        ) from None
    return foxglove


def schema(name: str) -> Any:
    """The foxglove ``Schema`` of ``platoonlab_msgs/msg/<name>`` (``ros2msg``, with its
    dependencies appended as rosbag2 writes them)."""
    full = msgs.msgtype(name)
    text, _ = msgs.typestore().generate_msgdef(full, ros_version=2)
    return _sdk().Schema(name=full, encoding="ros2msg", data=text.encode())


class FoxgloveBridge:
    """Republish the platoon's topics on a Foxglove WebSocket server (``with`` block)."""

    def __init__(self, bus: Bus, platoon: str, host: str = "127.0.0.1", port: int = DEFAULT_PORT):
        self._sdk = _sdk()
        self.bus = bus
        self.platoon = platoon
        self.host = host
        self.port = port
        self._server: Any = None
        self._channels: dict[str, Any] = {}
        self._lock = threading.Lock()
        self.forwarded = 0

    def __enter__(self) -> FoxgloveBridge:
        self._server = self._sdk.start_server(
            name=f"platoonlab {self.platoon}", host=self.host, port=self.port
        )
        self.port = int(self._server.port)
        for topic in keys.TOPICS:
            self.bus.subscribe(keys.vehicles(self.platoon, topic), self._forward)
        return self

    def __exit__(self, *exc: object) -> None:
        if self._server is not None:
            self._server.stop()
            self._server = None
        with self._lock:
            for channel in self._channels.values():
                channel.close()
            self._channels.clear()

    def _channel(self, rec: Received) -> Any:
        with self._lock:
            channel = self._channels.get(rec.key)
            if channel is None:
                channel = self._sdk.Channel(
                    keys.bag_topic(rec.key),
                    schema=schema(keys.MSGTYPE[rec.topic]),
                    message_encoding="cdr",
                )
                self._channels[rec.key] = channel
            return channel

    def _forward(self, rec: Received) -> None:
        if self._server is None:
            return
        self._channel(rec).log(rec.data, log_time=rec.rx_ns)
        self.forwarded += 1
