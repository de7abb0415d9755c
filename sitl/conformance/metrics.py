"""The conformance metrics, with shared/conformance/README.md's definitions ("Results").

Steps: per edge of the target, t10, rise 10-90 %, overshoot, 2 % settling and steady error.
Sines: amplitude ratio and lag of a least-squares fit at the test frequency. Multisine: a
second order plus delay fitted to the response, and gain and phase by DFT at each excited
frequency. Time in s, angles in deg; results in the README's units (ms, %, deg).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.linalg import expm
from scipy.optimize import least_squares
from scipy.signal import lfilter

Array = npt.NDArray[np.float64]
SINE_SETTLE_S = 2.5  # the fit starts this long after the sine does
SETTLE_BAND = 0.02
STEADY_S = 1.0
MULTISINE_START_S = 3.0
MULTISINE_FIT_END_S = 24.0
MULTISINE_DFT_S = 20.0
OFFSET_HOLD_S = (1.0, 3.0)  # the response's offset: its mean over the last 2 s of the hold
FIT_DT_S = 0.001
MAX_DELAY_MS = 250


@dataclass(frozen=True)
class StepEdge:
    t_step: float
    frm: float
    to: float
    t10_ms: float
    rise_ms: float
    overshoot_pct: float
    settle_ms: float
    steady_err_deg: float


@dataclass(frozen=True)
class SineFit:
    ratio: float
    lag_ms: float


@dataclass(frozen=True)
class SecondOrderFit:
    wn: float  # rad/s
    zeta: float
    delay_ms: float
    nrmse: float


@dataclass(frozen=True)
class FrequencyPoint:
    f_hz: float
    gain: float
    phase_deg: float


def _crossing(t: Array, s: Array, level: float) -> float:
    """First time s reaches level, linearly interpolated between samples (NaN: never)."""
    above = np.nonzero(s >= level)[0]
    if above.size == 0:
        return math.nan
    i = int(above[0])
    if i == 0:
        return float(t[0])
    s0, s1 = s[i - 1], s[i]
    return float(t[i - 1] + (level - s0) / (s1 - s0) * (t[i] - t[i - 1]))


def step_edges(t: Array, target: Array, response: Array) -> list[StepEdge]:
    """Every change of the target, each measured up to the next change (or the end)."""
    changes = np.nonzero(np.diff(target) != 0.0)[0] + 1
    bounds = [*changes.tolist(), len(t)]
    edges = []
    for k, i in enumerate(changes.tolist()):
        end = bounds[k + 1]
        a, b = float(target[i - 1]), float(target[i])
        tw, yw = t[i:end], response[i:end]
        s = (yw - a) / (b - a)
        # the tests step on whole tenths of a second; the first sample with the new
        # target comes up to a sampling interval (8-12 ms on the SITL) after it
        t_step = math.floor(float(t[i]) * 10.0 + 1e-6) / 10.0
        t_end = float(t[end - 1]) if end == len(t) else float(t[end])
        t10, t90 = _crossing(tw, s, 0.1), _crossing(tw, s, 0.9)
        outside = np.nonzero(np.abs(s - 1.0) > SETTLE_BAND)[0]
        settled_from = 0 if outside.size == 0 else int(outside[-1]) + 1
        settle = math.nan if settled_from >= len(tw) else float(tw[settled_from]) - t_step
        last = tw >= t_end - STEADY_S
        edges.append(
            StepEdge(
                t_step=t_step,
                frm=a,
                to=b,
                t10_ms=(t10 - t_step) * 1e3,
                rise_ms=(t90 - t10) * 1e3,
                overshoot_pct=max(0.0, float(s.max()) - 1.0) * 100.0,
                settle_ms=settle * 1e3,
                steady_err_deg=float(np.mean(b - yw[last])),
            )
        )
    return edges


def _sine_phasor(t: Array, y: Array, f_hz: float) -> complex:
    w = 2.0 * math.pi * f_hz
    basis = np.column_stack([np.sin(w * t), np.cos(w * t), np.ones_like(t)])
    (a, b, _), *_ = np.linalg.lstsq(basis, y, rcond=None)
    return complex(a, b)  # a sin + b cos = |a + ib| sin(wt + arg)


def sine_fit(t: Array, target: Array, response: Array, f_hz: float, start_s: float) -> SineFit:
    window = t >= start_s + SINE_SETTLE_S
    ref = _sine_phasor(t[window], target[window], f_hz)
    resp = _sine_phasor(t[window], response[window], f_hz)
    lag = (math.atan2(ref.imag, ref.real) - math.atan2(resp.imag, resp.real) + math.pi) % (
        2.0 * math.pi
    ) - math.pi
    return SineFit(ratio=abs(resp) / abs(ref), lag_ms=lag / (2.0 * math.pi * f_hz) * 1e3)


def _held_input(t: Array, u: Array) -> tuple[Array, Array]:
    """The target held from each sample on the fit's 1 ms grid, and each sample's index."""
    ms = np.rint(t / FIT_DT_S).astype(int)
    ms -= ms[0]
    grid = np.zeros(ms[-1] + 1)
    for k in range(len(ms)):
        grid[ms[k] :] = u[k]
    return grid, ms


def _second_order(wn: float, zeta: float, u: Array) -> Array:
    """The exact response to u held over each 1 ms step (zero-order hold), from rest."""
    a = np.array([[0.0, 1.0, 0.0], [-wn * wn, -2.0 * zeta * wn, wn * wn], [0.0, 0.0, 0.0]])
    m = expm(a * FIT_DT_S)
    (a11, a12), (a21, a22) = m[:2, :2]
    b1, b2 = m[0, 2], m[1, 2]
    # C (zI - Ad)^-1 Bd with C = [1, 0], in powers of 1/z
    num = [0.0, b1, a12 * b2 - a22 * b1]
    den = [1.0, -(a11 + a22), a11 * a22 - a12 * a21]
    return np.asarray(lfilter(num, den, u), dtype=np.float64)


def second_order_fit(t: Array, target: Array, response: Array) -> SecondOrderFit:
    """x'' = wn^2 (u(t - tau) - x) - 2 zeta wn x', tau on the 1 ms grid, over 3-24 s."""
    hold = (t >= OFFSET_HOLD_S[0]) & (t < OFFSET_HOLD_S[1])
    y = response - float(np.mean(response[hold]))
    u, idx = _held_input(t, target)
    window = (t >= MULTISINE_START_S) & (t <= MULTISINE_FIT_END_S)
    yw, iw = y[window], idx[window]

    def residual(p: Array, delay: int) -> Array:
        shifted = np.concatenate([np.zeros(delay), u[: len(u) - delay]])
        out: Array = _second_order(abs(p[0]), abs(p[1]), shifted)[iw] - yw
        return out

    def fit(delay: int, start: Array) -> tuple[float, Array]:
        r = least_squares(residual, start, args=(delay,), method="lm", x_scale=[10.0, 1.0])
        return float(r.cost), np.abs(np.asarray(r.x, dtype=np.float64))

    # every 10 ms first, each fit starting from the last, then each 1 ms around the best
    fits: dict[int, tuple[float, Array]] = {}
    start = np.array([8.0, 1.0])
    for d in range(0, MAX_DELAY_MS + 1, 10):
        fits[d] = fit(d, start)
        start = fits[d][1]
    coarse = min(fits, key=lambda d: fits[d][0])
    for d in range(max(0, coarse - 9), min(MAX_DELAY_MS, coarse + 9) + 1):
        if d not in fits:
            fits[d] = fit(d, fits[coarse][1])
    delay = min(fits, key=lambda d: fits[d][0])
    wn, zeta = fits[delay][1]
    res = residual(np.array([wn, zeta]), delay)
    nrmse = math.sqrt(float(np.mean(res**2))) / float(np.std(yw))
    return SecondOrderFit(float(wn), float(zeta), float(delay), nrmse)


def frequency_response(
    t: Array, target: Array, response: Array, freqs_hz: list[float]
) -> list[FrequencyPoint]:
    """DFT of response over reference across the multisine's 20 s, phase unwrapped upwards."""
    window = (t >= MULTISINE_START_S) & (t < MULTISINE_START_S + MULTISINE_DFT_S)
    tw, uw, yw = t[window], target[window], response[window]
    ratios = []
    for f in freqs_hz:
        e = np.exp(-2j * math.pi * f * tw)
        ratios.append(complex(np.sum(yw * e) / np.sum(uw * e)))
    phases = np.unwrap(np.angle(np.array(ratios)))
    return [
        FrequencyPoint(f, abs(r), math.degrees(float(p)))
        for f, r, p in zip(freqs_hz, ratios, phases, strict=True)
    ]


def off_axis_max(target: Array, response: Array) -> float:
    """The largest departure of an axis the test does not move from its (held) target."""
    return float(np.max(np.abs(response - target)))


def shaped_rms(t_ours: Array, ours: Array, t_theirs: Array, theirs: Array, edge_s: float) -> Array:
    """RMS per axis of (ours - theirs) at their sample times, ours interpolated, away from
    the first and last ``edge_s`` of the test."""
    keep = (t_theirs >= edge_s) & (t_theirs <= t_ours[-1] - edge_s)
    diff = np.column_stack(
        [np.interp(t_theirs[keep], t_ours, ours[:, i]) - theirs[keep, i] for i in range(3)]
    )
    out: Array = np.sqrt(np.mean(diff**2, axis=0))
    return out
