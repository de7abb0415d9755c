"""kill -9 of the vehicle (the bundled simulator ``solo-ilc fly`` started) mid-pass: the
service ends the pass at once as link_lost (TCP reports the dead peer), never sends a
target it has no sample for, waits ``safety.link_recovery_s`` for the vehicle, then ends
the run with exit code 1 and says so; the pass log is finished and marked aborted.
"""

from __future__ import annotations

import json
import os
import random
import signal
import time
from pathlib import Path

import pytest
from crash_harness import alive, children, start_fly, wait_until

from solo_ilc.log import read_iteration_log
from solo_ilc.service.bench import sine_profile
from tests.faults.fault_harness import check_targets, read_wire, write_config

pytestmark = pytest.mark.slow
SEED = 7
RECOVERY_S = 2.0  # safety.link_recovery_s, shortened from 10 s to keep the test quick


def _flushed_samples(log: Path) -> int:
    try:
        return len(read_iteration_log(log, decode_mavlink=False).samples)
    except Exception:  # a chunk being written
        return 0


def test_the_vehicle_killed_mid_pass_ends_the_pass_and_the_run_safely(tmp_path: Path) -> None:
    k = random.Random(SEED).randrange(50, 300)
    # 30 s, so the pass is still flying when the poll (it reads the MCAP being written)
    # sees sample k: a 5 s pass in lockstep lasts about 0.1 s of wall time, and under
    # load the kill once landed after it, in the next pass
    mission = sine_profile(tmp_path, 30.0, "crash-sine")
    run = tmp_path / "run"
    config = write_config(tmp_path, safety={"link_recovery_s": RECOVERY_S})
    proc = start_fly(run, mission, 2, "--config", str(config), "--json")
    log = run / "iter-0000.mcap"
    wait_until(f"sample {k}", proc, lambda: log.exists() and _flushed_samples(log) > k)
    (sim,) = children(proc.pid)
    os.kill(sim, signal.SIGKILL)
    killed = time.monotonic()
    out, err = proc.communicate(timeout=60)
    took = time.monotonic() - killed
    assert not alive(sim)
    assert proc.returncode == 1, err
    doc = json.loads(out)
    (p,) = doc["passes"]
    assert (p["iteration"], p["outcome"], p["kind"]) == (0, "aborted", "link_lost")
    assert f"link lost and not back within {RECOVERY_S:g} s" in doc["stopped"]
    assert p["samples"] > k and p["learned"] is None
    # the lockstep clock judges the wait on the wall clock: RECOVERY_S, not much more
    assert took < RECOVERY_S + 10.0
    cut = read_iteration_log(p["log"])
    assert cut.complete, "the service finished its log: it did not crash with the vehicle"
    assert cut.outcome is not None and cut.outcome["outcome"] == "aborted"
    assert [e.data["end"] for e in cut.events if e.kind == "abort"] == ["link_lost"]
    wire = check_targets(read_wire(p["log"]), lean_limit_deg=45.0)  # paper-5.2's ANGLE_MAX
    assert wire.targets == p["samples"]
    print(f"CRASH simulator killed at sample {k}: {p['samples']} flown, {p['reason']}; "
          f"exit {proc.returncode} after {took:.1f} s: {doc['stopped']}")  # fmt: skip
