"""The noise-adaptive learning gain: kappa, the share of a pass's S the last pass predicts.

Signals are built with known repeating and non-repeating powers in the band below the Q
cutoff, so the fraction kappa should recover is known.
"""

from __future__ import annotations

import numpy as np
import pytest

from solo_ilc.configio import ConfigError
from solo_ilc.control.ilsmc import IlsmcGains
from solo_ilc.control.inner_model import SecondOrderLoopModel
from solo_ilc.control.iteration import IlsmcLearner
from solo_ilc.control.learning import zero_phase_lowpass
from solo_ilc.control.noise_gain import BAND_BINS, KAPPA_MIN, repeatable_fraction
from solo_ilc.control.reference import Reference
from solo_ilc.log.learning_record import controller_digest, learner_from_mapping, learning_mapping

DT = 0.01
N = 2000
HZ = 2.0
T = np.arange(N) * DT
Q = (HZ, HZ, HZ)


def _band_noise(rng: np.random.Generator, rms: float) -> np.ndarray:
    """(N, 3) noise below the Q cutoff, ``rms`` per axis."""
    x = zero_phase_lowpass(rng.standard_normal((N, 3)), HZ, DT)
    return x * (rms / np.sqrt(np.mean(x**2, axis=0)))


def _sines(amp: tuple[float, float, float], phase: float = 0.0) -> np.ndarray:
    f = (0.3, 0.8, 1.5)
    s = sum(a * np.sin(2 * np.pi * fi * T + phase) for a, fi in zip(amp, f, strict=True))
    return np.repeat(np.asarray(s)[:, None], 3, axis=1)


def test_a_clean_loop_contracting_differently_per_frequency_keeps_the_full_gain() -> None:
    before = _sines((1.0, 1.0, 1.0))
    # each component contracts by its own factor and phase, as a lagging loop learns
    after = 0.2 * _sines((1.0, 0.0, 0.0), 0.3) + _sines((0.0, 0.5, 0.9), -0.2)
    kappa = repeatable_fraction(after, before, Q, DT)
    assert min(kappa) > 0.97, kappa


def test_noise_that_does_not_repeat_is_learned_at_a_small_share() -> None:
    # Two passes give ~40 bins below 2 Hz: kappa of pure noise scatters (0.12 std) about
    # the fit's own bias, 1/(m + 1) = 0.14 for bands of m = BAND_BINS = 6 bins
    kappa = np.array(
        [
            repeatable_fraction(_band_noise(rng, 1.0), _band_noise(rng, 1.0), Q, DT, kappa_min=0)
            for rng in (np.random.default_rng(s) for s in range(20))
        ]
    )
    assert kappa.mean() < 0.25, kappa.mean()
    rng = np.random.default_rng(1)
    floor = repeatable_fraction(_band_noise(rng, 1.0), _band_noise(rng, 1.0), Q, DT)
    assert min(floor) >= KAPPA_MIN


@pytest.mark.parametrize("share", [0.3, 0.5, 0.8])
def test_kappa_is_the_repeating_share_of_the_power(share: float) -> None:
    rep = _sines((1.0, 0.7, 0.4))
    rep *= np.sqrt(share / np.mean(rep**2))
    noise_rms = np.sqrt(1.0 - share)
    kappa = []
    for seed in range(60):
        rng = np.random.default_rng(seed)
        before = rep / 0.6 + _band_noise(rng, noise_rms)  # the pass before had more to learn
        after = rep + _band_noise(rng, noise_rms)
        kappa.append(repeatable_fraction(after, before, Q, DT, kappa_min=0))
    # read high by at most the per-band fit's bias (noise_gain.BAND_BINS), never low; the
    # mean of 60 scatters by 0.015
    mean = np.mean(kappa, axis=0)
    bias = (1.0 - share) / (BAND_BINS + 1)
    assert np.all(mean > share - 0.03) and np.all(mean < share + bias + 0.03), (share, mean)


def test_unknown_samples_are_left_out_and_an_axis_without_q_keeps_its_gain() -> None:
    before = _sines((1.0, 1.0, 1.0))
    after = 0.5 * before
    after[500:520] = 40.0  # garbage where the samples are unknown
    after[500:520, 1] = np.nan
    before[900, 0] = np.nan
    kappa = repeatable_fraction(after, before, (HZ, HZ, None), DT)
    assert kappa[:2] == pytest.approx((1.0, 1.0), abs=0.02)  # row 500-519 left out whole
    assert kappa[2] == 1.0
    with pytest.raises(ValueError, match="must both be"):
        repeatable_fraction(after[:, :2], before[:, :2], Q, DT)


def _learner(noise_gain: bool) -> IlsmcLearner:
    x1d = np.zeros((N + 2, 3))
    x1d[:, 0] = np.radians(5.0) * np.sin(2 * np.pi * 0.5 * np.arange(N + 2) * DT)
    model = SecondOrderLoopModel(wn=(12.0, 12.0, 4.0), zeta=(1.0, 1.0, 0.5))
    return IlsmcLearner(
        gains=IlsmcGains(c=(5.0, 5.0, 5.0), mu=2.0, lam=0.7),
        model=model,
        reference=Reference(DT, x1d),
        qfilter_hz=HZ,
        noise_gain=noise_gain,
    )


def _pass(rng: np.random.Generator, learner: IlsmcLearner) -> tuple[np.ndarray, np.ndarray]:
    """Angles and rates of a pass that tracks the reference but for band-limited noise."""
    x1 = learner.reference.x1d[:N] + np.radians(0.05) * _band_noise(rng, 1.0)
    x2 = np.gradient(x1, DT, axis=0)
    return x1, x2


def test_the_learner_scales_lambda_from_the_second_update_on() -> None:
    rng = np.random.default_rng(5)
    fixed, adaptive = _learner(False), _learner(True)
    first = _pass(rng, adaptive)
    assert adaptive.learning_gains(np.zeros((N, 3))) == (0.7, 0.7, 0.7)  # no S_{j-1} yet
    fixed.learn(*first)
    adaptive.learn(*first)
    assert np.array_equal(fixed.u_ilc, adaptive.u_ilc)  # the first update is the same
    assert adaptive.S_previous is not None
    second = _pass(rng, adaptive)
    S = adaptive.next_feedforward(*second)[1]
    gains = adaptive.learning_gains(S)
    assert max(gains) < 0.7 * 0.5, gains  # what is left is noise (kappa about 0.15)
    step_fixed = fixed.next_feedforward(*second)[0] - fixed.u_ilc
    step_adaptive = adaptive.next_feedforward(*second)[0] - adaptive.u_ilc
    assert np.max(np.abs(step_adaptive)) < 0.5 * np.max(np.abs(step_fixed))


def test_the_learning_record_carries_the_gain_and_replays_it() -> None:
    learner = _learner(True)
    rng = np.random.default_rng(11)
    learner.learn(*_pass(rng, learner))
    m = learning_mapping(learner)
    assert m["noise_gain"] is True
    back = learner_from_mapping(m, learner.reference, learner.u_ilc, "x.mcap", learner.S_previous)
    x1, x2 = _pass(rng, learner)
    assert np.array_equal(back.next_feedforward(x1, x2)[0], learner.next_feedforward(x1, x2)[0])
    # a fixed-gain setup digests as before the option existed; the adaptive one differs
    fixed = _learner(False)
    plain = learning_mapping(fixed)
    del plain["noise_gain"]
    assert controller_digest(fixed) != controller_digest(learner)
    assert learner_from_mapping(plain, fixed.reference, fixed.u_ilc, "x.mcap").noise_gain is False
    with pytest.raises(ConfigError, match=r"learning\.noise_gain"):
        learner_from_mapping({**m, "noise_gain": "yes"}, learner.reference, learner.u_ilc, "x")
