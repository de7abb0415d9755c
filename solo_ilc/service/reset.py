"""Back to the pass's start state between passes, settled: ILC needs the same initial
condition every pass (DESIGN.md: GUIDED_NOGPS holds no position, the vehicle drifts).

In GUIDED the start point goes out as a position target with every ATTITUDE sample (a
harmless repeat for ArduCopter; for a lockstep simulator it is also the answer that lets
time advance at full speed). The vehicle counts as settled once it is within the
tolerance of the point, slow, level, still and on heading, continuously for
``fly.settle_s`` of vehicle time. Anything that ends a pass (a mode change by someone
else, disarming, losing the link, Ctrl-C) ends the reset too, as ``ResetAbortedError``.

Only samples the vehicle took after our first target was sent count (vehicle time, as
the link's clock knows it then): a service that was held up (in a formation, by another
member's work) reads a backlog of samples flown before the vehicle had the start point,
and a vehicle parked within the tolerance but short of the point looks settled in them.
In the shipped formation that started a pass from where the last one ended, 0.1 m off
the start and drifting to it at 0.06 m/s (path RMS 0.38 m where the passes around it
had 0.20 m). Once settled the start point stays the target until the pass takes over.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from solo_ilc.control.angles import wrap_pi
from solo_ilc.link.copter_modes import GUIDED
from solo_ilc.link.errors import LinkTimeoutError, TargetRefusedError
from solo_ilc.link.events import ArmedChanged, Event, LinkWarning, ModeChanged, VehicleLost
from solo_ilc.link.telemetry import AttitudeSample
from solo_ilc.link.vehicle import Vehicle
from solo_ilc.service.aftermath import hold_at
from solo_ilc.service.pass_loop import EndKind
from solo_ilc.service.settings import FlyConfig


@dataclass(frozen=True)
class StartPoint:
    """Metres north, east, down from the EKF origin, and the heading (rad)."""

    north: float
    east: float
    down: float
    yaw: float


@dataclass(frozen=True)
class ResetReport:
    took_s: float  # vehicle seconds
    distance_m: float  # from the start point when settled
    lean_deg: float
    yaw_error_deg: float


class ResetAbortedError(Exception):
    def __init__(self, kind: EndKind, reason: str) -> None:
        self.kind = kind
        self.reason = reason
        super().__init__(reason)


def settled(
    c: FlyConfig,
    p: StartPoint,
    ned: tuple[float, float, float],
    vel: tuple[float, float, float],
    angles: tuple[float, float, float],
    rates: tuple[float, float, float],
) -> tuple[bool, tuple[float, float, float]]:
    """Whether the vehicle is settled at ``p`` now, and (distance m, lean deg, yaw error
    deg) as last seen (``fly.reset_tolerance_m``, ``settle_*``)."""
    dist = math.dist(ned, (p.north, p.east, p.down))
    speed = math.sqrt(vel[0] ** 2 + vel[1] ** 2 + vel[2] ** 2)
    lean = math.degrees(max(abs(angles[0]), abs(angles[1])))
    yaw_err = math.degrees(abs(wrap_pi(angles[2] - p.yaw)))
    rate = math.degrees(max(abs(r) for r in rates))
    ok = (
        dist <= c.reset_tolerance_m
        and speed <= c.settle_speed
        and lean <= c.settle_lean_deg
        and rate <= c.settle_rate_dps
        and yaw_err <= c.settle_yaw_deg
    )
    return ok, (dist, lean, yaw_err)


class Reset:
    def __init__(self, vehicle: Vehicle, start: StartPoint, cfg: FlyConfig) -> None:
        self.v = vehicle
        self.start = start
        self.cfg = cfg
        self.settled_since: float | None = None
        self.aborted: ResetAbortedError | None = None
        self._last: tuple[float, float, float] = (math.inf, math.inf, math.inf)
        self._settle_time = -math.inf
        self._targeted_from: int | None = None  # time_boot_ms: our first target sent

    def on_sample(self, s: AttitudeSample) -> None:
        if self.aborted is not None:
            return
        p = self.start
        try:
            self.v.goto_local(p.north, p.east, p.down, p.yaw)
        except TargetRefusedError as exc:
            self.aborted = ResetAbortedError("refused", f"position target refused: {exc}")
            return
        if self._targeted_from is None:
            self._targeted_from = max(s.time_boot_ms, self.v.boot_ms())
        t = s.time_boot_ms / 1000.0
        if s.time_boot_ms >= self._targeted_from and self._settled_now(s):
            if self.settled_since is None:
                self.settled_since = t
        else:
            self.settled_since = None
        self._settle_time = t

    def _settled_now(self, s: AttitudeSample) -> bool:
        here = self.v.latest_local
        if here is None:
            return False
        ok, self._last = settled(
            self.cfg, self.start, (here.x, here.y, here.z), (here.vx, here.vy, here.vz),
            s.angles, s.rates,
        )  # fmt: skip
        return ok

    def _done(self) -> bool:
        if self.aborted is not None:
            return True
        since = self.settled_since
        return since is not None and self._settle_time - since >= self.cfg.settle_s

    def on_event(self, ev: Event) -> None:
        if self.aborted is not None:
            return
        if isinstance(ev, ModeChanged) and ev.custom_mode != GUIDED:
            self.aborted = ResetAbortedError(
                "mode_change", f"the mode changed to {ev.mode} during the reset"
            )
        elif isinstance(ev, ArmedChanged) and not ev.armed:
            self.aborted = ResetAbortedError("disarmed", "the vehicle disarmed during the reset")
        elif isinstance(ev, VehicleLost) or (
            isinstance(ev, LinkWarning) and ev.kind == "link_down"
        ):
            self.aborted = ResetAbortedError("link_lost", "the link was lost during the reset")

    def interrupt(self) -> None:
        if self.aborted is None:
            self.aborted = ResetAbortedError("interrupted", "interrupted by the operator (Ctrl-C)")

    async def run(self) -> ResetReport:
        """Until settled; raises ResetAbortedError, or LinkTimeoutError after the reset timeout."""
        v = self.v
        t0 = v.link_time()
        p = self.start
        try:
            await v.wait_for(
                self._done,
                self.cfg.reset_timeout_s,
                f"settle at the start ({p.north:.1f}, {p.east:.1f}, {-p.down:.1f} m up, "
                f"heading {math.degrees(p.yaw):.1f} deg)",
            )
        except LinkTimeoutError as exc:
            d, lean, yaw = self._last
            raise LinkTimeoutError(
                f"{exc}; last seen {d:.2f} m from it, lean {lean:.1f} deg, heading off by "
                f"{yaw:.1f} deg"
            ) from None
        if self.aborted is not None:
            raise self.aborted
        hold_at(v, (p.north, p.east, p.down, p.yaw))
        d, lean, yaw = self._last
        return ResetReport(v.link_time() - t0, d, lean, yaw)
