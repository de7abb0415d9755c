"""Setpoints: SET_ATTITUDE_TARGET per docs/link.md, and the guard nothing bad gets past."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from link_peer import Harness
from pymavlink.dialects.v20 import ardupilotmega as mavlink2
from pymavlink.quaternion import Quaternion

from solo_ilc.link.errors import StaleTargetError, TargetRefusedError
from solo_ilc.link.quaternion import from_euler, to_euler
from solo_ilc.link.targets import TYPE_MASK_ATTITUDE_THRUST, TargetLimits

LEAN = math.radians(20.0)


def _ready(h: Harness) -> Harness:
    h.connect()
    h.session.set_target_limits(TargetLimits(LEAN))
    return h


@pytest.fixture
def ready() -> Harness:
    return _ready(Harness())


@settings(max_examples=200, deadline=None)
@given(
    st.floats(-1.5, 1.5), st.floats(-1.5, 1.5), st.floats(-math.pi, math.pi),
)  # fmt: skip
def test_quaternion_matches_pymavlink_and_round_trips(
    roll: float, pitch: float, yaw: float
) -> None:
    q = from_euler(roll, pitch, yaw)
    ref = Quaternion([roll, pitch, yaw]).q  # pymavlink's own ZYX conversion, (w, x, y, z)
    assert all(abs(a - b) < 1e-12 for a, b in zip(q, ref, strict=True))
    assert abs(sum(c * c for c in q) - 1.0) < 1e-12
    r, p, y = to_euler(q)
    assert abs(r - roll) < 1e-9 and abs(p - pitch) < 1e-9
    assert abs(math.remainder(y - yaw, 2 * math.pi)) < 1e-9


def test_attitude_target_fields_per_the_contract(ready: Harness) -> None:
    h = ready
    h.deliver(h.vehicle.attitude(123_450))
    frame = h.session.attitude_target(123_450, 0.1, -0.05, 1.0, 0.5, h.wall)
    h.deliver()  # collect what went out
    (msg,) = h.sent_of("SET_ATTITUDE_TARGET")
    assert frame.raw == h.raw_out[-1] and frame.direction == "tx"
    assert msg.time_boot_ms == 123_450, "echoes the ATTITUDE it answers (sim lockstep key)"
    assert (msg.target_system, msg.target_component) == (1, 1)
    assert msg.type_mask == TYPE_MASK_ATTITUDE_THRUST == 0b0000_0111
    assert msg.thrust == 0.5
    r, p, y = to_euler(tuple(msg.q))
    assert (abs(r - 0.1), abs(p + 0.05), abs(y - 1.0)) < (1e-6, 1e-6, 1e-6)
    assert not msg.type_mask & mavlink2.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE


@pytest.mark.parametrize(
    ("roll", "pitch", "yaw", "thrust", "fragment"),
    [
        (math.nan, 0.0, 0.0, 0.5, "roll is not finite"),
        (0.0, math.inf, 0.0, 0.5, "pitch is not finite"),
        (0.0, 0.0, -math.inf, 0.5, "yaw is not finite"),
        (0.0, 0.0, 0.0, math.nan, "thrust is not finite"),
        (math.radians(20.5), 0.0, 0.0, 0.5, "roll 20.50 deg is beyond the lean limit 20.00"),
        (0.0, -math.radians(45), 0.0, 0.5, "pitch -45.00 deg is beyond"),
        (0.0, 0.0, 0.0, 1.2, "outside 0..1"),
        (0.0, 0.0, 0.0, -0.1, "climb-rate demand"),
    ],
)
def test_guard_refuses_and_sends_nothing(
    ready: Harness, roll: float, pitch: float, yaw: float, thrust: float, fragment: str
) -> None:
    h = ready
    h.session.take_outgoing()
    with pytest.raises(TargetRefusedError, match=fragment):
        h.session.attitude_target(1000, roll, pitch, yaw, thrust, h.wall)
    assert h.session.take_outgoing() == []
    assert h.session.counters().targets_refused == 1


@settings(max_examples=300, deadline=None)
@given(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(allow_nan=True, allow_infinity=True),
)
def test_no_non_finite_or_over_limit_target_ever_reaches_the_wire(
    roll: float, pitch: float, yaw: float, thrust: float
) -> None:
    h = _ready(Harness())
    h.session.take_outgoing()
    try:
        h.session.attitude_target(1000, roll, pitch, yaw, thrust, h.wall)
    except TargetRefusedError:
        assert h.session.take_outgoing() == []
        return
    (raw,) = h.session.take_outgoing()
    (msg,) = h.vehicle.decode(raw)
    r, p, _ = to_euler(tuple(msg.q))
    assert all(math.isfinite(v) for v in (*msg.q, msg.thrust))
    assert abs(r) <= LEAN + 1e-6 and abs(p) <= LEAN + 1e-6
    assert 0.0 <= msg.thrust <= 1.0


def test_no_target_without_a_lean_limit() -> None:
    h = Harness()
    h.connect()
    with pytest.raises(TargetRefusedError, match="no lean limit"):
        h.session.attitude_target(0, 0.0, 0.0, 0.0, 0.5, h.wall)


def test_limits_from_angle_max_and_guid_options() -> None:
    limits = TargetLimits.from_params({"ANGLE_MAX": 2000.0, "GUID_OPTIONS": 8.0})
    assert limits.lean_limit == pytest.approx(math.radians(20.0))
    assert limits.thrust_is_collective
    tighter = TargetLimits.from_params({"ANGLE_MAX": 4500.0}, lean_limit=math.radians(15))
    assert (
        tighter.lean_limit == pytest.approx(math.radians(15)) and not tighter.thrust_is_collective
    )
    with pytest.raises(TargetRefusedError, match="ANGLE_MAX not read"):
        TargetLimits.from_params({})


def test_a_target_for_a_superseded_sample_is_stale(ready: Harness) -> None:
    h = ready
    h.deliver(h.vehicle.attitude(10_000), h.vehicle.attitude(10_100))
    h.session.attitude_target(10_060, 0.0, 0.0, 0.0, 0.5, h.wall)  # within 50 ms: fine
    with pytest.raises(StaleTargetError, match="10000 ms but the vehicle has already sent 10100"):
        h.session.attitude_target(10_000, 0.0, 0.0, 0.0, 0.5, h.wall)


def test_a_reordered_older_sample_does_not_make_a_stale_target_fresh(ready: Harness) -> None:
    h = ready
    # 10 100 overtook 10 000 on the way: the newest is still 10 100
    h.deliver(h.vehicle.attitude(10_100), h.vehicle.attitude(10_000))
    latest = h.session.latest_attitude
    assert latest is not None and latest.time_boot_ms == 10_100
    with pytest.raises(StaleTargetError, match="10000 ms but the vehicle has already sent 10100"):
        h.session.attitude_target(10_000, 0.0, 0.0, 0.0, 0.5, h.wall)


def test_pass_marker_is_named_value_int_ilc_pass(ready: Harness) -> None:
    h = ready
    h.session.pass_marker(5000, 3, h.wall)
    h.session.pass_marker(9000, -1, h.wall)
    h.deliver()
    markers = h.sent_of("NAMED_VALUE_INT")
    assert [(m.name, m.value, m.time_boot_ms) for m in markers] == [
        ("ILC_PASS", 3, 5000), ("ILC_PASS", -1, 9000)
    ]  # fmt: skip
    with pytest.raises(ValueError, match="pass index or -1"):
        h.session.pass_marker(0, -2, h.wall)


def test_position_targets_local_and_global(ready: Harness) -> None:
    h = ready
    h.session.position_target_local(1.0, -2.0, -5.0, None, h.wall)
    h.session.position_target_global(47.39, 8.54, 10.0, 0.5, h.wall)
    h.deliver()
    (local,) = h.sent_of("SET_POSITION_TARGET_LOCAL_NED")
    assert (local.x, local.y, local.z) == (1.0, -2.0, -5.0)
    assert local.coordinate_frame == mavlink2.MAV_FRAME_LOCAL_NED
    assert local.type_mask == 0b1101_1111_1000, "position only, yaw ignored"
    (glob,) = h.sent_of("SET_POSITION_TARGET_GLOBAL_INT")
    assert (glob.lat_int, glob.lon_int, glob.alt) == (473_900_000, 85_400_000, 10.0)
    assert glob.coordinate_frame == mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    assert glob.type_mask == 0b1001_1111_1000 and abs(glob.yaw - 0.5) < 1e-7
    with pytest.raises(TargetRefusedError, match="not finite"):
        h.session.position_target_local(math.nan, 0.0, -5.0, None, h.wall)
    with pytest.raises(TargetRefusedError, match="not a valid location"):
        h.session.position_target_global(95.0, 8.0, 10.0, None, h.wall)
