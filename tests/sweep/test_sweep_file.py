"""A bad sweep file is refused before anything runs, naming the file and the key."""

from __future__ import annotations

from pathlib import Path

import pytest
from conftest import write_sweep

from solo_ilc.cli import main
from solo_ilc.configio import ConfigError
from solo_ilc.sweep.spec import load_sweep

BASE = "base: {mission: tiny-sine.yaml, scenario: paper-5.2, inner_loop: paper}\n"


# (an axis as the sweep file writes it, the key the error must name, words it must say)
AXIS_CASES = [
    ("config.controller.lamda, values: [0.5]", "axes[0] (config.controller.lamda)",
     "unknown key"),
    ("config.controller.lambda, values: [0.5, 2.5]", "axes[0] (config.controller.lambda)",
     "must be < 2"),
    ("scenario.noise.attitude_deg, grid: {start: -1, stop: 1, num: 3}",
     "axes[0] (scenario.noise.attitude_deg)", "must be >= 0"),
    ("scenario.gusts.strenght, values: [1.0]", "axes[0] (scenario.gusts.strenght)",
     "unknown key"),
    ("controller.lambda, values: [0.5]", "axes[0].key", "must start with"),
    ("config.controller.lambda, values: [0.5], grid: {start: 0.1, stop: 1, num: 2}",
     "axes[0].key", "exactly one"),
    ("config.controller.lambda, random: {low: 1, high: 0.5, count: 2}", "axes[0]",
     "must be > low"),
    ("param.ATC_RAT_RLL_P, values: [fast]", "axes[0] (param.ATC_RAT_RLL_P)",
     "must be a number"),
]  # fmt: skip
CASES = [(f"axes: [{{key: {axis}}}]", key, words) for axis, key, words in AXIS_CASES] + [
    ("passes: 0", "passes", "must be >= 1"),
    ("report: {x: config.controller.mu}", "report.x", "not one of the axes"),
]


@pytest.mark.parametrize(("body", "key", "words"), CASES)
def test_a_bad_sweep_file_names_the_file_and_the_key(
    tmp_path: Path, body: str, key: str, words: str
) -> None:
    path = write_sweep(tmp_path, "name: bad\n" + BASE + body + "\n")
    with pytest.raises(ConfigError) as err:
        load_sweep(path)
    assert err.value.file == str(path)
    assert err.value.key == key
    assert words in err.value.message


def test_a_missing_mission_and_the_cli_exit_code(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = write_sweep(tmp_path, "name: bad\nbase: {mission: nowhere.yaml}\n")
    assert main(["sweep", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert str(path) in err and "base.mission" in err
    assert not (tmp_path / "out").exists()


def test_points_are_the_product_of_the_axes_times_the_seeds(tmp_path: Path) -> None:
    path = write_sweep(
        tmp_path,
        "name: ok\n" + BASE + "axes:\n"
        "  - {key: config.controller.lambda, grid: {start: 0.3, stop: 1.5, num: 5}}\n"
        "  - {key: scenario.noise.attitude_deg, random: {low: 0, high: 0.1, count: 3, seed: 4}}\n"
        "seeds: [0, 1]\n",
    )
    sweep = load_sweep(path)
    points = sweep.points()
    assert len(points) == 5 * 3 * 2
    assert len({p.id for p in points}) == len(points)
    lams = sorted({dict(p.settings)["config.controller.lambda"] for p in points})
    assert lams == pytest.approx([0.3, 0.6, 0.9, 1.2, 1.5])
    noise = {dict(p.settings)["scenario.noise.attitude_deg"] for p in points}
    assert len(noise) == 3 and all(0 <= n < 0.1 for n in noise)
    again = load_sweep(path).points()
    assert [p.id for p in again] == [p.id for p in points], "seeded draws repeat"
    cfg, scen, params = sweep.setup(points[-1])
    assert cfg.controller.lam == pytest.approx(1.5)
    assert scen.noise.attitude_deg == dict(points[-1].settings)["scenario.noise.attitude_deg"]
    assert params == {}
