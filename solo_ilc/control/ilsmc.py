"""The iterative learning sliding mode controller, eqs. (2)-(13) and (58)-(61).

Two faces of the same law:
- pass-level functions on (N, 3) arrays — tracking errors, sigma, S — used after a pass
  and by replay, which need nothing but measured states and the reference;
- ``IlsmcLaw``, the per-sample law in plain floats: 3-vectors in numpy cost more in
  call overhead than the arithmetic they hold.

The target is computed as u_hat = x1 + e_hat, not as an absolute sum: H(k) of eq. (57)
carries -D o x1, so eq. (59) is x1 plus a small correction, and adding the correction to
the measured angle keeps yaw on the circle and the arithmetic well-conditioned.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from solo_ilc.control.angles import wrap_pi, wrap_pi_array
from solo_ilc.control.inner_model import InnerLoopModel
from solo_ilc.control.pid import PidMemory
from solo_ilc.control.reference import Reference

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class IlsmcGains:
    """c of eq. (3), mu of eq. (9), lambda of eq. (60)."""

    c: Vec3
    mu: float
    lam: float


def tracking_errors(
    x1: FloatArray, x2: FloatArray, ref: Reference
) -> tuple[FloatArray, FloatArray]:
    """e1, e2 of eq. (2) for samples k = 0 .. len(x1) - 1; e1 wrapped onto the circle."""
    n = x1.shape[0]
    return wrap_pi_array(x1 - ref.x1d[:n], copy=False), x2 - ref.x2d[:n]


def sliding_function(e1: FloatArray, e2: FloatArray, c: Vec3) -> FloatArray:
    """sigma = e2 + c e1, eq. (3)."""
    out = e1 * np.asarray(c, dtype=np.float64)
    out += e2
    return out


def sliding_dynamics(
    sigma: FloatArray, mu: float, dt: float, valid: BoolArray | None = None
) -> FloatArray:
    """S(k) = (sigma(k+1) - sigma(k)) / dt + mu sigma(k), eqs. (4) and (9).

    The result has one row per sample; S(k) is NaN where sample k or k + 1 is missing
    (``valid`` False) and at the last sample, which has no successor. NaN is the explicit
    'unknown' that the learning update holds over, never a number that reaches the wire.
    """
    n = sigma.shape[0]
    s = np.empty_like(sigma)
    body = s[:-1]
    np.subtract(sigma[1:], sigma[:-1], out=body)
    body *= 1.0 / dt
    body += mu * sigma[:-1]
    s[-1] = np.nan
    if valid is not None:
        ok = np.zeros(n, dtype=np.bool_)
        ok[:-1] = valid[:-1] & valid[1:]
        s[~ok] = np.nan
    return s


# Which rates S is computed from. "measured": the rates as they came (the gyro, or the
# paper plant's x2, which is the forward difference by construction). "difference": the
# forward difference of the measured angles, eq. (50) — what the reference's x2d is. Over
# a loop whose x2 is a gyro rate (ArduCopter's), S = 0 with gyro rates leaves an error of
# about dt x1d'' / (2 c) that learning cannot remove; with differences it can.
Rates = Literal["measured", "difference"]


def learning_rates(
    x1: FloatArray, x2: FloatArray, dt: float, rates: Rates, valid: BoolArray | None = None
) -> tuple[FloatArray, BoolArray]:
    """(x2, valid) to compute the learning's S from (``sliding_dynamics_from_states``),
    as ``rates`` says (see ``learning_map``): the measured rates as they are, or the
    forward difference of the measured angles, (x1(k+1) - x1(k)) / dt on the circle, which
    is unknown at the pass's last sample and wherever k or k + 1 is missing."""
    n = x1.shape[0]
    ok = np.ones(n, dtype=np.bool_) if valid is None else np.asarray(valid, dtype=np.bool_)
    if x1.shape != x2.shape or x1.ndim != 2 or x1.shape[1] != 3 or ok.shape != (n,):
        raise ValueError(f"x1 {x1.shape}, x2 {x2.shape} must be (N, 3) and valid ({n},)")
    if rates == "measured":
        return x2, ok
    out = np.array(x2, dtype=np.float64)
    out[:-1] = wrap_pi_array(x1[1:] - x1[:-1]) / dt
    both = np.zeros(n, dtype=np.bool_)
    both[:-1] = ok[:-1] & ok[1:]
    out[~both] = np.where(np.isfinite(x2[~both]), x2[~both], 0.0)
    return out, both


def sliding_dynamics_from_states(
    x1: FloatArray,
    x2: FloatArray,
    ref: Reference,
    gains: IlsmcGains,
    valid: BoolArray | None = None,
    rates: Rates = "measured",
) -> FloatArray:
    """S_j(k) of a whole pass from measured states only: model-free, as eq. (15) needs."""
    x2, ok = learning_rates(x1, x2, ref.dt, rates, valid)
    e1, e2 = tracking_errors(x1, x2, ref)
    return sliding_dynamics(sliding_function(e1, e2, gains.c), gains.mu, ref.dt, ok)


@dataclass(slots=True)
class LawSample:
    """What the law computed at one sample; angles in rad, u_* absolute targets."""

    k: int
    e1: Vec3
    e2: Vec3
    sigma: Vec3
    S_prev: Vec3 | None  # S(k - 1), known once sample k has arrived; None after a gap
    u_eq: Vec3
    u_ilc: Vec3
    u_hat: Vec3
    e_hat: Vec3  # u_hat - x1: the inner loop's error, eq. (54)
    saturated: bool


class NonFiniteInputError(ValueError):
    """A measured state was NaN or infinite: refused rather than propagated."""


class IlsmcLaw:
    """u_hat(k) = u_eq(k) + u_ilc_j(k), eq. (61), one sample at a time.

    Holds the pass's learned term u_ilc_j (fixed during the pass) and the inner loop's
    memory as the controller reconstructs it (integral and previous error of eq. (57)),
    advanced with the target actually commanded, after the lean limit.
    """

    def __init__(
        self,
        gains: IlsmcGains,
        model: InnerLoopModel,
        reference: Reference,
        u_ilc: FloatArray | None = None,
        lean_limit: float = math.inf,
        memory: PidMemory | None = None,
    ) -> None:
        n = reference.n
        if u_ilc is None:
            u_ilc = np.zeros((n, 3))
        if u_ilc.shape != (n, 3):
            raise ValueError(f"u_ilc must be ({n}, 3) for this reference, got {u_ilc.shape}")
        if not np.all(np.isfinite(u_ilc)):
            raise ValueError("u_ilc contains non-finite values")
        self.gains = gains
        self.model = model
        self.reference = reference
        self.lean_limit = lean_limit
        self.memory = memory if memory is not None else PidMemory()
        self._g = model.gain()
        if not all(g > 0 and math.isfinite(g) for g in self._g):
            raise ValueError(f"inner-loop gain G must be positive and finite, got {self._g}")
        self._x1d: list[list[float]] = reference.x1d.tolist()
        self._x2d: list[list[float]] = reference.x2d.tolist()
        self._ad: list[list[float]] = reference.a_d.tolist()
        self._uilc: list[list[float]] = u_ilc.tolist()
        self._prev_k = -2
        self._prev_sigma: Vec3 = (0.0, 0.0, 0.0)

    @property
    def n(self) -> int:
        return self.reference.n

    def step(self, k: int, x1: Vec3, x2: Vec3, ahead: int = 0) -> LawSample:
        """The target for sample k from the measured angles x1 and rates x2. ``ahead``:
        the target will reach the vehicle that many samples late (a late link, measured):
        it is the one for sample k + ahead, from the state predicted there (x1 + ahead dt
        x2), so that the reference and u_ilc(i) meet the vehicle at sample i."""
        if not 0 <= k < self.n:
            raise IndexError(f"sample {k} outside the pass (0 .. {self.n - 1})")
        for v in (*x1, *x2):
            if not math.isfinite(v):
                raise NonFiniteInputError(f"non-finite state at sample {k}: x1={x1}, x2={x2}")
        c, mu = self.gains.c, self.gains.mu
        i = min(k + ahead, self.n - 1)
        if i != k:
            h = (i - k) * self.reference.dt
            x1 = (x1[0] + h * x2[0], x1[1] + h * x2[1], x1[2] + h * x2[2])
        x1d, x2d, ad, uilc = self._x1d[i], self._x2d[i], self._ad[i], self._uilc[i]
        af = self.model.free_accel(x2, self.memory)
        g = self._g
        lim = self.lean_limit
        e1 = [0.0, 0.0, 0.0]
        e2 = [0.0, 0.0, 0.0]
        sg = [0.0, 0.0, 0.0]
        ueq = [0.0, 0.0, 0.0]
        uh = [0.0, 0.0, 0.0]
        eh = [0.0, 0.0, 0.0]
        saturated = False
        for i in range(3):
            a = wrap_pi(x1[i] - x1d[i])
            b = x2[i] - x2d[i]
            s = b + c[i] * a  # eq. (3)
            # eq. (59), rearranged: D^-1 (dt B)^-1 {x2d(k+1) - f - dt B H - (c dt - 1) e2
            # - dt mu sigma} = x1 + G^-1 (a_d - c e2 - mu sigma - a_free).
            e_eq = (ad[i] - c[i] * b - mu * s - af[i]) / g[i]
            e_hat = e_eq + uilc[i]  # eq. (61)
            target = x1[i] + e_hat
            if i < 2 and abs(target) > lim:
                target = math.copysign(lim, target)
                e_hat = target - x1[i]
                saturated = True
            e1[i], e2[i], sg[i] = a, b, s
            ueq[i], uh[i], eh[i] = x1[i] + e_eq, target, e_hat
        ueq[2] = wrap_pi(ueq[2])
        uh[2] = wrap_pi(uh[2])
        for v in uh:
            if not math.isfinite(v):
                raise NonFiniteInputError(f"non-finite target at sample {k}: {uh}")
        sigma: Vec3 = (sg[0], sg[1], sg[2])
        s_prev: Vec3 | None = None
        if self._prev_k == k - 1:
            p = self._prev_sigma
            dt = self.reference.dt
            s_prev = (
                (sigma[0] - p[0]) / dt + mu * p[0],
                (sigma[1] - p[1]) / dt + mu * p[1],
                (sigma[2] - p[2]) / dt + mu * p[2],
            )
        self._prev_k, self._prev_sigma = k, sigma
        e_hat3: Vec3 = (eh[0], eh[1], eh[2])
        self.memory = self.memory.advance(e_hat3)
        return LawSample(
            k=k,
            e1=(e1[0], e1[1], e1[2]),
            e2=(e2[0], e2[1], e2[2]),
            sigma=sigma,
            S_prev=s_prev,
            u_eq=(ueq[0], ueq[1], ueq[2]),
            u_ilc=(uilc[0], uilc[1], uilc[2]),
            u_hat=(uh[0], uh[1], uh[2]),
            e_hat=e_hat3,
            saturated=saturated,
        )


class ReferenceLaw:
    """u_hat(k) = x_d(k): the reference itself as the inner loop's target, no model
    inversion, no learned term (what the vehicle's own attitude loop does alone, the
    baseline ``fly --baseline-pass`` flies). e1, e2 and sigma are recorded as for a pass so
    its log reads like one; the lean limit clamps the target as the pass law does."""

    def __init__(self, reference: Reference, c: Vec3, lean_limit: float = math.inf) -> None:
        self.reference = reference
        self.c = c
        self.lean_limit = lean_limit
        self._x1d: list[list[float]] = reference.x1d.tolist()
        self._x2d: list[list[float]] = reference.x2d.tolist()

    def step(self, k: int, x1: Vec3, x2: Vec3, ahead: int = 0) -> LawSample:
        """``ahead`` is ignored: the vehicle alone gets the reference when it gets it."""
        if not 0 <= k < self.reference.n:
            raise IndexError(f"sample {k} outside the pass (0 .. {self.reference.n - 1})")
        for v in (*x1, *x2):
            if not math.isfinite(v):
                raise NonFiniteInputError(f"non-finite state at sample {k}: x1={x1}, x2={x2}")
        x1d, x2d, lim, c = self._x1d[k], self._x2d[k], self.lean_limit, self.c
        e1: Vec3 = (wrap_pi(x1[0] - x1d[0]), wrap_pi(x1[1] - x1d[1]), wrap_pi(x1[2] - x1d[2]))
        e2: Vec3 = (x2[0] - x2d[0], x2[1] - x2d[1], x2[2] - x2d[2])
        sigma: Vec3 = (e2[0] + c[0] * e1[0], e2[1] + c[1] * e1[1], e2[2] + c[2] * e1[2])
        u: Vec3 = (min(lim, max(-lim, x1d[0])), min(lim, max(-lim, x1d[1])), wrap_pi(x1d[2]))
        return LawSample(
            k=k,
            e1=e1,
            e2=e2,
            sigma=sigma,
            S_prev=None,
            u_eq=u,
            u_ilc=(0.0, 0.0, 0.0),
            u_hat=u,
            e_hat=(wrap_pi(u[0] - x1[0]), wrap_pi(u[1] - x1[1]), wrap_pi(u[2] - x1[2])),
            saturated=u[0] != x1d[0] or u[1] != x1d[1],
        )
