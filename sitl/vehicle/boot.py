"""ArduCopter's start-up as its pre-arm checks see it, in vehicle time. No IO, no clock.

A real ArduCopter will not arm for tens of seconds after boot: the EKF initialises and
aligns its tilt and yaw, the accelerometers and then the gyros must agree, the GPS is
detected, the EKF sets its origin (and home), and only once it uses the GPS is there a
position to fly GUIDED with. With R = ``boot.ready_s`` of the scenario (0: all of it done
at boot), the stages are where ArduCopter 4.7's SITL has them, as fractions of the 41.6 s
its EKF took to use the GPS (first arm 41.7 s; docs/conformance.md, "Start-up, streams,
acks, GUID_TIMEOUT"):

    0.107 R  (4.45 s)  EKF3 IMU0 initialised
    0.139 R  (5.8 s)   EKF tilt and yaw aligned: no "EKF attitude is bad"
    0.236 R  (9.8 s)   the GPS is detected, with a 3D fix
    0.321 R  (13.35 s) accelerometers consistent; "Gyros inconsistent" from here
    0.481 R  (20.0 s)  EKF origin set, home set: "Need Position Estimate" from here
    0.5625 R (23.4 s)  gyros consistent
    R        (41.6 s)  EKF using GPS: position known, can arm in GUIDED

The texts are ArduCopter 4.x's (AP_Arming.cpp, AP_Arming_Copter.cpp, the EKF3's), without
their "PreArm: " / "Arm: " prefix, which depends on who asks (``Vehicle``). Which
checks run depends on the mode, as ArduCopter's do: the position checks only in a mode
that requires a position (``Mode::requires_position``), where ``mandatory_gps_checks``
reports the AHRS ("waiting for home") or the position and returns before the GPS's own
checks, so "GPS 1: Bad fix" is never seen while booting; and "Need Alt Estimate" until the
EKF aligns, in a mode without manual throttle (``Mode.manual_throttle``).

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


# the stages, as fractions of R: ArduCopter 4.7's SITL's times over its 41.6 s (a check
# that cleared between two arms 0.5 s apart: half-way)
_EKF_INIT = 0.107
_ALIGNED = 0.139
_GPS = 0.236
_ACCELS = 0.321
_HOME = 0.481
_GYROS = 0.5625


@dataclass(frozen=True)
class _Milestone:
    at_us: int
    texts: tuple[str, ...]  # the INFO texts ArduCopter sends as it passes


class Boot:
    def __init__(self, config: BootConfig) -> None:
        r_us = round(config.ready_s * 1e6)
        self.config = config
        self.init_us = round(_EKF_INIT * r_us)
        self.aligned_us = round(_ALIGNED * r_us)
        self.gps_us = round(_GPS * r_us)
        self.accels_us = round(_ACCELS * r_us)
        self.home_us = round(_HOME * r_us)
        self.gyros_us = round(_GYROS * r_us)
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
            _Milestone(self.gps_us, ("GPS 1: detected u-blox",)),
            _Milestone(self.home_us, ("EKF3 IMU0 origin set",)),
            _Milestone(self.ready_us, ("EKF3 IMU0 is using GPS",)),
        ]
        self._passed = 0 if r_us > 0 else len(self._milestones)  # ready_s 0: a silent boot
        self._next_display_us = PREARM_DISPLAY_US

    # ---- what the vehicle knows at ``now_us`` ------------------------------------------

    def initialised(self, now_us: int) -> bool:
        return now_us >= self.init_us

    def attitude_valid(self, now_us: int) -> bool:
        return now_us >= self.aligned_us

    def gps_fix(self, now_us: int) -> int:
        """GPS_RAW_INT's fix_type: no GPS until detected, then the SITL's instant 3D fix."""
        return int(M.GPS_FIX_TYPE_3D_FIX if now_us >= self.gps_us else M.GPS_FIX_TYPE_NO_GPS)

    def home_ready(self, now_us: int) -> bool:
        """The EKF has its origin: home can be set (and is, at once)."""
        return now_us >= self.home_us

    def position_ok(self, now_us: int) -> bool:
        """The EKF navigates with GPS: a mode that needs a position can arm."""
        return now_us >= self.ready_us

    def ekf_flags(self, now_us: int) -> int:
        if not self.initialised(now_us):
            return int(M.EKF_UNINITIALIZED)
        if self.position_ok(now_us):
            return int(EKF_NAVIGATING)
        return int(EKF_ALIGNED) if self.attitude_valid(now_us) else 0

    # ---- the checks ------------------------------------------------------------------------

    def prearm_failures(
        self, now_us: int, *, requires_position: bool, manual_throttle: bool
    ) -> list[str]:
        """AP_Arming_Copter::run_pre_arm_checks: every failing check, in the order the
        SITL's arm refusals list them."""
        out: list[str] = []
        if self.config.safety_switch:
            out.append("Hardware safety switch")
        out += self._alt_failures(now_us, manual_throttle=manual_throttle)
        # ins_checks stops at the accelerometers, so the gyros show only after them
        if now_us < self.accels_us:
            out.append("Accels inconsistent")
        elif now_us < self.gyros_us:
            out.append("Gyros inconsistent")
        if not self.attitude_valid(now_us):
            out.append("EKF attitude is bad")
        if requires_position:
            if not self.home_ready(now_us):
                out.append("AHRS: waiting for home")
            elif not self.position_ok(now_us):
                out.append("Need Position Estimate")
        return out

    def arm_failures(self, *, gcs_guided: bool) -> list[str]:
        """AP_Arming_Copter::arm_checks after the pre-arm checks passed: the throttle.
        From a GCS in GUIDED or AUTO ArduCopter skips its own throttle check, and the RC
        arming check (RC_OPTIONS bit 5, the default) still wants the stick down."""
        if not self.config.throttle_high:
            return []
        return ["Throttle (RC3) is not neutral" if gcs_guided else "Throttle too high"]

    def mandatory_failures(
        self, now_us: int, *, requires_position: bool, manual_throttle: bool
    ) -> list[str]:
        """What a forced arm still checks (AP_Arming_Copter::mandatory_checks)."""
        out = self._alt_failures(now_us, manual_throttle=manual_throttle)
        if requires_position and not self.position_ok(now_us):
            out.append("Need Position Estimate")
        return out

    def _alt_failures(self, now_us: int, *, manual_throttle: bool) -> list[str]:
        """AP_Arming_Copter::alt_checks: a mode that holds altitude needs the EKF's, which
        comes with its alignment."""
        return [] if manual_throttle or self.attitude_valid(now_us) else ["Need Alt Estimate"]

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
