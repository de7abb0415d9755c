"""The learning margin, predicted against what learning over the truth actually does."""

from __future__ import annotations

import math
import re
from functools import cache

import numpy as np
import pytest
from arducopter_truth import (
    CANDIDATES,
    LEAN_LIMIT,
    RECOMMENDED,
    SOLO_SINE,
    Learning,
    fly_law,
    fly_law_over,
    fly_paper_targets,
    fly_targets,
    hover_reference,
    learn_passes,
    measured_factor,
)

from solo_ilc.config import load_config
from solo_ilc.control.closed_loop import IlsmcOuter, PassSetup, simulate_pass
from solo_ilc.control.identification import (
    LoopIdentification,
    excitation,
    identify_loop,
    model_loop,
)
from solo_ilc.control.ilsmc import IlsmcGains, IlsmcLaw, learning_rates
from solo_ilc.control.inner_model import PaperCascadeModel, SecondOrderLoopModel
from solo_ilc.control.iteration import IlsmcLearner
from solo_ilc.control.learning import zero_phase_lowpass
from solo_ilc.control.margin import (
    LearningMarginError,
    MarginReport,
    learning_map,
    learning_margin,
    qfilter_gain,
    suggest_learning,
)
from solo_ilc.control.pid import PidGains
from solo_ilc.control.plant import AttitudePlant
from solo_ilc.mission import load_mission

CFG = load_config()
PAPER_GAINS = IlsmcGains((50.0, 50.0, 20.0), 10.0, 0.9)  # Table 2


@cache
def identified(dt: float) -> LoopIdentification:
    """ArduCopter's loop as the excitation flight identifies it."""
    ex = excitation(dt, math.radians(10.0))
    x1, x2 = fly_targets(np.asarray(ex.offsets), dt)
    return identify_loop(ex.offsets, x1, x2, dt)


def margin_of(ident: LoopIdentification, lrn: Learning) -> MarginReport:
    return learning_margin(
        ident.second_order,
        lrn.gains,
        ident.loop,
        lead=lrn.lead,
        qfilter_hz=lrn.qfilter_hz,
        rates=lrn.rates,
    )


# ---- the paper's cascade, where everything is known ------------------------------------


def paper_setup(inertia_scale: float) -> tuple[PaperCascadeModel, PidGains]:
    il = CFG.inner_loop
    pid = PidGains(il.kp, il.ki, il.kd)
    i_hat = tuple(inertia_scale * v for v in CFG.vehicle.inertia)
    return PaperCascadeModel(pid, (i_hat[0], i_hat[1], i_hat[2]), CFG.controller.dt), pid


def test_an_exact_model_learns_at_one_minus_lambda_at_every_frequency() -> None:
    dt = 0.01
    exact, _ = paper_setup(1.0)
    second = SecondOrderLoopModel((9.0, 7.0, 4.5), (1.1, 0.9, 0.45))
    for model in (exact, second):
        rep = learning_margin(model, PAPER_GAINS, model_loop(model, dt))
        for a in rep.axes:
            assert a.factor == pytest.approx(0.1, abs=1e-9)
            assert a.low_freq_factor == pytest.approx(0.1, abs=1e-9)
            assert a.first_sample_factor == pytest.approx(0.1, abs=1e-12)
            assert a.pass_pole_radius < 1.0
        assert rep.ok


def test_paper_cascade_with_a_heavier_inertia_estimate_as_flown() -> None:
    """I_hat = 1.2 I (eq. (64)): the immediate answer is 1.2 G, |1 - 0.9 * 1.2| = 0.08;
    at Nyquist the law's mis-scaled c and mu terms add to it (T/G = 1.305 with c dt = 0.5),
    and the factor flown pass over pass is 0.175 there, as predicted."""
    dt = CFG.controller.dt
    model, pid = paper_setup(1.2)
    truth = model_loop(PaperCascadeModel(pid, CFG.vehicle.inertia, dt), dt)
    rep = learning_margin(model, PAPER_GAINS, truth)
    roll = rep.axes[0]
    assert roll.first_sample_factor == pytest.approx(0.08, abs=1e-9)
    assert roll.peak_hz == pytest.approx(50.0)
    assert roll.factor == pytest.approx(abs(1 - 0.9 * 1.3053), abs=1e-3)
    assert rep.ok
    ref = hover_reference(8.0, dt)
    lrn = Learning(PAPER_GAINS)

    def fly(u0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        learner = IlsmcLearner(PAPER_GAINS, model, ref, u_ilc=u0.copy())
        setup = PassSetup(
            plant=AttitudePlant(CFG.vehicle.inertia, dt),
            reference=ref,
            disturbance=np.zeros((ref.n, 3)),
            inner=pid,
        )
        log = simulate_pass(setup, IlsmcOuter(learner, learning=False))
        return log.x1, log.x2

    freqs = np.array([0.3, 10.0, 45.0])
    predicted = np.abs(1.0 - 0.9 * learning_map(model, PAPER_GAINS, truth, freqs) / model.gain())
    for f, want in zip(freqs, predicted, strict=True):
        np.testing.assert_allclose(measured_factor(fly, ref, model, lrn, f), want, atol=1e-3)


def test_margin_over_the_identified_paper_cascade_is_the_exact_one() -> None:
    """Identified from an excitation flight, the paper's loop gives the same check: the
    ARX's near-copy of the PID integral beside the law's own (a pole at 1 - 1e-6) changes
    neither the factor nor the verdict."""
    dt = CFG.controller.dt
    model, pid = paper_setup(1.2)
    ex = excitation(dt, math.radians(10.0))
    x1, x2 = fly_paper_targets(np.asarray(ex.offsets), dt, pid, CFG.vehicle.inertia)
    ident = identify_loop(ex.offsets, x1, x2, dt)
    exact = model_loop(PaperCascadeModel(pid, CFG.vehicle.inertia, dt), dt)
    got = learning_margin(model, PAPER_GAINS, ident.loop)
    want = learning_margin(model, PAPER_GAINS, exact)
    assert got.ok and want.ok
    for g, w in zip(got.axes, want.axes, strict=True):
        assert g.factor == pytest.approx(w.factor, abs=2e-3)
        assert g.low_freq_factor == pytest.approx(w.low_freq_factor, abs=2e-3)
        assert g.first_sample_factor == pytest.approx(w.first_sample_factor, abs=2e-3)


# ---- ArduCopter's loop: predicted against flown ----------------------------------------


PROBES = [
    (0.01, Learning(PAPER_GAINS), (3.0, 10.0, 30.0)),  # diverges at 30 Hz (roll 1.2)
    (0.02, Learning(IlsmcGains((30.0, 30.0, 30.0), 10.0, 0.9)), (3.0, 15.0)),  # 1.3-2.0
    (0.01, CANDIDATES["prototype c5 mu2 l0.5 Q2"], (0.4, 3.0)),
    (0.01, Learning(IlsmcGains((5.0, 5.0, 5.0), 2.0, 0.5)), (0.4, 40.0)),
    (0.01, RECOMMENDED, (0.4, 1.5, 3.0)),
    (0.02, RECOMMENDED, (0.4, 1.5, 3.0)),
]


@pytest.mark.parametrize(("dt", "lrn", "freqs"), PROBES)
def test_factor_flown_at_one_frequency_is_the_predicted_one(
    dt: float, lrn: Learning, freqs: tuple[float, ...]
) -> None:
    """Tolerance 2 % (measured agreement 0.1-0.5 %): one pass with a sinusoidal learned
    term over the real cascade, then eq. (60), against the identified model's F(f)."""
    ident = identified(dt)
    model = ident.second_order
    assert all(a.pass_pole_radius < 1 for a in margin_of(ident, lrn).axes)
    ref = hover_reference(8.0, dt)
    tg = learning_map(model, lrn.gains, ident.loop, np.array(freqs), lrn.rates)
    q = qfilter_gain(np.array(freqs), lrn.qfilter_hz, dt)[:, None]
    predicted = q * np.abs(1.0 - lrn.gains.lam * tg / np.array(model.gain()))
    fly = fly_law_over(model, lrn, ref)
    for f, want in zip(freqs, predicted, strict=True):
        got = measured_factor(fly, ref, model, lrn, f)
        np.testing.assert_allclose(got, want, rtol=0.02, atol=1e-3, err_msg=f"{f} Hz")


def test_paper_gains_over_arducopter_at_dt_001_diverge_at_the_predicted_rate() -> None:
    """The factors the check names (roll 1.19, pitch 2.32, yaw 1.58 at 29, 32, 5 Hz) are
    how fast the learned term's pass-to-pass change grows once its sharpest part leads
    (measured over passes 9-10: roll 1.2, yaw 1.5-1.6; the pass-to-pass change of u_ilc
    is lambda G^-1 Q S, so this is S's growth too)."""
    dt = 0.01
    ident = identified(dt)
    rep = margin_of(ident, Learning(PAPER_GAINS))
    assert not rep.ok
    factors = np.array([a.factor for a in rep.axes])
    assert np.all(factors > 1.0)
    with pytest.raises(
        LearningMarginError,
        match=r"roll: \|1 - lambda T/G\| reaches 1\.\d+ at \d+\.\d Hz > 1: learning diverges",
    ):
        rep.require()
    ref = load_mission(SOLO_SINE, dt).reference
    lrn = Learning(PAPER_GAINS)
    u = np.zeros((ref.n, 3))
    steps = []
    for _ in range(10):
        law = IlsmcLaw(PAPER_GAINS, ident.second_order, ref, u, lean_limit=LEAN_LIMIT)
        x1, x2 = fly_law(law, dt)
        nxt, _ = lrn.update(ident.second_order, ref, u, x1, x2)
        steps.append(np.linalg.norm(nxt - u, axis=0))
        u = nxt
    growth = np.array(steps[-1]) / np.array(steps[-2])
    assert np.all(growth > 1.0), growth  # the change grows pass over pass: divergence
    # roll and yaw have settled on their sharpest component (pitch, at 2.4/pass, still
    # mixes in its slower ones after ten passes)
    np.testing.assert_allclose(growth[[0, 2]], factors[[0, 2]], rtol=0.06)


def test_paper_gains_over_arducopter_at_dt_002_blow_up_within_ten_passes() -> None:
    dt = 0.02
    ident = identified(dt)
    rep = margin_of(ident, Learning(PAPER_GAINS))
    assert not rep.ok
    assert rep.axes[1].pass_pole_radius > 1.0  # pitch: the law over this loop is unstable
    assert "pitch: the law over this loop is unstable within a pass" in rep.message
    # the advice names gains that do hold within a pass, checked here over the same loop
    found = re.fullmatch(r"lower c or mu \(c ([0-9.]+), mu ([0-9.]+) hold\)", rep.advice[1])
    assert found, rep.advice[1]
    c, mu = float(found[1]), float(found[2])
    assert c < PAPER_GAINS.c[1] and mu < PAPER_GAINS.mu
    lower = Learning(IlsmcGains((c, c, c), mu, PAPER_GAINS.lam))
    assert margin_of(ident, lower).axes[1].pass_stable
    assert rep.axes[0].factor > 5.0 and rep.axes[2].factor > 1.0
    ref = load_mission(SOLO_SINE, dt).reference
    table = learn_passes(ref, ident.second_order, Learning(PAPER_GAINS), 10)
    best = table.min(axis=0)
    assert table[-1, 1] > 5 * best[1] and table[-1, 2] > 5 * best[2], table


@pytest.mark.parametrize("dt", [0.01, 0.02])
def test_recommended_gains_learn_tenfold_and_leave_the_held_axis_no_worse(dt: float) -> None:
    """c 10, mu 5, lambda 0.7, lead 0, Q 2 Hz, S from the angles' differences, 10 passes
    of missions/solo-sine.yaml over ArduCopter's cascade (measured: 255-343x on roll and
    pitch, 24x on the held yaw)."""
    ident = identified(dt)
    rep = margin_of(ident, RECOMMENDED)
    assert rep.ok and max(a.factor for a in rep.axes) < 0.4, rep.message
    ref = load_mission(SOLO_SINE, dt).reference
    table = learn_passes(ref, ident.second_order, RECOMMENDED, 10)
    ratio = table[0] / table[-1]
    assert ratio[0] >= 10 and ratio[1] >= 10, table
    assert table[-1, 2] <= table[0, 2], table
    # the same gains learning from the gyro rates stall near e1 = dt x1d'' / (2 c)
    gyro = learn_passes(ref, ident.second_order, CANDIDATES["recommended, S from gyro"], 10)
    assert np.all(gyro[-1, :2] > 5 * table[-1, :2])


# ---- suggestions, reports, helpers -------------------------------------------------------


def test_suggestions_make_the_margin_hold_or_say_none_can() -> None:
    ident = identified(0.01)
    model = ident.second_order
    sug = suggest_learning(model, PAPER_GAINS, ident.loop)
    assert sug.qfilter_hz is not None and sug.qfilter_hz < 10.0
    rep = learning_margin(model, PAPER_GAINS, ident.loop, qfilter_hz=sug.qfilter_hz)
    assert rep.ok and max(a.factor for a in rep.axes) <= sug.target + 1e-9
    roll_lam = sug.per_axis_lam[0]
    assert roll_lam is not None and roll_lam < PAPER_GAINS.lam
    lower = IlsmcGains(PAPER_GAINS.c, PAPER_GAINS.mu, roll_lam)
    assert learning_margin(model, lower, ident.loop).axes[0].factor <= sug.target + 1e-9
    # and it shows in the report's advice, with the numbers
    text = learning_margin(model, PAPER_GAINS, ident.loop).message
    assert f"lower lambda to {roll_lam:.2f}" in text
    assert "add a Q-filter below" in text
    # a pass that is itself unstable: neither way helps
    ident2 = identified(0.02)
    sug2 = suggest_learning(ident2.second_order, PAPER_GAINS, ident2.loop)
    assert sug2.per_axis_lam[1] is None and sug2.per_axis_qfilter_hz[1] is None
    assert sug2.lam is None and sug2.qfilter_hz is None


def test_a_frozen_axis_cannot_fail_the_check() -> None:
    ident = identified(0.01)
    gains = IlsmcGains((5.0, 5.0, 5.0), 2.0, 0.5)
    free = learning_margin(ident.second_order, gains, ident.loop)
    assert not free.axes[2].ok  # yaw creeps past 1 near 17 Hz without a Q-filter
    frozen = learning_margin(ident.second_order, gains, ident.loop, learn_axes=(True, True, False))
    assert frozen.ok
    assert "yaw: not learning (frozen)" in frozen.message


def test_learning_margin_refuses_a_negative_lead() -> None:
    ident = identified(0.01)
    with pytest.raises(ValueError, match="lead"):
        learning_margin(ident.second_order, PAPER_GAINS, ident.loop, lead=-1)


def test_q_gain_is_what_the_update_filter_does_to_a_sinusoid() -> None:
    dt = 0.01
    t = np.arange(20000) * dt
    for fc, f in ((2.0, 0.5), (2.0, 2.0), (2.0, 4.0), (10.0, 12.0)):
        x = np.sin(2 * np.pi * f * t)[:, None] * np.ones(3)
        y = zero_phase_lowpass(x, fc, dt)
        mid = slice(5000, 15000)
        got = np.sqrt(np.mean(y[mid, 0] ** 2) / np.mean(x[mid, 0] ** 2))
        assert qfilter_gain(np.array([f]), fc, dt)[0] == pytest.approx(got, rel=1e-3)


def test_learning_rates_difference_angles_on_the_circle_and_mark_what_is_unknown() -> None:
    dt = 0.01
    x1 = np.zeros((5, 3))
    x1[:, 2] = [3.1, -3.13, -3.10, -3.08, -3.06]  # yaw through +-pi
    x2 = np.full((5, 3), 7.0)
    valid = np.array([True, True, False, True, True])
    rates, ok = learning_rates(x1, x2, dt, "difference", valid)
    assert ok.tolist() == [True, False, False, True, False]
    two_pi = 2 * math.pi
    assert rates[0, 2] == pytest.approx((-3.13 + two_pi - 3.1) / dt)
    assert rates[3, 2] == pytest.approx(0.02 / dt)
    assert np.all(np.isfinite(rates))
    same, ok2 = learning_rates(x1, x2, dt, "measured", valid)
    assert same is x2 and ok2.tolist() == valid.tolist()
