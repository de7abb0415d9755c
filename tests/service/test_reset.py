"""The reset's settle judgement on what the vehicle flew with the start point as its target.

The vehicle here is a stand-in holding what a link's ``Vehicle`` would report (its latest
LOCAL_POSITION_NED, its clock, its HEARTBEAT): the reset is a state machine over those, and
what it must not do, count a backlog of samples flown before its first target as settled,
needs a backlog arranged to the millisecond. The formation flights (tests/formation) fly
it over real links.
"""

from __future__ import annotations

import asyncio
import math
from collections.abc import Callable
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from solo_ilc.config import load_config
from solo_ilc.link.copter_modes import GUIDED
from solo_ilc.link.telemetry import AttitudeSample, LocalPositionSample
from solo_ilc.link.vehicle_status import VehicleStatus
from solo_ilc.service.reset import Reset, StartPoint

START = StartPoint(north=15.0, east=0.0, down=-12.0, yaw=0.0)
PARKED = (15.05, 0.09)  # where the last pass ended: 0.1 m off, inside the 0.3 m tolerance


class StandIn:
    """What the reset reads of a vehicle, and the position targets it sends."""

    def __init__(self, clock_ms: int) -> None:
        self.clock_ms = clock_ms
        self.targets: list[tuple[float, float, float, float | None]] = []
        self.latest_local: LocalPositionSample | None = None
        self.callback: Callable[[AttitudeSample], None] | None = None
        armed = int(mavlink2.MAV_MODE_FLAG_SAFETY_ARMED)
        self.status = VehicleStatus(GUIDED, armed, 4, 0.0)

    def goto_local(self, x: float, y: float, z: float, yaw: float | None = None) -> None:
        self.targets.append((x, y, z, yaw))

    def boot_ms(self) -> int:
        return self.clock_ms

    def link_time(self) -> float:
        return self.clock_ms / 1000.0

    def set_attitude_callback(self, cb: Callable[[AttitudeSample], None]) -> None:
        self.callback = cb

    async def wait_for(self, done: Callable[[], bool], timeout: float, what: str) -> None:
        assert done(), what

    def sample(self, reset: Reset, ms: int, north: float, east: float) -> None:
        self.latest_local = LocalPositionSample(ms, north, east, START.down, 0.0, 0.0, 0.0, 0.0)
        reset.on_sample(AttitudeSample(ms, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))


def _reset(v: StandIn) -> Reset:
    cfg = load_config().fly
    assert math.dist(PARKED, (START.north, START.east)) < cfg.reset_tolerance_m
    return Reset(v, START, cfg)  # type: ignore[arg-type]


def test_a_backlog_flown_before_the_first_target_is_not_settled() -> None:
    # The service was held up 1.5 s: the link's clock is at 2000 ms when the reset reads
    # the first sample of a backlog from 500 ms on, the vehicle parked where it was.
    v = StandIn(clock_ms=2000)
    reset = _reset(v)
    for ms in range(500, 2000, 10):
        v.sample(reset, ms, *PARKED)
    assert reset.settled_since is None
    assert not reset._done()
    assert len(v.targets) == 150  # each backlog sample still answered with the start point
    for ms in range(2000, 3010, 10):  # with the target: now it is the vehicle's own doing
        v.sample(reset, ms, *PARKED)
    assert reset.settled_since == 2.0
    assert reset._done()


def test_samples_after_the_first_target_settle_as_before() -> None:
    v = StandIn(clock_ms=500)
    reset = _reset(v)
    for ms in range(500, 1510, 10):
        v.sample(reset, ms, START.north, START.east)
    assert reset.settled_since == 0.5
    assert reset._done()


def test_settled_holds_the_start_point_not_where_it_stands() -> None:
    v = StandIn(clock_ms=500)
    reset = _reset(v)
    for ms in range(500, 1510, 10):
        v.sample(reset, ms, *PARKED)
    report: Any = asyncio.run(reset.run())
    assert report.distance_m > 0.09
    v.targets.clear()
    assert v.callback is not None
    v.callback(AttitudeSample(1510, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
    assert v.targets == [(START.north, START.east, START.down, START.yaw)]
