"""Formations flown on the bundled simulator, in lockstep: one simulator per member (a real
child process each, booted under its slot), one service, the real links, real MCAP logs.

Two vehicles that differ (B has 28 % more drag) fly tests/formation/leg.waypoints (12 m north
at 2 m/s) side by side; a member blown towards the other ends the pass for both
("separation"); one member's link blackout ends the pass for both; and a new vehicle seeded
from A's run starts far closer to its path, unless its margin refuses the seed."""

from __future__ import annotations

import asyncio
import contextlib
import io
import itertools
import json
from pathlib import Path
from typing import Any

import pytest
import yaml

from solo_ilc.cli import main
from solo_ilc.formation.run import FormationOptions, FormationReport, FormationRun
from solo_ilc.formation.spec import load_formation
from solo_ilc.log import latest_feedforward, load_feedforward, read_iteration_log
from solo_ilc.replay.mcap_replay import replay_mcap
from solo_ilc.service.run_report import Console
from tests.report.test_browser import probe
from tests.service.service_harness import fly_run, options

pytestmark = pytest.mark.slow
HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
LEG = HERE / "leg.waypoints"
PASSES = 3
TIMEOUT_S = 300.0
DRAGGY = {"airframe": {"drag": 0.32, "inertia_mismatch": [0.85, 0.85, 0.9]}}


def _formation(
    tmp_path: Path, separation: float, a: dict[str, Any], b: dict[str, Any], axis: str = "east"
) -> Path:
    doc = {
        "mission": str(LEG),
        "min_separation_m": separation,
        "vehicles": [
            {"name": "A", "sysid": 1, "offset": {axis: -3.0}, **a},
            {"name": "B", "sysid": 2, "offset": {axis: 3.0}, **b},
        ],
    }
    path = tmp_path / "formation.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def _fly(tmp_path: Path, formation: Path, iterations: int) -> FormationReport:
    base = options(tmp_path, LEG, scenario="nominal", inner_loop=None, iterations=iterations)
    run = FormationRun(FormationOptions(load_formation(formation), base), Console(json_output=True))

    async def go() -> FormationReport:
        return await asyncio.wait_for(run.main(), TIMEOUT_S)

    return asyncio.run(go())


def _events(log: str) -> list[Any]:
    return list(read_iteration_log(log).events)


@pytest.fixture(scope="module")
def flown(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any]]:
    """The formation through the CLI, as a user flies it: its --json and its run."""
    tmp = tmp_path_factory.mktemp("formation")
    formation = _formation(tmp, 4.0, {}, {"simulator": {"overrides": DRAGGY}})
    run = tmp / "run"
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = main([
            "fly", "--formation", str(formation), "--iterations", str(PASSES), "--run",
            str(run), "--json", "--no-plot", "--no-progress", "--scenario", "nominal",
        ])  # fmt: skip
    assert code == 0, out.getvalue()[-2000:]
    return run, json.loads(out.getvalue())


def test_two_different_vehicles_learn_their_own_paths_and_the_formation_tightens(
    flown: tuple[Path, dict[str, Any]],
) -> None:
    run, doc = flown
    assert [p["outcome"] for p in doc["passes"]] == ["completed"] * PASSES
    form = [p["formation"]["rms_m"] for p in doc["passes"]]
    assert all(b < a for a, b in itertools.pairwise(form)), form
    assert form[0] / form[-1] > 3.0, form  # lambda 0.5: about halved each pass
    assert doc["formation"]["first"]["rms_m"] == form[0]
    assert doc["formation"]["last"]["rms_m"] == form[-1]
    for name in ("A", "B"):
        v = doc["vehicles"][name]
        path_rms = [p["path"]["rms_m"] for p in v["passes"]]
        assert all(b < a for a, b in itertools.pairwise(path_rms)), (name, path_rms)
        per_pass = [p["vehicles"][name]["path"]["rms_m"] for p in doc["passes"]]
        assert per_pass == path_rms
        # its own run directory: its logs, its store, each learned from its own passes
        mdir = run / f"vehicle-{name}"
        assert [p["log"] for p in v["passes"]] == [
            str(mdir / f"iter-{j:04d}.mcap") for j in range(PASSES)
        ]
        for j in range(PASSES):
            outcome = read_iteration_log(mdir / f"iter-{j:04d}.mcap").outcome
            assert outcome is not None and outcome["outcome"] == "completed"
        found = latest_feedforward(mdir)
        assert found is not None and found[1].iteration == PASSES
    # each identified its own drag: the simulators differ as the formation file says
    drag = {
        n: load_feedforward(run / f"vehicle-{n}" / "feedforward-0002.npz").meta["path"]["drag"]
        for n in ("A", "B")
    }
    assert abs(drag["A"]["drag"] - 0.25) < 0.01 and abs(drag["B"]["drag"] - 0.32) < 0.01
    saved = json.loads((run / "formation.json").read_text())
    assert saved["passes"] == doc["passes"] and saved["format"] == "solo-ilc formation v1"


def test_the_members_fly_their_passes_from_their_own_slots(
    flown: tuple[Path, dict[str, Any]],
) -> None:
    run, doc = flown
    pairs = doc["passes"][-1]["formation"]["pairs"]
    assert list(pairs) == ["A-B"]
    assert doc["formation"]["closest_planned_m"] == pytest.approx(6.0)
    for p in doc["passes"]:
        assert 5.0 < p["closest_m"] < 7.0, p  # 6 m apart, as planned, within the errors
    for name, east in (("A", -3.0), ("B", 3.0)):
        scenario = yaml.safe_load((run / f"vehicle-{name}" / "scenario.yaml").read_text())
        assert scenario["home"]["lon"] != pytest.approx(149.165230, abs=1e-7)
        log = read_iteration_log(run / f"vehicle-{name}" / "iter-0000.mcap")
        planned = log.planned_path()
        assert planned is not None
        # booted under its slot, each flies the mission in its own frame where it stands
        assert abs(float(planned[0][0, 1])) < 0.01, (name, east)


def test_a_pair_closer_than_the_minimum_in_flight_ends_the_pass_for_both(
    tmp_path: Path,
) -> None:
    """B 6 m ahead of A along the leg, with more drag: unlearned, it lags its plan more than
    A does (pass 0 of the formation above: up to 0.9 m apart from plan), so the pair closes
    in below the 5.5 m minimum."""
    path = _formation(tmp_path, 5.5, {}, {"simulator": {"overrides": DRAGGY}}, axis="north")
    r = _fly(tmp_path, path, 1)
    assert r.exit_code == 1
    (p,) = r.passes
    assert {e.kind for e in p.ends.values()} == {"separation"}
    reason = p.ends["A"].reason
    assert "apart" in reason and "formation.min_separation_m 5.5 m" in reason
    assert "A and B" in reason or "B and A" in reason
    for name in ("A", "B"):
        log = r.members[name].passes[0].log
        aborts = [e for e in _events(log) if e.kind == "abort"]
        assert aborts and aborts[0].data["end"] == "separation"
        assert any(e.kind == "info" and e.message.startswith("commanded") for e in _events(log))


def test_one_members_link_loss_ends_the_pass_for_all(tmp_path: Path) -> None:
    faults = {"faults": {"blackout": {"start": 2.0, "duration": 2.0}}}
    blackout = {"simulator": {"overrides": faults}}
    path = _formation(tmp_path, 4.0, {}, blackout)
    r = _fly(tmp_path, path, 1)
    assert r.exit_code == 1
    (p,) = r.passes
    assert p.ends["B"].kind == "link_lost"
    assert p.ends["A"].kind == "formation"
    assert p.ends["A"].reason.startswith("B: link_lost: ")
    a_log = r.members["A"].passes[0].log
    abort = next(e for e in _events(a_log) if e.kind == "abort")
    assert abort.message.startswith("B: link_lost") and abort.data["end"] == "formation"
    assert any(e.kind == "info" and e.message.startswith("commanded") for e in _events(a_log))


def _single(tmp_path: Path, name: str, *, warm: Path | None, config: Path | None = None) -> Any:
    scenario = tmp_path / f"{name}.yaml"
    scenario.write_text(yaml.safe_dump({"inner_loop": "arducopter", **DRAGGY}))
    kw: dict[str, Any] = {"warm_start": warm}
    if config is not None:
        kw["config"] = config
    opts = options(
        tmp_path, LEG, scenario=str(scenario), inner_loop=None, run_dir=tmp_path / name, **kw
    )
    return fly_run(opts)


def test_a_new_vehicle_seeded_from_another_starts_far_closer_to_its_path(
    flown: tuple[Path, dict[str, Any]], tmp_path: Path
) -> None:
    """B's vehicle (28 % more drag, another inertia) seeded from A's run. Its cold first
    pass would be worse than A's cold first pass (more drag, same plan), so half of A's is
    a bar below B's own half: the seed's drag is A's (B's is identified from its own first
    pass), and that mismatch is what remains."""
    run, doc = flown
    source = run / "vehicle-A"
    cold = doc["vehicles"]["A"]["passes"][0]["path"]["rms_m"]
    r = _single(tmp_path, "warm", warm=source)
    assert r.exit_code == 0, r.stopped
    (p,) = r.passes
    assert p.path is not None and p.path["rms_m"] < 0.5 * cold, (p.path, cold)
    ff0 = load_feedforward(tmp_path / "warm" / "feedforward-0000.npz")
    assert ff0.meta["warm_start"]["source"] == str(source)
    assert ff0.path_accel is not None and abs(ff0.path_accel).max() > 0.05
    # what it learns next from there is what replay computes from its log
    learned = (tmp_path / "warm" / "feedforward-0001.npz").read_bytes()
    assert replay_mcap([p.log]).feedforward.to_bytes() == learned


def test_a_seed_the_receiving_vehicle_could_not_learn_from_is_refused(
    flown: tuple[Path, dict[str, Any]], tmp_path: Path
) -> None:
    text = (REPO / "config" / "solo.yaml").read_text()
    old = "  lambda: 0.5\n  qfilter_hz: 0.5 "
    assert old in text
    text = text.replace(old, "  lambda: 1.0\n  qfilter_hz: 3.0 ")  # path: lambda 1, Q 3 Hz
    config = tmp_path / "solo.yaml"
    config.write_text(text)
    run, _ = flown
    with pytest.raises(Exception) as err:
        _single(tmp_path, "refused", warm=run / "vehicle-A", config=config)
    assert "refusing the warm start" in str(err.value) and "margin" in str(err.value)
    assert not list((tmp_path / "refused").glob("iter-*.mcap")), "no pass flown"


def test_the_report_of_a_formation_is_its_page_and_one_report_per_member(
    flown: tuple[Path, dict[str, Any]], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run, doc = flown
    out = tmp_path / "report"
    assert main(["report", str(run), "--out", str(out)]) == 0
    said = capsys.readouterr().out
    for p in doc["passes"]:
        rms = p["formation"]["rms_m"]
        assert f"formation pass {p['seq']}: completed, error RMS {rms:.3g} m" in said
    page = out / "report.html"
    text = page.read_text(encoding="utf-8")
    assert text.count("<tr><td>") == PASSES and "Formation error per pass" in text
    for name in ("A", "B"):
        assert f'href="vehicle-{name}/report.html"' in text
        member = (out / f"vehicle-{name}" / "report.html").read_text(encoding="utf-8")
        assert member.count("<h2>pass ") == PASSES
    seen = probe(page, tmp_path / "profile")
    assert seen == {"errors": [], "images": 1, "broken": 0}
