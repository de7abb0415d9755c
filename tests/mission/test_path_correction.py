"""A learned path correction applied to a compiled waypoint mission: roll and pitch
re-derived by flatness from the corrected acceleration, the rest of the plan kept."""

from __future__ import annotations

import math

import numpy as np
import pytest
from mission_files import MISSIONS

from solo_ilc.mission import load_mission
from solo_ilc.mission.flatness import roll_pitch_from_acceleration


def test_no_correction_is_the_mission_itself_and_its_digests_agree() -> None:
    m = load_mission(MISSIONS / "figure-eight.waypoints", 0.01)
    assert m.acceleration is not None and m.acceleration.shape == (m.n + 2, 3)
    same = m.with_path(np.zeros((m.n, 2)), np.zeros(m.n))
    assert same is m and m.run_digest == m.digest
    # the compiled attitude is the flatness of the stored acceleration
    roll, pitch = roll_pitch_from_acceleration(m.acceleration, m.reference.x1d[:, 2], m.gravity)
    np.testing.assert_allclose(m.reference.x1d[:, 0], roll, atol=1e-12)
    np.testing.assert_allclose(m.reference.x1d[:, 1], pitch, atol=1e-12)


def test_a_correction_leans_the_reference_and_adds_to_the_climb_keeping_the_plan() -> None:
    m = load_mission(MISSIONS / "figure-eight.waypoints", 0.01)
    accel = np.zeros((m.n, 2))
    accel[:, 1] = 0.5  # 0.5 m/s^2 east, the whole pass
    climb = np.full(m.n, 0.1)
    c = m.with_path(accel, climb)
    assert c.digest != m.digest and c.run_digest == m.digest
    np.testing.assert_array_equal(c.climb_rate, m.climb_rate + 0.1)
    assert c.position is not None and m.position is not None and c.start == m.start
    np.testing.assert_array_equal(c.position, m.position)
    np.testing.assert_array_equal(c.reference.x1d[:, 2], m.reference.x1d[:, 2])
    # in the first second's hover at the start, heading north: east = right, roll right
    yaw = m.reference.x1d[0, 2]
    expected = math.atan2(0.5 * math.cos(yaw), 9.81)
    assert c.reference.x1d[0, 0] == pytest.approx(expected, abs=1e-3)
    # past the pass's end the correction is held, so the law sees no step there
    assert c.reference.x1d[-1, 0] == pytest.approx(c.reference.x1d[-3, 0], abs=1e-9)
    # a correction of a corrected mission still names the run's mission
    assert c.with_path(accel, climb).run_digest == m.digest


def test_a_correction_of_the_wrong_shape_or_of_a_profile_is_refused() -> None:
    m = load_mission(MISSIONS / "figure-eight.waypoints", 0.01)
    with pytest.raises(ValueError, match="corrections must be"):
        m.with_path(np.zeros((m.n - 1, 2)), np.zeros(m.n))
    profile = load_mission(MISSIONS / "solo-sine.yaml", 0.01)
    assert profile.acceleration is None and profile.position is None
    with pytest.raises(ValueError, match="not a path"):
        profile.with_path(np.zeros((profile.n, 2)), np.zeros(profile.n))
