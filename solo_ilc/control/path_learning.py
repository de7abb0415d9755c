"""Learning the path: between passes, a correction to the planned horizontal acceleration
and to the climb rate, from the flown position and velocity against the plan.

The attitude reference of a waypoint mission is the flatness of a drag-free point mass
(``mission.flatness``); with the attitude tracked, each horizontal axis flies

    p'' = G(s) a_cmd - D p' + w,        a_cmd = a_plan + a_corr

(G: the attitude loop from reference to attitude, D: linear drag, w: what the air does).
The plan has p_d'' = a_plan, so the error e = p_d - p obeys e'' + D e' = D p_d' - w - G a_corr
+ (1 - G) a_plan, and the acceleration the next pass needs on top of this one's is the
model inverse of the error, e'' + D e' = d/dt(e_v) + D e_v. The update is

    a_corr_{j+1} = Q[ a_corr_j + lambda (d/dt(e_v) + D e_v) ]

with Q a zero-phase low-pass (the form u_{j+1} = Q(u_j + L e_j) of the attitude update, so
what Q removes cannot build up pass by pass). It contracts where |Q (1 - lambda G D_true-model)|
< 1 (``path_margin``), with G the identified attitude loop (the inner loop alone: the
ILSMC law on top only tracks better) and D anywhere within its uncertainty. Velocity is
LOCAL_POSITION_NED's own (the EKF's), so the one derivative taken is of a smooth,
filtered signal; position enters only through the metric.

Vertically, ArduCopter's GUIDED attitude target carries a climb-rate demand that its own
velocity loop tracks: climb_corr_{j+1} = Q[climb_corr_j + lambda_z e_vz] (up positive),
which contracts for any lambda_z in (0, 1] through a first-order climb loop.

Q treats a pass's ends with Gustafsson's initial conditions, and the step is not faded
there (as the attitude update's is): the inverse of a double integrator has no position
term, so what is not learned at the start is a position offset no later sample can take
back. In a steady 0.5 m/s wind, a 0.8 s fade left a 0.37 m floor on the toy of
tests/control (pass 4 onwards) where none leaves 0.06 m; a settled start in wind already
leans into it, which is what the learned start asks for. The EKF's velocity is smooth, so
the ends do not carry the blue noise that made the attitude update fade its step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from solo_ilc.configio import spec
from solo_ilc.control.inner_model import InnerLoopModel, SecondOrderLoopModel
from solo_ilc.control.learning import zero_phase_lowpass
from solo_ilc.control.margin import frequency_grid, qfilter_gain

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


@dataclass(frozen=True)
class PathLearningConfig:
    """``path:`` of config/solo.yaml: how a waypoint mission's flown path learns."""

    lam: float = field(
        default=0.5, metadata=spec(gt=0, le=1, key="lambda", doc="horizontal learning gain")
    )
    qfilter_hz: float = field(default=0.5, metadata=spec(gt=0, doc="zero-phase Q cutoff, Hz"))
    climb_lambda: float = field(default=0.5, metadata=spec(gt=0, le=1, doc="vertical gain"))
    accel_limit: float = field(
        default=2.5, metadata=spec(gt=0, le=9, doc="m/s^2: largest horizontal correction")
    )
    climb_limit: float = field(
        default=1.0, metadata=spec(gt=0, le=5, doc="m/s: largest climb-rate correction")
    )
    drag_uncertainty: float = field(
        default=0.5,
        metadata=spec(ge=0, lt=1, doc="the identified drag may be off by this share (margin)"),
    )
    min_speed: float = field(
        default=0.5, metadata=spec(gt=0, doc="m/s: a pass slower than this cannot show drag")
    )


@dataclass(frozen=True)
class AttitudeLag:
    """The attitude loop from reference to attitude as the path sees it: second order plus
    delay (the slower of roll and pitch for both horizontal axes)."""

    wn: float  # rad/s
    zeta: float
    delay_s: float = 0.0

    def response(self, omega: FloatArray) -> NDArray[np.complex128]:
        s = 1j * omega
        g = self.wn**2 / (s * s + 2.0 * self.zeta * self.wn * s + self.wn**2)
        return np.asarray(g * np.exp(-s * self.delay_s), dtype=np.complex128)


def attitude_lag(model: InnerLoopModel, c: tuple[float, float, float]) -> AttitudeLag:
    """The attitude loop as the path sees it: ArduCopter's identified loop (the slower of
    roll and pitch), or, over the paper's modelled loop, the sliding surface's own first
    order e' = -c e, critically damped at c, which is what ILSMC leaves of it."""
    if isinstance(model, SecondOrderLoopModel):
        axis = 0 if model.wn[0] <= model.wn[1] else 1
        return AttitudeLag(model.wn[axis], model.zeta[axis])
    return AttitudeLag(min(c[0], c[1]), 1.0)


class PathRefusedError(RuntimeError):
    """The path cannot be learned safely from this run (the numbers say why)."""


@dataclass(frozen=True)
class DragFit:
    """v' - a_tilt = -D v + b, least squares over a pass (b: a steady wind's share)."""

    drag: float  # 1/s
    bias: tuple[float, float]  # m/s^2 north, east
    r2: float
    samples: int
    peak_speed: float  # m/s

    def summary(self) -> str:
        return (
            f"drag {self.drag:.3f} 1/s (R^2 {self.r2:.2f}, {self.samples} samples, "
            f"up to {self.peak_speed:.1f} m/s)"
        )


@dataclass(frozen=True)
class PathMargin:
    ok: bool
    value: float  # max over frequency and drag of |Q| |1 - lambda G D/D_hat|
    peak_hz: float
    message: str


def tilt_acceleration(x1: FloatArray, accel_down: FloatArray, g: float) -> FloatArray:
    """Horizontal acceleration (N, 2) the thrust makes at attitude ``x1`` (N, 3) while the
    vehicle accelerates ``accel_down`` (m/s^2, down positive): the inverse of
    ``mission.flatness.roll_pitch_from_acceleration`` (ZYX Euler, thrust along -z body)."""
    phi, theta, psi = x1[:, 0], x1[:, 1], x1[:, 2]
    zn = np.cos(psi) * np.sin(theta) * np.cos(phi) + np.sin(psi) * np.sin(phi)
    ze = np.sin(psi) * np.sin(theta) * np.cos(phi) - np.cos(psi) * np.sin(phi)
    zd = np.cos(theta) * np.cos(phi)
    specific = (g - accel_down) / np.maximum(zd, 0.1)
    return np.column_stack([-specific * zn, -specific * ze])


def identify_drag(
    x1: FloatArray, velocity: FloatArray, valid: BoolArray, dt: float, g: float
) -> DragFit:
    """D from one pass: the measured attitude's thrust acceleration against the measured
    velocity's change. Both sides are low-passed alike (1 Hz, zero phase), so the attitude
    loop's lag and the position stream's 10 Hz steps do not read as drag."""
    ok = np.asarray(valid, dtype=np.bool_) & np.all(np.isfinite(velocity), axis=1)
    ok &= np.all(np.isfinite(x1), axis=1)
    idx = np.flatnonzero(ok)
    if len(idx) < 50:
        raise ValueError(f"only {len(idx)} samples with attitude and velocity")
    lo, hi = idx[0], idx[-1] + 1  # one contiguous stretch: gaps are filled by interpolation
    k = np.arange(lo, hi)
    vel = np.column_stack([np.interp(k, idx, velocity[idx, i]) for i in range(3)])
    att = np.column_stack([np.interp(k, idx, x1[idx, i]) for i in range(3)])
    acc = np.gradient(vel, dt, axis=0)
    tilt = tilt_acceleration(att, acc[:, 2], g)
    cut = min(1.0, 0.2 / dt)
    lhs = zero_phase_lowpass(acc[:, :2] - tilt, cut, dt, edges="gustafsson")
    v = zero_phase_lowpass(vel[:, :2], cut, dt, edges="gustafsson")
    m = len(k)
    a = np.zeros((2 * m, 3))
    a[:m, 0], a[m:, 0] = -v[:, 0], -v[:, 1]
    a[:m, 1], a[m:, 2] = 1.0, 1.0
    b = np.concatenate([lhs[:, 0], lhs[:, 1]])
    sol, *_ = np.linalg.lstsq(a, b, rcond=None)
    resid = b - a @ sol
    total = float(np.sum((b - b.mean()) ** 2))
    r2 = 1.0 - float(np.sum(resid**2)) / total if total > 0 else 0.0
    peak = float(np.max(np.hypot(vel[:, 0], vel[:, 1])))
    return DragFit(float(sol[0]), (float(sol[1]), float(sol[2])), r2, m, peak)


def path_margin(cfg: PathLearningConfig, lag: AttitudeLag, drag: float, dt: float) -> PathMargin:
    """max over frequency of |Q| |1 - lambda G (s + D_hat)/(s + D)| for D within the
    drag's uncertainty: below 1 the horizontal update contracts (module docstring)."""
    f = frequency_grid(dt)
    w = 2.0 * math.pi * f
    q = qfilter_gain(f, cfg.qfilter_hz, dt)
    g = lag.response(w)
    worst, at = 0.0, 0.0
    u = cfg.drag_uncertainty
    for true_drag in (drag * (1.0 - u), drag, drag * (1.0 + u)):
        ratio = (1j * w + drag) / (1j * w + true_drag)
        x = q * np.abs(1.0 - cfg.lam * g * ratio)
        i = int(np.argmax(x))
        if x[i] > worst:
            worst, at = float(x[i]), float(f[i])
    ok = worst < 1.0
    verdict = "the path learns" if ok else "the path would not converge"
    message = (
        f"path margin at lambda {cfg.lam:g}, Q {cfg.qfilter_hz:g} Hz, drag {drag:.3f} 1/s "
        f"(+-{100 * u:.0f} %), attitude loop wn {lag.wn:.2f} rad/s, zeta {lag.zeta:.2f}, "
        f"delay {1000 * lag.delay_s:.0f} ms: |Q| |1 - lambda G D/D_hat| <= {worst:.3f} "
        f"(peak at {at:.2g} Hz): {verdict}"
    )
    if not ok:
        message += "; lower path.lambda or path.qfilter_hz"
    return PathMargin(ok, worst, at, message)


@dataclass(frozen=True)
class PathCorrection:
    """What the next pass adds to the plan: horizontal acceleration (n, 2) m/s^2 north,
    east, and climb rate (n,) m/s up."""

    accel: FloatArray
    climb: FloatArray

    @classmethod
    def zeros(cls, n: int) -> PathCorrection:
        return cls(np.zeros((n, 2)), np.zeros(n))

    @property
    def n(self) -> int:
        return int(self.climb.shape[0])


def _fill(x: FloatArray, ok: BoolArray) -> FloatArray:
    """Columns of ``x`` with the samples not ``ok`` interpolated (held at the ends)."""
    idx = np.flatnonzero(ok)
    k = np.arange(len(x))
    return np.column_stack([np.interp(k, idx, x[idx, i]) for i in range(x.shape[1])])


def next_path_correction(
    corr: PathCorrection,
    planned_velocity: FloatArray,
    velocity: FloatArray,
    valid: BoolArray,
    drag: float,
    cfg: PathLearningConfig,
    dt: float,
) -> PathCorrection:
    """The correction for pass j + 1 from pass j's (module docstring). ``velocity`` (n, 3)
    NED m/s on the pass grid, NaN or not ``valid`` where nothing was measured; a stretch
    with no measurement learns from its neighbours through Q (interpolated), never from
    invented data beyond the last one measured (held)."""
    n = corr.n
    if planned_velocity.shape != (n, 3) or velocity.shape != (n, 3) or valid.shape != (n,):
        raise ValueError(f"velocities must be ({n}, 3) and valid ({n},)")
    ok = np.asarray(valid, dtype=np.bool_) & np.all(np.isfinite(velocity), axis=1)
    if np.count_nonzero(ok) < 2:
        raise ValueError("fewer than two velocity samples in the pass")
    e_v = _fill(planned_velocity - velocity, ok)
    smooth = zero_phase_lowpass(e_v, cfg.qfilter_hz, dt, edges="gustafsson")
    step_h = np.gradient(smooth[:, :2], dt, axis=0) + drag * smooth[:, :2]
    accel = corr.accel + cfg.lam * step_h
    climb = corr.climb + cfg.climb_lambda * (-e_v[:, 2])
    accel = zero_phase_lowpass(accel, cfg.qfilter_hz, dt, edges="gustafsson")
    climb = zero_phase_lowpass(climb[:, None], cfg.qfilter_hz, dt, edges="gustafsson")[:, 0]
    # limit the length of the horizontal vector, not each axis: the lean is what is bounded
    norm = np.hypot(accel[:, 0], accel[:, 1])
    accel *= np.minimum(1.0, cfg.accel_limit / np.maximum(norm, 1e-12))[:, None]
    climb = np.clip(climb, -cfg.climb_limit, cfg.climb_limit)
    return PathCorrection(accel, climb)
