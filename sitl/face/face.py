"""The vehicle's MAVLink face: messages in (with the vehicle time), messages out. Sans-IO.

One class per protocol concern does the work (mode_arming, commands, param_protocol,
mission_protocol, streams, guided_input, telemetry); this routes messages to them, keeps
each link's streams, and publishes what is due at each loop tick. The links themselves
(codecs, sockets) belong to the caller; a link here is just an integer.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl.face.codec import Keyring
from sitl.face.commands import Commands
from sitl.face.guided_input import GuidedInput
from sitl.face.mission_protocol import MissionProtocol
from sitl.face.mode_arming import ModeArming
from sitl.face.outbox import Message, Outbox
from sitl.face.param_protocol import ParamProtocol
from sitl.face.streams import DATA_STREAMS, LinkStreams, stream_interval_us
from sitl.face.telemetry import Telemetry
from sitl.firmware import FirmwareProfile
from sitl.params import ParamStore
from sitl.vehicle.vehicle import Vehicle

M = mavlink
PASS_MARKER = "ILC_PASS"
_ATTITUDE = M.MAVLINK_MSG_ID_ATTITUDE
_MISSION = {
    "MISSION_COUNT",
    "MISSION_ITEM",
    "MISSION_ITEM_INT",
    "MISSION_REQUEST_LIST",
    "MISSION_REQUEST",
    "MISSION_REQUEST_INT",
    "MISSION_CLEAR_ALL",
    "MISSION_SET_CURRENT",
}


class VehicleFace:
    def __init__(
        self,
        vehicle: Vehicle,
        params: ParamStore,
        firmware: FirmwareProfile,
        *,
        sysid: int,
        keyring: Keyring,
        on_pass: Callable[[int, int], None] | None = None,
    ) -> None:
        self.vehicle = vehicle
        self.params = params
        self.firmware = firmware
        self.sysid = sysid
        self.compid = M.MAV_COMP_ID_AUTOPILOT1
        self.keyring = keyring
        self.outbox = Outbox()
        self.telemetry = Telemetry(vehicle, firmware)
        self.mode_arming = ModeArming(vehicle, firmware, self.outbox, self.telemetry)
        self.commands = Commands(self)
        self.param_protocol = ParamProtocol(params, self.outbox)
        self.missions = MissionProtocol(vehicle, firmware, self.outbox)
        self.guided = GuidedInput(vehicle, firmware)
        self.streams: dict[int, LinkStreams] = {}
        self.counts: Counter[str] = Counter()
        self.on_pass = on_pass
        self.handlers: dict[str, Callable[[int, Message, int], None]] = {
            "HEARTBEAT": self._heartbeat,
            "SET_MODE": lambda link, m, now: self.mode_arming.handle_set_mode(link, m),
            "COMMAND_LONG": lambda link, m, now: self.commands.handle(link, m),
            "COMMAND_INT": lambda link, m, now: self.commands.handle(link, m),
            "PARAM_REQUEST_LIST": self._param_list,
            "PARAM_REQUEST_READ": lambda link, m, now: self.param_protocol.request_read(link, m),
            "PARAM_SET": lambda link, m, now: self.param_protocol.set(link, m),
            "REQUEST_DATA_STREAM": self._request_data_stream,
            "NAMED_VALUE_INT": self._named_value_int,
            **{name: self.missions.handle for name in _MISSION},
        }
        for name in ("SET_POSITION_TARGET_LOCAL_NED", "SET_POSITION_TARGET_GLOBAL_INT"):
            self.handlers[name] = lambda link, m, now: self.guided.set_position_target(m)
        if firmware.set_attitude_target:
            self.handlers["SET_ATTITUDE_TARGET"] = lambda link, m, now: (
                self.guided.set_attitude_target(m)
            )
        else:
            self.handlers["SET_ATTITUDE_TARGET"] = self._unsupported_target
        if firmware.mavlink2:
            self.handlers["TIMESYNC"] = self._timesync
            self.handlers["SETUP_SIGNING"] = self._setup_signing

    # ---- links --------------------------------------------------------------------------

    def add_link(self, link: int) -> None:
        """A new link hears a heartbeat at once (the clock may be holding for a client)."""
        ls = LinkStreams()
        ls.next_heartbeat = (self.vehicle.time_us // 1_000_000 + 1) * 1_000_000
        self.streams[link] = ls
        self.outbox.to(link, self.telemetry.heartbeat())

    def remove_link(self, link: int) -> None:
        self.streams.pop(link, None)

    def link_streams(self, link: int) -> LinkStreams:
        return self.streams[link]

    # ---- input --------------------------------------------------------------------------

    def for_us(self, msg: Message) -> bool:
        target = getattr(msg, "target_system", None)
        return target is None or target in (0, self.sysid)

    def handle(self, link: int, msg: Message, now_us: int) -> None:
        kind = msg.get_type()
        if not self.for_us(msg):
            self.counts["not_for_us"] += 1
            return
        handler = self.handlers.get(kind)
        if handler is None:
            self.counts["unhandled"] += 1
            return
        self.counts[kind] += 1
        handler(link, msg, now_us)

    def _heartbeat(self, link: int, msg: Message, now_us: int) -> None:
        if msg.get_srcSystem() == int(self.params["SYSID_MYGCS"]):
            self.counts["gcs_heartbeats"] += 1

    def _param_list(self, link: int, msg: Message, now_us: int) -> None:
        self.send_banner(link)  # ArduPilot sends its banner when the list is requested
        self.param_protocol.request_list(link)

    def _request_data_stream(self, link: int, msg: Message, now_us: int) -> None:
        ids = DATA_STREAMS.get(msg.req_stream_id)
        if msg.req_stream_id == M.MAV_DATA_STREAM_ALL:
            ids = tuple(i for group in DATA_STREAMS.values() for i in group)
        if ids is None:
            return
        rate = msg.req_message_rate if msg.start_stop else 0
        us = stream_interval_us(rate, self.firmware.stream_rate_max)
        if us:
            us = max(us, self.vehicle.tick_us)
        ls = self.streams[link]
        for msg_id in ids:
            ls.set_interval(msg_id, us, now_us)

    def _named_value_int(self, link: int, msg: Message, now_us: int) -> None:
        name = msg.name.decode("ascii", "replace") if isinstance(msg.name, bytes) else msg.name
        if name.rstrip("\x00") != PASS_MARKER:
            return
        t0_us = msg.time_boot_ms * 1000 if msg.time_boot_ms > 0 else now_us
        if msg.value >= 0:
            self.vehicle.begin_pass(msg.value, t0_us)
        else:
            self.vehicle.end_pass()
        if self.on_pass is not None:
            self.on_pass(msg.value, t0_us)

    def _unsupported_target(self, link: int, msg: Message, now_us: int) -> None:
        self.guided.counts["unsupported"] += 1

    def _timesync(self, link: int, msg: Message, now_us: int) -> None:
        if msg.tc1 == 0:
            self.outbox.to(link, M.MAVLink_timesync_message(now_us * 1000, msg.ts1))

    def _setup_signing(self, link: int, msg: Message, now_us: int) -> None:
        key = bytes(msg.secret_key)
        self.keyring.set(None if not any(key) else key)
        self.counts["signing_setups"] += 1

    # ---- output -------------------------------------------------------------------------

    def send_banner(self, link: int) -> None:
        text = Telemetry.statustext
        self.outbox.to(link, text(M.MAV_SEVERITY_INFO, self.firmware.banner))
        self.outbox.to(link, text(M.MAV_SEVERITY_INFO, "Frame: QUAD/X"))

    def publish(self, now_us: int) -> bool:
        """Everything due at this tick; True if ATTITUDE went out (a lockstep sample)."""
        v = self.vehicle
        out = self.outbox
        tel = self.telemetry
        if v.texts:
            for severity, text in v.texts:
                out.all(Telemetry.statustext(severity, text))
            v.texts.clear()
        if v.mission_events:
            for kind, seq in v.mission_events:
                if kind == "current":
                    out.all(tel.mission_current())
                else:
                    out.all(tel.mission_item_reached(seq))
            v.mission_events.clear()
        if v.home_changed:
            v.home_changed = False
            out.all(tel.home_position())  # Copter::set_home sends it to every GCS
        self.missions.update(now_us)
        sample = False
        built: dict[int, Message] = {}
        due: list[int] = []
        for link, ls in self.streams.items():
            if ls.heartbeat_due(now_us):
                hb = built.get(0) or built.setdefault(0, tel.heartbeat())
                out.to(link, hb)
            if now_us < ls.next_any:
                continue
            due.clear()
            ls.due(now_us, due)
            for msg_id in due:
                msg = built.get(msg_id)
                if msg is None:
                    msg = built[msg_id] = tel.builders[msg_id]()
                    if msg is None:  # HOME_POSITION before home is set
                        continue
                out.to(link, msg)
                if msg_id == _ATTITUDE:
                    sample = True
        return sample
