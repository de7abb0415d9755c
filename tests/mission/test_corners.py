"""The rounded corner between two straight legs: where it joins the legs it has their
direction and no curvature or change of curvature, and it stays near its waypoint."""

from __future__ import annotations

import math

import numpy as np
import pytest

from solo_ilc.mission.corners import distance_to_legs, rounded_legs
from solo_ilc.mission.curve import sampled_curve


def corner(turn_deg: float, leg: float = 10.0) -> np.ndarray:
    a = math.radians(turn_deg)
    return np.array(
        [[0.0, 0.0, 0.0], [leg, 0.0, 0.0], [leg + leg * math.cos(a), leg * math.sin(a), 0.0]]
    )


@pytest.mark.parametrize("turn", [15.0, 60.0, 90.0, 120.0])
def test_a_blend_joins_its_legs_with_zero_curvature_and_stays_near_its_waypoint(
    turn: float,
) -> None:
    points = corner(turn)
    legs = rounded_legs(points, 2.0)
    joints = legs.path.x[1:-1]  # leg | blend | leg
    assert len(joints) == 2
    eps = 1e-9
    for u in joints:
        for nu in (0, 1, 2, 3):
            left, right = legs.path(np.array([u - eps, u + eps]), nu)
            np.testing.assert_allclose(left, right, atol=1e-6)
        # p'' = p''' = 0 there, as on the straight leg: no curvature, no change of it.
        np.testing.assert_allclose(legs.path(np.array([u]), 2), 0.0, atol=1e-9)
        np.testing.assert_allclose(legs.path(np.array([u]), 3), 0.0, atol=1e-9)
    curve = sampled_curve(legs.path, legs.u_knots)
    off = distance_to_legs(curve.position, points)
    assert legs.deviation == pytest.approx(np.max(off), abs=1e-3)
    assert legs.deviation <= 0.26 * 2.0
    # Off the legs only within the corner radius of the waypoint.
    assert np.all(np.linalg.norm(curve.position[off > 1e-9] - points[1], axis=1) <= 2.0 + 1e-9)
    np.testing.assert_allclose(curve.position[[0, -1]], points[[0, -1]], atol=1e-12)


def test_corners_on_a_short_leg_share_it_half_and_half() -> None:
    # 90 deg, a 3 m leg, 90 deg: each corner may take 1.5 m of it, not its 2 m radius.
    points = np.array([[0.0, 0, 0], [10, 0, 0], [10, 3, 0], [0, 3, 0]])
    legs = rounded_legs(points, 2.0)
    breaks = legs.path.x
    assert np.all(np.diff(breaks) > 0)
    # leg, blend, blend, leg: the two blends meet at the short leg's middle.
    assert len(breaks) == 5
    np.testing.assert_allclose(legs.path(breaks[2:3]), [[10.0, 1.5, 0.0]], atol=1e-12)
    np.testing.assert_allclose(legs.path(breaks[2:3], 1), [[0.0, 1.0, 0.0]], atol=1e-12)
