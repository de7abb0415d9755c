"""The `noise` scenario's ATTITUDE stream looks like ArduPilot's SITL's where learning sees
it: the pass-to-pass tracking error at the floor, and the angles' and the gyro's content
above 20 Hz, against the figures sitl/conformance/attitude_stream.json recorded from the
real firmware (``python -m sitl.conformance.stream RUN`` over a fly run against it).

Flown on the fast path (the simulator's own vehicle stepped by fly's own law and learner):
10 passes of solo-sine over the ArduCopter loop, the statistics from passes 5-9, as on the
SITL. The tolerances are the run-to-run spread (seeds 0-3: 0.90-1.08x below 1 Hz) with room,
and what the model does not reproduce is said where it is left out.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from sitl.conformance.stream import LATE_PASSES, REFERENCE, stream_stats
from sitl.scenario import load_scenario
from solo_ilc.config import DEFAULT_CONFIG, REPO_ROOT, load_config
from solo_ilc.mission import MissionLimits, load_mission
from solo_ilc.sweep.fastpath import FastSetup, fly_fast

pytestmark = pytest.mark.slow
SITL = json.loads(REFERENCE.read_text())
Stats = dict[str, tuple[float, float, float]]


@pytest.fixture(scope="module")
def ours() -> Stats:
    # the controller the SITL's figures were recorded under: the pass-to-pass error is the
    # vehicle's and its air's, seen through that controller's feedback
    flown = SITL["flown_with"]
    cfg = load_config(DEFAULT_CONFIG)
    cfg = dataclasses.replace(
        cfg,
        arducopter=dataclasses.replace(
            cfg.arducopter,
            c=tuple(flown["arducopter.c"]),
            mu=flown["arducopter.mu"],
            lam=flown["arducopter.lambda"],
            learning_gain=flown["arducopter.learning_gain"],
        ),
    )
    mission = load_mission(
        REPO_ROOT / "missions" / "solo-sine.yaml", cfg.controller.dt, MissionLimits.unchecked(89.0)
    )
    run = fly_fast(FastSetup(cfg, load_scenario("noise"), mission, "arducopter", seed=3), 10)
    late = run.passes[-LATE_PASSES:]
    assert all(p.outcome == "completed" for p in late)
    n = min(len(p.data.x1) for p in late)
    x1 = np.degrees(np.stack([p.data.x1[:n] for p in late]))
    x2 = np.degrees(np.stack([p.data.x2[:n] for p in late]))
    e1 = np.degrees(mission.reference.x1d[:n]) - x1
    s = stream_stats(e1, x1, x2, mission.dt)
    return {k: getattr(s, k) for k in SITL if k.endswith("hz")}


def _ratio(ours: Stats, key: str, axis: int) -> float:
    return float(ours[key][axis] / SITL[key][axis])


@pytest.mark.parametrize("axis", [0, 1, 2], ids=["roll", "pitch", "yaw"])
def test_the_pass_to_pass_error_below_1_hz_is_the_sitls(ours: Stats, axis: int) -> None:
    assert 0.8 < _ratio(ours, "error_0_1hz", axis) < 1.25, ours["error_0_1hz"]


@pytest.mark.parametrize("axis", [0, 1], ids=["roll", "pitch"])
def test_the_pass_to_pass_error_in_1_5_hz_is_within_2x_of_the_sitls(ours: Stats, axis: int) -> None:
    # pitch 0.6x: the Solo tune's softer pitch loop passes less of the turbulence there;
    # yaw (4-5x) left out: the SITL's held yaw wanders below 1 Hz only, which one
    # first-order turbulence for every axis does not reproduce
    assert 0.5 < _ratio(ours, "error_1_5hz", axis) < 2.0, ours["error_1_5hz"]


@pytest.mark.parametrize("axis", [0, 1, 2], ids=["roll", "pitch", "yaw"])
def test_the_angles_above_20_hz_are_the_sitls(ours: Stats, axis: int) -> None:
    assert 0.7 < _ratio(ours, "angle_20_50hz", axis) < 1.5, ours["angle_20_50hz"]


@pytest.mark.parametrize("axis", [0, 1], ids=["roll", "pitch"])
def test_the_gyro_above_20_hz_is_the_sitls(ours: Stats, axis: int) -> None:
    # yaw (1.3-1.5x) left out: its rate there is the turbulence's, as in 1-5 Hz above
    assert 0.7 < _ratio(ours, "gyro_20_50hz", axis) < 1.5, ours["gyro_20_50hz"]
