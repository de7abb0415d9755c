"""AUTO: fly the uploaded mission with the simple navigation of navigation.py.

Nav commands run one at a time (TAKEOFF, WAYPOINT with its hold time, LOITER_TIME,
LOITER_UNLIM, RETURN_TO_LAUNCH, LAND); DO_CHANGE_SPEED and DO_JUMP act as they are
passed; anything else is skipped with a STATUSTEXT. A waypoint is reached when the
target has arrived and the vehicle is within WPNAV_RADIUS. At the end of the mission the
vehicle holds position, or disarms if it is on the ground, as ArduCopter does.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl.vehicle.flight_modes import Mode, Rtl, Takeoff, land_run
from sitl.vehicle.mission import NAV_COMMANDS, MissionItem
from sitl.vehicle.navigation import stopping_point

if TYPE_CHECKING:
    from sitl.vehicle.vehicle import Vehicle

_C = mavlink


class Auto(Mode):
    number, name = mavlink.COPTER_MODE_AUTO, "AUTO"
    armable = False
    requires_position = True

    def __init__(self) -> None:
        self.takeoff = Takeoff()
        self.rtl = Rtl()
        self.item: MissionItem | None = None
        self.stage = ""
        self.hold_until = 0
        self.target_alt = 0.0
        self.target_ne = (0.0, 0.0)
        self.speed: float | None = None
        self.jumps: dict[int, int] = {}

    def enter(self, v: Vehicle) -> str | None:
        items = v.mission
        first_nav = next((it for it in items[1:] if it.command in NAV_COMMANDS), None)
        if (
            v.armed
            and v.land_complete
            and (first_nav is None or first_nav.command != mavlink.MAV_CMD_NAV_TAKEOFF)
        ):
            return "Auto: Missing Takeoff Cmd"
        self.yaw = v.target_yaw()
        self.speed = None
        self.jumps = {}
        v.nav.reset_xy(stopping_point(v.ne, v.vel_ne, 5.0))
        v.nav.reset_z(v.alt)
        self.start_item(v, max(1, v.mission_current))
        return None

    @property
    def is_taking_off(self) -> bool:
        return self.item is not None and self.item.command == mavlink.MAV_CMD_NAV_TAKEOFF

    @property
    def is_landing(self) -> bool:
        return self.item is not None and self.item.command == mavlink.MAV_CMD_NAV_LAND

    def start_item(self, v: Vehicle, seq: int) -> None:
        """Run DO items from ``seq`` on until the next nav command, then start it."""
        items = v.mission
        while seq < len(items):
            it = items[seq]
            if it.command in NAV_COMMANDS:
                self.begin_nav(v, it)
                return
            seq = self.do_command(v, it)
        self.item = None
        self.stage = "done"
        v.set_mission_current(len(items) - 1 if len(items) > 1 else 0)
        v.text(mavlink.MAV_SEVERITY_INFO, "Mission: complete")
        v.nav.reset_xy(stopping_point(v.ne, v.vel_ne, 5.0))

    def do_command(self, v: Vehicle, it: MissionItem) -> int:
        """Execute a DO command; returns the next item's index."""
        if it.command == _C.MAV_CMD_DO_CHANGE_SPEED and it.param2 > 0:
            self.speed = it.param2
        elif it.command == _C.MAV_CMD_DO_JUMP:
            left = self.jumps.get(it.seq, int(it.param2))
            if left != 0:
                self.jumps[it.seq] = left - 1 if left > 0 else left
                return int(it.param1)
        else:
            v.text(mavlink.MAV_SEVERITY_WARNING, f"Mission: command {it.command} skipped")
        return it.seq + 1

    def begin_nav(self, v: Vehicle, it: MissionItem) -> None:
        self.item = it
        self.stage = "go"
        v.set_mission_current(it.seq)
        if it.command == _C.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            self.rtl.enter(v)
            return
        here = v.location()
        loc, alt = it.target(v.home, here, v.alt)
        self.target_ne = v.origin.ne_to(loc)
        self.target_alt = alt
        if it.command == _C.MAV_CMD_NAV_TAKEOFF:
            self.takeoff.target = None
            if not v.land_complete:
                self.takeoff.start(v, max(alt, v.alt))

    def finish_nav(self, v: Vehicle) -> None:
        assert self.item is not None
        v.mission_reached(self.item.seq)
        self.start_item(v, self.item.seq + 1)

    def run(self, v: Vehicle, dt: float) -> None:
        it = self.item
        if it is None:
            if v.land_complete:
                v.idle_on_ground()
                if v.armed:
                    v.disarm("Mission complete, landed")
                return
            v.nav.climb(0.0, dt)
            v.fly_targets(dt, self.yaw, v.wp_speed)
            return
        cmd = it.command
        if cmd == _C.MAV_CMD_NAV_TAKEOFF:
            self.run_takeoff(v, dt)
        elif cmd == _C.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            self.rtl.run(v, dt)
            if v.land_complete and not v.armed:
                self.item = None
        elif cmd == _C.MAV_CMD_NAV_LAND:
            self.run_land(v, dt)
        else:
            self.run_waypoint(v, dt, it)

    def run_takeoff(self, v: Vehicle, dt: float) -> None:
        if self.takeoff.target is None:
            if not v.auto_armed:
                v.idle_on_ground()
                return
            self.takeoff.start(v, self.target_alt)
        if self.takeoff.run(v, dt, self.yaw):
            self.finish_nav(v)

    def run_land(self, v: Vehicle, dt: float) -> None:
        if self.stage == "go":
            if self.fly_to(v, dt, keep_alt=True):
                self.stage = "descend"
            return
        land_run(v, dt, self.yaw)
        if not v.armed:
            self.item = None

    def run_waypoint(self, v: Vehicle, dt: float, it: MissionItem) -> None:
        if self.stage == "go":
            if not self.fly_to(v, dt, keep_alt=False):
                return
            self.stage = "hold"
            hold_s = it.param1 if it.command != _C.MAV_CMD_NAV_LOITER_UNLIM else math.inf
            self.hold_until = v.time_us + int(min(hold_s, 1e6) * 1e6)
            if it.command == _C.MAV_CMD_NAV_WAYPOINT and it.param1 <= 0:
                self.finish_nav(v)
                return
        v.fly_targets(dt, self.yaw, v.wp_speed)
        if it.command != _C.MAV_CMD_NAV_LOITER_UNLIM and v.time_us >= self.hold_until:
            self.finish_nav(v)

    def fly_to(self, v: Vehicle, dt: float, *, keep_alt: bool) -> bool:
        """One step towards the item's target; True once it is reached."""
        speed = self.speed or v.wp_speed
        rest = v.nav.approach_ne(self.target_ne, speed, dt)
        at_alt = keep_alt or v.nav.approach_alt(self.target_alt, dt, v.speed_up, v.speed_down)
        dn, de = self.target_ne[0] - v.ne[0], self.target_ne[1] - v.ne[1]
        dist = math.hypot(dn, de)
        if dist > 2.0 and v.params["WP_YAW_BEHAVIOR"] != 0:
            self.yaw = math.atan2(de, dn)
        v.fly_targets(dt, self.yaw, speed)
        radius = v.params["WPNAV_RADIUS"] * 0.01
        return (
            rest == 0.0
            and at_alt
            and dist <= radius
            and abs(self.target_alt - v.alt) < (radius if not keep_alt else math.inf)
        )
