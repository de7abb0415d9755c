"""The simulated vehicle: airframe, inner loop, flight modes, arming. No IO, no clock.

Time is an integer count of microseconds advanced one loop tick per ``step``. A tick is
``sense`` (the measurement of this instant: what the loops and the telemetry both see,
rounded to float32 as ATTITUDE carries it) and then ``step`` (the mode's demand, the inner
loop's torque from that same measurement, one step of the airframe). The MAVLink face
publishes between the two, so a target answering sample k is applied to x1(k).

Tick: SIM_DT for the paper loop (eq. (53) at the outer loop's rate), 1/SCHED_LOOP_RATE
for the ArduCopter loop.
"""

from __future__ import annotations

import math
import struct

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl.environment import Disturbance, SensorNoise, Wind
from sitl.params import ParamStore
from sitl.scenario import HomeConfig, Scenario
from sitl.vehicle.airframe import Airframe
from sitl.vehicle.auto import Auto
from sitl.vehicle.boot import Boot
from sitl.vehicle.flight_modes import (
    AltHold,
    Brake,
    Guided,
    GuidedNoGps,
    Land,
    Loiter,
    Mode,
    PosHold,
    Rtl,
    Stabilize,
)
from sitl.vehicle.geo import Location
from sitl.vehicle.inner_arducopter import ArduCopterGains, ArduCopterInnerLoop
from sitl.vehicle.inner_paper import PaperInnerLoop
from sitl.vehicle.mission import MissionItem, home_item
from sitl.vehicle.navigation import NavGains, PositionControl
from solo_ilc.config import SoloConfig
from solo_ilc.control.angles import wrap_pi
from solo_ilc.control.pid import PidGains

Vec3 = tuple[float, float, float]
_ZERO: Vec3 = (0.0, 0.0, 0.0)
_F6 = struct.Struct("<6f")
_LAND_DETECT_US = 1_000_000  # ArduCopter's LAND_DETECTOR_TRIGGER_SEC
FORCE_ARM = 2989  # param2 of MAV_CMD_COMPONENT_ARM_DISARM that skips the checks
FORCE_DISARM = 21196
_CHANGE_WHEN_DISARMED = {"SIM_INNER_LOOP", "SIM_DT", "SCHED_LOOP_RATE"}
PAPER, ARDUCOPTER = 0, 1
# Loop ticks from an attitude target's arrival to the loop acting on it on ArduCopter: its
# scheduler reads MAVLink after the fast loop and the mode applies it on a later one; 7.5
# to 8.5 ms at 400 Hz on ArduCopter 4.7's SITL (docs/conformance.md, input latency)
_TARGET_LATENCY_TICKS = 3


class Vehicle:
    def __init__(
        self,
        config: SoloConfig,
        scenario: Scenario,
        params: ParamStore,
        *,
        seed: int,
        modes: list[int],
    ) -> None:
        vc = config.vehicle
        mismatch = scenario.airframe.inertia_mismatch
        self.params = params
        self.scenario = scenario
        self.mass = vc.mass
        self.gravity = vc.gravity
        self.weight = vc.mass * vc.gravity
        self.thrust_max = 4.0 * vc.motor_max_thrust
        self.torque_limit = vc.torque_limits()
        self.inertia: Vec3 = (
            vc.inertia[0] / mismatch[0],
            vc.inertia[1] / mismatch[1],
            vc.inertia[2] / mismatch[2],
        )
        h = scenario.home
        self.boot = Boot(scenario.boot)
        self.origin = Location(h.lat, h.lon, h.alt)
        self.home = self.origin  # where home will be; HOME_POSITION waits for home_set
        self.home_set = self.boot.home_ready(0)
        self.home_changed = self.home_set
        self._boot_done = self.boot.position_ok(0)
        self.time_us = 0
        self.armed = False
        self.auto_armed = False
        self.land_complete = True
        self._ground_since: int | None = 0
        self._idle_since: int | None = None
        self.airframe = Airframe(
            mass=vc.mass,
            gravity=vc.gravity,
            inertia=self.inertia,
            drag=scenario.airframe.drag,
            dt=self.dt_for_params(),
            yaw=math.radians(h.heading),
        )
        self.tick_us = round(self.airframe.dt * 1e6)
        self.noise = SensorNoise(scenario.noise, seed)
        self.disturbance = Disturbance(scenario.disturbance, scenario.gusts, seed, self.airframe.dt)
        self.wind = None if scenario.wind is None else Wind(scenario.wind, seed, self.airframe.dt)
        # The wind field is one over the ground, anchored where a default vehicle boots: the
        # members of a formation boot at their own homes and fly through the same field.
        d = HomeConfig()
        self._field_shift = Location(d.lat, d.lon, d.alt).ne_to(self.origin)
        self.nav = PositionControl(self._nav_gains(), vc.mass, vc.gravity, self.thrust_max)
        every: list[Mode] = [
            Stabilize(),
            AltHold(),
            Auto(),
            Guided(),
            Loiter(),
            Rtl(),
            Land(),
            PosHold(),
            Brake(),
            GuidedNoGps(),
        ]
        self.modes: dict[int, Mode] = {m.number: m for m in every if m.number in modes}
        self.mode: Mode = self.modes[mavlink.COPTER_MODE_STABILIZE]
        self.mission: list[MissionItem] = [home_item(self.home)]
        self.mission_current = 0
        self.mission_events: list[tuple[str, int]] = []
        self.texts: list[tuple[int, str]] = []
        self.guided_timeouts = 0
        # the longest attitude-target control went without a new target (what GUID_TIMEOUT
        # is measured against), so a client's gaps can be judged on the vehicle's side
        self.target_gap_max_us = 0
        self.speed_overrides: dict[str, float] = {}  # MAV_CMD_DO_CHANGE_SPEED, m/s
        # the mode's demand for this tick
        self.att_cmd: Vec3 = (0.0, 0.0, self.airframe.x1[2])
        self.rate_cmd: Vec3 = _ZERO
        self.rate_only = False
        self.collective = 0.0
        # the measurement of this tick
        self.y1: Vec3 = _ZERO
        self.y2: Vec3 = _ZERO
        self.ne: tuple[float, float] = (0.0, 0.0)
        self.vel_ne: tuple[float, float] = (0.0, 0.0)
        self.alt = 0.0
        self.climb_rate = 0.0
        self._dirty = True
        self.inner_kind = -1
        self._paper: PaperInnerLoop | None = None
        self._ardu: ArduCopterInnerLoop | None = None
        params.add_listener(self._on_param)
        self.mode.enter(self)
        self._apply_params()
        self.sense()

    # ---- parameters -------------------------------------------------------------------

    def dt_for_params(self) -> float:
        p = self.params
        if int(p["SIM_INNER_LOOP"]) == PAPER:
            return p["SIM_DT"]
        return 1.0 / p["SCHED_LOOP_RATE"]

    def _on_param(self, name: str, value: float) -> str | None:
        if name in _CHANGE_WHEN_DISARMED and self.armed and value != self.params[name]:
            return "cannot change while armed"
        self._dirty = True
        return None

    def _nav_gains(self) -> NavGains:
        p = self.params
        return NavGains(
            pos_z_p=p["PSC_POSZ_P"],
            vel_z_p=p["PSC_VELZ_P"],
            pos_xy_p=p["PSC_POSXY_P"],
            vel_xy_p=p["PSC_VELXY_P"],
            vel_xy_i=p["PSC_VELXY_I"],
            accel_xy_max=p["WPNAV_ACCEL"] * 0.01 * 2.0,
            lean_max=self.lean_max,
            speed_up=p["WPNAV_SPEED_UP"] * 0.01,
            speed_down=p["WPNAV_SPEED_DN"] * 0.01,
        )

    def arducopter_gains(self) -> ArduCopterGains:
        """ArduCopter's inner-loop gains as the ATC_* parameters now say (what the cascade
        runs with; read again whenever a parameter changes)."""
        p = self.params

        def axes(fmt: str, scale: float = 1.0) -> Vec3:
            return (p[fmt % "RLL"] * scale, p[fmt % "PIT"] * scale, p[fmt % "YAW"] * scale)

        cd = math.radians(0.01)
        return ArduCopterGains(
            ang_p=axes("ATC_ANG_%s_P"),
            rat_p=axes("ATC_RAT_%s_P"),
            rat_i=axes("ATC_RAT_%s_I"),
            rat_d=axes("ATC_RAT_%s_D"),
            imax=axes("ATC_RAT_%s_IMAX"),
            ff=axes("ATC_RAT_%s_FF"),
            fltt=axes("ATC_RAT_%s_FLTT"),
            flte=axes("ATC_RAT_%s_FLTE"),
            fltd=axes("ATC_RAT_%s_FLTD"),
            accel_max=(
                p["ATC_ACCEL_R_MAX"] * cd,
                p["ATC_ACCEL_P_MAX"] * cd,
                p["ATC_ACCEL_Y_MAX"] * cd,
            ),
            rate_max=(
                math.radians(p["ATC_RATE_R_MAX"]),
                math.radians(p["ATC_RATE_P_MAX"]),
                math.radians(p["ATC_RATE_Y_MAX"]),
            ),
            input_tc=p["ATC_INPUT_TC"],
            rate_ff_enabled=p["ATC_RATE_FF_ENAB"] != 0,
            torque_limit=self.torque_limit,
        )

    def paper_gains(self) -> PidGains:
        p = self.params

        def axes(term: str) -> Vec3:
            return (p[f"SIM_PID_RLL_{term}"], p[f"SIM_PID_PIT_{term}"], p[f"SIM_PID_YAW_{term}"])

        return PidGains(kp=axes("P"), ki=axes("I"), kd=axes("D"))

    def _apply_params(self) -> None:
        self._dirty = False
        kind = int(self.params["SIM_INNER_LOOP"])
        dt = self.dt_for_params()
        if abs(dt - self.airframe.dt) > 1e-12:
            self.airframe.set_dt(dt)
            self.disturbance.dt = dt
            if self.wind is not None:
                self.wind.set_dt(dt)
            self.tick_us = round(dt * 1e6)
        if kind == PAPER:
            if self._paper is None or self.inner_kind != PAPER or self._paper.dt != dt:
                self._paper = PaperInnerLoop(self.paper_gains(), dt)
            else:
                self._paper.gains = self.paper_gains()
            self._ardu = None
        else:
            if self._ardu is None or self.inner_kind != ARDUCOPTER or self._ardu.dt != dt:
                self._ardu = ArduCopterInnerLoop(self.arducopter_gains(), dt)
                self._ardu.reset(self.y1)
            else:
                self._ardu.set_gains(self.arducopter_gains())
            self._paper = None
        self.inner_kind = kind
        self.nav.gains = self._nav_gains()

    # ---- quantities the modes use -----------------------------------------------------

    @property
    def dt(self) -> float:
        return self.airframe.dt

    @property
    def target_latency_us(self) -> int:
        """How long a SET_ATTITUDE_TARGET waits before it acts (none for the paper's loop,
        eq. (53) at the outer loop's own rate)."""
        return _TARGET_LATENCY_TICKS * self.tick_us if self.inner_kind == ARDUCOPTER else 0

    @property
    def lean_max(self) -> float:
        return math.radians(self.params["ANGLE_MAX"] * 0.01)

    @property
    def speed_up(self) -> float:
        return self.speed_overrides.get("up", self.params["WPNAV_SPEED_UP"] * 0.01)

    @property
    def speed_down(self) -> float:
        return self.speed_overrides.get("down", self.params["WPNAV_SPEED_DN"] * 0.01)

    @property
    def wp_speed(self) -> float:
        return self.speed_overrides.get("horizontal", self.params["WPNAV_SPEED"] * 0.01)

    @property
    def loiter_speed(self) -> float:
        return self.params["WPNAV_SPEED"] * 0.01

    def location(self) -> Location:
        return self.origin.offset(self.ne[0], self.ne[1], self.alt)

    def target_yaw(self) -> float:
        """The attitude controller's yaw target (the measured yaw while it is relaxed)."""
        return self.y1[2] if self.land_complete or not self.armed else self.att_cmd[2]

    def target_attitude(self) -> Vec3:
        return self.att_cmd

    def demand(
        self, roll: float, pitch: float, yaw: float, rates: Vec3 = _ZERO, rate_only: bool = False
    ) -> None:
        self.att_cmd = (roll, pitch, yaw)
        self.rate_cmd = rates
        self.rate_only = rate_only

    def clamp_lean(self, roll: float, pitch: float) -> tuple[float, float]:
        """ANGLE_MAX on the total lean, scaling roll and pitch alike (mode_guided.cpp)."""
        total = math.hypot(roll, pitch)
        lim = self.lean_max
        if total > lim:
            return roll * lim / total, pitch * lim / total
        return roll, pitch

    def hover_collective(self) -> float:
        return self.boosted_collective(self.weight / self.thrust_max)

    def boosted_collective(self, throttle: float) -> float:
        """Collective thrust (N) for a throttle in [0, 1] with ArduCopter's angle boost."""
        cos_tilt = math.cos(self.y1[0]) * math.cos(self.y1[1])
        inverted = max(0.0, min(1.0, 10.0 * cos_tilt))
        boost = 1.0 / max(0.5, min(1.0, cos_tilt))
        return max(0.0, min(1.0, throttle * inverted * boost)) * self.thrust_max

    def idle_on_ground(self) -> bool:
        """On the ground waiting: motors at idle, controllers following the vehicle."""
        if not self.land_complete:
            return False
        self.demand(0.0, 0.0, self.y1[2])
        self.collective = 0.0
        self.nav.reset_z(self.alt)
        self.nav.reset_xy(self.ne)
        return True

    def fly_targets(self, dt: float, yaw: float, speed: float) -> None:
        """Lean and collective that chase the navigation targets."""
        roll, pitch = self.nav.lean(self.ne, self.vel_ne, self.y1[2], dt, speed)
        self.demand(roll, pitch, yaw)
        self.collective = self.nav.thrust(self.alt, self.climb_rate, self.y1[0], self.y1[1], dt)

    def text(self, severity: int, text: str) -> None:
        self.texts.append((severity, text))

    def note_guided_timeout(self) -> None:
        self.guided_timeouts += 1

    def set_mission_current(self, seq: int) -> None:
        if seq != self.mission_current:
            self.mission_current = seq
            self.mission_events.append(("current", seq))

    def mission_reached(self, seq: int) -> None:
        self.mission_events.append(("reached", seq))

    # ---- commands -----------------------------------------------------------------------

    def prearm_failures(self) -> list[str]:
        """The pre-arm checks failing now, in this mode (none once armed, as ArduCopter)."""
        if self.armed:
            return []
        return self.boot.prearm_failures(
            self.time_us,
            requires_position=self.mode.requires_position,
            manual_throttle=self.mode.manual_throttle,
        )

    def try_arm(self, force: bool) -> list[str]:
        """Arm as ArduCopter would (AP_Arming::arm); the STATUSTEXTs of a refusal, or none.

        Every failing pre-arm check is reported, each as its own "Arm: ..." text; a forced
        arm still runs the mandatory checks (the position a mode needs)."""
        if self.armed:
            return []
        needs_position = self.mode.requires_position
        if force:
            failing = self.boot.mandatory_failures(
                self.time_us,
                requires_position=needs_position,
                manual_throttle=self.mode.manual_throttle,
            )
        else:
            failing = self.prearm_failures()
        if failing:
            return [f"Arm: {text}" for text in failing]
        if not self.mode.armable:
            return ["Arm: Mode not armable"]
        tilt = math.degrees(
            math.acos(max(-1.0, min(1.0, math.cos(self.y1[0]) * math.cos(self.y1[1]))))
        )
        if not force and tilt * 100.0 > self.params["ANGLE_MAX"]:
            return ["Arm: Leaning"]
        if not force:
            failing = self.boot.arm_failures(gcs_guided=self.guided_mode() is not None)
            if failing:
                return [f"Arm: {text}" for text in failing]
        self.armed = True
        self.auto_armed = False
        self._idle_since = None
        if self.land_complete:
            self.set_home(self.location())
        self.text(mavlink.MAV_SEVERITY_INFO, "Arming motors")
        return []

    def wind_at(self, north: float, east: float) -> Vec3:
        """The air's velocity for the step starting now at ``north``, ``east`` (m from this
        vehicle's origin): the scenario's field is one over the ground, wherever it booted."""
        if self.wind is None:
            return _ZERO
        shift = self._field_shift
        return self.wind.velocity(north + shift[0], east + shift[1])

    def set_home(self, home: Location) -> None:
        self.home = home
        self.home_set = True
        self.home_changed = True

    def try_disarm(self, force: bool) -> str | None:
        if not self.armed:
            return None
        if not force and not self.land_complete:
            return f"Disarm: flying; param2 = {FORCE_DISARM} forces it"
        self.disarm("Disarming motors")
        return None

    def disarm(self, why: str) -> None:
        self.armed = False
        self.auto_armed = False
        self.text(mavlink.MAV_SEVERITY_INFO, why)

    def try_set_mode(self, number: int) -> str | None:
        mode = self.modes.get(number)
        if mode is None:
            return f"Mode change failed: mode {number} not available"
        if mode is self.mode:
            return None
        reason = mode.enter(self)
        if reason is not None:
            return reason
        self.mode = mode
        self.speed_overrides.clear()
        return None

    def try_takeoff(self, alt: float) -> str | None:
        """MAV_CMD_NAV_TAKEOFF (Mode::do_user_takeoff): alt in m above home."""
        if not self.armed:
            return "Takeoff: not armed"
        if not self.land_complete:
            return "Takeoff: already flying"
        if not self.mode.user_takeoff:
            return f"Takeoff: not supported in {self.mode.name}"
        if alt <= self.alt:
            return "Takeoff: altitude must be above the current one"
        return self.mode.start_takeoff(self, alt)

    def begin_pass(self, index: int, t0_us: int) -> None:
        """ILC_PASS j: the scenario's pass clock starts, and the paper PID's memory is
        cleared so H(k) of eq. (57) follows from the pass's own samples (the sum of
        eq. (53) starts at the pass's first sample)."""
        self.disturbance.begin_pass(index, t0_us)
        if self.wind is not None:
            self.wind.begin_pass(index)
        if self._paper is not None:
            self._paper.reset()

    def end_pass(self) -> None:
        self.disturbance.end_pass()
        if self.wind is not None:
            self.wind.end_pass()

    def guided_mode(self) -> Guided | None:
        return self.mode if isinstance(self.mode, Guided) else None

    # ---- the loop ---------------------------------------------------------------------

    def sense(self) -> None:
        """The measurement of this instant, as float32 as the wire carries it."""
        af = self.airframe
        x1, x2 = af.x1, af.x2
        n = self.noise
        if n.attitude_on:
            e = n.attitude()
            m = _F6.unpack(
                _F6.pack(
                    x1[0] + e[0],
                    x1[1] + e[1],
                    wrap_pi(x1[2] + e[2]),
                    x2[0] + e[3],
                    x2[1] + e[4],
                    x2[2] + e[5],
                )
            )
        else:
            m = _F6.unpack(_F6.pack(x1[0], x1[1], wrap_pi(x1[2]), x2[0], x2[1], x2[2]))
        self.y1 = (m[0], m[1], m[2])
        self.y2 = (m[3], m[4], m[5])
        p, v = af.pos, af.vel
        if n.position_on:
            e = n.position()
            self.ne = (p[0] + e[0], p[1] + e[1])
            self.alt = -(p[2] + e[2])
            self.vel_ne = (v[0] + e[3], v[1] + e[4])
            self.climb_rate = -(v[2] + e[5])
        else:
            self.ne = (p[0], p[1])
            self.alt = -p[2]
            self.vel_ne = (v[0], v[1])
            self.climb_rate = -v[2]

    def step(self) -> None:
        if self._dirty:
            self._apply_params()
        self.mode.run(self, self.airframe.dt)
        af = self.airframe
        torque = _ZERO
        thrust = self.collective if self.armed else 0.0
        if not self.armed or (af.on_ground and thrust <= self.weight):
            self._relax()
        elif self._paper is not None:
            torque = self._paper.update(self.att_cmd, self.y1)
            if self.scenario.airframe.paper_torque_limit:
                lim = self.torque_limit
                torque = (
                    max(-lim[0], min(lim[0], torque[0])),
                    max(-lim[1], min(lim[1], torque[1])),
                    max(-lim[2], min(lim[2], torque[2])),
                )
        elif self._ardu is not None:
            torque = self._ardu.update(
                None if self.rate_only else self.att_cmd, self.rate_cmd, self.y1, self.y2
            )
        wind = self.wind_at(af.pos[0], af.pos[1])
        af.step(torque, self.disturbance.torque(self.time_us), thrust, wind)
        self.time_us += self.tick_us
        self._landing_checks()
        if not self._boot_done or not self.armed:
            self._boot_checks()

    def _boot_checks(self) -> None:
        """The start-up's milestones as they pass, home once the EKF has its origin, and
        the failing pre-arm checks every 30 s while disarmed (AP_Arming::update)."""
        now, boot = self.time_us, self.boot
        if not self._boot_done:
            for text in boot.milestones(now):
                self.text(mavlink.MAV_SEVERITY_INFO, text)
            if boot.home_ready(now) and not self.home_set:
                self.set_home(self.location())
            self._boot_done = boot.position_ok(now)
        if not self.armed and boot.display_due(now):
            for text in self.prearm_failures():
                self.text(mavlink.MAV_SEVERITY_CRITICAL, f"PreArm: {text}")

    def _relax(self) -> None:
        if self._paper is not None:
            self._paper.reset()
        elif self._ardu is not None:
            self._ardu.reset(self.y1)

    def _landing_checks(self) -> None:
        now = self.time_us
        if self.airframe.on_ground:
            if self._ground_since is None:
                self._ground_since = now
            if not self.land_complete and now - self._ground_since >= _LAND_DETECT_US:
                self.land_complete = True
        else:
            self._ground_since = None
            self.land_complete = False
        # auto-disarm after DISARM_DELAY landed at idle, as ArduCopter's auto_disarm_check
        delay = self.params["DISARM_DELAY"]
        if self.armed and self.land_complete and not self.mode.is_taking_off and delay > 0:
            if self._idle_since is None:
                self._idle_since = now
            elif now - self._idle_since >= delay * 1e6:
                self.disarm("Disarming motors")
        else:
            self._idle_since = None

    # ---- what the telemetry reports ---------------------------------------------------

    def attitude_target(self) -> tuple[Vec3, Vec3]:
        """The inner loop's attitude target and its rate (the shaped one for ArduCopter)."""
        if self._ardu is not None:
            t, r = self._ardu.att_target, self._ardu.rate_ff
            return (t[0], t[1], t[2]), (r[0], r[1], r[2])
        return self.att_cmd, self.rate_cmd

    @property
    def throttle(self) -> float:
        return self.airframe.thrust / self.thrust_max
