"""The start-up, stream, ack and GUID_TIMEOUT rows of docs/conformance.md: the measurement
``sitl.conformance.timing`` makes on ArduCopter 4.7's SITL, made on ``solo-sitl --scenario
boot --lockstep`` (its own process, a real socket on 127.0.0.1, a pymavlink client) and
held to the SITL's numbers (``sitl/conformance/arducopter_timing.json``, measured with the
ArduPilot binary, which CI does not have) within each row's tolerance.
"""

from __future__ import annotations

import copy
from typing import Any

import pytest

from sitl.conformance.ours import solo_sitl
from sitl.conformance.timing import record
from sitl.conformance.timing_rows import TimingRow, load_sitl, sitl_runs, timing_rows

SITL = load_sitl()
KEYS = [row.key for row in timing_rows(SITL, SITL)]
HELD = [row.key for row in timing_rows(SITL, SITL) if row.held]
# the rows docs/conformance.md explains instead of holding
EXPLAINED = {
    "SYS_STATUS pre-arm bit healthy, s",
    "all messages by default, per s",
    "SET_MODE acked (of changes)",
    "take-off to 9.5 m, s after the ack",
    *(
        f"{name}, max ms"
        for name in (
            "SET_MODE to HEARTBEAT",
            "DO_SET_MODE to HEARTBEAT",
            "DO_SET_MODE to COMMAND_ACK",
            "arm refused: COMMAND_ACK",
        )
    ),
}


@pytest.fixture(scope="module")
def ours() -> dict[str, TimingRow]:
    with solo_sitl() as endpoint:
        got = record(endpoint)
    return {row.key: row for row in timing_rows(SITL, got)}


@pytest.mark.parametrize("key", HELD)
def test_the_simulator_keeps_the_sitls_timing(ours: dict[str, TimingRow], key: str) -> None:
    row = ours[key]
    assert row.ok, f"{key}: SITL {row.sitl}, ours {row.ours}; held: {row.rule}"


def test_only_the_documented_rows_are_explained() -> None:
    assert set(KEYS) - set(HELD) == EXPLAINED


def _with(doc: dict[str, Any], path: str, value: Any) -> dict[str, Any]:
    out = copy.deepcopy(doc)
    node = out
    *parents, leaf = path.split("/")
    for p in parents:
        node = node[p]
    node[leaf] = value
    return out


@pytest.mark.parametrize(
    ("path", "value", "key"),
    [
        # the boot as the simulator had it before: ready at 25 s
        ("arming/first_arm_s", 25.0, "first arm in GUIDED, s after boot"),
        ("guided_timeout/modes_after", [4, 9], "targets stop: modes after"),
        ("guided_timeout/target_lets_go_ms", 3100.0,
         "targets stop: shaped target lets go, ms after the last"),
        ("mode_changes/DO_SET_MODE/heartbeat_ms/median", 30.0,
         "DO_SET_MODE to HEARTBEAT, median ms"),
        ("attitude_rates/interval 100/hz", 95.0, "ATTITUDE asked interval 100 Hz: Hz"),
    ],
)  # fmt: skip
def test_a_row_off_its_tolerance_is_caught(path: str, value: Any, key: str) -> None:
    rows = {row.key: row for row in timing_rows(SITL, _with(SITL, path, value))}
    assert not rows[key].ok
    assert all(row.ok for k, row in rows.items() if k != key)


def test_a_reason_the_sitl_never_gave_is_caught() -> None:
    reasons = SITL["statustext"]["reasons"] | {"System not initialised": SITL["arming"]}
    rows = {r.key: r for r in timing_rows(SITL, _with(SITL, "statustext/reasons", reasons))}
    assert not rows["pre-arm reasons in GUIDED (Arm:/PreArm:)"].ok


@pytest.mark.parametrize("run", range(1, sitl_runs()))
def test_the_sitls_repeats_keep_every_row(run: int) -> None:
    """The tolerances are not tighter than the SITL's own run-to-run spread."""
    bad = [row for row in timing_rows(SITL, load_sitl(run)) if not row.ok]
    assert not bad, [(r.key, r.sitl, r.ours) for r in bad]
