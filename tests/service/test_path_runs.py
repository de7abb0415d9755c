"""The flown path learns: figure-eight.waypoints over ArduCopter's loop on the simulator, in
lockstep, each pass's LOCAL_POSITION_NED against the plan; the path's own margin, its
switch, and the stray guard."""

from __future__ import annotations

import dataclasses
import itertools
import json
from pathlib import Path

import matplotlib.image
import numpy as np
import pytest
from service_harness import fly_run, options

from sitl.scenario import load_scenario
from solo_ilc.cli import main
from solo_ilc.control.path_metrics import grid_of
from solo_ilc.log import load_feedforward, read_iteration_log
from solo_ilc.mission import MissionLimits, load_mission
from solo_ilc.replay.mcap_replay import replay_mcap
from solo_ilc.service.run_report import RunReport
from tests.report.test_browser import probe

pytestmark = pytest.mark.slow
REPO = Path(__file__).resolve().parents[2]
FIGURE_EIGHT = REPO / "missions" / "figure-eight.waypoints"
CONFIG = (REPO / "config" / "solo.yaml").read_text()
PASSES = 9


def _config(tmp_path: Path, **replace: str) -> Path:
    text = CONFIG
    for old, new in replace.items():
        assert old in text, old
        text = text.replace(old, new)
    path = tmp_path / "solo.yaml"
    path.write_text(text)
    return path


def _path(report: RunReport, key: str) -> list[float]:
    return [p.path[key] for p in report.passes]  # type: ignore[index]


@pytest.fixture(scope="module")
def learned(tmp_path_factory: pytest.TempPathFactory) -> RunReport:
    tmp_path = tmp_path_factory.mktemp("path")
    opts = options(tmp_path, FIGURE_EIGHT, scenario="nominal", inner_loop=None, iterations=PASSES)
    return fly_run(opts)


def test_the_flown_path_converges_to_the_plan_while_the_attitude_still_learns(
    learned: RunReport,
) -> None:
    r = learned
    assert r.exit_code == 0, r.stopped
    assert [p.outcome for p in r.passes] == ["completed"] * PASSES
    rms, mx = _path(r, "rms_m"), _path(r, "max_m")
    # Measured 6.00 -> 0.032 m RMS and 9.25 -> 0.064 m max by pass 8; the issue asks >= 10x
    # over 8 passes. Falling every pass (it halves while far from the floor).
    assert rms[0] > 10.0 * rms[-1] and mx[0] > 10.0 * mx[-1], (rms, mx)
    assert all(b < a for a, b in itertools.pairwise(rms)), rms
    assert rms[-1] < 0.1 and mx[-1] < 0.3, (rms, mx)
    # the two learners do not fight: roll and pitch ITAE fall too (measured 80x and 67x)
    itae = np.array([[p.itae[a] for a in ("roll", "pitch")] for p in r.passes])  # type: ignore[index]
    assert np.all(itae[0] > 10.0 * itae[-1]), itae
    # the drag was identified from flight data: the simulator's is the scenario's
    truth = load_scenario("nominal").airframe.drag
    ff = load_feedforward(r.passes[-1].learned or "")
    assert ff.meta["path"]["drag"]["drag"] == pytest.approx(truth, rel=0.05), ff.meta["path"]
    assert ff.path_accel is not None and ff.path_climb is not None
    # --json: every pass has its path error, with the keys other tools read
    doc = json.loads(json.dumps(r.as_json()))
    for p in doc["passes"]:
        assert set(p["path"]) == {"rms_m", "max_m", "end_m", "vertical_rms_m"}, p["path"]


def test_each_pass_log_has_the_planned_and_flown_path_and_the_reference_it_flew(
    learned: RunReport,
) -> None:
    # as fly compiles it before it knows the vehicle's limits (checked against them later)
    mission = load_mission(FIGURE_EIGHT, 0.01, MissionLimits.unchecked(89.0))
    assert mission.position is not None
    for p in (learned.passes[0], learned.passes[-1]):
        log = read_iteration_log(p.log, decode_mavlink=False)
        planned = log.planned_path()
        assert planned is not None
        np.testing.assert_array_equal(planned[0], mission.position)
        track = log.path_track
        assert track is not None and len(track) > 300  # 10 Hz over a 36.7 s pass
        # planned beside flown: the plan at each sample's time, its distance the error
        inside = (track.k >= 0) & (track.k <= mission.n - 1)
        k = track.k[inside]
        plan = np.column_stack([np.interp(k, np.arange(mission.n), mission.position[:, i])
                                for i in range(3)])  # fmt: skip
        np.testing.assert_allclose(track.planned[inside], plan, atol=1e-9)
        d = track.planned - track.position
        np.testing.assert_allclose(track.error_m, np.hypot(d[:, 0], d[:, 1]), atol=1e-9)
        # the report's path error is the log's
        pos, _, valid = grid_of(track.k, track.position, track.velocity, mission.n)
        err = np.hypot(*(mission.position - pos)[valid][:, :2].T)
        assert p.path is not None
        assert p.path["rms_m"] == pytest.approx(float(np.sqrt(np.mean(err**2))), rel=1e-9)
        # the reference the pass flew is the run's mission with the correction it flew
        flown = log.feedforward
        ref = log.reference()[0]
        if flown.path_accel is None:
            np.testing.assert_array_equal(ref.x1d, mission.reference.x1d)
        else:
            assert flown.path_climb is not None
            expected = mission.with_path(flown.path_accel, flown.path_climb)
            np.testing.assert_array_equal(ref.x1d, expected.reference.x1d)
        meta = log.meta("solo_ilc.mission")
        assert meta["run_reference_sha256"] == mission.digest
        # replay of the log computes the stored file to the byte, path correction included
        replayed = replay_mcap([p.log]).feedforward
        assert replayed.path_accel is not None
        assert replayed.to_bytes() == Path(p.learned or "").read_bytes()


def test_with_learn_path_off_the_attitude_learns_and_the_path_stays_where_it_was(
    tmp_path: Path,
) -> None:
    config = _config(tmp_path, **{"learn_path: true ": "learn_path: false"})
    report = fly_run(
        options(tmp_path, FIGURE_EIGHT, scenario="nominal", inner_loop=None, iterations=2,
                config=config)
    )  # fmt: skip
    assert report.exit_code == 0, report.stopped
    ff = load_feedforward(report.passes[-1].learned or "")
    assert ff.path_accel is None and "path" not in ff.meta
    rms = _path(report, "rms_m")
    assert rms[1] == pytest.approx(rms[0], rel=0.05), rms  # measured 5.99 -> 6.00
    assert report.passes[1].itae["roll"] < 0.5 * report.passes[0].itae["roll"]  # type: ignore[index]


def test_a_path_gain_that_would_not_contract_is_refused_before_the_second_pass(
    tmp_path: Path,
) -> None:
    config = _config(
        tmp_path,
        **{"  lambda: 0.5\n  qfilter_hz: 0.5 ": "  lambda: 1.0\n  qfilter_hz: 3.0 "},
    )
    report = fly_run(
        options(tmp_path, FIGURE_EIGHT, scenario="nominal", inner_loop=None, iterations=3,
                config=config)
    )  # fmt: skip
    assert report.exit_code == 3, report.stopped
    assert "refusing to learn the path" in report.stopped
    assert "lower path.lambda or path.qfilter_hz" in report.stopped and "Hz" in report.stopped
    assert len(report.passes) == 1 and report.passes[0].learned is None
    assert not (report.run_dir / "feedforward-0001.npz").exists()


def test_a_pass_blown_off_its_path_ends_at_once_and_is_not_learned_from(tmp_path: Path) -> None:
    scenario = tmp_path / "storm.yaml"
    base = load_scenario("nominal")
    assert base.wind is None
    scenario.write_text(
        "description: gusts of 4 m/s during passes\nwind:\n  gust_std: 4.0\n  gust_tau: 3.0\n"
    )
    config = _config(tmp_path, **{"max_path_error_m: 20.0": "max_path_error_m: 3.0 "})
    report = fly_run(
        options(tmp_path, FIGURE_EIGHT, scenario=str(scenario), inner_loop=None, iterations=2,
                config=config)
    )  # fmt: skip
    (p,) = report.passes
    assert (p.outcome, p.kind) == ("aborted", "strayed"), (p.kind, p.reason)
    assert "from the planned path" in p.reason and "safety.max_path_error_m 3 m" in p.reason
    assert report.exit_code == 1 and p.learned is None
    assert p.path is not None and p.path["max_m"] > 2.5
    log = read_iteration_log(p.log, decode_mavlink=False)
    aborts = [e for e in log.events if e.kind == "abort"]
    assert aborts and aborts[0].data["end"] == "strayed"
    assert log.outcome is not None and log.outcome["outcome"] == "aborted"
    assert dataclasses.asdict(p)["path"] == p.path


def test_the_reports_ground_track_renders_in_headless_chromium(
    learned: RunReport, tmp_path: Path
) -> None:
    out = tmp_path / "report"
    assert main(["report", str(learned.run_dir), "--out", str(out), "--json"]) == 0
    page = out / "report.html"
    text = page.read_text(encoding="utf-8")
    assert "<h2>Path</h2>" in text and "ground track" in text and "path rms (m)" in text
    seen = probe(page, tmp_path / "profile")
    # a figure per pass, the ITAE per pass and the ground track, all decoded, no errors
    assert seen == {"errors": [], "images": PASSES + 2, "broken": 0}
    img = matplotlib.image.imread(out / "path.png")[:, :, :3]
    half = img.shape[1] // 2
    for panel in (img[:, :half], img[:, half:]):  # the track and the errors both drawn
        coloured = np.any(np.abs(panel - panel.mean(axis=2, keepdims=True)) > 0.1, axis=2)
        assert np.mean(coloured) > 0.005
