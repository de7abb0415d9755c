"""Whether the vehicle can arm, as it reports it, and which of its refusals clear by
themselves. Sans-IO: the session feeds the messages in; the service waits on the result.

ArduCopter needs tens of seconds after boot before it will arm (IMU settling, EKF
alignment, GPS lock, home). It says so in four places: SYS_STATUS's
MAV_SYS_STATUS_PREARM_CHECK health bit (4.x; set once every pre-arm check passes),
EKF_STATUS_REPORT's flags (aligned, then navigating), GPS_RAW_INT's fix type, and
HOME_POSITION (sent to every GCS once home is set). Why it will not arm comes as
STATUSTEXT: "PreArm: ..." from its periodic display or MAV_CMD_RUN_PREARM_CHECKS, "Arm:
..." when an arm is refused (AP_Arming.cpp and AP_Arming_Copter.cpp word them).

``clears_by_itself`` sorts those texts the way a pilot does: the start-up's (AHRS, EKF, GPS,
home, the IMUs settling or calibrating at boot) clear if one waits; anything else (the
throttle stick, the safety switch, a calibration that failed or is missing, "Check ..."
parameter errors, an unknown text) needs a person, so waiting for it would only end in the
timeout.
"""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from solo_ilc.link.codec import MavMessage
from solo_ilc.link.vehicle_status import enum_name

PREARM_BIT = int(mavlink2.MAV_SYS_STATUS_PREARM_CHECK)
_EKF_ATTITUDE = int(mavlink2.EKF_ATTITUDE)
_EKF_POSITION = int(mavlink2.EKF_POS_HORIZ_ABS)
_EKF_UNINITIALIZED = int(mavlink2.EKF_UNINITIALIZED)
_FIX_3D = int(mavlink2.GPS_FIX_TYPE_3D_FIX)
_PREFIX = re.compile(r"^(PreArm|Arm):\s*", re.IGNORECASE)
# What ArduCopter's start-up says while it gets ready (AP_Arming.cpp, AP_Arming_Copter.cpp,
# AP_AHRS, the EKFs; 3.x's "Need 3D Fix"), and a mode refused for want of a position.
_CLEARS = re.compile(
    r"system not initiali[sz]ed|^ahrs\b|\bekf|waiting for home|need 3d fix|bad fix"
    r"|gps \d*:? ?not healthy|gps glitching|high gps hdop|gps positions differ"
    r"|gps and ahrs differ|need (position|alt) estimate|requires position"
    r"|\b(gyros?|accels?)\b.*\b(inconsistent|calibrating)\b",
    re.IGNORECASE,
)


def reason(text: str) -> str:
    """The check that failed, without ArduPilot's "PreArm: " / "Arm: " prefix."""
    return _PREFIX.sub("", text.strip())


def is_prearm_text(text: str) -> bool:
    return _PREFIX.match(text.strip()) is not None


def clears_by_itself(text: str) -> bool:
    """A refusal the vehicle lifts on its own once its start-up is done."""
    return _CLEARS.search(reason(text)) is not None


@dataclass(frozen=True)
class Readiness:
    """The latest of each report; None: not heard (or, for the bit, not reported)."""

    prearm_ok: bool | None = None
    ekf_flags: int | None = None
    gps_fix: int | None = None
    home: bool = False
    # HOME_POSITION's home (lat, lon deg) and where it is in the local frame (x north,
    # y east, m): what places this vehicle's LOCAL_POSITION_NED among other vehicles'
    home_fix: tuple[float, float, float, float] | None = None

    @property
    def ekf_text(self) -> str:
        f = self.ekf_flags
        if f is None:
            return "EKF ?"
        if f & _EKF_UNINITIALIZED or not f & _EKF_ATTITUDE:
            return "EKF not aligned"
        return "EKF navigating" if f & _EKF_POSITION else "EKF aligned, no position"

    @property
    def gps_text(self) -> str:
        if self.gps_fix is None:
            return "GPS ?"
        if self.gps_fix >= _FIX_3D:
            return "GPS 3D fix"
        return "GPS " + enum_name("GPS_FIX_TYPE", self.gps_fix, "GPS_FIX_TYPE_").lower().replace(
            "_", " "
        )

    def summary(self) -> str:
        """One line a pilot reads: pre-arm, EKF, GPS, home."""
        bit = {None: "pre-arm ?", True: "pre-arm ok", False: "pre-arm failing"}[self.prearm_ok]
        home = "home set" if self.home else "no home"
        return f"{bit}, {self.ekf_text}, {self.gps_text}, {home}"


def _home_fix(msg: MavMessage) -> tuple[float, float, float, float] | None:
    lat, lon = int(msg.latitude) * 1e-7, int(msg.longitude) * 1e-7
    x, y = float(msg.x), float(msg.y)
    if not (math.isfinite(x) and math.isfinite(y)) or abs(lat) > 90 or abs(lon) > 180:
        return None  # a malformed report places nothing
    return lat, lon, x, y


class ReadinessTracker:
    def __init__(self) -> None:
        self.state = Readiness()

    def on_message(self, mtype: str, msg: MavMessage) -> None:
        s = self.state
        if mtype == "SYS_STATUS":
            present = int(msg.onboard_control_sensors_present) & PREARM_BIT
            ok = bool(int(msg.onboard_control_sensors_health) & PREARM_BIT) if present else None
            self.state = dataclasses.replace(s, prearm_ok=ok)
        elif mtype == "EKF_STATUS_REPORT":
            self.state = dataclasses.replace(s, ekf_flags=int(msg.flags))
        elif mtype == "GPS_RAW_INT":
            self.state = dataclasses.replace(s, gps_fix=int(msg.fix_type))
        elif mtype == "HOME_POSITION":
            self.state = dataclasses.replace(s, home=True, home_fix=_home_fix(msg))
