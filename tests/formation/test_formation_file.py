"""The formation file: what loads, what is refused (naming the file and the key), and the
separation of the planned paths refused before anything starts, through the CLI."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from solo_ilc.cli import main
from solo_ilc.configio import ConfigError
from solo_ilc.formation.spec import load_formation
from solo_ilc.mission import MissionLimits, load_mission

REPO = Path(__file__).resolve().parents[2]
LEG = Path(__file__).resolve().parent / "leg.waypoints"
SHIPPED = REPO / "missions" / "formation-figure-eight.yaml"


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "formation.yaml"
    p.write_text(text)
    return p


def test_the_shipped_formation_loads_with_its_members_and_their_differences() -> None:
    f = load_formation(SHIPPED)
    assert [m.name for m in f.members] == ["A", "B", "C"]
    assert [m.sysid for m in f.members] == [1, 2, 3]
    assert [m.offset.east for m in f.members] == [-6.0, 0.0, 6.0]
    assert f.mission == SHIPPED.parent / "figure-eight.waypoints"
    assert f.members[1].simulator.overrides["airframe"]["drag"] == 0.32
    assert f.min_separation_m == 4.0


@pytest.mark.parametrize(
    ("body", "key", "words"),
    [
        ("vehicles: []\n", "vehicles", "at least one vehicle"),
        ("vehicles: [{name: A}, {name: A}]\n", "vehicles[1].name", "used twice"),
        ("vehicles: [{name: 'a b'}]\n", "vehicles[0].name", "letters, digits"),
        ("vehicles: [{name: A, offest: {}}]\n", "vehicles[0].offest", "unknown key"),
        ("vehicles: [{name: A, offset: {east: .nan}}]\n", "vehicles[0].offset.east", "finite"),
        ("vehicles: [{name: A, sysid: 0}]\n", "vehicles[0].sysid", ">= 1"),
        ("min_separation_m: 0\nvehicles: [{name: A}]\n", "min_separation_m", "> 0"),
        (
            "vehicles: [{name: A, connect: 'tcp:1.2.3.4:5760'}, "
            "{name: B, connect: 'tcp:1.2.3.4:5760'}]\n",
            "vehicles[1].sysid",
            "another member's vehicle",
        ),
        (
            "vehicles: [{name: A, simulator: {overrides: {airframe: {drag: -1}}}}]\n",
            "vehicles[0].simulator.overrides.airframe.drag",
            ">= 0",
        ),
        (
            "vehicles: [{name: A, simulator: {overrides: {home: {lat: 1}}}}]\n",
            "vehicles[0].simulator.overrides.home",
            "set by the formation",
        ),
        ("mission: nowhere.waypoints\nvehicles: [{name: A}]\n", "mission", "no such file"),
        ("vehicles: [{name: A, config: none.yaml}]\n", "vehicles[0].config", "no such file"),
    ],
)
def test_a_bad_formation_file_names_the_file_and_the_key(
    tmp_path: Path, body: str, key: str, words: str
) -> None:
    path = _write(tmp_path, body)
    with pytest.raises(ConfigError) as err:
        load_formation(path)
    assert err.value.file == str(path)
    assert err.value.key == key
    assert words in err.value.message


def test_plans_closer_than_the_minimum_are_refused_before_any_simulator_starts(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _write(
        tmp_path,
        f"mission: {LEG}\nmin_separation_m: 4.0\nvehicles:\n"
        "  - {name: A, sysid: 1, offset: {east: -1.5}}\n"
        "  - {name: B, sysid: 2, offset: {east: 1.5}}\n",
    )
    run = tmp_path / "run"
    code = main(["fly", "--formation", str(path), "--run", str(run), "--no-plot"])
    err = capsys.readouterr().err
    assert code == 2
    assert f"{path}: vehicles: refused before flight: A and B are planned 3.00 m apart" in err
    assert "at t 0.00 s (formation.min_separation_m 4 m)" in err
    assert not run.exists(), "nothing was started or written"


def test_the_separation_is_measured_in_three_dimensions(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """B 1 m east of A and 1 m above it is 1.41 m away, under a 2 m minimum."""
    path = _write(
        tmp_path,
        f"mission: {LEG}\nmin_separation_m: 2.0\nvehicles:\n"
        "  - {name: A, sysid: 1}\n"
        "  - {name: B, sysid: 2, offset: {east: 1.0, up: 1.0}}\n",
    )
    code = main(["fly", "--formation", str(path), "--run", str(tmp_path / "r"), "--no-plot"])
    assert code == 2
    assert "A and B are planned 1.41 m apart at t 0.00 s" in capsys.readouterr().err


def test_a_real_fleet_without_a_meeting_point_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """An attitude profile has no home: real vehicles' frames could not be placed in one."""
    path = _write(
        tmp_path,
        f"mission: {REPO / 'missions' / 'solo-sine.yaml'}\nvehicles:\n"
        "  - {name: A, sysid: 1, connect: 'tcp:127.0.0.1:1'}\n",
    )
    code = main(["fly", "--formation", str(path), "--run", str(tmp_path / "r"), "--no-plot"])
    assert code == 2
    assert f"{path}: origin: required" in capsys.readouterr().err


def test_a_member_slot_is_the_mission_moved_and_turned() -> None:
    m = load_mission(LEG, 0.01, MissionLimits.unchecked(89.0)).anchored(0.0)
    assert m.position is not None and m.acceleration is not None
    s = m.shifted(2.0, -3.0, 1.5, math.radians(90.0))
    assert s.position is not None
    np.testing.assert_allclose(s.position - m.position, np.tile([2.0, -3.0, -1.5], (m.n, 1)))
    assert (s.start.north, s.start.east) == (m.start.north + 2.0, m.start.east - 3.0)
    assert s.start.altitude == m.start.altitude + 1.5
    np.testing.assert_allclose(s.reference.x1d[:, 2], m.reference.x1d[:, 2] + math.pi / 2)
    # speeding up north while facing east (north is to the left): a roll to the left now,
    # as much as the nose-down pitch it was facing north
    k = int(np.argmax(np.abs(m.reference.x1d[:, 1])))
    assert abs(m.reference.x1d[k, 0]) < 1e-9 < abs(m.reference.x1d[k, 1])
    np.testing.assert_allclose(s.reference.x1d[k, 0], m.reference.x1d[k, 1], atol=1e-12)
    assert abs(s.reference.x1d[k, 1]) < 1e-9
    assert s.digest != m.digest and s.run_digest == s.digest
    assert m.shifted(0.0, 0.0, 0.0, 0.0) is m


def test_repeated_connect_gives_the_members_their_links_in_the_files_order(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from solo_ilc.formation.command import with_connections  # noqa: PLC0415

    f = load_formation(SHIPPED)
    linked = with_connections(f, ["tcp:10.0.0.1:5760", "udpin:0.0.0.0:14551", "tcp:10.0.0.3:5760"])
    assert [m.connect for m in linked.members] == [
        "tcp:10.0.0.1:5760", "udpin:0.0.0.0:14551", "tcp:10.0.0.3:5760",
    ]  # fmt: skip
    assert [m.offset for m in linked.members] == [m.offset for m in f.members]
    assert with_connections(f, None) is f
    code = main(["fly", "--formation", str(SHIPPED), "--connect", "tcp:127.0.0.1:1",
                 "--run", str(tmp_path / "r")])  # fmt: skip
    assert code == 2
    assert "--connect: 1 given for the formation's 3 members" in capsys.readouterr().err
    code = main(["fly", "--connect", "tcp:127.0.0.1:1", "--connect", "tcp:127.0.0.1:2"])
    assert code == 2 and "one --connect for one vehicle" in capsys.readouterr().err
    # one link may carry several vehicles (a router), not one vehicle twice
    assert len({m.connect for m in with_connections(f, ["tcp:10.0.0.1:5760"] * 3).members}) == 1
    body = "vehicles: [{name: A}, {name: B, offset: {east: 9}}]\n"  # both sysid 1
    twins = load_formation(_write(tmp_path, body))
    with pytest.raises(ConfigError, match="another member's vehicle"):
        with_connections(twins, ["tcp:10.0.0.1:5760"] * 2)
