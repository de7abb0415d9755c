"""DataFlash logs written with pymavlink's own writer round-trip through replay: known
desired and actual attitude in, the resampled arrays and the feedforward out, computed
here independently (numpy's interp on the values pymavlink's DFReader decodes)."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray
from pymavlink import mavutil
from replay_run import REPO, learner_for, solo_sine

from solo_ilc.cli import main
from solo_ilc.config import SoloConfig
from solo_ilc.control.identification import excitation
from solo_ilc.control.ilsmc import IlsmcGains
from solo_ilc.control.inner_model import PaperCascadeModel
from solo_ilc.control.iteration import IlsmcLearner
from solo_ilc.control.pid import PidGains
from solo_ilc.control.reference import Reference
from solo_ilc.log import load_feedforward, read_iteration_log
from solo_ilc.replay import FlightOptions, ReplayError, replay_flight
from solo_ilc.replay.dataflash import read_dataflash
from solo_ilc.replay.synthetic import (
    ATT_FLOAT,
    MODE,
    DataflashWriter,
    Flight,
    fly_logged_run,
    simulated_flight,
    write_bin,
)

F = NDArray[np.float64]
DT = 0.01


def dfreader_columns(path: Path, name: str, cols: tuple[str, ...]) -> tuple[F, F]:
    """(t, values) of every ``name`` record, message by message with pymavlink."""
    log = mavutil.mavlink_connection(str(path))
    rows = []
    while (m := log.recv_match(type=name)) is not None:
        rows.append([m.TimeUS * 1e-6, *(getattr(m, c) for c in cols)])
    log.close()
    a = np.array(rows, dtype=np.float64)
    return a[:, 0], a[:, 1:]


def interp(grid: F, t: F, v: F, angle: bool) -> F:
    v = np.unwrap(v, axis=0) if angle else v
    return np.column_stack([np.interp(grid, t, v[:, i]) for i in range(3)])


def config_learner(cfg: SoloConfig, ref: Reference) -> IlsmcLearner:
    c, il = cfg.controller, cfg.inner_loop
    return IlsmcLearner(
        gains=IlsmcGains(c.c, c.mu, c.lam),
        model=PaperCascadeModel(PidGains(il.kp, il.ki, il.kd), cfg.inertia_estimate, ref.dt),
        reference=ref,
        u_ilc_limit=c.u_ilc_limit,
        lead=c.learning_lead,
        qfilter_hz=c.qfilter_hz,
    )


def jittered(flight: Flight, seed: int = 1, ms: float = 2.0) -> Flight:
    rng = np.random.default_rng(seed)
    return replace(flight, t=flight.t + rng.uniform(-ms, ms, flight.t.shape) * 1e-3)


@pytest.fixture(scope="module")
def flight() -> Flight:
    return jittered(simulated_flight(20.0, 50.0))


@pytest.mark.parametrize("float_att", [False, True])
def test_bulk_decoding_equals_dfreader_message_by_message(
    tmp_path: Path, flight: Flight, float_att: bool
) -> None:
    path = write_bin(tmp_path / "f.bin", flight, float_att=float_att)
    log = read_dataflash(path)
    t, v = dfreader_columns(path, "ATT", ("Roll", "Pitch", "Yaw", "DesRoll", "DesPitch", "DesYaw"))
    np.testing.assert_array_equal(log.attitude.t, t)
    np.testing.assert_array_equal(log.attitude.v, np.radians(v[:, :3]))
    np.testing.assert_array_equal(log.desired.v, np.radians(v[:, 3:]))
    tr, r = dfreader_columns(path, "RATE", ("R", "P", "Y"))
    assert log.rates is not None
    np.testing.assert_array_equal(log.rates.t, tr)
    np.testing.assert_array_equal(log.rates.v, np.radians(r))
    # and both are the flight that was written: centidegrees, or float32 degrees
    tol = 0.0051 if not float_att else 1e-4
    err = np.degrees(log.attitude.v) - np.degrees(flight.actual)
    err[:, 2] = np.mod(err[:, 2] + 180.0, 360.0) - 180.0
    assert np.max(np.abs(err)) < tol


def test_a_bin_round_trips_into_the_expected_arrays_and_feedforward(
    tmp_path: Path, flight: Flight, solo_config: SoloConfig
) -> None:
    path = write_bin(tmp_path / "f.bin", flight)
    out = tmp_path / "ff.npz"
    rc = main(["replay", str(path), "--window", "6:20", "--model", "config", "--out", str(out)])
    assert rc == 0
    result = replay_flight(
        read_dataflash(path), solo_config, FlightOptions(window="6:20", model="config")
    )
    # the same pass by hand
    grid = 6.0 + np.arange(1401) * DT
    t, v = dfreader_columns(path, "ATT", ("Roll", "Pitch", "Yaw", "DesRoll", "DesPitch", "DesYaw"))
    tr, r = dfreader_columns(path, "RATE", ("R", "P", "Y"))
    x1 = interp(grid, t, np.radians(v[:, :3]), True)
    xd = interp(grid, t, np.radians(v[:, 3:]), True)
    x2 = interp(grid, tr, np.radians(r), False)
    trace = result.passes[0]
    n = 1399
    np.testing.assert_allclose(trace.x1, x1[:n], rtol=0, atol=1e-12)
    np.testing.assert_allclose(trace.x2, x2[:n], rtol=0, atol=1e-12)
    np.testing.assert_allclose(trace.u_hat, xd[:n], rtol=0, atol=1e-12)
    assert trace.valid.all()
    ref = Reference(dt=DT, x1d=xd)
    expected, S = config_learner(solo_config, ref).next_feedforward(x1[:n], x2[:n], trace.valid)
    ff = load_feedforward(out)
    np.testing.assert_allclose(ff.u_ilc, expected, rtol=0, atol=1e-12)
    assert ff.S is not None
    np.testing.assert_allclose(ff.S, S, rtol=0, atol=1e-9, equal_nan=True)
    assert (ff.iteration, ff.dt, ff.n, ff.source_log) == (1, DT, n, "f.bin")
    assert np.max(np.abs(ff.u_ilc)) > 1e-3
    # the resampled attitude is the flight's own, to the log's centidegree resolution
    truth = interp(grid[:n], flight.t, flight.actual, True)
    assert np.max(np.abs(np.degrees(trace.x1 - truth))) < 0.01


def test_a_4_6_log_is_replayed_from_its_loop_rate_ang_not_its_10_hz_att(
    tmp_path: Path, solo_config: SoloConfig
) -> None:
    """Since ArduCopter 4.6 ATT is written at 10 Hz whatever LOG_BITMASK says, and the
    loop-rate attitude (ATTITUDE_FAST) is ANG: the same flight logged the 4.5 way (ATT at
    400 Hz) and the 4.6 way (ANG at 400 Hz, ATT at 10 Hz) replays to the same feedforward."""
    flight = simulated_flight(20.0, 400.0)
    old = read_dataflash(write_bin(tmp_path / "45.bin", flight, layout="4.5"))
    new = read_dataflash(write_bin(tmp_path / "46.bin", flight, layout="4.6"))
    t, _ = dfreader_columns(tmp_path / "46.bin", "ATT", ("Roll",))
    assert 0.09 < float(np.median(np.diff(t))) < 0.11, "the 4.6 log's ATT is at 10 Hz"
    assert new.attitude.name == "ANG.Roll/Pitch/Yaw" and new.sources["attitude"].startswith("ANG")
    assert new.desired.name == "ANG.DesRoll/DesPitch/DesYaw"
    for a, b in ((old.attitude, new.attitude), (old.desired, new.desired)):
        np.testing.assert_array_equal(a.t, b.t)
        np.testing.assert_array_equal(a.v, b.v)
    opts = FlightOptions(window="6:20", model="config")
    ff_old = replay_flight(old, solo_config, opts).feedforward
    ff_new = replay_flight(new, solo_config, opts).feedforward
    np.testing.assert_array_equal(ff_new.u_ilc, ff_old.u_ilc)
    assert np.max(np.abs(ff_new.u_ilc)) > 1e-3


def _as_arducopter_logs_it(t: F, v: F, offset_s: float, per: int) -> tuple[F, F]:
    """Samples ``v`` stamped ``t`` (ms) as ArduCopter's loop-rate log holds them: ``per``
    records a sample period, the one a sample carried ``offset_s`` after its stamp (the
    loop started within the stamp's millisecond), the others between it and the next."""
    frac = np.arange(per) / per
    period = float(t[1] - t[0])
    times = (t[:-1, None] + offset_s + frac * period).reshape(-1)
    vals = (v[:-1, None, :] + frac[None, :, None] * (v[1:] - v[:-1])[:, None, :]).reshape(-1, 3)
    return times, vals


def test_the_vehicles_own_log_of_a_fly_pass_learns_what_fly_learned_with_its_setup(
    tmp_path: Path, solo_config: SoloConfig
) -> None:
    """Two passes of a fly run, the second logged by the vehicle too, the 4.6 way at 400 Hz
    (ANG, RATE; each sample's record 0.4 ms after its stamp, as on ArduPilot's SITL), with
    a stretch of targets reaching the vehicle a sample late (the TIMESYNC answers fly
    logs). With --learning-from that pass's log (fly's model and gains, and the delays,
    which a .bin does not hold) and the run's mission, replay gives the feedforward fly
    stored, to the float32 the DataFlash log stores its degrees in."""
    mission = solo_sine()
    run = tmp_path / "run"
    run.mkdir()
    late = {k: 25 for k in range(300, 600)}  # ms: one sample (dt 0.02) late
    learner = learner_for(mission, solo_config)
    flown = fly_logged_run(run, mission, learner, solo_config, 2, target_delay_ms=late)[1]
    log = read_iteration_log(flown.path)
    assert np.count_nonzero(log.learning_delay()) > 250
    tb = log.samples.time_boot_ms.astype(np.float64)
    n = mission.n
    assert tb.shape == (n,)
    # the vehicle's log runs from before the pass to after it (hovering where it ended)
    stamps = (tb[0] + 20.0 * np.arange(-50, n + 50)) / 1000.0
    ext = np.r_[np.zeros(50, np.int64), np.arange(n), np.full(50, n - 1)]
    x2 = np.concatenate([np.zeros((50, 3)), flown.x2, np.zeros((50, 3))])
    t, x1 = _as_arducopter_logs_it(stamps, flown.x1[ext], 0.0004, 8)
    _, xd = _as_arducopter_logs_it(stamps, mission.reference.x1d[ext], 0.0004, 8)
    _, rates = _as_arducopter_logs_it(stamps, x2, 0.0004, 8)
    bin_path = write_bin(tmp_path / "vehicle.bin", Flight(t, xd, x1, rates), layout="4.6")
    config = tmp_path / "solo.yaml"
    text = (REPO / "config" / "solo.yaml").read_text()
    config.write_text(text.replace("  dt: 0.01 ", "  dt: 0.02 "))
    start = tb[0] / 1000.0
    out = tmp_path / "ff.npz"
    argv = ["replay", str(bin_path), "--window", f"{start}:{start + 20.5}", "--config", str(config)]
    argv += ["--mission", str(REPO / "missions" / "solo-sine.yaml"), "--out", str(out)]
    assert main([*argv, "--learning-from", str(run / "iter-0001.mcap")]) == 0
    stored = load_feedforward(run / "feedforward-0002.npz")
    replayed = load_feedforward(out)
    assert replayed.iteration == stored.iteration == 2
    assert replayed.controller_sha256 == stored.controller_sha256, "fly's learning setup"
    # float32 degrees: 2^-24 relative, 1e-8 rad on these angles and 1e-7 rad/s on the
    # rates; through S (c 20, over dt 0.02) and the model's gain the term moves < 1e-6 rad
    diff = float(np.max(np.abs(replayed.u_ilc - stored.u_ilc)))
    assert diff < 1e-6, diff
    assert np.max(np.abs(stored.u_ilc)) > 1e-4
    # without the pass log replay learns through a model and gains of its own (here the
    # configuration's): not fly's feedforward
    own = tmp_path / "own.npz"
    assert main([*argv[:-2], "--out", str(own), "--model", "config"]) == 0
    theirs = load_feedforward(own)
    assert theirs.controller_sha256 != stored.controller_sha256
    assert float(np.max(np.abs(theirs.u_ilc - stored.u_ilc))) > 100 * diff


def test_yaw_through_180_degrees_is_unwrapped_before_interpolating(
    tmp_path: Path, flight: Flight, solo_config: SoloConfig
) -> None:
    log = read_dataflash(write_bin(tmp_path / "f.bin", flight))
    assert np.min(log.desired.v[:, 2]) < math.radians(5) and np.max(log.desired.v[:, 2]) > 6.2
    trace = replay_flight(log, solo_config, FlightOptions(model="config")).passes[0]
    assert np.max(np.abs(np.diff(trace.x_d[:, 2]))) < math.radians(1)  # no 360 deg jumps
    assert np.degrees(np.max(np.ptp(trace.x_d[:, 2]))) > 700  # two turns, continuous
    assert np.max(np.abs(np.degrees(trace.e1[trace.valid, 2]))) < 10


def write_att(path: Path, rows: list[tuple[float, ...]], garbage_after: int | None = None) -> Path:
    """ATT records (float layout) from rows (t s, des r/p/y deg, act r/p/y deg); optional
    garbage bytes after record ``garbage_after``; a MODE at the start."""
    w = DataflashWriter()
    w.define("ATT", *ATT_FLOAT)
    w.define("MODE", *MODE)
    w.write("MODE", 0, 4, 4, 1)
    for i, (t, dr, dp, dy, ar, ap, ay) in enumerate(rows):
        w.write("ATT", round(t * 1e6), dr, ar, dp, ap, dy, ay, 1)
        if garbage_after == i:
            w.data += bytes(range(7, 7 + 200)) * 3
    path.write_bytes(bytes(w.data))
    return path


def att_rows(flight: Flight) -> list[tuple[float, ...]]:
    d, a = np.degrees(flight.desired), np.degrees(flight.actual)
    return [(float(flight.t[k]), *d[k], *a[k]) for k in range(flight.t.shape[0])]


def test_a_gap_is_not_interpolated_across_and_teaches_nothing(
    tmp_path: Path, solo_config: SoloConfig
) -> None:
    flight = simulated_flight(10.0, 50.0)
    rows = [r for r in att_rows(flight) if not 9.0 <= r[0] < 9.5]
    log = read_dataflash(write_att(tmp_path / "gap.bin", rows))
    result = replay_flight(log, solo_config, FlightOptions(model="config"))
    doc = result.as_json()
    gaps = doc["resampling"]["attitude"]["gaps"]
    assert [(round(g["start"], 3), round(g["end"], 3)) for g in gaps] == [(8.98, 9.5)]
    assert doc["resampling"]["attitude"]["max_gap"] == pytest.approx(0.05)
    trace = result.passes[0]
    t = trace.t0 + trace.t
    inside = (t > 8.98 + 1e-9) & (t < 9.5 - 1e-9)
    assert np.isnan(trace.x1[inside]).all() and np.isfinite(trace.x1[~inside]).all()
    # the rate at k is x1(k + 1) - x1(k) (no RATE logged): the sample before the gap goes too
    invalid = inside | np.roll(inside, -1)
    np.testing.assert_array_equal(trace.valid, ~invalid)
    ff = result.feedforward
    assert ff.S is not None and np.isnan(ff.S[inside]).all()
    # S(k) needs samples k and k + 1: where it is unknown u_ilc_j is held (zero here)
    learned = ~invalid & ~np.roll(invalid, -1)
    learned[-1] = False
    np.testing.assert_array_equal(ff.u_ilc[~learned], 0.0)
    assert np.all(np.abs(ff.u_ilc[learned]).sum(axis=1) > 0)
    # a larger limit bridges the gap: then it is interpolated
    wide = replay_flight(log, solo_config, FlightOptions(model="config", max_gap=1.0))
    assert wide.passes[0].valid.all()


def test_duplicates_and_reordered_records_are_counted_and_change_nothing(
    tmp_path: Path, solo_config: SoloConfig
) -> None:
    rows = att_rows(simulated_flight(10.0, 50.0))
    clean = replay_flight(
        read_dataflash(write_att(tmp_path / "clean.bin", rows)), solo_config, FlightOptions()
    )
    messy = list(rows)
    for k in (300, 200, 100):
        messy.insert(k, rows[k])  # the same record twice (a routing loop, a re-sent block)
    messy[50], messy[51] = messy[51], messy[50]  # out of order
    result = replay_flight(
        read_dataflash(write_att(tmp_path / "messy.bin", messy)), solo_config, FlightOptions()
    )
    report = result.details["resampling"]["attitude"]
    assert (report["duplicates"], report["reordered"], report["conflicts"]) == (3, 1, 0)
    assert report["received"] == len(rows) + 3 and report["kept"] == len(rows)
    np.testing.assert_array_equal(result.feedforward.u_ilc, clean.feedforward.u_ilc)


def test_conflicting_values_at_one_time_keep_the_first_and_are_counted(
    tmp_path: Path, solo_config: SoloConfig
) -> None:
    rows = att_rows(simulated_flight(10.0, 50.0))
    rows.insert(101, (rows[100][0], *(x + 1.0 for x in rows[100][1:])))
    report = replay_flight(
        read_dataflash(write_att(tmp_path / "c.bin", rows)), solo_config, FlightOptions()
    ).details["resampling"]["attitude"]
    assert (report["conflicts"], report["duplicates"]) == (1, 0)


def test_time_running_back_splits_the_log_at_that_record(
    tmp_path: Path, solo_config: SoloConfig
) -> None:
    rows = att_rows(simulated_flight(10.0, 50.0))
    rows = rows[:300] + [(r[0] - 5.0, *r[1:]) for r in rows[300:]]
    log = read_dataflash(write_att(tmp_path / "reboot.bin", rows))
    spans = [(s.begins, round(s.start, 6), round(s.end, 6), s.samples) for s in log.segments]
    assert spans == [("start", 5.0, 10.98, 300), ("time back", 6.0, 10.0, 201)]
    with pytest.raises(ReplayError, match=r"the log has 2 segments, each on its own clock"):
        replay_flight(log, solo_config, FlightOptions())
    # 7..9 s is on both clocks: which one is the user's to say
    with pytest.raises(ReplayError, match=r"7:9 s is in segments 1, 2 .*--segment N"):
        replay_flight(log, solo_config, FlightOptions(window="7:9"))
    second = replay_flight(log, solo_config, FlightOptions(window="7:9", segment=2))
    assert (
        second.details["segment"]["segment"] == 2
        and "segment 2 of 2" in second.details["window"]["how"]
    )
    np.testing.assert_allclose(second.passes[0].x1[0], np.radians(rows[300 + 50][4:]), atol=1e-6)


def test_windows_by_mode(tmp_path: Path, solo_config: SoloConfig) -> None:
    modes = [(5.0, 4), (9.0, 5), (12.0, 4), (20.0, 9)]  # GUIDED, LOITER, GUIDED, LAND
    log = read_dataflash(write_bin(tmp_path / "m.bin", simulated_flight(20.0, 50.0), modes=modes))
    assert [(m.name, m.start, m.end) for m in log.modes] == [
        ("GUIDED", 5.0, 9.0), ("LOITER", 9.0, 12.0), ("GUIDED", 12.0, 20.0), ("LAND", 20.0, 25.0)
    ]  # fmt: skip
    with pytest.raises(ReplayError, match=r"GUIDED was flown 2 times .*--mode GUIDED:N"):
        replay_flight(log, solo_config, FlightOptions(mode="guided"))
    with pytest.raises(
        ReplayError, match=r"no stretch flown in ACRO; modes: GUIDED 5\.00\.\.9\.00"
    ):
        replay_flight(log, solo_config, FlightOptions(mode="ACRO"))
    second = replay_flight(log, solo_config, FlightOptions(mode="GUIDED:2"))
    w = second.details["window"]
    assert (w["start"], w["end"]) == (12.0, 20.0) and "stretch 2 of 2" in w["how"]
    assert second.feedforward.n == 799
    loiter = replay_flight(log, solo_config, FlightOptions(mode="LOITER"))
    assert loiter.passes[0].t0 == 9.0 and loiter.feedforward.n == 299


def test_a_log_without_attitude_names_what_it_lacked_and_found(
    tmp_path: Path, solo_config: SoloConfig
) -> None:
    w = DataflashWriter()
    w.define("MODE", *MODE)
    w.define("IMU", "QBfff", "TimeUS,I,GyrX,GyrY,GyrZ")
    for k in range(40):
        w.write("IMU", 1000 * k, 0, 0.0, 0.0, 0.0)
    (tmp_path / "imu.bin").write_bytes(bytes(w.data))
    with pytest.raises(
        ReplayError, match=r"no ATT messages.*DesRoll/DesPitch/DesYaw are needed.*found: IMU 40"
    ):
        read_dataflash(tmp_path / "imu.bin")
    w = DataflashWriter()
    w.define("ATT", "QffB", "TimeUS,Roll,Pitch,AEKF")
    w.write("ATT", 0, 1.0, 2.0, 1)
    (tmp_path / "att.bin").write_bytes(bytes(w.data))
    with pytest.raises(ReplayError, match="ATT lacks Yaw, DesRoll, DesPitch, DesYaw"):
        read_dataflash(tmp_path / "att.bin")


def test_damage_is_reported_and_refused_inside_the_window_only(
    tmp_path: Path, solo_config: SoloConfig, capsys: pytest.CaptureFixture[str]
) -> None:
    rows = att_rows(simulated_flight(10.0, 50.0))
    path = write_att(tmp_path / "damaged.bin", rows, garbage_after=250)
    log = read_dataflash(path)
    assert len(log.damage) == 1
    d = log.damage[0]
    assert (d.end - d.start, d.t_before, d.t_after) == (600, rows[250][0], rows[251][0])
    out = tmp_path / "o.npz"
    assert main(["replay", str(path), "--json", "--out", str(out)]) == 2
    doc = json.loads(capsys.readouterr().out)
    assert "crosses damage in the file (unreadable bytes at bytes" in doc["error"]
    assert doc["read"]["damage"][0]["t_before"] == rows[250][0] and not out.exists()
    before = replay_flight(log, solo_config, FlightOptions(window="5:9.9"))
    assert not any("damage" in w for w in before.warnings)
    anyway = replay_flight(log, solo_config, FlightOptions(partial=True))
    assert any("learned across damage" in w for w in anyway.warnings)


def test_a_last_record_cut_short_is_a_note_not_damage(
    tmp_path: Path, solo_config: SoloConfig
) -> None:
    path = write_bin(tmp_path / "f.bin", simulated_flight(10.0, 50.0))
    path.write_bytes(path.read_bytes()[:-7])
    log = read_dataflash(path)
    assert not log.damage and "cut short by the end of the file" in log.notes[0]
    assert replay_flight(log, solo_config, FlightOptions()).feedforward.n > 400


ATC = {"ATC_ANG_RLL_P": 9.5, "ATC_INPUT_TC": 0.25, "ANGLE_MAX": 3000.0}


def excitation_flight() -> Flight:
    """fly's identification excitation (every axis moving), tracked by a known loop."""
    ex = excitation(0.01, math.radians(4.0), yaw_budget=math.radians(2.0))
    return simulated_flight(ex.duration, 100.0, offsets=ex.offsets, wn=11.0, zeta=0.8)


def test_an_arducopter_loop_is_identified_and_its_margin_checked_as_fly_does(
    tmp_path: Path, solo_config: SoloConfig
) -> None:
    log = read_dataflash(write_bin(tmp_path / "f.bin", excitation_flight(), params=ATC))
    assert log.params == ATC
    result = replay_flight(log, solo_config, FlightOptions())  # auto: ATC_* -> ArduCopter
    model = result.details["model"]
    assert (model["source"], model["kind"]) == ("identified", "SecondOrderLoopModel")
    for wn, zeta in zip(model["params"]["wn"], model["params"]["zeta"], strict=True):
        assert wn == pytest.approx(11.0, rel=0.06) and zeta == pytest.approx(0.8, rel=0.06)
    assert all(f < 1.0 for f in model["margin"]["factor"])
    # S from the angles' forward difference, as fly learns over ArduCopter's loop
    assert model["rates"] == result.details["learning"]["rates"] == "difference"
    a = solo_config.arducopter_controller()  # the profile fly learns with over ArduCopter
    assert result.details["learning"]["lambda"] == a.lam and result.details["learning"][
        "c"
    ] == list(a.c)
    assert not result.warnings
    # Table 2's gains over the same loop: refused with the frequency and the factor
    table2 = replace(
        solo_config,
        arducopter=replace(solo_config.arducopter, c=(50.0, 50.0, 20.0), mu=10.0, lam=0.9,
                           qfilter_hz=None),
    )  # fmt: skip
    with pytest.raises(
        ReplayError, match=r"refused, as fly refuses it: .*roll: \|1 - lambda T/G\| reaches"
    ):
        replay_flight(log, table2, FlightOptions())


def test_an_axis_the_flight_does_not_excite_is_fitted_per_axis_and_not_learned(
    tmp_path: Path, solo_config: SoloConfig
) -> None:
    flight = simulated_flight(20.0, 100.0, wn=11.0, zeta=0.8, yaw_rate=0.0)
    log = read_dataflash(write_bin(tmp_path / "f.bin", flight, params=ATC))
    result = replay_flight(log, solo_config, FlightOptions())
    model = result.details["model"]
    assert model["source"] == "identified per axis"
    assert "fitted per axis instead" in result.warnings[0]
    roll, pitch, yaw = model["fit"]
    assert roll["wn"] == pytest.approx(11.0, rel=0.03) and pitch["zeta"] == pytest.approx(
        0.8, rel=0.05
    )
    assert not yaw["identified"] and "hardly moves" in yaw["why"]
    assert model["learn_axes"] == [True, True, False] and model["rates"] == "difference"
    np.testing.assert_array_equal(result.feedforward.u_ilc[:, 2], 0.0)
    plain = replay_flight(
        read_dataflash(write_bin(tmp_path / "p.bin", flight)),
        solo_config,
        FlightOptions(model="config"),
    )
    assert plain.details["model"]["source"] == "config"
    assert plain.details["model"]["rates"] == "measured"  # eq. (53): x2 is the difference


def test_a_model_the_flight_shows_to_diverge_is_refused(
    tmp_path: Path, solo_config: SoloConfig
) -> None:
    params = {"SIM_INNER_LOOP": 0.0}
    for ax in ("RLL", "PIT", "YAW"):
        params |= {f"SIM_PID_{ax}_P": 0.01, f"SIM_PID_{ax}_I": 0.0, f"SIM_PID_{ax}_D": 0.0001}
    log = read_dataflash(
        write_bin(tmp_path / "f.bin", simulated_flight(20.0, 100.0), params=params)
    )
    with pytest.raises(ReplayError, match=r"would diverge .*roll: fitted G = 14\d\.\d+ 1/s\^2"):
        replay_flight(log, solo_config, FlightOptions())
    ok = replay_flight(log, solo_config, FlightOptions(model="identify"))
    assert ok.details["model"]["source"].startswith("identified")
