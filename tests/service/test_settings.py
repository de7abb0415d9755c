"""The service's config sections are validated at load: the file and the key, every time."""

from __future__ import annotations

from pathlib import Path

import pytest

from solo_ilc.config import DEFAULT_CONFIG, REPO_ROOT, load_config
from solo_ilc.configio import ConfigError
from solo_ilc.control.inner_model import SecondOrderLoopModel
from solo_ilc.control.iteration import IlsmcLearner
from solo_ilc.mission import load_mission
from solo_ilc.service.inner_loop import LoopKind, make_learner


def _with(tmp_path: Path, old: str, new: str) -> Path:
    text = DEFAULT_CONFIG.read_text()
    assert old in text, old
    path = tmp_path / "solo.yaml"
    path.write_text(text.replace(old, new))
    return path


@pytest.mark.parametrize(
    ("old", "new", "key", "says"),
    [
        ("  settle_s: 1.0", "  settle_s: -1.0", "fly.settle_s", "must be >= 0"),
        ("  pass_mode: GUIDED ", "  pass_mode: LOITER ", "fly.pass_mode", "must be one of"),
        ("  safe_mode: LOITER", "  safe_mode: HOVERING", "safety.safe_mode", "unknown"),
        ("  link_loss_s: 0.3", "  link_loss_s: .nan", "safety.link_loss_s", "finite"),
        ("  mu: 5.0", "  mu: 250.0", "arducopter.mu", "2/dt"),
        ("  lambda: 0.7", "  lambda: 2.5", "arducopter.lambda", "must be < 2"),
        ("  learn_axes: filtered", "  learn_axes: some", "arducopter.learn_axes", "one of"),
        ("  still_lambda: 0.2", "  still_lambda: 0.8", "arducopter.still_lambda",
         "at most lambda (0.7)"),
        ("  still_qfilter_hz: 1.5", "  still_qfilter_hz: 3.0", "arducopter.still_qfilter_hz",
         "at most qfilter_hz (2)"),
        ("  qfilter_edges: tapered", "  qfilter_edges: even", "arducopter.qfilter_edges",
         "one of"),
        ("  rates: difference", "  rates: gyro", "arducopter.rates", "one of"),
        ("  heartbeat_timeout_s: 3.0", "  heartbeat_timout_s: 3.0", "link.heartbeat_timout_s",
         "unknown key"),
        ("  ready_timeout_s: 120.0", "  ready_timeout_s: 0.0", "preflight.ready_timeout_s",
         "must be > 0"),
        ("  retry_s: 2.0", "  retry_s: fast", "preflight.retry_s", "number"),
    ],
)  # fmt: skip
def test_a_bad_value_names_the_file_and_the_key(
    tmp_path: Path, old: str, new: str, key: str, says: str
) -> None:
    path = _with(tmp_path, old, new)
    with pytest.raises(ConfigError) as err:
        load_config(path)
    assert err.value.file == str(path)
    assert err.value.key == key, str(err.value)
    assert says in str(err.value)


def test_the_shipped_sections_load_and_the_profile_overrides_the_controller() -> None:
    cfg = load_config()
    c = cfg.arducopter_controller()
    assert (c.c, c.mu, c.lam, c.qfilter_hz) == ((20.0, 20.0, 10.0), 5.0, 0.7, 2.0)
    assert cfg.arducopter.rates == "difference" and cfg.arducopter.learn_axes == "filtered"
    assert (cfg.arducopter.still_lambda, cfg.arducopter.still_qfilter_hz) == (0.2, 1.5)
    assert cfg.arducopter.qfilter_edges == "tapered"
    assert c.dt == cfg.controller.dt and c.u_ilc_limit == cfg.controller.u_ilc_limit
    assert cfg.controller.lam == 0.9, "the paper loop keeps Table 2"
    assert cfg.fly.pass_mode == "GUIDED" and cfg.safety.safe_mode == "LOITER"


def test_the_profile_says_how_an_axis_whose_reference_does_not_move_learns(
    tmp_path: Path,
) -> None:
    mission = load_mission(REPO_ROOT / "missions" / "solo-sine.yaml", 0.01)  # yaw held
    model = SecondOrderLoopModel((9.5, 7.5, 5.2), (1.1, 0.9, 0.5))

    def learner(kind: LoopKind, text: str | None = None) -> IlsmcLearner:
        cfg = load_config(
            _with(tmp_path, "  learn_axes: filtered", text) if text else DEFAULT_CONFIG
        )
        return make_learner(kind, model, cfg, mission, 0.35)

    filtered = learner("arducopter")
    assert filtered.learn_axes == (True, True, True)
    assert filtered.axis_lam == (0.7, 0.7, 0.2) and filtered.axis_qfilter_hz == (2.0, 2.0, 1.5)
    assert filtered.qfilter_edges == "tapered"
    moving = learner("arducopter", "  learn_axes: moving")
    assert moving.learn_axes == (True, True, False) and moving.axis_lam is None
    alike = learner("arducopter", "  learn_axes: all")
    assert alike.learn_axes == (True, True, True)
    assert (alike.axis_lam, alike.axis_qfilter_hz) == (None, None)
    paper = learner("paper")  # eq. (53)'s loop learns every axis alike, as it was tuned
    assert (paper.learn_axes, paper.axis_lam, paper.axis_qfilter_hz, paper.qfilter_edges) == (
        (True, True, True), None, None, "odd"
    )  # fmt: skip
