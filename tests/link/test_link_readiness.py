"""The vehicle's readiness to arm, from its own reports, and which of its refusals clear by
themselves: the texts are ArduCopter's (AP_Arming.cpp, AP_Arming_Copter.cpp, mode.cpp)."""

from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from solo_ilc.link.readiness import ReadinessTracker, clears_by_itself, is_prearm_text, reason

M = mavlink2

CLEARS = [
    "PreArm: System not initialised",
    "Arm: Accels inconsistent",
    "PreArm: Gyros inconsistent",
    "PreArm: EKF attitude is bad",
    "Arm: AHRS: waiting for home",
    "PreArm: AHRS: EKF3 not started",
    "PreArm: GPS 1: Bad fix",
    "PreArm: Need 3D Fix",  # ArduCopter 3.x
    "PreArm: Need Position Estimate",
    "PreArm: GPS glitching",
    "Mode change to GUIDED failed: requires position",
]
STAYS = [
    "Arm: Throttle too high",
    "Arm: Throttle (RC3) is not neutral",
    "PreArm: Hardware safety switch",
    "Arm: Safety Switch",
    "PreArm: Gyros not calibrated",
    "PreArm: 3D Accel calibration needed",
    "PreArm: Accels calibrated requires reboot",
    "PreArm: Check FS_THR_VALUE",
    "PreArm: Compass not healthy",
    "Arm: Mode not armable",
    "Arm: Leaning",
    "Takeoff: not armed",
    "something no one has seen before",
]


@pytest.mark.parametrize("text", CLEARS)
def test_the_start_ups_refusals_clear_by_themselves(text: str) -> None:
    assert clears_by_itself(text)


@pytest.mark.parametrize("text", STAYS)
def test_refusals_that_need_a_person_do_not(text: str) -> None:
    assert not clears_by_itself(text)


def test_the_prefix_is_who_asked_not_the_check() -> None:
    assert reason("Arm: AHRS: waiting for home") == reason("PreArm: AHRS: waiting for home")
    assert reason("Arm: AHRS: waiting for home") == "AHRS: waiting for home"
    assert is_prearm_text("PreArm: EKF attitude is bad") and is_prearm_text("Arm: Leaning")
    assert not is_prearm_text("EKF3 IMU0 tilt alignment complete")


def _sys_status(present: int, health: int) -> object:
    return M.MAVLink_sys_status_message(present, present, health, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0)


def test_the_tracker_follows_the_prearm_bit_the_ekf_the_gps_and_home() -> None:
    tr = ReadinessTracker()
    assert tr.state.summary() == "pre-arm ?, EKF ?, GPS ?, no home"
    base = M.MAV_SYS_STATUS_AHRS
    tr.on_message("SYS_STATUS", _sys_status(base, base))  # a firmware without the bit
    assert tr.state.prearm_ok is None
    bit = M.MAV_SYS_STATUS_PREARM_CHECK
    tr.on_message("SYS_STATUS", _sys_status(base | bit, base))
    assert tr.state.prearm_ok is False
    tr.on_message(
        "EKF_STATUS_REPORT", M.MAVLink_ekf_status_report_message(M.EKF_UNINITIALIZED, 0, 0, 0, 0, 0)
    )
    assert tr.state.ekf_text == "EKF not aligned"
    aligned = 0xA7  # attitude, velocity, vertical position, constant position mode (SITL)
    tr.on_message("EKF_STATUS_REPORT", M.MAVLink_ekf_status_report_message(aligned, 0, 0, 0, 0, 0))
    assert tr.state.ekf_text == "EKF aligned, no position"
    gps = M.MAVLink_gps_raw_int_message(0, M.GPS_FIX_TYPE_NO_FIX, 0, 0, 0, 0, 0, 0, 0, 0)
    tr.on_message("GPS_RAW_INT", gps)
    assert tr.state.gps_text == "GPS no fix"
    gps.fix_type = M.GPS_FIX_TYPE_3D_FIX
    tr.on_message("GPS_RAW_INT", gps)
    nav = (aligned & ~M.EKF_CONST_POS_MODE) | M.EKF_POS_HORIZ_ABS | M.EKF_PRED_POS_HORIZ_ABS
    tr.on_message("EKF_STATUS_REPORT", M.MAVLink_ekf_status_report_message(nav, 0, 0, 0, 0, 0))
    home = M.MAVLink_home_position_message(0, 0, 0, 0, 0, 0, [1, 0, 0, 0], 0, 0, 0)
    tr.on_message("HOME_POSITION", home)
    tr.on_message("SYS_STATUS", _sys_status(base | bit, base | bit))
    assert tr.state.prearm_ok is True
    assert tr.state.summary() == "pre-arm ok, EKF navigating, GPS 3D fix, home set"
