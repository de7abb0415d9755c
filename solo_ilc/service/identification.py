"""The short identification flown once per run before learning over ArduCopter's own loop.

From the settled start state the service streams the start attitude plus the multisine
of ``solo_ilc.control.identification.excitation`` (``arducopter.excitation_lean_deg``,
``excitation_yaw_deg``, ``excitation_s``; zero at both ends, so it starts and ends level),
with the same safety as a pass (``GuardedStream``). The samples are kept in
``RUN/identification.npz`` (atomic); ``identify_loop`` fits the law's second-order model
and a richer loop model from them, and ``learning_margin`` checks, before the first pass,
that the configured gains contract over that loop. A failing check refuses the run with
its numbers and what would hold (``suggest_learning``).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from solo_ilc.config import SoloConfig
from solo_ilc.control.applied import applied_inputs, delay_samples
from solo_ilc.control.identification import (
    EXCITATION_MAX_STEP,
    IdentificationError,
    LoopIdentification,
    excitation,
    identify_loop,
)
from solo_ilc.control.ilsmc import IlsmcGains, Rates
from solo_ilc.control.margin import MarginReport, learning_margin, suggest_learning
from solo_ilc.link.telemetry import AttitudeSample
from solo_ilc.link.vehicle import Vehicle
from solo_ilc.log.atomic import atomic_write
from solo_ilc.log.npz import npz_bytes
from solo_ilc.mission import MissionReference
from solo_ilc.replay.param_model import (
    LoopParams,
    ParamsMissingError,
    excitation_step,
    identify_from_params,
    loop_params,
)
from solo_ilc.service.inner_loop import controller_for, learn_axes, rates_for, still_axes
from solo_ilc.service.pass_loop import GuardedStream, PassData

FloatArray = NDArray[np.float64]
Vec3 = tuple[float, float, float]
IDENTIFICATION_FILE = "identification.npz"
_HOLD_THRUST = 0.5  # climb-rate demand: hold altitude


@dataclass(frozen=True)
class VehicleLoop:
    """What the vehicle's own parameters say of its attitude loop, for identification."""

    params: LoopParams | None  # None: they do not describe ArduCopter's cascade
    why_not: str  # '' when they do

    def max_step(self, dt: float) -> Vec3:
        """The excitation's step cap per axis: the vehicle's (its shaping and rate limits),
        or a Solo's (``EXCITATION_MAX_STEP``) when its parameters do not say."""
        if self.params is None:
            return EXCITATION_MAX_STEP
        return excitation_step(self.params.gains, self.params.loop_rate_hz, dt)

    def model(self, cfg: SoloConfig) -> LoopIdentification | None:
        """The loop the parameters describe, fitted as a flown excitation is: what an axis
        the mission holds falls back on when the flight cannot identify it."""
        if self.params is None:
            return None
        # simulated, not flown: excited at least as the profile's defaults excite a loop,
        # whatever budget the flight was given (the axis may have failed for want of it)
        p, d = cfg.arducopter, type(cfg.arducopter)()
        p = dataclasses.replace(
            p,
            excitation_lean_deg=max(p.excitation_lean_deg, d.excitation_lean_deg),
            excitation_yaw_deg=max(p.excitation_yaw_deg, d.excitation_yaw_deg),
        )
        try:
            return identify_from_params(self.params, dataclasses.replace(cfg, arducopter=p))
        except IdentificationError:
            return None


def vehicle_loop(params: dict[str, float], cfg: SoloConfig) -> VehicleLoop:
    try:
        return VehicleLoop(loop_params(params, cfg.vehicle.torque_limits()), "")
    except ParamsMissingError as exc:
        return VehicleLoop(None, str(exc))


def excitation_targets(
    cfg: SoloConfig, start: tuple[float, float, float], max_step: Vec3 = EXCITATION_MAX_STEP
) -> FloatArray:
    """(n, 3) rad: the start attitude plus the identification multisine."""
    p = cfg.arducopter
    exc = excitation(
        cfg.controller.dt,
        math.radians(p.excitation_lean_deg),
        yaw_budget=math.radians(p.excitation_yaw_deg),
        body=p.excitation_s,
        max_step=max_step,
    )
    return np.asarray(exc.offsets + np.asarray(start, dtype=np.float64), dtype=np.float64)


class ExcitationFlight(GuardedStream):
    def __init__(self, vehicle: Vehicle, targets: FloatArray, *, mode: int, dt: float) -> None:
        super().__init__(vehicle, mode=mode, n=targets.shape[0], dt=dt)
        self._targets: list[list[float]] = targets.tolist()

    def _answer(self, k: int, s: AttitudeSample) -> None:
        r, p, y = self._targets[k]
        y = math.remainder(y, 2.0 * math.pi)
        self.v.send_attitude_target(s.time_boot_ms, r, p, y, _HOLD_THRUST, probe=True)
        self._record(k, s, (r, p, y), time.monotonic())
        if k == self.n - 1:
            self._end("completed", "completed", f"identification of {self.n} samples flown", k)


@dataclass(frozen=True)
class IdentificationResult:
    fit: LoopIdentification
    margin: MarginReport
    advice: str  # '' when the margin holds

    def summary(self) -> dict[str, object]:
        m = self.fit.second_order
        return {
            "wn": list(m.wn),
            "zeta": list(m.zeta),
            "fit": self.fit.summary(),
            "margin": [a.factor for a in self.margin.axes],
            "margin_peak_hz": [a.peak_hz for a in self.margin.axes],
            "margin_ok": self.margin.ok,
            "message": self.margin.message,
            # an axis the mission holds that the flight could not identify: why (its model
            # is then the vehicle's parameters')
            "not_identified": {a.axis: a.not_identified for a in self.fit.axes if a.not_identified},
        }


def check(
    a: dict[str, NDArray[Any]],
    dt: float,
    gains: IlsmcGains,
    *,
    lead: int,
    qfilter_hz: float | None,
    learn_axes: tuple[bool, bool, bool],
    rates: Rates,
    required: tuple[bool, bool, bool] = (True, True, True),
    fallback: LoopIdentification | None = None,
) -> IdentificationResult:
    """Fit the loop from the flown identification (the arrays of ``recorded``) and check
    the margin of ``gains``; an axis not ``required`` that cannot be identified takes
    ``fallback``'s (``identify_loop``)."""
    # fitted on what the vehicle held, not on what was sent: a late link is not the loop's
    delay = delay_samples(a["applied_ms"], a["valid"], dt)
    u, held = applied_inputs(a["u_hat"], a["valid"], delay)
    fit = identify_loop(
        u, a["x1"], a["x2"], dt, a["valid"] & held, required=required, fallback=fallback
    )
    model = fit.second_order
    kw = {"lead": lead, "qfilter_hz": qfilter_hz, "learn_axes": learn_axes, "rates": rates}
    margin = learning_margin(model, gains, fit.loop, **kw)  # type: ignore[arg-type]
    advice = ""
    if not margin.ok:
        s = suggest_learning(model, gains, fit.loop, **kw)  # type: ignore[arg-type]
        ways = []
        if s.lam is not None:
            ways.append(f"arducopter.lambda: {s.lam:.2f}")
        if s.qfilter_hz is not None:
            ways.append(f"arducopter.qfilter_hz: {s.qfilter_hz:.1f}")
        advice = (
            "would hold with " + " or ".join(ways)
            if ways
            else "no lambda or Q-filter makes it hold (each failing axis above says what does, "
            "if lower arducopter.c and mu can)"
        )
    return IdentificationResult(fit, margin, advice)


def check_for_mission(
    a: dict[str, NDArray[Any]], cfg: SoloConfig, mission: MissionReference, own: VehicleLoop
) -> IdentificationResult:
    """``check`` as a run over ArduCopter's loop needs it (``fly`` and the sweep's fast
    path alike): the ``arducopter`` gains on the axes the mission learns, and an axis the
    mission holds not required to identify (it falls back on the loop ``own`` describes)."""
    c = controller_for("arducopter", cfg)
    axes = learn_axes("arducopter", cfg, mission)
    still = still_axes(mission.reference.x1d)
    return check(
        a, cfg.controller.dt, IlsmcGains(c.c, c.mu, c.lam), lead=c.learning_lead,
        qfilter_hz=c.qfilter_hz, learn_axes=axes, rates=rates_for("arducopter", cfg),
        required=(not still[0], not still[1], not still[2]),
        fallback=own.model(cfg) if any(still) else None,
    )  # fmt: skip


def recorded(d: PassData, dt: float) -> dict[str, NDArray[Any]]:
    """The arrays of ``RUN/identification.npz`` (docs/formats.md), which the fit uses as
    they are: a missing sample is 0 there, and not valid."""
    return {
        "dt": np.array(dt),
        "u_hat": np.nan_to_num(d.u_hat),
        "x1": np.nan_to_num(d.x1),
        "x2": np.nan_to_num(d.x2),
        "valid": d.valid,
        "applied_ms": d.applied_ms,
    }


def save(run_dir: Path, flight: ExcitationFlight, dt: float) -> Path:
    arrays = recorded(flight.data, dt)
    return atomic_write(run_dir / IDENTIFICATION_FILE, npz_bytes(arrays), overwrite=True)
