"""Waypoint paths as AUTO flies them: straight legs between plain waypoints with corners
rounded near the waypoint, stops where the mission or the turn asks for one, splines
through spline waypoints, and a refusal when the plan leaves the corridor of its legs."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import pytest
from mission_files import Row, speed, spline_wp, wp, wpl_text

from solo_ilc.mission import (
    MissionError,
    MissionLimits,
    MissionReference,
    PathOptions,
    load_mission,
)
from solo_ilc.mission.corners import distance_to_legs
from solo_ilc.mission.timelaw import CAP_SLACK

# corners.py: a blend strays at most 0.26 L from its legs (0.2594 L at 90 deg).
BLEND_DEVIATION = 0.2594
MM = 2e-3  # the file's 1e-8 deg is about 1 mm: legs_of is that far from the planner's legs
LAWNMOWER = [(0, 0), (20, 0), (20, 6), (0, 6), (0, 12), (20, 12)]
BOX = [(0, 0), (20, 0), (20, 20), (0, 20), (0, 0)]
ZIGZAG = [(0, 0), (10, 8), (20, 0), (30, 8), (40, 0)]


def compile_rows(
    write: Callable[..., Path], rows: Sequence[Row], **opts: float
) -> MissionReference:
    return load_mission(write(wpl_text(rows)), 0.01, options=PathOptions(**opts))


def legs_of(points: Sequence[tuple[float, float]], alt: float = 10.0) -> np.ndarray:
    return np.array([(n, e, -alt) for n, e in points], dtype=np.float64)


def speed_of(m: MissionReference) -> np.ndarray:
    assert m.position is not None
    return np.linalg.norm(np.gradient(m.position, m.dt, axis=0), axis=1)


def assert_smooth_and_within_lean(m: MissionReference) -> None:
    ref = m.reference
    lean = np.degrees(np.hypot(ref.x1d[:, 0], ref.x1d[:, 1]))
    assert np.max(lean) <= 0.8 * MissionLimits().lean_max  # lean_fraction of the Solo's 20
    # A step in attitude (an acceleration step) or in attitude rate (a jerk step) shows as
    # one large sample-to-sample change of x2d. Roll and pitch: 1 deg/s per sample is
    # 100 deg/s^2, a tenth of ATC_ACCEL_R/P_MAX, the bound the shipped missions are held to
    # (test_flatness); yaw: the heading acceleration the plan allows itself, lean_fraction of
    # ATC_ACCEL_Y_MAX.
    jumps = np.degrees(np.max(np.abs(np.diff(ref.x2d, axis=0)), axis=0))
    yaw_accel = 0.8 * 270.0  # deg/s^2, lean_fraction of ATC_ACCEL_Y_MAX's default
    assert np.all(jumps < (1.0, 1.0, yaw_accel * m.dt)), jumps


@pytest.mark.parametrize("points", [LAWNMOWER, BOX, ZIGZAG], ids=["lawnmower", "box", "zigzag"])
def test_plain_legs_are_straight_with_corners_rounded_near_their_waypoints(
    write_mission: Callable[..., Path], points: list[tuple[float, float]]
) -> None:
    radius = PathOptions().corner_radius
    m = compile_rows(write_mission, [wp(n, e, 10) for n, e in points])
    assert m.position is not None
    legs = legs_of(points)
    d = distance_to_legs(m.position, legs)
    # The spline through these points swung up to 18.3 m (RMS 9.3 m) outside the lawnmower.
    assert np.max(d) <= BLEND_DEVIATION * radius + MM
    assert m.corridor == pytest.approx(np.max(d), abs=MM)
    # Off the legs only where a corner is rounded, within corner_radius of its waypoint,
    # and the corner is cut: the path never reaches an interior waypoint.
    near = np.min(np.linalg.norm(m.position[:, None, :] - legs[None, 1:-1], axis=2), axis=1)
    assert np.all(near[d > MM] <= radius)
    assert np.sqrt(np.mean(d**2)) < 0.25 * np.max(d)  # most of the pass is on a straight leg
    for w in legs[1:-1]:
        assert np.min(np.linalg.norm(m.position - w, axis=1)) > 0.1
    # Rounding does not stop the vehicle: it is moving everywhere between start and goal.
    moving = next(p for p in m.phases if p.label.startswith("path"))
    k0, k1 = round(moving.t_start / m.dt), round(moving.t_end / m.dt)
    v = speed_of(m)[k0:k1]
    assert np.all(v[round(5 / m.dt) : -round(5 / m.dt)] > 0.3)
    np.testing.assert_allclose(m.position[-1], legs[-1], atol=MM)
    assert_smooth_and_within_lean(m)


@pytest.mark.parametrize("points", [LAWNMOWER, BOX, ZIGZAG], ids=["lawnmower", "box", "zigzag"])
def test_corners_are_flown_at_the_curvature_speed_cap(
    write_mission: Callable[..., Path], points: list[tuple[float, float]]
) -> None:
    # With a jerk of 5 m/s^3 the change of curvature no longer limits the speed in the
    # corners, sqrt(accel / curvature) does: the lateral acceleration reaches accel and
    # stays within the time law's slack (1 % in speed, so 2 % in v^2 k), plus 1e-3 for the
    # second differences of the sampled positions.
    accel = 1.0
    m = compile_rows(write_mission, [wp(n, e, 10) for n, e in points], jerk=5.0, accel=accel)
    assert m.position is not None
    v = np.diff(m.position, axis=0) / m.dt
    a = np.diff(m.position, 2, axis=0) / m.dt**2
    mid = 0.5 * (v[1:] + v[:-1])
    tangent = mid / np.maximum(np.linalg.norm(mid, axis=1), 1e-9)[:, None]
    lateral = np.linalg.norm(a - np.sum(a * tangent, axis=1)[:, None] * tangent, axis=1)
    assert np.max(lateral) > 0.95 * accel
    assert np.max(lateral) <= ((1.0 + CAP_SLACK) ** 2 + 1e-3) * accel


def test_a_single_long_leg_is_flown_exactly_on_its_line(
    write_mission: Callable[..., Path],
) -> None:
    m = compile_rows(write_mission, [wp(0, 0, 10), wp(60, 35, 14)])
    assert m.position is not None
    a, b = m.position[0], m.position[-1]
    d = distance_to_legs(m.position, np.array([a, b]))
    assert np.max(d) < 1e-9
    assert m.corridor is not None and m.corridor < 1e-6
    assert_smooth_and_within_lean(m)


def phase(m: MissionReference, label: str) -> tuple[int, int]:
    p = next(p for p in m.phases if p.label == label)
    return round(p.t_start / m.dt), round(p.t_end / m.dt)


def test_a_hold_stops_at_the_waypoint_itself(write_mission: Callable[..., Path]) -> None:
    rows = [wp(0, 0, 10), wp(20, 0, 10, hold=3.0), wp(20, 20, 10), wp(40, 20, 10)]
    m = compile_rows(write_mission, rows)
    assert m.position is not None
    k0, k1 = phase(m, "hold at line 4")
    corner = legs_of([(20, 0)])[0]
    np.testing.assert_allclose(m.position[k0 : k1 + 1], np.tile(corner, (k1 + 1 - k0, 1)), atol=MM)
    assert np.max(speed_of(m)[k0 : k1 + 1]) < 1e-9
    # The corner without a hold (line 5) is rounded: the path never reaches it.
    assert np.min(np.linalg.norm(m.position - legs_of([(20, 20)])[0], axis=1)) > 0.1
    assert not any(p.label == "stop at line 5" for p in m.phases)
    assert_smooth_and_within_lean(m)


@pytest.mark.parametrize(("max_turn", "stops"), [(120.0, True), (170.0, False)])
def test_a_turn_sharper_than_max_turn_stops_there(
    write_mission: Callable[..., Path], max_turn: float, stops: bool
) -> None:
    # 150 deg at line 4: back along a leg 30 deg off the first.
    back = (20 - 20 * math.cos(math.radians(30)), 20 * math.sin(math.radians(30)))
    rows = [wp(0, 0, 10), wp(20, 0, 10), wp(*back, 10)]
    m = compile_rows(write_mission, rows, max_turn=max_turn)
    assert m.position is not None
    corner = legs_of([(20, 0)])[0]
    closest = np.min(np.linalg.norm(m.position - corner, axis=1))
    labels = [p.label for p in m.phases]
    if stops:
        assert "stop at line 4" in labels
        k0, k1 = phase(m, "stop at line 4")
        np.testing.assert_allclose(m.position[k0], corner, atol=MM)
        assert np.max(speed_of(m)[k0 : k1 + 1]) < 1e-9
        # It turns its heading by the 150 deg on the spot.
        yaw = m.reference.x1d[:, 2]
        assert abs(yaw[k1] - yaw[k0]) == pytest.approx(math.radians(150), abs=1e-3)
    else:
        assert "stop at line 4" not in labels
        assert closest > 0.01
    assert_smooth_and_within_lean(m)


def test_spline_waypoints_pass_through_their_points(write_mission: Callable[..., Path]) -> None:
    pts = [(10 * math.sin(a), 10 - 10 * math.cos(a)) for a in np.linspace(0, math.pi, 9)]
    m = compile_rows(write_mission, [spline_wp(n, e, 10) for n, e in pts])
    assert m.position is not None
    for w in legs_of(pts):
        assert np.min(np.linalg.norm(m.position - w, axis=1)) < 0.02
    assert not any(p.label.startswith("stop") for p in m.phases)
    # A half circle of 10 m at the default 3 m/s: roll near atan(v^2 / (R g)) mid-way.
    mid = m.n // 2
    assert np.degrees(abs(m.reference.x1d[mid, 0])) == pytest.approx(
        math.degrees(math.atan(9.0 / (10 * 9.81))), abs=0.5
    )
    assert_smooth_and_within_lean(m)


def test_plain_and_spline_legs_meet_at_a_stop(write_mission: Callable[..., Path]) -> None:
    rows = [wp(0, 0, 10), wp(20, 0, 10), spline_wp(28, 6, 10), spline_wp(30, 15, 10)]
    m = compile_rows(write_mission, rows)
    assert m.position is not None
    k0, _ = phase(m, "stop at line 4")
    np.testing.assert_allclose(m.position[k0], legs_of([(20, 0)])[0], atol=MM)
    assert speed_of(m)[k0] < 1e-9
    # The plain leg before it is straight.
    first = m.position[:k0]
    assert np.max(np.abs(first[:, 1])) < MM
    assert_smooth_and_within_lean(m)


def test_do_change_speed_holds_on_its_legs(write_mission: Callable[..., Path]) -> None:
    rows = [wp(n, e, 10) for n, e in LAWNMOWER]
    rows.insert(3, speed(1.5))  # from the leg leaving (20, 6), line 5
    m = compile_rows(write_mission, rows)
    assert m.position is not None
    v = speed_of(m)
    legs = legs_of(LAWNMOWER)
    first_leg = distance_to_legs(m.position, legs[:2]) < MM
    assert np.max(v[first_leg]) > 2.9  # the default 3 m/s before the change
    # Past the middle of the corner at (20, 6) the slower speed is in force.
    k_corner = int(np.argmin(np.linalg.norm(m.position - legs[2], axis=1)))
    assert np.max(v[k_corner:]) <= 1.5 * 1.01
    assert_smooth_and_within_lean(m)


def test_a_spline_that_leaves_the_corridor_is_refused_naming_the_line(
    write_mission: Callable[..., Path],
) -> None:
    rows = [spline_wp(n, e, 10) for n, e in LAWNMOWER]
    path = write_mission(wpl_text(rows))
    with pytest.raises(MissionError) as err:
        load_mission(path, 0.01)
    text = str(err.value)
    assert text.startswith(f"{path}: line ")
    assert "strays" in text and "beyond the 2.50 m allowed (0.5 m + corner_radius 2 m" in text
    # Given room, the same spline compiles and says how far it strays; the refusal named
    # the waypoint nearest to where it strays most (waypoint i is on line i + 3).
    m = load_mission(path, 0.01, options=PathOptions(corner_radius=20.0))
    assert m.position is not None and m.corridor is not None
    legs = legs_of(LAWNMOWER)
    d = distance_to_legs(m.position, legs)
    assert m.corridor == pytest.approx(np.max(d), abs=MM)
    assert 2.5 < m.corridor <= 20.5
    nearest = int(np.argmin(np.linalg.norm(legs - m.position[np.argmax(d)], axis=1)))
    assert text.startswith(f"{path}: line {nearest + 3}: the path from line 3 to line 8 strays")


@pytest.mark.parametrize(
    "rows",
    [
        [wp(n, e, 10) for n, e in LAWNMOWER],
        [wp(0, 0, 10), wp(20, 0, 10), wp(0, 0.5, 10)],  # a 179 deg turn: a stop
    ],
    ids=["rounded corners", "stop and turn"],
)
def test_attitude_rate_is_continuous(write_mission: Callable[..., Path], rows: list[Row]) -> None:
    # A continuous attitude rate halves its largest sample-to-sample step when dt halves
    # (measured 0.50-0.62); a step in the rate would keep it (ratio 1), a step in attitude
    # would double it (2).
    path = write_mission(wpl_text(rows))
    steps = [
        np.max(np.abs(np.diff(load_mission(path, dt).reference.x2d, axis=0)), axis=0)
        for dt in (0.01, 0.005)
    ]
    moving = steps[0] > np.radians(0.01)  # roll is 0 to rounding on a straight out-and-back
    assert np.any(moving)
    assert np.all(steps[1][moving] < 0.7 * steps[0][moving]), np.degrees(steps)
