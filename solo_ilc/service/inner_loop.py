"""Which model of the loop in the way the controller uses, and the learner built on it.

- The simulator's paper loop (``SIM_INNER_LOOP`` = 0, with its ``SIM_PID_*`` gains and
  ``SIM_DT`` equal to the control period) is eq. (53) exactly: ``PaperCascadeModel`` with
  the vehicle's own gains and the configured inertia estimate, and the ``controller``
  gains (Table 2).
- Anything else is ArduCopter's cascade (angle P, rate PID, input shaping at 400 Hz), which
  eq. (53) does not describe: it is identified from an excitation first
  (``identification``), its learning margin is checked, and the ``arducopter`` profile's
  gains are used (docs: /work/notes/arducopter_learning.md findings).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from solo_ilc.config import ControllerConfig, SoloConfig
from solo_ilc.control.ilsmc import IlsmcGains, Rates
from solo_ilc.control.inner_model import InnerLoopModel, PaperCascadeModel
from solo_ilc.control.iteration import IlsmcLearner
from solo_ilc.control.learning import AxisCutoffs, QEdges
from solo_ilc.control.pid import PidGains
from solo_ilc.mission import MissionReference

LoopKind = Literal["paper", "arducopter"]
FloatArray = NDArray[np.float64]
Vec3 = tuple[float, float, float]
Axes = tuple[bool, bool, bool]
_AXES = ("RLL", "PIT", "YAW")
# An axis whose reference spans less than this carries no signal to learn from.
STILL_AXIS_RAD = math.radians(0.1)


class InnerLoopError(Exception):
    """The vehicle's loop cannot be modelled as configured; the text says why."""


@dataclass(frozen=True)
class LoopChoice:
    kind: LoopKind
    reason: str
    model: InnerLoopModel | None  # None: to be identified (ArduCopter)


def sim_pid_gains(params: dict[str, float]) -> PidGains | None:
    """The simulator's eq. (53) gains, or None when any is missing (a real vehicle)."""
    try:
        terms = {t: tuple(params[f"SIM_PID_{ax}_{t}"] for ax in _AXES) for t in "PID"}
    except KeyError:
        return None
    return PidGains(kp=terms["P"], ki=terms["I"], kd=terms["D"])  # type: ignore[arg-type]


def choose_inner_loop(params: dict[str, float], cfg: SoloConfig) -> LoopChoice:
    dt = cfg.controller.dt
    gains = sim_pid_gains(params)
    if int(params.get("SIM_INNER_LOOP", 1)) != 0 or gains is None:
        return LoopChoice(
            "arducopter",
            "ArduCopter's own attitude loop (angle P, rate PID, input shaping): identified "
            "before learning",
            None,
        )
    sim_dt = params.get("SIM_DT", dt)
    if not math.isclose(sim_dt, dt, rel_tol=1e-6):
        raise InnerLoopError(
            f"the vehicle runs the paper PID at SIM_DT = {sim_dt:g} s but controller.dt is "
            f"{dt:g} s: eqs. (55)-(57) hold only at the PID's own sample time"
        )
    model = PaperCascadeModel(gains, cfg.inertia_estimate, dt)
    return LoopChoice("paper", "the paper's PID (53) with the vehicle's SIM_PID_* gains", model)


def controller_for(kind: LoopKind, cfg: SoloConfig) -> ControllerConfig:
    return cfg.controller if kind == "paper" else cfg.arducopter_controller()


def rates_for(kind: LoopKind, cfg: SoloConfig) -> Rates:
    """What S is computed from. The paper loop's x2 is the forward difference of x1 by
    construction (eq. 50), so "measured" is exactly "difference" there; over ArduCopter's
    loop x2 is a gyro rate, and the profile says (``arducopter.rates``)."""
    return "measured" if kind == "paper" else cfg.arducopter.rates


def qfilter_edges_for(kind: LoopKind, cfg: SoloConfig) -> QEdges:
    """How Q treats a pass's ends: as the paper loop was tuned (odd extension); over
    ArduCopter's loop, per the profile (``arducopter.qfilter_edges``)."""
    return "odd" if kind == "paper" else cfg.arducopter.qfilter_edges


def still_axes(x1d: FloatArray) -> Axes:
    """The axes whose reference does not move."""
    s = [bool(np.ptp(x1d[:, i]) <= STILL_AXIS_RAD) for i in range(3)]
    return (s[0], s[1], s[2])


@dataclass(frozen=True)
class AxisLearning:
    """How each axis learns (``IlsmcLearner``'s per-axis fields): None = as the others."""

    learn_axes: Axes = (True, True, True)
    axis_lam: Vec3 | None = None
    axis_qfilter_hz: AxisCutoffs | None = None


def axis_learning(kind: LoopKind, cfg: SoloConfig, x1d: FloatArray) -> AxisLearning:
    """All axes alike for the paper loop; for ArduCopter's, per ``arducopter.learn_axes``:
    an axis whose reference does not move is frozen (moving), learns like the others
    (all), or learns with the profile's still_lambda and still_qfilter_hz (filtered)."""
    prof = cfg.arducopter
    if kind == "paper" or prof.learn_axes == "all":
        return AxisLearning()
    still = still_axes(x1d)
    if prof.learn_axes == "moving":
        return AxisLearning(learn_axes=(not still[0], not still[1], not still[2]))
    c = controller_for(kind, cfg)
    lam = [prof.still_lambda if s else c.lam for s in still]
    q = [prof.still_qfilter_hz if s else c.qfilter_hz for s in still]
    return AxisLearning(axis_lam=(lam[0], lam[1], lam[2]), axis_qfilter_hz=(q[0], q[1], q[2]))


def learn_axes(kind: LoopKind, cfg: SoloConfig, mission: MissionReference) -> Axes:
    """Which axes learn at all (what the learning margin is checked on)."""
    return axis_learning(kind, cfg, mission.reference.x1d).learn_axes


def make_learner(
    kind: LoopKind,
    model: InnerLoopModel,
    cfg: SoloConfig,
    mission: MissionReference,
    lean_limit: float,
) -> IlsmcLearner:
    c = controller_for(kind, cfg)
    axes = axis_learning(kind, cfg, mission.reference.x1d)
    return IlsmcLearner(
        gains=IlsmcGains(c=c.c, mu=c.mu, lam=c.lam),
        model=model,
        reference=mission.reference,
        u_ilc_limit=c.u_ilc_limit,
        lead=c.learning_lead,
        learn_axes=axes.learn_axes,
        qfilter_hz=c.qfilter_hz,
        lean_limit=lean_limit,
        rates=rates_for(kind, cfg),
        axis_lam=axes.axis_lam,
        axis_qfilter_hz=axes.axis_qfilter_hz,
        qfilter_edges=qfilter_edges_for(kind, cfg),
        # the paper's loop learns as the paper does, with lambda fixed
        noise_gain=kind == "arducopter" and cfg.arducopter.learning_gain == "noise-adaptive",
    )
