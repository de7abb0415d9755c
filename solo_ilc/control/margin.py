"""The learning gain's margin over the loop actually in the way.

Eq. (16) promises S_j = (1 - lambda) S_{j-1}, but only when the law's model of the inner
loop is exact. In general a change du_ilc of the learned term changes S through the whole
closed pass (the loop's lag, and the equivalent control (59) reacting to the states it
moves): S = T du_ilc, with T the learning map. Eq. (60) with gain lambda G^-1, phase lead
L samples and the zero-phase filter Q then maps u_j to u_{j+1} = Q (u_j - lambda G^-1
S_j(k + L)), so every frequency of the learned term changes per pass by the factor

    F(w) = |Q(w)| |1 - lambda e^{j w L dt} T(w) / G|,

and learning is safe when F < 1 up to Nyquist. T comes from the law linearised at hover
(``identification.law_coefficients``) closed around a ``LoopModel``. Over any loop that
holds its target at rest (an integrator in it: ArduCopter's rate I, eq. (53)'s Ki), the
factor at rest is |1 - lambda| whatever the model: divergence is a matter of the loop's
lag at higher frequencies.

Where the loop model is identified only up to some frequency (``LoopModel.trusted_hz``),
the factor above it is taken at the worst phase, |Q| (1 + lambda |T/G|): past what the
data pin down, only a Q-filter can make learning safe.

Also checked: that the pass itself is stable (the law closed around the loop, before any
learning); a law that shakes the vehicle apart within a pass has no learning margin.

Which rates S is computed from is part of the update (``ilsmc.Rates``, ``IlsmcLearner.rates``): the
check must be told what the learning does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from solo_ilc.control.identification import AXES, AxisLoop, LoopModel, law_coefficients
from solo_ilc.control.ilsmc import IlsmcGains, Rates
from solo_ilc.control.inner_model import InnerLoopModel
from solo_ilc.control.learning import zero_phase_lowpass

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
ComplexArray = NDArray[np.complex128]
Vec3 = tuple[float, float, float]
_GRID = 4096  # samples of the frequency grid's period: df = 1 / (4096 dt)
# A pass pole this little outside the unit circle grows less than 2x in 10 minutes at
# 100 Hz: what an identified loop's near-copy of the law's integrator leaves behind.
POLE_RADIUS_LIMIT = 1.0 + 1e-5


class LearningMarginError(ValueError):
    """Learning with these gains over this loop would diverge; the message says where."""


def _closed_pass(
    loop: AxisLoop, g: float, slopes: FloatArray, c: float, mu: float
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(A, B, C) of one axis of a pass: the law (59)-(61) at zero reference, linearised,
    around the loop; input u_ilc, outputs (x1, x2) as C's two rows.

    The law: e_hat = (-c x2 - mu sigma - a_free) / G + u_ilc, with a_free linear in x2 and
    the law's memory (integral, previous e_hat), u_hat = x1 + e_hat.
    """
    fx2, fi, fp = slopes
    n = loop.a.shape[0]
    c1, c2 = loop.c[0], loop.c[1]
    k_state = (-(mu * c) * c1 - (c + mu + fx2) * c2) / g  # e_hat per loop state
    k_mem = np.array([-fi / g, -fp / g])  # e_hat per (integral, previous e_hat)
    a = np.zeros((n + 2, n + 2))
    b = np.zeros(n + 2)
    # e_hat = k_state s + k_mem m + u_ilc; u_hat = c1 s + e_hat
    a[:n, :n] = loop.a + np.outer(loop.b, c1 + k_state)
    a[:n, n:] = np.outer(loop.b, k_mem)
    b[:n] = loop.b
    a[n, :n], a[n, n:] = k_state, k_mem + np.array([1.0, 0.0])  # integral += e_hat
    a[n + 1, :n], a[n + 1, n:] = k_state, k_mem  # previous e_hat
    b[n] = b[n + 1] = 1.0
    keep = [*range(n), *(n + j for j in range(2) if k_mem[j] != 0.0)]
    out = np.zeros((2, n + 2))
    out[:, :n] = loop.c
    return a[np.ix_(keep, keep)], b[keep], out[:, keep]


def _sigma_row(out: FloatArray, c: float, rates: Rates) -> FloatArray:
    """The state row whose poles sigma can show: x2 + c x1 from measured rates; x1 alone
    when the rates are the angles' forward difference (sigma is then a filter of x1)."""
    row = out[1] + c * out[0] if rates == "measured" else out[0]
    return np.asarray(row, dtype=np.float64)


def _minimal_poles(a: FloatArray, b: FloatArray, c: FloatArray, tol: float = 1e-9) -> ComplexArray:
    """Poles of c (zI - a)^-1 b that are both reachable from b and seen by c.

    The law's memory and a PID loop's own memory integrate the same e_hat: their
    difference is a pole at 1 that nothing excites and nothing sees, and must not count.
    Arnoldi (orthogonal Krylov bases) keeps the subspaces well conditioned.
    """

    def krylov(m: FloatArray, v: FloatArray) -> FloatArray:
        basis: list[FloatArray] = []
        scale = max(float(np.linalg.norm(v)), 1e-300)
        w = v / scale
        for _ in range(m.shape[0]):
            for q in basis:
                w = w - (q @ w) * q
            for q in basis:  # twice is enough (Kahan)
                w = w - (q @ w) * q
            nw = float(np.linalg.norm(w))
            if nw <= tol * max(1.0, float(np.linalg.norm(m))):
                break
            basis.append(w / nw)
            w = m @ basis[-1]
        return np.array(basis).T if basis else np.zeros((m.shape[0], 0))

    qc = krylov(a, b)
    ac, cc = qc.T @ a @ qc, c @ qc
    qo = krylov(ac.T, cc)
    am = qo.T @ ac @ qo
    return np.asarray(np.linalg.eigvals(am), dtype=np.complex128)


def qfilter_gain(freq_hz: FloatArray, cutoff_hz: float | None, dt: float) -> FloatArray:
    """|Q| of ``learning.zero_phase_lowpass`` at ``freq_hz``: measured by filtering an
    impulse with that very function, so the check and the update cannot disagree."""
    f = np.asarray(freq_hz, dtype=np.float64)
    if cutoff_hz is None:
        return np.ones_like(f)
    n = 8 * _GRID
    x = np.zeros((n, 1))
    x[n // 2] = 1.0
    h = zero_phase_lowpass(x, cutoff_hz, dt)[:, 0]
    resp = np.abs(np.fft.rfft(np.fft.ifftshift(h)))
    return np.asarray(np.interp(f, np.fft.rfftfreq(n, dt), resp), dtype=np.float64)


def learning_map(
    model: InnerLoopModel,
    gains: IlsmcGains,
    loop: LoopModel,
    freq_hz: FloatArray,
    rates: Rates = "measured",
) -> ComplexArray:
    """T(w) = d S / d u_ilc (F, 3): the pass's S per unit learned term at each frequency,
    with S = ((z - 1) / dt + mu) sigma, eqs. (4) and (9), z = e^{j w dt}.

    ``rates`` says which x2 the learning's S is computed from: the ``measured`` rates (the
    law's own, a gyro on a real vehicle), or the ``difference`` of measured angles
    (x1(k+1) - x1(k)) / dt, which is what eq. (50) means by x2 and what the reference's
    x2d is. Over a loop whose rates are not forward differences (any real vehicle), only
    the latter lets S = 0 mean e1 -> 0: with gyro rates S = 0 leaves about
    e1 = dt x1d'' / (2 c), the half sample between a rate and a forward difference.
    """
    g, slopes = law_coefficients(model)
    f = np.asarray(freq_hz, dtype=np.float64)
    dt = loop.dt
    z = np.exp(2j * math.pi * f * dt)
    out = np.empty((f.size, 3), dtype=np.complex128)
    for i, ax in enumerate(loop.axes):
        c = gains.c[i]
        a, b, cx = _closed_pass(ax, float(g[i]), slopes[i], c, gains.mu)
        x = AxisLoop(a, b, cx).response(z)
        sigma = x[:, 1] + c * x[:, 0] if rates == "measured" else ((z - 1.0) / dt + c) * x[:, 0]
        out[:, i] = ((z - 1.0) / dt + gains.mu) * sigma
    return out


@dataclass(frozen=True)
class AxisMargin:
    """One axis: the per-pass factor F's maximum, where it peaks, its value at the lowest
    frequency of the grid (a period longer than a pass: |1 - lambda| over a loop that
    holds its target), and the largest pole radius of the pass itself (below
    ``POLE_RADIUS_LIMIT``: the pass is stable).

    ``first_sample_factor`` is |1 - lambda T_0 / G| with T_0 = dS(k)/du_ilc(k), the
    immediate answer: with no lead and no Q the lifted learning map is triangular with
    this diagonal, so it is the rate a pass's first samples contract at, and the rate of
    the whole pass once everything else has settled (eq. (16)'s |1 - lambda| for an
    exact model, |1 - lambda G_true / G| for a mis-scaled one). ``factor`` is the bound
    that holds pass by pass over every frequency; it is what decides.
    """

    axis: str
    factor: float
    peak_hz: float
    low_freq_factor: float
    first_sample_factor: float
    pass_pole_radius: float
    learning: bool  # False: the axis is frozen (learn_axes), nothing to diverge

    @property
    def pass_stable(self) -> bool:
        return self.pass_pole_radius < POLE_RADIUS_LIMIT

    @property
    def ok(self) -> bool:
        return not self.learning or (self.factor < 1.0 and self.pass_stable)


@dataclass(frozen=True)
class MarginReport:
    dt: float
    lam: float
    lead: int
    qfilter_hz: float | None
    rates: Rates
    axes: tuple[AxisMargin, AxisMargin, AxisMargin]
    advice: tuple[str, str, str]  # per axis, what would make it hold ("" when it does)

    @property
    def ok(self) -> bool:
        return all(a.ok for a in self.axes)

    @property
    def lowest_hz(self) -> float:
        """Where ``low_freq_factor`` is taken: the frequency grid's first point."""
        return float(frequency_grid(self.dt)[0])

    def sentences(self) -> list[str]:
        """One line per axis naming the numbers, e.g. "roll: |1 - lambda T/G| reaches 20.5
        at 50.0 Hz > 1: learning diverges; ..."."""
        out: list[str] = []
        q = "" if self.qfilter_hz is None else "|Q| "
        for a, adv in zip(self.axes, self.advice, strict=True):
            if not a.learning:
                out.append(f"{a.axis}: not learning (frozen)")
            elif not a.pass_stable:
                out.append(
                    f"{a.axis}: the law over this loop is unstable within a pass (pole radius "
                    f"{a.pass_pole_radius:.3f} >= 1): no learning gain can help; {adv}"
                )
            elif a.factor >= 1.0:
                out.append(
                    f"{a.axis}: {q}|1 - lambda T/G| reaches {a.factor:.3g} at {a.peak_hz:.1f} Hz"
                    f" > 1: learning diverges; {adv}"
                )
            else:
                out.append(
                    f"{a.axis}: {q}|1 - lambda T/G| <= {a.factor:.3f} (peak at {a.peak_hz:.1f} "
                    f"Hz, {a.low_freq_factor:.3f} at {self.lowest_hz:.2f} Hz): learning converges"
                )
        return out

    @property
    def message(self) -> str:
        head = (
            f"learning margin at dt {self.dt:g} s, lambda {self.lam:g}, lead {self.lead}, "
            f"Q {'none' if self.qfilter_hz is None else f'{self.qfilter_hz:g} Hz'}, "
            f"S from {self.rates} rates"
        )
        return head + ": " + "; ".join(self.sentences())

    def require(self) -> None:
        """Raise ``LearningMarginError`` with ``message`` unless every axis holds."""
        if not self.ok:
            raise LearningMarginError(self.message)


def frequency_grid(dt: float) -> FloatArray:
    """1 / (4096 dt) to Nyquist in steps of 1 / (4096 dt) (0.024 Hz at dt = 0.01 s: a
    period longer than a pass). Rest itself is left out: a PID loop's integral and the
    law's copy of it put a pole at or next to z = 1 that nothing in a pass can excite, and
    at z = 1 it would decide the answer."""
    return np.arange(1, _GRID // 2 + 1) / (_GRID * dt)


@dataclass(frozen=True, eq=False)
class _Loops:
    """Per axis on the frequency grid: x = e^{j w L dt} T / G (lambda and Q left out);
    the pass's own largest pole radius; T_0 / G."""

    f: FloatArray
    x: ComplexArray  # (F, 3)
    radius: FloatArray  # (3,)
    first: FloatArray  # (3,)


def _first_sample_gain(
    a: FloatArray, b: FloatArray, cx: FloatArray, c: float, mu: float, dt: float, rates: Rates
) -> float:
    """T_0 = S(0) after a unit u_ilc(0) from rest, from the closed pass's first samples."""
    y1, y2 = cx @ b, cx @ (a @ b)  # (x1, x2) at samples 1 and 2; both are 0 at sample 0
    if rates == "measured":
        return float(y1[1] + c * y1[0]) / dt
    s0 = y1[0] / dt
    s1 = (y2[0] - y1[0]) / dt + c * y1[0]
    return float((s1 - s0) / dt + mu * s0)


def _loops(
    model: InnerLoopModel, gains: IlsmcGains, loop: LoopModel, lead: int, rates: Rates
) -> _Loops:
    if lead < 0:
        raise ValueError(f"lead must be >= 0, got {lead}")
    dt = loop.dt
    f = frequency_grid(dt)
    g, slopes = law_coefficients(model)
    tg = learning_map(model, gains, loop, f, rates) / g[None, :]
    x = np.exp(2j * math.pi * f * lead * dt)[:, None] * tg
    for i in range(3):
        # above what the data pin down, assume the worst phase: |1 - lambda x| = 1 + lambda |x|
        beyond = f > loop.trusted(i)
        x[beyond, i] = -np.abs(x[beyond, i])
    radius = np.zeros(3)
    first = np.zeros(3)
    for i, ax in enumerate(loop.axes):
        a, b, cx = _closed_pass(ax, float(g[i]), slopes[i], gains.c[i], gains.mu)
        poles = _minimal_poles(a, b, _sigma_row(cx, gains.c[i], rates))
        radius[i] = float(np.max(np.abs(poles))) if poles.size else 0.0
        first[i] = _first_sample_gain(a, b, cx, gains.c[i], gains.mu, dt, rates) / g[i]
    return _Loops(f, x, radius, first)


def learning_margin(
    model: InnerLoopModel,
    gains: IlsmcGains,
    loop: LoopModel,
    *,
    lead: int = 0,
    qfilter_hz: float | None = None,
    learn_axes: tuple[bool, bool, bool] = (True, True, True),
    rates: Rates = "measured",
) -> MarginReport:
    """The per-pass factor F(w) = |Q (1 - lambda e^{j w lead dt} T(w) / G)| per axis, from
    rest to Nyquist, for the law (``model``, ``gains``) and the update (``lead`` samples,
    ``qfilter_hz``, ``learn_axes`` and S from ``rates``, see ``learning_map``) of
    ``learning.learning_update`` over ``loop``.

    The report's ``advice`` names what would make a failing axis hold: lower c or mu,
    the largest safe lambda, or a Q cutoff, as ``suggest_learning`` finds them.
    """
    dt = loop.dt
    lp = _loops(model, gains, loop, lead, rates)
    q = qfilter_gain(lp.f, qfilter_hz, dt)
    fac = q[:, None] * np.abs(1.0 - gains.lam * lp.x)
    axes: list[AxisMargin] = []
    advice: list[str] = []
    for i in range(3):
        k = int(np.argmax(fac[:, i]))
        m = AxisMargin(
            AXES[i],
            float(fac[k, i]),
            float(lp.f[k]),
            float(fac[0, i]),
            abs(1.0 - gains.lam * float(lp.first[i])),
            float(lp.radius[i]),
            learn_axes[i],
        )
        axes.append(m)
        if m.ok:
            advice.append("")
        elif not m.pass_stable:
            advice.append(_stabilising(model, gains, loop, lead, rates, i))
        else:
            remedy = _axis_remedy(lp.x[:, i], q, gains.lam, lp.f, dt, SUGGESTION_TARGET)
            advice.append(_advice(m, remedy))
    return MarginReport(
        dt=dt,
        lam=gains.lam,
        lead=lead,
        qfilter_hz=qfilter_hz,
        rates=rates,
        axes=(axes[0], axes[1], axes[2]),
        advice=(advice[0], advice[1], advice[2]),
    )


def _largest_lambda(x: ComplexArray, q: FloatArray, cap: float, target: float) -> float | None:
    """The largest lambda in (0, cap] with q |1 - lambda x| <= target at every frequency."""
    lo, hi = 0.0, cap
    for xk, qk in zip(x, q, strict=True):
        r2 = (target / qk) ** 2 if qk > 0 else math.inf
        ax2 = abs(xk) ** 2
        if ax2 == 0.0:
            if r2 < 1.0:
                return None
            continue
        disc = xk.real**2 - ax2 * (1.0 - r2)
        if disc < 0.0:
            return None
        root = math.sqrt(disc)
        lo = max(lo, (xk.real - root) / ax2)
        hi = min(hi, (xk.real + root) / ax2)
        if hi <= lo:
            return None
    return float(hi)


def _largest_cutoff(
    lam: float, base: FloatArray, f: FloatArray, dt: float, target: float
) -> float | None:
    """The largest Q cutoff (Hz) with |Q| base <= target everywhere, base = |1 - lambda x|."""
    if base[0] > target:
        return None  # Q passes the lowest frequencies whole
    nyq = 0.5 / dt

    def holds(fc: float) -> bool:
        return bool(np.all(qfilter_gain(f, fc, dt) * base <= target))

    lo, hi = float(f[1]), 0.999 * nyq
    if holds(hi):
        return hi
    if not holds(lo):
        return None
    for _ in range(40):
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if holds(mid) else (lo, mid)
        if hi / lo < 1.01:
            break
    return lo


def _axis_remedy(
    x: ComplexArray, q: FloatArray, lam: float, f: FloatArray, dt: float, target: float
) -> tuple[float | None, float | None]:
    """(largest safe lambda with this Q, largest safe Q cutoff with this lambda) for one
    axis whose lambda-free loop gain is x = e^{j w L dt} T / G."""
    return (
        _largest_lambda(x, q, lam, target),
        _largest_cutoff(lam, np.abs(1.0 - lam * x), f, dt, target),
    )


_GAIN_SCALES = (0.5, 0.2, 0.1)  # of c and mu, tried for a law unstable within a pass


def _stabilising(
    model: InnerLoopModel, gains: IlsmcGains, loop: LoopModel, lead: int, rates: Rates, i: int
) -> str:
    """For an axis whose law is unstable within a pass: the first of c and mu scaled down
    together that makes it stable, or that none does. Over ArduCopter 4.7's SITL quad with
    the Solo tune, pitch stayed unstable (pole radius 1.03-1.05) from c 10, mu 5 down to
    c 2, mu 1: advice to lower them would have sent the user round in circles."""
    for k in _GAIN_SCALES:
        c = tuple(k * ci for ci in gains.c)
        trial = IlsmcGains((c[0], c[1], c[2]), k * gains.mu, gains.lam)
        if _loops(model, trial, loop, lead, rates).radius[i] < 1.0:
            return f"lower c or mu (c {c[i]:.3g}, mu {k * gains.mu:.3g} hold)"
    low = _GAIN_SCALES[-1]
    return (
        f"no lower c or mu holds (tried down to c {low * gains.c[i]:.3g}, mu "
        f"{low * gains.mu:.3g}): the law's model does not fit this loop; check the "
        "identification (a noisy gyro biases the law's second-order fit) or the vehicle's tune"
    )


def _advice(m: AxisMargin, remedy: tuple[float | None, float | None]) -> str:
    lam, cut = remedy
    ways = ["lower c or mu"]
    if lam is not None:
        ways.append(f"lower lambda to {lam:.2f}")
    if cut is not None:
        ways.append(f"add a Q-filter below {cut:.1f} Hz")
    return ", or ".join(ways)


SUGGESTION_TARGET = 0.9  # the factor a suggestion aims for: room for the model's error


@dataclass(frozen=True)
class LearningSuggestion:
    """Two ways to make the margin hold, each with the rest as given: the largest safe
    lambda (with the given Q), and the largest safe Q cutoff (with the given lambda); None
    where that way cannot work. ``target`` is the factor aimed for (below 1, to leave room
    for the identified loop's error)."""

    lam: float | None
    qfilter_hz: float | None
    target: float
    per_axis_lam: tuple[float | None, float | None, float | None]
    per_axis_qfilter_hz: tuple[float | None, float | None, float | None]


def _all_or_none(values: list[float | None], empty: float | None) -> float | None:
    """The smallest value if every axis has one, None if any has none."""
    if not values:
        return empty
    known = [v for v in values if v is not None]
    return min(known) if len(known) == len(values) else None


def suggest_learning(
    model: InnerLoopModel,
    gains: IlsmcGains,
    loop: LoopModel,
    *,
    lead: int = 0,
    qfilter_hz: float | None = None,
    learn_axes: tuple[bool, bool, bool] = (True, True, True),
    rates: Rates = "measured",
    target: float = SUGGESTION_TARGET,
) -> LearningSuggestion:
    """What lambda or Q cutoff would make max F <= ``target`` on every learning axis.

    For the user who asks: the pass runner refuses failing gains by default and only
    applies a suggestion on request. Lambda is never raised above ``gains.lam``; neither
    way can help an axis whose pass is itself unstable (then both are None).
    """
    if not 0 < target < 1:
        raise ValueError(f"target must be in (0, 1), got {target}")
    dt = loop.dt
    lp = _loops(model, gains, loop, lead, rates)
    q = qfilter_gain(lp.f, qfilter_hz, dt)
    lams: list[float | None] = []
    cuts: list[float | None] = []
    for i in range(3):
        if not learn_axes[i]:
            lams.append(gains.lam)
            cuts.append(None)
        elif lp.radius[i] >= POLE_RADIUS_LIMIT:
            lams.append(None)
            cuts.append(None)
        else:
            lam_i, cut_i = _axis_remedy(lp.x[:, i], q, gains.lam, lp.f, dt, target)
            lams.append(lam_i)
            cuts.append(cut_i)
    return LearningSuggestion(
        lam=_all_or_none([v for i, v in enumerate(lams) if learn_axes[i]], gains.lam),
        qfilter_hz=_all_or_none([v for i, v in enumerate(cuts) if learn_axes[i]], None),
        target=target,
        per_axis_lam=(lams[0], lams[1], lams[2]),
        per_axis_qfilter_hz=(cuts[0], cuts[1], cuts[2]),
    )
