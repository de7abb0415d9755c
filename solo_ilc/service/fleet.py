"""What a run that is one vehicle of a formation asks of the formation (``solo_ilc.formation``
implements it): where its mission lies, when its pass may start, and what it flew.

    place(v, mission)     once airborne: the member's heading anchor and its own mission
    before_reset(seq)     about to fly back to its start point: wait until every member is
                          (so no member's identification or learning, in a thread that
                          holds the GIL as often as not, starves another's reset: in
                          lockstep a starved reset judges the settle on a backlog of
                          samples the vehicle flew before it had the start point)
    before_pass(seq)      settled at its start point: wait for the others; a reason not to fly
    flying(flight)        its pass has begun (the formation may end it: ``flight.stop``)
    ended(seq, end, flight)  its pass ended, however: the others' end with it
    all_ended(seq)        before learning from it: every member has ended pass seq (so no
                          member's learning competes with another's flight for the CPU)

``seq`` counts the run's passes flown or attempted (the same for every member, since a
pass one member does not fly, none flies).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol

if TYPE_CHECKING:
    from solo_ilc.link.vehicle import Vehicle
    from solo_ilc.mission import MissionReference
    from solo_ilc.service.pass_loop import PassEnd, PassFlight


class FleetMember(Protocol):
    async def place(
        self, v: Vehicle, mission: MissionReference
    ) -> tuple[float, MissionReference]: ...

    async def before_reset(self, seq: int) -> None: ...

    async def before_pass(self, seq: int) -> str | None: ...

    def flying(self, flight: PassFlight) -> None: ...

    def ended(self, seq: int, end: PassEnd, flight: PassFlight | None) -> None: ...

    async def all_ended(self, seq: int) -> None: ...
