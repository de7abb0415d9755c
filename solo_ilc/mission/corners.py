"""Straight legs with rounded corners: the path of plain NAV_WAYPOINTs between two stops, the
way ArduCopter's AUTO flies them (straight from point to point, each corner cut within a
WPNAV_RADIUS-like distance of its waypoint).

A corner is a degree-7 Bezier blend that leaves the incoming leg a setback ``L`` before the
waypoint and joins the outgoing leg ``L`` after it; ``L`` is the corner radius, clipped to
half of either adjacent leg so that neighbouring blends never overlap. Its first four
control points lie on the incoming leg and its last four on the outgoing one, ``d = L / 5``
apart from each end. A Bezier curve's second and third derivatives at an end are
differences of its first (last) three and four control points, which vanish for evenly
spaced points on a line: at both joints curvature and its derivative are zero, as on the
legs, so the path is C3 in arc length, and flown by a smooth time law its acceleration
(attitude) and jerk (attitude rate) stay continuous. Spacing 0.2 L gives a peak
curvature of 0.64 / L at 45 deg, 1.33 / L at 90 deg and 2.47 / L at 120 deg, where the best
spacing for each turn (0.24 L to 0.18 L) would give 0.54, 1.30 and 2.22 / L: one spacing
for every turn costs little. A blend strays from its legs by at most 0.26 L (at 90 deg;
0.52 m at the default 2 m radius).

The stretch is one piecewise polynomial p(u), all pieces of degree 7 in Bernstein form
(scipy's BPoly). On a leg u is arc length; on a blend u runs over 7 d, so |dp/du| = 1 at the
blend's ends, and with the equal spacing the blend's dp/du has zero first and second
derivatives there, so p(u) is C3 across the joints too and its arc length s(u) is smooth.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import BPoly

FloatArray = NDArray[np.float64]
DEGREE = 7
SPACING = 0.2  # control-point spacing d / setback L
SHARE = 0.5  # of each adjacent leg a corner may use
_BLEND_SAMPLES = 401  # where each blend's distance from its legs is measured


@dataclass(frozen=True)
class RoundedLegs:
    """p(u) for u in [0, u_knots[-1]]; ``u_knots`` are u at the first point, at the middle
    of each corner (its nearest approach to the waypoint) and at the last point; ``deviation``
    is how far (m) the farthest blend strays from its own two legs."""

    path: BPoly
    u_knots: FloatArray
    deviation: float


def rounded_legs(points: FloatArray, radius: float) -> RoundedLegs:
    """Legs through ``points`` (m + 1, 3), m >= 1, no two consecutive ones equal, with every
    interior corner rounded within ``radius`` (m) of its waypoint."""
    legs = np.diff(points, axis=0)
    length = np.linalg.norm(legs, axis=1)
    direction = legs / length[:, None]
    controls: list[FloatArray] = []
    breaks = [0.0]
    u_knots = [0.0]
    deviation = 0.0
    cursor = points[0]
    for i in range(1, len(points) - 1):
        setback = min(radius, SHARE * length[i - 1], SHARE * length[i])
        blend = _blend(points[i], direction[i - 1], direction[i], setback)
        _add_line(controls, breaks, cursor, blend[0])
        controls.append(blend)
        breaks.append(breaks[-1] + DEGREE * SPACING * setback)
        u_knots.append(0.5 * (breaks[-2] + breaks[-1]))
        cursor = blend[-1]
        w = np.linspace(0.0, 1.0, _BLEND_SAMPLES)
        on_blend = BPoly(blend[:, None, :], [0.0, 1.0])(w)
        deviation = max(deviation, float(np.max(distance_to_legs(on_blend, points[i - 1 : i + 2]))))
    _add_line(controls, breaks, cursor, points[-1])
    u_knots.append(breaks[-1])
    path = BPoly(np.stack(controls, axis=1), np.array(breaks))
    return RoundedLegs(path, np.array(u_knots), deviation)


def _blend(
    corner: FloatArray, incoming: FloatArray, outgoing: FloatArray, setback: float
) -> FloatArray:
    """The blend's 8 control points (8, 3)."""
    steps = setback - SPACING * setback * np.arange(4)  # distances from the corner
    before = corner - steps[:, None] * incoming
    after = corner + steps[::-1, None] * outgoing
    return np.concatenate([before, after])


def _add_line(
    controls: list[FloatArray], breaks: list[float], a: FloatArray, b: FloatArray
) -> None:
    """A straight piece from ``a`` to ``b`` with u its arc length (a degree-7 polynomial whose
    control points are evenly spaced is linear at unit speed); none if the corners meet."""
    length = float(np.linalg.norm(b - a))
    if length < 1e-9:
        return
    controls.append(a + np.linspace(0.0, 1.0, DEGREE + 1)[:, None] * (b - a))
    breaks.append(breaks[-1] + length)


def distance_to_legs(x: FloatArray, points: FloatArray) -> FloatArray:
    """Distance (m) of each of ``x`` (N, 3) from the nearest of the straight segments between
    consecutive ``points`` (m + 1, 3): the corridor the legs define."""
    out = np.full(len(x), np.inf)
    for a, b in itertools.pairwise(points):
        ab = b - a
        t = np.clip((x - a) @ ab / float(ab @ ab), 0.0, 1.0)
        out = np.minimum(out, np.linalg.norm(x - (a + t[:, None] * ab), axis=1))
    return out
