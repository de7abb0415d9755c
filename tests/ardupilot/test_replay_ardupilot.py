"""``solo-ilc replay`` of ArduPilot's own DataFlash log of a ``fly`` run (issue 11, part 4):
the vehicle's record of each pass, replayed with the learning setup fly recorded
(``--learning-from``), gives the feedforward fly learned online from its ATTITUDE stream,
within what the two logs' floats can hold.

The SITL logs ATTITUDE_FAST (attitude-fast.parm): ANG, the AHRS angles at each loop's
start, at 400 Hz. Each ATTITUDE fly learned from is, to the floats, the ANG record of
the loop that started in the millisecond of its time_boot_ms (measured: 0.1 to 0.9 ms
after it), so replay times the records by that millisecond (``_on_attitude_clock``) and
fly's grid picks the very records fly's samples carried; the delay each target reached
the vehicle at, which fly learned with and no DataFlash record holds, comes from the pass
log with the setup. What is left is rounding: ANG's float32 degrees (yaw in 0..360) and
ATTITUDE's float32 radians, per sample; u_ilc_{j+1} is linear in the pass's angles (S is,
eq. (60) is, the Q-filter is; the 30 deg saturation is far), so its difference is the
learning step applied to theirs, bounded per sample by the step's matrix, in absolute
value, applied to that rounding. (Interpolating ANG linearly on its own clock instead
was off by up to 0.018 deg a sample on solo-sine, one 2.5 ms period's change, and the
learned roll term by up to half its size; without the delays, by 0.026 deg.)

Runs only with ``ARDUPILOT_SITL`` (skipped, saying so, without); real time, about 4 min.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray
from sitl_peer import SitlFlight, fly_on_sitl, needs_sitl

from solo_ilc.cli import main
from solo_ilc.config import REPO_ROOT
from solo_ilc.log import IterationLog, load_feedforward, read_iteration_log
from solo_ilc.replay import FlightOptions
from solo_ilc.replay.dataflash import read_dataflash
from solo_ilc.replay.inputs import replay_logs

pytestmark = [needs_sitl(), pytest.mark.slow, pytest.mark.timeout(900)]
F = NDArray[np.float64]
PASSES = 2
# the two floats' rounding: ANG's float32 degrees (yaw in 0..360: half an ulp is up to
# 360 2^-24 deg) and ATTITUDE's float32 radians (|angle| <= pi: 180 2^-24 deg)
FLOAT32_DEG = float(np.radians((360.0 + 180.0) * 2.0**-24))
MISSION = REPO_ROOT / "missions" / "solo-sine.yaml"


def _step_bound(log: IterationLog, x1: F, x2: F, valid: NDArray[np.bool_], per_sample: F) -> F:
    """|L| per_sample, per axis: L the learning step's matrix (u_ilc_{j+1} per radian of
    each sample's angle), column by column from its response to moving that sample."""
    learner = log.learner()
    delay = log.learning_delay()
    base, _ = learner.next_feedforward(x1, x2, valid, delay)
    h = 1e-6
    bound = np.zeros_like(base)
    for i in np.flatnonzero(valid):
        moved = x1.copy()
        moved[i] += h  # the three axes learn independently: one column of each at once
        u, _ = learner.next_feedforward(moved, x2, valid, delay)
        bound += np.abs(u - base) / h * per_sample[i]
    return bound


def test_replay_of_the_sitls_dataflash_log_gives_the_feedforward_fly_learned(
    tmp_path: Path,
) -> None:
    flight = fly_on_sitl(
        tmp_path, MISSION, PASSES, solo=False, timeout_s=800.0,
        defaults=[Path(__file__).with_name("attitude-fast.parm")],
    )  # fmt: skip
    check_replay(flight, tmp_path)


def check_replay(flight: SitlFlight, tmp_path: Path) -> None:
    """Every pass of ``flight`` replayed from the SITL's DataFlash log, against fly's."""
    assert flight.returncode == 0, flight.stderr[-3000:]
    doc = flight.doc
    assert doc is not None
    (bin_path,) = flight.dataflash_logs()
    vehicle = read_dataflash(bin_path)
    assert vehicle.attitude.name == "ANG.Roll/Pitch/Yaw"
    ang_hz = 1.0 / float(np.median(np.diff(vehicle.attitude.t)))
    assert ang_hz == pytest.approx(400.0, rel=0.01), "ATTITUDE_FAST: ANG at the loop rate"
    assert [p["outcome"] for p in doc["passes"]] == ["completed"] * PASSES
    for p in doc["passes"]:
        log = read_iteration_log(p["log"], decode_mavlink=False)
        x1, x2, valid = log.pass_grid()
        n = x1.shape[0]
        stamps = log.samples.time_boot_ms / 1000.0
        start = float(stamps[0])
        window = f"{start}:{start + (n + 50) * 0.01}"
        out = tmp_path / f"replayed-{p['iteration']}.npz"
        argv = ["replay", str(bin_path), "--window", window, "--mission", str(MISSION)]
        assert main([*argv, "--learning-from", p["log"], "--out", str(out)]) == 0
        replayed, learned = load_feedforward(out), load_feedforward(p["learned"])
        assert replayed.iteration == learned.iteration == p["iteration"] + 1
        assert replayed.controller_sha256 == learned.controller_sha256, "fly's setup"
        # the pass as replay resampled it, against the samples fly flew
        result = replay_logs(
            [bin_path], mission_path=MISSION, learning_path=Path(p["log"]),
            options=FlightOptions(window=window),
        )  # fmt: skip
        trace = result.passes[0]
        np.testing.assert_array_equal(result.feedforward.u_ilc, replayed.u_ilc)
        assert trace.valid.sum() == valid.sum() and np.all(trace.valid[valid])
        per_sample = np.full((n, 3), FLOAT32_DEG)
        dx = np.abs(trace.x1 - x1)
        dx[:, 2] = np.abs(np.remainder(trace.x1[:, 2] - x1[:, 2] + np.pi, 2 * np.pi) - np.pi)
        print(
            f"REPLAY pass {p['iteration']}: resampled angle off by max "
            f"{np.degrees(np.nanmax(dx[valid], axis=0))} deg (rounding {np.degrees(FLOAT32_DEG)})"
        )
        assert np.all(dx[valid] <= per_sample[valid]), "not the record fly's sample carried"
        du = np.abs(replayed.u_ilc - learned.u_ilc)
        bound = _step_bound(log, x1, x2, valid, per_sample)
        print(
            f"REPLAY pass {p['iteration']}: u_ilc off by max {np.degrees(du.max(axis=0))} deg "
            f"(RMS {np.degrees(np.sqrt(np.mean(du**2, axis=0)))}), bound max "
            f"{np.degrees(bound.max(axis=0))} deg; learned max "
            f"{np.degrees(np.abs(learned.u_ilc).max(axis=0))} deg"
        )
        assert np.all(du <= bound * (1 + 1e-6) + 1e-12)
        learned_max = np.abs(learned.u_ilc).max(axis=0)
        assert np.all(learned_max > 10 * bound.max(axis=0)), "a feedforward, not rounding"
