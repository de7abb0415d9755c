"""Stream rates: asking for them, and checking we get them.

ArduPilot streams nothing at rate 0 until a client asks. MAV_CMD_SET_MESSAGE_INTERVAL sets
one message; older firmware has only REQUEST_DATA_STREAM, which sets a whole group at an
integer rate. Both are last-writer-wins, and a GCS such as MAVProxy re-sends
REQUEST_DATA_STREAM every few seconds, so the rates received are measured, compared with
the request, and reported when something else has changed them (and re-asked, if the
config says so).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Literal

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from solo_ilc.link.codec import MavMessage
from solo_ilc.link.commands import UNSUPPORTED, CommandExchange
from solo_ilc.link.errors import CommandRefusedError
from solo_ilc.link.events import Event, RateOverridden, RateRestored
from solo_ilc.link.operations import OpContext, Operation

# ArduCopter's stream groups (GCS_Mavlink.cpp STREAM_*_msgs) for the messages we use.
DATA_STREAM_OF: dict[str, int] = {
    "ATTITUDE": mavlink2.MAV_DATA_STREAM_EXTRA1,
    "VFR_HUD": mavlink2.MAV_DATA_STREAM_EXTRA2,
    "SYSTEM_TIME": mavlink2.MAV_DATA_STREAM_EXTRA3,
    "GLOBAL_POSITION_INT": mavlink2.MAV_DATA_STREAM_POSITION,
    "LOCAL_POSITION_NED": mavlink2.MAV_DATA_STREAM_POSITION,
    "SYS_STATUS": mavlink2.MAV_DATA_STREAM_EXTENDED_STATUS,
    "GPS_RAW_INT": mavlink2.MAV_DATA_STREAM_EXTENDED_STATUS,
}

Method = Literal["interval", "data_stream"]


def message_id(name: str) -> int:
    msg_id = getattr(mavlink2, f"MAVLINK_MSG_ID_{name.upper()}", None)
    if msg_id is None:
        raise ValueError(f"{name!r} is not a message of the ardupilotmega dialect")
    return int(msg_id)


@dataclass(frozen=True)
class RateRequest:
    """A rate the vehicle was asked for, and how (``hz`` is what was actually asked)."""

    message: str
    hz: float
    method: Method


class RateOp(Operation):
    kind = "rate"

    def __init__(self, message: str, hz: float) -> None:
        super().__init__()
        if hz < 0:
            raise ValueError(f"rate of {message} must be >= 0 Hz, got {hz}")
        self.message = message.upper()
        self.hz = hz
        interval_us = round(1e6 / hz) if hz > 0 else -1  # -1 stops the message
        self.what = f"{self.message} at {hz:g} Hz"
        self.exchange = CommandExchange(
            mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, [message_id(self.message), interval_us],
            self.what,
        )  # fmt: skip

    def begin(self, ctx: OpContext, t: float) -> None:
        if ctx.capabilities.set_message_interval is False:
            self._data_stream(ctx)
            return
        self.exchange.send(ctx, t)
        self.deadline = self.exchange.deadline

    def _data_stream(self, ctx: OpContext) -> None:
        stream = DATA_STREAM_OF.get(self.message)
        if stream is None:
            reason = (
                "no MAV_CMD_SET_MESSAGE_INTERVAL, and no REQUEST_DATA_STREAM group carries "
                f"{self.message}"
            )
            self.fail(CommandRefusedError(self.what, reason))
            return
        rate = round(self.hz)
        ctx.send(
            "REQUEST_DATA_STREAM",
            target_system=ctx.target[0],
            target_component=ctx.target[1],
            req_stream_id=stream,
            req_message_rate=rate,
            start_stop=1 if rate > 0 else 0,
        )
        self.succeed(RateRequest(self.message, float(rate), "data_stream"))

    def on_message(self, ctx: OpContext, msg: MavMessage, t: float) -> None:
        ack = self.exchange.on_message(ctx, msg, t)
        self.deadline = self.exchange.deadline
        if ack is None:
            return
        if ack.accepted:
            ctx.learn(set_message_interval=True)
            self.succeed(RateRequest(self.message, self.hz, "interval"))
        elif ack.result == UNSUPPORTED:
            ctx.learn(set_message_interval=False)
            ctx.learn_unsupported(self.exchange.command)
            self._data_stream(ctx)
        else:
            self.fail_with_statustext(ctx, t, self.exchange.refusal(ack))

    def on_timer(self, ctx: OpContext, t: float) -> None:
        if not self.exchange.on_timer(ctx, t):
            self.deadline = self.exchange.deadline
        elif ctx.capabilities.set_message_interval:
            self.fail(self.exchange.timeout_error(ctx, t, self.started_at))
        else:
            self._data_stream(ctx)  # silence is what very old firmware does; try the old way


@dataclass(frozen=True)
class RateReport:
    message: str
    measured_hz: float
    requested_hz: float | None
    method: Method | None
    overridden: bool


@dataclass
class _Expectation:
    request: RateRequest
    since: float  # link time the request took effect (judged after the settle time)
    overridden: bool = False
    last_reassert: float = -1e18


class RateMonitor:
    """Arrival counts per message over a sliding window of link time."""

    def __init__(self, window_s: float, settle_s: float, tolerance: float, t0: float) -> None:
        self._window = window_s
        self._settle = settle_s
        self._tolerance = tolerance
        self._t0 = t0
        self._arrivals: dict[str, deque[float]] = {}
        self._expected: dict[str, _Expectation] = {}

    def on_message(self, name: str, t: float) -> None:
        q = self._arrivals.get(name)
        if q is None:
            q = self._arrivals[name] = deque()
        q.append(t)
        old = t - self._window
        while q[0] <= old:
            q.popleft()

    def expect(self, request: RateRequest, t: float) -> None:
        if request.hz <= 0:
            self._expected.pop(request.message, None)
            return
        old = self._expected.get(request.message)
        exp = _Expectation(request, t)
        if old is not None:
            exp.overridden, exp.last_reassert = old.overridden, old.last_reassert
        self._expected[request.message] = exp

    def measured(self, name: str, t: float) -> float:
        q = self._arrivals.get(name)
        start = max(t - self._window, self._t0)
        if q is None or t <= start:
            return 0.0
        while q and q[0] <= start:
            q.popleft()
        return len(q) / (t - start)

    def check(
        self, t: float, reassert_after: float | None
    ) -> tuple[list[Event], list[RateRequest]]:
        """Override/restore events, and the requests to send again (None: never re-ask)."""
        events: list[Event] = []
        again: list[RateRequest] = []
        for name, exp in self._expected.items():
            if t < exp.since + max(self._settle, self._window):
                continue
            want = exp.request.hz
            got = self.measured(name, t)
            off = abs(got - want) > self._tolerance * want
            reassert = (
                off and reassert_after is not None and t - exp.last_reassert >= reassert_after
            )
            if reassert:
                exp.last_reassert = t
                again.append(exp.request)
            if off and not exp.overridden:
                exp.overridden = True
                events.append(RateOverridden(name, want, got, reassert))
            elif not off and exp.overridden:
                exp.overridden = False
                events.append(RateRestored(name, got))
        return events, again

    def report(self, t: float) -> dict[str, RateReport]:
        names = sorted(set(self._arrivals) | set(self._expected))
        out: dict[str, RateReport] = {}
        for name in names:
            exp = self._expected.get(name)
            out[name] = RateReport(
                name,
                self.measured(name, t),
                None if exp is None else exp.request.hz,
                None if exp is None else exp.request.method,
                False if exp is None else exp.overridden,
            )
        return out
