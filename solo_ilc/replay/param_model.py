"""The loop in the way, from the log's own parameters, for a flight that does not excite it.

A pilot's flight seldom moves the attitude target enough to identify the loop from it; the
log carries the loop's parameters instead. This builds the ArduCopter cascade the simulator
runs (``sitl.vehicle.inner_arducopter``: input shaping, angle P through the square-root
controller, rate PID with its filters and limits) from them, flies fly's identification
excitation through it on the configured airframe (``vehicle:`` inertia and torque limits:
the log does not say the airframe's), and fits the law's model to what it did with
``identify_loop``, as ``fly`` fits a flown excitation.

Parameter names:

- Copter 3.4 and later: ATC_ANG_x_P, ATC_RAT_x_P/I/D/IMAX (FF, FLTT/FLTE/FLTD from 4.0;
  3.4-3.6's single ATC_RAT_x_FILT filtered the derivative, and yaw's whole error),
  ATC_ACCEL_x_MAX, ATC_RATE_x_MAX, ATC_INPUT_TC (3.6+), ATC_RATE_FF_ENAB;
- Copter 3.1-3.3 (the Solo's 3.x): STB_x_P, RATE_x_P/I/D/IMAX/FILT_HZ, ATC_ACCEL_x_MAX,
  ATC_RATE_FF_ENAB, RC_FEEL_RP, converted as Copter 3.4 converted them on upgrade
  (Parameters.cpp, convert_pid_parameters): rate gains x 1.27 (centidegrees and +-4500
  motor units to radians and +-1), x 0.9 on X, V and H frames (FRAME 1-3, whose mixing
  3.4 rescaled), IMAX / 4500; the angle P and the filters as they are. The shaping time
  constant is 1 / (2 + RC_FEEL_RP / 10) s, 3.3's get_smoothing_gain.

x is RLL, PIT, YAW (ATC_ACCEL_R/P/Y_MAX, ATC_RATE_R/P/Y_MAX).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from sitl.vehicle.inner_arducopter import ArduCopterGains, ArduCopterInnerLoop
from solo_ilc.config import SoloConfig
from solo_ilc.control.identification import (
    IdentificationError,
    LoopIdentification,
    excitation,
    identify_loop,
)
from solo_ilc.control.plant import AttitudePlant

Vec3 = tuple[float, float, float]
AXES = ("RLL", "PIT", "YAW")
ACCEL = ("R", "P", "Y")
# Copter 3.4's convert_pid_parameters
PID_SCALER, PID_SCALER_X, IMAX_SCALER = 1.27, 0.9, 1.0 / 4500.0
X_FRAMES = (1, 2, 3)  # FRAME: X, V, H
LOOP_RATE_HZ = 400.0  # SCHED_LOOP_RATE where the log does not say (a Pixhawk, a Solo)
DEFAULT_INPUT_TC = 0.15  # ATC_INPUT_TC's default, where neither it nor RC_FEEL_RP is logged


class ParamsMissingError(ValueError):
    """The log lacks parameters the model needs; the message names them."""


@dataclass(frozen=True)
class LoopParams:
    """The cascade's gains as the log's parameters set them, and how they were read."""

    gains: ArduCopterGains
    loop_rate_hz: float
    names: str  # which generation of names
    used: dict[str, float]
    assumed: tuple[str, ...]  # defaults taken for parameters the log lacks


def _need(params: Mapping[str, float], names: list[str], family: str) -> None:
    missing = [n for n in names if n not in params]
    if missing:
        raise ParamsMissingError(f"{family}: the log lacks {', '.join(missing)}")


def _vec(params: Mapping[str, float], fmt: str, keys: tuple[str, ...], scale: float = 1.0) -> Vec3:
    v = [params[fmt % k] * scale for k in keys]
    return (v[0], v[1], v[2])


def _opt(
    params: Mapping[str, float], fmt: str, keys: tuple[str, ...], default: float, assumed: list[str]
) -> Vec3:
    out = []
    for k in keys:
        name = fmt % k
        if name not in params:
            assumed.append(f"{name} = {default:g}")
        out.append(params.get(name, default))
    return (out[0], out[1], out[2])


def _filters(
    params: Mapping[str, float], old: str | None, assumed: list[str]
) -> tuple[Vec3, Vec3, Vec3]:
    """(FLTT, FLTE, FLTD) in Hz: 4.0's three filters, or the single filter of 3.3 (old =
    'RATE_%s_FILT_HZ') or 3.4-3.6 ('ATC_RAT_%s_FILT'), which filtered the derivative on
    roll and pitch and the whole error on yaw."""
    if old is None:
        return (
            _opt(params, "ATC_RAT_%s_FLTT", AXES, 0.0, assumed),
            _opt(params, "ATC_RAT_%s_FLTE", AXES, 0.0, assumed),
            _opt(params, "ATC_RAT_%s_FLTD", AXES, 0.0, assumed),
        )
    f = _opt(params, old, AXES, 0.0, assumed)
    return (0.0, 0.0, 0.0), (0.0, 0.0, f[2]), f


def _shaping(params: Mapping[str, float], assumed: list[str]) -> float:
    if "ATC_INPUT_TC" in params:
        return params["ATC_INPUT_TC"]
    if "RC_FEEL_RP" in params:
        return 1.0 / (2.0 + min(max(params["RC_FEEL_RP"], 0.0), 100.0) / 10.0)
    assumed.append(f"ATC_INPUT_TC = {DEFAULT_INPUT_TC:g}")
    return DEFAULT_INPUT_TC


def loop_params(params: Mapping[str, float], torque_limit: Vec3) -> LoopParams:
    """The cascade's gains from ATC_* (3.4+) or STB_*/RATE_* (3.1-3.3); raises
    ``ParamsMissingError`` naming what neither set has."""
    assumed: list[str] = []
    modern = [f"ATC_ANG_{a}_P" for a in AXES] + [
        f"ATC_RAT_{a}_{t}" for a in AXES for t in ("P", "I", "D", "IMAX")
    ]
    older = [f"STB_{a}_P" for a in AXES] + [
        f"RATE_{a}_{t}" for a in AXES for t in ("P", "I", "D", "IMAX")
    ]
    if all(n in params for n in modern):
        scale, imax_scale = 1.0, 1.0
        ang, rat, names = "ATC_ANG_%s_P", "ATC_RAT_%s_", "ATC_* (Copter 3.4 and later)"
        old_filter = "ATC_RAT_%s_FILT" if "ATC_RAT_RLL_FLTD" not in params else None
        ff = _opt(params, "ATC_RAT_%s_FF", AXES, 0.0, assumed)
        rate_max = _opt(params, "ATC_RATE_%s_MAX", ACCEL, 0.0, assumed)
    elif all(n in params for n in older):
        x_frame = int(params.get("FRAME", 1)) in X_FRAMES
        if "FRAME" not in params:
            assumed.append("FRAME = 1 (X)")
        scale, imax_scale = (PID_SCALER_X if x_frame else PID_SCALER), IMAX_SCALER
        ang, rat, names = "STB_%s_P", "RATE_%s_", "STB_*/RATE_* (Copter 3.1-3.3)"
        names += f", converted as Copter 3.4 did (rate gains x {scale:g}, IMAX / 4500)"
        old_filter = "RATE_%s_FILT_HZ"
        ff, rate_max = (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
    else:
        lacking = [n for n in modern if n not in params]
        lacking_old = [n for n in older if n not in params]
        raise ParamsMissingError(
            "the log has neither the attitude loop's ATC_* parameters (lacks "
            f"{', '.join(lacking)}) nor its older STB_*/RATE_* (lacks {', '.join(lacking_old)})"
        )
    fltt, flte, fltd = _filters(params, old_filter, assumed)
    cd = math.radians(0.01)  # ATC_ACCEL_x_MAX is in centidegrees/s^2
    accel = _opt(params, "ATC_ACCEL_%s_MAX", ACCEL, 0.0, assumed)
    ff_enabled = params.get("ATC_RATE_FF_ENAB", 1.0) != 0
    if "ATC_RATE_FF_ENAB" not in params:
        assumed.append("ATC_RATE_FF_ENAB = 1")
    gains = ArduCopterGains(
        ang_p=_vec(params, ang, AXES),
        rat_p=_vec(params, rat + "P", AXES, scale),
        rat_i=_vec(params, rat + "I", AXES, scale),
        rat_d=_vec(params, rat + "D", AXES, scale),
        imax=_vec(params, rat + "IMAX", AXES, imax_scale),
        ff=ff,
        fltt=fltt,
        flte=flte,
        fltd=fltd,
        accel_max=(accel[0] * cd, accel[1] * cd, accel[2] * cd),
        rate_max=(math.radians(rate_max[0]), math.radians(rate_max[1]), math.radians(rate_max[2])),
        input_tc=_shaping(params, assumed),
        rate_ff_enabled=ff_enabled,
        torque_limit=torque_limit,
    )
    rate = params.get("SCHED_LOOP_RATE", LOOP_RATE_HZ)
    if "SCHED_LOOP_RATE" not in params:
        assumed.append(f"SCHED_LOOP_RATE = {LOOP_RATE_HZ:g}")
    used = {k: float(v) for k, v in params.items() if k.startswith(("ATC_", "STB_", "RATE_"))}
    return LoopParams(gains, rate, names, used, tuple(assumed))


def excitation_step(g: ArduCopterGains, loop_rate_hz: float, dt: float) -> Vec3:
    """The excitation's ``max_step`` for this cascade: two thirds of the step its input
    shaping takes and stays linear (ATC_ACCEL_x_MAX, ATC_INPUT_TC, the loop rate), and of
    what ATC_RATE_x_MAX allows in one control sample ``dt`` where the rate is limited."""
    steps = []
    for a, r in zip(g.accel_max, g.rate_max, strict=True):
        step = a * g.input_tc / loop_rate_hz if a > 0 else math.radians(1.5)
        steps.append((2.0 / 3.0) * (min(step, r * dt) if r > 0 else step))
    return (steps[0], steps[1], steps[2])


@functools.lru_cache(maxsize=8)
def _identified(
    gains: ArduCopterGains,
    loop_rate_hz: float,
    inertia: Vec3,
    dt: float,
    lean: float,
    yaw: float,
    body: float,
) -> LoopIdentification:
    """fly's excitation flown open loop from hover through the cascade at its loop rate on
    the airframe, and the loop fitted to it (the same parameters give the same model: a
    session replaying several windows of one log simulates once)."""
    ticks = max(1, round(dt * loop_rate_hz))
    tick = dt / ticks
    step = excitation_step(gains, loop_rate_hz, dt)
    ex = excitation(dt, lean, yaw_budget=yaw, body=body, max_step=step)
    inner = ArduCopterInnerLoop(gains, tick)
    plant = AttitudePlant(inertia, tick)
    zero: Vec3 = (0.0, 0.0, 0.0)
    y1, y2 = zero, zero
    inner.reset(y1)
    rows: list[list[float]] = ex.offsets.tolist()
    x1, x2 = np.empty((len(rows), 3)), np.empty((len(rows), 3))
    for k, r in enumerate(rows):
        x1[k], x2[k] = y1, y2
        target = (r[0], r[1], r[2])
        for _ in range(ticks):
            torque = inner.update(target, zero, y1, y2)
            y1, y2 = plant.step(y1, y2, torque, zero)
    if not (np.all(np.isfinite(x1)) and np.all(np.isfinite(x2))):
        raise IdentificationError("the simulated cascade diverged")
    return identify_loop(np.asarray(ex.offsets), x1, x2, dt)


def identify_from_params(lp: LoopParams, config: SoloConfig) -> LoopIdentification:
    """The law's model of the cascade ``lp`` describes, fitted to the simulated excitation
    as fly fits a flown one; raises ``IdentificationError`` if even that cannot be fitted."""
    prof = config.arducopter
    return _identified(
        lp.gains,
        lp.loop_rate_hz,
        config.vehicle.inertia,
        config.controller.dt,
        math.radians(prof.excitation_lean_deg),
        math.radians(prof.excitation_yaw_deg),
        prof.excitation_s,
    )
