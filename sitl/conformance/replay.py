"""A conformance test's targets flown by the bundled vehicle in-process, as the recording
flew them on a vehicle behind MAVLink (shared/conformance/README.md, "How the inputs were
sent"): GUIDED, armed, taken off to 10 m and hovering, 3 s of level targets, then one
SET_ATTITUDE_TARGET (type_mask 7, thrust 0.5: hold altitude) per ATTITUDE sample at 100 Hz,
each acting from the tick after the sample it answers.

The vehicle is ``sitl.simulation.make_vehicle``'s with the ArduCopter loop, the model
``solo-sitl --inner-loop arducopter`` runs; each target goes through pymavlink's codec
(float32 on the wire) into the same SET_ATTITUDE_TARGET handler.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl.conformance.recordings import Array, Recording
from sitl.face.guided_input import GuidedInput
from sitl.scenario import load_scenario, scenario_path
from sitl.simulation import SimOptions, make_vehicle
from sitl.vehicle.vehicle import Vehicle
from solo_ilc.config import load_config
from solo_ilc.link.quaternion import from_euler

M = mavlink
Vec3 = tuple[float, float, float]
SAMPLE_S = 0.01  # ATTITUDE at 100 Hz
_ALT_M = 10.0
_HOVER_S = 5.0
_LEVEL_S = 3.0
_TYPE_MASK = 7  # body rates ignored
_HOLD_ALTITUDE = 0.5


class ReplayError(RuntimeError):
    """The vehicle did not get to the test's start state."""


@dataclass(frozen=True)
class ReplayOptions:
    scenario: str = "nominal"
    seed: int = 0
    params: Mapping[str, float] = field(default_factory=dict)  # solo-sitl --param


@dataclass(frozen=True)
class Replayed:
    """What the vehicle flew (yaw relative to the start) and its own shaped target."""

    recording: Recording
    shaped: Array  # deg, yaw relative to the start


class _Flight:
    def __init__(self, options: ReplayOptions) -> None:
        scenario = load_scenario(scenario_path(options.scenario))
        made = make_vehicle(
            SimOptions(
                scenario=options.scenario,
                inner_loop="arducopter",
                seed=options.seed,
                params=options.params,
            ),
            load_config(),
            scenario,
            options.scenario,
        )
        self.v: Vehicle = made.vehicle
        self.guided = GuidedInput(self.v, made.firmware)
        self.ticks = round(SAMPLE_S / self.v.dt)
        self.tx = M.MAVLink(None, srcSystem=255, srcComponent=190)
        self.rx = M.MAVLink(None, srcSystem=1, srcComponent=1)

    def tick(self) -> None:
        self.v.sense()
        self.v.step()

    def fly(self, seconds: float) -> None:
        for _ in range(round(seconds / self.v.dt)):
            self.tick()

    def airborne(self) -> None:
        v = self.v
        if v.try_set_mode(M.COPTER_MODE_GUIDED) is not None:
            raise ReplayError("GUIDED refused")
        for _ in range(round(120.0 / v.dt)):
            if not v.try_arm(force=False):
                break
            self.tick()
        else:
            raise ReplayError("not armed within 120 s")
        if (why := v.try_takeoff(_ALT_M)) is not None:
            raise ReplayError(why)
        for _ in range(round(30.0 / v.dt)):
            if v.alt > _ALT_M - 0.3 and abs(v.climb_rate) < 0.2:
                break
            self.tick()
        else:
            raise ReplayError("not at 10 m within 30 s")
        self.fly(_HOVER_S)

    def send(self, roll: float, pitch: float, yaw: float) -> None:
        """One SET_ATTITUDE_TARGET, encoded and decoded by pymavlink, into the handler."""
        msg = M.MAVLink_set_attitude_target_message(
            self.v.time_us // 1000,
            1,
            1,
            _TYPE_MASK,
            from_euler(roll, pitch, yaw),
            0.0,
            0.0,
            0.0,
            _HOLD_ALTITUDE,
        )
        decoded = self.rx.parse_buffer(msg.pack(self.tx)) or []
        for m in decoded:
            self.guided.set_attitude_target(m)

    def sample(self, target: tuple[float, float, float]) -> tuple[Vec3, Vec3, Vec3]:
        """Answer this instant's ATTITUDE with ``target`` and fly to the next sample; the
        attitude, rates and shaped target of the sample answered."""
        v = self.v
        v.sense()
        seen = (v.y1, v.y2, v.attitude_target()[0])
        self.send(*target)
        v.step()
        for _ in range(self.ticks - 1):
            self.tick()
        return seen


def replay(targets_deg: Array, options: ReplayOptions | None = None) -> Replayed:
    """Fly n targets (n x 3, deg, yaw relative to the yaw held at the start)."""
    flight = _Flight(options or ReplayOptions())
    flight.airborne()
    yaw0 = flight.v.y1[2]
    for _ in range(round(_LEVEL_S / SAMPLE_S)):
        flight.sample((0.0, 0.0, yaw0))
    n = len(targets_deg)
    response, rates, shaped = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3))
    for k, (r, p, y) in enumerate(np.radians(targets_deg)):
        response[k], rates[k], shaped[k] = flight.sample((float(r), float(p), float(y + yaw0)))
    for a in (response, shaped):
        a[:, 2] = np.unwrap(a[:, 2] - yaw0)
    rec = Recording(
        "replay",
        np.arange(n, dtype=np.float64) * SAMPLE_S,
        np.array(targets_deg, dtype=np.float64),
        np.degrees(response),
        np.degrees(rates),
    )
    return Replayed(rec, np.degrees(shaped))
