"""Firmware profiles: what the simulated autopilot's MAVLink face can and cannot do.

"4.x" is modern ArduCopter (MAVLink 2, signing, SET_ATTITUDE_TARGET, GUIDED_NOGPS, message
intervals, MAV_CMD_DO_SET_MODE / REQUEST_MESSAGE). "solo-3.3" is the stock 3DR Solo
firmware (the APM:Copter V3.3-dev fork in 3drobotics/ardupilot-solo): MAVLink 1 only, no
SET_ATTITUDE_TARGET handler, no GUIDED_NOGPS, SET_MODE only, REQUEST_DATA_STREAM only,
MISSION_ITEM (not _INT), streams from a 50 Hz scheduler, and an AUTOPILOT_VERSION with
capabilities and version 0 (its send_autopilot_version fills in neither).
"""

from __future__ import annotations

from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink

_M = mavlink
_MODES_33 = (
    _M.COPTER_MODE_STABILIZE,
    _M.COPTER_MODE_ALT_HOLD,
    _M.COPTER_MODE_AUTO,
    _M.COPTER_MODE_GUIDED,
    _M.COPTER_MODE_LOITER,
    _M.COPTER_MODE_RTL,
    _M.COPTER_MODE_LAND,
    _M.COPTER_MODE_POSHOLD,
    _M.COPTER_MODE_BRAKE,
)


@dataclass(frozen=True)
class FirmwareProfile:
    name: str
    banner: str
    flight_sw_version: int
    capabilities: int
    mavlink2: bool
    modes: tuple[int, ...]
    set_attitude_target: bool
    do_set_mode: bool
    message_interval: bool  # MAV_CMD_SET/GET_MESSAGE_INTERVAL and MAV_CMD_REQUEST_MESSAGE
    mission_int: bool
    signing: bool
    stream_rate_max: float  # Hz a REQUEST_DATA_STREAM rate can reach
    refused_disarm: int  # COMMAND_ACK result when it will not disarm a flying copter
    # SYS_STATUS's MAV_SYS_STATUS_PREARM_CHECK bit and MAV_CMD_RUN_PREARM_CHECKS (4.x);
    # 3.3 says why only when an arm is refused (or in its periodic "PreArm:" texts)
    prearm_status: bool


def _version(major: int, minor: int, patch: int) -> int:
    official: int = _M.FIRMWARE_VERSION_TYPE_OFFICIAL
    return (major << 24) | (minor << 16) | (patch << 8) | official


ARDUCOPTER_4 = FirmwareProfile(
    name="4.x",
    banner="ArduCopter V4.5.7 (5a2b0e3c)",
    flight_sw_version=_version(4, 5, 7),
    # GCS_MAVLINK_Copter::capabilities() | GCS_MAVLINK::capabilities(), less FTP and
    # terrain, which the simulator does not serve
    capabilities=(
        _M.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
        | _M.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
        | _M.MAV_PROTOCOL_CAPABILITY_MISSION_INT
        | _M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
        | _M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
        | _M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
        | _M.MAV_PROTOCOL_CAPABILITY_FLIGHT_TERMINATION
        | _M.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
        | _M.MAV_PROTOCOL_CAPABILITY_COMPASS_CALIBRATION
        | _M.MAV_PROTOCOL_CAPABILITY_MAVLINK2
        | _M.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
        | _M.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
    ),
    mavlink2=True,
    modes=(*_MODES_33, _M.COPTER_MODE_GUIDED_NOGPS),
    set_attitude_target=True,
    do_set_mode=True,
    message_interval=True,
    mission_int=True,
    signing=True,
    stream_rate_max=400.0,
    refused_disarm=_M.MAV_RESULT_FAILED,
    prearm_status=True,
)

SOLO_33 = FirmwareProfile(
    name="solo-3.3",
    banner="APM:Copter V3.3-dev (d1fbe2e3)",
    flight_sw_version=0,
    capabilities=0,
    mavlink2=False,
    modes=_MODES_33,
    set_attitude_target=False,
    do_set_mode=False,
    message_interval=False,
    mission_int=False,
    signing=False,
    stream_rate_max=50.0,
    refused_disarm=_M.MAV_RESULT_UNSUPPORTED,  # its COMMAND_LONG case falls through
    prearm_status=False,
)

PROFILES = {p.name: p for p in (ARDUCOPTER_4, SOLO_33)}
