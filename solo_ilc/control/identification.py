"""Identifying the loop in the way: what ArduCopter's own attitude loop does with a target.

Seen from the companion, the "plant" is the vehicle's closed attitude loop, not eq. (53):
the law's model of it (``inner_model``) is a belief, and the learning gain's margin
(``margin``) has to be checked against the loop as it is. This module holds

- ``excitation``: per-axis target offsets around hover for a short identification flight;
- ``LoopModel``: a per-axis linear model of the loop at the control rate, target u_hat in,
  measured (x1, x2) out, as a discrete state space (so the margin check can close the
  outer law around it); ``model_loop`` is the loop an ``InnerLoopModel`` believes in;
- ``identify_loop``: from measured (u_hat, x1, x2) on the control grid, the law's
  ``SecondOrderLoopModel`` and a richer ``LoopModel`` (ARX with a few lags), with the fit
  quality on held-out data; a fit too poor to trust, or data without excitation, is
  refused with the numbers.

Conventions: sample k carries the measurement x(k) and the target u_hat(k) that answered
it and was held until sample k + 1, as the simulator's lockstep and the pass runner do.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.signal import butter, sosfiltfilt

from solo_ilc.control.angles import wrap_pi_array
from solo_ilc.control.inner_model import InnerLoopModel, SecondOrderLoopModel
from solo_ilc.control.pid import PidMemory

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]
BoolArray = NDArray[np.bool_]
Vec3 = tuple[float, float, float]
AXES = ("roll", "pitch", "yaw")


class IdentificationError(ValueError):
    """The data cannot give a model worth trusting; the message carries the numbers."""


# ---- the excitation flight -----------------------------------------------------------

# Two thirds of what a Solo's input shaping takes in one step and stays linear: the shaped
# rate jumps by step / ATC_INPUT_TC and may change by ATC_ACCEL_x_MAX per 400 Hz tick, so
# a step beyond ATC_ACCEL_x_MAX * ATC_INPUT_TC / 400 becomes an acceleration-limited ramp
# (360 deg/s^2: 0.225 deg roll and pitch; 70 deg/s^2: 0.044 deg yaw).
EXCITATION_MAX_STEP: Vec3 = (math.radians(0.15), math.radians(0.15), math.radians(0.03))


@dataclass(frozen=True)
class Excitation:
    """Target offsets (rad, (N, 3)) to add to the hover attitude, one row per sample.

    Zero for ``settle`` seconds at both ends, so the flight starts and ends at the settled
    hover state; in between a multisine per axis, each axis on its own frequencies so the
    three can be flown at once and told apart.
    """

    dt: float
    offsets: FloatArray
    settle: float

    @property
    def n(self) -> int:
        return int(self.offsets.shape[0])

    @property
    def duration(self) -> float:
        return self.n * self.dt


def excitation(
    dt: float,
    lean_budget: float,
    *,
    yaw_budget: float | None = None,
    max_step: Vec3 = EXCITATION_MAX_STEP,
    band_hz: tuple[float, float] | None = None,
    body: float = 20.0,
    settle: float = 1.5,
    seed: int = 0,
) -> Excitation:
    """A short identification flight: multisine target offsets within the lean budget.

    ``lean_budget`` (rad) bounds the total lean hypot(roll, pitch) of the target; yaw
    swings up to ``yaw_budget`` (default half the lean budget). ``max_step`` (rad per
    axis) bounds how far the target moves from one sample to the next: ArduCopter's input
    shaping turns a larger step into an acceleration-limited ramp, which no linear model
    describes (``EXCITATION_MAX_STEP`` says how much a Solo takes; for another vehicle,
    two thirds of ATC_ACCEL_x_MAX * ATC_INPUT_TC / SCHED_LOOP_RATE). The components are
    spread logarithmically over ``band_hz`` (default 0.1 Hz to 90 % of Nyquist, where the
    learning map must be known) with amplitudes falling as 1/f, i.e. an equal share of
    the step budget each, and random phases (``seed``) to keep the crest factor low.
    ``body`` seconds of multisine are blended in and out over one second each.
    """
    if not dt > 0:
        raise ValueError(f"dt must be positive, got {dt}")
    if not 0 < lean_budget < math.pi / 2:
        raise ValueError(f"lean_budget must be in (0, pi/2) rad, got {lean_budget}")
    ybud = lean_budget / 2.0 if yaw_budget is None else yaw_budget
    if not ybud > 0:
        raise ValueError(f"yaw_budget must be positive, got {ybud}")
    if not all(r > 0 for r in max_step):
        raise ValueError(f"max_step must be positive on every axis, got {max_step}")
    nyq = 0.5 / dt
    lo, hi = band_hz if band_hz is not None else (0.1, 0.9 * nyq)
    if not 0 < lo < hi < nyq:
        raise ValueError(f"band_hz must satisfy 0 < low < high < Nyquist {nyq:g} Hz, got {lo, hi}")
    if body * lo < 2.0:
        raise ValueError(f"body {body:g} s holds fewer than 2 periods of {lo:g} Hz")
    n_body = round(body / dt)
    n_settle = round(settle / dt)
    t = np.arange(n_body) * dt
    n_blend = min(round(1.0 / dt), n_body // 4)
    w = np.ones(n_body)
    ramp = 0.5 - 0.5 * np.cos(np.pi * np.arange(n_blend) / n_blend)
    w[:n_blend] = ramp
    w[n_body - n_blend :] = ramp[::-1]
    # frequencies on the body's own grid (whole periods), interleaved across the axes
    grid = np.unique(np.round(np.geomspace(lo, hi, 30) * body)) / body
    rng = np.random.default_rng(seed)
    peaks = (lean_budget / math.sqrt(2.0), lean_budget / math.sqrt(2.0), ybud)
    offsets = np.zeros((n_body + 2 * n_settle, 3))
    for i in range(3):
        f = grid[i::3]
        phase = rng.uniform(0.0, 2.0 * math.pi, f.size)
        x = (np.sin(2.0 * math.pi * f[None, :] * t[:, None] + phase[None, :]) @ (1.0 / f)) * w
        step = float(np.max(np.abs(np.diff(x))))
        offsets[n_settle : n_settle + n_body, i] = x * min(
            peaks[i] / float(np.max(np.abs(x))), max_step[i] / step
        )
    offsets.setflags(write=False)
    return Excitation(dt=dt, offsets=offsets, settle=n_settle * dt)


# ---- linear models of the loop ---------------------------------------------------------


@dataclass(frozen=True, eq=False)
class AxisLoop:
    """One axis: s(k+1) = a s(k) + b u_hat(k), (x1(k), x2(k)) = c s(k). Deviations from
    hover, radians and rad/s; the measurement at k precedes the target answering it."""

    a: FloatArray  # (n, n)
    b: FloatArray  # (n,)
    c: FloatArray  # (2, n)

    def response(self, z: ComplexArray) -> ComplexArray:
        """(x1, x2) per unit u_hat at the points ``z`` (F,): (F, 2) complex."""
        n = self.a.shape[0]
        m = z[:, None, None] * np.eye(n)[None] - self.a[None]
        s = np.linalg.solve(m, np.broadcast_to(self.b.astype(complex), (z.size, n))[..., None])
        return np.asarray(np.einsum("on,fn->fo", self.c, s[..., 0]), dtype=np.complex128)

    def simulate(self, u: FloatArray, s0: FloatArray | None = None) -> FloatArray:
        """(x1, x2) for the targets ``u`` (N,) from the state ``s0``: (N, 2)."""
        s = np.zeros(self.a.shape[0]) if s0 is None else np.array(s0, dtype=np.float64)
        out = np.empty((u.shape[0], 2))
        for k, uk in enumerate(u):
            out[k] = self.c @ s
            s = self.a @ s + self.b * uk
        return out

    @property
    def spectral_radius(self) -> float:
        return float(np.max(np.abs(np.linalg.eigvals(self.a))))


@dataclass(frozen=True, eq=False)
class LoopModel:
    """The loop in the way, per axis, at the control sample time ``dt``.

    ``trusted_hz`` is, per axis, how far up the model is known (identified from data:
    where the record still pins it down; None: up to Nyquist, as for a model built from
    known equations). The margin check assumes nothing about the phase above it.
    """

    dt: float
    axes: tuple[AxisLoop, AxisLoop, AxisLoop]
    trusted_hz: tuple[float, float, float] | None = None

    def trusted(self, axis: int) -> float:
        return 0.5 / self.dt if self.trusted_hz is None else self.trusted_hz[axis]

    def frequency_response(self, freq_hz: FloatArray) -> ComplexArray:
        """(F, 3, 2): x1 and x2 per unit target on each axis at ``freq_hz``."""
        z = np.exp(2j * math.pi * np.asarray(freq_hz, dtype=np.float64) * self.dt)
        return np.stack([ax.response(z) for ax in self.axes], axis=1)


def _free_accel_slopes(model: InnerLoopModel) -> FloatArray:
    """(3, 3): d a_free / d (x2, integral, prev_error) per axis, at hover.

    Every model of the protocol is linear in these apart from the gyroscopic torque,
    which is quadratic in the rates and so has no slope at rest: a central difference is
    exact for what is linear and cancels what is quadratic.
    """
    out = np.zeros((3, 3))
    zero = (0.0, 0.0, 0.0)
    for i in range(3):
        e = [0.0, 0.0, 0.0]
        e[i] = 1.0
        v: Vec3 = (e[0], e[1], e[2])
        m: Vec3 = (-e[0], -e[1], -e[2])
        pairs = (
            ((v, PidMemory()), (m, PidMemory())),
            ((zero, PidMemory(integral=v)), (zero, PidMemory(integral=m))),
            ((zero, PidMemory(prev_error=v)), (zero, PidMemory(prev_error=m))),
        )
        for j, ((x2p, mp), (x2m, mm)) in enumerate(pairs):
            out[i, j] = 0.5 * (model.free_accel(x2p, mp)[i] - model.free_accel(x2m, mm)[i])
    return out


def law_coefficients(model: InnerLoopModel) -> tuple[FloatArray, FloatArray]:
    """(G, slopes): the model's gain (3,) and its free acceleration's slopes (3, 3) with
    respect to (x2, the memory's integral, its previous error), linearised at hover."""
    return np.asarray(model.gain(), dtype=np.float64), _free_accel_slopes(model)


def model_loop(model: InnerLoopModel, dt: float) -> LoopModel:
    """The loop exactly as ``model`` describes it: x1(k+1) = x1 + dt x2 (eq. (51)) and
    x2(k+1) = x2 + dt (G (u_hat - x1) + a_free) with the memory advanced by u_hat - x1.

    ``PaperCascadeModel(gains, I, dt)`` with the true inertia is eqs. (52)-(53) linearised
    at hover: the truth for the paper's cascade. Memory terms the model does not use are
    left out of the state (they would be uncontrollable integrators).
    """
    g, slopes = law_coefficients(model)
    axes: list[AxisLoop] = []
    for i in range(3):
        fx2, fi, fp = slopes[i]
        mem = [j for j, f in ((2, fi), (3, fp)) if f != 0.0]
        idx = [0, 1, *mem]
        n = len(idx)
        a = np.zeros((4, 4))
        b = np.zeros(4)
        a[0, 0], a[0, 1] = 1.0, dt
        a[1, 0], a[1, 1], a[1, 2], a[1, 3] = -dt * g[i], 1.0 + dt * fx2, dt * fi, dt * fp
        b[1] = dt * g[i]
        a[2, 0], a[2, 2], b[2] = -1.0, 1.0, 1.0  # integral += u_hat - x1
        a[3, 0], b[3] = -1.0, 1.0  # prev_error = u_hat - x1
        c = np.zeros((2, n))
        c[0, 0] = c[1, 1] = 1.0
        axes.append(AxisLoop(a[np.ix_(idx, idx)].copy(), b[idx].copy(), c))
    return LoopModel(dt=dt, axes=(axes[0], axes[1], axes[2]))


# ---- identification --------------------------------------------------------------------


@dataclass(frozen=True)
class AxisFit:
    """How well one axis was identified.

    NRMSE = |y - y_model| / |y - mean(y)| over the held-out samples, the loop model run
    free from their first sample (a simulation, not a one-step prediction).
    ``inconsistency`` is the largest difference, over 0 .. Nyquist, between the frequency
    responses fitted to the record's two halves (x1 per unit target, and x2 dt): where the
    data do not excite a frequency (or noise swamps the answer) the halves disagree,
    however well either predicts; ``trusted_hz`` is where they first differ by more than
    the tolerance (Nyquist if never).
    ``instant_gain`` is x2(k+1)'s answer to u_hat(k) per second, dx2 / (dt du): exactly
    G = B D of eq. (59) for the paper's cascade; for ArduCopter's, what the rate loop makes
    of input shaping's rate feed-forward within one sample.
    """

    axis: str
    wn: float
    zeta: float
    excitation_rms: float  # rad, of the target about hover
    nrmse_angle: float
    nrmse_rate: float
    inconsistency: float
    trusted_hz: float
    one_step_nrmse: float  # of the second-order model's own fit (angular acceleration)
    instant_gain: float  # 1/s^2
    dc_gain: float  # the loop model's x1 per unit target at rest (1 for a loop with I)
    # '' identified from the record; else why not, and the fit is the fallback's
    not_identified: str = ""


@dataclass(frozen=True)
class LoopIdentification:
    dt: float
    second_order: SecondOrderLoopModel
    loop: LoopModel
    axes: tuple[AxisFit, AxisFit, AxisFit]
    order: int

    def summary(self) -> str:
        return "; ".join(
            f"{a.axis}: wn {a.wn:.2f} rad/s, zeta {a.zeta:.2f}, held-out NRMSE angle "
            f"{a.nrmse_angle:.3f} rate {a.nrmse_rate:.3f}, trusted to {a.trusted_hz:.1f} Hz"
            for a in self.axes
        )


def _lagged(x: FloatArray, lags: int, rows: NDArray[np.intp]) -> FloatArray:
    """x(k), x(k-1), ..., x(k-lags+1) for each k in ``rows``: (len(rows), lags, ...)."""
    return np.stack([x[rows - i] for i in range(lags)], axis=1)


def _fit_arx(
    y: FloatArray, u: FloatArray, rows: NDArray[np.intp], order: int
) -> tuple[AxisLoop, FloatArray]:
    """Least squares y(k+1) = sum_i A_i y(k-i) + sum_i b_i u(k-i) + const over ``rows``
    (i < order, y = (x1, x2)), as a state space with s(k) = (y(k), .., y(k-order+1),
    u(k-1), .., u(k-order+1)); returns it and the constant's state input."""
    phi = np.concatenate(
        [
            _lagged(y, order, rows).reshape(rows.size, 2 * order),
            _lagged(u, order, rows),
            np.ones((rows.size, 1)),
        ],
        axis=1,
    )
    theta, *_ = np.linalg.lstsq(phi, y[rows + 1], rcond=None)
    ny = 2 * order
    n = ny + order - 1
    a = np.zeros((n, n))
    b = np.zeros(n)
    a[:2, :ny] = theta[:ny].T
    b[:2] = theta[ny]
    a[:2, ny:] = theta[ny + 1 : ny + order].T
    a[2:ny, : ny - 2] = np.eye(ny - 2)  # the y lags shift
    if order > 1:
        b[ny] = 1.0  # u(k) becomes u(k-1)
        a[ny + 1 :, ny : n - 1] = np.eye(order - 2)
    c = np.zeros((2, n))
    c[0, 0] = c[1, 1] = 1.0
    bias = np.zeros(n)
    bias[:2] = theta[-1]
    return AxisLoop(a, b, c), bias


def _free_run(
    loop: AxisLoop, bias: FloatArray, y: FloatArray, u: FloatArray, k0: int, order: int
) -> FloatArray:
    """(x1, x2) from sample k0 on, started from the measured lags at k0."""
    s = np.concatenate([y[k0 - np.arange(order)].reshape(-1), u[k0 - 1 - np.arange(order - 1)]])
    out = np.empty((u.shape[0] - k0, 2))
    for j, uk in enumerate(u[k0:]):
        out[j] = loop.c @ s
        s = loop.a @ s + loop.b * uk + bias
    return out


def nrmse(y: FloatArray, yhat: FloatArray) -> float:
    """|y - yhat| / |y - mean(y)|: 0 is perfect, 1 is no better than the mean."""
    spread = float(np.linalg.norm(y - np.mean(y)))
    return math.inf if spread == 0.0 else float(np.linalg.norm(y - yhat)) / spread


def _band(y: FloatArray, yhat: FloatArray, hz: float, dt: float) -> tuple[FloatArray, FloatArray]:
    """Both low-passed at ``hz`` (Butterworth, second order, zero phase), for judging the
    model where the learning acts; as they are when ``hz`` is at or above Nyquist. The
    learning never sees what its Q-filter (2 Hz) takes out, and above 10 Hz a real gyro
    carries vibration and noise no loop model predicts: ArduCopter 4.7's SITL quad, Solo
    tune, identified its pitch with held-out NRMSE angle 0.007 and rate 0.133 unfiltered
    (refused at 0.1), rate 0.024 at 10 Hz; the bundled simulator's rates, which have no
    such content, judge the same either way."""
    if not hz < 0.5 / dt or y.size < 16:
        return y, yhat
    sos = butter(2, hz * 2.0 * dt, output="sos")
    return sosfiltfilt(sos, y), sosfiltfilt(sos, yhat)


def _second_order(
    y: FloatArray, u: FloatArray, pairs: NDArray[np.intp], dt: float
) -> tuple[float, float, float]:
    """(G, a, one-step NRMSE) of x2(k+1) - x2(k) = dt (G (u_hat - x1) + a x2)."""
    reg = np.stack([u[pairs] - y[pairs, 0], y[pairs, 1]], axis=1)
    acc = (y[pairs + 1, 1] - y[pairs, 1]) / dt
    (g, a), *_ = np.linalg.lstsq(reg, acc, rcond=None)
    return float(g), float(a), nrmse(acc, reg @ np.array([g, a]))


def identify_loop(
    u_hat: FloatArray,
    x1: FloatArray,
    x2: FloatArray,
    dt: float,
    valid: BoolArray | None = None,
    *,
    order: int = 4,
    holdout: float = 1.0 / 3.0,
    max_nrmse: float = 0.1,
    judge_hz: float = 10.0,
    max_inconsistency: float = 0.05,
    min_trusted_hz: float = 2.0,
    min_excitation: float = math.radians(0.1),
    required: tuple[bool, bool, bool] = (True, True, True),
    fallback: LoopIdentification | None = None,
) -> LoopIdentification:
    """Fit the loop from measured targets, angles and rates on the control grid.

    ``u_hat`` (N, 3) is the target held from sample k to k + 1 (rad, absolute as flown);
    ``x1``, ``x2`` (N, 3) the measured angles (rad) and rates (rad/s); ``valid`` (N,)
    False where a measurement is missing. Everything is taken about the first valid
    sample's attitude (yaw on the circle), so the hover heading does not matter.

    Per axis:
    - the law's model: least squares on x2(k+1) - x2(k) = dt (G (u_hat - x1) + a x2),
      wn = sqrt(G), zeta = -a / (2 wn): the one-step prediction the law itself makes;
    - the loop model: an ARX of ``order`` lags of (x1, x2) and u_hat with a constant,
      fitted on the first 1 - ``holdout`` of the record and judged on the rest by running
      it free from the first held-out sample (NRMSE of angle and rate, both low-passed at
      ``judge_hz`` alike, see ``_band``), and by fitting
      each half of the record alone and comparing the two frequency responses: the model
      is trusted up to the first frequency where they differ by ``max_inconsistency``.

    Raises ``IdentificationError`` naming the axis and the numbers when the target barely
    moved (RMS about hover below ``min_excitation``), when too few samples are usable,
    when G comes out non-positive, when the fitted loop is unstable, when a held-out
    NRMSE exceeds ``max_nrmse``, or when the model is trusted below ``min_trusted_hz``
    (the data do not excite the loop: a single sine predicts itself perfectly and says
    nothing about the rest). An axis not ``required`` that fails any of these per-axis
    checks is not refused: it takes ``fallback``'s fit and loop (a model of the same loop
    from elsewhere, e.g. the vehicle's parameters), marked ``not_identified`` with the
    reason; without a fallback it is refused like the others.
    """
    u_hat, x1, x2 = (np.asarray(a, dtype=np.float64) for a in (u_hat, x1, x2))
    n = u_hat.shape[0]
    if u_hat.shape != (n, 3) or x1.shape != (n, 3) or x2.shape != (n, 3):
        raise ValueError(f"u_hat {u_hat.shape}, x1 {x1.shape}, x2 {x2.shape} must all be (N, 3)")
    if not dt > 0:
        raise ValueError(f"dt must be positive, got {dt}")
    if order < 2:
        raise ValueError(f"order must be >= 2, got {order}")
    if not 0 < holdout < 1:
        raise ValueError(f"holdout must be in (0, 1), got {holdout}")
    ok = np.ones(n, dtype=np.bool_) if valid is None else np.asarray(valid, dtype=np.bool_)
    if ok.shape != (n,):
        raise ValueError(f"valid must be ({n},), got {ok.shape}")
    ok = ok & np.all(np.isfinite(x1), axis=1) & np.all(np.isfinite(x2), axis=1)
    if not np.all(np.isfinite(u_hat)):
        raise IdentificationError("u_hat: every target flown must be finite")
    if not np.any(ok):
        raise IdentificationError("no valid sample to identify from")
    hover = x1[np.argmax(ok)]
    uo = wrap_pi_array(u_hat - hover)
    yo = np.where(ok[:, None], wrap_pi_array(np.where(ok[:, None], x1, hover) - hover), 0.0)
    x2z = np.where(ok[:, None], x2, 0.0)
    rms = np.sqrt(np.mean(uo[ok] ** 2, axis=0))
    # rows k whose lags back to k - order + 1 and whose successor k + 1 are measured
    lag_ok = ok.copy()
    for i in range(1, order):
        lag_ok[i:] &= ok[: n - i]
    lag_ok[: order - 1] = False
    rows = np.flatnonzero(lag_ok[:-1] & ok[1:])
    split = round((1.0 - holdout) * n)
    est = rows[rows + 1 < split]
    halves = (rows[rows < n // 2], rows[rows >= n // 2])
    starts = np.flatnonzero(lag_ok[split:]) + split
    need = 10 * (3 * order + 1)
    if min(est.size, halves[0].size, halves[1].size) < need or starts.size == 0:
        raise IdentificationError(
            f"too few usable samples: {est.size} to fit, {halves[0].size} and "
            f"{halves[1].size} in the halves (need {need} with {order} lags; gaps break lags)"
        )
    k0 = int(starts[0])
    held = np.flatnonzero(ok[k0:])
    pairs = np.flatnonzero(ok[:-1] & ok[1:])
    grid = np.linspace(0.0, 0.5, 257)  # cycles per sample, to Nyquist
    z = np.exp(2j * math.pi * grid)

    def fit_axis(i: int) -> tuple[AxisFit, AxisLoop]:
        name = AXES[i]
        if not rms[i] >= min_excitation:
            raise IdentificationError(
                f"{name}: target RMS about hover {math.degrees(rms[i]):.3f} deg < "
                f"{math.degrees(min_excitation):.3f} deg: no excitation to identify from"
            )
        y = np.stack([yo[:, i], x2z[:, i]], axis=1)
        u = uo[:, i]
        g, a, one_step = _second_order(y, u, pairs, dt)
        if not g > 0:
            raise IdentificationError(
                f"{name}: fitted gain G = {g:.4g} 1/s^2 is not positive: the rate does "
                "not answer the target error as a closed attitude loop does"
            )
        loop, bias = _fit_arx(y, u, est, order)
        radius = loop.spectral_radius
        if not radius < 1.0:
            raise IdentificationError(
                f"{name}: the fitted loop model is unstable (pole radius {radius:.4f}); "
                "the data do not describe a stable closed loop"
            )
        sim = _free_run(loop, bias, y, u, k0, order)
        nr_angle, nr_rate = (
            nrmse(*_band(y[k0 + held, j], sim[held, j], judge_hz, dt)) for j in (0, 1)
        )
        if not max(nr_angle, nr_rate) <= max_nrmse:
            raise IdentificationError(
                f"{name}: the loop model predicts held-out data with NRMSE angle "
                f"{nr_angle:.3f}, rate {nr_rate:.3f} > {max_nrmse:.3f}: too poor to trust "
                "(more excitation, less noise, or a higher order)"
            )
        ra, rb = (_fit_arx(y, u, h, order)[0].response(z) for h in halves)
        diff = np.max(np.abs(ra - rb) * np.array([1.0, dt]), axis=1)
        off = np.flatnonzero(diff > max_inconsistency)
        trusted = 0.5 / dt if off.size == 0 else float(grid[max(off[0] - 1, 0)]) / dt
        if not trusted >= min_trusted_hz:
            raise IdentificationError(
                f"{name}: the record's two halves give loops that differ by "
                f"{diff[off[0]]:.3f} (> {max_inconsistency:.3f}) at {grid[off[0]] / dt:.1f} "
                f"Hz, below {min_trusted_hz:g} Hz: the data do not excite the loop (fly "
                "the excitation)"
            )
        wn = math.sqrt(g)
        dc = float(loop.response(np.array([1.0 + 0j]))[0, 0].real)
        return (
            AxisFit(
                name,
                wn,
                -a / (2.0 * wn),
                float(rms[i]),
                nr_angle,
                nr_rate,
                float(np.max(diff)),
                trusted,
                one_step,
                float(loop.b[1]) / dt,
                dc,
            ),
            loop,
        )

    fits: list[AxisFit] = []
    loops: list[AxisLoop] = []
    for i in range(3):
        try:
            fit, loop = fit_axis(i)
        except IdentificationError as exc:
            if required[i] or fallback is None:
                raise
            fit = dataclasses.replace(fallback.axes[i], not_identified=str(exc))
            loop = fallback.loop.axes[i]
        fits.append(fit)
        loops.append(loop)
    return LoopIdentification(
        dt=dt,
        second_order=SecondOrderLoopModel(
            (fits[0].wn, fits[1].wn, fits[2].wn), (fits[0].zeta, fits[1].zeta, fits[2].zeta)
        ),
        loop=LoopModel(
            dt=dt,
            axes=(loops[0], loops[1], loops[2]),
            trusted_hz=(fits[0].trusted_hz, fits[1].trusted_hz, fits[2].trusted_hz),
        ),
        axes=(fits[0], fits[1], fits[2]),
        order=order,
    )
