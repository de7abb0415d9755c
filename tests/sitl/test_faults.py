"""Link faults as configured: seeded per frame, in vehicle time, both directions."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from sitl_harness import M, command, connect, running_sim, wait_for

from sitl import SimOptions
from sitl.faults import LinkFaults
from sitl.scenario import BlackoutConfig, FaultConfig, LatencyConfig, load_scenario
from solo_ilc.configio import ConfigError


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


def _wifi_arrivals(cfg: FaultConfig, seed: int, seconds: float) -> list[tuple[int, int, int]]:
    """(frame number, sent us, delivered us) of a 100 Hz stream, stepped every 1 ms."""
    f = LinkFaults[int](cfg, seed, "out")
    sent: dict[int, int] = {}
    got = []
    for now in range(0, int(seconds * 1e6), 1000):
        if now % 10_000 == 0:
            i = len(sent)
            sent[i] = now
            got += [(x, now) for x in f.apply(0, "ATTITUDE", i, now, None)]
        got += [(x, now) for _, x in f.due(now)]
    return [(i, sent[i], at) for i, at in got]


def test_a_wifi_latency_keeps_frames_in_order_wanders_within_its_bounds_and_stalls() -> None:
    lat = LatencyConfig(min_ms=5.0, max_ms=40.0, change_s=0.2, burst_pct=10.0, burst_ms=30.0)
    cfg = FaultConfig(drop_pct=1.0, latency=lat)
    got = _wifi_arrivals(cfg, 0, 30.0)
    order = [i for i, _, _ in got]
    assert order == sorted(order) and len(set(order)) == len(order)  # in order, once
    assert 0.004 < 1 - len(got) / 3000 < 0.016  # 1 % lost
    delay_ms = np.array([(at - t) / 1000.0 for _, t, at in got])
    assert delay_ms.min() >= 5.0 and np.percentile(delay_ms, 5) < 12.0
    assert np.percentile(delay_ms, 95) > 30.0
    # beyond max_ms only by a stall: held to burst_ms into its slot, then all at once
    late = delay_ms > 40.0 + 1.0
    assert 0 < late.mean() < 0.2
    arrivals = np.array([at for _, _, at in got])
    assert np.max(np.bincount(np.unique(arrivals, return_inverse=True)[1])) >= 3
    # the latency wanders smoothly: consecutive frames differ by far less than the span
    steps = np.abs(np.diff(delay_ms))[~(late[1:] | late[:-1])]
    assert np.percentile(steps, 90) < 3.0
    assert _wifi_arrivals(cfg, 0, 5.0) == got[: len(_wifi_arrivals(cfg, 0, 5.0))]
    assert _wifi_arrivals(cfg, 1, 5.0) != _wifi_arrivals(cfg, 0, 5.0)


def test_the_solo_wifi_scenario_and_a_latency_beside_reordering_faults_is_refused(
    tmp_path: Path,
) -> None:
    wifi = load_scenario("solo-wifi").faults
    assert wifi.latency is not None and wifi.active and wifi.drop_pct == 1.0
    assert (wifi.latency.min_ms, wifi.latency.max_ms) == (5.0, 40.0) and not wifi.jitter_ms
    bad = tmp_path / "bad.yaml"
    bad.write_text("faults:\n  jitter_ms: 10\n  latency: {min_ms: 5, max_ms: 40}\n")
    with pytest.raises(ConfigError, match="latency") as err:
        load_scenario(bad)
    assert "bad.yaml" in str(err.value)
    bad.write_text("faults:\n  latency: {min_ms: 50, max_ms: 40}\n")
    with pytest.raises(ConfigError, match="max_ms"):
        load_scenario(bad)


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
