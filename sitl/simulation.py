"""The whole simulated vehicle behind its links, sans-IO: bytes in, bytes out, ticks.

``Simulation`` composes the vehicle, its MAVLink face, one codec per link, the fault
injector and the lockstep rule. The asyncio layer (sitl.server) owns the sockets and the
wall clock and drives it:

    wait = sim.begin_tick()      # sense, publish what is due, maybe a lockstep wait point
    ... send sim.take_output(); wait (lockstep) until sim.satisfied() or a timeout ...
    sim.end_tick()               # the loops act on the latest targets; time advances
    sim.receive(link, data)      # whenever bytes arrive, then send sim.take_output()
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl.clock import FRAME_US, LockstepRule, Wait
from sitl.eventlog import EventLog
from sitl.face.codec import Keyring, MavCodec
from sitl.face.face import VehicleFace
from sitl.face.outbox import ALL, Message
from sitl.faults import LinkFaults
from sitl.firmware import PROFILES, FirmwareProfile
from sitl.params import ParamError, ParamStore, param_table
from sitl.scenario import Scenario, load_scenario, scenario_path
from sitl.vehicle.vehicle import ARDUCOPTER, PAPER, Vehicle
from solo_ilc.config import DEFAULT_CONFIG, SoloConfig, load_config
from solo_ilc.configio import ConfigError

M = mavlink
_ATTITUDE = M.MAVLINK_MSG_ID_ATTITUDE
_TARGET = M.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET


@dataclass(frozen=True)
class SimOptions:
    """How to run the simulator; None means: as the scenario says."""

    scenario: str | Path = "nominal"
    config: str | Path = DEFAULT_CONFIG
    firmware: str | None = None
    inner_loop: str | None = None
    sysid: int = 1
    seed: int = 0
    lockstep: bool = False
    speedup: float = 1.0
    params: Mapping[str, float] = field(default_factory=dict)
    signing_key: bytes | None = None
    log: str | Path | None = None


def _set_param(store: ParamStore, name: str, value: float, source: str | Path, key: str) -> None:
    canonical = name if name in store else None
    if canonical is None:
        found = store.lookup_wire(name)
        canonical = None if found is None else found[1].name
    if canonical is None:
        raise ConfigError(source, key, f"unknown parameter {name!r}")
    try:
        store.set(canonical, float(value), force=True)
    except ParamError as exc:
        raise ConfigError(source, key, str(exc)) from exc


@dataclass
class VehicleSetup:
    """The simulated vehicle as options, a config and a scenario make it (what
    ``Simulation`` drives behind its links, and what ``solo_ilc.sweep`` steps directly)."""

    firmware: FirmwareProfile
    inner: str  # paper, arducopter
    params: ParamStore
    vehicle: Vehicle


def make_vehicle(
    options: SimOptions, config: SoloConfig, scenario: Scenario, scenario_source: str | Path
) -> VehicleSetup:
    fw_name = options.firmware or scenario.firmware
    if fw_name not in PROFILES:
        raise ConfigError("--firmware", "", f"must be one of {sorted(PROFILES)}")
    firmware = PROFILES[fw_name]
    inner = options.inner_loop or scenario.inner_loop
    if inner not in ("paper", "arducopter"):
        raise ConfigError("--inner-loop", "", "must be paper or arducopter")
    if not 1 <= options.sysid <= 255:
        raise ConfigError("--sysid", "", "must be 1..255")
    vc, il = config.vehicle, config.inner_loop
    table = param_table(
        sysid=options.sysid,
        sim_dt=config.controller.dt,
        pid=(il.kp, il.ki, il.kd),
        hover_throttle=vc.mass * vc.gravity / (4.0 * vc.motor_max_thrust),
        lockstep=options.lockstep,
        speedup=options.speedup,
        inner_loop=PAPER if inner == "paper" else ARDUCOPTER,
    )
    params = ParamStore(table, firmware.name)
    for name, value in scenario.params.items():
        _set_param(params, name, value, scenario_source, f"params.{name}")
    for name, value in options.params.items():
        _set_param(params, name, value, "--param", name)
    if options.inner_loop is not None:
        params.set("SIM_INNER_LOOP", PAPER if inner == "paper" else ARDUCOPTER, force=True)
    vehicle = Vehicle(config, scenario, params, seed=options.seed, modes=list(firmware.modes))
    return VehicleSetup(firmware, inner, params, vehicle)


class Simulation:
    def __init__(self, options: SimOptions) -> None:
        self.options = options
        self.config = load_config(options.config)
        scen_file = scenario_path(options.scenario)
        self.scenario = load_scenario(scen_file)
        setup = make_vehicle(options, self.config, self.scenario, scen_file)
        self.firmware = setup.firmware
        inner = setup.inner
        self.params = setup.params
        self.sysid = options.sysid
        self.vehicle = setup.vehicle
        self.keyring = Keyring(options.signing_key if self.firmware.signing else None)
        self.log = EventLog(options.log)
        self.face = VehicleFace(
            self.vehicle,
            self.params,
            self.firmware,
            sysid=options.sysid,
            keyring=self.keyring,
            on_pass=self._on_pass,
        )
        self.face.telemetry.comm_errors = self.bad_frames
        faults = self.scenario.faults
        self.faults_out: LinkFaults[bytes] = LinkFaults(faults, options.seed, "out")
        self.faults_in: LinkFaults[Message] = LinkFaults(faults, options.seed, "in")
        self.lockstep = LockstepRule()
        self.codecs: dict[int, MavCodec] = {}
        self.link_names: dict[int, str] = {}
        self._next_link = 0
        self._output: list[tuple[int, bytes]] = []
        self._closed_counts: Counter[str] = Counter()
        self._sample_ms: int | None = None
        self._sample_delivered = False
        # A delayed ATTITUDE is a sample the client first sees when it is delivered: the
        # lockstep waits for its answer then (the client thinks in no vehicle time), as it
        # waits for an undelayed one's at once. id(frame) -> its time_boot_ms while held.
        self._held_samples: dict[int, int] = {}
        self._late_sample_ms: int | None = None  # a held sample delivered in this tick
        self._newest_delivered_ms = -1
        self._next_frame_us = 0
        self._last_mode = self.vehicle.mode.number
        self._last_armed = False
        self._last_timeouts = 0
        self.log.write(
            0,
            "start",
            firmware=self.firmware.name,
            inner_loop=inner,
            scenario=str(options.scenario),
            sysid=options.sysid,
            seed=options.seed,
            lockstep=options.lockstep,
        )

    # ---- links --------------------------------------------------------------------------

    def open_link(self, name: str) -> int:
        link = self._next_link
        self._next_link += 1
        codec = MavCodec(
            self.sysid, M.MAV_COMP_ID_AUTOPILOT1, mavlink2=self.firmware.mavlink2, link_id=link
        )
        self.keyring.register(codec)
        self.codecs[link] = codec
        self.link_names[link] = name
        self.face.add_link(link)
        self._flush()
        self.log.write(self.now_us, "link_open", link=link, name=name)
        return link

    def close_link(self, link: int) -> None:
        codec = self.codecs.pop(link, None)
        if codec is None:
            return
        self.keyring.unregister(codec)
        self._closed_counts.update({f"bad_{k}": n for k, n in codec.bad_frames.items()})
        self._closed_counts.update({f"refused_{k}": n for k, n in codec.refused.items()})
        self.face.remove_link(link)
        self.log.write(self.now_us, "link_close", link=link, name=self.link_names.get(link))

    # ---- time -----------------------------------------------------------------------------

    @property
    def now_us(self) -> int:
        return self.vehicle.time_us

    @property
    def tick_us(self) -> int:
        return self.vehicle.tick_us

    def begin_tick(self) -> Wait:
        """Sense and publish; returns what a lockstep clock should wait for."""
        v = self.vehicle
        v.sense()
        self._sample_delivered = False
        self._late_sample_ms = None
        sample = self.face.publish(v.time_us)
        self._deliver_due()
        self._flush()
        self._watch_state()
        late = self._late_sample_ms
        if sample:
            self._next_frame_us = v.time_us + FRAME_US
        if sample and (self._sample_delivered or late is None):
            self._sample_ms = v.time_us // 1000
            return self.lockstep.begin(self._sample_ms, self._sample_delivered, v.time_us)
        if late is not None:  # the newest sample the client has now is a held one
            self._sample_ms = late
            return self.lockstep.begin(late, True, v.time_us)
        if v.time_us >= self._next_frame_us:
            self._next_frame_us = v.time_us + FRAME_US
            # between samples of a slow stream a client that is not answering (yet) still
            # gets a wait point per frame: time passes as it does at 100 Hz, not a whole
            # sample period per message (a pass marker would arrive seconds late)
            if not self._streaming_attitude() or not self.lockstep.answering(v.time_us):
                return self.lockstep.begin(None, False, v.time_us)
        return Wait.NONE

    @property
    def waiting_for(self) -> Wait:
        """What the open lockstep wait point waits for (it can change as input arrives)."""
        return self.lockstep.current

    def satisfied(self) -> bool:
        return self.lockstep.satisfied()

    def end_tick(self, timed_out: bool = False) -> None:
        if timed_out:
            if self.lockstep.current is Wait.ANSWER:
                self.log.write(self.now_us, "lockstep_miss", sample_ms=self._sample_ms)
            self.lockstep.timed_out()
        else:
            self.lockstep.done()
        self.vehicle.step()

    def next_publish_us(self) -> int:
        """When the face next has a stream or a heartbeat to send."""
        return min(
            (min(ls.next_any, ls.next_heartbeat) for ls in self.face.streams.values()),
            default=2**62,
        )

    def _streaming_attitude(self) -> bool:
        return any(_ATTITUDE in ls.interval_us for ls in self.face.streams.values())

    # ---- bytes ----------------------------------------------------------------------------

    def receive(self, link: int, data: bytes, *, datagram: bool = False) -> None:
        codec = self.codecs.get(link)
        if codec is None:
            return
        if self.faults_in.enabled:
            data = self.faults_in.corrupt_chunk(link, data)
        now = self.now_us
        pass_time = self.vehicle.disturbance.pass_time(now)
        faults = self.faults_in
        for msg in codec.decode(data, datagram=datagram):
            self.lockstep.on_message()
            if msg.get_msgId() == _TARGET and msg.time_boot_ms and self.face.for_us(msg):
                self.lockstep.on_keyed_target(msg.time_boot_ms, now)
            if faults.enabled:
                for m in faults.apply(link, msg.get_type(), msg, now, pass_time):
                    self._handle(link, m)
            else:
                self._handle(link, msg)
        self._flush()

    def _handle(self, link: int, msg: Message) -> None:
        try:
            self.face.handle(link, msg, self.now_us)
        except Exception as exc:  # a handler bug must not take the vehicle down
            self._closed_counts["handler_errors"] += 1
            self.log.write(self.now_us, "handler_error", message=msg.get_type(), error=repr(exc))

    def _deliver_due(self) -> None:
        now = self.now_us
        if self.faults_in.pending:
            for link, msg in self.faults_in.due(now):
                if link in self.codecs:
                    self._handle(link, msg)
        if self.faults_out.pending:
            for link, frame in self.faults_out.due(now):
                if link in self.codecs:
                    self._output.append((link, frame))
                ms = self._held_samples.pop(id(frame), None)
                if ms is not None and ms > self._newest_delivered_ms:  # not overtaken
                    self._newest_delivered_ms = ms
                    self._late_sample_ms = ms

    def _flush(self) -> None:
        items = self.face.outbox.take()
        if not items:
            return
        now = self.now_us
        faults = self.faults_out
        pass_time = self.vehicle.disturbance.pass_time(now) if faults.enabled else None
        out = self._output
        for dest, msg in items:
            links = self.codecs if dest == ALL else (dest,)
            msg_id = msg.get_msgId()
            for link in links:
                codec = self.codecs.get(link)
                if codec is None:
                    continue
                frame = codec.encode(msg)
                if faults.enabled:
                    held = faults.pending
                    sent = faults.apply(link, msg.get_type(), frame, now, pass_time, corrupt=True)
                    out.extend((link, f) for f in sent)
                    delivered = bool(sent)
                    if msg_id == _ATTITUDE and faults.pending > held:
                        self._held_samples[id(frame)] = msg.time_boot_ms
                else:
                    out.append((link, frame))
                    delivered = True
                if msg_id == _ATTITUDE and delivered:
                    self._sample_delivered = True
                    self._newest_delivered_ms = max(self._newest_delivered_ms, msg.time_boot_ms)

    def take_output(self) -> list[tuple[int, bytes]]:
        out, self._output = self._output, []
        return out

    # ---- what happened ----------------------------------------------------------------

    def _on_pass(self, index: int, t0_us: int) -> None:
        if index < 0:
            self.lockstep.on_pass_end()
        else:
            self.lockstep.on_pass_start(t0_us // 1000, self.now_us)
            if t0_us < self.now_us:
                # its sample was already stepped: the PID memory clears a tick late
                self._closed_counts["pass_markers_late"] += 1
                self.log.write(self.now_us, "pass_marker_late", index=index, t0=t0_us * 1e-6)
        self.log.write(self.now_us, "pass_marker", index=index, t0=t0_us * 1e-6)

    def _watch_state(self) -> None:
        v = self.vehicle
        if v.mode.number != self._last_mode:
            self._last_mode = v.mode.number
            self.log.write(v.time_us, "mode", mode=v.mode.name)
        if v.armed != self._last_armed:
            self._last_armed = v.armed
            self.log.write(v.time_us, "armed" if v.armed else "disarmed")
        if v.guided_timeouts != self._last_timeouts:
            self._last_timeouts = v.guided_timeouts
            self.log.write(v.time_us, "guided_timeout", mode=v.mode.name)

    def stats(self) -> dict[str, Any]:
        counts: Counter[str] = Counter(self._closed_counts)
        for codec in self.codecs.values():
            counts.update({f"bad_{k}": n for k, n in codec.bad_frames.items()})
            counts.update({f"refused_{k}": n for k, n in codec.refused.items()})
        counts.update({f"target_{k}": n for k, n in self.face.guided.counts.items()})
        counts.update({f"fault_out_{k}": n for k, n in self.faults_out.counts.items()})
        counts.update({f"fault_in_{k}": n for k, n in self.faults_in.counts.items()})
        counts.update({f"msg_{k}": n for k, n in self.face.counts.items()})
        counts["lockstep_answers"] = self.lockstep.answers
        counts["lockstep_misses"] = self.lockstep.misses
        counts["guided_timeouts"] = self.vehicle.guided_timeouts
        counts["target_gap_max_ms"] = self.vehicle.target_gap_max_us // 1000
        counts["param_sets_refused"] = self.face.param_protocol.sets_refused
        counts["mission_uploads"] = self.face.missions.uploads_completed
        counts["mission_uploads_cancelled"] = self.face.missions.uploads_cancelled
        counts["time_us"] = self.now_us
        return dict(counts)

    def bad_frames(self) -> int:
        s = self.stats()
        return sum(n for k, n in s.items() if k.startswith("bad_"))

    def refused(self) -> int:
        s = self.stats()
        return sum(n for k, n in s.items() if k.startswith("refused_"))

    def close(self) -> None:
        for link in list(self.codecs):
            self.close_link(link)
        self.log.write(self.now_us, "stop", stats={k: v for k, v in self.stats().items() if v})
        self.log.close()
