"""One pass, sample by sample: ATTITUDE in, the law, SET_ATTITUDE_TARGET out, then the log.

The hot path is ``PassFlight.on_sample``, called by the link inside its read callback for
every ATTITUDE. For sample k = round((time_boot_ms - t0) / dt) (t0: the pass's first
sample; gaps stay gaps) it checks the vehicle is still ours (mode, armed), computes
u_hat(k) = u_eq(k) + u_ilc_j(k) (eqs. 59-61; the law clamps the lean and the learned term
is saturated in the store), sends it at once through the link's guard (finite, within the
lean limit, not stale: a refused target is never sent and ends the pass), and only then
records the sample (logging costs up to milliseconds when a chunk is flushed).

A stream ends at its last sample (completed) or at the first safety trip (aborted): a
refused or non-finite target, the mode changed by someone else (a pilot taking over, a
second ground station), disarming, a reboot, the aircraft off its planned path or too low
(``path_watch``, on each LOCAL_POSITION_NED), the ATTITUDE stream too thin (at most half
the samples of the last ``THIN_WINDOW_S`` arrived: a slower stream, e.g. another GCS's rate
request, or a link too lossy to learn on), no ATTITUDE for ``link_loss_s`` (the watchdog, on
vehicle time, so it fires while the link is silent) or none answered for that long (the
service stalled and what came meanwhile is stale), an operator's Ctrl-C. A pass sends
its end marker at once; what to command next is the runner's decision (``PassEnd.kind``
says what happened).
"""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal, Protocol

import numpy as np
from numpy.typing import NDArray

from solo_ilc.control.ilsmc import LawSample, NonFiniteInputError
from solo_ilc.link.codec import Frame
from solo_ilc.link.copter_modes import mode_name
from solo_ilc.link.errors import LinkClosedError, LinkTimeoutError, TargetRefusedError
from solo_ilc.link.events import (
    ArmedChanged,
    Event,
    LinkWarning,
    LocalPositionReceived,
    ModeChanged,
    VehicleLost,
    VehicleRebooted,
)
from solo_ilc.link.telemetry import AttitudeSample
from solo_ilc.link.vehicle import Vehicle
from solo_ilc.log import IterationLogWriter
from solo_ilc.mission import MissionReference
from solo_ilc.service.attitude_watch import AttitudeWatch
from solo_ilc.service.path_watch import PathWatch
from solo_ilc.service.thrust import Thrust

FloatArray = NDArray[np.float64]
Vec3 = tuple[float, float, float]
Outcome = Literal["completed", "aborted"]
EndKind = Literal[
    "completed",
    "link_lost",
    "mode_change",
    "disarmed",
    "rebooted",
    "rate",
    "refused",
    "nonfinite",
    "interrupted",
    "strayed",
    "formation",  # another member of the formation ended its pass
    "separation",  # two members closer than formation.min_separation_m
    "error",
]
# The stream is judged on the pass's own grid, not on the link's arrival count (which
# cannot tell 20 % random loss, samples still every dt, from a stream slowed to 75 Hz):
# a pass ends when at most half the samples of the last window arrived. With random loss
# p that happens with probability P(Bin(n, 1 - p) <= n/2) per gap: 2e-6 at 20 %, 2e-3 at
# 30 % (n = 50); a stream slowed to 50 Hz or below trips it within the window.
THIN_WINDOW_S = 0.5
# How far ahead a target may be aimed (0.2 s at 100 Hz): the prediction x1 + ahead dt x2
# is a straight line, and a link later than this is not one to learn over.
MAX_AHEAD = 20


class PassLaw(Protocol):
    """What the pass needs of the control law (``IlsmcLaw`` is one)."""

    def step(self, k: int, x1: Vec3, x2: Vec3, ahead: int = 0) -> LawSample: ...


@dataclass(frozen=True)
class PassEnd:
    outcome: Outcome
    kind: EndKind
    reason: str
    link_time: float  # vehicle seconds when it was detected
    k: int | None  # the last sample answered


@dataclass
class PassData:
    """The pass on its grid k = 0 .. n - 1 (NaN / invalid where no sample was flown)."""

    x1: FloatArray
    x2: FloatArray
    u_hat: FloatArray
    valid: NDArray[np.bool_]
    latency_s: FloatArray  # ATTITUDE arrival to target written, wall seconds
    sent_at: FloatArray  # monotonic wall time each target was written
    # vehicle ms from the sample to its target's arrival (the TIMESYNC answer); NaN: none
    applied_ms: FloatArray

    @classmethod
    def empty(cls, n: int) -> PassData:
        def nan(*shape: int) -> FloatArray:
            return np.full(shape, np.nan)

        return cls(nan(n, 3), nan(n, 3), nan(n, 3), np.zeros(n, np.bool_), nan(n), nan(n), nan(n))

    @property
    def samples(self) -> int:
        return int(self.valid.sum())

    def timing_ms(self, dt: float) -> dict[str, float] | None:
        """Latency p50/p99 (ATTITUDE arrival to target written) and send-period jitter p99
        (|period - dt| between consecutive samples), ms; None before any sample."""
        if not self.samples:
            return None
        lat = self.latency_s[self.valid] * 1000.0
        out = {"p50": float(np.percentile(lat, 50)), "p99": float(np.percentile(lat, 99))}
        both = self.valid[1:] & self.valid[:-1]
        if np.any(both):
            period = np.diff(self.sent_at)[both]
            out["jitter_p99"] = float(np.percentile(np.abs(period - dt), 99) * 1000.0)
        return out


class GuardedStream:
    """Targets streamed sample by sample, and everything that must end the stream at once.

    Subclasses answer samples (``_answer``) and may record the ending (``_ended``); this
    class checks before every answer that the vehicle is still ours, maps errors to
    endings, listens for the link events that end a stream (``on_event``), and runs the
    link-loss watchdog (``fly``).
    """

    markers = False  # a pass: send the ILC_PASS end marker when stopped

    def __init__(self, vehicle: Vehicle, *, mode: int, n: int, dt: float) -> None:
        self.v = vehicle
        self.mode = mode
        self.n = n
        self.dt_ms = dt * 1000.0
        self.max_lag_ms = vehicle.session.config.target_max_lag_s * 1000.0
        self.data = PassData.empty(n)
        self.arrived = np.zeros(n, np.bool_)  # by k, answered or not (late, duplicate)
        self.thin_window = max(2, round(THIN_WINDOW_S / dt))
        self.link_loss_s = math.inf  # set by ``fly``
        self.end: PassEnd | None = None
        self.t0_ms: int | None = None
        self.last_k = -1
        self.last_ms: int | None = None
        self.last_sample_at = math.nan  # link time of the last sample answered
        self.stale = 0
        self.duplicates = 0
        self.gaps = 0
        self.ahead = 0  # samples targets now reach the vehicle late (on_frame)
        self._probed_k = -1

    # -- the hot path ------------------------------------------------------------------

    def on_sample(self, s: AttitudeSample) -> None:
        if self.end is not None:
            return
        try:
            st = self.v.status  # already updated by a heartbeat in this same read, if any
            if st is None or st.custom_mode != self.mode or not st.armed:
                self._stop_for_status()
                return
            k = self._index(s)
            if k is None:
                return
            after_gap = k != self.last_k + 1
            if after_gap and self._untargeted_too_long(k):
                return
            self._answer(k, s)
            if after_gap:
                self._check_thin(k)
        except TargetRefusedError as exc:
            self.stop("refused", f"target refused by the guard, nothing sent: {exc}")
        except NonFiniteInputError as exc:
            self.stop("nonfinite", str(exc))
        except LinkClosedError as exc:
            self.stop("link_lost", str(exc))
        except Exception as exc:  # a bug must end the stream, not leave it half-flown
            self.stop("error", f"{type(exc).__name__}: {exc}")

    def _index(self, s: AttitudeSample) -> int | None:
        """k of this sample, or None: stale, a duplicate, or past the end (which ends it)."""
        tb = s.time_boot_ms
        latest = self.v.latest_attitude
        late = latest is not None and latest.time_boot_ms - tb > self.max_lag_ms
        if self.t0_ms is None:
            if latest is not None and latest.time_boot_ms > tb:
                self.stale += 1  # a newer sample came first: the pass starts no earlier
                return None
            self.t0_ms = tb
        k = round((tb - self.t0_ms) / self.dt_ms)
        if 0 <= k < self.n:
            self.arrived[k] = True  # late or not, it came: the stream is not thin
        if late:
            self.stale += 1  # newer telemetry already arrived: an answer would be late
            return None
        if k <= self.last_k:
            self.duplicates += 1
            return None
        if k >= self.n:
            self._marker_end(tb)
            self._tail_gap(tb)
            self._end(
                "completed",
                "completed",
                f"the vehicle's clock passed the last sample; {self.data.samples} samples flown",
                None,
            )
            return None
        return k

    def _answer(self, k: int, s: AttitudeSample) -> None:
        raise NotImplementedError

    def on_frame(self, frame: Frame) -> None:
        """A frame tap while the stream flies: the vehicle's answers to the TIMESYNC sent
        with each target (``send_attitude_target(probe=True)``) give ``data.applied_ms``."""
        m = frame.message
        if frame.direction != "rx" or m is None or m.get_type() != "TIMESYNC" or not m.tc1:
            return
        if self.t0_ms is None or m.ts1 % 1_000_000:
            return
        tb = m.ts1 // 1_000_000
        k = round((tb - self.t0_ms) / self.dt_ms)
        if 0 <= k < self.n and self.data.valid[k]:
            self.data.applied_ms[k] = m.tc1 / 1e6 - tb
            if k > self._probed_k:  # the newest answer: how late targets reach it now
                self._probed_k = k
                self.ahead = min(MAX_AHEAD, max(0, round((m.tc1 / 1e6 - tb) / self.dt_ms)))

    def _tail_gap(self, time_boot_ms: int) -> None:
        """The pass is over and its last samples never came (a hook, like ``_ended``)."""

    def _untargeted_too_long(self, k: int) -> bool:
        """The vehicle went ``link_loss_s`` without a target although samples came (we were
        stalled, or they all came too late): end as a link loss, as the watchdog would had
        they not come at all."""
        untargeted_ms = (k - self.last_k) * self.dt_ms
        if self.last_k < 0 or untargeted_ms < self.link_loss_s * 1000.0:
            return False
        self.stop(
            "link_lost",
            f"no target for {untargeted_ms / 1000.0:.3f} s of vehicle time (samples "
            f"{self.last_k + 1}..{k - 1} not answered in time; limit {self.link_loss_s:g} s)",
        )
        return True

    def _check_thin(self, k: int) -> None:
        """After a gap (only then can the window thin): end if the stream is too thin."""
        w = self.thin_window
        if self.end is not None or k + 1 < w:
            return
        got = int(np.count_nonzero(self.arrived[k + 1 - w : k + 1]))
        if 2 * got <= w:
            self.stop(
                "rate",
                f"ATTITUDE too thin: {got} of the last {w} samples "
                f"({w * self.dt_ms / 1000.0:g} s) arrived; a slower stream (another "
                "ground station's rate request?) or a link too lossy to learn on",
            )

    def _record(self, k: int, s: AttitudeSample, u: Vec3, sent: float) -> None:
        d = self.data
        d.latency_s[k] = sent - s.wall_time
        d.sent_at[k] = sent
        d.x1[k], d.x2[k], d.u_hat[k], d.valid[k] = s.angles, s.rates, u, True
        if k != self.last_k + 1:
            self.gaps += 1
        self.last_k, self.last_ms = k, s.time_boot_ms
        self.last_sample_at = self.v.link_time()

    # -- endings -----------------------------------------------------------------------

    def _stop_for_status(self) -> None:
        st = self.v.status
        if st is None:
            self.stop("link_lost", "no heartbeat state")
        elif not st.armed:
            self.stop("disarmed", "the vehicle disarmed")
        else:
            self.stop(
                "mode_change",
                f"the mode changed to {st.mode} (not {mode_name(self.mode)}): someone else "
                "has the vehicle",
            )

    def stop(self, kind: EndKind, reason: str) -> None:
        """End now (aborted): no target after this; a pass sends its end marker at once."""
        if self.end is not None:
            return
        self._end("aborted", kind, reason, None)
        if self.markers and self.t0_ms is not None:
            latest = self.v.latest_attitude
            self._marker_end(latest.time_boot_ms if latest is not None else self.last_ms or 0)

    def _marker_end(self, tb: int) -> None:
        if not self.markers:
            return
        # the link may be gone: the vehicle's own GUID_TIMEOUT takes over then
        with contextlib.suppress(Exception):
            self.v.send_pass_marker(tb, -1)

    def _end(self, outcome: Outcome, kind: EndKind, reason: str, k: int | None) -> None:
        last = self.last_k if k is None else k
        self.end = PassEnd(outcome, kind, reason, self.v.link_time(), last)
        self._ended(self.end)

    def _ended(self, end: PassEnd) -> None:
        pass

    def on_event(self, ev: Event) -> None:
        """Link events that end a stream (a listener on the vehicle while it flies)."""
        if self.end is not None:
            return
        if isinstance(ev, ModeChanged) and ev.custom_mode != self.mode:
            self._stop_for_status()
        elif isinstance(ev, ArmedChanged) and not ev.armed:
            self.stop("disarmed", "the vehicle disarmed")
        elif isinstance(ev, VehicleLost):
            self.stop("link_lost", f"no heartbeat for {ev.silent_s:.2f} s")
        elif isinstance(ev, VehicleRebooted):
            self.stop("rebooted", f"the vehicle rebooted (time_boot_ms {ev.time_boot_ms})")
        elif isinstance(ev, LinkWarning) and ev.kind == "link_down":
            self.stop("link_lost", ev.text)

    def interrupt(self) -> None:
        self.stop("interrupted", "interrupted by the operator (Ctrl-C)")

    # -- the watchdog ------------------------------------------------------------------

    async def fly(self, link_loss_s: float) -> PassEnd:
        """Until the stream ends; ends it when no ATTITUDE came for ``link_loss_s``."""
        v = self.v
        self.link_loss_s = link_loss_s
        started = v.link_time()
        while self.end is None:
            last = started if math.isnan(self.last_sample_at) else self.last_sample_at
            left = last + link_loss_s - v.link_time()
            if left > 0:
                try:
                    await v.wait_for(lambda: self.end is not None, left, "the pass")
                except LinkTimeoutError:
                    pass
                except LinkClosedError as exc:
                    self.stop("link_lost", str(exc))
                continue
            self.stop(
                "link_lost",
                f"no ATTITUDE for {v.link_time() - last:.3f} s of vehicle time "
                f"(limit {link_loss_s:g} s)",
            )
        return self.end


SampleHook = Callable[[int, AttitudeSample], None]


class PassFlight(GuardedStream):
    """Fly pass ``iteration``: install ``on_sample`` as the attitude callback and
    ``on_event`` as a listener, then ``await fly(link_loss_s)``."""

    markers = True

    def __init__(
        self,
        vehicle: Vehicle,
        law: PassLaw,
        mission: MissionReference,
        iteration: int,
        thrust: Thrust,
        writer: IterationLogWriter,
        *,
        mode: int,
        progress: Callable[[int, int, float], None] | None = None,
        hook: SampleHook | None = None,
        max_path_error_m: float = math.inf,
        min_altitude_m: float = 0.0,
        attitude_watch: AttitudeWatch | None = None,
        predict: bool = False,
    ) -> None:
        super().__init__(vehicle, mode=mode, n=mission.n, dt=mission.dt)
        self.predict = predict  # aim targets ``ahead`` (GuardedStream.on_frame)
        self.law = law
        self.iteration = iteration
        self.thrust = thrust
        self.writer = writer
        self.progress = progress
        self.hook = hook
        self.watch = PathWatch(
            mission.position, mission.dt, writer, max_error_m=max_path_error_m,
            min_altitude_m=min_altitude_m, stop=lambda why: self.stop("strayed", why),
        )  # fmt: skip
        self.attitude_watch = attitude_watch

    def on_event(self, ev: Event) -> None:
        if isinstance(ev, LocalPositionReceived):
            if self.end is None and self.t0_ms is not None:
                self.watch.on_position(ev.sample, self.t0_ms)
            return
        super().on_event(ev)

    def _answer(self, k: int, s: AttitudeSample) -> None:
        v = self.v
        tb = s.time_boot_ms
        x1, x2 = s.angles, s.rates
        ahead = self.ahead if self.predict else 0
        out = self.law.step(k, x1, x2, ahead)
        if self.attitude_watch is not None:
            why = self.attitude_watch.check(k, out.e1)
            if why is not None:
                self.stop("strayed", why)  # no target for this sample, nor after it
                return
        u = out.u_hat
        thrust = self.thrust(k, x1)
        if self.last_k < 0:
            v.send_pass_marker(tb, self.iteration)
        v.send_attitude_target(tb, u[0], u[1], u[2], thrust, probe=True)
        sent = time.monotonic()
        if k == self.n - 1:
            v.send_pass_marker(tb, -1)
        # -- from here on nothing delays the target: record ------------------------------
        now = tb / 1000.0
        if k != self.last_k + 1:
            self._gap(k, tb)
        self._record(k, s, u, sent)
        self.writer.sample(out, x1, x2, time_boot_ms=tb, thrust=thrust, now=now, ahead=ahead)
        if self.hook is not None:
            self.hook(k, s)
        if self.progress is not None and k % 10 == 0:
            self.progress(k, self.n, math.degrees(max(abs(e) for e in out.e1)))
        if k == self.n - 1:
            self._end("completed", "completed", f"all {self.n} samples flown", k)

    def _gap(self, k: int, time_boot_ms: int) -> None:
        """Samples last_k + 1 .. k - 1 never came (k: the sample that came next, or n)."""
        first = self.last_k + 1
        self.writer.event(
            "gap", f"samples {first}..{k - 1} missing", time_boot_ms / 1000.0,
            time_boot_ms=time_boot_ms, k=k, first=first, count=k - first,
        )  # fmt: skip

    def _tail_gap(self, time_boot_ms: int) -> None:
        if 0 <= self.last_k < self.n - 1:
            self._gap(self.n, time_boot_ms)

    def _ended(self, end: PassEnd) -> None:
        latest = self.v.latest_attitude
        self.writer.event(
            "pass_stop" if end.outcome == "completed" else "abort",
            end.reason,
            max(0.0, end.link_time),
            time_boot_ms=None if latest is None else latest.time_boot_ms,
            k=end.k,
            end=end.kind,
            outcome=end.outcome,
            stale=self.stale,  # samples that came after a newer one: not answered
            duplicates=self.duplicates,
        )
