"""The safety trips of tests/service/test_pass_safety.py, on ArduPilot's own SITL (issue 11,
part 4): someone else acts during a pass and ``fly`` ends it at once, as it does on the
bundled simulator.

- a second GCS (its own link, SERIAL1) sets LOITER: the pass ends as ``mode_change``, the
  run stops (exit 1) and LOITER, a hands-off mode, is left to whoever chose it;
- a second GCS force-disarms: ``disarmed`` within 0.1 s (ArduCopter tells a disarm in
  its next heartbeat only, which fly asks for at 10 Hz), exit 1, nothing commanded after;
- fly's ATTITUDE stream stops (a MAVProxy in fly's path asks the vehicle to stop it on
  that link): ``link_lost`` after link_loss_s of silence, fly asks for its rate again,
  commands the safe mode once the stream is back and flies the pass again.

Everything fly sent and received, the whole run, is read from the relay fly connects
through (trip_relay.py, in the SITL's namespace); the pass itself from its log (the
repo's iteration reader). Runs only with ``ARDUPILOT_SITL`` (skipped, saying so,
without); real time, about 2.5 minutes a case.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import pytest
from pymavlink.dialects.v20 import ardupilotmega
from sitl_peer import SitlFlight, fly_on_sitl, needs_sitl
from trip_relay import RELAY_PORT

from solo_ilc.log import read_iteration_log
from solo_ilc.service.bench import sine_profile

pytestmark = [needs_sitl(), pytest.mark.slow, pytest.mark.timeout(900)]
M = ardupilotmega
TRIGGER_MS = 1500  # vehicle time into the pass when the trip happens (TRIGGER_K's 1.5 s)
LOITER = 5  # COPTER_MODE_LOITER
RELAY = Path(__file__).with_name("trip_relay.py")


def _trip(tmp_path: Path, action: str, iterations: int = 1) -> tuple[SitlFlight, list[Row]]:
    """A short sine (8 s, stock copter defaults: the Solo tune is refused on pitch, see
    test_fly_ardupilot) flown through the relay, which trips ``action`` 1.5 s in."""
    mission = sine_profile(tmp_path, 8.0, "trip-sine")
    record = tmp_path / "wire.jsonl"
    flight = fly_on_sitl(
        tmp_path, mission, iterations, solo=False, timeout_s=800.0,
        connect=f"tcp:127.0.0.1:{RELAY_PORT}",
        beside=[sys.executable, str(RELAY), action, str(record), "--after-ms", str(TRIGGER_MS)],
    )  # fmt: skip
    rows = [Row(json.loads(line)) for line in record.read_text().splitlines()]
    return flight, rows


class Row(dict[str, Any]):
    def of(self, side: str, direction: str, kind: str) -> bool:
        return (self.get("side"), self.get("dir"), self.get("type")) == (side, direction, kind)

    @property
    def f(self) -> dict[str, Any]:
        return dict(self["fields"])


def _index(rows: list[Row], pred: Any, start: int = 0) -> int:
    for i in range(start, len(rows)):
        if pred(rows[i]):
            return i
    raise AssertionError("no such frame on the wire")


def _marker(value: int | None) -> Any:
    """fly's ILC_PASS marker: a pass start (value None: any >= 0) or its end (-1)."""

    def pred(r: Row) -> bool:
        if not r.of("fly", "out", "NAMED_VALUE_INT") or r.f["name"] != "ILC_PASS":
            return False
        return bool(r.f["value"] >= 0) if value is None else r.f["value"] == value

    return pred


def _vehicle_heartbeat(r: Row) -> bool:
    return r.of("fly", "in", "HEARTBEAT") and r["src"] == 1


def _from_vehicle(m: Any, kind: str) -> bool:
    """A ``kind`` frame of the vehicle's own (ArduPilot forwards the second GCS's heartbeats
    to fly's link too)."""
    return bool(m.get_type() == kind and m.get_srcSystem() == 1 and m.get_srcComponent() == 1)


def _targets(rows: list[Row], start: int = 0, stop: int | None = None) -> list[Row]:
    return [r for r in rows[start:stop] if r.of("fly", "out", "SET_ATTITUDE_TARGET")]


def _commands(rows: list[Row], start: int, command: int) -> list[dict[str, Any]]:
    return [
        r.f for r in rows[start:]
        if r.of("fly", "out", "COMMAND_LONG") and r.f["command"] == command
    ]  # fmt: skip


def _modes_commanded(rows: list[Row], start: int) -> list[int]:
    return [int(c["param2"]) for c in _commands(rows, start, M.MAV_CMD_DO_SET_MODE)]


def _ends_in_the_same_read(log_path: str, what: Any) -> None:
    """In the pass log's raw frames (wire order; the frames of one read share its log
    time): the end marker went out in the read that brought ``what`` (a vehicle frame),
    no target before it."""
    parser = M.MAVLink(None)  # as parse_raw_frames, keeping each frame's log time
    parser.robust_parsing = True
    flat = [
        (f, m) for f in read_iteration_log(log_path).raw for m in parser.parse_buffer(f.data) or []
    ]
    i = next(n for n, (f, m) in enumerate(flat) if f.direction == "in" and what(m))
    end = next(
        n for n, (f, m) in enumerate(flat[i:], i)
        if f.direction == "out" and m.get_type() == "NAMED_VALUE_INT" and m.value == -1
    )  # fmt: skip
    between = flat[i:end]
    assert all(f.log_time == flat[i][0].log_time for f, _ in between if f.direction == "in"), (
        "the end marker at once, in the read that brought the trip"
    )
    assert not [m for f, m in between if m.get_type() == "SET_ATTITUDE_TARGET"]


def _one_abort(log_path: str, end: str) -> Any:
    log = read_iteration_log(log_path, decode_mavlink=False)
    assert log.outcome is not None and log.outcome["outcome"] == "aborted"
    aborts = [e for e in log.events if e.kind == "abort"]
    assert len(aborts) == 1 and aborts[0].data["end"] == end
    return log


def test_a_mode_change_from_a_second_gcs_ends_the_pass_at_once(tmp_path: Path) -> None:
    flight, rows = _trip(tmp_path, "mode:LOITER")
    doc = flight.doc
    assert doc is not None, flight.stderr[-3000:]
    (p,) = doc["passes"]
    assert (p["outcome"], p["kind"]) == ("aborted", "mode_change") and "LOITER" in p["reason"]
    assert flight.returncode == 1 and doc["exit_code"] == 1 and "aborted" in doc["stopped"]
    start = _index(rows, _marker(None))
    trip = _index(rows, lambda r: r.get("event") == "trip", start)
    i = _index(rows, lambda r: _vehicle_heartbeat(r) and r.f["custom_mode"] == LOITER, trip)
    end = _index(rows, _marker(-1), start)
    assert end > i and _targets(rows, start, trip), "the pass flew until the trip"
    # fly's own wire order (its log) from the heartbeat to the end marker, the relay's
    # (exact for what fly sends) after it
    _ends_in_the_same_read(
        p["log"], lambda m: _from_vehicle(m, "HEARTBEAT") and m.custom_mode == LOITER
    )
    assert not _targets(rows, end), "a target went out after the mode changed"
    assert _modes_commanded(rows, end) == [], "LOITER is the pilot's: left alone"
    # and it stayed LOITER, armed, to the end of the run and after (the second GCS's view)
    theirs = [r.f for r in rows[i:] if r.of("gcs", "in", "HEARTBEAT") and r["src"] == 1]
    assert theirs and all(h["custom_mode"] == LOITER for h in theirs)
    assert all(h["base_mode"] & M.MAV_MODE_FLAG_SAFETY_ARMED for h in theirs)
    log = _one_abort(p["log"], "mode_change")
    assert any(e.kind == "mode_change" and e.data.get("mode") == "LOITER" for e in log.events)


def test_a_disarm_from_a_second_gcs_ends_the_pass_at_once(tmp_path: Path) -> None:
    flight, rows = _trip(tmp_path, "disarm")
    doc = flight.doc
    assert doc is not None, flight.stderr[-3000:]
    (p,) = doc["passes"]
    assert (p["outcome"], p["kind"]) == ("aborted", "disarmed"), p["reason"]
    assert flight.returncode == 1 and doc["exit_code"] == 1 and "aborted" in doc["stopped"]
    armed = M.MAV_MODE_FLAG_SAFETY_ARMED
    start = _index(rows, _marker(None))
    trip = _index(rows, lambda r: r.get("event") == "trip", start)
    i = _index(rows, lambda r: _vehicle_heartbeat(r) and not r.f["base_mode"] & armed, trip)
    end = _index(rows, _marker(-1), start)
    assert end > i and _targets(rows, start, trip), "the pass flew until the trip"
    # ArduCopter tells a disarm only in its next heartbeat (a mode change at once), which
    # fly asks for at 10 Hz: the pass ends within that period of the disarm, not 1 s on
    assert rows[end]["t"] - rows[trip]["t"] <= 0.1 + 0.02
    _ends_in_the_same_read(
        p["log"], lambda m: _from_vehicle(m, "HEARTBEAT") and not m.base_mode & armed
    )
    assert not _targets(rows, end), "a target went out after the vehicle disarmed"
    assert _modes_commanded(rows, end) == [], "nothing to command on a disarmed vehicle"
    assert not _commands(rows, end, M.MAV_CMD_COMPONENT_ARM_DISARM)
    _one_abort(p["log"], "disarmed")


def test_the_attitude_stream_stopping_mid_pass_ends_it_then_the_pass_flies_again(
    tmp_path: Path,
) -> None:
    flight, rows = _trip(tmp_path, "stream", iterations=2)
    doc = flight.doc
    assert doc is not None, flight.stderr[-3000:]
    first, second = doc["passes"]
    assert (first["outcome"], first["kind"]) == ("aborted", "link_lost"), first["reason"]
    assert "no ATTITUDE for" in first["reason"]
    assert (second["outcome"], second["iteration"]) == ("completed", first["iteration"])
    assert second["log"].endswith("-retry1.mcap") and second["learned"] is not None
    assert first["learned"] is None, "an aborted pass is not learned from"
    assert flight.returncode == 0 and doc["exit_code"] == 0
    start = _index(rows, _marker(None))
    trip = _index(rows, lambda r: r.get("event") == "trip", start)
    end = _index(rows, _marker(-1), trip)
    attitude = [n for n in range(end) if rows[n].of("fly", "in", "ATTITUDE")]
    silence = attitude[-1]
    # the request took: nothing came for the watchdog's link_loss_s (0.3 s), not less
    assert rows[end]["t"] - rows[silence]["t"] >= 0.3
    # and took at once: the last ATTITUDE came no later than one period after the request
    assert rows[silence]["t"] - rows[trip]["t"] < 0.02, "stopped at once"
    # every sample that came was answered, then nothing
    flown = _targets(rows, start, end)
    assert first["samples"] == len(flown)
    assert flown[-1].f["time_boot_ms"] == rows[silence]["time_boot_ms"]
    # fly noticed the rate and asked for it again; ATTITUDE came back only after that
    again = _index(
        rows,
        lambda r: (
            r.of("fly", "out", "COMMAND_LONG")
            and r.f["command"] == M.MAV_CMD_SET_MESSAGE_INTERVAL
            and r.f["param1"] == M.MAVLINK_MSG_ID_ATTITUDE
        ),
        trip,
    )
    assert rows[again].f["param2"] == 10_000
    back = _index(rows, lambda r: r.of("fly", "in", "ATTITUDE"), silence + 1)
    assert back > again
    restart = _index(rows, _marker(None), end)
    assert not _targets(rows, end, restart), "targets between the passes"
    assert _modes_commanded(rows, end)[:1] == [LOITER], "safe mode once back"
    assert rows[restart]["fields"]["value"] == first["iteration"]
    log = _one_abort(first["log"], "link_lost")
    assert [e.data["end"] for e in log.events if e.kind == "abort"] == ["link_lost"]
