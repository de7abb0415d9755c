"""One learning run in-process: the simulator's own vehicle stepped by the service's own law.

What ``solo-ilc fly`` does against a lockstep ``solo-sitl``, without the sockets and the
MAVLink encoding in between:

- the vehicle is ``sitl.simulation.make_vehicle``'s, the one ``solo-sitl`` runs (paper PID
  or ArduCopter's 400 Hz cascade, the scenario's disturbance, gusts, wind, noise, inertia
  mismatch); its SET_ATTITUDE_TARGETs go through the simulator's own ``GuidedInput``;
- the controller is ``make_learner``'s ``IlsmcLearner`` and its ``IlsmcLaw``, over the
  paper loop's eq. (53) model (``choose_inner_loop``) or, over ArduCopter's, the
  second-order fit of the multisine ``identification`` flies first, with the same margin
  check (a refusal is recorded as the verdict, and the run flies anyway so a sweep can
  count the check's false refusals);
- one target per ATTITUDE sample at the control rate, thrust from the mission's climb
  rate (``ClimbRateThrust``), learning between passes by eq. (60) on the pass's samples.

What crosses the wire is quantised as the wire would: the vehicle's ``sense`` already
rounds ATTITUDE's angles and rates to float32, the target's quaternion and thrust are
rounded to float32 here, the parameters the controller reads (PARAM_VALUE) too. What
differs from a lockstep ``fly``: the take-off and each reset settle through the same
GUIDED position controller but from slightly different states (LOCAL_POSITION_NED's rate
and the position target's repeat are not modelled), so the stream's phase and each pass's
start differ by a few ticks; a lossy-link scenario's faults (``sitl.faults``, on the
link) do not apply; a waypoint mission's path error is measured (the vehicle's position
at each sample against the planned path) but the path itself is not learned.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, cast

import numpy as np

from sitl.face.guided_input import GuidedInput
from sitl.scenario import Scenario
from sitl.simulation import SimOptions, make_vehicle
from sitl.vehicle.vehicle import Vehicle
from solo_ilc.config import SoloConfig
from solo_ilc.control.ilsmc import NonFiniteInputError
from solo_ilc.control.inner_model import InnerLoopModel
from solo_ilc.control.iteration import IlsmcLearner
from solo_ilc.control.margin import MarginReport
from solo_ilc.control.metrics import TrackingMetrics
from solo_ilc.control.path_metrics import PathErrors, path_errors
from solo_ilc.link.copter_modes import GUIDED
from solo_ilc.link.errors import TargetRefusedError
from solo_ilc.link.quaternion import from_euler
from solo_ilc.link.targets import TYPE_MASK_ATTITUDE_THRUST, TargetLimits, check_attitude_target
from solo_ilc.mission import MissionReference
from solo_ilc.service import identification
from solo_ilc.service.inner_loop import (
    LoopKind,
    choose_inner_loop,
    make_learner,
)
from solo_ilc.service.learning_step import pass_metrics
from solo_ilc.service.pass_loop import PassData, PassLaw
from solo_ilc.service.reset import StartPoint, settled
from solo_ilc.service.runner import learning_diverges
from solo_ilc.service.thrust import ClimbRateThrust, Thrust

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]
Outcome = Literal["completed", "diverged", "refused", "nonfinite", "unsettled"]
_F32 = struct.Struct("<f")
_Q32 = struct.Struct("<4f")
_TAKEOFF_TOLERANCE_M = 0.3  # what fly waits for (runner._airborne)
_HOLD_THRUST = 0.5


class FastPathError(RuntimeError):
    """The run could not get to its first pass (no arming, no take-off, no settling)."""


def _f32(x: float) -> float:
    return float(_F32.unpack(_F32.pack(x))[0])


@dataclass
class _Target:
    """The fields of SET_ATTITUDE_TARGET that ``GuidedInput`` reads, float32 as sent."""

    q: Quat
    thrust: float
    type_mask: int = TYPE_MASK_ATTITUDE_THRUST
    body_roll_rate: float = 0.0
    body_pitch_rate: float = 0.0
    body_yaw_rate: float = 0.0


@dataclass(frozen=True)
class FastSetup:
    """One run: the service's config, the vehicle's scenario, the mission, the loop."""

    config: SoloConfig
    scenario: Scenario
    mission: MissionReference
    inner_loop: LoopKind
    seed: int = 0
    params: Mapping[str, float] = field(default_factory=dict)  # solo-sitl --param
    scenario_source: str | Path = "sweep"


@dataclass(frozen=True)
class FastPass:
    iteration: int
    outcome: Outcome
    reason: str
    metrics: TrackingMetrics | None
    data: PassData
    path: PathErrors | None = None  # against the planned path (waypoint missions)


@dataclass
class FastRun:
    kind: LoopKind
    margin: MarginReport | None  # the identification's check (ArduCopter's loop only)
    passes: list[FastPass]


class FastPath:
    """The vehicle, the guided input and the controller of one run, ready to fly passes."""

    def __init__(self, setup: FastSetup) -> None:
        self.setup = setup
        cfg = setup.config
        opts = SimOptions(
            inner_loop=setup.inner_loop, seed=setup.seed, lockstep=True, params=setup.params
        )
        made = make_vehicle(opts, cfg, setup.scenario, setup.scenario_source)
        self.v: Vehicle = made.vehicle
        self.guided = GuidedInput(self.v, made.firmware)
        # what the service reads over PARAM_VALUE: float32
        self.params = {k: _f32(x) for k, x in made.params.as_dict().items()}
        lim = cfg.safety.lean_limit_deg
        self.limits = TargetLimits.from_params(
            self.params, lean_limit=None if lim is None else math.radians(lim)
        )
        self.dt = cfg.controller.dt
        self.ratio = round(self.dt / self.v.dt)
        if self.ratio < 1 or abs(self.ratio * self.v.dt - self.dt) > 1e-9:
            raise FastPathError(f"controller.dt {self.dt:g} s is not a multiple of the tick")
        self.mission = setup.mission
        self.start = StartPoint(0.0, 0.0, 0.0, 0.0)
        self.flown = np.zeros((0, 3))

    # -- getting there -----------------------------------------------------------------

    def _tick(self) -> None:
        self.v.sense()
        self.v.step()

    def _until(self, done: Callable[[], bool], timeout_s: float, what: str) -> None:
        for _ in range(math.ceil(timeout_s / self.v.dt)):
            if done():
                return
            self._tick()
        raise FastPathError(f"{what}: not within {timeout_s:g} s of vehicle time")

    def airborne(self) -> None:
        """GUIDED, armed, taken off to the mission's start altitude, anchored, settled."""
        v, cfg = self.v, self.setup.config
        if v.try_set_mode(GUIDED) is not None:
            raise FastPathError("GUIDED refused")
        self._until(lambda: not v.try_arm(force=False), cfg.preflight.ready_timeout_s, "arm")
        alt = cfg.fly.takeoff_altitude or self.mission.start.altitude
        if (why := v.try_takeoff(alt)) is not None:
            raise FastPathError(why)
        self._until(
            lambda: abs(v.alt - alt) <= _TAKEOFF_TOLERANCE_M, cfg.fly.takeoff_timeout_s, "climb"
        )
        self.mission = self.mission.anchored(v.y1[2])
        s = self.mission.start
        self.start = StartPoint(s.north, s.east, -s.altitude, s.yaw)

    def reset(self) -> None:
        """Back to the start point in GUIDED's position mode, settled for fly.settle_s."""
        v, fc, p = self.v, self.setup.config.fly, self.start
        g = v.guided_mode()
        assert g is not None
        need = round(fc.settle_s / self.dt)
        held = 0
        for _ in range(math.ceil(fc.reset_timeout_s / self.dt)):
            v.sense()
            g.set_position(v, (p.north, p.east), -p.down, p.yaw)
            ned = (v.ne[0], v.ne[1], -v.alt)
            vel = (v.vel_ne[0], v.vel_ne[1], -v.climb_rate)
            ok, _ = settled(fc, p, ned, vel, v.y1, v.y2)
            held = held + 1 if ok else 0
            if held > need:
                return
            v.step()
            for _ in range(self.ratio - 1):
                self._tick()
        raise FastPathError(f"not settled at the start within {fc.reset_timeout_s:g} s")

    # -- a stream of targets -----------------------------------------------------------

    def stream(
        self, n: int, answer: Callable[[int, Vec3, Vec3], tuple[Vec3, float]], marker: int | None
    ) -> tuple[PassData, str | None]:
        """One target per ATTITUDE sample for n samples; (what flew, why it stopped early).
        Where the vehicle was at each sample (NED, m) goes into ``self.flown``."""
        v, guided, ratio = self.v, self.guided, self.ratio
        data = PassData.empty(n)
        self.flown = flown = np.full((n, 3), np.nan)
        x1s, x2s, us, valid = data.x1, data.x2, data.u_hat, data.valid
        for k in range(n):
            v.sense()
            y1, y2 = v.y1, v.y2
            if k == 0 and marker is not None:
                v.begin_pass(marker, v.time_us // 1000 * 1000)
            try:
                (r, p, y), thrust = answer(k, y1, y2)
                check_attitude_target(r, p, y, thrust, self.limits)
            except TargetRefusedError as exc:
                return data, f"refused: {exc}"
            except NonFiniteInputError as exc:
                return data, f"nonfinite: {exc}"
            q = cast(Quat, _Q32.unpack(_Q32.pack(*from_euler(r, p, y))))
            guided.set_attitude_target(cast(Any, _Target(q, _f32(thrust))))
            x1s[k], x2s[k], us[k], valid[k] = y1, y2, (r, p, y), True
            flown[k] = v.ne[0], v.ne[1], -v.alt
            if k == n - 1 and marker is not None:
                v.end_pass()
            v.step()
            for _ in range(ratio - 1):
                v.sense()
                v.step()
        return data, None

    def identify(self) -> tuple[InnerLoopModel, MarginReport]:
        """ArduCopter's loop: the multisine flown, fitted and checked as fly does (its step
        caps and a held axis's fallback from the vehicle's parameters)."""
        cfg = self.setup.config
        self.reset()
        own = identification.vehicle_loop(self.params, cfg)
        targets: list[list[float]] = identification.excitation_targets(
            cfg, (0.0, 0.0, self.start.yaw), own.max_step(self.dt)
        ).tolist()

        def answer(k: int, x1: Vec3, x2: Vec3) -> tuple[Vec3, float]:
            r, p, y = targets[k]
            return (r, p, math.remainder(y, 2.0 * math.pi)), _HOLD_THRUST

        data, stopped = self.stream(len(targets), answer, None)
        if stopped is not None:
            raise FastPathError(f"identification: {stopped}")
        result = identification.check_for_mission(
            identification.recorded(data, self.dt), cfg, self.mission, own
        )
        return result.fit.second_order, result.margin

    def fly_pass(self, j: int, law: PassLaw, thrust: Thrust) -> tuple[PassData, str | None]:
        def answer(k: int, x1: Vec3, x2: Vec3) -> tuple[Vec3, float]:
            return law.step(k, x1, x2).u_hat, thrust(k, x1)

        return self.stream(self.mission.n, answer, j)


def fly_fast(setup: FastSetup, passes: int) -> FastRun:
    """``passes`` learning passes of ``setup``, as ``solo-ilc fly`` would fly them."""
    fp = FastPath(setup)
    cfg = setup.config
    fp.airborne()
    choice = choose_inner_loop(fp.params, cfg)
    margin: MarginReport | None = None
    if choice.model is not None:
        model: InnerLoopModel = choice.model
    else:
        model, margin = fp.identify()
    learner = make_learner(choice.kind, model, cfg, fp.mission, fp.limits.lean_limit)
    thrust = ClimbRateThrust(fp.mission.climb_rate, fp.params)
    return FastRun(choice.kind, margin, _passes(fp, learner, thrust, passes))


def _passes(fp: FastPath, learner: IlsmcLearner, thrust: Thrust, passes: int) -> list[FastPass]:
    fly_cfg = fp.setup.config.fly
    out: list[FastPass] = []
    base: float | None = None
    for j in range(passes):
        try:
            fp.reset()
        except FastPathError as exc:
            out.append(FastPass(j, "unsettled", str(exc), None, PassData.empty(fp.mission.n)))
            break
        data, stopped = fp.fly_pass(j, learner.law(), thrust)
        metrics = pass_metrics(fp.mission, data) if data.samples else None
        planned = fp.mission.position
        path = None if planned is None else path_errors(planned, fp.flown, data.valid)
        if stopped is not None:
            kind, _, reason = stopped.partition(": ")
            out.append(FastPass(j, cast(Outcome, kind), reason, metrics, data, path))
            break
        assert metrics is not None
        total = sum(metrics.itae.values())
        if base is None:
            base = total
        elif learning_diverges(fly_cfg, total, base):
            why = f"ITAE {total:.4g} deg s^2 is {total / base:.2f} times pass 0's {base:.4g}"
            out.append(FastPass(j, "diverged", why, metrics, data, path))
            break
        flown = f"all {fp.mission.n} samples flown"
        out.append(FastPass(j, "completed", flown, metrics, data, path))
        learner.learn(data.x1, data.x2, data.valid)
    return out
