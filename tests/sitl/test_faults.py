"""Link faults as configured: seeded per frame, in vehicle time, both directions."""

from __future__ import annotations

from pathlib import Path

import pytest
from sitl_harness import M, command, connect, running_sim, wait_for

from sitl import SimOptions
from sitl.faults import LinkFaults
from sitl.scenario import BlackoutConfig, FaultConfig


def run(faults: LinkFaults[bytes], frames: int, now_us: int = 0) -> list[bytes]:
    out = []
    for i in range(frames):
        out += faults.apply(0, "ATTITUDE", i.to_bytes(4, "little") * 4, now_us, None, corrupt=True)
    return out


def test_drop_rate_is_seeded_and_near_the_configured_percentage() -> None:
    cfg = FaultConfig(drop_pct=20.0)
    a, b, other = (LinkFaults[bytes](cfg, seed, "out") for seed in (1, 1, 2))
    got_a, got_b, got_other = run(a, 5000), run(b, 5000), run(other, 5000)
    assert got_a == got_b != got_other
    assert 0.18 < 1 - len(got_a) / 5000 < 0.22
    assert a.counts["dropped"] == 5000 - len(got_a)


def test_delay_jitter_reorder_duplicate_and_corruption() -> None:
    f = LinkFaults[bytes](FaultConfig(delay_ms=50.0, jitter_ms=10.0), 0, "out")
    assert run(f, 10) == []
    assert f.due(49_999) == []
    due = f.due(60_000)
    assert len(due) == 10
    dup = LinkFaults[bytes](FaultConfig(duplicate_pct=100.0), 0, "out")
    assert len(run(dup, 10)) == 20
    reo = LinkFaults[bytes](FaultConfig(reorder_pct=50.0, reorder_ms=20.0), 0, "out")
    now = run(reo, 100)
    held = [frame for _, frame in reo.due(20_000)]
    assert now and held and len(now) + len(held) == 100
    assert int.from_bytes(held[0][:4], "little") < int.from_bytes(now[-1][:4], "little")
    bad = LinkFaults[bytes](FaultConfig(corrupt_pct=100.0), 0, "out")
    frame = bytes(range(40))
    out = bad.apply(0, "ATTITUDE", frame, 0, None, corrupt=True)[0]
    assert len(out) == len(frame) and sum(x != y for x, y in zip(out, frame, strict=True)) == 1
    only = LinkFaults[bytes](FaultConfig(drop_pct=100.0, messages=("ATTITUDE",)), 0, "out")
    assert only.apply(0, "HEARTBEAT", b"hb", 0, None) == [b"hb"]
    assert only.apply(0, "ATTITUDE", b"at", 0, None) == []


def test_blackout_in_pass_time_and_direction() -> None:
    cfg = FaultConfig(direction="in", blackout=BlackoutConfig(start=5.0, duration=2.0))
    inbound = LinkFaults[str](cfg, 0, "in")
    outbound = LinkFaults[str](cfg, 0, "out")
    assert not outbound.enabled
    assert inbound.apply(0, "X", "m", 0, None) == ["m"]  # no pass, no pass clock
    assert inbound.apply(0, "X", "m", 0, 4.99) == ["m"]
    assert inbound.apply(0, "X", "m", 0, 5.0) == []
    assert inbound.apply(0, "X", "m", 0, 6.99) == []
    assert inbound.apply(0, "X", "m", 0, 7.0) == ["m"]


@pytest.mark.parametrize("seed", [3])
def test_lossy_link_end_to_end(tmp_path: Path, seed: int) -> None:
    scenario = tmp_path / "lossy.yaml"
    scenario.write_text(
        "faults:\n  direction: out\n  drop_pct: 20\n  duplicate_pct: 10\n  messages: [ATTITUDE]\n"
    )
    with running_sim(SimOptions(scenario=scenario, lockstep=True, seed=seed)) as sim:
        c = connect(sim.tcp_port)
        c.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        command(c, M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE, 10_000)
        command(c, M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_SYSTEM_TIME, 10_000)
        first = wait_for(c, "SYSTEM_TIME").time_boot_ms
        seen: list[int] = []
        while True:
            m = wait_for(c, ["ATTITUDE", "SYSTEM_TIME"])
            if m.get_type() == "SYSTEM_TIME":
                if m.time_boot_ms >= first + 5_000:
                    break
            elif m.time_boot_ms > first:
                seen.append(m.time_boot_ms)
        stats = sim.stats()
    samples = 500 - 1
    unique = set(seen)
    assert 0.15 < 1 - len(unique) / samples < 0.25
    assert len(seen) - len(unique) > 0  # duplicates arrived
    assert stats["fault_out_dropped"] >= samples - len(unique)
