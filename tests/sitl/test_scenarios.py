"""Scenarios do to the airframe what they say: eq. (63)'s disturbance from t = 10 s of a
pass, eq. (64)'s inertia mismatch, gusts that differ every pass, noise the loop also sees.

Driven sans-IO (Simulation, no sockets) with a pymavlink codec on the client side; the
torque the airframe felt is recovered from the telemetry through eqs. (52)-(53)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from pymavlink.dialects.v20 import ardupilotmega as mavlink2
from sitl_harness import SansIoClient

from sitl import SimOptions, Simulation
from sitl.scenario import load_scenario, scenario_names
from solo_ilc.config import load_config
from solo_ilc.control.angles import wrap_pi
from solo_ilc.control.pid import PidGains, PidMemory, pid_output
from solo_ilc.control.plant import gyro_torque
from solo_ilc.link.quaternion import from_euler, to_euler
from solo_ilc.mission.route import M_PER_DEG

M = mavlink2


def hover_in_nogps(options: SimOptions) -> tuple[Simulation, SansIoClient]:
    sim = Simulation(options)
    c = SansIoClient(sim)
    c.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE, 10_000)
    c.send(M.MAVLink_set_mode_message(1, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, M.COPTER_MODE_GUIDED))
    c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    c.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 10)
    while sim.vehicle.alt < 9.8 or sim.vehicle.mode.is_taking_off:
        c.sample()
        sim.end_tick()
    c.send(
        M.MAVLink_set_mode_message(
            1, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, M.COPTER_MODE_GUIDED_NOGPS
        )
    )
    return sim, c


def fly_pass(
    sim: Simulation, c: SansIoClient, index: int, seconds: float
) -> tuple[np.ndarray, float]:
    """Fly a pass of sine targets; returns the torque the airframe felt beyond the PID's
    (eq. (52) solved for d(k), with eq. (53)'s u(k) rebuilt from the telemetry), and the
    largest difference between that u(k) and the torque the vehicle really applied."""
    v = sim.vehicle
    dt = sim.params["SIM_DT"]
    gains: PidGains = v.paper_gains()
    inertia = load_config().vehicle.inertia
    true_inertia = tuple(
        i / s for i, s in zip(inertia, sim.scenario.airframe.inertia_mismatch, strict=True)
    )
    mem = PidMemory()
    rows, prev, u_err = [], None, 0.0
    n = round(seconds / dt)
    for k in range(n + 1):
        a = c.sample()
        if prev is not None:
            x1, x2, u = prev
            nxt = (a.rollspeed, a.pitchspeed, a.yawspeed)
            tb = gyro_torque(true_inertia, x2)
            rows.append([true_inertia[i] * (nxt[i] - x2[i]) / dt - tb[i] - u[i] for i in range(3)])
        if k == n:
            break
        rpy = (np.radians(3.0) * np.sin(0.5 * k * dt), 0.0, a.yaw)
        q = from_euler(*rpy)
        if k == 0:
            c.send(M.MAVLink_named_value_int_message(a.time_boot_ms, b"ILC_PASS", index))
            mem = PidMemory()
        c.send(
            M.MAVLink_set_attitude_target_message(a.time_boot_ms, 1, 1, 7, list(q), 0, 0, 0, 0.5)
        )
        u_hat = to_euler(tuple(float(x) for x in np.asarray(q, dtype=np.float32)))
        x1 = (a.roll, a.pitch, a.yaw)
        e = (u_hat[0] - x1[0], u_hat[1] - x1[1], wrap_pi(u_hat[2] - x1[2]))
        u = pid_output(gains, mem, e, dt)
        mem = mem.advance(e)
        prev = (x1, (a.rollspeed, a.pitchspeed, a.yawspeed), u)
        sim.end_tick()
        u_err = max(u_err, *(abs(x - y) for x, y in zip(u, v.airframe.torque, strict=True)))
    c.send(M.MAVLink_named_value_int_message(0, b"ILC_PASS", -1))
    return np.asarray(rows), u_err


def test_bundled_scenarios_load() -> None:
    names = scenario_names()
    bundled = (
        "nominal", "paper-5.2", "noise", "white-noise", "gusts", "link-faults", "stock-solo",
        "solo-wifi",
    )  # fmt: skip
    for name in bundled:
        assert name in names
        load_scenario(name)


def test_paper_5_2_disturbance_from_10_s_of_the_pass_and_inertia_mismatch() -> None:
    sim, c = hover_in_nogps(SimOptions(scenario="paper-5.2", lockstep=True))
    d, u_err = fly_pass(sim, c, 0, 12.0)
    assert u_err < 1e-12  # the cascade equations hold exactly
    before, after = d[:995], d[1005:]
    assert np.abs(before).max() < 1e-5  # with I = Table 1 / 1.2 the books balance
    assert np.allclose(after, -0.2, atol=1e-5)  # eq. (63) on each axis


def test_gusts_differ_every_pass_and_repeat_with_the_seed() -> None:
    runs = []
    for _ in range(2):
        sim, c = hover_in_nogps(SimOptions(scenario="gusts", lockstep=True, seed=5))
        runs.append([fly_pass(sim, c, j, 3.0)[0] for j in (0, 1)])
    (a0, a1), (b0, b1) = runs
    assert np.array_equal(a0, b0) and np.array_equal(a1, b1)
    assert not np.allclose(a0, a1, atol=1e-3)
    assert 0.01 < a0[:, 0].std() < 0.06  # torque_std 0.03 N m, filtered


def test_noise_is_what_the_loop_and_the_telemetry_both_see() -> None:
    sim, c = hover_in_nogps(SimOptions(scenario="white-noise", lockstep=True, seed=2))
    d, u_err = fly_pass(sim, c, 0, 3.0)
    # the PID acted on exactly the noisy numbers the telemetry carried
    assert u_err < 1e-12
    # and the noise is there: the recovered torque carries I dn/dt of the rate noise
    assert d[:, 2].std() > 0.01


def test_vehicles_booted_apart_fly_through_one_wind_field(tmp_path: Path) -> None:
    """A formation's members boot under their own slots; the wind field is the ground's,
    so the same place gets the same wind whatever origin a vehicle counts from."""
    wind = {"mean": [0.5, 0.0, 0.0], "field_amplitude": 0.8, "field_wavelength": 25.0}
    here = tmp_path / "here.yaml"
    here.write_text(yaml.safe_dump({"wind": wind}))
    lat, lon = -35.363261, 149.165230
    east_deg = 6.0 / (M_PER_DEG * math.cos(math.radians(lat)))
    away = tmp_path / "away.yaml"
    away.write_text(yaml.safe_dump({"wind": wind, "home": {"lat": lat, "lon": lon + east_deg}}))
    a = Simulation(SimOptions(scenario=here)).vehicle
    b = Simulation(SimOptions(scenario=away)).vehicle
    for north, east in ((0.0, 0.0), (3.0, 7.5), (-4.0, 11.0)):
        wa, wb = a.wind_at(north, east), b.wind_at(north, east - 6.0)
        # equal to what a lat/lon round trip of the 6 m keeps (micrometres of position)
        assert wa == pytest.approx(wb, abs=1e-4), (north, east)
    assert a.wind_at(0.0, 6.0) != pytest.approx(b.wind_at(0.0, 6.0), abs=1e-3)
