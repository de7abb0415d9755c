"""``fly --baseline-pass`` on the real simulator (lockstep, ArduCopter's own loop, over
real sockets): the reference flown straight as the attitude target before learning, logged
as ``baseline.mcap``, its own table row and ``--json`` entry, the passes compared with it,
and a pass's safety (a second GCS changing the mode ends it and the run)."""

from __future__ import annotations

import argparse
import asyncio
import dataclasses
import io
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from service_harness import RUN_TIMEOUT_S, M, WireTap, options, second_gcs, sine_mission

from solo_ilc.link.copter_modes import mode_number
from solo_ilc.log import read_iteration_log
from solo_ilc.replay import replay_mcap
from solo_ilc.replay.errors import ReplayError
from solo_ilc.report.collect import collect
from solo_ilc.service import fly_command
from solo_ilc.service.run_report import Console, RunReport
from solo_ilc.service.runner import FlyOptions, RunHooks, fly
from solo_ilc.service.simulator import EmbeddedSimulator, SimulatorSpec

pytestmark = pytest.mark.slow
AXES = ("roll", "pitch", "yaw")


def _fly(
    opts: FlyOptions, hooks: RunHooks, spec: SimulatorSpec | None = None, act: Any = None
) -> tuple[RunReport, str]:
    """Fly ``opts``; with ``spec`` a second GCS joins the simulator started here and
    ``act(gcs)`` runs at the first stream's sample 150. The report and what was said."""
    words = io.StringIO()

    async def main() -> RunReport:
        if spec is None:
            return await fly(opts, Console(stream=words), hooks)
        async with EmbeddedSimulator(spec, Path(str(opts.run_dir)).with_name("sim.log")) as sim:
            gcs = second_gcs(sim)
            hooks.on_sample = lambda j, k, s: act(gcs) if k == 150 else None
            try:
                o = dataclasses.replace(opts, connect=sim.connection, lockstep_clock=True)
                return await fly(o, Console(stream=words), hooks)
            finally:
                gcs.close()

    report = asyncio.run(asyncio.wait_for(main(), RUN_TIMEOUT_S))
    return report, words.getvalue()


def test_the_baseline_flies_the_reference_alone_is_reported_and_learning_beats_it(
    tmp_path: Path,
) -> None:
    mission = sine_mission(tmp_path, 8.0)
    tap = WireTap()
    opts = options(tmp_path, mission, scenario="nominal", inner_loop=None, iterations=3,
                   baseline_pass=True)  # fmt: skip
    report, said = _fly(opts, RunHooks(on_connected=lambda v, _: tap.attach(v)))
    assert report.exit_code == 0, report.stopped
    base = report.baseline
    assert base is not None and base.outcome == "completed" and base.missing == 0
    assert Path(base.log).name == "baseline.mcap"
    # the log: a pass's record, marked, flying x_d itself with nothing learned
    log = read_iteration_log(base.log, decode_mavlink=False)
    assert log.baseline and not read_iteration_log(report.passes[0].log).baseline
    s = log.samples
    np.testing.assert_array_equal(s.u_hat, s.x_d)
    assert not np.any(s.u_ilc)
    # on the wire: the first pass marker starts it, and each target is that sample's x_d
    start = tap.index(lambda f: f.msg_type == "NAMED_VALUE_INT" and f.msg.value >= 0)
    end = tap.index(lambda f: f.msg_type == "NAMED_VALUE_INT" and f.msg.value == -1, start)
    sent = np.array(tap.targets(start, end))
    assert sent.shape[0] == len(s.k)
    np.testing.assert_allclose(sent[:, :2], s.x_d[:, :2], atol=1e-5)
    # --json: the contract's keys, the table's "base" row, and the passes beat it
    doc = report.as_json()["baseline"]
    assert {"itae", "rms", "max", "path"} <= doc.keys() and doc["path"] is None
    assert doc["itae"] == base.itae and doc["max"] == base.max_abs
    assert any(line.startswith("base  completed") for line in said.splitlines()), said
    total = sum(base.itae.values())  # type: ignore[union-attr]
    for p in report.passes[1:]:
        assert p.outcome == "completed" and sum(p.itae.values()) < total, p.itae  # type: ignore[union-attr]
    last = sum(report.passes[-1].itae.values())  # type: ignore[union-attr]
    assert report.against_baseline == {"pass": 2, "ratio": pytest.approx(total / last)}
    assert f"pass 2's ITAE {last:.4g} deg s^2, the baseline's {total:.4g}" in said
    # replay refuses it as a learning pass; the report shows it first, as the baseline
    with pytest.raises(ReplayError, match="baseline pass"):
        replay_mcap([base.log])
    entries = collect([report.run_dir])
    assert [e.label for e in entries] == ["baseline", "pass 0", "pass 1", "pass 2"]


def test_the_command_line_flag_asks_for_it() -> None:
    p = argparse.ArgumentParser()
    fly_command.add_arguments(p)
    assert fly_command.options_from(p.parse_args(["--baseline-pass"])).baseline_pass
    assert not fly_command.options_from(p.parse_args([])).baseline_pass


def test_a_mode_change_during_the_baseline_ends_it_and_the_run_as_in_a_pass(
    tmp_path: Path,
) -> None:
    mission = sine_mission(tmp_path, 5.0)
    number = mode_number("LOITER")
    opts = options(tmp_path, mission, iterations=2, baseline_pass=True)
    spec = SimulatorSpec(scenario="paper-5.2", inner_loop="paper")

    def act(gcs: Any) -> None:
        gcs.mav.set_mode_send(1, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, number)

    report, _ = _fly(opts, RunHooks(), spec, act)
    base = report.baseline
    assert base is not None and (base.outcome, base.kind) == ("aborted", "mode_change")
    assert report.exit_code == 1 and "baseline pass aborted" in report.stopped
    assert report.passes == [] and report.against_baseline is None
    log = read_iteration_log(base.log, decode_mavlink=False)
    assert log.outcome is not None and log.outcome["outcome"] == "aborted"
    assert math.isfinite(sum(base.itae.values()))  # type: ignore[union-attr]


def test_a_formation_member_is_refused_a_baseline_pass_before_anything_starts(
    tmp_path: Path,
) -> None:
    from solo_ilc.configio import ConfigError  # noqa: PLC0415
    from solo_ilc.service.runner import prepare  # noqa: PLC0415

    opts = FlyOptions(mission=sine_mission(tmp_path, 8.0), baseline_pass=True, run_dir=tmp_path)
    member: Any = object()  # never called: the refusal comes first
    with pytest.raises(ConfigError, match="not for a formation"):
        prepare(opts, Console(), RunHooks(member=member))
