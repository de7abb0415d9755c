"""The between-pass learning update, eq. (60), with the scaling its proof needs.

As printed, (60) reads u_ilc_j = u_ilc_{j-1} - D^-1 (dt B)^-1 lambda S_{j-1}. But S of
eqs. (4)/(9) already divides by dt, so a change du in the target changes S by B D du, and
the printed law gives S_j = (1 - lambda / dt) S_{j-1}: at dt = 0.01 it diverges within two
passes. Eq. (14) dropped a factor dt. The law that makes (14)-(16) true is

    u_ilc_j(k) = u_ilc_{j-1}(k) - lambda (B D)^-1 S_{j-1}(k) = ... - lambda G^-1 S_{j-1}(k)

with G the model gain (``inner_model``), giving S_j = (1 - lambda G_true/G) S_{j-1}.

Samples with unknown S (NaN: gaps, the pass's last sample) keep their learned value: a
missing sample teaches nothing, and holding is the one choice that cannot inject a step.

The Q-filter's ends (``QEdges``): filtfilt's default odd extension pins the filtered
term to its raw value at a pass's first and last samples (at 2 Hz and dt 0.01, 93 % of
white noise comes through at sample 0, 18 % in the middle). Those samples barely move S,
so eq. (60) does not contract them: under sensor noise the learned term random-walks
there pass by pass (over ArduCopter's loop it reached its 30 deg limit at the start of a
pass within five passes). Gustafsson's initial conditions ("gustafsson") filter white
noise at the ends almost as in the middle (26 % at sample 0). But S from differenced
angles carries blue noise (a second difference of the sensor noise), which Q removes in
the middle and not at an end, where a filter has no neighbours on one side to cancel
against: 60x the middle's share comes through at sample 0, still 25x at 0.1 s. "tapered"
adds what that calls for: the step lambda G^-1 S fades in and out with a raised cosine
over ``TAPER_PERIODS`` periods of the Q cutoff at each end (0.2 s at 2 Hz), so the ends
learn from the middle through Q instead of from their own noise; those samples are also
where a pass's non-repeating start state shows, which no feedforward can learn. "odd" is
kept for the setups that were tuned with it.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import NDArray
from scipy import signal

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
Vec3 = tuple[float, float, float]
AxisCutoffs = tuple[float | None, float | None, float | None]
QEdges = Literal["odd", "gustafsson", "tapered"]
TAPER_PERIODS = 0.4  # "tapered": the fade at each end, in periods of the Q cutoff


def learning_update(
    u_ilc: FloatArray,
    S: FloatArray,
    gain: Vec3,
    lam: float | Vec3,
    *,
    limit: float = np.inf,
    lead: int = 0,
    learn_axes: tuple[bool, bool, bool] = (True, True, True),
    qfilter: tuple[float | AxisCutoffs, float] | None = None,
    qfilter_edges: QEdges = "odd",
    delay: NDArray[np.int64] | None = None,
) -> FloatArray:
    """u_ilc_{j+1} from u_ilc_j and the pass's S_j, eq. (60).

    ``lam`` is one learning gain or one per axis (L and Q are diagonal: each axis learns
    on its own). ``lead`` shifts S forward by that many samples (u(k) learns from
    S(k + lead)), the standard phase-lead remedy when the loop in the way lags.
    ``learn_axes`` freezes axes whose reference carries no signal. ``qfilter`` =
    (cutoff Hz, dt) applies a zero-phase low-pass Q to the result, u_{j+1} = Q(u_j + L S_j);
    the cutoff may be given per axis (None: that axis unfiltered); ``qfilter_edges`` says
    how it treats the pass's ends (module docstring). ``delay`` (n,): samples past k at which
    u(k) reached the vehicle (``applied.learning_offsets``; negative: early): u(k) learns
    from S(k + lead + delay[k]), where what it did shows.
    """
    if u_ilc.shape != S.shape or u_ilc.ndim != 2 or u_ilc.shape[1] != 3:
        raise ValueError(f"u_ilc {u_ilc.shape} and S {S.shape} must both be (N, 3)")
    if lead < 0:
        raise ValueError(f"lead must be >= 0, got {lead}")
    if not np.all(np.isfinite(u_ilc)):
        raise ValueError("u_ilc contains non-finite values")
    n = S.shape[0]
    step = np.zeros_like(S)
    scale = -np.asarray(lam, dtype=np.float64) / np.asarray(gain, dtype=np.float64)
    at = np.arange(n) + lead + (0 if delay is None else delay)
    at = np.maximum(at, 0)  # a target that came early learns from its own sample
    inside = at < n
    step[inside] = S[at[inside]] * scale
    step[~np.isfinite(step)] = 0.0
    step[:, ~np.asarray(learn_axes, dtype=np.bool_)] = 0.0
    if qfilter is not None and qfilter_edges == "tapered":
        cutoff, dt = qfilter
        for axis, hz in enumerate(cutoff if isinstance(cutoff, tuple) else (cutoff,) * 3):
            if hz is not None:
                step[:, axis] *= edge_taper(n, round(TAPER_PERIODS / (hz * dt)))
    step += u_ilc
    if qfilter is not None:
        cutoff, dt = qfilter
        edges: QEdges = "odd" if qfilter_edges == "odd" else "gustafsson"  # the filter's part
        if isinstance(cutoff, tuple):
            step = axis_lowpass(step, cutoff, dt, edges)
        else:
            step = zero_phase_lowpass(step, cutoff, dt, edges=edges)
    return np.clip(step, -limit, limit, out=step)


def edge_taper(n: int, width: int) -> FloatArray:
    """n weights: a raised cosine from 0 at each end to 1 ``width`` samples in."""
    w = np.ones(n)
    width = min(width, n // 2)
    if width > 0:
        rise = 0.5 - 0.5 * np.cos(np.pi * np.arange(width) / width)
        w[:width] = rise
        w[n - width :] = rise[::-1]
    return w


def axis_lowpass(
    x: FloatArray, cutoffs: AxisCutoffs, dt: float, edges: QEdges = "odd"
) -> FloatArray:
    """``zero_phase_lowpass`` of each column at its own cutoff (None: left as it is)."""
    if len(cutoffs) != x.shape[1]:
        raise ValueError(f"{len(cutoffs)} cutoffs for {x.shape[1]} axes")
    out = np.array(x, dtype=np.float64)
    for hz in {c for c in cutoffs if c is not None}:
        cols = [i for i, c in enumerate(cutoffs) if c == hz]
        out[:, cols] = zero_phase_lowpass(x[:, cols], hz, dt, edges=edges)
    return out


def zero_phase_lowpass(
    x: FloatArray, cutoff_hz: float, dt: float, order: int = 2, *, edges: QEdges = "odd"
) -> FloatArray:
    """Butterworth low-pass run forward and backward along axis 0: no phase lag, |H|^2;
    the ends odd-extended or with Gustafsson's initial conditions (``edges``)."""
    nyq = 0.5 / dt
    if not 0 < cutoff_hz < nyq:
        raise ValueError(f"cutoff {cutoff_hz} Hz must be in (0, {nyq}) Hz")
    b, a = signal.butter(order, cutoff_hz / nyq)
    if edges == "gustafsson":
        y = signal.filtfilt(b, a, x, axis=0, method="gust")
    else:
        pad = min(3 * max(len(a), len(b)), x.shape[0] - 1)
        y = signal.filtfilt(b, a, x, axis=0, padlen=pad)
    return np.asarray(y, dtype=np.float64)
