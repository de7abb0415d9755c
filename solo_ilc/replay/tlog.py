"""MAVLink telemetry logs (.tlog), read with pymavlink's ``mavutil.mavlink_connection``.

A tlog is what MAVProxy, Mission Planner and QGroundControl record: each frame as received,
after an 8-byte big-endian receive time in microseconds. pymavlink's ``mavmmaplog`` indexes
the frames; the messages replay needs are decoded by pymavlink at the offsets it found.

Accepted (from the vehicle: the system and component that send the most ATTITUDE):

- actual attitude and body rates: ATTITUDE (roll, pitch, yaw, rollspeed, pitchspeed,
  yawspeed), timed by its ``time_boot_ms``;
- desired attitude, the first that is present: ATTITUDE_TARGET (``q``, unless type_mask
  says the attitude is ignored; timed by ``time_boot_ms``), else NAV_CONTROLLER_OUTPUT
  (ArduCopter fills ``nav_roll``, ``nav_pitch`` and ``nav_bearing`` with its attitude
  target in degrees, the yaw cut to whole degrees; the message has no vehicle time, so it
  is timed by the receive clock mapped onto boot time with the median offset seen on
  ATTITUDE, and the JSON reports that offset's spread);
- modes: HEARTBEAT ``custom_mode`` (ArduCopter numbers), timed like NAV_CONTROLLER_OUTPUT;
  a span runs from the first to the last heartbeat in the mode, so it is certainly inside
  the mode (heartbeats come at 1 Hz: a mode change is known to within a second);
- parameters: PARAM_VALUE, where the log caught them; the firmware from a STATUSTEXT that
  names it, the vehicle type from HEARTBEAT.

Log seconds are the vehicle's time since boot, as in DataFlash logs. A ground station's log
stays open across the vehicle's reboots: the log is split into segments where the
ATTITUDE clock jumps or the receive clock's offset from it does (a reboot), and the receive
clock is mapped onto each segment's boot time with that segment's own offset.
"""

from __future__ import annotations

import contextlib
import importlib
import math
import os
import struct
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from solo_ilc.link.quaternion import to_euler
from solo_ilc.replay.errors import ReplayError
from solo_ilc.replay.flight import (
    Damage,
    FlightLog,
    ModeChange,
    damage_from_holes,
    locate,
    mode_spans,
    uncovered,
)
from solo_ilc.replay.position import Altitude, LoggedPosition, has_fix
from solo_ilc.replay.segments import Segment, split_segments
from solo_ilc.replay.series import Series

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
WANTED = (
    "ATTITUDE",
    "ATTITUDE_TARGET",
    "NAV_CONTROLLER_OUTPUT",
    "HEARTBEAT",
    "PARAM_VALUE",
    "STATUSTEXT",
    "GLOBAL_POSITION_INT",
    "LOCAL_POSITION_NED",
)
POSITION_MESSAGES = ("GLOBAL_POSITION_INT", "LOCAL_POSITION_NED", "GPS_RAW_INT")
# The receive clock's offset from boot time moves by the link's latency (well under a
# second); a reboot moves it by the time the vehicle had been up.
REBOOT_OFFSET_S = 5.0
ATTITUDE_IGNORE = 128  # ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE
AUTOPILOT_INVALID = 8  # MAV_AUTOPILOT_INVALID: a GCS or companion, not the vehicle
STAMP = 8
V1, V2 = 0xFE, 0xFD


@contextlib.contextmanager
def _mavutil() -> Iterator[Any]:
    """mavutil, with its process-wide state put back afterwards: on the first MAVLink 2
    frame it swaps its global dialect module and sets MAVLINK20 in the environment, which
    would change how everything else in the process parses."""
    from pymavlink import mavutil  # noqa: PLC0415 - heavy, only when a tlog is read

    env = os.environ.get("MAVLINK20")
    module, dialect = mavutil.mavlink, mavutil.current_dialect
    try:
        yield mavutil
    finally:
        if env is None:
            os.environ.pop("MAVLINK20", None)
        else:
            os.environ["MAVLINK20"] = env
        mavutil.mavlink, mavutil.current_dialect = module, dialect


def _frame_lengths(data: NDArray[np.uint8], offs: IntArray) -> IntArray:
    """Bytes each indexed entry takes: the stamp plus the frame (signature included)."""
    marker = data[offs + STAMP]
    plen = data[offs + STAMP + 1].astype(np.int64)
    v2 = marker == V2
    signed = np.zeros(offs.shape, dtype=np.bool_)
    if np.any(v2):
        signed[v2] = (data[offs[v2] + STAMP + 2] & 1) != 0
    return STAMP + plen + np.where(v2, 12, 8) + np.where(signed, 13, 0)


def _whole_frames(data: NDArray[np.uint8], a: int, b: int) -> bool:
    """Whether bytes [a, b) are whole stamped frames (of messages the dialect lacks)."""
    pos = a
    while pos + STAMP + 3 <= b:
        marker = int(data[pos + STAMP])
        if marker not in (V1, V2):
            return False
        plen = int(data[pos + STAMP + 1])
        n = STAMP + plen + (12 if marker == V2 else 8)
        if marker == V2 and int(data[pos + STAMP + 2]) & 1:
            n += 13
        pos += n
    return pos == b


class _Reader:
    def __init__(self, path: Path, conn: Any) -> None:
        self.path = path
        self.conn = conn
        self.size = int(conn.data_len)
        self.bad: list[int] = []
        self.msgs: dict[str, list[tuple[int, Any]]] = {w: [] for w in WANTED}

    def counts(self) -> dict[str, int]:
        c = self.conn
        return {c.id_to_name[i]: int(n) for i, n in c.counts.items() if n}

    def read(self, parser: Any) -> None:
        """Decode the wanted frames at the offsets mavmmaplog indexed, straight from the
        mapped file with ``parser`` (a MAVLink 2 parser, which decodes both versions and
        checks each frame's CRC): the same messages ``recv_msg`` gives, without feeding
        its parser byte by byte (two thirds of the read)."""
        c = self.conn
        if c.data_map is None:
            return  # an empty file: mavmmaplog indexes nothing (and has no name_to_id)
        ids = [c.name_to_id[w] for w in WANTED if w in c.name_to_id]
        offs = np.array(sorted(o for i in ids for o in c.offsets[i]), dtype=np.int64)
        data = np.frombuffer(c.data_map, dtype=np.uint8)
        try:
            offs = offs[offs + STAMP + 3 <= self.size]
            ends = offs + _frame_lengths(data, offs)
        finally:
            del data
        for ofs, end in zip(offs.tolist(), ends.tolist(), strict=True):
            if end > self.size:
                break  # the last frame, cut short: a note of the damage scan
            try:
                m = parser.decode(bytearray(c.data_map[ofs + STAMP : end]))
            except Exception:  # a CRC, length or field the frame's bytes fail: damage
                self.bad.append(ofs)
                continue
            m._timestamp = struct.unpack_from(">Q", c.data_map, ofs)[0] * 1e-6
            kind = m.get_type()
            if kind in self.msgs:
                self.msgs[kind].append((ofs, m))

    def damage(
        self, att_offsets: IntArray, att_t: FloatArray
    ) -> tuple[tuple[Damage, ...], tuple[str, ...]]:
        """Bytes no frame covers (frames of messages the dialect lacks are not damage),
        frames failing their CRC, and a last frame cut short."""
        c = self.conn
        if c.data_map is None:
            return (), ()
        data = np.frombuffer(c.data_map, dtype=np.uint8)
        try:
            offs = np.array(sorted(o for lst in c.offsets.values() for o in lst), dtype=np.int64)
            whole = offs[offs + STAMP + 3 <= self.size]
            holes, cut = uncovered(whole, _frame_lengths(data, whole), self.size)
            unknown = [(a, b) for a, b in holes if _whole_frames(data, a, b)]
        finally:
            del data
        damage, notes = damage_from_holes(
            [h for h in holes if h not in unknown], cut, self.size, att_offsets, att_t
        )
        bad = tuple(
            Damage(o, o + 1, "a frame failing its CRC", *locate(o, att_offsets, att_t))
            for o in self.bad
        )
        if unknown:
            total = sum(b - a for a, b in unknown)
            notes += (f"{total} bytes of frames whose message the dialect does not know",)
        return damage + bad, notes


def _vehicle(att: list[tuple[int, Any]]) -> tuple[int, int]:
    by_source = Counter((m.get_srcSystem(), m.get_srcComponent()) for _, m in att)
    return by_source.most_common(1)[0][0]


def _from(msgs: list[tuple[int, Any]], sysid: int, compid: int | None = None) -> list[Any]:
    return [
        m
        for _, m in msgs
        if m.get_srcSystem() == sysid and (compid is None or m.get_srcComponent() == compid)
    ]


def _found(counts: dict[str, int]) -> str:
    top = sorted(counts.items(), key=lambda kv: -kv[1])[:15]
    return ", ".join(f"{k} {v}" for k, v in top) or "no messages at all"


def read_tlog(path: str | Path) -> FlightLog:
    """Read a .tlog; refuses one without ATTITUDE or without a desired attitude, naming
    what it lacked and what it found."""
    p = Path(path)
    with _mavutil() as mavutil:
        try:
            conn = mavutil.mavlink_connection(str(p))
        except Exception as exc:  # mavmmaplog's indexer raises anything on hostile bytes
            raise ReplayError(p, "", f"not readable as a tlog: {exc}") from exc
        try:
            r = _Reader(p, conn)
            dialect = importlib.import_module(f"pymavlink.dialects.v20.{mavutil.current_dialect}")
            r.read(dialect.MAVLink(None))
            counts = r.counts() if conn.data_map is not None else {}
            return _flight(p, r, counts, mavutil)
        except ReplayError:
            raise
        except Exception as exc:  # pymavlink's decoding raises anything on hostile frames
            what = f"{type(exc).__name__}: {exc}"
            raise ReplayError(p, "", f"not readable as a tlog ({what})") from exc
        finally:
            conn.close()


# A message without vehicle time is timed from the ATTITUDE received nearest to it, if
# one came this close (the link delays frames of one burst alike, by up to half a second
# over a 57600 baud radio); else by the segment's median offset.
NEAREST_S = 1.0


@dataclass(frozen=True)
class _Clock:
    """The vehicle's clock as ATTITUDE has it (``t``, received at ``wall``, stored at
    ``at``), split into segments, with per segment the median receive-time offset."""

    t: FloatArray
    wall: FloatArray
    at: IntArray
    segments: tuple[Segment, ...]
    offsets: tuple[float, ...]

    def boot_times(self, receive: FloatArray, at: IntArray) -> FloatArray:
        """Boot times of messages received at ``receive``, stored at bytes ``at``: the
        nearest ATTITUDE's time plus the receive times' difference (the same link delay),
        within the message's segment."""
        out = np.empty(receive.shape)
        for n, seg in enumerate(self.segments):
            here = seg.holds(at)
            mine = seg.holds(self.at)
            wall, t = self.wall[mine], self.t[mine]
            r = receive[here]
            if wall.size == 0:
                out[here] = r - self.offsets[n]
                continue
            order = np.argsort(wall, kind="stable")
            wall, t = wall[order], t[order]
            i = np.searchsorted(wall, r)
            lo, hi = np.clip(i - 1, 0, wall.size - 1), np.clip(i, 0, wall.size - 1)
            j = np.where(np.abs(r - wall[lo]) <= np.abs(wall[hi] - r), lo, hi)
            near = np.abs(r - wall[j]) <= NEAREST_S
            out[here] = np.where(near, t[j] + (r - wall[j]), r - self.offsets[n])
        return out


def _clock(att_pairs: list[tuple[int, Any]], size: int) -> tuple[_Clock, str]:
    at = np.array([o for o, _ in att_pairs], dtype=np.int64)
    t = np.array([m.time_boot_ms for _, m in att_pairs], dtype=np.float64) / 1000.0
    wall = np.array([m._timestamp for _, m in att_pairs], dtype=np.float64)
    off = wall - t
    # a reboot moves the offset for good; one frame whose receive stamp is damaged (it is
    # outside the frame's CRC) moves it for that frame only: a running median of five
    # keeps the step and drops the outlier
    padded = np.pad(off, 2, mode="edge")
    steady = np.median(np.lib.stride_tricks.sliding_window_view(padded, 5), axis=1)
    reboot = np.zeros(t.shape, dtype=np.bool_)
    reboot[1:] = np.abs(np.diff(steady)) > REBOOT_OFFSET_S
    segments = split_segments(t, at, size, reboot)
    offsets, spreads = [], []
    for seg in segments:
        o = off[seg.holds(at)]
        median = float(np.median(o))
        offsets.append(median)
        lo, hi = np.percentile(o - median, [5, 95])
        spreads.append(f"{median:.3f} s ({lo * 1e3:+.1f} .. {hi * 1e3:+.1f} ms)")
    how = (
        "messages without vehicle time: the nearest ATTITUDE's time_boot_ms plus the "
        f"receive times' difference (within {NEAREST_S:g} s), else receive time - boot "
        "time per segment (median, 5..95 %): " + "; ".join(spreads)
    )
    return _Clock(t, wall, at, segments, tuple(offsets)), how


def _desired(
    r: _Reader,
    source: tuple[int, int],
    clock: _Clock,
    sources: dict[str, str],
    read: dict[str, Any],
) -> Series:
    sysid = source[0]
    targets = [
        (o, m)
        for o, m in r.msgs["ATTITUDE_TARGET"]
        if (m.get_srcSystem(), m.get_srcComponent()) == source and not m.type_mask & ATTITUDE_IGNORE
    ]
    nav = [
        (o, m)
        for o, m in r.msgs["NAV_CONTROLLER_OUTPUT"]
        if (m.get_srcSystem(), m.get_srcComponent()) == source
    ]
    if targets:
        sources["desired"] = (
            "ATTITUDE_TARGET.q (the attitude controller's target, ZYX Euler), time_boot_ms"
        )
        return Series(
            "ATTITUDE_TARGET.q",
            np.array([m.time_boot_ms for _, m in targets], dtype=np.float64) / 1000.0,
            np.array([to_euler(tuple(m.q)) for _, m in targets], dtype=np.float64),
            True,
            np.array([o for o, _ in targets], dtype=np.int64),
        )
    if nav:
        sources["desired"] = (
            "NAV_CONTROLLER_OUTPUT.nav_roll, nav_pitch (deg), nav_bearing (desired yaw, "
            "whole degrees), timed by the receive clock"
        )
        return Series(
            "NAV_CONTROLLER_OUTPUT.nav_roll/nav_pitch/nav_bearing",
            clock.boot_times(
                np.array([m._timestamp for _, m in nav], dtype=np.float64),
                np.array([o for o, _ in nav], dtype=np.int64),
            ),
            np.radians([(m.nav_roll, m.nav_pitch, m.nav_bearing) for _, m in nav]),
            True,
            np.array([o for o, _ in nav], dtype=np.int64),
        )
    ignored = len(r.msgs["ATTITUDE_TARGET"])
    why = f" ({ignored} ATTITUDE_TARGET with the attitude marked ignored)" if ignored else ""
    raise ReplayError(
        r.path,
        "desired attitude",
        "no desired attitude: needs ATTITUDE_TARGET (attitude not ignored) or "
        f"NAV_CONTROLLER_OUTPUT from system {sysid}{why}; found: {_found(read['messages'])}",
        read=read,
    )


def _position(r: _Reader, source: tuple[int, int]) -> LoggedPosition | None:
    """GLOBAL_POSITION_INT (lat, lon, relative_alt) where it has a position: placed on the
    earth, so it can be put relative to the mission's home; else LOCAL_POSITION_NED, whose
    origin is the EKF's (where it first had a fix), not necessarily the mission's home.
    Both are timed by time_boot_ms."""
    mine = {
        kind: [
            (o, m) for o, m in r.msgs[kind] if (m.get_srcSystem(), m.get_srcComponent()) == source
        ]
        for kind in ("GLOBAL_POSITION_INT", "LOCAL_POSITION_NED")
    }
    glob = mine["GLOBAL_POSITION_INT"]
    v = np.array([(m.lat * 1e-7, m.lon * 1e-7, m.relative_alt * 1e-3) for _, m in glob])
    fix = has_fix(v[:, 0], v[:, 1]) if glob else np.zeros(0, dtype=np.bool_)
    altitude: Altitude
    if np.any(fix):
        pairs, values, altitude = [p for p, ok in zip(glob, fix, strict=True) if ok], v[fix], "home"
        name = "GLOBAL_POSITION_INT.lat/lon/relative_alt"
        why = (
            "GLOBAL_POSITION_INT.lat, lon (1e-7 deg), relative_alt (mm above the vehicle's "
            "home), time_boot_ms: preferred to LOCAL_POSITION_NED, being placed on the earth"
        )
    elif mine["LOCAL_POSITION_NED"]:
        pairs, altitude = mine["LOCAL_POSITION_NED"], "origin"
        values = np.array([(m.x, m.y, m.z) for _, m in pairs], dtype=np.float64)
        name = "LOCAL_POSITION_NED.x/y/z"
        why = (
            "LOCAL_POSITION_NED.x, y, z (m from the EKF origin, taken as the mission's home), "
            "time_boot_ms: no GLOBAL_POSITION_INT with a position"
        )
    else:
        return None
    t = np.array([m.time_boot_ms for _, m in pairs], dtype=np.float64) / 1000.0
    at = np.array([o for o, _ in pairs], dtype=np.int64)
    return LoggedPosition(
        Series(name, t, np.asarray(values, dtype=np.float64), False, at), altitude, why
    )


def _identity(beats: list[Any], texts: list[str], mavutil: Any) -> tuple[str, str]:
    """(firmware, vehicle type) as STATUSTEXT and HEARTBEAT say them."""
    import re  # noqa: PLC0415

    firmware = next((t for t in texts if re.search(r"(Copter|APM|ArduPilot)\S* V\d", t)), "")
    if not beats:
        return firmware, ""
    enums = mavutil.mavlink.enums
    kind, autopilot = int(beats[-1].type), int(beats[-1].autopilot)
    names = [
        enums[e][v].name if v in enums.get(e, {}) else f"{e} {v}"
        for e, v in (("MAV_TYPE", kind), ("MAV_AUTOPILOT", autopilot))
    ]
    return firmware, ", ".join(names)


def _flight(p: Path, r: _Reader, counts: dict[str, int], mavutil: Any) -> FlightLog:
    read = {"path": str(p), "format": "tlog", "messages": counts}
    if not r.msgs["ATTITUDE"]:
        raise ReplayError(
            p,
            "ATTITUDE",
            f"no ATTITUDE messages, so no actual attitude; found: {_found(counts)}",
            read=read,
        )
    sysid, compid = _vehicle(r.msgs["ATTITUDE"])
    att_pairs = [
        (o, m)
        for o, m in r.msgs["ATTITUDE"]
        if (m.get_srcSystem(), m.get_srcComponent()) == (sysid, compid)
    ]
    att = [m for _, m in att_pairs]
    clock, receive_clock = _clock(att_pairs, r.size)
    t, att_offsets = clock.t, clock.at
    actual = Series(
        "ATTITUDE.roll/pitch/yaw",
        t,
        np.array([(m.roll, m.pitch, m.yaw) for m in att], dtype=np.float64),
        True,
        att_offsets,
    )
    rates = Series(
        "ATTITUDE.rollspeed/pitchspeed/yawspeed",
        t,
        np.array([(m.rollspeed, m.pitchspeed, m.yawspeed) for m in att], dtype=np.float64),
        False,
        att_offsets,
    )
    sources = {
        "vehicle": f"system {sysid}, component {compid} (the most ATTITUDE messages)",
        "attitude": "ATTITUDE.roll, pitch, yaw (rad)",
        "rates": "ATTITUDE.rollspeed, pitchspeed, yawspeed (rad/s, body rates)",
        "time": "time_boot_ms",
        "receive_clock": receive_clock,
    }
    desired = _desired(r, (sysid, compid), clock, sources, read)
    beats = [
        (o, m)
        for o, m in r.msgs["HEARTBEAT"]
        if (m.get_srcSystem(), m.get_srcComponent()) == (sysid, compid)
        and m.autopilot != AUTOPILOT_INVALID
    ]
    beat_t = clock.boot_times(
        np.array([m._timestamp for _, m in beats], dtype=np.float64),
        np.array([o for o, _ in beats], dtype=np.int64),
    )
    changes = [
        ModeChange(float(t), int(m.custom_mode), o) for t, (o, m) in zip(beat_t, beats, strict=True)
    ]
    modes = mode_spans(changes, clock.segments, mavutil.mode_mapping_acm, held=False)
    params = {
        str(m.param_id): float(m.param_value)
        for m in _from(r.msgs["PARAM_VALUE"], sysid)
        if math.isfinite(m.param_value)
    }
    texts = [str(m.text) for m in _from(r.msgs["STATUSTEXT"], sysid)]
    firmware, vehicle = _identity([m for _, m in beats], texts, mavutil)
    order = np.argsort(att_offsets, kind="stable")
    damage, notes = r.damage(att_offsets[order], t[order])
    c = r.conn
    positions = {
        name: np.asarray(c.offsets[c.name_to_id[name]], dtype=np.int64)
        for name in POSITION_MESSAGES
        if counts.get(name)
    }
    position = _position(r, (sysid, compid))
    sources["position"] = (
        "none (no GLOBAL_POSITION_INT with a position, no LOCAL_POSITION_NED)"
        if position is None
        else position.source
    )
    return FlightLog(
        path=p,
        format="tlog",
        size=r.size,
        attitude=actual,
        desired=desired,
        rates=rates,
        modes=modes,
        params=params,
        counts=counts,
        sources=sources,
        damage=damage,
        notes=notes,
        segments=clock.segments,
        firmware=firmware,
        vehicle=vehicle,
        positions=positions,
        position=position,
    )
