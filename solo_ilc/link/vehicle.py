"""The asyncio face of the link, for the pass runner: one object per connected vehicle.

It owns the transport and the wall clock and feeds both into a ``LinkSession``; every
wait below is in vehicle seconds (link time), so it scales with the simulator's speed.

The hot path: ``set_attitude_callback(fn)`` makes the transport's read callback call
``fn(sample)`` synchronously as soon as an ATTITUDE is decoded, before anything else is
done with that datagram (taps, listeners, waiters); ``fn`` may call
``send_attitude_target``, which encodes and writes at once. For everything else there are
awaitables (``next_attitude``, ``set_mode``, ...), listeners (``add_listener``) and the
raw-frame tap (``add_frame_tap``), which sees every frame received and sent exactly as it
crossed the wire, in order, after the hot path has run.

All of these run inside the transport's read callback, where an exception would close the
link ("protocol.data_received() call failed"): whatever a callback, listener or tap
raises is counted (``callback_errors``, ``listener_errors``, ``tap_errors``) and reported
as a ``LinkWarning`` to the listeners, and the others still run.
"""

from __future__ import annotations

import asyncio
import math
import time
from collections import deque
from collections.abc import AsyncIterator, Callable, Iterable
from typing import Any

from solo_ilc.link.capabilities import Capabilities
from solo_ilc.link.codec import Frame, LinkCounters
from solo_ilc.link.config import LinkConfig
from solo_ilc.link.endpoints import Endpoint, parse_endpoint
from solo_ilc.link.errors import (
    LinkClosedError,
    LinkError,
    LinkTimeoutError,
    VehicleIncompatibleError,
)
from solo_ilc.link.events import (
    AttitudeReceived,
    Event,
    GlobalPositionReceived,
    IncompatibleHeartbeat,
    LinkWarning,
    LocalPositionReceived,
    OperationFinished,
    TimerFired,
)
from solo_ilc.link.params import ATTITUDE_LOOP_PARAMS, LOOP_MODEL_PARAMS, SIM_PARAMS
from solo_ilc.link.session import LinkSession
from solo_ilc.link.signing import SigningSetup, load_key_file
from solo_ilc.link.streams import RateReport, RateRequest, message_id
from solo_ilc.link.targets import TargetLimits
from solo_ilc.link.telemetry import AttitudeSample, GlobalPositionSample, LocalPositionSample
from solo_ilc.link.transports import Address, StreamTransport, Transport, open_transport
from solo_ilc.link.vehicle_status import VehicleIdentity, VehicleStatus

AttitudeCallback = Callable[[AttitudeSample], None]
Listener = Callable[[Event], None]
FrameTap = Callable[[Frame], None]

SAMPLE_QUEUE = 4096  # ATTITUDE samples kept for next_attitude (oldest dropped beyond)
_MAX_IDLE_S = 0.5  # wall seconds between ticks at most, whatever the deadlines say


def signing_setup(config: LinkConfig, key: bytes | None = None) -> SigningSetup | None:
    """From an explicit key or ``config.signing_key_file``; None when signing is off."""
    if key is None and config.signing_key_file is not None:
        key = load_key_file(config.signing_key_file)
    if key is None:
        return None
    allowed = frozenset(message_id(name) for name in config.accept_unsigned)
    return SigningSetup(key, config.signing_link_id, allowed)


class Vehicle:
    """Use ``await Vehicle.connect("tcp:127.0.0.1:5760")``, then the methods below."""

    def __init__(self, endpoint: Endpoint, session: LinkSession) -> None:
        self.endpoint = endpoint
        self.session = session
        self.transport: Transport | None = None
        self.connected = False
        self.samples_dropped = 0
        self.callback_errors = 0
        self.listener_errors = 0
        self.tap_errors = 0
        self.latest_local: LocalPositionSample | None = None
        self.latest_global: GlobalPositionSample | None = None
        self._loop = asyncio.get_running_loop()
        self._on_attitude: AttitudeCallback | None = None
        self._samples: deque[AttitudeSample] = deque(maxlen=SAMPLE_QUEUE)
        self._sample_waiters: list[asyncio.Future[None]] = []
        self._listeners: list[Listener] = []
        self._taps: list[FrameTap] = []
        self._ops: dict[int, asyncio.Future[Any]] = {}
        self._timers: dict[int, asyncio.Future[None]] = {}
        self._conditions: list[tuple[Callable[[], bool], asyncio.Future[None]]] = []
        self._incompatible: IncompatibleHeartbeat | None = None
        self._tick_handle: asyncio.TimerHandle | None = None
        self._tick_at = math.inf
        self._closed = False
        self._reporting = False  # inside the warning about a failed listener

    # -- connecting --------------------------------------------------------------------

    @classmethod
    async def connect(
        cls,
        connection: str | Endpoint,
        config: LinkConfig | None = None,
        *,
        signing_key: bytes | None = None,
        heartbeat_timeout_s: float | None = 10.0,
        open_timeout_s: float = 10.0,
    ) -> Vehicle:
        """Open the link and (unless ``heartbeat_timeout_s`` is None) wait for the vehicle."""
        cfg = config if config is not None else LinkConfig()
        endpoint = connection if isinstance(connection, Endpoint) else parse_endpoint(connection)
        now = time.monotonic()
        session = LinkSession(
            cfg, now=now, unix_now=time.time(), signing=signing_setup(cfg, signing_key)
        )
        vehicle = cls(endpoint, session)
        vehicle.transport = await open_transport(endpoint, vehicle, open_timeout_s)
        vehicle._pump(session.tick(time.monotonic()))
        if heartbeat_timeout_s is not None:
            try:
                await vehicle.wait_heartbeat(heartbeat_timeout_s)
            except BaseException:
                await vehicle.close()
                raise
        return vehicle

    async def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self._deliver_taps()  # frames sent since the last batch still reach the log
        if self._tick_handle is not None:
            self._tick_handle.cancel()
        if self.transport is not None:
            self.transport.close()
        error = LinkClosedError(f"{self.endpoint}: link closed")
        for fut in [*self._ops.values(), *self._timers.values(), *self._sample_waiters]:
            if not fut.done():
                fut.set_exception(error)
        for _, fut in self._conditions:
            if not fut.done():
                fut.set_exception(error)
        await asyncio.sleep(0)

    async def __aenter__(self) -> Vehicle:
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.close()

    # -- LinkSink: called by the transport -------------------------------------------

    def link_data(self, data: bytes, now: float, datagram: bool, source: Address) -> None:
        s = self.session
        before = s.vehicle_frames
        events = s.receive(data, now, datagram=datagram)
        if datagram and s.vehicle_frames != before and self.transport is not None:
            self.transport.prefer_peer(source)
        self._pump(events)

    def link_up(self, description: str) -> None:
        self.connected = True
        self.session.reset_input()
        self._emit(LinkWarning("link_up", f"connected: {description}"))

    def link_down(self, reason: str) -> None:
        self.connected = False
        self._emit(LinkWarning("link_down", reason))

    # -- the loop: events out of the session, frames onto the wire --------------------

    def _pump(self, events: list[Event]) -> None:
        # Hot path first: the callback answers the sample before anything else runs.
        for ev in events:
            if type(ev) is AttitudeReceived:
                self._attitude(ev.sample)
        self._flush()
        for ev in events:
            self._dispatch(ev)
        self._flush()
        self._deliver_taps()
        if self._conditions:
            self._check_conditions()
        self._schedule_tick()

    def _deliver_taps(self) -> None:
        if self._taps:
            for frame in self.session.take_frames():
                for tap in tuple(self._taps):
                    try:
                        tap(frame)
                    except Exception as exc:
                        self.tap_errors += 1
                        self._emit(LinkWarning("tap_error", f"frame tap {tap!r} raised {exc!r}"))

    def _attitude(self, sample: AttitudeSample) -> None:
        cb = self._on_attitude
        if cb is not None:
            try:
                cb(sample)
            except Exception as exc:  # the runner's bug must not take the link down
                self.callback_errors += 1
                self._emit(LinkWarning("callback_error", f"attitude callback raised {exc!r}"))
            return
        if len(self._samples) == self._samples.maxlen:
            self.samples_dropped += 1
        self._samples.append(sample)
        waiters, self._sample_waiters = self._sample_waiters, []
        for fut in waiters:
            if not fut.done():
                fut.set_result(None)

    def _dispatch(self, ev: Event) -> None:
        if isinstance(ev, OperationFinished):
            fut = self._ops.pop(ev.op_id, None)
            if fut is not None and not fut.done():
                if ev.error is not None:
                    fut.set_exception(ev.error)
                else:
                    fut.set_result(ev.value)
        elif isinstance(ev, TimerFired):
            timer = self._timers.pop(ev.token, None)
            if timer is not None and not timer.done():
                timer.set_result(None)
        elif isinstance(ev, LocalPositionReceived):
            self.latest_local = ev.sample
        elif isinstance(ev, GlobalPositionReceived):
            self.latest_global = ev.sample
        elif isinstance(ev, IncompatibleHeartbeat):
            self._incompatible = ev
        self._emit(ev)

    def _emit(self, ev: Event) -> None:
        # A copy: a listener may remove itself (or another) while the event goes round.
        for listener in tuple(self._listeners):
            try:
                listener(ev)
            except Exception as exc:
                self.listener_errors += 1
                if self._reporting:
                    continue  # the warning itself failed: counted, not reported again
                self._reporting = True
                try:
                    text = f"listener {listener!r} raised {exc!r} on {type(ev).__name__}"
                    self._emit(LinkWarning("listener_error", text))
                finally:
                    self._reporting = False

    def _flush(self) -> None:
        out = self.session.take_outgoing()
        if out and self.transport is not None:
            if isinstance(self.transport, StreamTransport):
                # a byte stream has no frame boundaries: one write, so what was sent
                # together (a target and its probe) is read together
                self.transport.write(b"".join(out))
                return
            for raw in out:
                self.transport.write(raw)

    def _schedule_tick(self) -> None:
        if self._closed:
            return
        now = time.monotonic()
        at = min(self.session.next_deadline(now), now + _MAX_IDLE_S)
        if self._tick_handle is not None and abs(at - self._tick_at) < 1e-4:
            return
        if self._tick_handle is not None:
            self._tick_handle.cancel()
        self._tick_at = at
        self._tick_handle = self._loop.call_at(at, self._tick)

    def _tick(self) -> None:
        self._tick_handle = None
        self._tick_at = math.inf
        if not self._closed:
            self._pump(self.session.tick(time.monotonic()))

    def _check_conditions(self) -> None:
        keep = []
        for predicate, fut in self._conditions:
            if fut.done():
                continue
            if predicate():
                fut.set_result(None)
            else:
                keep.append((predicate, fut))
        self._conditions = keep

    # -- operations as awaitables -------------------------------------------------------

    async def _run(self, start: Callable[[float], int]) -> Any:
        self._check_open()
        op_id = start(time.monotonic())
        fut: asyncio.Future[Any] = self._loop.create_future()
        self._ops[op_id] = fut
        self._pump(self.session.take_events())
        return await fut

    def _check_open(self) -> None:
        if self._closed:
            raise LinkClosedError(f"{self.endpoint}: link closed")

    async def sleep(self, vehicle_s: float) -> None:
        """Sleep ``vehicle_s`` seconds of vehicle time."""
        self._check_open()
        now = time.monotonic()
        token = self.session.schedule(self.session.link_time(now) + vehicle_s)
        fut: asyncio.Future[None] = self._loop.create_future()
        self._timers[token] = fut
        self._schedule_tick()
        await fut

    async def wait_for(self, predicate: Callable[[], bool], timeout_s: float, what: str) -> None:
        """Until ``predicate()`` (checked after every batch of events), or LinkTimeoutError."""
        self._check_open()
        if predicate():
            return
        fut: asyncio.Future[None] = self._loop.create_future()
        self._conditions.append((predicate, fut))
        await self._within(fut, timeout_s, what)

    async def _within(self, fut: asyncio.Future[Any], timeout_s: float, what: str) -> Any:
        now = time.monotonic()
        token = self.session.schedule(self.session.link_time(now) + timeout_s)
        timer: asyncio.Future[None] = self._loop.create_future()
        self._timers[token] = timer
        self._schedule_tick()
        try:
            done, _ = await asyncio.wait({fut, timer}, return_when=asyncio.FIRST_COMPLETED)
        finally:
            self.session.cancel(token)
            self._timers.pop(token, None)
        if fut in done:
            return fut.result()
        fut.cancel()
        timer.result()  # LinkClosedError surfaces here
        raise LinkTimeoutError(f"{what}: not within {timeout_s:g} s of vehicle time")

    async def wait_heartbeat(self, timeout_s: float = 10.0) -> VehicleIdentity:
        """The vehicle's identity; VehicleIncompatibleError if only a non-copter answered."""

        def seen() -> bool:
            return self.session.vehicle_found or self._incompatible is not None

        await self.wait_for(seen, timeout_s, f"HEARTBEAT from an ArduCopter on {self.endpoint}")
        ident = self.session.identity
        if ident is None:
            assert self._incompatible is not None
            bad = self._incompatible
            raise VehicleIncompatibleError(f"system {bad.sysid}/{bad.compid}: {bad.reason}")
        return ident

    async def detect_capabilities(self) -> Capabilities:
        caps: Capabilities = await self._run(self.session.detect_capabilities)
        return caps

    async def read_params(
        self, names: Iterable[str], optional: Iterable[str] = ()
    ) -> dict[str, float]:
        values = await self._run(lambda now: self.session.read_params(names, now, optional))
        return {name: v.value for name, v in values.items()}

    async def read_attitude_params(
        self, *, lean_limit: float | None = None, include_sim: bool = True
    ) -> dict[str, float]:
        """ATC_*, ANGLE_MAX, GUID_* (and SIM_* where present); sets the target guard's limits.

        ``lean_limit`` (rad) can only tighten ANGLE_MAX.
        """
        optional = LOOP_MODEL_PARAMS + (SIM_PARAMS if include_sim else ())
        params = await self.read_params(ATTITUDE_LOOP_PARAMS, optional)
        self.session.set_target_limits(TargetLimits.from_params(params, lean_limit=lean_limit))
        return params

    async def set_param(self, name: str, value: float) -> float:
        echo = await self._run(lambda now: self.session.set_param(name, value, now))
        return float(echo.value)

    async def set_mode(self, mode: str | int) -> str:
        name: str = await self._run(lambda now: self.session.set_mode(mode, now))
        return name

    async def arm(self, *, force: bool = False) -> None:
        await self._run(lambda now: self.session.arm(now, force=force))

    async def disarm(self, *, force: bool = False) -> None:
        await self._run(lambda now: self.session.disarm(now, force=force))

    async def takeoff(
        self, altitude_m: float, *, wait: bool = True, tolerance_m: float = 0.3,
        timeout_s: float = 30.0,
    ) -> None:  # fmt: skip
        """GUIDED takeoff; with ``wait``, until the relative altitude is within tolerance."""
        await self._run(lambda now: self.session.takeoff(altitude_m, now))
        if wait:
            await self.wait_for(
                lambda: abs(self.relative_altitude() - altitude_m) <= tolerance_m,
                timeout_s,
                f"climb to {altitude_m:g} m",
            )

    def relative_altitude(self) -> float:
        """Metres above home from GLOBAL_POSITION_INT, else -z of LOCAL_POSITION_NED, else NaN."""
        if self.latest_global is not None:
            return self.latest_global.relative_alt
        if self.latest_local is not None:
            return -self.latest_local.z
        return math.nan

    async def request_rate(self, message: str, hz: float) -> RateRequest:
        request: RateRequest = await self._run(
            lambda now: self.session.request_rate(message, hz, now)
        )
        return request

    async def request_attitude(self, dt: float, *, with_targets: bool = True) -> RateRequest:
        """ATTITUDE every ``dt`` s (and ATTITUDE_TARGET, for the log), docs/link.md step 1."""
        request = await self.request_rate("ATTITUDE", 1.0 / dt)
        if with_targets:
            try:
                await self.request_rate("ATTITUDE_TARGET", 1.0 / dt)
            except LinkError as exc:
                self._emit(
                    LinkWarning("no_attitude_target", f"ATTITUDE_TARGET not streamed: {exc}")
                )
        return request

    async def command(self, command: int, params: list[float], what: str = "") -> Any:
        return await self._run(lambda now: self.session.command(command, params, now, what))

    # -- samples ------------------------------------------------------------------------

    def set_attitude_callback(self, callback: AttitudeCallback | None) -> None:
        """Called synchronously with every ATTITUDE sample, inside the read callback.

        While a callback is set, samples go to it instead of the ``next_attitude`` queue.
        """
        self._on_attitude = callback

    async def next_attitude(self, timeout_s: float = 1.0) -> AttitudeSample:
        """The oldest queued ATTITUDE sample, waiting up to ``timeout_s`` vehicle seconds.

        The queue keeps the newest SAMPLE_QUEUE samples; ``drain_attitude`` empties it.
        """
        self._check_open()
        deadline = self.link_time() + timeout_s
        while not self._samples:
            fut: asyncio.Future[None] = self._loop.create_future()
            self._sample_waiters.append(fut)
            await self._within(fut, max(0.0, deadline - self.link_time()), "ATTITUDE sample")
        return self._samples.popleft()

    def drain_attitude(self) -> int:
        """Drop queued samples (stale after a busy spell); how many were dropped."""
        n = len(self._samples)
        self._samples.clear()
        return n

    async def attitude_samples(self, timeout_s: float = 1.0) -> AsyncIterator[AttitudeSample]:
        while True:
            yield await self.next_attitude(timeout_s)

    @property
    def latest_attitude(self) -> AttitudeSample | None:
        return self.session.latest_attitude

    # -- setpoints ----------------------------------------------------------------------

    def send_attitude_target(
        self,
        time_boot_ms: int,
        roll: float,
        pitch: float,
        yaw: float,
        thrust: float,
        *,
        probe: bool = False,
    ) -> Frame:
        """Guarded SET_ATTITUDE_TARGET, written now; raises TargetRefusedError and sends
        nothing. ``probe``: a TIMESYNC keyed to the sample (ts1 = its time_boot_ms in ns)
        follows in the same write, so the vehicle reads both at once and its answer (tc1,
        its clock when the request came) is when the target reached it
        (``IterationLog.applied_delay_ms``)."""
        self._check_open()
        now = time.monotonic()
        frame = self.session.attitude_target(time_boot_ms, roll, pitch, yaw, thrust, now)
        if probe:
            self.session.timesync(time_boot_ms * 1_000_000, now)
        self._flush()
        return frame

    def send_pass_marker(self, time_boot_ms: int, value: int) -> Frame:
        self._check_open()
        frame = self.session.pass_marker(time_boot_ms, value, time.monotonic())
        self._flush()
        return frame

    def goto_local(self, x: float, y: float, z: float, yaw: float | None = None) -> Frame:
        """Position target, metres NED from the EKF origin (GUIDED only)."""
        self._check_open()
        frame = self.session.position_target_local(x, y, z, yaw, time.monotonic())
        self._flush()
        return frame

    def goto_global(
        self, lat: float, lon: float, relative_alt: float, yaw: float | None = None
    ) -> Frame:
        self._check_open()
        frame = self.session.position_target_global(lat, lon, relative_alt, yaw, time.monotonic())
        self._flush()
        return frame

    async def fly_to_local(
        self, x: float, y: float, z: float, yaw: float | None = None, *,
        tolerance_m: float = 0.2, timeout_s: float = 30.0, resend_s: float = 1.0,
    ) -> None:  # fmt: skip
        """Send the position target (again every ``resend_s``) until within tolerance."""

        def there() -> bool:
            p = self.latest_local
            return p is not None and math.dist((p.x, p.y, p.z), (x, y, z)) <= tolerance_m

        deadline = self.link_time() + timeout_s
        while not there():
            self.goto_local(x, y, z, yaw)
            left = deadline - self.link_time()
            if left <= 0:
                raise LinkTimeoutError(
                    f"reach ({x:g}, {y:g}, {z:g}) NED: not within {timeout_s:g} s"
                )
            try:
                await self.wait_for(there, min(resend_s, left), "position")
            except LinkTimeoutError:
                continue

    def set_target_limits(self, limits: TargetLimits) -> None:
        self.session.set_target_limits(limits)

    # -- observers ----------------------------------------------------------------------

    def add_listener(self, listener: Listener) -> None:
        self._listeners.append(listener)

    def remove_listener(self, listener: Listener) -> None:
        self._listeners.remove(listener)

    def add_frame_tap(self, tap: FrameTap) -> None:
        """``tap(frame)`` for every frame received or sent, in wire order."""
        self._taps.append(tap)
        self.session.record_frames = True

    def remove_frame_tap(self, tap: FrameTap) -> None:
        self._taps.remove(tap)
        self.session.record_frames = bool(self._taps)

    # -- state --------------------------------------------------------------------------

    @property
    def identity(self) -> VehicleIdentity | None:
        return self.session.identity

    @property
    def status(self) -> VehicleStatus | None:
        return self.session.status

    @property
    def capabilities(self) -> Capabilities:
        return self.session.capabilities

    @property
    def lost(self) -> bool:
        return self.session.tracker.lost

    def link_time(self) -> float:
        return self.session.link_time(time.monotonic())

    def boot_ms(self) -> int:
        """The vehicle's ``time_boot_ms`` now, as the link's clock estimates it."""
        return self.session.clock.boot_ms(time.monotonic())

    def counters(self) -> LinkCounters:
        return self.session.counters()

    def rate_report(self) -> dict[str, RateReport]:
        return self.session.rate_report(time.monotonic())
