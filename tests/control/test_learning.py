"""Options of the learning update: phase lead, frozen axes, saturation, Q-filter and its
ends, a gain and a cutoff per axis."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np
import pytest

from solo_ilc.control.ilsmc import IlsmcGains
from solo_ilc.control.inner_model import SecondOrderLoopModel
from solo_ilc.control.iteration import IlsmcLearner
from solo_ilc.control.learning import (
    TAPER_PERIODS,
    QEdges,
    edge_taper,
    learning_update,
    zero_phase_lowpass,
)
from solo_ilc.control.reference import Reference


def test_lead_shifts_the_error_forward() -> None:
    S = np.zeros((10, 3))
    S[6] = 1.0
    out = learning_update(np.zeros((10, 3)), S, (1.0, 1.0, 1.0), 1.0, lead=2)
    assert np.flatnonzero(out[:, 0]).tolist() == [4]
    assert np.all(out[-2:] == 0.0)


def test_frozen_axis_and_saturation() -> None:
    S = np.full((5, 3), -10.0)
    out = learning_update(
        np.zeros((5, 3)), S, (1.0, 1.0, 1.0), 1.0, limit=3.0, learn_axes=(True, False, True)
    )
    np.testing.assert_array_equal(out[:, 0], 3.0)
    np.testing.assert_array_equal(out[:, 1], 0.0)


def test_q_filter_is_zero_phase_and_removes_high_frequencies() -> None:
    dt = 0.01
    t = np.arange(2000) * dt
    slow = np.sin(2 * np.pi * 0.5 * t)
    fast = 0.5 * np.sin(2 * np.pi * 20 * t)
    x = np.stack([slow + fast] * 3, axis=1)
    y = zero_phase_lowpass(x, 3.0, dt)
    mid = slice(200, 1800)
    # no lag: the slow component comes through in phase, the fast one is gone
    np.testing.assert_allclose(y[mid, 0], slow[mid], atol=0.01)
    lagged = np.roll(slow, 5)
    assert np.max(np.abs(y[mid, 0] - lagged[mid])) > 0.1


def _noise(n: int = 2000, cols: int = 3, seed: int = 1) -> np.ndarray:
    return np.random.default_rng(seed).standard_normal((n, cols))


def test_one_gain_per_axis_learns_each_axis_as_that_gain_alone() -> None:
    S, u0 = _noise(), 0.01 * _noise(seed=2)
    gain, lam = (90.0, 57.0, 27.0), (0.7, 0.5, 0.2)
    per_axis = learning_update(u0, S, gain, lam, qfilter=(2.0, 0.01))
    for i, li in enumerate(lam):
        alone = learning_update(u0, S, gain, li, qfilter=(2.0, 0.01))
        np.testing.assert_array_equal(per_axis[:, i], alone[:, i])
    # one gain given three times is the scalar gain, bit for bit
    same = learning_update(u0, S, gain, (0.7, 0.7, 0.7), qfilter=(2.0, 0.01))
    np.testing.assert_array_equal(same, learning_update(u0, S, gain, 0.7, qfilter=(2.0, 0.01)))


def test_a_cutoff_per_axis_filters_each_axis_at_its_own() -> None:
    x, dt = _noise(), 0.01
    S = np.zeros_like(x)
    out = learning_update(x, S, (1.0, 1.0, 1.0), 0.5, qfilter=((2.0, None, 1.0), dt))
    np.testing.assert_array_equal(out[:, 0], zero_phase_lowpass(x, 2.0, dt)[:, 0])
    np.testing.assert_array_equal(out[:, 1], x[:, 1])  # None: not filtered
    np.testing.assert_array_equal(out[:, 2], zero_phase_lowpass(x, 1.0, dt)[:, 2])
    alike = learning_update(x, S, (1.0, 1.0, 1.0), 0.5, qfilter=((2.0, 2.0, 2.0), dt))
    np.testing.assert_array_equal(alike, zero_phase_lowpass(x, 2.0, dt))


def test_gustafsson_ends_filter_noise_at_a_passs_ends_as_in_its_middle() -> None:
    dt = 0.01
    x = _noise(2000, 400)
    odd = zero_phase_lowpass(x, 2.0, dt)
    gust = zero_phase_lowpass(x, 2.0, dt, edges="gustafsson")
    middle = float(np.std(gust[500:1500]))
    assert middle < 0.2  # 2 Hz of a 50 Hz band
    # odd extension pins each end to its raw value: the noise comes through there
    assert np.std(odd[0]) > 0.85 and np.std(odd[-1]) > 0.5
    assert np.std(gust[0]) < 1.6 * middle and np.std(gust[-1]) < 1.6 * middle
    # away from the ends the two are the same filter
    np.testing.assert_allclose(gust[300:-300], odd[300:-300], atol=1e-6)


TOY_N, TOY_COLS = 1000, 99


def _toy_passes(
    edges: QEdges, noise: Callable[[np.random.Generator], np.ndarray], seed: int
) -> np.ndarray:
    """An iteration-domain toy with the relative degree that matters: S(k) sees u(k - 1)
    plus ``noise``, so u(0) moves no S at all. Eq. (60) contracts what Q passes in the
    middle of the pass; at its ends, only what Q ties to the middle contracts. 20 passes
    of lambda 0.7 and a 2 Hz Q at dt 0.01 on TOY_COLS independent columns; the last u."""
    rng = np.random.default_rng(seed)
    u = np.zeros((TOY_N, TOY_COLS))
    for _ in range(20):
        S = np.zeros_like(u)
        S[1:] = u[:-1]
        S += noise(rng)
        u = learning_update_cols(u, S, 0.7, (2.0, 0.01), edges)
    return u


def test_noise_does_not_walk_at_the_start_of_a_pass_through_gustafssons_q() -> None:
    def white(rng: np.random.Generator) -> np.ndarray:
        return 0.01 * rng.standard_normal((TOY_N, TOY_COLS))

    spread = {}
    for edges in ("odd", "gustafsson"):
        u = _toy_passes(edges, white, seed=3)
        spread[edges] = float(np.std(u[0])), float(np.std(u[TOY_N // 2]))
    odd_start, odd_middle = spread["odd"]
    gust_start, gust_middle = spread["gustafsson"]
    assert gust_middle == pytest.approx(odd_middle, rel=0.2)  # the same Q in the middle
    assert odd_start > 10.0 * odd_middle  # measured 22x: a random walk, nothing contracts it
    assert gust_start < 2.0 * gust_middle  # measured 1.3x


def test_blue_noise_walks_at_a_passs_ends_through_gustafssons_q_not_when_tapered() -> None:
    """The noise S gets from differenced angles: a second difference of white noise, all
    high frequency. Q removes it in the middle; at an end it has no neighbours on one side
    to cancel against, unless the step fades out there."""

    def blue(rng: np.random.Generator) -> np.ndarray:
        return 0.01 * np.diff(rng.standard_normal((TOY_N + 2, TOY_COLS)), 2, axis=0)

    spread = {}
    for edges in ("gustafsson", "tapered"):
        u = _toy_passes(edges, blue, seed=4)
        ends = np.concatenate([u[:3], u[-3:]])
        spread[edges] = float(np.std(ends)), float(np.std(u[TOY_N // 2]))
    gust_ends, gust_middle = spread["gustafsson"]
    tapered_ends, tapered_middle = spread["tapered"]
    assert tapered_middle == pytest.approx(gust_middle, rel=0.2)  # the same Q in the middle
    assert gust_ends > 30.0 * gust_middle  # measured 70x
    assert tapered_ends < 3.0 * tapered_middle  # measured 2.4x: Q ties them to the middle


def test_the_taper_fades_the_step_over_its_width_at_both_ends_only() -> None:
    w = edge_taper(100, 20)
    assert w[0] == 0.0 and w[-1] == 0.0
    np.testing.assert_array_equal(w[20:80], 1.0)
    assert np.all(np.diff(w[:21]) > 0) and np.all(np.diff(w[79:]) < 0)
    np.testing.assert_array_equal(w, w[::-1])
    # in the update: the width is TAPER_PERIODS of each axis's cutoff (then Q smooths the
    # fade: a third of the step at the ends); an unfiltered axis is not faded
    S = np.ones((400, 3))
    out = learning_update(
        np.zeros((400, 3)), S, (1.0, 1.0, 1.0), 1.0, qfilter=((2.0, 1.0, None), 0.01),
        qfilter_edges="tapered",
    )  # fmt: skip
    width = round(TAPER_PERIODS / (2.0 * 0.01))
    for end in (0, -1):
        assert -0.4 < out[end, 0] < -0.3 and -0.4 < out[end, 1] < -0.3
    assert out[width + 10, 0] == pytest.approx(-1.0, abs=0.01)
    assert out[width + 10, 1] > -0.75  # twice as wide at 1 Hz
    assert out[4 * width, 1] == pytest.approx(-1.0, abs=0.03)
    np.testing.assert_array_equal(out[:, 2], -1.0)


def learning_update_cols(
    u: np.ndarray, S: np.ndarray, lam: float, q: tuple[float, float], edges: QEdges
) -> np.ndarray:
    """``learning_update`` on many independent columns, three at a time (its (N, 3))."""
    out = np.empty_like(u)
    for c in range(0, u.shape[1], 3):
        out[:, c : c + 3] = learning_update(
            u[:, c : c + 3], S[:, c : c + 3], (1.0, 1.0, 1.0), lam, qfilter=q, qfilter_edges=edges
        )
    return out


def test_the_learner_passes_its_per_axis_gain_cutoff_and_q_ends_to_the_update() -> None:
    dt = 0.01
    ref = Reference.from_function(lambda t: np.zeros((t.size, 3)), 10.0, dt)
    model = SecondOrderLoopModel((9.5, 7.5, 5.2), (1.1, 0.9, 0.5))
    gains = IlsmcGains((10.0, 10.0, 10.0), 5.0, 0.7)
    base = IlsmcLearner(gains, model, ref, qfilter_hz=2.0, rates="difference")
    x1 = np.radians(0.1) * _noise(ref.n)
    x2 = np.zeros_like(x1)
    u_base, S = base.next_feedforward(x1, x2)
    # the per-axis fields given as the scalar ones: the same update, bit for bit
    alike = dataclasses.replace(base, axis_lam=(0.7, 0.7, 0.7), axis_qfilter_hz=(2.0, 2.0, 2.0))
    np.testing.assert_array_equal(alike.next_feedforward(x1, x2)[0], u_base)
    # a gentler yaw: roll and pitch untouched, yaw as that gain and cutoff alone
    still = dataclasses.replace(base, axis_lam=(0.7, 0.7, 0.2), axis_qfilter_hz=(2.0, 2.0, 1.0))
    u_still = still.next_feedforward(x1, x2)[0]
    np.testing.assert_array_equal(u_still[:, :2], u_base[:, :2])
    yaw = learning_update(np.zeros((ref.n, 3)), S, model.gain(), 0.2, qfilter=(1.0, dt))
    np.testing.assert_array_equal(u_still[:, 2], yaw[:, 2])
    mid = slice(200, -200)  # away from the (odd) ends: the noise learned, measured 0.15x
    assert np.std(u_still[mid, 2]) < 0.25 * np.std(u_base[mid, 2])
    gust = dataclasses.replace(base, qfilter_edges="gustafsson")
    expected = learning_update(
        np.zeros((ref.n, 3)), S, model.gain(), 0.7, qfilter=(2.0, dt), qfilter_edges="gustafsson"
    )
    np.testing.assert_array_equal(gust.next_feedforward(x1, x2)[0], expected)
