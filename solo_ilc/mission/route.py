"""What a waypoint mission means for one pass: the points it flies through in metres from
home, where it stops and for how long, the speeds in force on each leg, and the heading rule.

Supported commands (anything else is refused with its line):
- item 0: home (NAV_WAYPOINT, or command 0 as Mission Planner writes it), frame 0 (AMSL);
- NAV_TAKEOFF, only right after home: the altitude the preflight climbs to;
- NAV_WAYPOINT: a straight leg from the previous point to this one; param1 > 0 makes it
  stop and hold there that many seconds. param2..4 (acceptance radius, pass radius, yaw)
  are ignored, as ArduCopter ignores them (its yaw comes from WP_YAW_BEHAVIOR or
  CONDITION_YAW);
- NAV_SPLINE_WAYPOINT: a curved leg to this point, part of one smooth spline through the
  run of consecutive spline waypoints; param1 > 0 holds as for NAV_WAYPOINT;
- NAV_LOITER_TIME: stop at the point and hold param1 seconds;
- DO_CHANGE_SPEED: param1 0/1 = horizontal speed, 2 = climb, 3 = descent; param2 m/s
  (-1 = unchanged); in force from the leg that starts at the previous point;
- CONDITION_YAW with param4 = 0 (absolute), before the pass's first leg: the heading is
  held at param1 degrees for the whole pass. Without it the heading follows the path.

The pass starts at the first point after home/takeoff (the reset brings the vehicle there)
and ends at the last one.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

from pymavlink import mavutil

from solo_ilc.mission.errors import at_line
from solo_ilc.mission.mission_reference import GeoPoint
from solo_ilc.mission.wpl import WplItem

NAV_WAYPOINT = 16
NAV_LOITER_TIME = 19
NAV_TAKEOFF = 22
NAV_SPLINE_WAYPOINT = 82
CONDITION_YAW = 115
DO_CHANGE_SPEED = 178
SUPPORTED = (
    NAV_WAYPOINT,
    NAV_SPLINE_WAYPOINT,
    NAV_LOITER_TIME,
    NAV_TAKEOFF,
    CONDITION_YAW,
    DO_CHANGE_SPEED,
)
POSITION_FRAMES = {0: False, 3: True, 5: False, 6: True}  # frame -> altitude relative to home
# ArduPilot's Location: metres per degree of latitude (LATLON_TO_M * 1e7).
M_PER_DEG = 111318.84502145034
MAX_RANGE = 10_000.0  # m from home: beyond it the flat-earth map and a typo are both likely
MAX_SPEED = 20.0  # m/s, beyond a Solo


@dataclass(frozen=True)
class Speeds:
    cruise: float
    climb: float
    descent: float


@dataclass(frozen=True)
class RoutePoint:
    """A point of the path: metres north, east, down from home; hold time at it; the speeds
    in force on the leg that leaves it; whether the leg that arrives at it is a spline (as
    ArduPilot, the destination's command sets the leg's shape)."""

    line: int
    ned: tuple[float, float, float]
    hold: float
    speeds: Speeds
    spline: bool = False


@dataclass(frozen=True)
class Route:
    home: GeoPoint
    takeoff_altitude: float
    points: tuple[RoutePoint, ...]
    fixed_yaw: float | None  # rad, None = follow the path


def command_name(cmd: int) -> str:
    entry = mavutil.mavlink.enums["MAV_CMD"].get(cmd)
    return f"{entry.name} ({cmd})" if entry is not None else f"command {cmd}"


def build_route(
    path: str | Path, items: tuple[WplItem, ...], default: Speeds, min_altitude: float
) -> Route:
    home_item = items[0]
    if home_item.command not in (0, NAV_WAYPOINT) or home_item.frame != 0:
        raise at_line(
            path,
            home_item.line,
            "item 0 must be home: NAV_WAYPOINT in frame 0 (MAV_FRAME_GLOBAL, "
            f"altitude above sea level), got {command_name(home_item.command)} in frame "
            f"{home_item.frame}",
        )
    home = GeoPoint(home_item.lat, home_item.lon, home_item.alt)
    if home.lat == 0.0 and home.lon == 0.0:
        raise at_line(path, home_item.line, "home is at 0, 0: set the home position")
    speeds = default
    takeoff_alt: float | None = None
    fixed_yaw: float | None = None
    points: list[RoutePoint] = []
    for it in items[1:]:
        if it.command not in SUPPORTED:
            names = ", ".join(command_name(c) for c in SUPPORTED)
            known = it.command in mavutil.mavlink.enums["MAV_CMD"]
            what = "is not supported in a pass" if known else "is not a MAVLink command"
            raise at_line(path, it.line, f"{command_name(it.command)} {what} (supported: {names})")
        if it.command == NAV_TAKEOFF:
            if it is not items[1]:
                raise at_line(path, it.line, "NAV_TAKEOFF is only allowed right after home")
            takeoff_alt = _altitude(path, it, home, min_altitude)
        elif it.command == CONDITION_YAW:
            if len(points) > 1:
                raise at_line(
                    path,
                    it.line,
                    "CONDITION_YAW after the pass has started moving is not "
                    "supported: the heading is held for the whole pass or follows the path",
                )
            if it.params[3] != 0:
                raise at_line(path, it.line, "CONDITION_YAW must be absolute (param4 = 0)")
            if not 0.0 <= it.params[0] < 360.0:
                raise at_line(
                    path, it.line, f"yaw angle param1 must be in [0, 360), got {it.params[0]:g}"
                )
            fixed_yaw = math.radians(it.params[0])
        elif it.command == DO_CHANGE_SPEED:
            speeds = _changed_speed(path, it, speeds)
            if points:
                points[-1] = dataclasses.replace(points[-1], speeds=speeds)
        else:
            ned = _local_ned(path, it, home, min_altitude)
            hold = it.params[0]
            if hold < 0:
                raise at_line(path, it.line, f"hold time param1 must be >= 0 s, got {hold:g}")
            if points and math.dist(ned, points[-1].ned) < 0.1:
                raise at_line(
                    path,
                    it.line,
                    f"point coincides with the previous one at line "
                    f"{points[-1].line}: merge them (use param1 to hold)",
                )
            points.append(RoutePoint(it.line, ned, hold, speeds, it.command == NAV_SPLINE_WAYPOINT))
    if len(points) < 2:
        raise at_line(
            path,
            items[-1].line,
            f"a pass needs at least two points after home (a start and a goal), got {len(points)}",
        )
    if takeoff_alt is None:
        takeoff_alt = -points[0].ned[2]
    return Route(home, takeoff_alt, tuple(points), fixed_yaw)


def _changed_speed(path: str | Path, it: WplItem, speeds: Speeds) -> Speeds:
    kind, value = it.params[0], it.params[1]
    if value == -1:
        return speeds
    if not 0 < value <= MAX_SPEED:
        raise at_line(
            path, it.line, f"speed param2 must be in (0, {MAX_SPEED:g}] m/s or -1, got {value:g}"
        )
    if kind in (0, 1):
        return Speeds(value, speeds.climb, speeds.descent)
    if kind == 2:
        return Speeds(speeds.cruise, value, speeds.descent)
    if kind == 3:
        return Speeds(speeds.cruise, speeds.climb, value)
    raise at_line(path, it.line, f"speed type param1 must be 0..3, got {kind:g}")


def _altitude(path: str | Path, it: WplItem, home: GeoPoint, min_altitude: float) -> float:
    relative = POSITION_FRAMES.get(it.frame)
    if relative is None:
        entry = mavutil.mavlink.enums["MAV_FRAME"].get(it.frame)
        name = entry.name if entry is not None else "unknown"
        raise at_line(
            path,
            it.line,
            f"frame {it.frame} ({name}) is not supported; use 3 "
            "(MAV_FRAME_GLOBAL_RELATIVE_ALT) or 0 (MAV_FRAME_GLOBAL)",
            field="field 3, frame",
        )
    alt = it.alt if relative else it.alt - home.alt_amsl
    if alt < min_altitude:
        raise at_line(
            path,
            it.line,
            f"altitude {alt:.2f} m above home is below the minimum {min_altitude:g} m",
            field="field 11, altitude",
        )
    return alt


def _local_ned(
    path: str | Path, it: WplItem, home: GeoPoint, min_altitude: float
) -> tuple[float, float, float]:
    """Flat-earth metres from home, as ArduPilot's Location::get_distance_NE."""
    alt = _altitude(path, it, home, min_altitude)
    if it.lat == 0.0 and it.lon == 0.0:
        raise at_line(path, it.line, "position 0, 0 is not a place (an unset waypoint?)")
    north = (it.lat - home.lat) * M_PER_DEG
    east = (it.lon - home.lon) * M_PER_DEG * math.cos(math.radians(home.lat))
    dist = math.hypot(north, east)
    if dist > MAX_RANGE:
        raise at_line(path, it.line, f"{dist:.0f} m from home, beyond {MAX_RANGE:g} m")
    return (north, east, -alt)
