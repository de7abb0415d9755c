"""The fast path against a lockstep ``solo-ilc fly`` of the same setup: ArduCopter's 400 Hz
cascade in the nominal world, a 6 s sine, three learning passes (the identification first).

The tolerance, and why, is ``solo_ilc.sweep.lockstep``'s: the wire's float32 is the same
on both sides and explains nothing; each pass's start differs by a few ticks and
millimetres (measured: pass 0 within 0.21 % per axis, passes 1-2 within 0.73 %); allowed
2 % per axis and pass. The identification flies the same multisine (its step caps from
the vehicle's parameters) from the same settled start and fits the same samples: its
margin factors agree to 1e-6 (measured here: exactly).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from sitl.scenario import load_scenario
from solo_ilc.config import DEFAULT_CONFIG, load_config
from solo_ilc.mission import MissionLimits, load_mission
from solo_ilc.service.bench import sine_profile
from solo_ilc.sweep.fastpath import FastSetup, fly_fast
from solo_ilc.sweep.lockstep import AGREE_REL, AXES, flown_passes, fly_lockstep

PASSES = 3


def test_fast_path_and_lockstep_fly_agree_pass_by_pass(tmp_path: Path) -> None:
    mission_file = sine_profile(tmp_path, 6.0, "agree-sine")
    cfg = load_config(DEFAULT_CONFIG)
    mission = load_mission(mission_file, cfg.controller.dt, MissionLimits.unchecked(89.0))
    setup = FastSetup(cfg, load_scenario("nominal"), mission, "arducopter")
    report = fly_lockstep(setup, mission_file, PASSES, tmp_path / "lockstep", timeout_s=240.0)
    assert report.exit_code == 0, report.stopped
    run = fly_fast(setup, PASSES)
    assert run.kind == report.inner_loop == "arducopter"
    assert [p.outcome for p in run.passes] == ["completed"] * PASSES
    assert run.margin is not None and report.identification is not None
    assert [a.factor for a in run.margin.axes] == pytest.approx(
        report.identification["margin"], rel=1e-6
    )
    for lock, fast in zip(flown_passes(report), run.passes, strict=True):
        assert lock.itae is not None and fast.metrics is not None
        for a in AXES:
            assert fast.metrics.itae[a] == pytest.approx(lock.itae[a], rel=AGREE_REL), (
                f"pass {lock.iteration} {a}: fast {fast.metrics.itae[a]:.6g}, "
                f"lockstep {lock.itae[a]:.6g}"
            )
        assert fast.data.samples == lock.samples
