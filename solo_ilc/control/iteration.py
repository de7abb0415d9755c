"""The iteration domain: the learned term u_ilc_j carried from pass to pass.

Paper section 4.3, steps 2-6: start at u_ilc_0 = 0; each pass flies u_hat = u_eq + u_ilc_j;
after it, S_j comes from the measured states and u_ilc_{j+1} from eq. (60); stop learning
once the tracking performance index is met (Remark 2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from solo_ilc.control.ilsmc import IlsmcGains, IlsmcLaw, Rates, sliding_dynamics_from_states
from solo_ilc.control.inner_model import InnerLoopModel
from solo_ilc.control.learning import AxisCutoffs, QEdges, learning_update
from solo_ilc.control.noise_gain import repeatable_fraction
from solo_ilc.control.pid import PidMemory
from solo_ilc.control.reference import Reference

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
Vec3 = tuple[float, float, float]


@dataclass
class IlsmcLearner:
    """Holds u_ilc_j and turns a pass's measured states into u_ilc_{j+1}.

    ``axis_lam`` and ``axis_qfilter_hz``, when given, are eq. (60)'s gain and the Q cutoff
    per axis (None in the cutoffs: that axis unfiltered) in place of ``gains.lam`` and
    ``qfilter_hz``: an axis with little signal and much noise in its S learns more gently.
    ``qfilter_edges``: how Q treats the pass's ends (``learning`` module docstring).
    ``noise_gain``: eq. (60)'s gain scaled per axis by the share of S the last two passes
    repeat (``noise_gain.repeatable_fraction``), from ``S_previous`` (S_{j-1}, None before
    the second pass: the full gain).
    """

    gains: IlsmcGains
    model: InnerLoopModel
    reference: Reference
    u_ilc_limit: float = math.inf
    lead: int = 0
    learn_axes: tuple[bool, bool, bool] = (True, True, True)
    qfilter_hz: float | None = None
    lean_limit: float = math.inf
    rates: Rates = "measured"
    axis_lam: Vec3 | None = None
    axis_qfilter_hz: AxisCutoffs | None = None
    qfilter_edges: QEdges = "odd"
    noise_gain: bool = False
    S_previous: FloatArray | None = None
    iteration: int = 0
    u_ilc: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))

    def __post_init__(self) -> None:
        if self.u_ilc.shape[0] == 0:
            self.u_ilc = np.zeros((self.reference.n, 3))

    def law(self, memory: PidMemory | None = None) -> IlsmcLaw:
        """The per-sample law for the coming pass j = ``iteration``."""
        return IlsmcLaw(
            self.gains,
            self.model,
            self.reference,
            self.u_ilc,
            lean_limit=self.lean_limit,
            memory=memory,
        )

    def next_feedforward(
        self,
        x1: FloatArray,
        x2: FloatArray,
        valid: BoolArray | None = None,
        delay: NDArray[np.int64] | None = None,
    ) -> tuple[FloatArray, FloatArray]:
        """(u_ilc_{j+1}, S_j) from pass j's measured angles and rates (and the samples each
        target reached the vehicle late, ``applied.delay_samples``); pure, no state change."""
        S = sliding_dynamics_from_states(x1, x2, self.reference, self.gains, valid, self.rates)
        dt = self.reference.dt
        cutoff = self.qfilter_hz if self.axis_qfilter_hz is None else self.axis_qfilter_hz
        q = None if cutoff is None else (cutoff, dt)
        nxt = learning_update(
            self.u_ilc,
            S,
            self.model.gain(),
            self.learning_gains(S),
            limit=self.u_ilc_limit,
            lead=self.lead,
            learn_axes=self.learn_axes,
            qfilter=q,
            qfilter_edges=self.qfilter_edges,
            delay=delay,
        )
        return nxt, S

    def learning_gains(self, S: FloatArray) -> Vec3:
        """Eq. (60)'s gain per axis for this pass's S: ``axis_lam`` or lambda, times the
        repeated share of S with ``noise_gain``."""
        lam = (self.gains.lam,) * 3 if self.axis_lam is None else self.axis_lam
        if not self.noise_gain or self.S_previous is None:
            return (lam[0], lam[1], lam[2])
        cutoff = self.qfilter_hz if self.axis_qfilter_hz is None else self.axis_qfilter_hz
        cutoffs = cutoff if isinstance(cutoff, tuple) else (cutoff, cutoff, cutoff)
        k = repeatable_fraction(S, self.S_previous, cutoffs, self.reference.dt)
        return (lam[0] * k[0], lam[1] * k[1], lam[2] * k[2])

    def learn(self, x1: FloatArray, x2: FloatArray, valid: BoolArray | None = None) -> FloatArray:
        """Apply eq. (60) and advance to the next iteration; returns S_j."""
        self.u_ilc, S = self.next_feedforward(x1, x2, valid)
        self.S_previous = S
        self.iteration += 1
        return S
