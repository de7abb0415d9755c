"""The formation's side of each member's run (``service.fleet.FleetMember``): one frame for
all, passes that start together and end together, separation watched in flight, and the
formation's error once every member has ended a pass.

A pass ``seq`` starts once every member has settled at its start point. It ends for all
when it ends for one: a member's abort stops the others' flights at once ("formation", the
reason naming the member), a pair closer than ``min_separation_m`` stops every flight
("separation", which ends the run); a member that cannot go on ends the formation (each
member still waiting is stopped, its vehicle handed to its safe mode).
"""

from __future__ import annotations

import asyncio
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from solo_ilc.formation.geometry import (
    FormationErrors,
    SeparationWatch,
    formation_errors,
    frame_shift,
    moved,
)
from solo_ilc.formation.spec import Member
from solo_ilc.link.events import Event, LocalPositionReceived
from solo_ilc.link.vehicle import Vehicle
from solo_ilc.mission import MissionReference
from solo_ilc.service.aftermath import RunStoppedError
from solo_ilc.service.pass_loop import EndKind, PassEnd, PassFlight

FloatArray = NDArray[np.float64]
HOME_TIMEOUT_S = 30.0


@dataclass
class FormationPass:
    """What the members flew together as pass ``seq``."""

    seq: int  # of the formation's record (a resumed run's passes come first)
    index: int  # of this run's passes: the members' own pass reports at this index
    ends: dict[str, PassEnd] = field(default_factory=dict)
    flown: dict[str, FloatArray] = field(default_factory=dict)  # formation frame, NaN unknown
    errors: FormationErrors | None = None
    closest_m: float = math.inf

    @property
    def outcome(self) -> str:
        done = all(e.outcome == "completed" for e in self.ends.values())
        return "completed" if done else "aborted"

    def first_abort(self) -> tuple[str, PassEnd] | None:
        for name, e in self.ends.items():
            if e.outcome != "completed" and e.kind != "formation":
                return name, e
        return None


@dataclass
class _Barrier:
    resetting: set[str] = field(default_factory=set)  # members at their reset
    reset: asyncio.Event = field(default_factory=asyncio.Event)  # every member is
    arrived: set[str] = field(default_factory=set)
    released: asyncio.Event = field(default_factory=asyncio.Event)
    finished: asyncio.Event = field(default_factory=asyncio.Event)  # every member ended
    abort: str | None = None


def vehicle_origin(v: Vehicle) -> tuple[float, float] | None:
    """The vehicle's EKF origin (lat, lon deg) from its HOME_POSITION, None before one."""
    fix = v.session.readiness.state.home_fix
    if fix is None:
        return None
    lat, lon, x, y = fix
    return moved((lat, lon), -x, -y)


class Coordinator:
    def __init__(
        self,
        members: tuple[Member, ...],
        reference: tuple[float, float],
        heading_rad: float,
        min_separation_m: float,
        on_pass: Callable[[FormationPass], None],
        seq0: int = 0,
    ) -> None:
        self.members = {m.name: m for m in members}
        self.reference = reference
        self.heading = heading_rad
        self.min_separation_m = min_separation_m
        self.on_pass = on_pass
        self.shift: dict[str, tuple[float, float]] = {}
        self.planned: dict[str, FloatArray] = {}  # formation frame, (n, 3)
        self.passes: dict[int, FormationPass] = {}
        self._barriers: dict[int, _Barrier] = {}
        self._flights: dict[str, tuple[PassFlight, Callable[[Event], None]]] = {}
        self._watch: SeparationWatch | None = None
        self.seq0 = seq0  # passes of the formation flown before this resumed run
        self.over: tuple[str, int] | None = None  # why the formation cannot fly on, exit code
        self.dt = math.nan  # the mission's, once placed

    def slot(self, name: str) -> MemberSlot:
        return MemberSlot(self, name)

    # -- what each member's run calls ------------------------------------------------

    async def place(
        self, name: str, v: Vehicle, mission: MissionReference
    ) -> tuple[float, MissionReference]:
        """The member's mission in its own frame: the formation's, anchored to the
        formation's heading, moved to the member's slot, less where its EKF origin lies."""
        await v.wait_for(
            lambda: vehicle_origin(v) is not None, HOME_TIMEOUT_S,
            f"{name}'s HOME_POSITION (its EKF origin places it in the formation)",
        )  # fmt: skip
        origin = vehicle_origin(v)
        assert origin is not None
        sn, se = frame_shift(self.reference, origin)
        self.shift[name] = (sn, se)
        off = self.members[name].offset
        m = mission.anchored(self.heading).shifted(
            off.north - sn, off.east - se, off.up, off.heading_rad
        )
        self.planned[name] = planned_positions(m) + np.array([sn, se, 0.0])
        self.dt = m.dt
        return self.heading, m

    async def before_reset(self, name: str, seq: int) -> None:
        b = self._barrier(seq)
        self._check_over()
        b.resetting.add(name)
        if b.resetting >= set(self.members):
            b.reset.set()
        await b.reset.wait()
        self._check_over()

    async def before_pass(self, name: str, seq: int) -> str | None:
        b = self._barrier(seq)
        self._check_over()
        if b.abort is None:
            b.arrived.add(name)
            if b.arrived >= set(self.members):
                self._watch = SeparationWatch(self.min_separation_m, self.dt)
                b.released.set()
            await b.released.wait()
            self._check_over()
        return b.abort

    def flying(self, name: str, flight: PassFlight) -> None:
        v = flight.v
        sn, se = self.shift[name]

        def on_event(ev: Event) -> None:
            if not isinstance(ev, LocalPositionReceived) or flight.t0_ms is None:
                return
            s, watch = ev.sample, self._watch
            if watch is None or flight.end is not None:
                return
            k = (s.time_boot_ms - flight.t0_ms) / flight.dt_ms
            why = watch.on_position(name, k, (s.x + sn, s.y + se, s.z), (s.vx, s.vy, s.vz))
            if why is not None:
                self._stop_all("separation", why, None)

        v.add_listener(on_event)
        self._flights[name] = (flight, on_event)

    def ended(self, name: str, seq: int, end: PassEnd, flight: PassFlight | None) -> None:
        b = self._barrier(seq)
        p = self.passes.setdefault(seq, FormationPass(self.seq0 + seq, seq))
        p.ends[name] = end
        if flight is not None:
            f, listener = self._flights.pop(name)
            f.v.remove_listener(listener)
            pos, _, ok = flight.watch.grid()
            pos[~ok] = np.nan
            sn, se = self.shift[name]
            p.flown[name] = pos + np.array([sn, se, 0.0])
        if end.outcome != "completed" and end.kind not in ("formation", "separation"):
            self._stop_all("formation", f"{name}: {end.kind}: {end.reason}", name)
        if b.abort is None and end.outcome != "completed":
            b.abort = end.reason
        b.released.set()  # a member that never arrives cannot be waited for
        if len(p.ends) == len(self.members):
            self._finish(p)
            b.finished.set()

    async def all_ended(self, seq: int) -> None:
        b = self._barrier(seq)
        await b.finished.wait()

    def member_done(self, name: str, reason: str, exit_code: int) -> None:
        """A member's run is over: the formation cannot fly a pass without it (a member
        that flew all its passes, or met its TPI, stops the others with exit 0)."""
        if self.over is None:
            self.over = (f"the formation stopped: {name}: {reason}", exit_code)
        for b in self._barriers.values():
            b.reset.set()
            b.released.set()
            b.finished.set()

    # -- inside --------------------------------------------------------------------------

    def _check_over(self) -> None:
        if self.over is not None:
            raise RunStoppedError(*self.over)

    def _barrier(self, seq: int) -> _Barrier:
        return self._barriers.setdefault(seq, _Barrier())

    def _stop_all(self, kind: EndKind, reason: str, source: str | None) -> None:
        for other, (f, _) in self._flights.items():
            if other != source and f.end is None:
                f.stop(kind, reason)

    def _finish(self, p: FormationPass) -> None:
        flown = p.flown
        if len(flown) == len(self.members):
            # pairs named in the formation file's order, whoever was placed first
            order = list(self.members)
            p.errors = formation_errors(
                {n: self.planned[n] for n in order}, {n: flown[n] for n in order}
            )
        if self._watch is not None:
            p.closest_m = self._watch.closest
        self.on_pass(p)


def planned_positions(m: MissionReference) -> FloatArray:
    """(n, 3) NED where ``m`` plans to be: its path, or its start point held."""
    if m.position is not None:
        return np.array(m.position)
    s = m.start
    return np.tile(np.array([s.north, s.east, -s.altitude]), (m.n, 1))


class MemberSlot:
    """One member's ``FleetMember``: the coordinator, with the member's name."""

    def __init__(self, coordinator: Coordinator, name: str) -> None:
        self.c = coordinator
        self.name = name

    async def place(self, v: Vehicle, mission: MissionReference) -> tuple[float, MissionReference]:
        return await self.c.place(self.name, v, mission)

    async def before_reset(self, seq: int) -> None:
        await self.c.before_reset(self.name, seq)

    async def before_pass(self, seq: int) -> str | None:
        return await self.c.before_pass(self.name, seq)

    def flying(self, flight: PassFlight) -> None:
        self.c.flying(self.name, flight)

    def ended(self, seq: int, end: PassEnd, flight: PassFlight | None) -> None:
        self.c.ended(self.name, seq, end, flight)

    async def all_ended(self, seq: int) -> None:
        await self.c.all_ended(seq)
