"""The failures real logs showed, reproduced with logs written by pymavlink's own writers
(solo_ilc.replay.synthetic), and what replay now makes of them: a circular log's clock
jumping back mid-flight, TimeMS-only records beside a GPS week time, Copter 3.1's ATT and
untimed MODE, a tlog open across two boots, a pilot-flown window that excites nothing."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavutil

from sitl.simulation import SimOptions, Simulation
from solo_ilc.cli import main
from solo_ilc.config import SoloConfig
from solo_ilc.log import load_feedforward
from solo_ilc.replay import FlightOptions, ReplayError, replay_flight
from solo_ilc.replay.dataflash import read_dataflash
from solo_ilc.replay.param_model import loop_params
from solo_ilc.replay.synthetic import Flight, simulated_flight, write_bin, write_tlog
from solo_ilc.replay.tlog import read_tlog

STABILIZE, GUIDED, LOITER = 0, 4, 5


def cli_json(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, dict]:
    rc = main(argv)
    return rc, json.loads(capsys.readouterr().out)


def spans_are_forward(doc: dict) -> None:
    """Every segment and mode span runs forward, on its segment's clock, inside it."""
    for s in doc["segments"]:
        assert 0 <= s["start"] <= s["end"]
        for m in s["modes"]:
            assert s["start"] <= m["start"] <= m["end"] <= s["end"], (m, s)


def test_a_circular_log_jumping_back_mid_flight_is_two_segments_each_replayable(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], solo_config: SoloConfig
) -> None:
    """The Solo's companion copy of its circular log: the newest records (20..35 s) stored
    before the oldest (5..20 s); the issue's --window and --mode failed on it."""
    flight = simulated_flight(30.0, 50.0)
    path = write_bin(tmp_path / "circular.bin", flight, modes=[(5.0, GUIDED)], wrap_at=20.0)
    rc, doc = cli_json(["replay", "--list", "--json", str(path)], capsys)
    assert rc == 0
    segs = [(s["begins"], round(s["start"], 3), round(s["end"], 3)) for s in doc["segments"]]
    assert segs == [("start", 20.0, 35.0), ("time back", 5.0, 19.98)]
    spans_are_forward(doc)
    # the GUIDED record is stored with the oldest records, in segment 2
    modes = [(m["mode"], m["segment"]) for s in doc["segments"] for m in s["modes"]]
    assert modes == [("GUIDED", 2)]
    out = tmp_path / "w.npz"
    argv = ["replay", str(path), "--window", "22:30", "--json", "--out", str(out)]
    rc, res = cli_json([*argv, "--model", "config"], capsys)
    assert rc == 0 and res["segment"]["segment"] == 1 and "segment 1 of 2" in res["window"]["how"]
    ff = load_feedforward(out)
    assert ff.meta["segment"] == 1 and ff.meta["window"][0] == 22.0
    assert np.all(np.isfinite(ff.u_ilc))
    r = replay_flight(
        read_dataflash(path), solo_config, FlightOptions(window="22:30", model="config")
    )
    k = int(np.searchsorted(flight.t, 22.0))
    diff = np.remainder(r.passes[0].x1[0] - flight.actual[k] + math.pi, 2 * math.pi) - math.pi
    np.testing.assert_allclose(diff, 0.0, atol=math.radians(0.01))
    rc, res = cli_json(
        ["replay", str(path), "--mode", "GUIDED", "--model", "config", "--json"], capsys
    )
    assert rc == 0 and res["segment"]["segment"] == 2
    assert (res["window"]["start"], res["window"]["end"]) == (5.0, pytest.approx(19.98))


def test_timems_records_are_timed_by_boot_time_not_the_gps_week(
    tmp_path: Path, solo_config: SoloConfig
) -> None:
    """Copter 3.3's layout: TimeMS everywhere, and a GPS record whose TimeMS is the time of
    week (388800 s); LOITER set twice in a row is one stretch."""
    flight = simulated_flight(12.0, 50.0)
    modes = [(5.0, LOITER), (9.0, LOITER), (12.0, GUIDED)]
    path = write_bin(tmp_path / "f33.bin", flight, modes=modes, layout="3.3")
    log = read_dataflash(path)
    assert log.sources["time"] == "ATT.TimeMS" and log.sources["rates"].endswith("RATE.TimeMS")
    np.testing.assert_allclose(log.attitude.t, np.round(flight.t * 1e3) / 1e3, rtol=0, atol=1e-12)
    assert log.rates is not None
    np.testing.assert_allclose(log.rates.t, log.attitude.t, atol=1e-3)
    assert [(m.name, round(m.start, 9), round(m.end, 9)) for m in log.modes] == [
        ("LOITER", 5.0, 12.0),
        ("GUIDED", 12.0, 17.0),
    ]
    assert len(log.segments) == 1 and log.firmware.startswith("APM:Copter V3.3")
    r = replay_flight(log, solo_config, FlightOptions(mode="LOITER", model="config"))
    assert (r.details["window"]["start"], r.passes[0].n) == (5.0, 699)


def test_copter_31_att_fields_and_an_untimed_mode(tmp_path: Path, solo_config: SoloConfig) -> None:
    flight = simulated_flight(10.0, 50.0, yaw_rate=0.0)
    path = write_bin(
        tmp_path / "f31.bin", flight, modes=[(5.0, STABILIZE), (8.0, LOITER)], layout="3.1"
    )
    # pymavlink's own reader trips over this log's GPS (the traceback)
    with pytest.raises(AttributeError, match="TimeMS"):
        mavutil.mavlink_connection(str(path))
    log = read_dataflash(path)
    assert log.sources["desired"].startswith("ATT.RollIn, PitchIn, NavYaw")
    np.testing.assert_allclose(
        log.desired.v[:, :2], flight.desired[:, :2], atol=math.radians(0.006)
    )
    heading = np.radians(np.round(np.degrees(flight.desired[:, 2]) % 360 * 100) / 100)
    np.testing.assert_allclose(log.desired.v[:, 2], heading, atol=1e-9)
    # a MODE without time takes the ATT stored before it
    assert [(m.name, m.start) for m in log.modes] == [("STABILIZE", 5.0), ("LOITER", 7.98)]
    r = replay_flight(log, solo_config, FlightOptions(mode="STABILIZE", model="config"))
    assert np.all(np.isfinite(r.feedforward.u_ilc))


def boots() -> list[Flight]:
    """Two boots: a 20 s flight rolling one way, a 15 s one rolling the other."""
    one = simulated_flight(20.0, 20.0, start=30.0)
    two = simulated_flight(15.0, 20.0, start=12.0)
    return [one, replace(two, desired=-two.desired, actual=-two.actual, rates=-two.rates)]


def test_a_tlog_across_two_boots_lists_and_replays_each(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], solo_config: SoloConfig
) -> None:
    flights = boots()
    path = write_tlog(
        tmp_path / "boots.tlog", flights, desired="NAV_CONTROLLER_OUTPUT", modes=[(0.0, LOITER)]
    )
    rc, doc = cli_json(["replay", "--list", "--json", str(path)], capsys)
    assert rc == 0
    assert [(s["begins"], s["start"], s["end"]) for s in doc["segments"]] == [
        ("start", 30.0, 50.0),
        ("reboot", 12.0, 27.0),
    ]
    spans_are_forward(doc)
    windows = [w for s in doc["segments"] for w in s["windows"]]
    assert [(w["mode"], w["replayable"], w["replay_with"]) for w in windows] == [
        ("LOITER", True, "--mode LOITER:1"),
        ("LOITER", True, "--mode LOITER:2"),
    ]
    with pytest.raises(
        ReplayError, match=r"LOITER was flown 2 times .*\(segment 1\).*\(segment 2\)"
    ):
        replay_flight(read_tlog(path), solo_config, FlightOptions(mode="LOITER"))
    for n, (flight, w) in enumerate(zip(flights, windows, strict=True), start=1):
        rc, res = cli_json(
            ["replay", str(path), *w["replay_with"].split(), "--model", "config", "--json"], capsys
        )
        assert rc == 0 and res["segment"]["segment"] == n
        assert "nav_bearing, which ArduCopter sends in whole degrees" in " ".join(res["warnings"])
        # each boot's own samples: boot 2 rolls the other way
        r = replay_flight(read_tlog(path), solo_config, FlightOptions(segment=n, model="config"))
        t0 = r.passes[0].t0
        want = [np.interp(t0, flight.t, flight.actual[:, i]) for i in range(2)]
        np.testing.assert_allclose(r.passes[0].x1[0, :2], want, atol=1e-6)


def simulator_params() -> dict[str, float]:
    """The parameters the bundled simulator boots with, as a log would carry them."""
    store = Simulation(SimOptions(inner_loop="arducopter")).vehicle.params
    named = (store.wire(i) for i in range(store.count))
    return {wire: store[spec.name] for wire, spec in named}


def pilot_flight() -> Flight:
    """A pilot holding a hover: the target wanders by a few hundredths of a degree, slowly
    (nothing a fit of the loop can see)."""
    t = np.arange(0, 20.0, 0.01)
    wander = np.radians(0.03) * np.column_stack(
        (np.sin(0.2 * t), np.cos(0.15 * t), np.zeros_like(t))
    )
    return simulated_flight(20.0, 100.0, offsets=wander, wn=11.0, zeta=0.8)


def test_a_pilot_flown_window_takes_the_model_from_the_logs_parameters(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], solo_config: SoloConfig
) -> None:
    params = simulator_params()
    path = write_bin(tmp_path / "pilot.bin", pilot_flight(), params=params)
    out = tmp_path / "ff.npz"
    rc, res = cli_json(["replay", str(path), "--json", "--out", str(out)], capsys)
    assert rc == 0
    model = res["model"]
    assert (
        model["source"] == "parameters"
        and "the window does not identify the loop" in model["reason"]
    )
    assert "ATC_* (Copter 3.4 and later)" in model["reason"]
    assert all(f < 1.0 for f in model["margin"]["factor"])
    a = solo_config.arducopter_controller()  # never Table 2's gains over ArduCopter
    assert (res["learning"]["c"], res["learning"]["lambda"]) == (list(a.c), a.lam)
    assert np.all(np.isfinite(load_feedforward(out).u_ilc))
    # the cascade is set exactly as the simulator sets it from the same parameters
    vehicle = Simulation(SimOptions(inner_loop="arducopter")).vehicle
    assert loop_params(params, vehicle.torque_limit).gains == vehicle.arducopter_gains()
    # Table 2's gains over that cascade: refused with the margin, as fly refuses them
    table2 = replace(
        solo_config,
        arducopter=replace(solo_config.arducopter, c=(50.0, 50.0, 20.0), mu=10.0, lam=0.9,
                           qfilter_hz=None),
    )  # fmt: skip
    with pytest.raises(ReplayError, match=r"refused, as fly refuses it: .*reaches"):
        replay_flight(read_dataflash(path), table2, FlightOptions())
    # the paper's model is never taken for an ArduCopter log
    with pytest.raises(ReplayError, match=r"--model config: the log's parameters are ArduCopter"):
        replay_flight(read_dataflash(path), solo_config, FlightOptions(model="config"))


def test_without_excitation_or_parameters_auto_refuses_naming_what_is_missing(
    tmp_path: Path, solo_config: SoloConfig
) -> None:
    log = read_dataflash(
        write_bin(tmp_path / "bare.bin", pilot_flight(), params={"ANGLE_MAX": 3000.0})
    )
    with pytest.raises(
        ReplayError,
        match=r"--model auto: no model of the loop: the window does not identify it .*lacks "
        r"ATC_ANG_RLL_P.* nor its older STB_\*/RATE_\* \(lacks STB_RLL_P",
    ):
        replay_flight(log, solo_config, FlightOptions())


def test_copter_33_names_convert_as_copter_34_converted_them() -> None:
    """Copter 3.3's defaults for an X frame become Copter 3.4's defaults (ATC_RAT_RLL_P
    0.135, I 0.135, D 0.0036, IMAX 0.444; the angle P as it was)."""
    old = {"FRAME": 1.0, "RC_FEEL_RP": 100.0}
    for ax, p in (("RLL", 4.5), ("PIT", 4.5), ("YAW", 4.5)):
        old |= {f"STB_{ax}_P": p, f"RATE_{ax}_FILT_HZ": 20.0}
        old |= {
            f"RATE_{ax}_P": 0.15,
            f"RATE_{ax}_I": 0.15,
            f"RATE_{ax}_D": 0.004,
            f"RATE_{ax}_IMAX": 2000.0,
        }
    g = loop_params(old, (1.0, 1.0, 1.0)).gains
    np.testing.assert_allclose(g.rat_p, 0.135, rtol=1e-12)
    np.testing.assert_allclose(g.rat_i, 0.135, rtol=1e-12)
    np.testing.assert_allclose(g.rat_d, 0.0036, rtol=1e-12)
    np.testing.assert_allclose(g.imax, 2000.0 / 4500.0, rtol=1e-12)
    assert g.ang_p == (4.5, 4.5, 4.5) and g.input_tc == pytest.approx(1.0 / 12.0)
    plus = loop_params(old | {"FRAME": 0.0}, (1.0, 1.0, 1.0)).gains  # a + frame: x 1.27
    np.testing.assert_allclose(plus.rat_p, 0.15 * 1.27, rtol=1e-12)


def test_a_segment_the_log_lacks_and_list_with_pass_options_are_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = write_tlog(tmp_path / "boots.tlog", boots(), desired="NAV_CONTROLLER_OUTPUT")
    for argv, said in (
        (["--boot", "3"], "--segment: the log has 2 segment(s), not 3: segment 1 (start)"),
        ([], "--segment: the log has 2 segments, each on its own clock"),
        (["--list", "--segment", "1"], "takes no --segment: it only lists the log"),
    ):
        assert main(["replay", str(path), *argv]) == 2
        err = capsys.readouterr().err.splitlines()
        assert len(err) == 1 and said in err[0], err
