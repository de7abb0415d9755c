"""Compile a waypoint mission into the pass's reference.

Path: smooth curves through the points (``curve``), split where the mission stops (holds);
time law from rest to rest within the speed, acceleration and jerk settings (``timelaw``);
attitude by flatness from the planned acceleration (``flatness``), heading from the path or
held by CONDITION_YAW; climb rate from the vertical speed. The pass hovers at the start
point before moving, so x_d(0) is the settled hover state the reset leaves the vehicle in
(an error at k = 0 is the one thing learning cannot remove), and at the end, so the loop's
lag settles inside the pass.

The plan aims at ``lean_fraction`` of the lean limit; box shaping can overshoot a local
speed cap slightly, so the plan is checked and redone with lower caps until it fits. The
final check against the vehicle's limits is ``limits.validate_reference``.
"""

from __future__ import annotations

import hashlib
import itertools
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from solo_ilc.configio import spec
from solo_ilc.control.reference import Reference
from solo_ilc.mission.curve import curve_through
from solo_ilc.mission.errors import MissionError, at_line
from solo_ilc.mission.flatness import heading_of, roll_pitch_from_acceleration
from solo_ilc.mission.limits import MissionLimits
from solo_ilc.mission.mission_reference import MissionReference, Phase, StartState
from solo_ilc.mission.route import Route, RoutePoint, Speeds, build_route
from solo_ilc.mission.smooth import smoothstep5
from solo_ilc.mission.timelaw import box_shaped_speed, distance_of, max_speed_profile, time_of
from solo_ilc.mission.wpl import read_wpl

FloatArray = NDArray[np.float64]
REPLAN_FACTOR = 0.85
REPLANS = 8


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
            doc="plan within this share of the lean limit, "
            "leaving the rest to the controller's corrections",
        ),
    )
    hold_start: float = field(default=1.0, metadata=spec(ge=0, doc="s hovering before moving"))
    hold_end: float = field(default=2.0, metadata=spec(ge=0, doc="s hovering after arriving"))
    min_altitude: float = field(default=2.0, metadata=spec(gt=0, doc="m above home"))
    gravity: float = field(default=9.81, metadata=spec(gt=0, doc="m/s^2"))


@dataclass
class _Piece:
    """One stretch of the pass on the sample grid: positions and headings (None for holds,
    whose heading turns between the neighbours')."""

    label: str
    line: int | None
    position: FloatArray
    heading: FloatArray | None


def compile_waypoints(
    path: str | Path, data: bytes, dt: float, limits: MissionLimits, options: PathOptions
) -> MissionReference:
    items = read_wpl(path, data)
    default = Speeds(options.speed, options.climb, options.descent)
    route = build_route(path, items, default, options.min_altitude)
    budget = options.gravity * math.tan(math.radians(options.lean_fraction * limits.lean_max))
    factor = 1.0
    for _ in range(REPLANS):
        pieces = _plan(path, route, dt, options, budget, factor)
        x1d, pos, vel, acc = _attitude(path, route, pieces, dt, options.gravity)
        lean = np.degrees(np.max(np.hypot(x1d[:, 0], x1d[:, 1])))
        if lean <= options.lean_fraction * limits.lean_max:
            break
        factor *= REPLAN_FACTOR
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
        acceleration=acc,
        gravity=options.gravity,
    )


def _plan(
    path: str | Path, route: Route, dt: float, options: PathOptions, budget: float, factor: float
) -> list[_Piece]:
    pts = route.points
    stops = [0] + [i for i in range(1, len(pts) - 1) if pts[i].hold > 0] + [len(pts) - 1]
    first, last = pts[0], pts[-1]
    pieces = [
        _hold(f"hover at the start (line {first.line})", first, options.hold_start + first.hold, dt)
    ]
    for a, b in itertools.pairwise(stops):
        pieces.append(_segment(path, pts[a : b + 1], dt, options, budget, factor))
        if b != len(pts) - 1:
            pieces.append(_hold(f"hold at line {pts[b].line}", pts[b], pts[b].hold, dt))
    pieces.append(
        _hold(
            f"hover at the end (line {last.line})",
            last,
            max(options.hold_end + last.hold, 3 * dt),
            dt,
        )
    )
    return pieces


def _hold(label: str, point: RoutePoint, seconds: float, dt: float) -> _Piece:
    n = round(seconds / dt)
    return _Piece(label, point.line, np.tile(np.asarray(point.ned), (n, 1)), None)


def _segment(
    path: str | Path,
    pts: tuple[RoutePoint, ...],
    dt: float,
    options: PathOptions,
    budget: float,
    factor: float,
) -> _Piece:
    try:
        curve = curve_through(np.array([p.ned for p in pts]))
    except ValueError as exc:
        raise at_line(path, pts[0].line, f"path from here to line {pts[-1].line}: {exc}") from None
    leg = np.clip(np.searchsorted(curve.u_knots, curve.u, side="right") - 1, 0, len(pts) - 2)
    cruise = np.array([p.speeds.cruise for p in pts[:-1]])[leg]
    climb = np.array([p.speeds.climb for p in pts[:-1]])[leg]
    descent = np.array([p.speeds.descent for p in pts[:-1]])[leg]
    a_h = factor * min(options.accel, budget / math.sqrt(2.0))
    a_z = factor * options.accel_z
    up = -curve.tangent[:, 2]
    horizontal = np.hypot(curve.tangent[:, 0], curve.tangent[:, 1])
    with np.errstate(divide="ignore"):
        cap = np.minimum.reduce(
            [
                factor * cruise / np.maximum(horizontal, 1e-9),
                np.sqrt(a_h / np.maximum(curve.curvature, 1e-12)),
                np.where(up > 0, factor * climb / np.abs(up), np.inf),
                np.where(up < 0, factor * descent / np.abs(up), np.inf),
            ]
        )
        accel = np.minimum(a_h / np.maximum(horizontal, 1e-9), a_z / np.maximum(np.abs(up), 1e-9))
    v = max_speed_profile(curve.s, cap, accel)
    t = time_of(curve.s, v)
    t1 = a_h / options.jerk
    sdot = box_shaped_speed(t, v, dt, t1, 0.5 * t1)
    s, _ = distance_of(sdot, dt, curve.length)
    position, tangent = curve.at(s)
    return _Piece(
        f"path from line {pts[0].line} to line {pts[-1].line}",
        pts[0].line,
        position,
        heading_of(tangent, 0.0),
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
