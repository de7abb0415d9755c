"""Identifying the loop in the way: the excitation, the fits, and the refusals."""

from __future__ import annotations

import math

import numpy as np
import pytest
from arducopter_truth import fly_paper_targets, fly_targets
from scipy.signal import butter, sosfiltfilt

from solo_ilc.config import load_config
from solo_ilc.control.identification import (
    IdentificationError,
    LoopModel,
    excitation,
    identify_loop,
    model_loop,
    nrmse,
)
from solo_ilc.control.inner_model import PaperCascadeModel, SecondOrderLoopModel
from solo_ilc.control.pid import PidGains

CFG = load_config()
Vec3 = tuple[float, float, float]
LEAN = math.radians(10.0)


def fly_model(loop: LoopModel, offsets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(x1, x2) of a linear loop flying ``offsets`` from rest."""
    out = [ax.simulate(offsets[:, i]) for i, ax in enumerate(loop.axes)]
    return np.stack([o[:, 0] for o in out], 1), np.stack([o[:, 1] for o in out], 1)


@pytest.mark.parametrize("dt", [0.01, 0.02])
def test_excitation_starts_and_ends_at_hover_within_its_budgets(dt: float) -> None:
    ex = excitation(dt, LEAN)
    u = np.asarray(ex.offsets)
    assert ex.duration == pytest.approx(u.shape[0] * dt)
    settle = round(ex.settle / dt)
    assert settle > 0
    assert np.all(u[:settle] == 0.0) and np.all(u[-settle:] == 0.0)
    assert np.max(np.hypot(u[:, 0], u[:, 1])) <= LEAN + 1e-12
    assert np.max(np.abs(u[:, 2])) <= LEAN / 2 + 1e-12
    steps = np.max(np.abs(np.diff(u, axis=0)), axis=0)
    assert np.all(steps <= np.radians([0.15, 0.15, 0.03]) + 1e-12)
    # every axis moves, each on its own frequencies: the three are nearly uncorrelated
    assert np.all(np.sqrt(np.mean(u**2, axis=0)) > math.radians(0.1))
    corr = np.corrcoef(u.T)
    assert np.max(np.abs(corr - np.eye(3))) < 0.1


def test_excitation_refuses_budgets_it_cannot_meet() -> None:
    with pytest.raises(ValueError, match="band_hz"):
        excitation(0.02, LEAN, band_hz=(0.1, 30.0))
    with pytest.raises(ValueError, match="lean_budget"):
        excitation(0.01, 0.0)
    with pytest.raises(ValueError, match="periods"):
        excitation(0.01, LEAN, band_hz=(0.05, 10.0), body=20.0)


def test_recovers_a_known_second_order_loop_through_gaps() -> None:
    dt = 0.01
    truth = SecondOrderLoopModel((9.0, 7.0, 4.5), (1.1, 0.9, 0.45))
    loop = model_loop(truth, dt)
    ex = excitation(dt, LEAN)
    x1, x2 = fly_model(loop, np.asarray(ex.offsets))
    rng = np.random.default_rng(1)
    valid = rng.random(ex.n) > 0.03  # 3 % of the samples lost
    x1[~valid] = np.nan  # and what a lost sample held is never read
    x2[~valid] = np.nan
    ident = identify_loop(ex.offsets, x1, x2, dt, valid)
    np.testing.assert_allclose(ident.second_order.wn, truth.wn, rtol=1e-9)
    np.testing.assert_allclose(ident.second_order.zeta, truth.zeta, rtol=1e-9)
    f = np.linspace(0.01, 50.0, 200)
    np.testing.assert_allclose(
        ident.loop.frequency_response(f), loop.frequency_response(f), atol=1e-8
    )
    for a in ident.axes:
        assert a.nrmse_angle < 1e-8 and a.nrmse_rate < 1e-8
        assert a.trusted_hz == pytest.approx(50.0)
        assert a.instant_gain == pytest.approx(a.wn**2, rel=1e-9)


@pytest.mark.parametrize("dt", [0.01, 0.02])
def test_arducopter_loop_model_predicts_flights_it_was_not_fitted_on(dt: float) -> None:
    ex = excitation(dt, LEAN)
    x1, x2 = fly_targets(np.asarray(ex.offsets), dt)
    ident = identify_loop(ex.offsets, x1, x2, dt)
    for a in ident.axes:
        assert a.nrmse_angle < 0.005 and a.nrmse_rate < 0.01, a
        assert a.dc_gain == pytest.approx(1.0, abs=0.005)  # the rate PID's integrator
        assert a.trusted_hz == pytest.approx(0.5 / dt)
    # another excitation (other phases, 12 deg): the model runs free from rest, stated
    # bound NRMSE angle < 0.005, rate < 0.01 (measured 0.0001-0.003 and 0.0003-0.006)
    other = excitation(dt, math.radians(12.0), seed=3)
    y1, y2 = fly_targets(np.asarray(other.offsets), dt)
    p1, p2 = fly_model(ident.loop, np.asarray(other.offsets))
    for i in range(3):
        assert nrmse(y1[:, i], p1[:, i]) < 0.005
        assert nrmse(y2[:, i], p2[:, i]) < 0.01
    # the lag the paper's eq. (53) does not have: the law's second-order fit is no
    # one-step model of this loop (its own one-step NRMSE is 0.2-0.35)
    assert all(a.one_step_nrmse > 0.15 for a in ident.axes)


@pytest.mark.parametrize(
    ("inertia", "tol"),
    [
        # a sphere has no gyroscopic torque: the cascade is exactly linear, so is the fit
        ((0.0164, 0.0164, 0.0164), 1e-9),
        # the Solo's Table 1 inertia: (I_yy - I_zz) q r couples the axes the excitation
        # moves at once, by a fraction of a percent of the response; nothing else differs
        (CFG.vehicle.inertia, 5e-3),
    ],
)
def test_identification_agrees_with_the_paper_cascade_when_that_is_the_loop(
    inertia: tuple[float, float, float], tol: float
) -> None:
    dt = CFG.controller.dt
    il = CFG.inner_loop
    gains = PidGains(il.kp, il.ki, il.kd)
    ex = excitation(dt, LEAN)
    x1, x2 = fly_paper_targets(np.asarray(ex.offsets), dt, gains, inertia)
    ident = identify_loop(ex.offsets, x1, x2, dt)
    exact = PaperCascadeModel(gains, inertia, dt)
    # G = B D of eqs. (55)-(59) is what x2 does in the sample after a target step
    np.testing.assert_allclose(
        [a.instant_gain for a in ident.axes], exact.gain(), rtol=max(tol, 1e-4) / 100
    )
    f = np.linspace(0.01, 50.0, 200)
    scale = np.array([1.0, dt])  # x1 per unit target, and x2 dt: the same size
    want = model_loop(exact, dt).frequency_response(f) * scale
    np.testing.assert_allclose(ident.loop.frequency_response(f) * scale, want, atol=tol)


def test_refuses_a_hover_without_excitation() -> None:
    dt = 0.01
    rng = np.random.default_rng(0)
    n = 2000
    u = 1e-5 * rng.standard_normal((n, 3)) + np.array([0.0, 0.0, 2.0])  # hover, heading 2
    x1, x2 = fly_targets(u - np.array([0.0, 0.0, 2.0]), dt)
    with pytest.raises(
        IdentificationError,
        match=r"roll: target RMS about hover 0\.00\d deg < 0\.100 deg: no excitation",
    ):
        identify_loop(u, x1 + np.array([0.0, 0.0, 2.0]), x2, dt)


def test_refuses_a_single_sine_however_well_it_predicts_itself() -> None:
    dt = 0.01
    t = np.arange(2000) * dt
    u = np.radians(5.0) * np.sin(2 * np.pi * 0.4 * t)[:, None] * np.ones(3)
    u += 1e-5 * np.random.default_rng(0).standard_normal(u.shape)
    x1, x2 = fly_targets(u, dt)
    with pytest.raises(IdentificationError, match="do not excite the loop"):
        identify_loop(u, x1, x2, dt)


def test_refuses_a_fit_too_poor_to_trust() -> None:
    dt = 0.01
    ex = excitation(dt, LEAN)
    x1, x2 = fly_targets(np.asarray(ex.offsets), dt)
    rng = np.random.default_rng(2)
    x1n = x1 + math.radians(0.3) * rng.standard_normal(x1.shape)
    x2n = x2 + math.radians(1.5) * rng.standard_normal(x2.shape)
    with pytest.raises(IdentificationError, match=r"NRMSE angle \d\.\d+, rate \d\.\d+ > 0\.100"):
        identify_loop(ex.offsets, x1n, x2n, dt)


def test_gyro_vibration_above_the_learning_band_is_not_held_against_the_model() -> None:
    """A real gyro carries vibration no loop model predicts (ArduCopter's SITL quad: pitch
    rate NRMSE 0.133 unfiltered, 0.024 at 10 Hz): judged below ``judge_hz`` the loop is
    identified as from a clean record; judged over every frequency it is refused."""
    dt = 0.01
    ex = excitation(dt, LEAN)
    x1, x2 = fly_targets(np.asarray(ex.offsets), dt)
    clean = identify_loop(ex.offsets, x1, x2, dt)
    rng = np.random.default_rng(3)
    hp = butter(4, 20.0 * 2 * dt, btype="high", output="sos")  # vibration above 20 Hz
    buzz = sosfiltfilt(hp, math.radians(3.0) * rng.standard_normal(x2.shape), axis=0)
    x2v = x2 + buzz
    with pytest.raises(IdentificationError, match=r"rate \d\.\d+ > 0\.100"):
        identify_loop(ex.offsets, x1, x2v, dt, judge_hz=math.inf)
    judged = identify_loop(ex.offsets, x1, x2v, dt)
    for a in judged.axes:
        assert a.nrmse_rate < 0.05 and a.nrmse_angle < 0.02, a
    # the loop the margin is checked over answers as the clean record's where learning acts
    f = np.linspace(0.05, 5.0, 100)
    got, want = judged.loop.frequency_response(f), clean.loop.frequency_response(f)
    assert np.max(np.abs(got - want)) < 0.05 * np.max(np.abs(want))


def test_refuses_records_too_short_or_misshapen() -> None:
    ex = excitation(0.01, LEAN)
    u = np.asarray(ex.offsets)
    with pytest.raises(ValueError, match="must all be"):
        identify_loop(u, u[:-1], u, 0.01)
    x1, x2 = fly_targets(u, 0.01)
    valid = np.arange(ex.n) % 3 != 0  # every third sample lost: no run of 4 lags survives
    with pytest.raises(IdentificationError, match="too few usable samples: 0 to fit"):
        identify_loop(u, x1, x2, 0.01, valid)
