"""The model of the loop in the way, and the learning gains, for a flight flown by the
vehicle's own controller: the choices ``fly`` makes (``solo_ilc.service.inner_loop``),
made from the log.

``--model`` (default ``auto``):

- ``auto``: as ``fly`` decides from the vehicle's parameters. The bundled simulator's paper
  loop (``SIM_INNER_LOOP`` = 0 with ``SIM_PID_*`` in the log) is eq. (53) with those gains:
  ``PaperCascadeModel`` and the ``controller`` gains (Table 2). Anything else is
  ArduCopter's cascade, which eq. (53) does not describe, learned over with the
  ``arducopter`` profile's gains, an axis whose reference does not move learning as the
  profile says (``arducopter.learn_axes``: gently, by default), with S from the rates the
  profile names (``arducopter.rates``: the angles' forward difference by default) and the
  Q-filter's ends as it says (``arducopter.qfilter_edges``). Its model, the first that
  holds: identified from the window (logged desired attitude in, attitude and rates out)
  where the window excites the loop; else the cascade set from the log's own parameters
  (``param_model``: ATC_*, or STB_*/RATE_* of Copter 3.1-3.3), simulated and fitted; else,
  for a log without them, the law's model fitted per axis on the axes the window does
  move (below); else a refusal naming what is missing. The JSON's ``model.source`` says
  which (``identified``, ``parameters``, ``identified per axis``);
- ``params``: the paper loop from SIM_*, else the cascade from the log's parameters,
  refusing a log that lacks them (naming the parameters);
- ``identify``: the window's identification whatever the parameters say;
- ``config``: the configuration's inner loop (``inner_loop``, eq. (53), with the inertia
  estimate) and the ``controller`` gains; refused for a log whose parameters are
  ArduCopter's loop (Table 2's gains diverge over it).

Identification is ``fly``'s: ``control.identification.identify_loop`` (the law's
second-order model and an ARX model of the loop, judged on held-out data), then
``control.margin.learning_margin`` of the gains over it, to Nyquist: a margin that fails
is refused with its numbers, as ``fly`` refuses it before a first pass. ``fly`` flies an
excitation designed for this; a logged flight often leaves an axis unexcited (yaw held),
and then ``identify_loop`` refuses the whole record. Replay then fits the law's
second-order model per axis (below), learns only on the axes it could fit, and says that
the margin was checked at low frequency only: lambda G_fit / G < 2 on every learning axis
(|1 - lambda G_true/G| < 1 at rest). That low-frequency check also guards the ``config``
and ``params`` models against a loop the flight shows to be faster than they believe.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from solo_ilc.config import ControllerConfig, SoloConfig
from solo_ilc.configio import to_mapping
from solo_ilc.control.angles import wrap_pi_array
from solo_ilc.control.identification import (
    IdentificationError,
    LoopIdentification,
    identify_loop,
)
from solo_ilc.control.ilsmc import IlsmcGains, Rates
from solo_ilc.control.inner_model import InnerLoopModel, PaperCascadeModel, SecondOrderLoopModel
from solo_ilc.control.learning import QEdges
from solo_ilc.control.margin import learning_margin
from solo_ilc.control.metrics import AXES
from solo_ilc.control.pid import PidGains
from solo_ilc.replay.errors import ReplayError
from solo_ilc.replay.param_model import ParamsMissingError, identify_from_params, loop_params
from solo_ilc.service.inner_loop import (
    AxisLearning,
    InnerLoopError,
    axis_learning,
    choose_inner_loop,
    controller_for,
    qfilter_edges_for,
    rates_for,
)

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
ModelChoice = Literal["auto", "config", "params", "identify"]
Axes = tuple[bool, bool, bool]
MIN_EXCITATION = math.radians(0.2)
MIN_R2 = 0.5


@dataclass(frozen=True)
class AxisFit:
    """The per-axis fit of x2(k+1) - x2(k) = dt (G (x_d(k) - x1(k)) + a x2(k))."""

    axis: str
    gain: float  # G, 1/s^2
    damping: float  # a, 1/s
    r2: float
    excitation: float  # rad RMS of x_d about its mean
    why: str  # '' when identified

    @property
    def identified(self) -> bool:
        return not self.why

    def as_dict(self) -> dict[str, Any]:
        wn = math.sqrt(self.gain) if self.gain > 0 else None
        return {
            "axis": self.axis,
            "G": self.gain,
            "wn": wn,
            "zeta": None if wn is None else -self.damping / (2 * wn),
            "r2": self.r2,
            "excitation_deg": math.degrees(self.excitation),
            "identified": self.identified,
            "why": self.why,
        }


Fits = tuple[AxisFit, AxisFit, AxisFit]


def fit_per_axis(
    u: FloatArray,
    x1: FloatArray,
    x2: FloatArray,
    dt: float,
    valid: BoolArray,
    bandwidth_hz: float | None = None,
) -> Fits:
    """G and a per axis by least squares over the valid one-step pairs; an axis whose
    target hardly moves or whose fit explains little is marked, not refused, and so is a
    fit whose natural frequency is beyond ``bandwidth_hz`` (the logged samples' Nyquist:
    a 10 Hz log cannot show a 16 Hz loop; interpolated samples fit one anyway)."""
    rows = np.flatnonzero(valid[:-1] & valid[1:])
    fits = []
    for i in range(3):
        excitation = float(np.std(u[valid, i])) if np.any(valid) else 0.0
        if rows.size < 10:
            fits.append(AxisFit(AXES[i], 0.0, 0.0, 0.0, excitation, "too few samples"))
            continue
        reg = np.column_stack((wrap_pi_array(u[rows, i] - x1[rows, i]), x2[rows, i]))
        acc = (x2[rows + 1, i] - x2[rows, i]) / dt
        (g, a), *_ = np.linalg.lstsq(reg, acc, rcond=None)
        spread = float(np.sum((acc - acc.mean()) ** 2))
        r2 = 1.0 - float(np.sum((acc - reg @ np.array([g, a])) ** 2)) / spread if spread else 0.0
        why = ""
        if excitation < MIN_EXCITATION:
            why = (
                f"the desired attitude hardly moves ({math.degrees(excitation):.3f} deg RMS < "
                f"{math.degrees(MIN_EXCITATION):.1f})"
            )
        elif not g > 0:
            why = f"G = {g:.3g} is not positive"
        elif r2 < MIN_R2:
            why = f"the fit explains little (R^2 = {r2:.2f} < {MIN_R2})"
        elif bandwidth_hz is not None and math.sqrt(g) > 2 * math.pi * bandwidth_hz:
            why = (
                f"wn = {math.sqrt(g):.1f} rad/s is beyond what the logged samples can show "
                f"({bandwidth_hz:.2f} Hz)"
            )
        fits.append(AxisFit(AXES[i], float(g), float(a), r2, excitation, why))
    return fits[0], fits[1], fits[2]


@dataclass(frozen=True)
class PassArrays:
    """The pass on its grid as the model choice sees it: the reference ``x1d``, the logged
    desired attitude ``u`` (finite), ``x1``, ``x2`` and which samples count."""

    x1d: FloatArray
    u: FloatArray
    x1: FloatArray
    x2: FloatArray
    dt: float
    valid: BoolArray
    bandwidth_hz: float | None = None  # what the logged samples can show (None: the grid's)


@dataclass(frozen=True)
class LoopChoice:
    model: InnerLoopModel
    source: str
    reason: str
    controller: ControllerConfig
    learn_axes: Axes
    fit: Fits
    rates: Rates
    margin: dict[str, Any] | None = None
    warnings: tuple[str, ...] = ()
    axis: AxisLearning = field(default_factory=AxisLearning)  # per-axis gain and Q cutoff
    qfilter_edges: QEdges = "odd"
    noise_gain: bool = False  # IlsmcLearner.noise_gain, as fly learns over this loop
    params_used: dict[str, float] | None = None  # the log's parameters the model was set from

    @property
    def gains(self) -> IlsmcGains:
        c = self.controller
        return IlsmcGains(c=c.c, mu=c.mu, lam=c.lam)

    def as_dict(self) -> dict[str, Any]:
        return {
            "source": self.source,
            "reason": self.reason,
            "kind": type(self.model).__name__,
            "params": to_mapping(self.model),
            "gain": list(self.model.gain()),
            "learn_axes": list(self.learn_axes),
            "rates": self.rates,
            "fit": [f.as_dict() for f in self.fit],
            "margin": self.margin,
            "params_used": self.params_used,
        }


def _per_axis_model(fits: Fits, file: Path, why: str) -> SecondOrderLoopModel:
    ok = [f for f in fits if f.identified]
    if not ok:
        raise ReplayError(
            file,
            "--model",
            f"the loop cannot be identified from this window ({why}): "
            + "; ".join(f"{f.axis}: {f.why}" for f in fits),
        )
    # Axes that were not identified do not learn; any positive wn keeps the law defined.
    fill = math.sqrt(float(np.exp(np.mean([math.log(f.gain) for f in ok]))))
    wn = [math.sqrt(f.gain) if f.identified else fill for f in fits]
    zeta = [-f.damping / (2 * w) if f.identified else 1.0 for f, w in zip(fits, wn, strict=True)]
    return SecondOrderLoopModel((wn[0], wn[1], wn[2]), (zeta[0], zeta[1], zeta[2]))


def _learning(
    config: SoloConfig, p: PassArrays
) -> tuple[ControllerConfig, Rates, AxisLearning, QEdges]:
    """fly's learning setup over ArduCopter's loop: the ``arducopter`` profile."""
    return (
        controller_for("arducopter", config),
        rates_for("arducopter", config),
        axis_learning("arducopter", config, p.x1d),
        qfilter_edges_for("arducopter", config),
    )


def _margin_checked(
    ident: LoopIdentification,
    source: str,
    reason: str,
    config: SoloConfig,
    p: PassArrays,
    fits: Fits,
    file: Path,
    warnings: tuple[str, ...] = (),
) -> LoopChoice:
    """The identified model with fly's margin check of the profile's gains over it."""
    controller, rates, axis, edges = _learning(config, p)
    gains = IlsmcGains(c=controller.c, mu=controller.mu, lam=controller.lam)
    report = learning_margin(
        ident.second_order,
        gains,
        ident.loop,
        lead=controller.learning_lead,
        qfilter_hz=controller.qfilter_hz,
        learn_axes=axis.learn_axes,
        rates=rates,
    )
    if not report.ok:
        raise ReplayError(file, "learning margin", f"refused, as fly refuses it: {report.message}")
    margin = {
        "fit": ident.summary(),
        "factor": [a.factor for a in report.axes],
        "peak_hz": [a.peak_hz for a in report.axes],
        "message": report.message,
    }
    return LoopChoice(
        ident.second_order,
        source,
        reason,
        controller,
        axis.learn_axes,
        fits,
        rates,
        margin,
        warnings=warnings,
        axis=axis,
        qfilter_edges=edges,
        noise_gain=config.arducopter.learning_gain == "noise-adaptive",
    )


def _per_axis(
    config: SoloConfig, p: PassArrays, fits: Fits, reason: str, why: str, file: Path
) -> LoopChoice:
    """The law's model fitted per axis on the window (only the axes it could fit learn)."""
    controller, rates, axis, edges = _learning(config, p)
    moving = axis.learn_axes
    axes = (
        moving[0] and fits[0].identified,
        moving[1] and fits[1].identified,
        moving[2] and fits[2].identified,
    )
    return LoopChoice(
        _per_axis_model(fits, file, why),
        "identified per axis",
        reason,
        controller,
        axes,
        fits,
        rates,
        warnings=(
            f"the loop is not identifiable as fly identifies it ({why}); fitted per axis "
            "instead, and the learning margin checked at low frequency only",
        ),
        axis=axis,
        qfilter_edges=edges,
        noise_gain=config.arducopter.learning_gain == "noise-adaptive",
    )


def _from_params(
    params: Mapping[str, float], config: SoloConfig, p: PassArrays, fits: Fits, file: Path, why: str
) -> LoopChoice:
    """ArduCopter's cascade set from the log's parameters, simulated and fitted (raises
    ``ParamsMissingError`` naming what the log lacks)."""
    lp = loop_params(params, config.vehicle.torque_limits())
    try:
        ident = identify_from_params(lp, config)
    except IdentificationError as exc:
        raise ReplayError(
            file, "--model", f"the cascade the parameters describe cannot be fitted: {exc}"
        ) from exc
    reason = (
        f"{why}ArduCopter's cascade (angle P, rate PID, input shaping, filters, limits) set "
        f"from the log's {lp.names}, simulated at {lp.loop_rate_hz:g} Hz through fly's "
        "identification excitation on the configured airframe (vehicle: inertia, torque "
        "limits) and fitted to the law's model"
    )
    warnings: tuple[str, ...] = ()
    if lp.assumed:
        warnings = (f"parameters the log lacks, taken at their defaults: {', '.join(lp.assumed)}",)
    choice = _margin_checked(ident, "parameters", reason, config, p, fits, file, warnings)
    return replace(choice, params_used=lp.used)


def _arducopter_log(params: Mapping[str, float]) -> bool:
    """Whether the log's parameters show ArduCopter's own attitude loop."""
    ardu = any(k.startswith(("ATC_", "STB_", "RATE_")) for k in params)
    return ardu and int(params.get("SIM_INNER_LOOP", 1)) != 0


def choose_model(
    choice: ModelChoice,
    params: Mapping[str, float],
    config: SoloConfig,
    p: PassArrays,
    file: Path,
) -> LoopChoice:
    """The model and gains ``choice`` asks for, for the pass ``p`` of a log with ``params``."""
    fits = fit_per_axis(p.u, p.x1, p.x2, p.dt, p.valid, p.bandwidth_hz)
    all_axes = (True, True, True)
    if choice == "config":
        if _arducopter_log(params):
            raise ReplayError(
                file,
                "--model config",
                "the log's parameters are ArduCopter's attitude loop (ATC_*/STB_*/RATE_*), "
                "which eq. (53)'s PID model and the controller: gains do not describe (the "
                "learning diverges over it): use --model auto, params or identify",
            )
        il = config.inner_loop
        model = PaperCascadeModel(PidGains(il.kp, il.ki, il.kd), config.inertia_estimate, p.dt)
        reason = "the configuration's inner loop (eq. (53), inner_loop)"
        rates = rates_for("paper", config)
        return LoopChoice(model, "config", reason, config.controller, all_axes, fits, rates)
    if choice == "identify":
        try:
            ident = identify_loop(p.u, p.x1, p.x2, p.dt, p.valid)
        except IdentificationError as exc:
            return _per_axis(config, p, fits, "--model identify", str(exc), file)
        return _margin_checked(ident, "identified", "--model identify", config, p, fits, file)
    try:
        loop = choose_inner_loop(dict(params), config)
    except InnerLoopError as exc:
        raise ReplayError(file, "--model", str(exc)) from exc
    if loop.model is not None:
        controller, rates = controller_for("paper", config), rates_for("paper", config)
        return LoopChoice(loop.model, "params", loop.reason, controller, all_axes, fits, rates)
    if choice == "params":
        try:
            return _from_params(params, config, p, fits, file, "")
        except ParamsMissingError as exc:
            raise ReplayError(file, "--model params", str(exc)) from exc
    # auto: the window's own identification, else the parameters, else a per-axis fit
    try:
        ident = identify_loop(p.u, p.x1, p.x2, p.dt, p.valid)
    except IdentificationError as exc:
        unidentified = str(exc)
    else:
        return _margin_checked(ident, "identified", loop.reason, config, p, fits, file)
    try:
        why = f"the window does not identify the loop ({unidentified}): "
        return _from_params(params, config, p, fits, file, why)
    except ParamsMissingError as exc:
        if not any(f.identified for f in fits):
            raise ReplayError(
                file,
                "--model auto",
                f"no model of the loop: the window does not identify it ({unidentified}; per "
                f"axis: {'; '.join(f'{f.axis}: {f.why}' for f in fits)}), and {exc}",
            ) from exc
        return _per_axis(config, p, fits, loop.reason, unidentified, file)


def check_gain(choice: LoopChoice, file: Path) -> None:
    """Refuse a model whose gain is so far below the loop's fitted one that learning
    diverges at low frequency (lambda G_fit / G >= 2 on a learning axis)."""
    g = choice.model.gain()
    lam = choice.controller.lam
    bad = [
        f"{f.axis}: fitted G = {f.gain:.4g} 1/s^2, the model's {g[i]:.4g}: lambda G_fit/G = "
        f"{lam * f.gain / g[i]:.3g} >= 2"
        for i, f in enumerate(choice.fit)
        if choice.learn_axes[i] and f.identified and lam * f.gain / g[i] >= 2.0
    ]
    if bad:
        raise ReplayError(
            file,
            "--model",
            f"learning with the {choice.source} model would diverge over the loop this flight "
            f"shows ({'; '.join(bad)}): use --model identify, or check the model",
        )
