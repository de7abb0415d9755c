"""Waypoint files: the shipped ones compile; every malformed or unsupported line is refused
with the file, the line and, for a field, the column and the field's name."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest
from mission_files import MISSIONS, Row, speed, wp, wpl_text, yaw_hold

from solo_ilc.mission import MissionError, load_mission

REPO = Path(__file__).resolve().parents[2]

GOOD = wpl_text([wp(0, 0, 10), wp(20, 0, 10), wp(20, 20, 12)])
GOOD_LINES = GOOD.splitlines()


def replace_field(line_no: int, field: int, value: str) -> str:
    lines = list(GOOD_LINES)
    f = lines[line_no - 1].split("\t")
    f[field] = value
    lines[line_no - 1] = "\t".join(f)
    return "\n".join(lines) + "\n"


def column_of(line_no: int, field: int) -> int:
    f = GOOD_LINES[line_no - 1].split("\t")
    return sum(len(x) + 1 for x in f[:field]) + 1


@pytest.mark.parametrize("name", ["circle-climb.waypoints", "figure-eight.waypoints"])
def test_shipped_waypoint_missions_compile_within_solo_limits(name: str) -> None:
    m = load_mission(MISSIONS / name, 0.01)
    assert m.kind == "waypoints"
    assert m.n > 1000
    assert m.home is not None and m.position is not None
    # Dense spline waypoints on a smooth curve: the spline keeps to the legs between them,
    # well inside the 0.5 m margin alone.
    assert m.corridor is not None and m.corridor < 0.5


def test_comments_blank_lines_and_crlf_are_accepted(write_mission: Callable[..., Path]) -> None:
    lines = GOOD.splitlines()
    text = "\r\n".join([lines[0], "# a comment", *lines[1:3], "", *lines[3:]]) + "\r\n"
    m = load_mission(write_mission(text), 0.01)
    assert m.start.north == pytest.approx(0.0, abs=1e-3)
    # Items 1..3 are on lines 4, 5 and 7 once the comment and the blank line are counted.
    assert [p.line for p in m.phases] == [4, 4, 7]


@pytest.mark.parametrize(
    ("line", "field", "value", "message"),
    [
        (3, 8, "abc", "not a number: 'abc'"),
        (3, 4, "nan", "must be finite"),
        (3, 5, "inf", "must be finite"),
        (3, 6, "1e400", "must be finite"),
        (3, 7, "3e9", "out of range"),
        (4, 8, "91.0", "out of range -90..90"),
        (4, 9, "-181.5", "out of range -180..180"),
        (4, 10, "250000", "out of range -100000..100000"),
        (3, 2, "3.0", "not an integer: '3.0'"),
        (3, 1, "2", "must be 0 or 1"),
        (3, 11, "7", "must be 0 or 1"),
        (4, 3, "-4", "out of range 0..65535"),
    ],
)
def test_bad_field_names_line_column_and_field(
    write_mission: Callable[..., Path], line: int, field: int, value: str, message: str
) -> None:
    path = write_mission(replace_field(line, field, value))
    with pytest.raises(MissionError) as err:
        load_mission(path, 0.01)
    text = str(err.value)
    assert text.startswith(str(path))
    assert f"line {line}, column {column_of(line, field)} (field {field + 1}," in text
    assert message in text


@pytest.mark.parametrize(
    ("text", "where", "message"),
    [
        ("", "line 1", "expected the header 'QGC WPL 110'"),
        ("QGC WPL 100\n", "line 1", "expected the header"),
        ("QGC WPL 110\n", "line 1", "no mission items"),
        (GOOD.replace("\t1\n", "\n", 2), "line 2", "expected 12 tab-separated fields"),
        (GOOD.replace("\n2\t0\t3", "\n5\t0\t3"), "line 4", "expected 2, got 5"),
    ],
)
def test_bad_structure_names_the_line(
    write_mission: Callable[..., Path], text: str, where: str, message: str
) -> None:
    path = write_mission(text)
    with pytest.raises(MissionError) as err:
        load_mission(path, 0.01)
    assert f"{path}: {where}" in str(err.value)
    assert message in str(err.value)


def command_row(cmd: int, frame: int = 3) -> Row:
    _, _, p, lat, lon, alt = wp(5, 5, 10)
    return (frame, cmd, p, lat, lon, alt)


@pytest.mark.parametrize(
    ("rows", "line", "message"),
    [
        ([wp(0, 0, 10), command_row(21)], 4, "MAV_CMD_NAV_LAND (21) is not supported in a pass"),
        ([wp(0, 0, 10), command_row(20)], 4, "MAV_CMD_NAV_RETURN_TO_LAUNCH (20) is not supported"),
        ([wp(0, 0, 10), command_row(999)], 4, "command 999 is not a MAVLink command"),
        ([wp(0, 0, 10), command_row(16, frame=10)], 4, "frame 10 (MAV_FRAME_GLOBAL_TERRAIN_ALT)"),
        ([wp(0, 0, 10), command_row(16, frame=1)], 4, "frame 1 (MAV_FRAME_LOCAL_NED)"),
        ([wp(0, 0, 10), wp(10, 0, 10), command_row(22)], 5, "NAV_TAKEOFF is only allowed"),
        ([wp(0, 0, 10), wp(10, 0, 10), yaw_hold(90), wp(10, 9, 10)], 5, "CONDITION_YAW after"),
        (
            [(3, 115, (90, 0, 0, 1), 0, 0, 0), wp(0, 0, 10), wp(9, 0, 10)],
            3,
            "absolute (param4 = 0)",
        ),
        ([(3, 115, (400, 0, 0, 0), 0, 0, 0), wp(0, 0, 10), wp(9, 0, 10)], 3, "[0, 360)"),
        ([wp(0, 0, 10), speed(50), wp(10, 0, 10)], 4, "speed param2 must be in (0, 20] m/s"),
        ([wp(0, 0, 10), speed(3, kind=7), wp(10, 0, 10)], 4, "speed type param1 must be 0..3"),
        ([wp(0, 0, 10), wp(0.01, 0, 10)], 4, "coincides with the previous one at line 3"),
        ([wp(0, 0, 10)], 3, "at least two points"),
        ([wp(0, 0, 10), wp(10, 0, 0.5)], 4, "below the minimum 2 m"),
        ([wp(0, 0, 10), wp(20_000, 0, 10)], 4, "beyond 10000 m"),
        ([wp(0, 0, 10), wp(10, 0, 10, hold=-1)], 4, "hold time param1 must be >= 0"),
        ([wp(0, 0, 10), (3, 16, (0, 0, 0, 0), 0.0, 0.0, 10.0)], 4, "position 0, 0 is not a place"),
    ],
)
def test_unsupported_or_impossible_items_name_the_line(
    write_mission: Callable[..., Path], rows: list[Row], line: int, message: str
) -> None:
    path = write_mission(wpl_text(rows))
    with pytest.raises(MissionError) as err:
        load_mission(path, 0.01)
    assert f"{path}: line {line}" in str(err.value)
    assert message in str(err.value)


def test_home_must_be_a_global_position(write_mission: Callable[..., Path]) -> None:
    text = GOOD.replace("0\t1\t0\t16", "0\t1\t3\t16", 1)
    with pytest.raises(MissionError, match=r"line 2: item 0 must be home"):
        load_mission(write_mission(text), 0.01)


def test_not_utf8_names_the_line(write_mission: Callable[..., Path], tmp_path: Path) -> None:
    p = tmp_path / "bin.waypoints"
    p.write_bytes(GOOD.encode() + b"# \xff\xfe\n")
    with pytest.raises(MissionError, match=r"line 6: not UTF-8"):
        load_mission(p, 0.01)


def test_unknown_suffix_and_missing_file(tmp_path: Path) -> None:
    with pytest.raises(MissionError, match=r"unknown mission type '\.plan'"):
        load_mission(tmp_path / "m.plan", 0.01)
    with pytest.raises(MissionError, match=r"absent\.waypoints: cannot read"):
        load_mission(tmp_path / "absent.waypoints", 0.01)


def test_amsl_frame_is_converted_relative_to_home(write_mission: Callable[..., Path]) -> None:
    _, _, p, lat, lon, _ = wp(30, 0, 10)
    text = wpl_text([wp(0, 0, 10), (0, 16, p, lat, lon, 584.0 + 15.0)])
    m = load_mission(write_mission(text), 0.01)
    assert m.position is not None
    assert -m.position[-1, 2] == pytest.approx(15.0, abs=1e-6)
    assert m.position[-1, 0] == pytest.approx(30.0, abs=2e-3)


def test_a_mavlink2_client_set_up_after_mavutil_loaded_does_not_break_parsing(
    tmp_path: Path,
) -> None:
    """mavwp picks MISSION_ITEM's arguments by the MAVLINK20 variable but builds it with the
    dialect mavutil loaded; a MAVLink 2 client in the same process that sets the variable
    late (tests/intrusion's does) broke every mission load in a fresh process."""
    script = (
        "import os\n"
        "from pymavlink import mavutil\n"
        "os.environ['MAVLINK20'] = '1'\n"
        "from solo_ilc.mission import MissionLimits, load_mission\n"
        f"m = load_mission({str(REPO / 'missions' / 'figure-eight.waypoints')!r}, 0.01,"
        " MissionLimits.unchecked(89.0))\n"
        "print(m.n, os.environ['MAVLINK20'], mavutil.mavlink.WIRE_PROTOCOL_VERSION)\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", script], check=False, capture_output=True, text=True, cwd=REPO
    )
    assert done.returncode == 0, done.stderr[-2000:]
    n, env, wire = done.stdout.split()
    assert int(n) > 1000 and (env, wire) == ("1", "1.0")  # the variable is put back
