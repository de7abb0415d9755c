"""The sans-IO MAVLink session: bytes and the time in; events and frames to send out.

No sockets, no asyncio, no clock reads. The caller passes the monotonic wall time with
every call; the session turns it into link time (vehicle seconds, ``clock.py``) and runs
every timeout on that. It owns the codec, our heartbeat, the vehicle tracker, the
operations in flight (mode, arming, parameters, rates, capabilities, raw commands), the
rate monitor, and the last guard on setpoints.

Calling pattern::

    s = LinkSession(config, now=mono(), unix_now=time())
    events = s.receive(data, mono())      # also s.tick(mono()) when idle, by next_deadline
    op = s.set_mode("GUIDED", mono())     # returns an id; OperationFinished(op_id=op) later
    transport.write(b"".join(s.take_outgoing()))

Malformed input never raises out of ``receive``: it is counted (``counters``) and skipped.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from solo_ilc.link.arming import ArmOp
from solo_ilc.link.capabilities import Capabilities
from solo_ilc.link.capability_probe import CapabilitiesOp, from_autopilot_version
from solo_ilc.link.clock import VehicleClock
from solo_ilc.link.codec import STX_V2, Codec, Frame, LinkCounters, MavMessage
from solo_ilc.link.commands import CommandOp, TakeoffOp
from solo_ilc.link.config import LinkConfig
from solo_ilc.link.copter_modes import mode_number
from solo_ilc.link.errors import NotConnectedError, StaleTargetError, TargetRefusedError
from solo_ilc.link.events import (
    AttitudeReceived,
    AttitudeTargetReceived,
    CapabilitiesChanged,
    Event,
    GlobalPositionReceived,
    LinkWarning,
    LocalPositionReceived,
    OperationFinished,
    ProtocolChanged,
    StatusTextReceived,
    TimerFired,
    VehicleRebooted,
)
from solo_ilc.link.markers import pass_marker_fields
from solo_ilc.link.mode_change import SetModeOp
from solo_ilc.link.operations import Operation
from solo_ilc.link.params import ParamReadOp, ParamSetOp, ParamValue
from solo_ilc.link.position_targets import global_int_fields, local_ned_fields
from solo_ilc.link.readiness import ReadinessTracker
from solo_ilc.link.signing import SigningSetup
from solo_ilc.link.statustext import StatusTextLog
from solo_ilc.link.streams import RateMonitor, RateOp, RateReport, RateRequest, message_id
from solo_ilc.link.targets import TargetLimits, attitude_target_fields, check_attitude_target
from solo_ilc.link.telemetry import (
    AttitudeSample,
    attitude_sample,
    attitude_target_sample,
    global_position_sample,
    local_position_sample,
)
from solo_ilc.link.vehicle_status import VehicleIdentity, VehicleStatus
from solo_ilc.link.vehicle_tracker import VehicleTracker

_FOREIGN_WARN_EVERY_S = 5.0
_RATE_CHECK_EVERY_S = 0.1  # link seconds between judgements of the measured rates
_SIGNING_REFUSALS = ("unsigned", "bad_signature", "replay", "stale_stream")
_STREAM_COMMANDS = frozenset(
    {mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink2.MAV_CMD_REQUEST_MESSAGE}
)
_READINESS = frozenset({"SYS_STATUS", "EKF_STATUS_REPORT", "GPS_RAW_INT", "HOME_POSITION"})


def _exclusive_keys(op: Operation) -> frozenset[object]:
    """What an operation must not share with another in flight (acks name only the command)."""
    if isinstance(op, SetModeOp):
        return frozenset({"mode"})
    if isinstance(op, ArmOp):
        return frozenset({"arm"})
    if isinstance(op, RateOp):
        return frozenset({op.exchange.command})
    if isinstance(op, CapabilitiesOp):
        return frozenset({mavlink2.MAV_CMD_REQUEST_MESSAGE, "capabilities"})
    if isinstance(op, CommandOp | TakeoffOp):
        return frozenset({op.exchange.command})
    if isinstance(op, ParamSetOp):
        return frozenset({f"param:{op.name}"})
    return frozenset()


class LinkSession:
    def __init__(
        self,
        config: LinkConfig | None = None,
        *,
        now: float,
        unix_now: float,
        signing: SigningSetup | None = None,
        record_frames: bool = False,
    ) -> None:
        cfg = config if config is not None else LinkConfig()
        self._cfg = cfg
        self._unix_offset = unix_now - now
        self.codec = Codec(cfg.sysid, cfg.compid, signing)
        self.codec.mavlink1 = cfg.protocol == "1" and signing is None
        self.codec.advance_signing_clock(unix_now)
        self.clock = VehicleClock(cfg.clock, now)
        self.tracker = VehicleTracker(cfg.target_sysid, cfg.target_compid, cfg.heartbeat_timeout_s)
        self.rates = RateMonitor(cfg.rate_window_s, cfg.rate_settle_s, cfg.rate_tolerance, 0.0)
        self.statustext = StatusTextLog()
        self.readiness = ReadinessTracker()  # can it arm? (SYS_STATUS, EKF, GPS, home)
        self.params: dict[str, ParamValue] = {}
        # the newest ATTITUDE by the vehicle's clock (a reordered older one does not replace
        # it: answers are judged stale against what the vehicle has already sent)
        self.latest_attitude: AttitudeSample | None = None
        self.record_frames = record_frames
        self.vehicle_frames = 0  # good frames from the vehicle so far
        self._caps = Capabilities()
        self._limits: TargetLimits | None = None
        self._wall = now
        self._ops: dict[int, Operation] = {}
        self._queued: list[tuple[int, Operation]] = []
        self._next_id = 1
        self._timers: dict[int, float] = {}
        self._events: list[Event] = []
        self._out: list[bytes] = []
        self._frames: list[Frame] = []
        self._heartbeat_due = 0.0
        self._next_rate_check = 0.0
        self._warned: set[str] = set()
        self._foreign_warned: dict[tuple[int, int], float] = {}

    # -- the OpContext the operations see --------------------------------------------

    @property
    def config(self) -> LinkConfig:
        return self._cfg

    @property
    def status(self) -> VehicleStatus | None:
        return self.tracker.status

    @property
    def identity(self) -> VehicleIdentity | None:
        return self.tracker.identity

    @property
    def target(self) -> tuple[int, int]:
        ident = self.tracker.identity
        if ident is None:
            raise NotConnectedError("no vehicle heartbeat yet")
        return ident.sysid, ident.compid

    @property
    def own_ids(self) -> tuple[int, int]:
        return self.codec.sysid, self.codec.compid

    @property
    def capabilities(self) -> Capabilities:
        return self._caps

    def learn(self, **changes: Any) -> None:
        caps = self._caps.learned(**changes)
        if caps != self._caps:
            self._caps = caps
            self._events.append(CapabilitiesChanged(caps))

    def learn_unsupported(self, command: int) -> None:
        self.learn(unsupported_commands=self._caps.unsupported_commands | {command})

    def send(self, name: str, /, **fields: Any) -> None:
        self._send(name, fields)

    def statustext_since(self, link_time: float) -> tuple[str, ...]:
        return self.statustext.since(link_time)

    # -- time ------------------------------------------------------------------------

    def link_time(self, now: float) -> float:
        """Vehicle seconds (continuous) at wall time ``now``."""
        return self.clock.now(now)

    def unix_time(self, wall: float) -> float:
        return wall + self._unix_offset

    def next_deadline(self, now: float) -> float:
        """Wall time by which ``tick`` must be called (something times out or is due)."""
        due = [self._heartbeat_due, *self._timers.values()]
        due.extend(op.deadline for op in self._ops.values() if op.deadline is not None)
        hb = self.tracker.deadline()
        if hb is not None:
            due.append(hb)
        return self.clock.wall_when(min(due), now)

    # -- input -----------------------------------------------------------------------

    def receive(self, data: bytes, now: float, *, datagram: bool = False) -> list[Event]:
        """Bytes as they arrived; ``datagram``: one whole UDP datagram (see Codec.feed)."""
        self._wall = now
        unix = self.unix_time(now)
        self.codec.advance_signing_clock(unix)  # the replay window is judged against our clock
        frames = self.codec.feed(data, now, unix, datagram=datagram)
        if self.record_frames:
            self._frames.extend(frames)
        for frame in frames:
            if frame.message is not None:
                self._dispatch(frame.message, frame.raw[0] == STX_V2, now)
            elif frame.refused in _SIGNING_REFUSALS:
                self._warn_once(
                    frame.refused,
                    "signing_refused",
                    f"refusing {frame.refused.replace('_', ' ')} frames: is the vehicle signing "
                    "with the same key (docs/link.md#signing)?",
                )
        self._run_timers(now)
        return self.take_events()

    def tick(self, now: float) -> list[Event]:
        self._wall = now
        self._run_timers(now)
        return self.take_events()

    def reset_input(self) -> None:
        """A new byte stream (TCP reconnect): drop any half-received frame."""
        self.codec.reset_input()

    def _dispatch(self, msg: MavMessage, v2: bool, now: float) -> None:
        sysid, compid = int(msg.get_srcSystem()), int(msg.get_srcComponent())
        mtype = msg.get_type()
        if mtype == "HEARTBEAT":
            found = self.tracker.identity is None
            t = self.clock.now(now)
            self._events.extend(self.tracker.on_heartbeat(msg, v2, t))
            if found and self.tracker.identity is not None:
                self._on_vehicle_found(now)
        if not self.tracker.is_vehicle(sysid, compid):
            if (sysid, compid) != self.own_ids:
                self.codec.counters.other_systems += 1
                self._check_foreign(msg, sysid, compid, now)
            return
        self.vehicle_frames += 1
        is_clock = mtype in ("ATTITUDE", "SYSTEM_TIME")
        if is_clock and self.clock.observe(int(msg.time_boot_ms), now):
            self.latest_attitude = None
            self._events.append(VehicleRebooted(int(msg.time_boot_ms)))
        t = self.clock.now(now)
        if mtype == "ATTITUDE":
            sample = attitude_sample(msg, now)
            if sample is None:
                self._nonfinite(mtype)
            else:
                newest = self.latest_attitude
                if newest is None or sample.time_boot_ms >= newest.time_boot_ms:
                    self.latest_attitude = sample
                self._events.append(AttitudeReceived(sample))
        elif mtype == "HEARTBEAT":
            self._follow_protocol(v2)
        else:
            self._on_vehicle_message(mtype, msg, now, t)
        self.rates.on_message(mtype, t)
        if self._ops:
            for op_id, op in list(self._ops.items()):
                op.deliver(self, msg, t)
                if op.finished:
                    self._finish(op_id, op, t)

    def _on_vehicle_message(self, mtype: str, msg: MavMessage, now: float, t: float) -> None:
        if mtype == "ATTITUDE_TARGET":
            target = attitude_target_sample(msg, now)
            if target is None:
                self._nonfinite(mtype)
            else:
                self._events.append(AttitudeTargetReceived(target))
        elif mtype == "LOCAL_POSITION_NED":
            local = local_position_sample(msg, now)
            if local is None:
                self._nonfinite(mtype)
            else:
                self._events.append(LocalPositionReceived(local))
        elif mtype == "GLOBAL_POSITION_INT":
            self._events.append(GlobalPositionReceived(global_position_sample(msg, now)))
        elif mtype in _READINESS:
            self.readiness.on_message(mtype, msg)
        elif mtype == "STATUSTEXT":
            line = self.statustext.add(msg, t)
            self._events.append(StatusTextReceived(line.severity, line.text, t))
        elif mtype == "PARAM_VALUE":
            self.params[str(msg.param_id)] = ParamValue(
                str(msg.param_id),
                float(msg.param_value),
                int(msg.param_type),
                int(msg.param_index),
                int(msg.param_count),
            )
        elif mtype == "AUTOPILOT_VERSION":
            self._caps = from_autopilot_version(self._caps, msg)
            self._events.append(CapabilitiesChanged(self._caps))

    def _on_vehicle_found(self, now: float) -> None:
        ident = self.tracker.identity
        assert ident is not None
        self.learn(mavlink2=ident.mavlink2)
        self._follow_protocol(ident.mavlink2)
        if self._cfg.clock_rate_hz > 0:
            self._start(RateOp("SYSTEM_TIME", self._cfg.clock_rate_hz), now)

    def _follow_protocol(self, v2: bool) -> None:
        self.learn(mavlink2=v2)
        if self._cfg.protocol != "auto" or self.codec.signing is not None:
            return
        if self.codec.mavlink1 == v2:
            self.codec.mavlink1 = not v2
            self._events.append(ProtocolChanged(v2))

    def _nonfinite(self, mtype: str) -> None:
        self.codec.counters.nonfinite_telemetry += 1
        self._warn_once(
            f"nonfinite:{mtype}", "nonfinite_telemetry", f"dropped {mtype} with NaN/inf values"
        )

    def _warn_once(self, key: str, kind: str, text: str) -> None:
        if key not in self._warned:
            self._warned.add(key)
            self._events.append(LinkWarning(kind, text))

    def _check_foreign(self, msg: MavMessage, sysid: int, compid: int, now: float) -> None:
        ident = self.tracker.identity
        if ident is None:
            return
        mtype = msg.get_type()
        if mtype == "REQUEST_DATA_STREAM":
            what = f"REQUEST_DATA_STREAM (stream {msg.req_stream_id} at {msg.req_message_rate} Hz)"
        elif mtype == "COMMAND_LONG" and int(msg.command) in _STREAM_COMMANDS:
            what = f"COMMAND_LONG {int(msg.command)} (message {msg.param1:g})"
        else:
            return
        if int(msg.target_system) not in (0, ident.sysid):
            return
        t = self.clock.now(now)
        last = self._foreign_warned.get((sysid, compid))
        if last is not None and t - last < _FOREIGN_WARN_EVERY_S:
            return
        self._foreign_warned[(sysid, compid)] = t
        self._events.append(
            LinkWarning(
                "foreign_request",
                f"system {sysid}/{compid} sent the vehicle {what}: our stream rates may be "
                "overridden (MAVProxy: run it with --streamrate -1)",
            )
        )

    # -- timers ----------------------------------------------------------------------

    def _run_timers(self, now: float) -> None:
        t = self.clock.now(now)
        if t >= self._heartbeat_due:
            self._send_heartbeat()
            self._heartbeat_due = t + self._cfg.heartbeat_period_s
        self._events.extend(self.tracker.check_timeout(t))
        for op_id, op in list(self._ops.items()):
            if op.deadline is not None and op.deadline <= t:
                op.expire(self, t)
                if op.finished:
                    self._finish(op_id, op, t)
        for token, due in list(self._timers.items()):
            if due <= t:
                del self._timers[token]
                self._events.append(TimerFired(token))
        if t >= self._next_rate_check and self.tracker.identity and not self.tracker.lost:
            self._next_rate_check = t + _RATE_CHECK_EVERY_S
            reassert = self._cfg.rate_reassert_interval_s if self._cfg.rate_reassert else None
            events, again = self.rates.check(t, reassert)
            self._events.extend(events)
            for request in again:
                self._start(RateOp(request.message, request.hz), now)

    def _send_heartbeat(self) -> None:
        self._send(
            "HEARTBEAT",
            {
                "type": mavlink2.MAV_TYPE_ONBOARD_CONTROLLER,
                "autopilot": mavlink2.MAV_AUTOPILOT_INVALID,
                "base_mode": 0,
                "custom_mode": 0,
                "system_status": mavlink2.MAV_STATE_ACTIVE,
                "mavlink_version": 3,
            },
        )

    def schedule(self, link_time: float) -> int:
        """A TimerFired(token) event once link time reaches ``link_time``."""
        token = self._new_id()
        self._timers[token] = link_time
        return token

    def cancel(self, token: int) -> None:
        self._timers.pop(token, None)

    # -- operations ------------------------------------------------------------------

    def _new_id(self) -> int:
        self._next_id += 1
        return self._next_id - 1

    def _start(self, op: Operation, now: float) -> int:
        _ = self.target  # raises NotConnectedError before anything is queued
        op_id = self._new_id()
        keys = _exclusive_keys(op)
        busy = any(keys & _exclusive_keys(o) for o in self._ops.values())
        if busy or any(keys & _exclusive_keys(o) for _, o in self._queued):
            self._queued.append((op_id, op))
            return op_id
        self._launch(op_id, op, self.clock.now(now))
        return op_id

    def _launch(self, op_id: int, op: Operation, t: float) -> None:
        self._ops[op_id] = op
        op.start(self, t)
        if op.finished:
            self._finish(op_id, op, t)

    def _finish(self, op_id: int, op: Operation, t: float) -> None:
        self._ops.pop(op_id, None)
        if isinstance(op.value, RateRequest):
            self.rates.expect(op.value, t)
        self._events.append(OperationFinished(op_id, op.kind, op.value, op.error))
        waiting, self._queued = self._queued, []
        for queued_id, queued in waiting:
            keys = _exclusive_keys(queued)
            if any(keys & _exclusive_keys(o) for o in self._ops.values()):
                self._queued.append((queued_id, queued))
            else:
                self._launch(queued_id, queued, t)

    def detect_capabilities(self, now: float) -> int:
        """OperationFinished value: ``Capabilities`` (never an error)."""
        return self._start(CapabilitiesOp(), now)

    def set_mode(self, mode: str | int, now: float) -> int:
        """OperationFinished value: the mode name shown by HEARTBEAT."""
        return self._start(SetModeOp(mode_number(mode)), now)

    def arm(self, now: float, *, force: bool = False) -> int:
        return self._start(ArmOp(True, force=force), now)

    def disarm(self, now: float, *, force: bool = False) -> int:
        return self._start(ArmOp(False, force=force), now)

    def takeoff(self, altitude_m: float, now: float) -> int:
        """GUIDED takeoff to ``altitude_m`` above home, never sent again once the vehicle
        shows it took (``TakeoffOp``); value: the ``CommandAck``, or how it was shown."""
        if not 0.0 < altitude_m < 1000.0:
            raise ValueError(f"takeoff altitude must be in (0, 1000) m, got {altitude_m}")
        return self._start(TakeoffOp(altitude_m, f"takeoff to {altitude_m:g} m"), now)

    def command(self, command: int, params: Sequence[float], now: float, what: str = "") -> int:
        """Any COMMAND_LONG; value: the ``CommandAck`` when accepted."""
        return self._start(CommandOp(command, params, what or f"command {command}"), now)

    def read_params(self, names: Iterable[str], now: float, optional: Iterable[str] = ()) -> int:
        """Value: ``dict[str, ParamValue]``; missing required names fail with ParamError."""
        return self._start(ParamReadOp(names, optional), now)

    def set_param(self, name: str, value: float, now: float) -> int:
        """Value: the echoed ``ParamValue``."""
        known = self.params.get(name)
        param_type = known.param_type if known is not None else mavlink2.MAV_PARAM_TYPE_REAL32
        return self._start(ParamSetOp(name, value, param_type), now)

    def request_rate(self, message: str, hz: float, now: float) -> int:
        """Value: ``RateRequest`` (what was asked, and whether by interval or data stream)."""
        message_id(message)
        return self._start(RateOp(message, hz), now)

    def rate_report(self, now: float) -> dict[str, RateReport]:
        return self.rates.report(self.clock.now(now))

    # -- setpoints (sent at once; refused setpoints raise and send nothing) ------------

    def set_target_limits(self, limits: TargetLimits) -> None:
        self._limits = limits

    @property
    def target_limits(self) -> TargetLimits | None:
        return self._limits

    def attitude_target(
        self,
        time_boot_ms: int,
        roll: float,
        pitch: float,
        yaw: float,
        thrust: float,
        now: float,
    ) -> Frame:
        """SET_ATTITUDE_TARGET answering the ATTITUDE stamped ``time_boot_ms``."""
        return self._guarded(
            "SET_ATTITUDE_TARGET",
            lambda: self._attitude_fields(time_boot_ms, roll, pitch, yaw, thrust),
            now,
        )

    def _attitude_fields(
        self, time_boot_ms: int, roll: float, pitch: float, yaw: float, thrust: float
    ) -> dict[str, Any]:
        limits = self._limits
        if limits is None:
            raise TargetRefusedError("no lean limit set (read ANGLE_MAX, then set_target_limits)")
        check_attitude_target(roll, pitch, yaw, thrust, limits)
        latest = self.latest_attitude
        lag_ms = self._cfg.target_max_lag_s * 1000.0
        if latest is not None and time_boot_ms < latest.time_boot_ms - lag_ms:
            raise StaleTargetError(
                f"attitude target answers the sample at {time_boot_ms} ms but the vehicle "
                f"has already sent {latest.time_boot_ms} ms"
            )
        ts, tc = self.target
        return attitude_target_fields(int(time_boot_ms), roll, pitch, yaw, thrust, ts, tc)

    def timesync(self, ts1: int, now: float) -> Frame:
        """A TIMESYNC request (tc1 0): the vehicle answers with its time in tc1, ts1 echoed."""
        self._wall = now
        return self._send("TIMESYNC", {"tc1": 0, "ts1": ts1})

    def pass_marker(self, time_boot_ms: int, value: int, now: float) -> Frame:
        self._wall = now
        return self._send("NAMED_VALUE_INT", pass_marker_fields(time_boot_ms, value))

    def position_target_local(
        self, x: float, y: float, z: float, yaw: float | None, now: float
    ) -> Frame:
        """Metres NED from the EKF origin; ``yaw`` rad or None (GUIDED only)."""
        ts, tc = self.target
        return self._guarded(
            "SET_POSITION_TARGET_LOCAL_NED",
            lambda: local_ned_fields(self.clock.boot_ms(now), x, y, z, yaw, ts, tc),
            now,
        )

    def position_target_global(
        self, lat: float, lon: float, relative_alt: float, yaw: float | None, now: float
    ) -> Frame:
        """Degrees, metres above home; ``yaw`` rad or None (GUIDED only)."""
        ts, tc = self.target
        boot_ms = self.clock.boot_ms(now)
        return self._guarded(
            "SET_POSITION_TARGET_GLOBAL_INT",
            lambda: global_int_fields(boot_ms, lat, lon, relative_alt, yaw, ts, tc),
            now,
        )

    def _guarded(self, name: str, fields: Callable[[], dict[str, Any]], now: float) -> Frame:
        """Send what ``fields()`` builds; a TargetRefusedError it raises is counted, not sent."""
        self._wall = now
        try:
            built = fields()
        except TargetRefusedError:
            self.codec.counters.targets_refused += 1
            raise
        return self._send(name, built)

    # -- output ----------------------------------------------------------------------

    def _send(self, name: str, fields: dict[str, Any]) -> Frame:
        now = self._wall
        frame = self.codec.encode(self.codec.build(name, **fields), now, self.unix_time(now))
        self._out.append(frame.raw)
        if self.record_frames:
            self._frames.append(frame)
        return frame

    def take_outgoing(self) -> list[bytes]:
        """Frames to write, in order (each one whole MAVLink frame)."""
        out, self._out = self._out, []
        return out

    def take_events(self) -> list[Event]:
        events, self._events = self._events, []
        return events

    def take_frames(self) -> list[Frame]:
        """Every frame received and sent since the last call (``record_frames`` on)."""
        frames, self._frames = self._frames, []
        return frames

    def counters(self) -> LinkCounters:
        return self.codec.counters.snapshot()

    @property
    def vehicle_found(self) -> bool:
        return self.tracker.identity is not None
