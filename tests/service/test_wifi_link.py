"""Learning over a link like the Solo's Wi-Fi (config/scenarios/solo-wifi.yaml: in order,
5-40 ms varying latency with stalls, 1 % loss) on the real simulator, ArduCopter's loop:
the vehicle's TIMESYNC answers time every target, the identification fits what the vehicle
held, the law aims each target at the sample it arrives at, and the update learns from
where it arrived; replay recomputes the same update from the log."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from service_harness import fly_run, options, sine_mission

from solo_ilc.log import load_feedforward, read_iteration_log
from solo_ilc.replay import replay_mcap
from solo_ilc.service.pass_loop import MAX_AHEAD
from solo_ilc.service.run_report import RunReport

pytestmark = pytest.mark.slow
REPO = Path(__file__).resolve().parents[2]


def _total(p: object) -> float:
    return float(sum(p.itae.values()))  # type: ignore[attr-defined]


def _fly(tmp_path: Path, name: str, predict: bool, **kw: object) -> RunReport:
    config = tmp_path / f"{name}.yaml"
    text = (REPO / "config" / "solo.yaml").read_text()
    config.write_text(text.replace("predict_delay: true", f"predict_delay: {str(predict).lower()}"))
    mission = sine_mission(tmp_path, 8.0)
    opts = options(
        tmp_path, mission, scenario="solo-wifi", inner_loop=None, config=config,
        run_dir=tmp_path / name, **kw,
    )  # fmt: skip
    return fly_run(opts)


def test_over_the_wifi_profile_targets_are_timed_aimed_and_learned_from_where_they_arrived(
    tmp_path: Path,
) -> None:
    report = _fly(tmp_path, "wifi", True, iterations=2)
    assert report.exit_code == 0, report.stopped
    assert report.identification is not None and report.identification["margin_ok"]
    log = read_iteration_log(report.passes[0].log, decode_mavlink=False)
    s = log.samples
    # every answered target was timed by the vehicle (1 % of answers lost each way)
    applied = log.applied_delay_ms()[s.k]
    assert np.mean(np.isfinite(applied)) > 0.95
    d = applied[np.isfinite(applied)]
    assert d.min() >= 10.0 and np.percentile(d, 50) > 30.0  # two legs of 5-40 ms
    # the law aimed at the arrival: ahead follows the measured delay, within the cap
    assert s.ahead.max() <= MAX_AHEAD and np.mean(s.ahead > 0) > 0.95
    offsets = log.learning_delay()
    assert np.mean(np.abs(offsets) <= 1) > 0.9, np.unique(offsets, return_counts=True)
    # the stored update is what replay recomputes from the log, offsets and all
    stored = load_feedforward(report.passes[0].learned or "").u_ilc
    np.testing.assert_array_equal(replay_mcap([report.passes[0].log]).feedforward.u_ilc, stored)
    assert [p.outcome for p in report.passes] == ["completed"] * 2
    # without aiming, the same link flies pass 0 worse (measured 5x on solo-sine at c 10;
    # at the shipped c 20 on roll and pitch the feedback takes more of the lag: 1.4x here)
    unaimed = _fly(tmp_path, "unaimed", False, iterations=1)
    assert unaimed.exit_code == 0, unaimed.stopped
    assert not np.any(read_iteration_log(unaimed.passes[0].log).samples.ahead)
    assert _total(unaimed.passes[0]) > 1.2 * _total(report.passes[0])
