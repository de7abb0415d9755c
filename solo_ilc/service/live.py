"""``fly --live``: the run served over Foxglove's WebSocket protocol (the foxglove-sdk
package, the optional extra ``solo-ilc[live]``), for watching a pass while it flies.

A thin layer on the pass log: the server is the log writer's tap (``LogTap``), so a viewer
gets the same channels, schemas and payloads as the pass log (the controller samples, the
path, the events, Foxglove's well-known scene), plus each pass's metrics at its end on
``/ilc/pass``. The MAVLink channels stay in the log only.

Off the hot path: the writer hands a payload over after the target is sent, and all the
pass loop does with it is a non-blocking put on a bounded queue; a thread of ours drains it
into the SDK, whose own thread serves the viewers. When the queue is full (the drain
starved, a burst) the payload is dropped and counted per pass (``take_dropped``). A slow
viewer does not back up into this queue at all: the SDK keeps a backlog per client
(``message_backlog_size``) and drops that client's oldest messages itself.
"""

from __future__ import annotations

import contextlib
import json
import queue
import threading
from dataclasses import dataclass
from typing import Any

from solo_ilc.configio import ConfigError
from solo_ilc.log import names

DEFAULT_HOST = "127.0.0.1"  # like every listener of ours (docs/security.md)
DEFAULT_PORT = 8765  # Foxglove's own default
QUEUE_CAPACITY = 4096  # about 10 s of a pass's channels at 100 Hz
# Written once a pass, before a viewer can have subscribed to it: sent again to whoever
# subscribes later (to every subscriber: the same path twice is harmless).
LATCHED = frozenset({names.TOPIC_PATH_PLANNED})
INSTALL_HINT = "pip install solo-ilc[live]"
_STOP = object()


class LiveUnavailableError(RuntimeError):
    """The foxglove-sdk package is not installed."""


@dataclass(frozen=True)
class LiveAddress:
    host: str = DEFAULT_HOST
    port: int = DEFAULT_PORT

    @classmethod
    def parse(cls, text: str) -> LiveAddress:
        """HOST:PORT, :PORT or PORT (host 127.0.0.1); ValueError with a reason."""
        host, sep, port_text = text.rpartition(":")
        if not sep:
            host, port_text = "", text
        try:
            port = int(port_text)
        except ValueError:
            raise ValueError(f"{text!r}: the port is not a number (HOST:PORT)") from None
        if not 0 <= port <= 65535:
            raise ValueError(f"{text!r}: port {port} outside 0..65535")
        return cls(host.strip("[]") or DEFAULT_HOST, port)


def available() -> bool:
    try:
        import foxglove  # noqa: F401, PLC0415
    except ImportError:
        return False
    return True


class BoundedQueue:
    """A queue that never blocks its producer: a put on a full queue is dropped and
    counted."""

    def __init__(self, capacity: int) -> None:
        self._q: queue.Queue[Any] = queue.Queue(capacity)
        self.dropped = 0

    def put(self, item: Any) -> None:
        try:
            self._q.put_nowait(item)
        except queue.Full:
            self.dropped += 1

    def get(self) -> Any:
        return self._q.get()

    def close(self, timeout: float) -> None:
        """Ask the consumer to stop once it has drained what is queued."""
        # a consumer stuck that long is a daemon thread: the process ends it
        with contextlib.suppress(queue.Full):
            self._q.put(_STOP, timeout=timeout)


class LiveServer:
    """The Foxglove WebSocket server of a run (a ``LogTap`` for each pass's writer)."""

    def __init__(self, address: LiveAddress, capacity: int = QUEUE_CAPACITY) -> None:
        try:
            import foxglove  # noqa: PLC0415
        except ImportError as exc:
            raise LiveUnavailableError(
                f"--live needs the foxglove-sdk package: {INSTALL_HINT}"
            ) from exc
        self._fox = foxglove
        self._context = foxglove.Context()
        self._latched: dict[str, tuple[bytes, int]] = {}
        try:
            self._server = foxglove.start_server(
                name="solo-ilc",
                host=address.host,
                port=address.port,
                context=self._context,
                server_listener=_listener(self),
            )
        except RuntimeError as exc:  # the SDK's FoxgloveError: the port taken, a bad host
            where = f"{address.host}:{address.port}"
            raise ConfigError("--live", where, f"cannot serve: {exc}") from exc
        self.host = address.host
        self._channels: dict[str, Any] = {}
        self.queue = BoundedQueue(capacity)
        self._counted = 0
        self._thread = threading.Thread(target=self._drain, name="solo-ilc-live", daemon=True)
        self._thread.start()
        self.channel(names.TOPIC_PASS, names.SCHEMA_PASS, _pass_schema())

    @property
    def port(self) -> int:
        return int(self._server.port)

    @property
    def url(self) -> str:
        return f"ws://{self.host}:{self.port}"

    # -- LogTap ----------------------------------------------------------------------------

    def channel(self, topic: str, schema_name: str, schema: bytes) -> None:
        """Advertise ``topic`` once; later passes' writers log to the same channel."""
        if topic in self._channels:
            return
        fox = self._fox
        self._channels[topic] = fox.Channel(
            topic,
            schema=fox.Schema(name=schema_name, encoding="jsonschema", data=schema),
            message_encoding="json",
            context=self._context,
        )

    def message(self, topic: str, payload: bytes, log_time_ns: int) -> None:
        if topic in LATCHED:
            self._latched[topic] = (payload, log_time_ns)
        self.queue.put((topic, payload, log_time_ns))

    def subscribed(self, topic: str) -> None:
        """A viewer subscribed to ``topic`` (called on the SDK's thread)."""
        latched = self._latched.get(topic)
        if latched is not None:
            self.queue.put((topic, *latched))

    # -- the rest ----------------------------------------------------------------------------

    def pass_metrics(self, report: dict[str, Any], log_time_ns: int) -> None:
        """The pass's row of ``fly --json``, at its end."""
        self.message(names.TOPIC_PASS, json.dumps(report).encode(), log_time_ns)

    def take_dropped(self) -> int:
        """Payloads dropped since the last call (one pass's)."""
        total = self.queue.dropped
        dropped, self._counted = total - self._counted, total
        return dropped

    def _drain(self) -> None:
        while (item := self.queue.get()) is not _STOP:
            topic, payload, t = item
            self._channels[topic].log(payload, log_time=t)

    def close(self) -> None:
        self.queue.close(timeout=1.0)
        self._thread.join(timeout=2.0)
        self._server.stop()


def _listener(server: LiveServer) -> Any:
    """A foxglove-sdk ``ServerListener`` (its other callbacks keep their no-op defaults)."""
    from foxglove.websocket import ServerListener  # noqa: PLC0415 - the optional extra

    class Listener(ServerListener):
        def on_subscribe(self, client: Any, channel: Any) -> None:
            server.subscribed(str(channel.topic))

    return Listener()


def _pass_schema() -> bytes:
    number = {"type": ["number", "null"]}
    axes = {"type": ["object", "null"], "additionalProperties": number}
    doc = {
        "title": "solo-ilc pass report (fly --json's pass row)",
        "type": "object",
        "properties": {
            "iteration": {"type": "integer"},
            "attempt": {"type": "integer"},
            "outcome": {"type": "string"},
            "kind": {"type": "string"},
            "reason": {"type": "string"},
            "itae": axes,
            "rms": axes,
            "max": axes,
            "samples": {"type": "integer"},
            "missing": {"type": "integer"},
            "latency_ms": axes,
            "path": axes,
            "live_dropped": {"type": ["integer", "null"]},
        },
        "required": ["iteration", "outcome", "kind", "samples"],
    }
    return json.dumps(doc, sort_keys=True).encode()
