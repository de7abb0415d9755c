"""Ten passes over the paper's inner loop in the paper's section 5.2 world (eq. (63)'s
disturbance from t = 10 s, eq. (64)'s inertia error), on the real simulator process, and
what they leave behind: the ITAE table, the MCAP logs, the feedforward store, resuming."""

from __future__ import annotations

import shutil
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from service_harness import fly_run, options, sine_mission

from solo_ilc.configio import ConfigError
from solo_ilc.log import feedforward_path, load_feedforward, parse_raw_frames, read_iteration_log
from solo_ilc.service.run_report import RunReport

pytestmark = pytest.mark.slow
AXES = ("roll", "pitch", "yaw")
PASSES = 10
LAMBDA = 0.5  # halves the error every pass: still above the wire format's floor at pass 10


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[RunReport, Path]:
    tmp = tmp_path_factory.mktemp("paper")
    mission = sine_mission(tmp, 12.0)
    report = fly_run(options(tmp, mission, iterations=PASSES, lam=LAMBDA))
    return report, mission


def test_itae_falls_every_pass_and_pass_ten_is_ten_times_better(
    paper_run: tuple[RunReport, Path],
) -> None:
    report, _ = paper_run
    assert report.exit_code == 0, report.stopped
    assert [p.outcome for p in report.passes] == ["completed"] * PASSES
    assert [p.iteration for p in report.passes] == list(range(PASSES))
    itae = np.array([[p.itae[a] for a in AXES] for p in report.passes])  # type: ignore[index]
    assert np.all(np.diff(itae, axis=0) < 0), f"not falling every pass:\n{itae}"
    assert np.all(itae[0] >= 10.0 * itae[-1]), f"pass 10 not 10x better than pass 1:\n{itae}"
    assert all(p.missing == 0 and p.samples == 1200 for p in report.passes)


def test_each_pass_log_reads_back_with_the_mcap_library_with_every_channel(
    paper_run: tuple[RunReport, Path],
) -> None:
    report, _ = paper_run
    path = Path(report.passes[3].log)
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None, "finished files carry the summary section"
        stats = summary.statistics
        assert stats is not None
        topics = {ch.topic: ch for ch in summary.channels.values()}
        for topic in (
            "/ilc/sample",
            "/ilc/event",
            "/mavlink/in/raw",
            "/mavlink/out/raw",
            "/mavlink/in/ATTITUDE",
            "/mavlink/in/HEARTBEAT",
            "/mavlink/in/LOCAL_POSITION_NED",
            "/mavlink/out/SET_ATTITUDE_TARGET",
            "/mavlink/out/SET_POSITION_TARGET_LOCAL_NED",
            "/mavlink/out/NAMED_VALUE_INT",
            "/mavlink/out/HEARTBEAT",
        ):
            assert topic in topics, f"{path.name} has no {topic}"
        for ch in topics.values():
            assert ch.schema_id in summary.schemas, f"{ch.topic} has no schema"
            assert stats.channel_message_counts[ch.id] > 0, ch.topic
        assert topics["/mavlink/in/raw"].message_encoding == "mavlink"
        counts = {t: stats.channel_message_counts[c.id] for t, c in topics.items()}
        assert counts["/ilc/sample"] == 1200
        assert counts["/mavlink/out/SET_ATTITUDE_TARGET"] == 1200
        names = {m.name for m in reader.iter_metadata()}
        assert {
            "solo_ilc.pass",
            "solo_ilc.config",
            "solo_ilc.mission",
            "solo_ilc.learning",
            "solo_ilc.vehicle",
            "solo_ilc.outcome",
        } <= names
        attached = {a.name: a.data for a in reader.iter_attachments()}
    assert attached["feedforward.npz"] == feedforward_path(path.parent, 3).read_bytes()
    log = read_iteration_log(path)
    assert log.complete and log.outcome is not None and log.outcome["outcome"] == "completed"
    kinds = [e.kind for e in log.events]
    for kind in ("reset", "settled", "pass_start", "pass_stop"):
        assert kind in kinds
    # the raw frames re-parse to exactly the decoded messages logged beside them
    raw_in = [r for r in log.raw if r.direction == "in"]
    parsed = parse_raw_frames(raw_in)
    decoded_in = [m for m in log.mavlink if m.direction == "in"]
    assert Counter(m.get_type() for m in parsed) == Counter(m.msg_type for m in decoded_in)
    att = [m for m in parsed if m.get_type() == "ATTITUDE"]
    flown = {int(t) for t in log.samples.time_boot_ms}
    assert flown <= {int(m.time_boot_ms) for m in att}


def test_every_stored_feedforward_is_the_replay_of_the_pass_log_before_it(
    paper_run: tuple[RunReport, Path],
) -> None:
    report, _ = paper_run
    rdir = report.run_dir
    for p in report.passes:
        log = read_iteration_log(p.log, decode_mavlink=False)
        assert log.feedforward.iteration == p.iteration
        # the update learns each sample from where its target reached the vehicle
        u_next, s = log.learner().next_feedforward(*log.pass_grid(), log.learning_delay())
        stored = load_feedforward(feedforward_path(rdir, p.iteration + 1))
        assert p.learned == str(feedforward_path(rdir, p.iteration + 1))
        assert np.array_equal(stored.u_ilc, u_next), f"pass {p.iteration}"
        assert stored.S is not None and np.array_equal(stored.S, s, equal_nan=True)
        assert stored.source_log == Path(p.log).name


def test_a_resumed_run_continues_from_the_stored_feedforward(
    paper_run: tuple[RunReport, Path], tmp_path: Path
) -> None:
    report, mission = paper_run
    rdir = tmp_path / "resumed"
    shutil.copytree(report.run_dir, rdir)
    again = fly_run(options(tmp_path, mission, iterations=1, lam=LAMBDA, run_dir=rdir))
    assert again.exit_code == 0, again.stopped
    (p,) = again.passes
    assert p.iteration == PASSES and p.outcome == "completed"
    log = read_iteration_log(p.log, decode_mavlink=False)
    assert log.attachment("feedforward.npz") == feedforward_path(rdir, PASSES).read_bytes()
    last = report.passes[-1].itae
    assert p.itae is not None and last is not None
    assert all(p.itae[a] < last[a] for a in AXES), (p.itae, last)
    assert feedforward_path(rdir, PASSES + 1).exists()


def test_a_run_directory_refuses_another_mission_or_learning_config(
    paper_run: tuple[RunReport, Path], tmp_path: Path
) -> None:
    report, mission = paper_run
    other = sine_mission(tmp_path, 14.0, name="other-sine")
    with pytest.raises(ConfigError, match=r"mission: the run flies test-sine .*this is other-sine"):
        fly_run(options(tmp_path, other, lam=LAMBDA, run_dir=report.run_dir))
    with pytest.raises(ConfigError, match=r"config\.controller\.lambda: run has 0\.5, now 0\.7"):
        fly_run(options(tmp_path, mission, lam=0.7, run_dir=report.run_dir))
    assert not feedforward_path(report.run_dir, PASSES + 1).exists()
