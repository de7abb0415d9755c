"""The coordinator's barriers, on asyncio alone: a member's reset waits for every member
to be done with what came before it, and a member that stops lets the others go."""

from __future__ import annotations

import asyncio

import pytest

from solo_ilc.formation.coordinator import Coordinator
from solo_ilc.formation.spec import Member
from solo_ilc.service.aftermath import RunStoppedError


def _coordinator() -> Coordinator:
    members = (Member("A", 1), Member("B", 2))
    return Coordinator(members, (0.0, 0.0), 0.0, 3.0, on_pass=lambda p: None)


def test_no_reset_starts_before_every_member_is_at_its_own() -> None:
    async def main() -> list[str]:
        c = _coordinator()
        order: list[str] = []

        async def member(name: str, busy_s: float) -> None:
            await asyncio.sleep(busy_s)  # its learning from the pass before
            order.append(f"{name} ready")
            await c.slot(name).before_reset(1)
            order.append(f"{name} resets")

        await asyncio.wait_for(asyncio.gather(member("A", 0.0), member("B", 0.05)), 5)
        return order

    order = asyncio.run(main())
    assert order[:2] == ["A ready", "B ready"]
    assert set(order[2:]) == {"A resets", "B resets"}


def test_a_member_that_stops_releases_the_others_reset() -> None:
    async def main() -> None:
        c = _coordinator()
        waiting = asyncio.create_task(c.slot("A").before_reset(0))
        await asyncio.sleep(0.01)
        assert not waiting.done()
        c.member_done("B", "its learning was refused", 3)
        await asyncio.wait_for(waiting, 5)

    with pytest.raises(RunStoppedError, match="B: its learning was refused"):
        asyncio.run(main())
