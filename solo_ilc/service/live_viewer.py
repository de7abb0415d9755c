"""A minimal Foxglove WebSocket viewer: it subscribes
to every channel the server advertises and keeps what arrives, as the Foxglove app would
receive it. ``bench --section live`` runs it as a separate process (``python -m
solo_ilc.service.live_viewer URL``: it prints its counts as JSON when its stdin closes);
the tests drive it in-process. Needs the ``websockets`` package (in ``solo-ilc[live]``).

The protocol is Foxglove's ``foxglove.websocket.v1``, renamed ``foxglove.sdk.v1`` by the
foxglove-sdk (the same messages; the SDK's server accepts only the new name, older
viewers offer only the old one): the viewer offers both, as the Foxglove app does.
"""

from __future__ import annotations

import asyncio
import json
import struct
import sys
from collections import defaultdict
from dataclasses import dataclass, field
from typing import Any

SUBPROTOCOLS = ("foxglove.sdk.v1", "foxglove.websocket.v1")
MESSAGE_DATA = 0x01  # binary opcode: uint32 subscription id, uint64 log time, payload
_HEAD = struct.Struct("<BIQ")


@dataclass
class Viewer:
    """``reading=False`` subscribes and then never reads again: a stalled viewer."""

    reading: bool = True
    channels: dict[str, dict[str, Any]] = field(default_factory=dict)  # by topic
    messages: dict[str, list[tuple[int, bytes]]] = field(
        default_factory=lambda: defaultdict(list)
    )  # topic -> (log time ns, payload)
    subprotocol: str | None = None  # what the server chose
    _by_sub: dict[int, str] = field(default_factory=dict)

    async def run(self, url: str, stop: asyncio.Event) -> None:
        import websockets  # noqa: PLC0415

        async with websockets.connect(
            url, subprotocols=[websockets.Subprotocol(p) for p in SUBPROTOCOLS], max_size=None
        ) as ws:
            self.subprotocol = ws.subprotocol
            reader = asyncio.ensure_future(self._read(ws))
            await stop.wait()
            reader.cancel()
            await asyncio.gather(reader, return_exceptions=True)

    async def _read(self, ws: Any) -> None:
        async for frame in ws:
            if isinstance(frame, str):
                await self._control(ws, json.loads(frame))
            elif frame[0] == MESSAGE_DATA:
                _, sub, t = _HEAD.unpack_from(frame)
                self.messages[self._by_sub[sub]].append((t, bytes(frame[_HEAD.size :])))
            if not self.reading and self._by_sub:
                await asyncio.Event().wait()  # subscribed: read nothing more, ever

    async def _control(self, ws: Any, msg: dict[str, Any]) -> None:
        if msg.get("op") != "advertise":
            return
        subs = []
        for ch in msg["channels"]:
            self.channels[ch["topic"]] = ch
            sub = len(self._by_sub) + 1
            self._by_sub[sub] = ch["topic"]
            subs.append({"id": sub, "channelId": ch["id"]})
        await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))

    def counts(self) -> dict[str, int]:
        return {topic: len(m) for topic, m in sorted(self.messages.items())}


async def _main(url: str) -> None:
    viewer = Viewer()
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    # stdin readable (the parent closed it, or is gone) is the signal to stop
    loop.add_reader(sys.stdin.fileno(), stop.set)
    await viewer.run(url, stop)
    print(json.dumps(viewer.counts()), flush=True)


if __name__ == "__main__":
    asyncio.run(_main(sys.argv[1]))
