"""Compile a waypoint mission into the pass's reference.

Path: what the waypoints say, as ArduCopter's AUTO flies them, split where the pass stops
(``_stops``: holds, corners sharper than ``max_turn``, changes between plain and spline
legs). Plain NAV_WAYPOINTs are straight legs with each corner rounded within
``corner_radius`` of its waypoint (``corners``); a run of NAV_SPLINE_WAYPOINTs is one smooth
spline through its points (``curve``). The planned path must stay within ``CORRIDOR_MARGIN``
of the straight legs between the waypoints beyond what its corners' rounding takes it (for
a spline: beyond ``corner_radius``); farther, it is refused naming the nearest waypoint's
line. Time law from rest to rest within the speed, acceleration and jerk settings, the jerk
and heading acceleration also limiting how fast curvature may change under the vehicle
(``timelaw``); attitude by flatness from the planned acceleration (``flatness``), heading
from the path or held by CONDITION_YAW, turning on the spot at stops; climb rate from the
vertical speed. The pass hovers at the start point before moving, so x_d(0) is the settled
hover state the reset leaves the vehicle in (an error at k = 0 is the one thing learning
cannot remove), and at the end, so the loop's lag settles inside the pass.

The plan aims at ``lean_fraction`` of the lean limit and of the heading acceleration
limit; the shaped speed can still lean a little more than its caps assume, so the plan is
checked and redone with lower caps until it fits. The final check against the vehicle's
limits is ``limits.validate_reference``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from solo_ilc.configio import spec
from solo_ilc.control.reference import Reference
from solo_ilc.mission.corners import distance_to_legs, rounded_legs
from solo_ilc.mission.curve import Curve, curve_through, sampled_curve
from solo_ilc.mission.errors import MissionError, at_line
from solo_ilc.mission.flatness import heading_of, roll_pitch_from_acceleration
from solo_ilc.mission.limits import MissionLimits
from solo_ilc.mission.mission_reference import MissionReference, Phase, StartState
from solo_ilc.mission.route import Route, RoutePoint, Speeds, build_route
from solo_ilc.mission.smooth import smoothstep5
from solo_ilc.mission.timelaw import speed_within_caps
from solo_ilc.mission.wpl import read_wpl

FloatArray = NDArray[np.float64]
REPLAN_FACTOR = 0.85
REPLANS = 8
CORRIDOR_MARGIN = 0.5  # m a path may stray from its legs beyond its corners' rounding
YAW_SLEW = math.radians(60.0)  # rad/s
YAW_ACCEL = math.radians(90.0)  # rad/s^2


@dataclass(frozen=True)
class PathOptions:
    """How waypoint paths are planned (the file's DO_CHANGE_SPEED overrides the speeds)."""

    speed: float = field(default=3.0, metadata=spec(gt=0, le=20, doc="m/s horizontal cruise"))
    climb: float = field(default=1.0, metadata=spec(gt=0, doc="m/s climb speed"))
    descent: float = field(default=0.7, metadata=spec(gt=0, doc="m/s descent speed"))
    accel: float = field(
        default=2.0, metadata=spec(gt=0, doc="m/s^2 horizontal, each of along and across the path")
    )
    accel_z: float = field(default=1.0, metadata=spec(gt=0, doc="m/s^2 vertical"))
    jerk: float = field(default=1.0, metadata=spec(gt=0, doc="m/s^3 along the path"))
    lean_fraction: float = field(
        default=0.8,
        metadata=spec(
            gt=0,
            le=1,
            doc="plan within this share of the lean limit (and of the heading "
            "acceleration limit where the heading follows the path), "
            "leaving the rest to the controller's corrections",
        ),
    )
    hold_start: float = field(default=1.0, metadata=spec(ge=0, doc="s hovering before moving"))
    hold_end: float = field(default=2.0, metadata=spec(ge=0, doc="s hovering after arriving"))
    min_altitude: float = field(default=2.0, metadata=spec(gt=0, doc="m above home"))
    gravity: float = field(default=9.81, metadata=spec(gt=0, doc="m/s^2"))
    corner_radius: float = field(
        default=2.0,
        metadata=spec(
            gt=0,
            le=1000,
            doc="m; WPNAV_RADIUS / 100: a plain waypoint's corner is rounded within this "
            "distance of it (at most half of each adjacent leg)",
        ),
    )
    max_turn: float = field(
        default=120.0,
        metadata=spec(
            gt=0,
            lt=180,
            doc="deg; a plain waypoint that turns the path by more stops there "
            "instead of rounding the corner",
        ),
    )


@dataclass(frozen=True)
class _Budget:
    """What the plan may ask for: horizontal acceleration (m/s^2) within the lean it aims at,
    heading acceleration (rad/s^2; inf when the heading is held), and the factor the
    replanning scales speeds and accelerations by."""

    accel: float
    yaw_accel: float
    factor: float


@dataclass
class _Piece:
    """One stretch of the pass on the sample grid: positions and headings (None for holds,
    whose heading turns between the neighbours'); for a moving one, its farthest distance
    from the legs (m)."""

    label: str
    line: int | None
    position: FloatArray
    heading: FloatArray | None
    corridor: float = 0.0


def compile_waypoints(
    path: str | Path, data: bytes, dt: float, limits: MissionLimits, options: PathOptions
) -> MissionReference:
    items = read_wpl(path, data)
    default = Speeds(options.speed, options.climb, options.descent)
    route = build_route(path, items, default, options.min_altitude)
    yaw_limit = limits.accel_max[2]
    budget = _Budget(
        accel=options.gravity * math.tan(math.radians(options.lean_fraction * limits.lean_max)),
        yaw_accel=(
            math.inf
            if route.fixed_yaw is not None or yaw_limit is None
            else options.lean_fraction * math.radians(yaw_limit)
        ),
        factor=1.0,
    )
    for _ in range(REPLANS):
        pieces = _plan(path, route, dt, options, budget)
        x1d, pos, vel, acc = _attitude(path, route, pieces, dt, options.gravity)
        lean = np.degrees(np.max(np.hypot(x1d[:, 0], x1d[:, 1])))
        if lean <= options.lean_fraction * limits.lean_max:
            break
        budget = dataclasses.replace(budget, factor=budget.factor * REPLAN_FACTOR)
    n = len(x1d) - 2
    phases = _phases(pieces, dt)
    p0 = pos[0]
    return MissionReference(
        name=Path(path).stem,
        kind="waypoints",
        source=str(path),
        source_bytes=data,
        source_sha256=hashlib.sha256(data).hexdigest(),
        reference=Reference(dt=dt, x1d=x1d),
        climb_rate=-vel[:n, 2],
        start=StartState(float(p0[0]), float(p0[1]), float(-p0[2]), float(x1d[0, 2]), False),
        phases=phases,
        takeoff_altitude=route.takeoff_altitude,
        home=route.home,
        position=pos[:n],
        corridor=max(p.corridor for p in pieces),
        acceleration=acc,
        gravity=options.gravity,
    )


def _plan(
    path: str | Path, route: Route, dt: float, options: PathOptions, budget: _Budget
) -> list[_Piece]:
    pts = route.points
    stops = _stops(route, options.max_turn)
    legs = np.array([p.ned for p in pts])
    moving = [
        _segment(path, pts[a : b + 1], legs, dt, options, budget)
        for a, b in itertools.pairwise(stops)
    ]
    first, last = pts[0], pts[-1]
    pieces = [
        _hold(f"hover at the start (line {first.line})", first, options.hold_start + first.hold, dt)
    ]
    for (before, after), i in zip(itertools.pairwise(moving), stops[1:-1], strict=True):
        pieces.append(before)
        turn = 0.0 if route.fixed_yaw is not None else _heading_change(before, after)
        label = f"hold at line {pts[i].line}" if pts[i].hold > 0 else f"stop at line {pts[i].line}"
        pieces.append(_hold(label, pts[i], max(pts[i].hold, _turn_time(turn)), dt))
    pieces.append(moving[-1])
    pieces.append(
        _hold(
            f"hover at the end (line {last.line})",
            last,
            max(options.hold_end + last.hold, 3 * dt),
            dt,
        )
    )
    return [p for p in pieces if len(p.position)]


def _stops(route: Route, max_turn: float) -> list[int]:
    """Where the pass comes to rest: its ends, holds, where plain legs meet spline legs (each
    kind is planned on its own), and plain corners that turn by more than ``max_turn`` deg:
    beyond 120 deg a blend's peak curvature climbs fast (2.47 / L at 120 deg, 4.5 / L at 135,
    10.3 / L at 150, 94 / L at 170), so the corner would be crawled through anyway."""
    pts = route.points
    out = [0]
    for i in range(1, len(pts) - 1):
        incoming = np.subtract(pts[i].ned, pts[i - 1].ned)
        outgoing = np.subtract(pts[i + 1].ned, pts[i].ned)
        cos = incoming @ outgoing / (np.linalg.norm(incoming) * np.linalg.norm(outgoing))
        sharp = math.degrees(math.acos(min(1.0, max(-1.0, float(cos))))) > max_turn
        plain = not pts[i].spline and not pts[i + 1].spline
        if pts[i].hold > 0 or pts[i].spline != pts[i + 1].spline or (plain and sharp):
            out.append(i)
    return [*out, len(pts) - 1]


def _heading_change(before: _Piece, after: _Piece) -> float:
    """How far (rad) the heading turns at the stop between two moving pieces."""
    if before.heading is None or after.heading is None:
        return 0.0
    return abs(_short_turn(float(after.heading[0]) - float(before.heading[-1])))


def _turn_time(turn: float) -> float:
    """Seconds to turn the heading by ``turn`` rad at a stop along ``smoothstep5``, whose
    peak rate is 1.875 turn / T and peak acceleration 5.77 turn / T^2, within YAW_SLEW
    (ArduCopter's ATC_SLEW_YAW default, the rate AUTO slews its heading at) and YAW_ACCEL (a
    third of ATC_ACCEL_Y_MAX's default 270 deg/s^2, leaving the rest to the controller):
    5.6 s for 180 deg."""
    return max(1.875 * turn / YAW_SLEW, math.sqrt(5.77 * turn / YAW_ACCEL))


def _hold(label: str, point: RoutePoint, seconds: float, dt: float) -> _Piece:
    n = round(seconds / dt)
    return _Piece(label, point.line, np.tile(np.asarray(point.ned), (n, 1)), None)


def _segment(
    path: str | Path,
    pts: tuple[RoutePoint, ...],
    legs: FloatArray,
    dt: float,
    options: PathOptions,
    budget: _Budget,
) -> _Piece:
    curve, bound, why = _curve(path, pts, options.corner_radius)
    leg = np.clip(np.searchsorted(curve.u_knots, curve.u, side="right") - 1, 0, len(pts) - 2)
    cruise = np.array([p.speeds.cruise for p in pts[:-1]])[leg]
    climb = np.array([p.speeds.climb for p in pts[:-1]])[leg]
    descent = np.array([p.speeds.descent for p in pts[:-1]])[leg]
    factor = budget.factor
    a_h = factor * min(options.accel, budget.accel / math.sqrt(2.0))
    a_z = factor * options.accel_z
    up = -curve.tangent[:, 2]
    horizontal = np.hypot(curve.tangent[:, 0], curve.tangent[:, 1])
    # Flown at speed v, curvature changing at dk/ds turns the heading with acceleration
    # v^2 dk/ds and changes the lateral acceleration at the jerk v^3 dk/ds (the roll rate
    # times g): a rounded corner's curvature rises from 0 to its peak within a few metres.
    dk = np.maximum(np.abs(np.gradient(curve.curvature, curve.s)), 1e-12)
    with np.errstate(divide="ignore"):
        cap = np.minimum.reduce(
            [
                factor * cruise / np.maximum(horizontal, 1e-9),
                np.sqrt(a_h / np.maximum(curve.curvature, 1e-12)),
                np.cbrt(factor * options.jerk / dk),
                np.sqrt(factor * budget.yaw_accel / dk),
                np.where(up > 0, factor * climb / np.abs(up), np.inf),
                np.where(up < 0, factor * descent / np.abs(up), np.inf),
            ]
        )
        accel = np.minimum(a_h / np.maximum(horizontal, 1e-9), a_z / np.maximum(np.abs(up), 1e-9))
    t1 = a_h / options.jerk
    position, tangent = curve.at(speed_within_caps(curve.s, cap, accel, dt, t1, 0.5 * t1))
    corridor = _corridor(path, pts, position, legs, bound, why)
    return _Piece(
        f"path from line {pts[0].line} to line {pts[-1].line}",
        pts[0].line,
        position,
        heading_of(tangent, 0.0),
        corridor,
    )


def _curve(
    path: str | Path, pts: tuple[RoutePoint, ...], radius: float
) -> tuple[Curve, float, str]:
    """The stretch's curve, how far (m) it may leave the legs and why: for plain legs the
    margin plus the corners' own deviation; for a spline, which has no corners to measure, the
    margin plus ``radius``, as much room as a rounded corner has around its waypoint."""
    points = np.array([p.ned for p in pts])
    try:
        if pts[1].spline:
            why = (
                f"{CORRIDOR_MARGIN:g} m + corner_radius {radius:g} m for a spline; add points "
                "or use NAV_WAYPOINT (16)"
            )
            return curve_through(points), CORRIDOR_MARGIN + radius, why
        legs = rounded_legs(points, radius)
        why = f"{CORRIDOR_MARGIN:g} m + the corners' own {legs.deviation:.2f} m"
        return sampled_curve(legs.path, legs.u_knots), CORRIDOR_MARGIN + legs.deviation, why
    except ValueError as exc:
        raise at_line(path, pts[0].line, f"path from here to line {pts[-1].line}: {exc}") from None


def _corridor(
    path: str | Path,
    pts: tuple[RoutePoint, ...],
    position: FloatArray,
    legs: FloatArray,
    bound: float,
    why: str,
) -> float:
    """The planned stretch's farthest distance (m) from the mission's legs; refused beyond
    ``bound``, naming the stretch's waypoint nearest to where it strays most."""
    distance = distance_to_legs(position, legs)
    k = int(np.argmax(distance))
    worst = float(distance[k])
    if worst <= bound:
        return worst
    near = min(pts, key=lambda p: math.dist(p.ned, position[k]))
    raise at_line(
        path,
        near.line,
        f"the path from line {pts[0].line} to line {pts[-1].line} strays {worst:.2f} m from "
        f"the legs between the waypoints ({position[k, 0]:.1f} m north, {position[k, 1]:.1f} m "
        f"east of home), beyond the {bound:.2f} m allowed ({why})",
    )


def _attitude(
    path: str | Path, route: Route, pieces: list[_Piece], dt: float, g: float
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """(x1d, position, velocity, acceleration) for the whole pass from the planned pieces."""
    pos = np.concatenate([p.position for p in pieces])
    padded = np.concatenate([pos[:1], pos, pos[-1:]])  # at rest at both ends
    vel = (padded[2:] - padded[:-2]) / (2.0 * dt)
    acc = (padded[2:] - 2.0 * padded[1:-1] + padded[:-2]) / dt**2
    fixed = route.fixed_yaw
    yaw = _headings(pieces) if fixed is None else np.full(len(pos), fixed)
    try:
        roll, pitch = roll_pitch_from_acceleration(acc, yaw, g)
    except ValueError as exc:
        raise MissionError(path, "", str(exc)) from None
    return np.column_stack([roll, pitch, yaw]), pos, vel, acc


def _headings(pieces: list[_Piece]) -> FloatArray:
    """Headings of the moving pieces; holds keep the heading, or turn (smoothly, the short
    way) from the previous piece's last heading to the next piece's first."""
    moving = [p.heading for p in pieces if p.heading is not None]
    out: list[FloatArray] = []
    current = float(moving[0][0])
    for i, p in enumerate(pieces):
        if p.heading is not None:
            turns = round((current - float(p.heading[0])) / (2.0 * math.pi))
            h = p.heading + 2.0 * math.pi * turns  # continue without a 2 pi jump
            out.append(h)
            current = float(h[-1])
            continue
        nxt = next((q.heading for q in pieces[i + 1 :] if q.heading is not None), None)
        target = current if nxt is None else current + _short_turn(float(nxt[0]) - current)
        m = len(p.position)
        out.append(current + (target - current) * smoothstep5(np.arange(m) / max(m - 1, 1)))
        current = target
    return np.concatenate(out)


def _short_turn(d: float) -> float:
    return (d + math.pi) % (2.0 * math.pi) - math.pi


def _phases(pieces: list[_Piece], dt: float) -> tuple[Phase, ...]:
    out: list[Phase] = []
    k = 0
    for p in pieces:
        m = len(p.position)
        out.append(Phase(p.label, k * dt, (k + m - 1) * dt, p.line))
        k += m
    return tuple(out)
