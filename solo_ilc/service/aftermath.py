"""What the service does with the vehicle once a stream of targets (a pass, the
identification) has ended, and at the end of the run.

- Completed: hold position where it ended (GUIDED; from GUIDED_NOGPS back to GUIDED).
- The link lost: wait, up to ``safety.link_recovery_s``, for the vehicle to be heard again
  (meanwhile it flies its own GUID_TIMEOUT fallback), then command ``safety.safe_mode``;
  the run may go on.
- The mode changed by someone else: a mode in ``safety.hands_off_modes`` is theirs and is
  left alone; any other (e.g. another GUIDED variant, still without our targets) gets
  ``safety.safe_mode``.
- Disarmed or rebooted: nothing to command.
- Anything else we ended ourselves (a refused target, Ctrl-C, a bug): ``safety.safe_mode``.

The safe mode is only ever commanded to an armed vehicle still in a mode of ours.
"""

from __future__ import annotations

import asyncio
import contextlib
import time
from collections.abc import Callable

from solo_ilc.link.copter_modes import GUIDED
from solo_ilc.link.errors import LinkError
from solo_ilc.link.telemetry import AttitudeSample
from solo_ilc.link.vehicle import Vehicle
from solo_ilc.service.pass_loop import PassEnd
from solo_ilc.service.settings import SafetyConfig

Note = Callable[[str], None]


class RunStoppedError(Exception):
    """The run cannot go on; ``exit_code`` is the command's."""

    def __init__(self, reason: str, exit_code: int = 1) -> None:
        self.reason = reason
        self.exit_code = exit_code
        super().__init__(reason)


def hold_here(v: Vehicle) -> None:
    """Stream a position hold where the vehicle is (GUIDED only: brake, then hover)."""
    here, att = v.latest_local, v.latest_attitude
    if here is None or att is None:
        return
    hold_at(v, (here.x, here.y, here.z, att.yaw))


def hold_at(v: Vehicle, point: tuple[float, float, float, float]) -> None:
    """Stream a position hold at ``point`` (north, east, down m, yaw rad) with every
    ATTITUDE sample (GUIDED only)."""
    st = v.status
    if st is None or st.custom_mode != GUIDED or not st.armed:
        return

    def hold(s: AttitudeSample) -> None:
        with contextlib.suppress(LinkError, ValueError):
            v.goto_local(*point)

    v.set_attitude_callback(hold)


class Aftermath:
    def __init__(self, v: Vehicle, safety: SafetyConfig, pass_mode: int, warn: Note) -> None:
        self.v = v
        self.safety = safety
        self.pass_mode = pass_mode
        self.warn = warn

    async def after(self, end: PassEnd, note: Note) -> RunStoppedError | None:
        """Make the vehicle safe after ``end``; a RunStoppedError when the run cannot go on."""
        v, safety = self.v, self.safety
        if end.outcome == "completed":
            if v.status is not None and v.status.custom_mode != GUIDED:
                await self.command_mode("GUIDED", note)
                hold_here(v)
            return None
        if end.kind == "link_lost":
            since = time.monotonic()

            def back() -> bool:
                att = v.latest_attitude
                return v.connected and not v.lost and att is not None and att.wall_time > since

            try:
                await v.wait_for(back, safety.link_recovery_s, "the link back")
            except LinkError:
                return RunStoppedError(
                    f"link lost and not back within {safety.link_recovery_s:g} s"
                )
            await self.safe_mode(note)
            return None
        if end.kind == "mode_change":
            st = v.status
            if st is not None and st.armed and st.mode not in safety.hands_off_modes:
                await self.command_mode(safety.safe_mode, note)
            else:
                note(f"left in {st.mode if st else 'its mode'}: someone else has the vehicle")
            return None
        if end.kind in ("rate", "disarmed", "rebooted"):
            return None
        await self.safe_mode(note)
        return None

    async def safe_mode(self, note: Note) -> None:
        st = self.v.status
        if st is not None and st.armed and st.custom_mode in (GUIDED, self.pass_mode):
            await self.command_mode(self.safety.safe_mode, note)

    async def command_mode(self, mode: str, note: Note) -> None:
        try:
            got = await self.v.set_mode(mode)
            note(f"commanded {got}")
        except LinkError as exc:
            self.warn(f"could not command {mode}: {exc}")

    async def hand_over(self, note: Note) -> None:
        """End of the run: the configured safe mode, so a pilot can take it from there."""
        if self.v.session.identity is None:
            return
        # held (in GUIDED) until the safe mode is shown: over a lossy link commanding it
        # can take retries, longer than GUID_TIMEOUT, and a vehicle still in attitude
        # control would go that long without a target
        self.v.set_attitude_callback(None)
        hold_here(self.v)
        try:
            with contextlib.suppress(LinkError, asyncio.CancelledError):
                await self.safe_mode(note)
        finally:
            self.v.set_attitude_callback(None)
