"""Someone else acting on ArduPilot's SITL during a pass, and a record of the whole wire.

Run inside the SITL's network namespace (``sitl_peer.fly_on_sitl(..., beside=...)``):

    python trip_relay.py ACTION RECORD [--after-ms MS]

- A TCP relay on 127.0.0.1:``RELAY_PORT`` that ``solo-ilc fly`` connects to in place of
  the SITL's 5760 (SERIAL0): every frame both ways is forwarded unchanged, whole (frames
  are parsed with pymavlink so that anything injected goes in between them), and logged
  to RECORD (JSON lines) with the relay's monotonic clock: what fly sent and received for
  the whole run, not only inside a pass log.
- A second ground station (sysid 250) on the SITL's 5762 (SERIAL1), its own link, sending
  its heartbeat (so ArduPilot routes broadcast frames to it) and logging the vehicle's
  heartbeats.

``ACTION`` happens ``--after-ms`` of vehicle time (ATTITUDE time_boot_ms) after fly's
first pass marker (``ILC_PASS`` >= 0) went through:

- ``mode:NAME``: the second GCS sets the mode (SET_MODE), as a pilot's GCS would;
- ``disarm``: the second GCS force-disarms (MAV_CMD_COMPONENT_ARM_DISARM, 21196);
- ``stream``: the relay, as a MAVProxy in fly's path would, asks the vehicle to stop
  ATTITUDE on this link (MAV_CMD_SET_MESSAGE_INTERVAL, -1): ArduPilot keeps rates per
  link, so this, and not a request on another link, is what stops fly's stream.

The relay exits once fly has disconnected and ``--linger-s`` more have passed (the second
GCS keeps logging the vehicle's heartbeats meanwhile).
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import time
from typing import Any, TextIO

from pymavlink.dialects.v20 import ardupilotmega

M = ardupilotmega
RELAY_PORT = 5770
VEHICLE_PORT = 5760  # SERIAL0
GCS_PORT = 5762  # SERIAL1
GCS_SYSID = 250
RELAY_SYSID = 254  # the relay's own frames (fly is 255)
FORCE_DISARM = 21196
CONNECT_S = 60.0
# logged with their fields; everything else by type (and ATTITUDE by time_boot_ms)
_FULL = frozenset(
    {
        "HEARTBEAT", "NAMED_VALUE_INT", "COMMAND_LONG", "COMMAND_INT", "COMMAND_ACK",
        "SET_MODE", "STATUSTEXT", "SET_ATTITUDE_TARGET", "REQUEST_DATA_STREAM",
    }
)  # fmt: skip


class Record:
    def __init__(self, f: TextIO) -> None:
        self.f = f

    def write(self, side: str, direction: str, msg: Any) -> None:
        kind = msg.get_type()
        row: dict[str, Any] = {"t": time.monotonic(), "side": side, "dir": direction}
        row["type"] = kind
        row["src"] = msg.get_srcSystem()
        if kind == "ATTITUDE":
            row["time_boot_ms"] = int(msg.time_boot_ms)
        elif kind in _FULL:
            fields = msg.to_dict()
            fields.pop("mavpackettype", None)
            row["fields"] = {k: v for k, v in fields.items() if not isinstance(v, bytes | list)}
            if kind == "SET_ATTITUDE_TARGET":
                row["fields"]["q"] = [float(x) for x in msg.q]
        self.line(row)

    def line(self, row: dict[str, Any]) -> None:
        self.f.write(json.dumps(row) + "\n")
        self.f.flush()


async def _connect(port: int) -> tuple[asyncio.StreamReader, asyncio.StreamWriter]:
    deadline = time.monotonic() + CONNECT_S
    while True:
        try:
            return await asyncio.open_connection("127.0.0.1", port)
        except OSError:
            if time.monotonic() > deadline:
                raise
            await asyncio.sleep(0.2)


class Trip:
    def __init__(self, action: str, after_ms: int, record: Record) -> None:
        self.action = action
        self.after_ms = after_ms
        self.rec = record
        self.due_ms: int | None = None  # vehicle time the action is due
        self.done = False
        self.own = M.MAVLink(None, srcSystem=RELAY_SYSID, srcComponent=190)
        self.gcs = M.MAVLink(None, srcSystem=GCS_SYSID, srcComponent=190)
        self.to_vehicle: asyncio.StreamWriter | None = None
        self.gcs_w: asyncio.StreamWriter | None = None
        self.fly_gone = asyncio.Event()

    async def serve(self, linger_s: float) -> None:
        server = await asyncio.start_server(self._fly, "127.0.0.1", RELAY_PORT)
        async with server:
            gcs_r, self.gcs_w = await _connect(GCS_PORT)
            gcs_tasks = [
                asyncio.create_task(self._gcs_heartbeat()),
                asyncio.create_task(self._gcs_read(gcs_r)),
            ]
            await self.fly_gone.wait()
            await asyncio.sleep(linger_s)
        for t in gcs_tasks:
            t.cancel()
            with contextlib.suppress(asyncio.CancelledError, ConnectionError):
                await t

    async def _fly(self, down_r: asyncio.StreamReader, down_w: asyncio.StreamWriter) -> None:
        up_r, up_w = await _connect(VEHICLE_PORT)
        self.to_vehicle = up_w
        self.rec.line({"t": time.monotonic(), "event": "fly_connected"})
        try:
            await asyncio.gather(self._pump(down_r, up_w, "out"), self._pump(up_r, down_w, "in"))
        except ConnectionError:
            pass
        finally:
            for w in (up_w, down_w):
                w.close()
            self.rec.line({"t": time.monotonic(), "event": "fly_gone"})
            self.fly_gone.set()

    async def _pump(self, r: asyncio.StreamReader, w: asyncio.StreamWriter, direction: str) -> None:
        """Whole frames from ``r`` to ``w``, logged; ``out`` is fly's, ``in`` the vehicle's."""
        parser = M.MAVLink(None)
        parser.robust_parsing = True
        while data := await r.read(65536):
            for msg in parser.parse_buffer(data) or []:
                if msg.get_type() == "BAD_DATA":
                    self.rec.line({"t": time.monotonic(), "dir": direction, "type": "BAD_DATA"})
                    continue
                w.write(bytes(msg.get_msgbuf()))
                self.rec.write("fly", direction, msg)
                self._watch(msg)
            await w.drain()
        raise ConnectionError(f"{direction}: closed")

    def _watch(self, msg: Any) -> None:
        kind = msg.get_type()
        if kind == "NAMED_VALUE_INT" and msg.name == "ILC_PASS" and msg.value >= 0:
            if self.due_ms is None:
                self.due_ms = int(msg.time_boot_ms) + self.after_ms
        elif kind == "ATTITUDE" and msg.get_srcSystem() == 1 and not self.done:
            now = int(msg.time_boot_ms)
            if self.due_ms is not None and now >= self.due_ms:
                self.done = True
                self._act(now)

    def _act(self, now_ms: int) -> None:
        if self.action.startswith("mode:"):
            name = "COPTER_MODE_" + self.action[5:]
            custom = next(k for k, v in M.enums["COPTER_MODE"].items() if v.name == name)
            msg = self.gcs.set_mode_encode(1, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, custom)
            self._gcs_send(msg)
        elif self.action == "disarm":
            msg = self.gcs.command_long_encode(
                1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, FORCE_DISARM, 0, 0, 0, 0, 0
            )
            self._gcs_send(msg)
        elif self.action == "stream":
            assert self.to_vehicle is not None
            msg = self.own.command_long_encode(
                1, 1, M.MAV_CMD_SET_MESSAGE_INTERVAL, 0, M.MAVLINK_MSG_ID_ATTITUDE, -1,
                0, 0, 0, 0, 0,
            )  # fmt: skip
            self.to_vehicle.write(msg.pack(self.own))
        else:
            raise SystemExit(f"unknown action {self.action!r}")
        self.rec.line(
            {"t": time.monotonic(), "event": "trip", "action": self.action, "time_boot_ms": now_ms}
        )

    def _gcs_send(self, msg: Any) -> None:
        assert self.gcs_w is not None
        self.gcs_w.write(msg.pack(self.gcs))
        self.rec.write("gcs", "out", msg)

    async def _gcs_heartbeat(self) -> None:
        while True:
            self._gcs_send(
                self.gcs.heartbeat_encode(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            )
            await asyncio.sleep(1.0)

    async def _gcs_read(self, r: asyncio.StreamReader) -> None:
        parser = M.MAVLink(None)
        parser.robust_parsing = True
        while data := await r.read(65536):
            for msg in parser.parse_buffer(data) or []:
                kind = msg.get_type()
                if kind in ("HEARTBEAT", "COMMAND_ACK", "STATUSTEXT", "NAMED_VALUE_INT"):
                    self.rec.write("gcs", "in", msg)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("action")
    ap.add_argument("record")
    ap.add_argument("--after-ms", type=int, default=1500)
    ap.add_argument("--linger-s", type=float, default=3.0)
    a = ap.parse_args()
    with open(a.record, "w") as f:
        asyncio.run(Trip(a.action, a.after_ms, Record(f)).serve(a.linger_s))


if __name__ == "__main__":
    main()
