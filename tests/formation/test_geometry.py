"""The formation's geometry, pure: the frame shift, the separation of plans and in flight,
and the formation's error."""

from __future__ import annotations

import math

import numpy as np
import pytest

from solo_ilc.formation.geometry import (
    SeparationError,
    SeparationWatch,
    check_separation,
    formation_errors,
    frame_shift,
)
from solo_ilc.mission.route import M_PER_DEG


def test_the_frame_shift_is_the_missions_own_flat_earth() -> None:
    ref = (-35.363261, 149.165230)
    east_deg = 5.0 / (M_PER_DEG * math.cos(math.radians(ref[0])))
    origin = (ref[0] + 10.0 / M_PER_DEG, ref[1] + east_deg)
    n, e = frame_shift(ref, origin)
    assert n == pytest.approx(10.0, abs=1e-9) and e == pytest.approx(5.0, abs=1e-9)


def test_plans_that_meet_are_refused_at_their_first_close_sample() -> None:
    t = np.arange(500) * 0.01
    a = np.column_stack([t, np.zeros_like(t), np.full_like(t, -10.0)])
    b = np.column_stack([t, 5.0 - t, np.full_like(t, -10.0)])  # closing in east, 1 m/s
    with pytest.raises(SeparationError) as err:
        check_separation({"A": a, "B": b}, 2.0, 0.01)
    assert err.value.pair == ("A", "B")
    assert err.value.t == pytest.approx(3.01, abs=0.011)  # 5 - t < 2 first at t > 3
    assert err.value.distance < 2.0
    apart = b + np.array([0.0, 10.0, 0.0])
    assert check_separation({"A": a, "B": apart}, 2.0, 0.01) == pytest.approx(10.01)


def test_in_flight_each_fix_is_compared_with_the_others_carried_to_its_time() -> None:
    w = SeparationWatch(3.0, 0.01)
    assert w.on_position("A", 100, (0.0, 0.0, -10.0), (0.0, 2.0, 0.0)) is None
    # B at k 120 is 4.5 m east of where A was at k 100; A moved 0.4 m east since (2 m/s)
    assert w.on_position("B", 120, (0.0, 4.5, -10.0), (0.0, 0.0, 0.0)) is None
    assert w.closest == pytest.approx(4.1)
    why = w.on_position("A", 150, (0.0, 1.6, -10.0), (0.0, 2.0, 0.0))
    assert why is not None and "A and B 2.90 m apart at t 1.50 s" in why
    # a fix older than the horizon is not guessed at
    far = SeparationWatch(3.0, 0.01, horizon_s=0.5)
    far.on_position("A", 0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert far.on_position("B", 100, (0.0, 0.5, 0.0), (0.0, 0.0, 0.0)) is None


def test_the_formation_error_is_each_pairs_relative_position_against_the_plan() -> None:
    n = 200
    plan_a = np.zeros((n, 3))
    plan_b = np.tile([0.0, 6.0, 0.0], (n, 1))
    plan_c = np.tile([0.0, 12.0, 0.0], (n, 1))
    # A and B both 1 m north of plan (no formation error between them); C 0.5 m east of
    # its slot, and its second half unknown
    north = np.array([1.0, 0.0, 0.0])
    flown_a, flown_b = plan_a + north, plan_b + north
    flown_c = plan_c + np.array([1.0, 0.5, 0.0])
    flown_c[n // 2 :] = np.nan
    e = formation_errors(
        {"A": plan_a, "B": plan_b, "C": plan_c}, {"A": flown_a, "B": flown_b, "C": flown_c}
    )
    assert e is not None
    assert e.pairs["A-B"].rms_m == pytest.approx(0.0)
    assert e.pairs["A-C"].rms_m == pytest.approx(0.5) and e.pairs["B-C"].max_m == pytest.approx(0.5)
    # n samples of A-B at 0, n/2 each of A-C and B-C at 0.5
    assert e.rms_m == pytest.approx(math.sqrt(0.25 * n / (2 * n)))
    assert e.max_m == pytest.approx(0.5)
    assert formation_errors({"A": plan_a}, {"A": flown_a}) is None
