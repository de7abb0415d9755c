"""ArduCopter's flight modes as the simulator flies them (simplified, no pilot sticks).

Each mode turns the vehicle's state into an attitude demand and a collective thrust, once
per loop tick. There is no RC: the pilot's sticks read centred, so STABILIZE holds level
with hover throttle and ALT_HOLD holds level and altitude. Mode numbers, which modes can
arm, and GUIDED's handling of SET_ATTITUDE_TARGET follow ArduCopter (mode.h,
mode_guided.cpp); the navigation itself is the simple controller of navigation.py.
"""

from __future__ import annotations

import math
from collections import deque
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl.vehicle.navigation import stopping_point
from solo_ilc.control.angles import wrap_pi
from solo_ilc.control.plant import Vec3

if TYPE_CHECKING:
    from sitl.vehicle.vehicle import Vehicle

_BRAKE_DECEL = 7.5  # m/s^2, ArduCopter's BRAKE_MODE_DECEL_RATE
_LOITER_DECEL = 5.0  # m/s^2
_POSVEL_TIMEOUT_US = 3_000_000  # ArduCopter's GUIDED_POSVEL_TIMEOUT_MS


class Mode:
    number: int = -1
    name: str = ""
    armable = True  # Mode::allows_arming
    user_takeoff = False  # Mode::has_user_takeoff
    guided = False  # in_guided_mode(): SET_ATTITUDE_TARGET is honoured
    requires_position = False  # Mode::requires_position: arming waits for the EKF's
    manual_throttle = False  # Mode::has_manual_throttle: no "Need Alt Estimate" check

    def enter(self, v: Vehicle) -> str | None:
        """Start the mode; a returned string is the reason it refused."""
        return None

    def run(self, v: Vehicle, dt: float) -> None:
        raise NotImplementedError

    def start_takeoff(self, v: Vehicle, alt: float) -> str | None:
        return f"takeoff not supported in {self.name}"

    @property
    def is_taking_off(self) -> bool:
        return False

    @property
    def is_landing(self) -> bool:
        return False


class Takeoff:
    """Climb straight up to ``alt`` at WPNAV_SPEED_UP, holding the spot it started from."""

    def __init__(self) -> None:
        self.target: float | None = None

    def start(self, v: Vehicle, alt: float) -> None:
        v.nav.reset_z(v.alt)
        v.nav.reset_xy(v.ne)
        v.auto_armed = True
        self.target = alt

    def run(self, v: Vehicle, dt: float, yaw: float) -> bool:
        """Fly the takeoff; True once the altitude is reached."""
        assert self.target is not None
        reached = v.nav.approach_alt(self.target, dt, v.speed_up, v.speed_down)
        v.fly_targets(dt, yaw, v.wp_speed)
        if reached and abs(v.alt - self.target) < 0.5:
            self.target = None
            return True
        return False


class Stabilize(Mode):
    number, name = mavlink.COPTER_MODE_STABILIZE, "STABILIZE"
    manual_throttle = True

    def enter(self, v: Vehicle) -> str | None:
        self.yaw = v.target_yaw()
        return None

    def run(self, v: Vehicle, dt: float) -> None:
        v.demand(0.0, 0.0, self.yaw)
        v.collective = v.hover_collective()


class _UserTakeoff(Mode):
    """A pilot mode that can take off on MAV_CMD_NAV_TAKEOFF (Mode::do_user_takeoff)."""

    user_takeoff = True

    def __init__(self) -> None:
        self.takeoff = Takeoff()

    def enter(self, v: Vehicle) -> str | None:
        self.yaw = v.target_yaw()
        self.takeoff.target = None
        v.nav.reset_z(v.alt)
        return None

    def start_takeoff(self, v: Vehicle, alt: float) -> str | None:
        self.takeoff.start(v, alt)
        return None

    @property
    def is_taking_off(self) -> bool:
        return self.takeoff.target is not None


class AltHold(_UserTakeoff):
    number, name = mavlink.COPTER_MODE_ALT_HOLD, "ALT_HOLD"

    def run(self, v: Vehicle, dt: float) -> None:
        if self.takeoff.target is not None:
            v.nav.approach_alt(self.takeoff.target, dt, v.speed_up, v.speed_down)
            if abs(v.alt - self.takeoff.target) < 0.5:
                self.takeoff.target = None
        elif v.idle_on_ground():
            return
        else:
            v.nav.climb(0.0, dt)
        v.demand(0.0, 0.0, self.yaw)
        v.collective = v.nav.thrust(v.alt, v.climb_rate, v.y1[0], v.y1[1], dt)


class Loiter(_UserTakeoff):
    number, name = mavlink.COPTER_MODE_LOITER, "LOITER"
    requires_position = True
    decel = _LOITER_DECEL

    def enter(self, v: Vehicle) -> str | None:
        super().enter(v)
        v.nav.reset_xy(stopping_point(v.ne, v.vel_ne, min(self.decel, v.nav.accel_max)))
        return None

    def run(self, v: Vehicle, dt: float) -> None:
        if self.takeoff.target is not None:
            self.takeoff.run(v, dt, self.yaw)
            return
        if v.idle_on_ground():
            return
        v.nav.climb(0.0, dt)
        v.fly_targets(dt, self.yaw, v.loiter_speed)


class PosHold(Loiter):
    number, name = mavlink.COPTER_MODE_POSHOLD, "POSHOLD"


class Brake(Loiter):
    number, name = mavlink.COPTER_MODE_BRAKE, "BRAKE"
    armable = False
    user_takeoff = False
    decel = _BRAKE_DECEL


class Land(Mode):
    number, name = mavlink.COPTER_MODE_LAND, "LAND"
    armable = False

    def enter(self, v: Vehicle) -> str | None:
        self.yaw = v.target_yaw()
        v.nav.reset_xy(stopping_point(v.ne, v.vel_ne, _LOITER_DECEL))
        v.nav.reset_z(v.alt)
        return None

    @property
    def is_landing(self) -> bool:
        return True

    def run(self, v: Vehicle, dt: float) -> None:
        land_run(v, dt, self.yaw)


def land_run(v: Vehicle, dt: float, yaw: float) -> None:
    """Descend at LAND_SPEED_HIGH, then LAND_SPEED below LAND_ALT_LOW; disarm on the ground."""
    if v.land_complete:
        v.idle_on_ground()
        if v.armed:
            v.disarm("Land complete")
        return
    p = v.params
    high = p["LAND_SPEED_HIGH"] or p["WPNAV_SPEED_DN"]
    speed = (p["LAND_SPEED"] if v.alt < p["LAND_ALT_LOW"] * 0.01 else high) * 0.01
    v.nav.climb(-speed, dt)
    v.fly_targets(dt, yaw, v.wp_speed)


class Rtl(Mode):
    number, name = mavlink.COPTER_MODE_RTL, "RTL"
    armable = False
    requires_position = True

    def enter(self, v: Vehicle) -> str | None:
        p = v.params
        self.state = "climb"
        self.yaw = v.target_yaw()
        self.loiter_until = 0
        self.return_alt = max(p["RTL_ALT"] * 0.01, v.alt + p["RTL_CLIMB_MIN"] * 0.01)
        v.nav.reset_xy(stopping_point(v.ne, v.vel_ne, _LOITER_DECEL))
        v.nav.reset_z(v.alt)
        return None

    @property
    def is_landing(self) -> bool:
        return self.state == "land"

    def run(self, v: Vehicle, dt: float) -> None:
        if self.state != "land" and v.land_complete:
            self.state = "land"
        if self.state == "climb":
            if v.nav.approach_alt(self.return_alt, dt, v.speed_up, v.speed_down):
                self.state = "return"
        elif self.state == "return":
            speed = v.params["RTL_SPEED"] * 0.01 or v.wp_speed
            home_ne = v.origin.ne_to(v.home)
            dn, de = home_ne[0] - v.ne[0], home_ne[1] - v.ne[1]
            if math.hypot(dn, de) > 2.0:
                self.yaw = math.atan2(de, dn)
            if v.nav.approach_ne(home_ne, speed, dt) == 0.0 and math.hypot(dn, de) < 1.0:
                self.state = "loiter"
                self.loiter_until = v.time_us + int(v.params["RTL_LOIT_TIME"]) * 1000
        elif self.state == "loiter" and v.time_us >= self.loiter_until:
            self.state = "land"
        if self.state == "land":
            land_run(v, dt, self.yaw)
            return
        v.fly_targets(dt, self.yaw, v.wp_speed)


class Guided(Mode):
    """GUIDED: takeoff, position and velocity targets (SET_POSITION_TARGET_*), and the
    angle sub-mode of SET_ATTITUDE_TARGET."""

    number, name = mavlink.COPTER_MODE_GUIDED, "GUIDED"
    user_takeoff = True
    guided = True
    requires_position = True

    def __init__(self) -> None:
        self.takeoff = Takeoff()
        self.submode = "pos"
        self.yaw = 0.0
        self.angle: Vec3 | None = None  # desired roll, pitch, yaw; None: body rates only
        self.rates: Vec3 = (0.0, 0.0, 0.0)
        self.climb_or_thrust = 0.0
        self.use_thrust = False
        self.update_us = 0
        self.timed_out = False
        self.dest_ne = (0.0, 0.0)
        self.dest_alt = 0.0
        self.vel: tuple[float, float] = (0.0, 0.0)
        self.vel_climb = 0.0
        self.yaw_rate = 0.0
        # attitude targets received and not yet acting: (due us, angle, rates, climb, thrust?)
        self.pending: deque[tuple[int, Vec3 | None, Vec3, float, bool]] = deque()

    def enter(self, v: Vehicle) -> str | None:
        self.takeoff.target = None
        self.pos_start(v)
        return None

    def pos_start(self, v: Vehicle) -> None:
        self.submode = "pos"
        self.yaw = v.target_yaw()
        self.yaw_rate = 0.0
        self.dest_ne = stopping_point(v.ne, v.vel_ne, min(_LOITER_DECEL, v.nav.accel_max))
        self.dest_alt = v.alt
        v.nav.reset_xy(self.dest_ne)
        v.nav.reset_z(v.alt)

    def set_position(
        self, v: Vehicle, ne: tuple[float, float], alt: float, yaw: float | None
    ) -> None:
        """ModeGuided::set_destination: fly there at WPNAV_SPEED and hold."""
        if self.submode not in ("pos", "vel"):
            self.pos_start(v)
        self.submode = "pos"
        self.dest_ne = ne
        self.dest_alt = alt
        if yaw is not None:
            self.yaw = yaw

    def set_velocity(
        self, v: Vehicle, vel: tuple[float, float], climb: float, yaw: float | None, yaw_rate: float
    ) -> None:
        """ModeGuided::set_velaccel: a velocity for GUIDED_POSVEL_TIMEOUT (3 s)."""
        if self.submode not in ("pos", "vel"):
            self.pos_start(v)
        self.submode = "vel"
        self.vel = vel
        self.vel_climb = climb
        self.yaw_rate = yaw_rate
        if yaw is not None:
            self.yaw = yaw
        self.update_us = v.time_us

    def angle_start(self, v: Vehicle) -> None:
        """ModeGuided::angle_control_start: level, current target yaw, climb rate zero."""
        self.submode = "angle"
        self.angle = (0.0, 0.0, v.target_yaw())
        self.rates = (0.0, 0.0, 0.0)
        self.climb_or_thrust = 0.0
        self.use_thrust = False
        self.update_us = v.time_us
        self.timed_out = False
        self.pending.clear()
        v.nav.reset_z(v.alt)

    def stop(self, v: Vehicle) -> None:
        """ModeGuided::init(true): what an ill-formed target makes GUIDED do."""
        self.pos_start(v)

    def start_takeoff(self, v: Vehicle, alt: float) -> str | None:
        self.submode = "takeoff"
        self.yaw = v.target_yaw()
        self.takeoff.start(v, alt)
        return None

    @property
    def is_taking_off(self) -> bool:
        return self.submode == "takeoff"

    def set_angle(
        self, v: Vehicle, angle: Vec3 | None, rates: Vec3, climb_or_thrust: float, use_thrust: bool
    ) -> None:
        """ModeGuided::set_angle, acting ``v.target_latency_us`` after it is received
        (GUID_TIMEOUT counts from the receipt, as ArduCopter stamps it on arrival)."""
        if self.submode != "angle":
            self.angle_start(v)
        self.update_us = v.time_us
        self.timed_out = False
        self.pending.append(
            (v.time_us + v.target_latency_us, angle, rates, climb_or_thrust, use_thrust)
        )
        self._apply_due(v)

    def _apply_due(self, v: Vehicle) -> None:
        while self.pending and self.pending[0][0] <= v.time_us:
            _, angle, rates, climb_or_thrust, use_thrust = self.pending.popleft()
            if not use_thrust and self.use_thrust:
                v.nav.reset_z(v.alt)
            self.angle = angle
            self.rates = rates
            self.climb_or_thrust = climb_or_thrust
            self.use_thrust = use_thrust

    def run(self, v: Vehicle, dt: float) -> None:
        if self.submode == "angle":
            self.angle_run(v, dt)
        elif self.submode == "takeoff":
            if self.takeoff.run(v, dt, self.yaw):
                self.submode = "pos"
                self.dest_ne, self.dest_alt = v.nav.ne_target, v.nav.alt_target
        elif v.idle_on_ground():
            return
        elif self.submode == "vel":
            if v.time_us - self.update_us > _POSVEL_TIMEOUT_US:
                self.vel, self.vel_climb, self.yaw_rate = (0.0, 0.0), 0.0, 0.0
            n, e = v.nav.ne_target
            v.nav.ne_target = (n + self.vel[0] * dt, e + self.vel[1] * dt)
            v.nav.climb(self.vel_climb, dt)
            self.yaw = wrap_pi(self.yaw + self.yaw_rate * dt)
            v.fly_targets(dt, self.yaw, max(v.wp_speed, math.hypot(*self.vel) + 1.0))
        else:
            v.nav.approach_ne(self.dest_ne, v.wp_speed, dt)
            v.nav.approach_alt(self.dest_alt, dt, v.speed_up, v.speed_down)
            v.fly_targets(dt, self.yaw, v.wp_speed)

    def angle_run(self, v: Vehicle, dt: float) -> None:
        """ModeGuided::angle_control_run."""
        self._apply_due(v)
        untargeted_us = v.time_us - self.update_us
        v.target_gap_max_us = max(v.target_gap_max_us, untargeted_us)
        if untargeted_us > v.params["GUID_TIMEOUT"] * 1e6:
            if not self.timed_out:
                self.timed_out = True
                v.note_guided_timeout()
            self.angle = (0.0, 0.0, v.target_yaw())
            self.rates = (0.0, 0.0, 0.0)
            if self.use_thrust:
                v.nav.reset_z(v.alt)
                self.use_thrust = False
            self.climb_or_thrust = 0.0
        positive = self.climb_or_thrust > 0.0
        if v.armed and positive:
            v.auto_armed = True
        if not v.auto_armed or (v.land_complete and not positive):
            v.idle_on_ground()
            return
        if v.land_complete:
            v.nav.reset_z(v.alt)  # landed with a positive demand: take off
        if self.angle is None:
            # body rates only: integrate them into the target, as input_rate_bf does
            t = v.target_attitude()
            target: Vec3 = (
                t[0] + self.rates[0] * dt,
                t[1] + self.rates[1] * dt,
                t[2] + self.rates[2] * dt,
            )
            rate_only = True
        else:
            r, p, y = self.angle
            # input_quaternion advances the demand by the body rates between updates
            self.angle = (
                r + self.rates[0] * dt,
                p + self.rates[1] * dt,
                wrap_pi(y + self.rates[2] * dt),
            )
            target = self.angle
            rate_only = False
        roll, pitch = v.clamp_lean(target[0], target[1])
        v.demand(roll, pitch, target[2], self.rates, rate_only)
        if self.use_thrust:
            v.collective = v.boosted_collective(max(0.0, self.climb_or_thrust))
        else:
            v.nav.climb(self.climb_or_thrust, dt)
            v.collective = v.nav.thrust(v.alt, v.climb_rate, v.y1[0], v.y1[1], dt)


class GuidedNoGps(Guided):
    number, name = mavlink.COPTER_MODE_GUIDED_NOGPS, "GUIDED_NOGPS"
    user_takeoff = False
    requires_position = False

    def enter(self, v: Vehicle) -> str | None:
        self.angle_start(v)
        return None

    def stop(self, v: Vehicle) -> None:
        self.angle_start(v)
