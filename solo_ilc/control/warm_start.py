"""A head start: what one vehicle learned, made into a first pass for another.

A learned term is not a property of the mission alone: it is the input that made one loop
produce the output the mission wanted. Copied to a vehicle whose loop answers differently it
would produce a different output. So the term is carried in output space (Pereida, Helwa &
Schoellig 2018, "Data-efficient multirobot, multitask transfer learning for trajectory
tracking", map through the two systems' reference models): the source's term u_A produces
y = T_A u_A on the source's loop; the receiving vehicle gets the input that produces the
same y on its own loop, u_B = T_B^-1 T_A u_A, low-passed by the receiving learner's
Q-filter (T_B^-1 grows with frequency; the Q-filter bounds what it may amplify).

- attitude (u_ilc, rad): T is the attitude loop from target to attitude, each vehicle's
  model (the identified second order over ArduCopter; the paper's PID on the modelled rigid
  body, in continuous time, over the paper's loop);
- path (acceleration correction, m/s^2): T is the attitude lag the path sees times the point
  mass with drag; the drag is the source's identified one for both (the receiving vehicle's
  is identified from its own first pass, too late to map with), so it cancels and only the
  two attitude lags remain.

The mapping is linear and exact in the frequency domain on the padded record (ends held, so
a term that does not end at zero does not wrap round); identical loops give the term back
unchanged, up to the Q-filter.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from solo_ilc.control.inner_model import InnerLoopModel, PaperCascadeModel, SecondOrderLoopModel
from solo_ilc.control.margin import qfilter_gain

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]
Response = Callable[[FloatArray], ComplexArray]  # omega (rad/s) -> T(j omega)
PAD_S = 4.0  # held ends: several time constants of the slowest loop here (about 0.3 s)


class WarmStartError(ValueError):
    """The learned term cannot be carried over (a loop with no model to map through)."""


def attitude_response(model: InnerLoopModel, axis: int) -> Response:
    """T(j omega) from attitude target to attitude, for one axis of ``model``."""
    if isinstance(model, SecondOrderLoopModel):
        wn, z = model.wn[axis], model.zeta[axis]
        return lambda w: np.asarray(
            wn * wn / ((1j * w) ** 2 + 2.0 * z * wn * (1j * w) + wn * wn), dtype=np.complex128
        )
    if isinstance(model, PaperCascadeModel):
        g, inertia = model.gains, model.inertia_estimate[axis]
        kp, ki, kd = g.kp[axis], g.ki[axis], g.kd[axis]

        def pid_loop(w: FloatArray) -> ComplexArray:
            s = 1j * w
            num = kd * s * s + kp * s + ki
            return np.asarray(num / (inertia * s**3 + num), dtype=np.complex128)

        return pid_loop
    raise WarmStartError(f"no loop model to map through: {type(model).__name__}")


def map_term(
    term: FloatArray,
    dt: float,
    source: list[Response],
    target: list[Response],
    qfilter_hz: list[float | None],
) -> FloatArray:
    """u_B = Q T_B^-1 T_A u_A per column of ``term`` (n, m): ``source``/``target`` the m
    columns' loops, ``qfilter_hz`` the receiving learner's cutoff per column (None: none)."""
    x = np.asarray(term, dtype=np.float64)
    if x.ndim != 2 or not len(source) == len(target) == len(qfilter_hz) == x.shape[1]:
        raise ValueError(f"term {x.shape} and {len(source)} loops do not match")
    if not np.all(np.isfinite(x)):
        raise WarmStartError("the learned term is not finite")
    n = x.shape[0]
    pad = round(PAD_S / dt)
    ext = np.concatenate([np.repeat(x[:1], pad, axis=0), x, np.repeat(x[-1:], pad, axis=0)])
    f = np.asarray(np.fft.rfftfreq(ext.shape[0], dt), dtype=np.float64)
    w = 2.0 * np.pi * f
    out = np.empty_like(x)
    for i in range(x.shape[1]):
        ratio = np.ones(len(f), dtype=np.complex128)
        ratio[1:] = source[i](w[1:]) / target[i](w[1:])  # both loops pass DC at 1
        q = qfilter_gain(f, qfilter_hz[i], dt)
        y = np.fft.irfft(np.fft.rfft(ext[:, i]) * ratio * q, n=ext.shape[0])
        out[:, i] = y[pad : pad + n]
    return out
