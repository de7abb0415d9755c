"""Message streams per link: MAV_CMD_SET_MESSAGE_INTERVAL and REQUEST_DATA_STREAM.

Like ArduPilot, rates are per channel (per link) and a telemetry stream starts at rate 0:
a client must ask. HEARTBEAT goes out at 1 Hz on every link unless that link asks for
another interval (ArduPilot 4.x schedules it as any other message: SET_MESSAGE_INTERVAL
sets it, 0 restores the 1 Hz, -1 stops it). Emission times
sit on a grid of the interval since boot (docs/link.md: 10 ms and 20 ms periods exact),
quantised to the loop tick.
"""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink

M = mavlink
HEARTBEAT_US = 1_000_000
NEVER = 2**62

# ArduCopter's stream groups (GCS_MAVLink_Copter.cpp STREAM_*), as far as the sim builds them
DATA_STREAMS: dict[int, tuple[int, ...]] = {
    M.MAV_DATA_STREAM_RAW_SENSORS: (),
    M.MAV_DATA_STREAM_EXTENDED_STATUS: (
        M.MAVLINK_MSG_ID_SYS_STATUS,
        M.MAVLINK_MSG_ID_MISSION_CURRENT,
        M.MAVLINK_MSG_ID_GPS_RAW_INT,
    ),
    M.MAV_DATA_STREAM_RC_CHANNELS: (),
    M.MAV_DATA_STREAM_RAW_CONTROLLER: (),
    M.MAV_DATA_STREAM_POSITION: (
        M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
        M.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
    ),
    M.MAV_DATA_STREAM_EXTRA1: (M.MAVLINK_MSG_ID_ATTITUDE,),
    M.MAV_DATA_STREAM_EXTRA2: (M.MAVLINK_MSG_ID_VFR_HUD,),
    M.MAV_DATA_STREAM_EXTRA3: (
        M.MAVLINK_MSG_ID_SYSTEM_TIME,
        M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,
        M.MAVLINK_MSG_ID_EKF_STATUS_REPORT,
    ),
}


class LinkStreams:
    """The intervals one link asked for and when each message is next due."""

    def __init__(self) -> None:
        self.interval_us: dict[int, int] = {}
        self.next_due: dict[int, int] = {}
        self.next_any = NEVER
        self.next_heartbeat = 0
        self.heartbeat_us = HEARTBEAT_US  # 0: stopped (SET_MESSAGE_INTERVAL -1)

    def set_interval(self, msg_id: int, interval_us: int, now_us: int) -> None:
        if interval_us <= 0:
            self.interval_us.pop(msg_id, None)
            self.next_due.pop(msg_id, None)
        else:
            self.interval_us[msg_id] = interval_us
            # input arrives after the tick at ``now_us`` was published: start at the next
            self.next_due[msg_id] = (now_us // interval_us + 1) * interval_us
        self.next_any = min(self.next_due.values(), default=NEVER)

    def due(self, now_us: int, out: list[int]) -> None:
        """Append the messages due at ``now_us`` and schedule their next emission."""
        if now_us < self.next_any:
            return
        nxt = NEVER
        for msg_id, at in self.next_due.items():
            if now_us >= at:
                out.append(msg_id)
                interval = self.interval_us[msg_id]
                at += interval  # noqa: PLW2901
                if at <= now_us:  # the tick is coarser than the interval: skip ahead
                    at = (now_us // interval + 1) * interval  # noqa: PLW2901
                self.next_due[msg_id] = at
            nxt = min(nxt, at)
        self.next_any = nxt

    def set_heartbeat_interval(self, interval_us: int, now_us: int) -> None:
        self.heartbeat_us = max(0, interval_us)
        if self.heartbeat_us:
            self.next_heartbeat = (now_us // self.heartbeat_us + 1) * self.heartbeat_us
        else:
            self.next_heartbeat = NEVER

    def heartbeat_due(self, now_us: int) -> bool:
        if now_us < self.next_heartbeat or not self.heartbeat_us:
            return False
        self.next_heartbeat = (now_us // self.heartbeat_us + 1) * self.heartbeat_us
        return True


def stream_interval_us(rate_hz: float, max_hz: float) -> int:
    """REQUEST_DATA_STREAM's integer rate as an interval, capped by the scheduler."""
    if rate_hz <= 0:
        return 0
    return round(1e6 / min(rate_hz, max_hz))
