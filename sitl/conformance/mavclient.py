"""A plain pymavlink ground station over a real socket, for the timing measurements: it
keeps every message it reads with the wall time and the vehicle time it was read at.

The vehicle time is the newest ``time_boot_ms`` the vehicle has sent (ATTITUDE at 100 Hz
once asked for), so a latency in vehicle time means the same on ArduPilot's SITL, which
runs in real time, and on the bundled simulator in lockstep, whose clock runs as fast as
its client lets it. Nothing here is simulator-specific: any MAVLink endpoint will do.
"""

from __future__ import annotations

import statistics
import sys
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

from pymavlink import mavutil

M = mavutil.mavlink
GCS_SYSID, GCS_COMPID = 255, 190
# messages whose time_boot_ms is the vehicle's boot clock
_CLOCKED = frozenset(
    {"ATTITUDE", "ATTITUDE_TARGET", "GLOBAL_POSITION_INT", "LOCAL_POSITION_NED", "SYSTEM_TIME"}
)
_GCS_HEARTBEAT_S = 1.0


class TimingError(RuntimeError):
    """The vehicle did not do what the measurement needs (the text says what)."""


@dataclass(frozen=True)
class Received:
    wall: float  # time.monotonic() when read
    vehicle_ms: int  # newest vehicle time_boot_ms known when read (-1: none yet)
    msg: Any


@dataclass(frozen=True)
class Sent:
    wall: float
    vehicle_ms: int


def latency(sent: Sent, got: Received) -> dict[str, float]:
    return {
        "ms": float(got.vehicle_ms - sent.vehicle_ms),
        "wall_ms": (got.wall - sent.wall) * 1e3,
    }


def summary(values: list[float]) -> dict[str, float]:
    return {"median": statistics.median(values), "max": max(values), "min": min(values)}


class Client:
    def __init__(self, endpoint: str, connect_timeout_s: float = 30.0, echo: bool = False) -> None:
        self.echo = echo  # print each STATUSTEXT to stderr as it comes
        self.conn: Any = mavutil.mavlink_connection(
            endpoint, source_system=GCS_SYSID, source_component=GCS_COMPID, autoreconnect=False
        )
        self.log: list[Received] = []
        self.vehicle_ms = -1
        self._next_heartbeat = 0.0
        first = self.wait("HEARTBEAT", timeout_s=connect_timeout_s)
        self.target = (first.msg.get_srcSystem(), first.msg.get_srcComponent())

    def close(self) -> None:
        self.conn.close()

    # ---- reading ---------------------------------------------------------------------

    def _keep_alive(self, now: float) -> None:
        # a ground station says it is there once a second, as MAVProxy and fly do
        if now >= self._next_heartbeat:
            self._next_heartbeat = now + _GCS_HEARTBEAT_S
            self.conn.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)

    def poll(self, timeout_s: float) -> Received | None:
        """The next message, or None when none came within ``timeout_s`` of wall time."""
        now = time.monotonic()
        self._keep_alive(now)
        return self._keep(self.conn.recv_match(blocking=True, timeout=max(0.001, timeout_s)))

    def _keep(self, msg: Any) -> Received | None:
        if msg is None or msg.get_type() == "BAD_DATA":
            return None
        if msg.get_type() in _CLOCKED:
            self.vehicle_ms = max(self.vehicle_ms, int(msg.time_boot_ms))
        r = Received(time.monotonic(), self.vehicle_ms, msg)
        if self.echo and msg.get_type() == "STATUSTEXT":
            print(f"{self.vehicle_ms / 1e3:9.3f} {msg.text}", file=sys.stderr, flush=True)
        self.log.append(r)
        return r

    def wait(
        self,
        kinds: str | Iterable[str],
        cond: Callable[[Any], bool] = lambda m: True,
        timeout_s: float = 10.0,
    ) -> Received:
        """The next message of one of ``kinds`` meeting ``cond`` (wall-time timeout)."""
        want = {kinds} if isinstance(kinds, str) else set(kinds)
        deadline = time.monotonic() + timeout_s
        while (left := deadline - time.monotonic()) > 0:
            r = self.poll(min(left, 0.2))
            if r is not None and r.msg.get_type() in want and cond(r.msg):
                return r
        raise TimingError(f"no {'/'.join(sorted(want))} as wanted within {timeout_s:g} s")

    def run_until_vehicle_ms(self, until_ms: int, timeout_s: float = 30.0) -> None:
        deadline = time.monotonic() + timeout_s
        while self.vehicle_ms < until_ms:
            if time.monotonic() > deadline:
                raise TimingError(f"vehicle time stopped at {self.vehicle_ms} ms")
            self.poll(0.2)

    def next_sample(self, timeout_s: float = 5.0) -> Received:
        """The next ATTITUDE: sends timed from it start on a sample boundary."""
        return self.wait("ATTITUDE", timeout_s=timeout_s)

    def last(self, kind: str) -> Received | None:
        return next((r for r in reversed(self.log) if r.msg.get_type() == kind), None)

    def since(self, index: int, kind: str) -> list[Received]:
        return [r for r in self.log[index:] if r.msg.get_type() == kind]

    # ---- writing ---------------------------------------------------------------------

    def stamp(self) -> Sent:
        """Now, after reading what has already come: the vehicle time a send is counted
        from is the newest the vehicle has sent, not the newest this client had read."""
        while (msg := self.conn.recv_match(blocking=False)) is not None:
            self._keep(msg)
        return Sent(time.monotonic(), self.vehicle_ms)

    def command_long(self, command: int, *params: float) -> Sent:
        p = [*params, *[0.0] * (7 - len(params))]
        sent = self.stamp()
        self.conn.mav.command_long_send(*self.target, command, 0, *p)
        return sent

    def set_mode(self, custom_mode: int) -> Sent:
        sent = self.stamp()
        self.conn.mav.set_mode_send(
            self.target[0], M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, custom_mode
        )
        return sent

    def ack(self, command: int, timeout_s: float = 5.0) -> Received:
        return self.wait("COMMAND_ACK", lambda m: m.command == command, timeout_s)

    def message_interval(self, name: str, hz: float) -> Received:
        """MAV_CMD_SET_MESSAGE_INTERVAL, as fly asks (interval -1 stops the message)."""
        msg_id = getattr(M, f"MAVLINK_MSG_ID_{name}")
        self.command_long(M.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, round(1e6 / hz) if hz > 0 else -1)
        ack = self.ack(M.MAV_CMD_SET_MESSAGE_INTERVAL)
        if ack.msg.result != M.MAV_RESULT_ACCEPTED:
            raise TimingError(f"{name} at {hz:g} Hz refused: result {ack.msg.result}")
        return ack

    def send_together(self, *msgs: Any) -> None:
        """Several messages in one write, as fly sends a target and its pass marker: the
        simulator's lockstep reads them as one answer (docs/link.md)."""
        bufs = []
        for m in msgs:
            bufs.append(m.pack(self.conn.mav))
            self.conn.mav.seq = (self.conn.mav.seq + 1) % 256
        self.conn.write(b"".join(bufs))

    def data_stream(self, stream: int, hz: int) -> None:
        self.conn.mav.request_data_stream_send(*self.target, stream, hz, 1 if hz > 0 else 0)

    def param(self, name: str, timeout_s: float = 5.0) -> float:
        self.conn.mav.param_request_read_send(*self.target, name.encode("ascii"), -1)
        got = self.wait("PARAM_VALUE", lambda m: m.param_id == name, timeout_s)
        return float(got.msg.param_value)
