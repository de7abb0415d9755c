"""COMMAND_LONG and COMMAND_INT: the commands ArduCopter handles, with its ACK results.

Each handler returns a MAV_RESULT; the COMMAND_ACK goes back to the sender's link with
the sender's ids. Commands the firmware profile lacks are MAV_RESULT_UNSUPPORTED, as an
unknown command is on ArduPilot (the stock Solo 3.3 has no DO_SET_MODE, message intervals
or REQUEST_MESSAGE, and takes COMMAND_INT only for DO_SET_ROI).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl.face import results
from sitl.face.guided_input import global_alt
from sitl.face.outbox import Message
from sitl.face.streams import HEARTBEAT_US
from sitl.face.telemetry import Telemetry
from sitl.vehicle.geo import Location

if TYPE_CHECKING:
    from sitl.face.face import VehicleFace

M = mavlink
# ArduPilot's Location holds altitude in int32 cm (AP_Common/Location.h): farther is refused,
# and HOME_POSITION's int32 mm could not carry it.
LOCATION_ALT_MAX_M = 83000.0


@dataclass(frozen=True)
class Command:
    """A command with its seven parameters; x and y are COMMAND_INT's integer lat/lon."""

    command: int
    params: tuple[float, float, float, float, float, float, float]
    frame: int
    is_int: bool
    link: int


Handler = Callable[[Command], int]


def as_int(x: float, default: int = -1) -> int:
    """A float parameter used as an integer; NaN or infinity is ``default`` (never raises,
    where ArduPilot's C cast would give garbage)."""
    return int(x) if math.isfinite(x) and abs(x) < 2**63 else default


class Commands:
    def __init__(self, face: VehicleFace) -> None:
        self.face = face
        fw = face.firmware
        table: dict[int, Handler] = {
            M.MAV_CMD_COMPONENT_ARM_DISARM: self.arm_disarm,
            M.MAV_CMD_NAV_TAKEOFF: self.takeoff,
            M.MAV_CMD_NAV_LAND: self.mode_command(M.COPTER_MODE_LAND),
            M.MAV_CMD_NAV_RETURN_TO_LAUNCH: self.mode_command(M.COPTER_MODE_RTL),
            M.MAV_CMD_NAV_LOITER_UNLIM: self.mode_command(M.COPTER_MODE_LOITER),
            M.MAV_CMD_MISSION_START: self.mission_start,
            M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: self.autopilot_capabilities,
            M.MAV_CMD_DO_SET_HOME: self.set_home,
            M.MAV_CMD_DO_CHANGE_SPEED: self.change_speed,
            M.MAV_CMD_DO_SEND_BANNER: self.send_banner,
        }
        if fw.do_set_mode:
            table[M.MAV_CMD_DO_SET_MODE] = self.do_set_mode
        if fw.message_interval:
            table[M.MAV_CMD_SET_MESSAGE_INTERVAL] = self.set_message_interval
            table[M.MAV_CMD_GET_MESSAGE_INTERVAL] = self.get_message_interval
            table[M.MAV_CMD_REQUEST_MESSAGE] = self.request_message
            table[M.MAV_CMD_GET_HOME_POSITION] = self.get_home_position
            table[M.MAV_CMD_REQUEST_PROTOCOL_VERSION] = self.protocol_version
            table[M.MAV_CMD_DO_FLIGHTTERMINATION] = self.flight_termination
            table[M.MAV_CMD_DO_REPOSITION] = self.reposition
        if fw.prearm_status:
            table[M.MAV_CMD_RUN_PREARM_CHECKS] = self.run_prearm_checks
        self.table = table
        self.replies: list[Message] = []
        self.int_commands = set(table) if fw.mission_int else {M.MAV_CMD_DO_SET_ROI}
        self.long_only = {M.MAV_CMD_DO_REPOSITION}  # ArduPilot takes it as COMMAND_INT only

    # ---- dispatch -------------------------------------------------------------------------

    def handle(self, link: int, msg: Message) -> None:
        is_int = msg.get_type() == "COMMAND_INT"
        if is_int:
            params = (
                msg.param1,
                msg.param2,
                msg.param3,
                msg.param4,
                float(msg.x),
                float(msg.y),
                msg.z,
            )
            frame = msg.frame
        else:
            params = (
                msg.param1,
                msg.param2,
                msg.param3,
                msg.param4,
                msg.param5,
                msg.param6,
                msg.param7,
            )
            # GCS_MAVLINK_Copter::mav_frame_for_command_long: takeoff is relative altitude
            frame = M.MAV_FRAME_GLOBAL_RELATIVE_ALT
        cmd = Command(msg.command, params, frame, is_int, link)
        handler = self.table.get(msg.command)
        if (
            handler is None
            or (is_int and msg.command not in self.int_commands)
            or (not is_int and msg.command in self.long_only)
        ):
            result = results.UNSUPPORTED
        else:
            result = handler(cmd)
        # the answer first, then what was asked for (ArduPilot queues the latter)
        replies, self.replies = self.replies, []
        self.face.outbox.to(
            link,
            M.MAVLink_command_ack_message(
                msg.command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()
            ),
        )
        for reply in replies:
            self.face.outbox.to(link, reply)

    def refuse(self, text: str) -> None:
        self.face.outbox.all(Telemetry.statustext(M.MAV_SEVERITY_WARNING, text))

    # ---- handlers ---------------------------------------------------------------------

    def arm_disarm(self, c: Command) -> int:
        return self.face.mode_arming.arm_disarm(c.params[0], c.params[1])

    def do_set_mode(self, c: Command) -> int:
        return self.face.mode_arming.set_mode(as_int(c.params[0]), as_int(c.params[1]))

    def mode_command(self, mode: int) -> Handler:
        def handler(c: Command) -> int:
            return self.face.mode_arming.set_mode(M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode)

        return handler

    def takeoff(self, c: Command) -> int:
        if not math.isfinite(c.params[6]):
            self.refuse("Takeoff: altitude is not a number")
            return results.DENIED
        if c.frame != M.MAV_FRAME_GLOBAL_RELATIVE_ALT:
            self.refuse("Takeoff: frame must be MAV_FRAME_GLOBAL_RELATIVE_ALT")
            return results.DENIED
        reason = self.face.vehicle.try_takeoff(c.params[6])
        if reason is not None:
            self.refuse(reason)
            return results.FAILED
        return results.ACCEPTED

    def mission_start(self, c: Command) -> int:
        if self.face.firmware.mission_int and (c.params[0] != 0 or c.params[1] != 0):
            self.refuse("Mission start: first/last item not supported")
            return results.DENIED
        v = self.face.vehicle
        result = self.face.mode_arming.set_mode(
            M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, M.COPTER_MODE_AUTO
        )
        if result == results.ACCEPTED:
            v.auto_armed = True
        return result

    def autopilot_capabilities(self, c: Command) -> int:
        if c.params[0] != 1.0:
            return results.FAILED
        self.replies.append(self.face.telemetry.autopilot_version())
        return results.ACCEPTED

    def set_home(self, c: Command) -> int:
        v = self.face.vehicle
        if not v.boot.home_ready(v.time_us):
            return results.FAILED  # Copter::set_home: no EKF origin yet
        if c.params[0] == 1.0:
            v.set_home(v.location())
        elif not all(math.isfinite(p) for p in c.params[4:]):
            self.refuse("Set home: location invalid")
            return results.FAILED
        else:
            lat, lon = c.params[4], c.params[5]
            if c.is_int:
                lat, lon = lat * 1e-7, lon * 1e-7
            valid = -90 <= lat <= 90 and -180 <= lon <= 180 and (lat != 0 or lon != 0)
            if not (valid and abs(c.params[6]) <= LOCATION_ALT_MAX_M):
                self.refuse("Set home: location invalid")
                return results.FAILED
            v.set_home(Location(lat, lon, c.params[6]))
        return results.ACCEPTED

    def change_speed(self, c: Command) -> int:
        """Until the next mode change, as wp_nav's speed is on ArduCopter."""
        kind, speed = as_int(c.params[0]), c.params[1]
        if not speed > 0 or kind not in (0, 1, 2, 3):
            return results.DENIED
        key = {0: "horizontal", 1: "horizontal", 2: "up", 3: "down"}[kind]
        self.face.vehicle.speed_overrides[key] = speed
        return results.ACCEPTED

    def send_banner(self, c: Command) -> int:
        self.face.send_banner(c.link)
        return results.ACCEPTED

    def set_message_interval(self, c: Command) -> int:
        msg_id, interval = as_int(c.params[0]), c.params[1]
        face = self.face
        if not math.isfinite(interval):
            return results.DENIED
        if msg_id not in face.telemetry.builders or msg_id == M.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            self.refuse(f"No ap_message for mavlink id ({msg_id})")
            return results.DENIED
        if msg_id == M.MAVLINK_MSG_ID_HEARTBEAT:  # 0 is its default 1 Hz, -1 stops it
            us = HEARTBEAT_US if interval == 0 else max(int(interval), face.vehicle.tick_us)
            streams = face.link_streams(c.link)
            streams.set_heartbeat_interval(0 if interval < 0 else us, face.vehicle.time_us)
            return results.ACCEPTED
        # -1 disables, 0 is the default rate (0 for every stream here)
        us = 0 if interval <= 0 else max(int(interval), face.vehicle.tick_us)
        face.link_streams(c.link).set_interval(msg_id, us, face.vehicle.time_us)
        return results.ACCEPTED

    def get_message_interval(self, c: Command) -> int:
        msg_id = as_int(c.params[0])
        if msg_id not in self.face.telemetry.builders:
            return results.DENIED
        if msg_id == M.MAVLINK_MSG_ID_HEARTBEAT:
            us = self.face.link_streams(c.link).heartbeat_us
        else:
            us = self.face.link_streams(c.link).interval_us.get(msg_id, 0)
        self.replies.append(M.MAVLink_message_interval_message(msg_id, us if us else -1))
        return results.ACCEPTED

    def request_message(self, c: Command) -> int:
        msg_id = as_int(c.params[0])
        builder = self.face.telemetry.builders.get(msg_id)
        if builder is None:
            return results.FAILED
        msg = builder()
        if msg is not None:  # HOME_POSITION before home is set: accepted, nothing sent
            self.replies.append(msg)
        return results.ACCEPTED

    def get_home_position(self, c: Command) -> int:
        msg = self.face.telemetry.home_position()
        if msg is None:
            return results.FAILED
        self.replies.append(msg)
        return results.ACCEPTED

    def run_prearm_checks(self, c: Command) -> int:
        """GCS_MAVLINK::handle_command_run_prearm_checks: the failing checks as STATUSTEXT,
        queued for the next telemetry slot as ArduPilot's are."""
        v = self.face.vehicle
        if v.armed:
            return results.TEMPORARILY_REJECTED
        for text in v.prearm_failures():
            v.text(M.MAV_SEVERITY_CRITICAL, f"PreArm: {text}")
        return results.ACCEPTED

    def protocol_version(self, c: Command) -> int:
        self.replies.append(M.MAVLink_protocol_version_message(200, 100, 200, [0] * 8, [0] * 8))
        return results.ACCEPTED

    def reposition(self, c: Command) -> int:
        """GCS_MAVLINK_Copter::handle_command_int_do_reposition."""
        v = self.face.vehicle
        lat, lon = c.params[4] * 1e-7, c.params[5] * 1e-7
        if not (-90 <= lat <= 90 and -180 <= lon <= 180) or not math.isfinite(c.params[6]):
            return results.DENIED
        change_mode = as_int(c.params[1]) & M.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE
        g = v.guided_mode()
        if g is None or g.number != M.COPTER_MODE_GUIDED:
            if not change_mode:
                self.refuse("Reposition: not in GUIDED")
                return results.DENIED
            result = self.face.mode_arming.set_mode(
                M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, M.COPTER_MODE_GUIDED
            )
            if result != results.ACCEPTED:
                return result
            g = v.guided_mode()
            assert g is not None
        ne = v.origin.ne_to(Location(lat, lon, 0.0))
        yaw = None if math.isnan(c.params[3]) else math.radians(c.params[3])
        g.set_position(v, ne, global_alt(v, c.frame, c.params[6]), yaw)
        return results.ACCEPTED

    def flight_termination(self, c: Command) -> int:
        if c.params[0] > 0.5:
            self.face.vehicle.disarm("Flight terminated")
            return results.ACCEPTED
        return results.FAILED
