"""ArduCopter's start-up as its pre-arm checks see it, in vehicle time. No IO, no clock.

A real ArduCopter will not arm for tens of seconds after boot: the scheduler starts, the
EKF aligns its tilt and yaw, the accelerometers must agree for 10 s, the GPS gets a 3D
fix, and only once the EKF has used the GPS long enough does it set its origin and home.
ArduCopter's SITL shows the same, about 25 s from boot to the first arm. With R =
``boot.ready_s`` of the scenario (0: all of it done at boot):

    0      .. 0.08 R  "System not initialised" (nothing else is checked yet)
    0.08 R            EKF3 IMU0 initialised; the GPS is detected, no fix yet
    0.2 R             EKF tilt and yaw aligned: ATTITUDE valid, no "EKF attitude is bad"
    0.4 R             accelerometers consistent, GPS 3D fix (no "GPS 1: Bad fix")
    R                 EKF origin set, using GPS: position known, home set, can arm

The texts are ArduCopter 4.x's (AP_Arming.cpp, AP_Arming_Copter.cpp, the EKF3's), without
their "PreArm: " / "Arm: " prefix, which depends on who asks (``Vehicle``). Which
checks run depends on the mode, as ArduCopter's do: the GPS and home checks only in a mode
that requires a position (``Mode::requires_position``).

Two refusals never clear, for tests of a vehicle that will not arm: the hardware safety
switch left on (a pre-arm failure) and the pilot's throttle held up (an arming check).
"""

from __future__ import annotations

from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl.scenario import BootConfig

M = mavlink
# ArduPilot displays failing pre-arm checks every PREARM_DISPLAY_PERIOD s (AP_Arming.cpp)
PREARM_DISPLAY_US = 30_000_000
# EKF_STATUS_REPORT flags (AP_NavEKF3_Outputs.cpp send_status_report) while aligned on
# the ground without GPS (constant position mode: 0xa7, as ArduPilot's SITL reports), and
# once it navigates with GPS
EKF_ALIGNED = (
    M.EKF_ATTITUDE
    | M.EKF_VELOCITY_HORIZ
    | M.EKF_VELOCITY_VERT
    | M.EKF_POS_VERT_ABS
    | M.EKF_CONST_POS_MODE
)
EKF_NAVIGATING = (
    M.EKF_ATTITUDE
    | M.EKF_VELOCITY_HORIZ
    | M.EKF_VELOCITY_VERT
    | M.EKF_POS_HORIZ_REL
    | M.EKF_POS_HORIZ_ABS
    | M.EKF_POS_VERT_ABS
    | M.EKF_PRED_POS_HORIZ_REL
    | M.EKF_PRED_POS_HORIZ_ABS
)


@dataclass(frozen=True)
class _Milestone:
    at_us: int
    texts: tuple[str, ...]  # the INFO texts ArduCopter sends as it passes


class Boot:
    def __init__(self, config: BootConfig) -> None:
        r_us = round(config.ready_s * 1e6)
        self.config = config
        self.init_us = round(0.08 * r_us)
        self.aligned_us = round(0.2 * r_us)
        self.settled_us = round(0.4 * r_us)
        self.ready_us = r_us
        self._milestones = [
            _Milestone(self.init_us, ("EKF3 IMU0 initialised",)),
            _Milestone(
                self.aligned_us,
                (
                    "EKF3 IMU0 tilt alignment complete",
                    "EKF3 IMU0 MAG0 initial yaw alignment complete",
                ),
            ),
            _Milestone(self.ready_us, ("EKF3 IMU0 origin set", "EKF3 IMU0 is using GPS")),
        ]
        self._passed = 0 if r_us > 0 else len(self._milestones)  # ready_s 0: a silent boot
        self._next_display_us = PREARM_DISPLAY_US

    # ---- what the vehicle knows at ``now_us`` ------------------------------------------

    def initialised(self, now_us: int) -> bool:
        return now_us >= self.init_us

    def attitude_valid(self, now_us: int) -> bool:
        return now_us >= self.aligned_us

    def gps_fix(self, now_us: int) -> int:
        """GPS_RAW_INT's fix_type: no GPS until detected, then no fix, then 3D."""
        if now_us < self.init_us:
            return int(M.GPS_FIX_TYPE_NO_GPS)
        return int(M.GPS_FIX_TYPE_3D_FIX if now_us >= self.settled_us else M.GPS_FIX_TYPE_NO_FIX)

    def position_ok(self, now_us: int) -> bool:
        """The EKF navigates with GPS: its origin and the vehicle's home are set."""
        return now_us >= self.ready_us

    def ekf_flags(self, now_us: int) -> int:
        if not self.initialised(now_us):
            return int(M.EKF_UNINITIALIZED)
        if self.position_ok(now_us):
            return int(EKF_NAVIGATING)
        return int(EKF_ALIGNED) if self.attitude_valid(now_us) else 0

    # ---- the checks ------------------------------------------------------------------------

    def prearm_failures(self, now_us: int, *, requires_position: bool) -> list[str]:
        """AP_Arming_Copter::run_pre_arm_checks: every failing check, in its order."""
        if not self.initialised(now_us):
            return ["System not initialised"]  # it returns before any other check
        out: list[str] = []
        if self.config.safety_switch:
            out.append("Hardware safety switch")
        if now_us < self.settled_us:
            out.append("Accels inconsistent")
        if not self.attitude_valid(now_us):
            out.append("EKF attitude is bad")
        if requires_position:
            if self.gps_fix(now_us) < M.GPS_FIX_TYPE_3D_FIX:
                out.append("GPS 1: Bad fix")
            elif not self.position_ok(now_us):
                out.append("AHRS: waiting for home")
        return out

    def arm_failures(self, *, gcs_guided: bool) -> list[str]:
        """AP_Arming_Copter::arm_checks after the pre-arm checks passed: the throttle.
        From a GCS in GUIDED or AUTO ArduCopter skips its own throttle check, and the RC
        arming check (RC_OPTIONS bit 5, the default) still wants the stick down."""
        if not self.config.throttle_high:
            return []
        return ["Throttle (RC3) is not neutral" if gcs_guided else "Throttle too high"]

    def mandatory_failures(self, now_us: int, *, requires_position: bool) -> list[str]:
        """What a forced arm still checks (AP_Arming_Copter::mandatory_checks)."""
        if requires_position and not self.position_ok(now_us):
            return ["Need Position Estimate"]
        return []

    # ---- as time passes -----------------------------------------------------------------

    def milestones(self, now_us: int) -> list[str]:
        """The INFO texts of the milestones reached since the last call."""
        out: list[str] = []
        while (
            self._passed < len(self._milestones) and now_us >= self._milestones[self._passed].at_us
        ):
            out += self._milestones[self._passed].texts
            self._passed += 1
        return out

    def display_due(self, now_us: int) -> bool:
        """AP_Arming::update's periodic display of failing checks (every 30 s)."""
        if now_us < self._next_display_us:
            return False
        self._next_display_us = now_us + PREARM_DISPLAY_US
        return True
