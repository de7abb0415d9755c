"""Identification that serves the mission, on the real simulator over ArduCopter's loop: a
held axis that cannot be identified takes the model of the vehicle's ATC_* parameters
(learning gently, or frozen, as arducopter.learn_axes says, and the output says which); a
moving axis that cannot is refused saying what would help; the excitation's step caps are
the vehicle's (ATC_ACCEL_x_MAX, ATC_INPUT_TC, ATC_RATE_x_MAX), not a fixed 3 deg/s."""

from __future__ import annotations

import asyncio
import io
import math
from pathlib import Path

import numpy as np
import pytest
from service_harness import RUN_TIMEOUT_S, fly_run, options, sine_mission

from solo_ilc.config import load_config
from solo_ilc.log import read_iteration_log
from solo_ilc.replay.param_model import excitation_step, identify_from_params, loop_params
from solo_ilc.service.preflight import PreflightError
from solo_ilc.service.run_report import Console
from solo_ilc.service.runner import fly

pytestmark = pytest.mark.slow
REPO = Path(__file__).resolve().parents[2]


def _config(tmp_path: Path, **changes: str) -> Path:
    text = (REPO / "config" / "solo.yaml").read_text()
    for old, new in changes.items():
        assert old in text
        text = text.replace(old, new)
    path = tmp_path / "solo.yaml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    ("learn_axes", "said_how", "learns"),
    [
        ("filtered", "learning gently (still_lambda 0.2)", True),
        ("moving", "frozen (arducopter.learn_axes: moving)", False),
    ],
)
def test_a_held_yaw_that_cannot_be_identified_is_modelled_from_the_parameters(
    tmp_path: Path, learn_axes: str, said_how: str, learns: bool
) -> None:
    # a yaw swing below identify_loop's 0.1 deg excitation floor: yaw cannot be identified
    config = _config(
        tmp_path,
        **{"excitation_yaw_deg: 2.0": "excitation_yaw_deg: 0.05",
           "learn_axes: filtered": f"learn_axes: {learn_axes}"},
    )  # fmt: skip
    mission = sine_mission(tmp_path, 6.0)  # yaw held
    opts = options(tmp_path, mission, scenario="nominal", inner_loop=None, config=config)
    words = io.StringIO()
    report = asyncio.run(asyncio.wait_for(fly(opts, Console(stream=words)), RUN_TIMEOUT_S))
    said = words.getvalue()
    assert report.exit_code == 0, report.stopped
    ident = report.identification
    assert ident is not None and list(ident["not_identified"]) == ["yaw"], ident
    assert "no excitation" in ident["not_identified"]["yaw"]
    assert "yaw: not identified" in said and said_how in said, said
    # its model is the one the vehicle's own parameters give; the moving axes' the flight's
    log = read_iteration_log(report.passes[0].log, decode_mavlink=False)
    params = log.meta("solo_ilc.vehicle")["parameters"]
    cfg = load_config(config)
    lp = loop_params(params, cfg.vehicle.torque_limits())
    own = identify_from_params(lp, load_config())  # excited as the defaults excite it
    # (the simulator flies the cascade its parameters describe, so the two agree closely
    # on every axis: the held one is the parameters' fit exactly, not a flown one)
    assert ident["wn"][2] == own.second_order.wn[2]
    assert ident["wn"][0] != own.second_order.wn[0]
    assert ident["margin_ok"]
    assert log.meta("solo_ilc.learning")["learn_axes"] == [True, True, learns]
    # the excitation's steps were capped by the vehicle's parameters (the Solo's yaw
    # acceleration limit here), the roll steps using the cap they were given
    cap = excitation_step(lp.gains, lp.loop_rate_hz, cfg.controller.dt)
    z = np.load(tmp_path / "run" / "identification.npz")
    steps = np.max(np.abs(np.diff(z["u_hat"], axis=0)), axis=0)
    assert np.all(steps[:2] <= np.array(cap[:2]) + 1e-9) and steps[0] > 0.5 * cap[0]
    assert f"{math.degrees(cap[2]) / cfg.controller.dt:.3g} deg/s" in said


def test_a_moving_axis_that_cannot_be_identified_is_refused_saying_what_would_help(
    tmp_path: Path,
) -> None:
    config = _config(tmp_path, **{"excitation_lean_deg: 4.0": "excitation_lean_deg: 0.05"})
    mission = sine_mission(tmp_path, 6.0)
    opts = options(tmp_path, mission, scenario="nominal", inner_loop=None, config=config)
    with pytest.raises(PreflightError) as err:
        fly_run(opts)
    text = str(err.value)
    assert text.startswith("the attitude loop could not be identified: roll:")
    assert "the mission moves roll, so it must be identified" in text
    assert "raise arducopter.excitation_lean_deg" in text
    assert not list((tmp_path / "run").glob("iter-*.mcap")), "no pass flew"
