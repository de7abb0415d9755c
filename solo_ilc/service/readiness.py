"""Waiting for a vehicle that is not ready yet, the way a pilot does (issue 11).

A real ArduCopter will not arm for tens of seconds after boot. A pilot watches its pre-arm
state (SYS_STATUS's pre-arm bit, the EKF, the GPS fix, home: ``link.readiness``) and the
reasons it gives, arms once it says it can, asks again while a refusal is one of the
start-up's, and stops at once on one that needs a person (the throttle, the safety
switch, a calibration). ``ReadyWait`` does that for the mode change into GUIDED, the arm
and the take-off, all three within one ``preflight.ready_timeout_s`` of vehicle time from
when it starts. Where the vehicle reports the pre-arm bit and can be asked why
(MAV_CMD_RUN_PREARM_CHECKS, ArduCopter 4.x), nothing is armed while the bit says no;
otherwise each refused arm says why. The bit can be stale: the checks depend on the mode,
and the last SYS_STATUS before the change into GUIDED reported the boot mode's, which want
no position. The arm it lets through is refused with "Arm: ..." texts (ArduCopter's prefix
when arming), judged like the "PreArm: ..." ones, and then the bit is waited on again.
"vehicle ready" is said on whichever comes first, the bit turning healthy or an arm
accepted (the vehicle proving it).

On a terminal the state is a live line; every change of it, and every other STATUSTEXT
the vehicle sends meanwhile (the EKF's "tilt alignment complete" ...), is printed.
"""

from __future__ import annotations

from collections.abc import Awaitable, Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from solo_ilc.link.commands import UNSUPPORTED
from solo_ilc.link.errors import CommandRefusedError, LinkTimeoutError
from solo_ilc.link.events import Event, StatusTextReceived
from solo_ilc.link.readiness import Readiness, clears_by_itself, is_prearm_text
from solo_ilc.link.vehicle import Vehicle
from solo_ilc.service.preflight import PreflightError
from solo_ilc.service.run_report import Console
from solo_ilc.service.settings import PreflightConfig

RUN_PREARM_CHECKS = int(mavlink2.MAV_CMD_RUN_PREARM_CHECKS)
_WARNING = int(mavlink2.MAV_SEVERITY_WARNING)  # refusals are WARNING (modes) or CRITICAL


class ReadyWait:
    def __init__(self, v: Vehicle, cfg: PreflightConfig, console: Console) -> None:
        self.v = v
        self.cfg = cfg
        self.console = console
        self.started = v.link_time()
        self.deadline = self.started + cfg.ready_timeout_s
        self.reasons: tuple[str, ...] = ()  # the last the vehicle gave
        self._probe = RUN_PREARM_CHECKS not in v.capabilities.unsupported_commands
        self._shown: tuple[str, tuple[str, ...]] | None = None
        self._live = False
        self._ready_said = False

    @property
    def state(self) -> Readiness:
        return self.v.session.readiness.state

    async def set_mode(self, mode: str) -> None:
        await self._retry(f"mode change to {mode}", lambda: self.v.set_mode(mode))

    async def arm(self) -> None:
        while True:
            while self._probe and self.state.prearm_ok is False:
                await self._prearm_round()
            if await self._attempt("arm", self.v.arm):
                break
        if self._shown is not None:  # it was waited for: say the wait is over
            self._ready(f"armed ({self.state.summary()})")

    async def takeoff(self, altitude_m: float) -> None:
        await self._retry(
            f"takeoff to {altitude_m:g} m", lambda: self.v.takeoff(altitude_m, wait=False)
        )

    # -- the rounds --------------------------------------------------------------------

    async def _prearm_round(self) -> None:
        """Ask why not (the answer comes as "PreArm: ..." texts), wait for the bit."""
        t0 = self.v.link_time()
        try:
            await self.v.command(RUN_PREARM_CHECKS, [], "pre-arm checks")
        except CommandRefusedError as exc:
            self._probe = False  # an arm refusal will say why instead
            if exc.result != UNSUPPORTED:
                self._say(f"pre-arm checks not run ({exc}): arming to hear why")
            return
        await self._until(lambda: self.state.prearm_ok is not False)
        if self.state.prearm_ok:  # what it said at t0 no longer holds
            self._ready(self.state.summary())
            return
        self._judge("arm", tuple(t for t in self._texts_since(t0) if is_prearm_text(t)))

    async def _retry(self, what: str, attempt: Callable[[], Awaitable[object]]) -> None:
        """``attempt`` until it succeeds, again after each refusal that clears by itself."""
        while not await self._attempt(what, attempt):
            pass

    async def _attempt(self, what: str, attempt: Callable[[], Awaitable[object]]) -> bool:
        """One try; after a refusal that clears by itself, ``retry_s`` and False."""
        t0 = self.v.link_time()
        try:
            await attempt()
        except CommandRefusedError as exc:
            texts = self._texts_since(t0)
            if not texts:
                raise PreflightError(f"{exc}, saying nothing that will clear by itself") from exc
            self._judge(what, texts)
            await self._until(lambda: False)
            return False
        self._end_live()
        return True

    def _judge(self, what: str, texts: tuple[str, ...]) -> None:
        """Stop at a reason that needs a person, or at the deadline; else show and go on."""
        blocking = [t for t in texts if not clears_by_itself(t)]
        if blocking:
            self._end_live()
            raise PreflightError(
                f"{what} refused: the vehicle says {'; '.join(blocking)}: this will not clear "
                "by itself (a pilot must see to it)"
            )
        if texts:
            self.reasons = texts
        self._show()
        if self.v.link_time() >= self.deadline:
            self._end_live()
            said = "; ".join(self.reasons) or "nothing"
            raise PreflightError(
                f"{what}: the vehicle was not ready within {self.cfg.ready_timeout_s:g} s "
                f"(preflight.ready_timeout_s): {self.state.summary()}; it last said: {said}"
            )

    async def _until(self, done: Callable[[], bool]) -> None:
        """Up to ``retry_s`` (and no later than the deadline), printing what it says."""
        left = max(0.0, min(self.cfg.retry_s, self.deadline - self.v.link_time()))
        self.v.add_listener(self._on_event)
        try:
            await self.v.wait_for(done, left, "the vehicle's pre-arm checks")
        except LinkTimeoutError:
            pass
        finally:
            self.v.remove_listener(self._on_event)

    def _texts_since(self, t0: float) -> tuple[str, ...]:
        """The refusals it sent since ``t0`` (not its INFO chatter)."""
        lines = self.v.session.statustext.recent()
        return tuple(
            dict.fromkeys(x.text for x in lines if x.link_time >= t0 and x.severity <= _WARNING)
        )

    # -- what the pilot sees -----------------------------------------------------------------

    def _on_event(self, ev: Event) -> None:
        if isinstance(ev, StatusTextReceived) and ev.severity > _WARNING:
            self._say(f"vehicle: {ev.text}")

    def _show(self) -> None:
        summary = self.state.summary()
        elapsed = self._elapsed()
        line = f"waiting for the vehicle: {summary}; {'; '.join(self.reasons) or 'no reason given'}"
        if (summary, self.reasons) != self._shown:
            self._shown = (summary, self.reasons)
            self._say(f"{line} ({elapsed:.0f} s)")
        if self.console.progress:
            self.console.stream.write(
                f"\r\x1b[2K{elapsed:4.0f}/{self.cfg.ready_timeout_s:g} s {line}"[:200]
            )
            self.console.stream.flush()
            self._live = True

    def _ready(self, how: str) -> None:
        if not self._ready_said:
            self._ready_said = True
            self.reasons = ()
            self._say(f"vehicle ready: {how} ({self._elapsed():.0f} s)")

    def _elapsed(self) -> float:
        return self.v.link_time() - self.started

    def _say(self, text: str) -> None:
        self._end_live()
        self.console.say(text)

    def _end_live(self) -> None:
        if self._live:
            self.console.stream.write("\r\x1b[2K")
            self.console.stream.flush()
            self._live = False
