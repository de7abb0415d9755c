"""Learning over ArduCopter's own cascade (angle P, rate PID, input shaping at 400 Hz: not
the model the law was derived for) on the real simulator: the loop is identified from a
multisine first, the margin of the configured gains is checked, then ten passes learn with
S from the angles' forward difference (``arducopter.rates``)."""

from __future__ import annotations

import dataclasses
import json
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray
from service_harness import fly_run, options, sine_mission

from solo_ilc.config import load_config
from solo_ilc.control.applied import applied_inputs, delay_samples
from solo_ilc.control.identification import identify_loop
from solo_ilc.log import load_feedforward, read_iteration_log
from solo_ilc.service.preflight import PreflightError
from solo_ilc.service.run_report import RunReport

pytestmark = pytest.mark.slow
PASSES = 10
NOISY = 3


def _amplitudes(log_path: str) -> tuple[float, float]:
    """Roll and pitch amplitude (rad) flown over the middle half of a pass."""
    x1, _, valid = read_iteration_log(log_path, decode_mavlink=False).pass_grid()
    n = x1.shape[0]
    mid = x1[n // 4 : 3 * n // 4][valid[n // 4 : 3 * n // 4]]
    return float(np.ptp(mid[:, 0])) / 2, float(np.ptp(mid[:, 1])) / 2


def _itae(report: RunReport) -> NDArray[np.float64]:
    return np.array([[p.itae[a] for a in ("roll", "pitch", "yaw")] for p in report.passes])  # type: ignore[index]


def _relearned(log_path: str, **changes: object) -> NDArray[np.float64]:
    """u_ilc_{j+1} recomputed from a pass's log, with the learner's fields ``changes``,
    against the delays the log measured (as fly and replay learn: a target the vehicle held
    late is learned from at the sample it acted on; on a busy machine a few are)."""
    log = read_iteration_log(log_path, decode_mavlink=False)
    learner = dataclasses.replace(log.learner(), **changes)  # type: ignore[arg-type]
    return learner.next_feedforward(*log.pass_grid(), log.learning_delay())[0]


@dataclasses.dataclass(frozen=True)
class Flown:
    mission: Path
    report: RunReport


@pytest.fixture(scope="module")
def nominal(tmp_path_factory: pytest.TempPathFactory) -> Flown:
    """Ten passes in still air after the identification."""
    tmp_path = tmp_path_factory.mktemp("nominal")
    mission = sine_mission(tmp_path, 12.0)  # roll and pitch move; yaw is held
    opts = options(tmp_path, mission, scenario="nominal", inner_loop=None, iterations=PASSES)
    return Flown(mission, fly_run(opts))


def test_learning_over_arducopters_loop_gains_a_hundredfold_and_a_still_axis_gets_better(
    nominal: Flown,
) -> None:
    report = nominal.report
    assert report.exit_code == 0, report.stopped
    assert report.inner_loop == "arducopter"
    ident = report.identification
    assert ident is not None and ident["margin_ok"], ident
    assert all(m < 0.5 for m in ident["margin"]), ident  # measured 0.31-0.33
    assert [p.outcome for p in report.passes] == ["completed"] * PASSES
    itae = _itae(report)
    # Measured 242x (roll) and 290x (pitch); the issue asks 10x.
    assert np.all(itae[0, :2] >= 100.0 * itae[-1, :2]), f"less than 100x on roll/pitch:\n{itae}"
    # Falling every pass down to the floor. There (a pass within 10 % of the run's best)
    # it wanders: the start state settles within tolerance at a moment that varies run
    # to run, and the tapered ends leave the last 0.2 s to what Q carries there. Measured
    # over 8 runs, pass 9 rose 1.0-3.8 % above the best in 4; 20 passes of solo-sine
    # plateau within 2.1 % with no creep. At the floor no pass may exceed the best so far
    # by 10 %: a slow divergence would.
    prev, this = itae[:-1, :2], itae[1:, :2]
    best = np.minimum.accumulate(itae[:, :2], axis=0)[:-1]
    at_floor = prev < 1.1 * itae[:, :2].min(axis=0)
    assert np.all((this < prev) | (at_floor & (this < 1.1 * best))), f"not falling:\n{itae}"
    # and fast while far from it: passes 1-4 at most 0.38x the one before (measured)
    assert np.all(this[:4] < 0.5 * prev[:4]), f"not halving while far from the floor:\n{itae}"
    # The held yaw axis carries the coning coupling of roll and pitch (they swing 90 deg
    # apart): frozen, its ITAE follows their amplitude product, which learning brings up to
    # the reference's (5.89 x 5.95 -> 6.00 x 6.00 deg: +2.7 %, within 1e-4). Learning it
    # with still_lambda and still_qfilter_hz takes it below that, pass by pass.
    a0 = _amplitudes(report.passes[0].log)
    for j, p in enumerate(report.passes[1:], start=1):
        a = _amplitudes(p.log)
        frozen = itae[0, 2] * (a[0] * a[1]) / (a0[0] * a0[1])
        assert itae[j, 2] < frozen and itae[j, 2] < itae[j - 1, 2], (j, itae[:, 2])
    assert itae[-1, 2] < 0.5 * itae[0, 2], itae[:, 2]  # measured 0.37x
    log = read_iteration_log(report.passes[-1].log, decode_mavlink=False)
    learning = log.meta("solo_ilc.learning")
    profile = load_config().arducopter_controller()
    assert learning["learn_axes"] == [True, True, True]
    assert learning["axis_lambda"] == [profile.lam, profile.lam, 0.2]
    assert learning["axis_qfilter_hz"] == [profile.qfilter_hz, profile.qfilter_hz, 1.5]
    assert learning["qfilter_edges"] == "tapered"
    assert learning["c"] == list(profile.c) and learning["lambda"] == profile.lam
    assert learning["rates"] == "difference"  # S from the angles' forward difference
    # what was stored is what the record recomputes, and the per-axis fields made it
    stored = load_feedforward(report.passes[-1].learned or "").u_ilc
    np.testing.assert_array_equal(_relearned(report.passes[-1].log), stored)
    alike = _relearned(report.passes[-1].log, axis_lam=None, axis_qfilter_hz=None)
    np.testing.assert_array_equal(alike[:, :2], stored[:, :2])
    assert not np.array_equal(alike[:, 2], stored[:, 2])


def test_the_identified_model_is_the_runs_and_identification_npz_what_it_was_fitted_from(
    nominal: Flown,
) -> None:
    ident = nominal.report.identification
    assert ident is not None
    run_dir = nominal.report.run_dir
    manifest = json.loads((run_dir / "run.json").read_text())
    assert manifest["inner_loop"] == "arducopter"
    assert manifest["model"]["kind"] == "SecondOrderLoopModel"
    assert manifest["model"]["params"]["wn"] == pytest.approx(ident["wn"])
    # ... and identification.npz is what it was fitted from (docs/formats.md 4.2)
    with np.load(run_dir / "identification.npz") as z:
        dt, valid = float(z["dt"]), z["valid"]
        # the targets the vehicle held (the TIMESYNC answers time them), as the fit saw them
        u, held = applied_inputs(z["u_hat"], valid, delay_samples(z["applied_ms"], valid, dt))
        refit = identify_loop(u, z["x1"], z["x2"], dt, valid & held)
    assert list(refit.second_order.wn) == manifest["model"]["params"]["wn"]


def test_under_sensor_noise_the_learned_term_stays_small_at_the_ends_and_on_the_still_axis(
    nominal: Flown, tmp_path: Path
) -> None:
    """The `white-noise` scenario refuses the identification (too poor a fit): the run identified
    in still air goes on under noise (its run.json, identification and first feedforward)."""
    run = tmp_path / "noisy"
    run.mkdir()
    for name in ("run.json", "identification.npz", "feedforward-0000.npz"):
        shutil.copy(nominal.report.run_dir / name, run / name)
    config = tmp_path / "solo.yaml"
    text = (Path(__file__).resolve().parents[2] / "config" / "solo.yaml").read_text()
    loose = {"speed": 0.15, "lean_deg": 0.6, "rate_dps": 3.0, "yaw_deg": 0.6}
    for key, value in loose.items():  # 0.1 deg of noise never settles within 0.1 deg
        text, found = re.subn(rf"(?m)^(  settle_{key}:) [0-9.]+", rf"\g<1> {value}", text)
        assert found == 1, key
    config.write_text(text)
    report = fly_run(
        options(
            tmp_path, nominal.mission, scenario="white-noise", inner_loop="arducopter",
            iterations=NOISY, run_dir=run, config=config,
        )
    )  # fmt: skip
    assert report.exit_code == 0, report.stopped
    assert [p.outcome for p in report.passes] == ["completed"] * NOISY
    for p in report.passes:
        u = np.degrees(load_feedforward(p.learned or "").u_ilc)
        # Measured at most 0.23 deg on roll/pitch and 0.06 on yaw, anywhere in the pass
        # (12 runs), the ends no more than the middle. With Gustafsson's ends alone the
        # first and last samples reached 0.4-4.1 deg and grew pass by pass; with the Q
        # odd-extended there the start walked to the 30 deg limit on every axis within a
        # few passes, and yaw learned like the others reached 8 deg (docs/robustness.md).
        assert np.max(np.abs(u[:, :2])) < 1.0, (p.iteration, np.max(np.abs(u), axis=0))
        assert np.max(np.abs(u[:, 2])) < 0.5, (p.iteration, np.max(np.abs(u), axis=0))
        ends = np.concatenate([u[:3], u[-3:]])
        assert np.max(np.abs(ends)) <= np.max(np.abs(u[100:-100])), (p.iteration, ends)
    for p in report.passes:
        # one update from the same log with odd ends breaks, at the first samples, the
        # 1 deg the shipped ends keep: 4.8-30 deg there (30: u_ilc_limit) against the
        # stored term's 0.004-0.063 (measured, 21 passes). Gustafsson's alone vary too
        # much with the noise to bound from one run: tests/control/test_learning.py pins
        # them on a seeded toy (70x against 2.4x the middle's spread at the ends).
        odd = np.degrees(_relearned(p.log, qfilter_edges="odd"))[:3, :2]
        assert np.max(np.abs(odd)) > 1.0, odd
        # the still axis learns a small part of the noise the others would learn from it:
        # the gain alone gives 0.29 of it, the lower cutoff takes it to about 0.2 (both at
        # their configured lambda: the noise-adaptive share would scale each by its own)
        mid = slice(200, -200)
        still = _relearned(p.log, noise_gain=False)[mid, 2]
        alike = _relearned(p.log, axis_lam=None, axis_qfilter_hz=None, noise_gain=False)[mid, 2]
        assert np.std(still) < 0.3 * np.std(alike), (np.std(still), np.std(alike))


def test_the_papers_gains_over_arducopters_loop_are_refused_with_the_numbers(
    tmp_path: Path,
) -> None:
    mission = sine_mission(tmp_path, 12.0)
    config = tmp_path / "solo.yaml"
    text = (Path(__file__).resolve().parents[2] / "config" / "solo.yaml").read_text()
    # the arducopter profile set to Table 2's gains, without a Q-filter
    config.write_text(
        text.replace("c: [20.0, 20.0, 10.0]", "c: [50.0, 50.0, 20.0]")
        .replace("  mu: 5.0", "  mu: 10.0")
        .replace("  lambda: 0.7", "  lambda: 0.9")
        .replace("  qfilter_hz: 2.0 ", "  qfilter_hz: null ")
    )
    opts = options(tmp_path, mission, scenario="nominal", inner_loop=None, config=config)
    with pytest.raises(PreflightError, match=r"refusing to learn.*diverges") as err:
        fly_run(opts)
    assert "Hz" in str(err.value) and "lambda" in str(err.value)
    assert not list((tmp_path / "run").glob("iter-*.mcap")), "no pass flew"
