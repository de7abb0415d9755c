"""Path error from third-party flights: a .bin/.tlog replayed with a waypoint --mission puts
the logged position (POS or GPS; GLOBAL_POSITION_INT or LOCAL_POSITION_NED) on the pass
grid in metres from the mission's home and compares it with the plan.

Synthetic logs fly circle-climb's plan plus a known offset, the position logged at 10 Hz:
the path error must be that offset, to within what 10 Hz samples and the logged integers
can hold (``tolerance``). The real logs, with a mission whose home is their first GPS fix,
give finite errors from the fields the readers name."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from pymavlink import DFReader, mavutil
from shared_logs import BIN, TLOG, shared_log

from solo_ilc.cli import main
from solo_ilc.mission import GeoPoint, MissionReference, load_mission
from solo_ilc.mission.route import M_PER_DEG
from solo_ilc.replay import FlightOptions
from solo_ilc.replay.inputs import replay_logs
from solo_ilc.replay.synthetic import Track, simulated_flight, track_along, write_bin, write_tlog

REPO = Path(__file__).resolve().parents[2]
CIRCLE = REPO / "missions" / "circle-climb.waypoints"
DT = 0.01  # the default configuration's control period, which the mission compiles at
T0 = 6.0  # the window start: the plan's k = 0 in the log's boot time
RATE_HZ = 10.0
OFFSET = (2.0, -1.5, 0.8)  # north, east, down m: 2.5 m horizontal, 0.8 m vertical
WINDOW = f"{T0}:36"


@pytest.fixture(scope="module")
def circle() -> MissionReference:
    return load_mission(CIRCLE, DT)


def tolerance(mission: MissionReference, quantum_ms: float) -> tuple[float, float]:
    """(horizontal, vertical) m the measured error may differ from OFFSET by: linear
    interpolation between samples 1 / RATE_HZ apart is within h^2 / 8 of the plan's peak
    acceleration; lat/lon are 1e-7 deg integers (half a step: 5.6 mm north, less east);
    the altitude at worst whole centimetres (Copter 3.x GPS); a time stamp whole
    ``quantum_ms`` at the plan's peak speed."""
    assert mission.acceleration is not None and mission.position is not None
    h = 1.0 / RATE_HZ
    interp = float(np.max(np.linalg.norm(mission.acceleration, axis=1))) * h * h / 8
    speed = float(np.max(np.linalg.norm(np.diff(mission.position, axis=0), axis=1))) / DT
    timing = speed * quantum_ms * 1e-3 / 2
    half = 0.5e-7 * M_PER_DEG
    return interp + math.hypot(half, half) + timing, 0.005 + timing


def replay_json(argv: list[str], capsys: pytest.CaptureFixture[str]) -> dict:
    assert main(["replay", *argv, "--model", "config", "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def logged(kind: str, path: Path, track: Track | None) -> Path:
    flight = simulated_flight(32.0, 50.0, yaw_rate=0.0)
    if kind.startswith("bin"):
        return write_bin(path / "f.bin", flight, track=track, layout=kind.split()[1])
    return write_tlog(path / "f.tlog", flight, track=track, position=kind)


CASES = {  # what each log holds -> the source replay must say it used, time stamp quantum
    "bin 4": ("POS.Lat, Lng, Alt", 0.001),
    "bin 3.3": ("GPS.Lat, Lng, Alt (3D fixes", 1.0),
    # Copter 3.1's GPS has no boot time: timed by the ATT stored before it, up to one 50 Hz
    # ATT interval early (a 40 ms quantum's half)
    "bin 3.1": ("GPS.Lat, Lng, Alt (3D fixes", 40.0),
    "GLOBAL_POSITION_INT": ("GLOBAL_POSITION_INT.lat, lon", 1.0),
    "LOCAL_POSITION_NED": ("LOCAL_POSITION_NED.x, y, z (m from the EKF origin", 1.0),
}


@pytest.mark.parametrize("kind", CASES)
def test_a_flight_along_the_plan_plus_an_offset_gives_the_offset_back(
    kind: str, circle: MissionReference, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    source, quantum_ms = CASES[kind]
    log = logged(kind, tmp_path, track_along(circle, T0, RATE_HZ, OFFSET))
    doc = replay_json([str(log), "--mission", str(CIRCLE), "--window", WINDOW], capsys)
    assert doc["path"]["source"].startswith(source), doc["path"]
    assert doc["path"]["resampling"]["gaps"] == []
    got = doc["passes"][0]["path"]
    tol_h, tol_v = tolerance(circle, quantum_ms)
    horizontal = math.hypot(OFFSET[0], OFFSET[1])
    assert abs(got["rms_m"] - horizontal) <= tol_h, (got, tol_h)
    assert abs(got["max_m"] - horizontal) <= tol_h, (got, tol_h)
    assert abs(got["end_m"] - horizontal) <= tol_h, (got, tol_h)
    assert abs(got["vertical_rms_m"] - OFFSET[2]) <= tol_v, (got, tol_v)
    with capsys.disabled():
        print(f"\n{kind}: path {got} (tolerance {tol_h:.4f} m, {tol_v:.4f} m)")


def test_the_report_of_a_flight_draws_its_ground_track(
    circle: MissionReference, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """``solo-ilc report f.bin --mission``: the pass row's path is the replay's, the page
    has the path columns and the ground track figure."""
    log = logged("bin 4", tmp_path, track_along(circle, T0, RATE_HZ, OFFSET))
    common = [str(log), "--mission", str(CIRCLE), "--window", WINDOW]
    replayed = replay_json(common, capsys)
    assert (
        main(["report", *common, "--model", "config", "--json", "--out", str(tmp_path / "r")]) == 0
    )
    doc = json.loads(capsys.readouterr().out)
    [row] = doc["passes"]
    assert row["path"] == replayed["passes"][0]["path"]
    assert Path(doc["figures"]["path"]).is_file()
    page = (tmp_path / "r" / "report.html").read_text()
    assert "<th>path rms (m)</th>" in page and "ground track" in page
    assert f"<td>{row['path']['rms_m']:.3g}</td>" in page


def test_a_lost_stretch_of_position_is_a_gap_not_a_line(
    circle: MissionReference, tmp_path: Path
) -> None:
    """Position lost from 12 to 15 s: those grid samples are not flown (NaN), the gap is
    reported like the attitude streams' gaps, and the errors are over the rest only."""
    full = track_along(circle, T0, RATE_HZ, OFFSET)
    keep = (full.t < 11.95) | (full.t > 15.05)  # samples 11.9 s and 15.1 s are kept
    track = replace(
        full, t=full.t[keep], lat=full.lat[keep], lon=full.lon[keep],
        alt_amsl=full.alt_amsl[keep], ned=full.ned[keep],
    )  # fmt: skip
    result = replay_logs(
        [logged("bin 4", tmp_path, track)],
        options=FlightOptions(window=WINDOW, model="config"),
        mission_path=CIRCLE,
    )
    trace = result.passes[0]
    assert trace.flown is not None and trace.planned is not None
    t = T0 + trace.t
    lost = ~np.all(np.isfinite(trace.flown), axis=1)
    assert np.all(lost[(t > 12.0) & (t < 15.0)]) and not np.any(lost[(t < 11.9) | (t > 15.1)])
    [gap] = result.details["path"]["resampling"]["gaps"]
    assert gap["start"] == pytest.approx(11.9, abs=1e-6) and gap["end"] == pytest.approx(15.1)
    d = trace.flown[~lost] - trace.planned[~lost]
    np.testing.assert_allclose(np.median(d, axis=0), OFFSET, atol=tolerance(circle, 0.001)[0])


def test_each_segment_has_its_own_position(
    circle: MissionReference, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A tlog across a reboot, both boots on the same clock times, flown with two offsets:
    each segment's path error is its own boot's offset, never the other's samples."""
    flight = simulated_flight(32.0, 50.0, yaw_rate=0.0)
    offsets = [(2.0, -1.5, 0.8), (-4.0, 3.0, -0.5)]
    tracks = [track_along(circle, T0, RATE_HZ, o) for o in offsets]
    log = write_tlog(
        tmp_path / "boots.tlog", [flight, flight], desired="NAV_CONTROLLER_OUTPUT", track=tracks
    )
    tol_h, tol_v = tolerance(circle, 1.0)
    for segment, (n, e, d) in enumerate(offsets, start=1):
        argv = [str(log), "--mission", str(CIRCLE), "--window", WINDOW, "--segment", str(segment)]
        got = replay_json(argv, capsys)["passes"][0]["path"]
        assert abs(got["max_m"] - math.hypot(n, e)) <= tol_h, (segment, got)
        assert abs(got["vertical_rms_m"] - abs(d)) <= tol_v, (segment, got)


def test_no_position_or_no_planned_path_gives_a_null_path_saying_why(
    circle: MissionReference, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bare = logged("bin 4", tmp_path, None)
    doc = replay_json([str(bare), "--mission", str(CIRCLE), "--window", WINDOW], capsys)
    assert doc["passes"][0]["path"] is None
    assert (
        doc["path"]["why"]
        == "the log has no position: none (no POS, and no GPS with Lat, Lng, Alt)"
    )
    assert f"no path error: {doc['path']['why']}" in doc["warnings"]
    assert main(["replay", str(bare), "--mission", str(CIRCLE), "--window", WINDOW]) == 0
    assert f"path: none ({doc['path']['why']})" in capsys.readouterr().out
    # a log with position, an attitude profile for a mission: nothing planned to compare
    other = tmp_path / "with"
    other.mkdir()
    log = logged("bin 4", other, track_along(circle, T0, RATE_HZ))
    sine = str(REPO / "missions" / "solo-sine.yaml")
    doc = replay_json([str(log), "--mission", sine, "--window", "6:30"], capsys)
    assert doc["passes"][0]["path"] is None
    assert doc["path"]["why"].endswith("is an attitude profile: no planned path")
    assert not any("path" in w for w in doc["warnings"])


def first_fix(path: Path) -> GeoPoint:
    """The log's first 3D GPS fix, read with pymavlink itself (not the reader under test)."""
    if path.suffix == ".bin":
        log = DFReader.DFReader_binary(str(path), zero_time_base=True)
        while (m := log.recv_match(type="GPS")) is not None:
            if m.Status >= 3:
                return GeoPoint(m.Lat, m.Lng, m.Alt)
    else:
        conn = mavutil.mavlink_connection(str(path))
        while (m := conn.recv_match(type="GPS_RAW_INT")) is not None:
            if m.fix_type >= 3:
                return GeoPoint(m.lat * 1e-7, m.lon * 1e-7, m.alt * 1e-3)
    raise AssertionError(f"{path}: no 3D fix")


def waypoints(path: Path, home: GeoPoint) -> Path:
    """A take-off to 5 m, then 10 m north and 10 m east of home: about 11 s of plan."""
    north = home.lat + 10.0 / M_PER_DEG
    east = home.lon + 10.0 / (M_PER_DEG * math.cos(math.radians(home.lat)))
    rows = [
        (0, 1, 0, 16, home.lat, home.lon, home.alt_amsl),
        (1, 0, 3, 22, 0.0, 0.0, 5.0),
        (2, 0, 3, 16, north, home.lon, 5.0),
        (3, 0, 3, 16, north, east, 5.0),
    ]
    lines = ["QGC WPL 110"] + [
        f"{i}\t{cur}\t{frame}\t{cmd}\t0\t0\t0\t0\t{lat:.8f}\t{lon:.8f}\t{alt:.3f}\t1"
        for i, cur, frame, cmd, lat, lon, alt in rows
    ]
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.mark.parametrize(
    ("name", "options", "source"),
    [
        (BIN, FlightOptions(window="60:200"), "GPS.Lat, Lng, Alt (3D fixes"),
        (TLOG, FlightOptions(window="100:250", segment=2), "GLOBAL_POSITION_INT"),
    ],
)
def test_the_real_logs_give_a_finite_path_error_from_their_own_fields(
    name: str, options: FlightOptions, source: str, tmp_path: Path
) -> None:
    """Home at the first 3D fix (read by pymavlink itself): the reader names the source,
    the errors are finite over most of the pass, and the flown track is within 100 m
    horizontally and 50 m vertically of home: lat/lon read as degrees (a 1e-7 scale missed
    puts it thousands of km away) and the altitude against the right datum (AMSL against
    the home's AMSL, relative_alt as it is; a datum mixed up is about 590 m off)."""
    path = shared_log(name)
    home = first_fix(path)
    result = replay_logs(
        [path], options=options, mission_path=waypoints(tmp_path / "m.waypoints", home)
    )
    trace = result.passes[0]
    used = result.details["path"]
    assert used["source"].startswith(source), used
    errors = trace.path_errors()
    assert errors is not None and trace.flown is not None
    values = errors.as_mapping()
    assert all(math.isfinite(v) for v in values.values()), values
    flown = trace.flown[np.all(np.isfinite(trace.flown), axis=1)]
    assert flown.shape[0] > 0.9 * trace.n
    assert np.max(np.hypot(flown[:, 0], flown[:, 1])) < 100.0
    assert np.max(np.abs(flown[:, 2])) < 50.0
    print(f"\n{name} {options.window}: {used['source']}; path {values}")
