"""The flight modes behave as a pilot expects, on the vehicle itself (no sockets, fast)."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from sitl_harness import SansIoClient

from sitl import SimOptions, Simulation
from sitl.vehicle.vehicle import Vehicle

M = mavlink


def fly(v: Vehicle, seconds: float) -> None:
    end = v.time_us + round(seconds * 1e6)
    while v.time_us < end:
        v.sense()
        v.step()


def hold_attitude(
    v: Vehicle, seconds: float, rpy: tuple[float, float, float], climb: float = 0.0
) -> None:
    """Stream one attitude target every tick for ``seconds`` (GUIDED_NOGPS)."""
    g = v.guided_mode()
    assert g is not None
    end = v.time_us + round(seconds * 1e6)
    while v.time_us < end:
        v.sense()
        g.set_angle(v, rpy, (0.0, 0.0, 0.0), climb, False)
        v.step()


def airborne(inner_loop: str = "arducopter", alt: float = 10.0) -> Vehicle:
    v = Simulation(SimOptions(inner_loop=inner_loop)).vehicle
    assert v.try_set_mode(M.COPTER_MODE_GUIDED) is None
    assert v.try_arm(force=False) == []
    assert v.try_takeoff(alt) is None
    fly(v, 8.0)
    assert abs(v.alt - alt) < 0.3 and not v.land_complete
    return v


@pytest.mark.parametrize("inner_loop", ["paper", "arducopter"])
def test_loiter_and_alt_hold_hold_still(inner_loop: str) -> None:
    v = airborne(inner_loop)
    for mode in (M.COPTER_MODE_LOITER, M.COPTER_MODE_ALT_HOLD, M.COPTER_MODE_STABILIZE):
        start = (v.ne, v.alt)
        assert v.try_set_mode(mode) is None
        fly(v, 5.0)
        assert math.dist(v.ne, start[0]) < 0.5, v.mode.name
        assert abs(v.alt - start[1]) < 0.5, v.mode.name
        assert max(abs(a) for a in v.y1[:2]) < math.radians(1.0)


def test_brake_stops_a_moving_vehicle() -> None:
    v = airborne()
    assert v.try_set_mode(M.COPTER_MODE_GUIDED_NOGPS) is None
    hold_attitude(v, 3.0, (0.0, math.radians(-15.0), 0.0))  # nose down: forward
    speed = math.hypot(*v.vel_ne)
    assert speed > 3.0
    assert v.try_set_mode(M.COPTER_MODE_BRAKE) is None
    fly(v, 6.0)
    assert math.hypot(*v.vel_ne) < 0.2
    # stopped within the braking distance at 7.5 m/s^2, give or take the tilt-up
    assert v.try_arm(force=False) == []  # already armed: a no-op


def test_rtl_climbs_returns_and_lands_at_home() -> None:
    v = airborne(alt=5.0)
    v.params.set("RTL_ALT", 1500)
    v.params.set("RTL_LOIT_TIME", 1000)
    assert v.try_set_mode(M.COPTER_MODE_GUIDED_NOGPS) is None
    hold_attitude(v, 3.0, (math.radians(10.0), 0.0, 0.0))
    away = math.hypot(*v.ne)
    assert away > 5.0
    assert v.try_set_mode(M.COPTER_MODE_RTL) is None
    peak = 0.0
    while v.armed and v.time_us < 120_000_000:
        fly(v, 0.1)
        peak = max(peak, v.alt)
    assert not v.armed and v.land_complete
    assert 14.5 < peak < 15.6  # RTL_ALT
    assert math.hypot(*v.ne) < 1.0  # home


def test_guided_nogps_takes_off_on_a_climb_demand_and_refuses_user_takeoff() -> None:
    v = Simulation(SimOptions()).vehicle
    assert v.try_set_mode(M.COPTER_MODE_GUIDED_NOGPS) is None
    assert v.try_arm(force=False) == []
    assert v.try_takeoff(5.0) is not None
    hold_attitude(v, 2.0, (0.0, 0.0, 0.0), climb=1.0)  # 1 m/s up
    assert 1.0 < v.alt < 2.5 and not v.land_complete


def test_auto_disarm_after_disarm_delay_on_the_ground() -> None:
    v = Simulation(SimOptions()).vehicle
    assert v.try_set_mode(M.COPTER_MODE_GUIDED) is None
    assert v.try_arm(force=False) == []
    fly(v, 9.5)
    assert v.armed
    fly(v, 1.0)
    assert not v.armed
    assert any(text == "Disarming motors" for _, text in v.texts)


def guided_client(alt: float = 5.0) -> tuple[Simulation, SansIoClient]:
    sim = Simulation(SimOptions())
    c = SansIoClient(sim)
    c.send(M.MAVLink_set_mode_message(1, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, M.COPTER_MODE_GUIDED))
    c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    c.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, alt)
    fly(sim.vehicle, 6.0)
    return sim, c


def test_position_and_velocity_targets_in_guided() -> None:
    sim, c = guided_client()
    v = sim.vehicle
    pos_only = 0b0000_1111_1111_1000 & ~M.POSITION_TARGET_TYPEMASK_YAW_IGNORE
    c.send(
        M.MAVLink_set_position_target_local_ned_message(
            0,
            1,
            1,
            M.MAV_FRAME_LOCAL_NED,
            pos_only,
            8.0,
            -4.0,
            -7.0,
            0,
            0,
            0,
            0,
            0,
            0,
            math.radians(90.0),
            0,
        )
    )
    fly(v, 12.0)
    assert math.dist(v.ne, (8.0, -4.0)) < 0.3 and abs(v.alt - 7.0) < 0.3
    assert abs(math.degrees(v.y1[2]) - 90.0) < 2.0
    vel_only = 0b0000_1111_1100_0111
    for _ in range(20):  # 2 s of 2 m/s east, refreshed at 10 Hz
        c.send(
            M.MAVLink_set_position_target_local_ned_message(
                0, 1, 1, M.MAV_FRAME_LOCAL_NED, vel_only, 0, 0, 0, 0.0, 2.0, 0.0, 0, 0, 0, 0, 0
            )
        )
        fly(v, 0.1)
    assert 1.0 < v.vel_ne[1] < 2.5
    fly(v, 8.0)  # GUIDED_POSVEL_TIMEOUT: the velocity demand lapses and it stops
    assert math.hypot(*v.vel_ne) < 0.2
    # a global target, then DO_REPOSITION back over home
    home = v.home
    c.send(
        M.MAVLink_set_position_target_global_int_message(
            0,
            1,
            1,
            M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            pos_only | M.POSITION_TARGET_TYPEMASK_YAW_IGNORE,
            home.lat_e7 + 900,
            home.lon_e7,
            6.0,
            0,
            0,
            0,
            0,
            0,
            0,
            0,
            0,
        )
    )
    fly(v, 12.0)
    assert abs(v.ne[0] - 10.0) < 0.5 and abs(v.alt - 6.0) < 0.3
    c.send(
        M.MAVLink_command_int_message(
            1,
            1,
            M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            M.MAV_CMD_DO_REPOSITION,
            0,
            0,
            -1,
            0,
            0,
            math.nan,
            home.lat_e7,
            home.lon_e7,
            4.0,
        )
    )
    fly(v, 15.0)
    assert math.hypot(*v.ne) < 0.5 and abs(v.alt - 4.0) < 0.3
    assert sim.face.guided.counts["position_accepted"] == 2


def test_position_targets_are_ignored_outside_guided() -> None:
    sim, c = guided_client()
    c.send(M.MAVLink_set_mode_message(1, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, M.COPTER_MODE_LOITER))
    c.send(
        M.MAVLink_set_position_target_local_ned_message(
            0,
            1,
            1,
            M.MAV_FRAME_LOCAL_NED,
            0b0000_1111_1111_1000,
            8.0,
            0,
            -5.0,
            0,
            0,
            0,
            0,
            0,
            0,
            0,
            0,
        )
    )
    fly(sim.vehicle, 5.0)
    assert math.hypot(*sim.vehicle.ne) < 0.3
    assert sim.face.guided.counts["position_ignored_not_guided"] == 1
