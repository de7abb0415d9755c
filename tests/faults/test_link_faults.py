"""Faults on the link (issue 6), each on the real simulator's fault injection over real TCP,
checked from both ends: the pass log's raw frames (every target sent, against every
ATTITUDE received), its events and outcome, and the simulator's own record in vehicle
time (the longest it flew attitude control without a target; GUID_TIMEOUT fallbacks).

What is designed to happen, and why, is in docs/robustness.md: loss, jitter, duplication
and reordering finish the pass with the lost or late samples as gaps (never answered late,
never twice); a 2 s blackout ends it as link_lost 0.3 s in, and the safe mode is commanded
once the link is back.
"""

from __future__ import annotations

import itertools
import re
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from fault_harness import (
    FaultRun,
    TargetCheck,
    check_targets,
    fly_faulty,
    read_wire,
    summary,
    write_config,
    write_scenario,
)

from solo_ilc.link.copter_modes import mode_number
from solo_ilc.log import IterationLog, read_iteration_log
from solo_ilc.service.runner import RunHooks

pytestmark = pytest.mark.slow
REPO = Path(__file__).resolve().parents[2]
DT = 0.01
GUID_TIMEOUT_MS = 3000  # the simulator's default, ArduCopter's
LINK_LOSS_MS = 300  # safety.link_loss_s: what the service allows itself
# A lossy link is flown configured for one (docs/robustness.md has the odds): with the
# default three attempts a parameter read or command fails with probability
# (1 - (1 - p)^2)^3 (p lost each way: 0.1 % at 5 %, 4.7 % at 20 %, and preflight makes
# ~35 of them), and three lost heartbeats in a row (p^3 a second) count as a lost vehicle.
POOR_LINK = {"param_attempts": 10, "command_attempts": 10, "heartbeat_timeout_s": 6.0}


def _vehicle_side(run: FaultRun, within_ms: int = GUID_TIMEOUT_MS) -> dict[str, Any]:
    """The simulator never fell back on GUID_TIMEOUT, and its longest time in attitude
    control without a target was below ``within_ms`` (at most GUID_TIMEOUT)."""
    stats = run.sim_stats
    assert stats.get("guided_timeouts", 0) == 0 and not run.sim_event("guided_timeout")
    assert stats.get("target_gap_max_ms", 0) < within_ms  # counters at 0 are left out
    return stats


def _gaps_are_the_missing_samples(log: IterationLog, n: int) -> int:
    """Every sample not flown is in exactly one gap event, and the outcome counts them."""
    k = log.samples.k
    assert np.all(np.diff(k) > 0), "samples in order, none twice"
    missing = sorted(set(range(n)) - set(k.tolist()))
    covered: list[int] = []
    for e in log.events:
        if e.kind == "gap":
            covered += range(e.data["first"], e.data["first"] + e.data["count"])
    assert covered == missing, "a lost tail is a gap too"
    assert log.outcome is not None and log.outcome["samples"] == len(k)
    # the outcome's own count is of the span it flew, first_k .. last_k
    assert log.outcome["missing"] == sum(m < int(k[-1]) for m in missing)
    assert int(k[-1]) + 1 <= n
    return len(missing)


def _completed_with_gaps(run: FaultRun, n: int) -> tuple[IterationLog, int]:
    (p,) = run.report.passes
    assert (p.outcome, p.kind) == ("completed", "completed"), p.reason
    log = read_iteration_log(p.log)
    assert log.complete and log.outcome is not None and log.outcome["outcome"] == "completed"
    missing = _gaps_are_the_missing_samples(log, n)
    # the pass ends at its last sample, or when a later one shows the last was lost:
    # either way every sample of the pass is flown or missing
    assert p.missing == missing and p.samples + missing == n
    assert log.outcome["last_k"] >= n - 5
    return log, missing


@dataclass
class Thinned:
    """A pass flown through a fault that only thins or shuffles the stream."""

    run: FaultRun
    missing: int  # samples of the pass not flown
    wire: TargetCheck
    arrivals: list[int]  # time_boot_ms of every ATTITUDE received, in arrival order
    stats: dict[str, Any]  # the simulator's


def _fly_through(
    tmp_path: Path, case: str, faults: dict[str, Any], link: dict[str, float] | None = None
) -> Thinned:
    """Completes with gaps; every target checked; the vehicle never waited link_loss_s."""
    scenario = write_scenario(tmp_path, case.replace(" ", "-"), faults)
    run = fly_faulty(tmp_path, scenario, config=write_config(tmp_path, link=link or {}))
    log, missing = _completed_with_gaps(run, 500)
    frames = read_wire(log.path)
    wire = check_targets(frames)
    assert wire.targets == 500 - missing, "one target per sample flown, none other"
    stats = _vehicle_side(run, LINK_LOSS_MS)
    summary(case, run, run.report.passes[0], wire)
    arrivals = [int(w.msg.time_boot_ms) for w in frames if w.msg.get_type() == "ATTITUDE"]
    return Thinned(run, missing, wire, arrivals, stats)


@pytest.mark.parametrize("loss_pct", [5.0, 20.0])
def test_packet_loss_finishes_the_pass_with_the_lost_samples_as_gaps(
    tmp_path: Path, loss_pct: float
) -> None:
    t = _fly_through(tmp_path, f"loss {loss_pct:g} %", {"drop_pct": loss_pct}, POOR_LINK)
    # ATTITUDE lost on its way out is most of the gaps; the rest were too late to answer
    assert 0.5 * loss_pct < 100.0 * t.missing / 500 < 2.0 * loss_pct
    assert t.stats["fault_out_dropped"] > 0 and t.stats["fault_in_dropped"] > 0


def test_jitter_of_50_ms_finishes_the_pass_answering_only_samples_in_time(tmp_path: Path) -> None:
    t = _fly_through(tmp_path, "jitter 0-50 ms", {"jitter_ms": 50.0})
    overtaken = sum(b < a for a, b in itertools.pairwise(t.arrivals))
    assert overtaken > 50, "0-50 ms of independent delay per frame reorders the stream"
    assert t.missing > 0 and t.wire.max_lag_ms <= 50


def test_duplicated_frames_are_answered_once(tmp_path: Path) -> None:
    t = _fly_through(tmp_path, "duplicate 10 %", {"duplicate_pct": 10.0})
    assert t.missing == 0, "a duplicate loses nothing, and is answered once (checked)"
    assert len(t.arrivals) - len(set(t.arrivals)) > 20, "duplicates reached the service"
    assert t.stats["fault_in_duplicated"] > 0  # and the vehicle got some targets twice


def test_reordered_frames_are_not_answered_late(tmp_path: Path) -> None:
    t = _fly_through(tmp_path, "reorder 10 %", {"reorder_pct": 10.0})
    # a frame held back 20 ms arrives after two newer samples: it is a gap, not answered
    late = {b for a, b in itertools.pairwise(t.arrivals) if b < a}
    assert late and not late & set(t.wire.answered)
    assert t.missing > 0


def test_a_2_s_blackout_mid_pass_ends_it_as_link_lost_and_the_safe_mode_follows(
    tmp_path: Path,
) -> None:
    # the shipped scenario: the link dead both ways from 5 s to 7 s of every pass
    scenario = REPO / "config" / "scenarios" / "blackout.yaml"
    run = fly_faulty(tmp_path, scenario, duration=8.0)
    (p,) = run.report.passes
    assert (p.outcome, p.kind) == ("aborted", "link_lost")
    # the run may go on after a link loss, but one that ends on it did not fly what it
    # was asked to: exit 1, saying so
    assert run.report.exit_code == 1 and "the last aborted (link_lost)" in run.report.stopped
    silent = float(re.search(r"no ATTITUDE for ([0-9.]+) s", p.reason).group(1))  # type: ignore[union-attr]
    assert 0.3 <= silent < 0.4, "the watchdog: link_loss_s of silence, not less"
    assert p.learned is None and not (run.run_dir / "feedforward-0001.npz").exists()
    log = read_iteration_log(p.log)
    assert log.outcome is not None and log.outcome["outcome"] == "aborted"
    # every sample up to the blackout flown, none after
    k = log.samples.k
    assert list(k) == list(range(len(k))) and 495 <= len(k) <= 501
    aborts = [e for e in log.events if e.kind == "abort"]
    assert [a.data["end"] for a in aborts] == ["link_lost"]
    assert any(e.kind == "info" and "commanded LOITER" in e.message for e in log.events)
    frames = read_wire(log.path)
    wire = check_targets(frames)
    # LOITER was commanded once the vehicle was heard again, not into the dead link
    last_sample = max(i for i, w in enumerate(frames) if w.msg.get_type() == "ATTITUDE"
                      and int(w.msg.time_boot_ms) == int(log.samples.time_boot_ms[-1]))  # fmt: skip
    loiter = next(
        i for i, w in enumerate(frames)
        if w.direction == "out" and w.msg.get_type() == "COMMAND_LONG"
        and int(w.msg.param2) == mode_number("LOITER")
    )  # fmt: skip
    heard = [i for i in range(last_sample + 1, loiter) if frames[i].direction == "in"]
    assert heard, "the vehicle was heard again before LOITER was sent"
    # the vehicle's side: the blackout (5 s to 7 s of the pass) is its longest time without
    # a target, under GUID_TIMEOUT; LOITER arrives after the link is back
    (start,) = [e for e in run.sim_event("pass_marker") if e["index"] >= 0]
    modes = [e for e in run.sim_event("mode") if e["t"] > start["t"]]
    assert modes[0]["mode"] == "LOITER" and modes[0]["t"] >= start["t0"] + 7.0
    stats = _vehicle_side(run)
    assert 2000 <= stats["target_gap_max_ms"] < GUID_TIMEOUT_MS
    assert stats["fault_out_blackout"] > 0
    summary("blackout 2 s at 5 s", run, p, wire)


@pytest.mark.parametrize(
    ("stall_s", "outcome", "kind"),
    [(0.05, "completed", "completed"), (0.25, "aborted", "link_lost")],
)
def test_a_stalled_service_never_answers_what_queued_meanwhile(
    tmp_path: Path, stall_s: float, outcome: str, kind: str
) -> None:
    """The companion itself stops for a moment (GC, swap, CPU starvation) while the vehicle
    flies on: what queued meanwhile is stale. A short stall leaves gaps; one that leaves
    the vehicle link_loss_s without a target ends the pass, as a silent link would."""

    def on_sample(j: int, k: int, s: Any) -> None:
        if k == 200:
            time.sleep(stall_s)

    # the vehicle waits 20 ms for an answer, then flies on without it
    no_wait = (("SIM_LSTEP_WAIT", 0.02),)
    scenario = write_scenario(tmp_path, "clean", {})
    run = fly_faulty(tmp_path, scenario, hooks=RunHooks(on_sample=on_sample), sim_params=no_wait)
    (p,) = run.report.passes
    assert (p.outcome, p.kind) == (outcome, kind), p.reason
    frames = read_wire(p.log)
    wire = check_targets(frames)  # nothing answered more than 50 ms behind the newest
    received = {int(w.msg.time_boot_ms) for w in frames if w.msg.get_type() == "ATTITUDE"}
    first, last = wire.answered[0], wire.answered[-1]
    skipped = {t for t in received if first < t < last} - set(wire.answered)
    stats = _vehicle_side(run)
    if outcome == "completed":
        assert skipped and len(skipped) == 500 - wire.targets, "the stale ones, and only they"
        assert stats["target_gap_max_ms"] >= 50
    else:
        assert "no target for" in p.reason and wire.targets == 201 and not skipped
        assert max(received) - last >= 300, "the samples after the stall came, unanswered"
        assert stats["target_gap_max_ms"] >= 300
    summary(f"service stalled {stall_s:g} s", run, p, wire)
