"""How much of a pass's S is worth learning: the share the passes repeat.

Eq. (60) with a fixed lambda learns every pass's S in full proportion, its non-repeating
part too (sensor noise through the EKF, the instant each target lands in the vehicle's
400 Hz loop, gusts). That part stays in u_ilc and flies in every later pass: with a
per-pass contraction gamma = lambda G_true/G, the learned noise settles at a variance of
gamma / (2 - gamma) times the noise's own, 0.54x at lambda 0.7. Measured on ArduPilot's
SITL (solo-sine, stock copter defaults, passes 5-9 of 10): roll's error was 0.020 deg RMS
from one pass to the next and 0.018 deg RMS repeated, most of it noise learned in earlier
passes, both in the 0.3-1 Hz band the mission flies in, so the Q filter cannot tell them
apart.

The remedy is the Kalman gain of stochastic ILC: learn the fraction kappa = P / (P + N) of
S, P the power of its repeating part and N of the rest. Both come from two consecutive
passes in the band Q passes: the repeating part of S_j is whatever S_{j-1} predicts,
S_j = rho S_{j-1} + r (rho fitted, so a loop that contracts slower or faster than its model
says is not taken for noise), N = |r|^2 / (1 + rho^2) (the noise is in both passes) and
kappa = 1 - N / |S_j|^2. A clean loop keeps kappa near 1; at the noise floor kappa falls
towards ``KAPPA_MIN`` and the noise learned into u_ilc with it (variance
kappa gamma / (2 - kappa gamma)).

It only ever lowers the gain: for 0 < kappa <= 1, |1 - kappa z| <= max(1, |1 - z|), so a
learning margin checked at lambda (|Q| |1 - lambda T/G| < 1) still bounds every pass.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from solo_ilc.control.learning import AxisCutoffs

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
Vec3 = tuple[float, float, float]
# Never stop learning outright: a slow drift in the vehicle (battery, payload) still has
# to reach u_ilc; at 0.1 and lambda 0.7 the noise learned is 4 % of the noise's variance.
KAPPA_MIN = 0.1
_EDGE_PERIODS = 1.0  # leave out a period of the cutoff at each end: the start state shows there
# rho is fitted per band of this many frequency bins (0.3 Hz over a 20 s pass), so a loop
# that contracts each frequency by its own factor and phase is not taken for noise; the fit
# takes some of the noise with it, so kappa reads high by up to (1 - kappa) / (m + 1): 0.14
# on pure noise, 0.05 at a true 0.3 (tests/control/test_noise_gain.py)
BAND_BINS = 6


def repeatable_fraction(
    S: FloatArray,
    S_previous: FloatArray,
    cutoffs: AxisCutoffs,
    dt: float,
    kappa_min: float = KAPPA_MIN,
) -> Vec3:
    """kappa per axis (module docstring) from this pass's S and the last pass's, (n, 3)
    each with NaN where a sample is unknown, in the band below each axis's Q cutoff; 1
    where the axis has no cutoff or the two passes do not say enough."""
    if S.shape != S_previous.shape or S.ndim != 2 or S.shape[1] != 3:
        raise ValueError(f"S {S.shape} and S_previous {S_previous.shape} must both be (n, 3)")
    known = np.all(np.isfinite(S), axis=1) & np.all(np.isfinite(S_previous), axis=1)
    kappa = [
        _axis_fraction(S[:, i], S_previous[:, i], known, hz, dt, kappa_min)
        for i, hz in enumerate(cutoffs)
    ]
    return (kappa[0], kappa[1], kappa[2])


def _axis_fraction(
    s: FloatArray, s_prev: FloatArray, known: BoolArray, hz: float | None, dt: float, floor: float
) -> float:
    n = s.shape[0]
    if hz is None or not 0.0 < hz < 0.5 / dt:
        return 1.0
    edge = round(_EDGE_PERIODS / (hz * dt))
    if n <= 2 * edge + 2:
        return 1.0
    use = known.copy()
    use[:edge] = use[n - edge :] = False
    if np.count_nonzero(use) < n // 2:
        return 1.0
    # the band Q passes, in the frequency domain: an unknown sample enters as 0
    a = np.fft.rfft(np.where(use, s, 0.0))
    b = np.fft.rfft(np.where(use, s_prev, 0.0))
    inside = np.fft.rfftfreq(n, dt) <= hz
    a, b = a[inside][1:], b[inside][1:]  # bin 0 left out: the zeroed ends bias the mean
    m = BAND_BINS
    if a.size < m:
        return 1.0
    power = noise = 0.0
    for lo in range(0, a.size - a.size % m, m):
        ab, bb = a[lo : lo + m], b[lo : lo + m]
        pb = float(np.vdot(bb, bb).real)
        rho = complex(np.vdot(bb, ab)) / pb if pb > 0.0 else 0.0
        r = ab - rho * bb
        # one complex rho fitted from m bins takes 1/m of the noise with it
        noise += float(np.vdot(r, r).real) / ((1.0 - 1.0 / m) * (1.0 + abs(rho) ** 2))
        power += float(np.vdot(ab, ab).real)
    if power <= 0.0:
        return 1.0
    return float(np.clip(1.0 - noise / power, floor, 1.0))
