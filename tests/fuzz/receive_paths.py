"""The two receive paths under test, each fed one piece at a time with a known-good frame
(the sentinel) right after it, and checked against pymavlink's verdict on the piece.

- ``ServicePath``: a ``LinkSession`` (solo_ilc.link) connected to a vehicle (sysid 1); the
  sentinel is an ATTITUDE from the vehicle, which must come out as that sample.
- ``SimulatorPath``: a lockstep ``Simulation`` (sitl) with one link; the sentinel is a
  ground station's HEARTBEAT, which the face must route and count.

What each check asserts, for every piece (``check``):
- nothing raises out of the receive call;
- pymavlink rejects nothing in the piece: the path decodes exactly the frames pymavlink
  decoded and counts no refusal;
- pymavlink rejects something: the path counts at least one refusal (the service) or
  exactly as many as pymavlink reports (the simulator, which parses with pymavlink), and
  decodes at least every frame pymavlink decoded (the service's one-byte resync may find
  more: ``recovered``);
- the sentinel after it is decoded and acted on.
"""

from __future__ import annotations

import math
import struct
from collections import Counter
from dataclasses import dataclass, field
from typing import Any

from fuzz_corpus import Oracle, Piece, Verdict
from link_peer import QUIET, UNIX0, WALL0, VehicleSide
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from sitl import SimOptions, Simulation
from solo_ilc.link.codec import Frame, LinkCounters
from solo_ilc.link.events import AttitudeReceived, VehicleRebooted
from solo_ilc.link.session import LinkSession

VEHICLE = (1, 1)
OURS = (255, 191)
SENTINEL = (0.1, -0.2, 0.3)  # rad
SENTINEL_ANGLES = struct.unpack("<3f", struct.pack("<3f", *SENTINEL))  # as float32 on the wire


@dataclass
class Tally:
    """What a run saw, piece by piece, for the report and the totals checks."""

    pieces: Counter[str] = field(default_factory=Counter)  # by mutation
    rejected: int = 0  # pieces pymavlink rejects something of
    refused: int = 0  # pieces the path counted a refusal for
    recovered: int = 0  # frames the path decoded that pymavlink lost
    bytes_in: int = 0


def _attitude_finite(msg: Any) -> bool:
    values = (msg.roll, msg.pitch, msg.yaw, msg.rollspeed, msg.pitchspeed, msg.yawspeed)
    return all(math.isfinite(v) for v in values)


class ServicePath:
    def __init__(self) -> None:
        self.wall = WALL0
        self.session = LinkSession(QUIET, now=self.wall, unix_now=UNIX0, record_frames=True)
        self.vehicle = VehicleSide(*VEHICLE)
        self.oracle = Oracle()
        self.tally = Tally()
        self.frames: Counter[str] = Counter()  # rx frames by refusal ("" = decoded)
        self.frame_bytes: Counter[str] = Counter()
        self.sentinels = 0
        self.newest_ms = -1  # the newest ATTITUDE since the last reboot the session saw
        self.session.receive(self.vehicle.heartbeat(), self.wall, datagram=True)
        assert self.session.vehicle_found
        self._take_frames()

    def _take_frames(self) -> list[Frame]:
        rx = [f for f in self.session.take_frames() if f.direction == "rx"]
        for f in rx:
            self.frames[f.refused or ""] += 1
            self.frame_bytes[f.refused or ""] += len(f.raw)
        self.session.take_outgoing()
        return rx

    def check(self, piece: Piece, *, datagram: bool = True) -> Verdict:
        s = self.session
        v = self.oracle.verdict(piece.data)
        self.wall += 0.001
        c0 = s.counters()
        events = s.receive(piece.data, self.wall, datagram=datagram)
        self.sentinels += 1
        ms = self.sentinels
        sentinel = self.vehicle.attitude(ms, *SENTINEL)
        events += s.receive(sentinel, self.wall, datagram=datagram)
        c1 = s.counters()
        rx = self._take_frames()
        assert rx[-1].raw == sentinel and rx[-1].message is not None, piece
        decoded = [f for f in rx[:-1] if f.message is not None]
        refusals = c1.refused_rx - c0.refused_rx + c1.garbage_bytes - c0.garbage_bytes
        self._tally(piece, v, decoded, refusals)
        self._check_counted(decoded, c0, c1)
        samples = [e.sample for e in events if isinstance(e, AttitudeReceived)]
        assert all(math.isfinite(x) for smp in samples for x in smp.angles + smp.rates)
        assert samples[-1].time_boot_ms == ms and samples[-1].angles == SENTINEL_ANGLES
        for e in events:
            if isinstance(e, VehicleRebooted):
                self.newest_ms = -1
            elif isinstance(e, AttitudeReceived):
                self.newest_ms = max(self.newest_ms, e.sample.time_boot_ms)
        # a decoded frame stamped in the future stays the newest (stale-target guard)
        # until the clock calls the jump back a reboot
        assert s.latest_attitude is not None and s.latest_attitude.time_boot_ms == self.newest_ms
        return v

    def _tally(self, piece: Piece, v: Verdict, decoded: list[Frame], refusals: int) -> None:
        t = self.tally
        t.pieces[piece.how] += 1
        t.bytes_in += len(piece.data)
        raws = [f.raw for f in decoded]
        if v.rejected:
            t.rejected += 1
            assert refusals > 0, (piece, v)
            assert Counter(v.good) <= Counter(raws), (piece, v)
            t.recovered += len(raws) - len(v.good)
        else:
            assert refusals == 0 and raws == list(v.good), (piece, v)
        t.refused += refusals > 0

    def _check_counted(self, decoded: list[Frame], c0: LinkCounters, c1: LinkCounters) -> None:
        """Hostile values in good frames: NaN attitude dropped and counted, other senders
        counted."""
        ids = [(int(f.message.get_srcSystem()), int(f.message.get_srcComponent())) for f in decoded]
        foreign = sum(1 for i in ids if i not in (VEHICLE, OURS))
        nonfinite = sum(
            1
            for f, i in zip(decoded, ids, strict=True)
            if i == VEHICLE
            and f.message.get_type() == "ATTITUDE"
            and not _attitude_finite(f.message)
        )
        assert c1.other_systems - c0.other_systems == foreign
        if nonfinite:
            assert c1.nonfinite_telemetry - c0.nonfinite_telemetry >= nonfinite

    def check_totals(self) -> LinkCounters:
        """Every byte fed in is in exactly one frame, and every counter is its frames."""
        c = self.session.counters()
        assert c.bytes_rx == sum(self.frame_bytes.values())
        assert c.garbage_bytes == self.frame_bytes["garbage"]
        by_reason = {
            "truncated": c.truncated,
            "crc": c.crc_errors,
            "malformed": c.malformed,
            "unknown_id": c.unknown_ids,
        }
        for reason, n in by_reason.items():
            assert self.frames[reason] == n, reason
        assert c.refused_rx == sum(by_reason.values())  # nothing signed here
        return c


SIM_SENTINEL_IDS = (255, 191)


class SimulatorPath:
    def __init__(self, options: SimOptions | None = None) -> None:
        self.sim = Simulation(options or SimOptions(lockstep=True))
        self.link = self.sim.open_link("fuzz")
        self.codec = self.sim.codecs[self.link]
        gcs = mavlink2.MAVLink(None, *SIM_SENTINEL_IDS)
        self.sentinel = bytes(gcs.heartbeat_encode(6, 8, 0, 0, 4, 3).pack(gcs))
        self.oracle = Oracle()
        self.tally = Tally()
        self.sim.take_output()

    def refusals(self) -> int:
        return sum(self.codec.bad_frames.values()) + sum(self.codec.refused.values())

    def check(self, piece: Piece) -> Verdict:
        v = self.oracle.verdict(piece.data)
        refused0, in0 = self.refusals(), self.codec.frames_in
        self.sim.receive(self.link, piece.data, datagram=True)
        refused1, in1 = self.refusals(), self.codec.frames_in
        heartbeats = self.sim.face.counts["HEARTBEAT"]
        self.sim.receive(self.link, self.sentinel, datagram=True)
        self.sim.take_output()
        t = self.tally
        t.pieces[piece.how] += 1
        t.bytes_in += len(piece.data)
        # pymavlink parses here too: exactly its count of bad records, unknown ids and
        # (one per datagram) a frame left unfinished
        assert refused1 - refused0 == v.bad + v.unknown + (1 if v.leftover else 0), (piece, v)
        assert in1 - in0 == len(v.good), (piece, v)
        t.rejected += v.rejected
        t.refused += refused1 > refused0
        assert self.codec.frames_in == in1 + 1, "the sentinel was decoded"
        assert self.sim.face.counts["HEARTBEAT"] == heartbeats + 1, "and routed to its handler"
        return v

    def step(self) -> None:
        """One loop tick: sense, publish what the streams (as the garbage set them) ask
        for, step the vehicle on whatever targets it accepted."""
        self.sim.begin_tick()
        self.sim.end_tick()
        self.sim.take_output()
