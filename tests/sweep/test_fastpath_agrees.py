"""The fast path against a lockstep ``solo-ilc fly`` of the same setup: ArduCopter's 400 Hz
cascade in the nominal world, a 6 s sine, three learning passes (the identification first).

Tolerance, and why: float32 on the wire (ATTITUDE, the target quaternion, PARAM_VALUE) is
the same on both sides (the vehicle's ``sense`` rounds, the fast path rounds its targets),
so it explains no difference at all; what differs is the start of each pass. Both settle
through the same GUIDED position controller to fly.reset_tolerance_m / settle_*, but fly's
reset also answers LOCAL_POSITION_NED at its own rate, so each pass starts a few ticks and
a few millimetres apart. Measured here: pass 0 within 0.21 % per axis, passes 1-2 within
0.73 % (the learned feedforward carries the start difference on). Allowed: 2 % per axis
and pass. The identification flies the same multisine (its step caps from the vehicle's
parameters) from the same settled start and fits the same samples: its margin factors
agree to 1e-6 (measured here: exactly).
"""

from __future__ import annotations

import asyncio
from pathlib import Path

import pytest

from sitl.scenario import load_scenario
from solo_ilc.config import DEFAULT_CONFIG, load_config
from solo_ilc.mission import MissionLimits, load_mission
from solo_ilc.service.bench import sine_profile
from solo_ilc.service.run_report import Console
from solo_ilc.service.runner import FlyOptions, fly
from solo_ilc.service.simulator import SimulatorSpec
from solo_ilc.sweep.fastpath import FastSetup, fly_fast

AXES = ("roll", "pitch", "yaw")
PASSES = 3
REL_TOL = 0.02


def test_fast_path_and_lockstep_fly_agree_pass_by_pass(tmp_path: Path) -> None:
    mission_file = sine_profile(tmp_path, 6.0, "agree-sine")
    spec = SimulatorSpec(scenario="nominal", inner_loop="arducopter")
    opts = FlyOptions(
        mission=mission_file, iterations=PASSES, run_dir=tmp_path / "run", simulator=spec,
        plot=False, handle_sigint=False,
    )  # fmt: skip
    report = asyncio.run(asyncio.wait_for(fly(opts, Console(json_output=True)), 240.0))
    assert report.exit_code == 0, report.stopped
    cfg = load_config(DEFAULT_CONFIG)
    mission = load_mission(mission_file, cfg.controller.dt, MissionLimits.unchecked(89.0))
    run = fly_fast(FastSetup(cfg, load_scenario("nominal"), mission, "arducopter"), PASSES)
    assert run.kind == report.inner_loop == "arducopter"
    assert [p.outcome for p in run.passes] == ["completed"] * PASSES
    assert run.margin is not None and report.identification is not None
    assert [a.factor for a in run.margin.axes] == pytest.approx(
        report.identification["margin"], rel=1e-6
    )
    for lock, fast in zip(report.passes, run.passes, strict=True):
        assert lock.itae is not None and fast.metrics is not None
        for a in AXES:
            assert fast.metrics.itae[a] == pytest.approx(lock.itae[a], rel=REL_TOL), (
                f"pass {lock.iteration} {a}: fast {fast.metrics.itae[a]:.6g}, "
                f"lockstep {lock.itae[a]:.6g}"
            )
        assert fast.data.samples == lock.samples
