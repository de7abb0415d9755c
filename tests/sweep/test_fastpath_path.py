"""A waypoint mission on the fast path: the path error is measured in the planned path's
frame (the pass starts where the plan does, within the reset's tolerance) and recorded."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from sitl.scenario import load_scenario
from solo_ilc.config import DEFAULT_CONFIG, load_config
from solo_ilc.control.path_metrics import path_errors
from solo_ilc.mission import MissionLimits, load_mission
from solo_ilc.sweep.fastpath import FastPath, FastSetup

REPO = Path(__file__).resolve().parents[2]


def test_a_waypoint_pass_measures_its_path_error_in_the_plans_frame() -> None:
    cfg = load_config(DEFAULT_CONFIG)
    mission = load_mission(
        REPO / "missions/circle-climb.waypoints", cfg.controller.dt, MissionLimits.unchecked(89.0)
    )
    fp = FastPath(FastSetup(cfg, load_scenario("nominal"), mission, "arducopter"))
    fp.airborne()
    fp.reset()
    planned = fp.mission.position
    assert planned is not None
    level = fp.mission.reference.x1d  # the reference alone: no learning needed here
    data, stopped = fp.stream(
        fp.mission.n, lambda k, x1, x2: ((level[k][0], level[k][1], level[k][2]), 0.5), 0
    )
    assert stopped is None and data.samples == fp.mission.n
    start_gap = float(np.linalg.norm(fp.flown[0] - planned[0]))
    assert start_gap <= cfg.fly.reset_tolerance_m
    errors = path_errors(planned, fp.flown, data.valid)
    assert errors is not None and 0.0 < errors.rms_m <= errors.max_m
