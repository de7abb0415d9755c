"""Telemetry messages built from the vehicle's measurement, as ArduCopter fills them in.

Every builder reads the same measured state (``Vehicle.sense``), so ATTITUDE, the position
messages and VFR_HUD agree with each other and with what the vehicle's own loops used.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl.face.outbox import Message
from sitl.firmware import FirmwareProfile
from sitl.vehicle.vehicle import Vehicle
from solo_ilc.link.quaternion import from_euler

M = mavlink
_POS_CONTROL_MODES = {
    M.COPTER_MODE_AUTO,
    M.COPTER_MODE_LOITER,
    M.COPTER_MODE_RTL,
    M.COPTER_MODE_LAND,
    M.COPTER_MODE_POSHOLD,
    M.COPTER_MODE_BRAKE,
}
_SENSORS = (
    M.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | M.MAV_SYS_STATUS_SENSOR_3D_MAG
    | M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | M.MAV_SYS_STATUS_SENSOR_GPS
    | M.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
    | M.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | M.MAV_SYS_STATUS_SENSOR_YAW_POSITION
    | M.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
    | M.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
    | M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | M.MAV_SYS_STATUS_AHRS
    | M.MAV_SYS_STATUS_SENSOR_BATTERY
)
# ArduPilot reports its pre-arm state in SYS_STATUS (GCS_MAVLINK::send_sys_status)
_PREARM = M.MAV_SYS_STATUS_PREARM_CHECK
_BATTERY_MV = 16200


def _cdeg_heading(yaw: float) -> int:
    return round(math.degrees(yaw) * 100.0) % 36000


class Telemetry:
    def __init__(
        self,
        vehicle: Vehicle,
        firmware: FirmwareProfile,
        unix_clock: Callable[[], float] = time.time,
    ) -> None:
        self.v = vehicle
        self.fw = firmware
        self.unix_at_boot = unix_clock()
        self.builders: dict[int, Callable[[], Message]] = {
            M.MAVLINK_MSG_ID_HEARTBEAT: self.heartbeat,
            M.MAVLINK_MSG_ID_ATTITUDE: self.attitude,
            M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: self.attitude_quaternion,
            M.MAVLINK_MSG_ID_ATTITUDE_TARGET: self.attitude_target,
            M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: self.global_position_int,
            M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: self.local_position_ned,
            M.MAVLINK_MSG_ID_GPS_RAW_INT: self.gps_raw_int,
            M.MAVLINK_MSG_ID_VFR_HUD: self.vfr_hud,
            M.MAVLINK_MSG_ID_SYS_STATUS: self.sys_status,
            M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: self.extended_sys_state,
            M.MAVLINK_MSG_ID_SYSTEM_TIME: self.system_time,
            M.MAVLINK_MSG_ID_HOME_POSITION: self.home_position,
            M.MAVLINK_MSG_ID_EKF_STATUS_REPORT: self.ekf_status_report,
            M.MAVLINK_MSG_ID_MISSION_CURRENT: self.mission_current,
            M.MAVLINK_MSG_ID_AUTOPILOT_VERSION: self.autopilot_version,
        }
        self.comm_errors: Callable[[], int] = lambda: 0  # bad frames, from the link layer

    @property
    def time_boot_ms(self) -> int:
        return self.v.time_us // 1000

    def heartbeat(self) -> Message:
        v = self.v
        base = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | M.MAV_MODE_FLAG_STABILIZE_ENABLED
        base |= M.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
        g = v.guided_mode()
        if v.mode.number in _POS_CONTROL_MODES or (
            g is not None and g.submode != "angle" and v.mode.number == M.COPTER_MODE_GUIDED
        ):
            base |= M.MAV_MODE_FLAG_GUIDED_ENABLED
        if v.armed:
            base |= M.MAV_MODE_FLAG_SAFETY_ARMED
        status = M.MAV_STATE_STANDBY if v.land_complete else M.MAV_STATE_ACTIVE
        return M.MAVLink_heartbeat_message(
            M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_ARDUPILOTMEGA, base, v.mode.number, status, 3
        )

    def attitude(self) -> Message:
        v = self.v
        y1, y2 = v.y1, v.y2
        return M.MAVLink_attitude_message(
            self.time_boot_ms, y1[0], y1[1], y1[2], y2[0], y2[1], y2[2]
        )

    def attitude_quaternion(self) -> Message:
        v = self.v
        q = from_euler(*v.y1)
        y2 = v.y2
        return M.MAVLink_attitude_quaternion_message(
            self.time_boot_ms, q[0], q[1], q[2], q[3], y2[0], y2[1], y2[2]
        )

    def attitude_target(self) -> Message:
        """GCS_MAVLINK_Copter::send_attitude_target: the controller's target, type_mask 0."""
        v = self.v
        att, rate = v.attitude_target()
        return M.MAVLink_attitude_target_message(
            self.time_boot_ms, 0, list(from_euler(*att)), rate[0], rate[1], rate[2], v.throttle
        )

    def global_position_int(self) -> Message:
        v = self.v
        loc = v.location()
        vn, ve = v.vel_ne
        return M.MAVLink_global_position_int_message(
            self.time_boot_ms,
            loc.lat_e7,
            loc.lon_e7,
            round(loc.alt * 1000.0),
            round((loc.alt - v.home.alt) * 1000.0),
            round(vn * 100.0),
            round(ve * 100.0),
            round(-v.climb_rate * 100.0),
            _cdeg_heading(v.y1[2]),
        )

    def local_position_ned(self) -> Message:
        v = self.v
        vn, ve = v.vel_ne
        return M.MAVLink_local_position_ned_message(
            self.time_boot_ms, v.ne[0], v.ne[1], -v.alt, vn, ve, -v.climb_rate
        )

    def gps_raw_int(self) -> Message:
        v = self.v
        loc = v.location()
        vn, ve = v.vel_ne
        speed = math.hypot(vn, ve)
        cog = round(math.degrees(math.atan2(ve, vn)) * 100.0) % 36000 if speed > 0.2 else 0
        fix = v.boot.gps_fix(v.time_us)
        locked = fix >= M.GPS_FIX_TYPE_3D_FIX
        return M.MAVLink_gps_raw_int_message(
            v.time_us,
            fix,
            loc.lat_e7 if locked else 0,
            loc.lon_e7 if locked else 0,
            round(loc.alt * 1000.0) if locked else 0,
            70 if locked else 9999,
            110 if locked else 9999,
            round(speed * 100.0),
            cog,
            14 if locked else 0,
        )

    def ekf_status_report(self) -> Message:
        """EKF_STATUS_REPORT as EKF3 fills it in: its flags follow the boot, the variances
        are a settled filter's."""
        v = self.v
        flags = v.boot.ekf_flags(v.time_us)
        var = 0.02 if flags & M.EKF_ATTITUDE else 0.0
        return M.MAVLink_ekf_status_report_message(flags, var, var, var, var, 0.0, 0.0)

    def vfr_hud(self) -> Message:
        v = self.v
        speed = math.hypot(*v.vel_ne)
        heading = round(math.degrees(v.y1[2])) % 360
        return M.MAVLink_vfr_hud_message(
            speed, speed, heading, round(v.throttle * 100.0), v.location().alt, v.climb_rate
        )

    def sys_status(self) -> Message:
        v = self.v
        current = round((0.5 + 30.0 * v.throttle) * 100.0)  # cA
        present = _SENSORS | _PREARM if self.fw.prearm_status else _SENSORS
        health = present
        if not v.boot.attitude_valid(v.time_us):
            health &= ~M.MAV_SYS_STATUS_AHRS
        if v.boot.gps_fix(v.time_us) < M.GPS_FIX_TYPE_3D_FIX:
            health &= ~M.MAV_SYS_STATUS_SENSOR_GPS
        if v.prearm_failures():
            health &= ~_PREARM  # (a no-op where the firmware does not report it)
        return M.MAVLink_sys_status_message(
            present,
            present,
            health,
            150,
            _BATTERY_MV,
            current,
            95,
            0,
            min(self.comm_errors(), 65535),
            0,
            0,
            0,
            0,
        )

    def extended_sys_state(self) -> Message:
        v = self.v
        if v.land_complete:
            landed = M.MAV_LANDED_STATE_ON_GROUND
        elif v.mode.is_taking_off:
            landed = M.MAV_LANDED_STATE_TAKEOFF
        elif v.mode.is_landing:
            landed = M.MAV_LANDED_STATE_LANDING
        else:
            landed = M.MAV_LANDED_STATE_IN_AIR
        return M.MAVLink_extended_sys_state_message(M.MAV_VTOL_STATE_UNDEFINED, landed)

    def system_time(self) -> Message:
        unix_us = int((self.unix_at_boot + self.v.time_us * 1e-6) * 1e6)
        return M.MAVLink_system_time_message(unix_us, self.time_boot_ms)

    def home_position(self) -> Message | None:
        """None until home is set: ArduPilot sends no HOME_POSITION before."""
        v = self.v
        if not v.home_set:
            return None
        h = v.home
        n, e = v.origin.ne_to(h)
        return M.MAVLink_home_position_message(
            h.lat_e7,
            h.lon_e7,
            round(h.alt * 1000.0),
            n,
            e,
            -(h.alt - v.origin.alt),
            [1.0, 0.0, 0.0, 0.0],
            0.0,
            0.0,
            0.0,
            v.time_us,
        )

    def mission_current(self) -> Message:
        v = self.v
        return M.MAVLink_mission_current_message(v.mission_current, len(v.mission))

    def mission_item_reached(self, seq: int) -> Message:
        return M.MAVLink_mission_item_reached_message(seq)

    def autopilot_version(self) -> Message:
        fw = self.fw
        custom = list(fw.banner.split("(")[-1].rstrip(")").encode()[:8].ljust(8, b"\0"))
        if fw.flight_sw_version == 0:
            custom = [0] * 8  # the stock Solo firmware sends its buffers unfilled
        return M.MAVLink_autopilot_version_message(
            fw.capabilities,
            fw.flight_sw_version,
            0,
            0,
            0,
            custom,
            [0] * 8,
            [0] * 8,
            0,
            0,
            0,
            [0] * 18,
        )

    @staticmethod
    def statustext(severity: int, text: str) -> Message:
        return M.MAVLink_statustext_message(severity, text.encode("ascii", "replace")[:50])
