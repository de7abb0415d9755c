"""Synthetic flight logs for the tests and the benchmark, written with pymavlink's and the
mcap library's own writers.

- DataFlash (.bin): DataFlash is not MAVLink; its records are a 3-byte header and a
  struct-packed body laid out by FMT records. ``DataflashWriter`` builds the formats
  with pymavlink's ``DFFormat`` (which derives the struct layout from the FMT format
  characters) and packs records with pymavlink's own ``DFReader_binary.make_format_msgbuf``
  and ``make_msgbuf`` (the writer side of DFReader; they only read ``formats``).
- tlog: each message packed by the pymavlink MAVLink codec, after the 8-byte big-endian
  receive time in microseconds (low two bits: the link), as ``mavutil``'s logfile writer
  stores them.
- MCAP: a pass flown in-process (the paper's plant and PID as the vehicle, the ILSMC law
  as the companion, every sample through real pymavlink frames) into ``IterationLogWriter``,
  and the learning step done online as the pass runner does it.
"""

from __future__ import annotations

import math
import struct
import types
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray
from pymavlink import DFReader
from pymavlink.dialects.v20 import ardupilotmega

from solo_ilc.config import SoloConfig
from solo_ilc.control.ilsmc import IlsmcGains
from solo_ilc.control.inner_model import PaperCascadeModel
from solo_ilc.control.iteration import IlsmcLearner
from solo_ilc.control.pid import PidGains, PidMemory, pid_output
from solo_ilc.control.plant import AttitudePlant
from solo_ilc.link.quaternion import from_euler
from solo_ilc.log import Feedforward, IterationLogWriter, PassHeader, save_feedforward
from solo_ilc.mission import GeoPoint, MissionReference
from solo_ilc.mission.route import M_PER_DEG

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
FMT_TYPE = 0x80

# ArduCopter 4.x layouts (libraries/AP_AHRS/LogStructure.h, AP_Logger/LogStructure.h).
ATT_CENTIDEG = ("QccccCCCCB", "TimeUS,DesRoll,Roll,DesPitch,Pitch,DesYaw,Yaw,ErrRP,ErrYaw,AEKF")
ATT_FLOAT = ("QffffffB", "TimeUS,DesRoll,Roll,DesPitch,Pitch,DesYaw,Yaw,AEKF")  # 4.5+
# 4.6 and later (AC_AttitudeControl/LogStructure.h): ATT is written at 10 Hz whatever
# LOG_BITMASK says; the loop-rate attitude (ATTITUDE_FAST, or MED's 10 Hz) is ANG.
ANG = ("Qfffffff", "TimeUS,DesRoll,Roll,DesPitch,Pitch,DesYaw,Yaw,Dt")
ATT_HZ_46 = 10.0
RATE = ("Qffffffffffff", "TimeUS,RDes,R,ROut,PDes,P,POut,YDes,Y,YOut,ADes,A,AOut")
MODE = ("QMBB", "TimeUS,Mode,ModeNum,Rsn")
PARM = ("QNff", "TimeUS,Name,Value,Default")
MSG = ("QZ", "TimeUS,Message")
POS = ("QLLfff", "TimeUS,Lat,Lng,Alt,RelHomeAlt,RelOriginAlt")
# Copter 3.3 (the layouts of ../shared/logs' log171.bin): TimeMS, no AEKF; GPS's TimeMS is
# GPS time of week, not boot time.
ATT_33 = ("IccccCCCC", "TimeMS,DesRoll,Roll,DesPitch,Pitch,DesYaw,Yaw,ErrRP,ErrYaw")
RATE_33 = ("Iffffffffffff", "TimeMS,RDes,R,ROut,PDes,P,POut,YDes,Y,YOut,ADes,A,AOut")
MODE_33 = ("IMB", "TimeMS,Mode,ModeNum")
PARM_33 = ("Nf", "Name,Value")
MSG_33 = ("Z", "Message")
GPS_33 = ("BIHBcLLeeEefI", "Status,TimeMS,Week,NSats,HDop,Lat,Lng,RelAlt,Alt,Spd,GCrs,VZ,T")
# Copter 3.1: the pilot's desired roll and pitch (RollIn, PitchIn), the heading target
# (NavYaw; YawIn is the pilot's yaw rate), a MODE without time, a GPS timed as "Time".
ATT_31 = ("IccccCCC", "TimeMS,RollIn,Roll,PitchIn,Pitch,YawIn,Yaw,NavYaw")
MODE_31 = ("Mh", "Mode,ThrCrs")
GPS_31 = ("BIHBcLLeeEe", "Status,Time,Week,NSats,HDop,Lat,Lng,RelAlt,Alt,Spd,GCrs")
GPS_WEEK_MS = 388_800_000  # Thursday noon: GPS time of week, far from any boot time


class DataflashWriter:
    """A DataFlash log in memory: ``define`` a message, ``write`` records, ``data``."""

    def __init__(self) -> None:
        fmt_fmt = DFReader.DFFormat(FMT_TYPE, "FMT", 89, "BBnNZ", "Type,Length,Name,Format,Columns")
        self._holder = types.SimpleNamespace(formats={FMT_TYPE: fmt_fmt})
        self.formats: dict[str, Any] = {"FMT": fmt_fmt}
        self.data = bytearray(DFReader.DFReader_binary.make_format_msgbuf(self._holder, fmt_fmt))

    def define(self, name: str, layout: str, columns: str) -> None:
        fmt = DFReader.DFFormat(0x81 + len(self.formats) - 1, name, 0, layout, columns)
        fmt.len = struct.calcsize(fmt.msg_struct) + 3
        self.formats[name] = fmt
        self.data += DFReader.DFReader_binary.make_format_msgbuf(self._holder, fmt)

    def write(self, name: str, *values: Any) -> None:
        self.data += DFReader.DFReader_binary.make_msgbuf(
            self._holder, self.formats[name], list(values)
        )


@dataclass(frozen=True)
class Flight:
    """A flight as the vehicle saw it: per source sample, time since boot (s), desired and
    actual attitude (rad, continuous) and body rates (rad/s)."""

    t: FloatArray
    desired: FloatArray
    actual: FloatArray
    rates: FloatArray


@dataclass(frozen=True)
class Track:
    """Where a synthetic vehicle was, per sample: time since boot (s), latitude and
    longitude (deg), altitude above sea level (m) and north/east/down (m) from ``home``,
    the vehicle's home and its EKF origin."""

    t: FloatArray
    lat: FloatArray
    lon: FloatArray
    alt_amsl: FloatArray
    ned: FloatArray
    home: GeoPoint


def track_along(
    mission: MissionReference,
    t0: float,
    rate_hz: float,
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0),
    margin_s: float = 1.0,
) -> Track:
    """The mission's planned position plus ``offset`` (north, east, down m), its k = 0 at
    boot time ``t0``, sampled at ``rate_hz`` from ``margin_s`` before the pass to as long
    after it (holding the plan's ends), placed on the earth around the mission's home by
    the inverse of the flat-earth map its waypoints were placed with."""
    if mission.position is None or mission.home is None:
        raise ValueError(f"{mission.name} has no planned path")
    plan_t = np.arange(mission.n) * mission.dt
    s = np.arange(-margin_s, plan_t[-1] + margin_s, 1.0 / rate_hz)
    ned = np.column_stack(
        [np.interp(s, plan_t, mission.position[:, i]) for i in range(3)]
    ) + np.asarray(offset, dtype=np.float64)
    home = mission.home
    lat = home.lat + ned[:, 0] / M_PER_DEG
    lon = home.lon + ned[:, 1] / (M_PER_DEG * math.cos(math.radians(home.lat)))
    return Track(t0 + s, lat, lon, home.alt_amsl - ned[:, 2], ned, home)


def simulated_flight(
    duration: float,
    rate_hz: float,
    *,
    start: float = 5.0,
    wn: float = 12.0,
    zeta: float = 0.9,
    yaw_rate: float = math.radians(40.0),
    offsets: FloatArray | None = None,
) -> Flight:
    """Roll and pitch sines and a yaw turn that crosses 180 deg (or, with ``offsets``, those
    targets (M, 3) rad, one per sample at ``rate_hz``, held between samples, about a
    heading of 150 deg), tracked by a second-order closed loop
    x'' = wn^2 (x_d - x) - 2 zeta wn x', sampled at ``rate_hz`` from ``start`` s after boot.
    Integrated at 1 kHz, then sampled."""
    fine = 1000.0
    step = round(fine / rate_hz)
    n = round(duration * fine) + 1
    tf = start + np.arange(n) / fine
    s = tf - start
    if offsets is None:
        des = np.column_stack(
            (
                np.radians(8.0) * np.sin(2 * math.pi * 0.4 * s),
                np.radians(6.0) * np.sin(2 * math.pi * 0.25 * s + 0.7),
                math.radians(150.0) + yaw_rate * s,
            )
        )
    else:
        held = np.repeat(offsets, step, axis=0)
        des = np.zeros((n, 3))
        des[: min(n, held.shape[0])] = held[:n]
        des[:, 2] += math.radians(150.0)
    x = np.zeros((n, 3))
    v = np.zeros((n, 3))
    x[0] = des[0]
    h = 1.0 / fine
    for k in range(n - 1):
        a = wn * wn * (des[k] - x[k]) - 2 * zeta * wn * v[k]
        v[k + 1] = v[k] + h * a
        x[k + 1] = x[k] + h * v[k + 1]
    i = np.arange(0, n, step)
    return Flight(tf[i], des[i], x[i], v[i])


def _wrap360(deg: FloatArray) -> FloatArray:
    return np.mod(deg, 360.0)


Layout = Literal["4", "4.5", "4.6", "3.3", "3.1"]
_LAYOUTS: dict[str, dict[str, tuple[str, str]]] = {
    "4": {"MSG": MSG, "PARM": PARM, "MODE": MODE, "ATT": ATT_CENTIDEG, "RATE": RATE, "POS": POS},
    "4.5": {"MSG": MSG, "PARM": PARM, "MODE": MODE, "ATT": ATT_FLOAT, "RATE": RATE, "POS": POS},
    "4.6": {
        "MSG": MSG, "PARM": PARM, "MODE": MODE, "ATT": ATT_FLOAT, "ANG": ANG, "RATE": RATE,
        "POS": POS,
    },
    "3.3": {
        "MSG": MSG_33, "PARM": PARM_33, "MODE": MODE_33, "ATT": ATT_33, "RATE": RATE_33,
        "GPS": GPS_33,
    },
    "3.1": {"MSG": MSG_33, "PARM": PARM_33, "MODE": MODE_31, "ATT": ATT_31, "GPS": GPS_31},
}  # fmt: skip
_FIRMWARE = {
    "4": "ArduCopter V4.0.7", "4.5": "ArduCopter V4.5.7", "4.6": "ArduCopter V4.7.0-dev",
    "3.3": "APM:Copter V3.3",
}  # fmt: skip


def _stamp(layout: str, t: float) -> tuple[int, ...]:
    """A record's leading time field: TimeUS, TimeMS, or none (Copter 3.1's MODE)."""
    return (round(t * 1e6),) if layout.startswith("4") else (round(t * 1e3),)


def _att_row(layout: str, d: FloatArray, a: FloatArray) -> list[Any]:
    """ATT's fields after the time, from desired and actual attitude (deg, yaw in 0..360)."""
    if layout in ("4.5", "4.6"):
        return [d[0], a[0], d[1], a[1], d[2], a[2], 1]
    c = [int(v) for v in np.round(np.array([d[0], a[0], d[1], a[1], d[2], a[2]]) * 100)]
    c[4], c[5] = c[4] % 36000, c[5] % 36000
    if layout == "3.1":  # RollIn, Roll, PitchIn, Pitch, YawIn (a rate: 0), Yaw, NavYaw
        return [c[0], c[1], c[2], c[3], 0, c[5], c[4]]
    return [*c, 0, 0] + ([1] if layout == "4" else [])


def _records(
    w: DataflashWriter,
    layout: str,
    flight: Flight,
    k: int,
    pending: list[tuple[float, int]],
    rate: bool,
) -> None:
    """The records of source sample k: MODE changes due by then, GPS once a second, ATT,
    RATE."""
    t = float(flight.t[k])
    while pending and pending[0][0] <= t + 1e-9:
        t_mode, number = pending.pop(0)
        if layout == "3.1":
            w.write("MODE", number, 0)
        else:
            w.write(
                "MODE", *_stamp(layout, t_mode), number, number, *([1] if layout[0] == "4" else [])
            )
    if "GPS" in _LAYOUTS[layout] and k % 10 == 0:
        week_ms = GPS_WEEK_MS + round(t * 1e3)
        # fix 3D, 9 satellites, HDop 0.8 (centi); position and speed raw zeros
        fields = [3, week_ms, 1850, 9, 80, 0, 0, 0, 0, 0, 0]
        w.write("GPS", *fields, *([0.0, 0] if layout == "3.3" else []))
    des = np.degrees(flight.desired[k])
    act = np.degrees(flight.actual[k])
    des[2], act[2] = des[2] % 360.0, act[2] % 360.0
    if layout == "4.6":  # ANG every sample, ATT at 10 Hz (the first sample of each tenth)
        dt = float(flight.t[1] - flight.t[0]) if flight.t.shape[0] > 1 else 0.0
        w.write("ANG", *_stamp(layout, t), des[0], act[0], des[1], act[1], des[2], act[2], dt)
        tenth = math.floor(t * ATT_HZ_46 + 1e-9)
        if k == 0 or tenth != math.floor(float(flight.t[k - 1]) * ATT_HZ_46 + 1e-9):
            w.write("ATT", *_stamp(layout, t), *_att_row(layout, des, act))
    else:
        w.write("ATT", *_stamp(layout, t), *_att_row(layout, des, act))
    if rate and "RATE" in _LAYOUTS[layout]:
        r = np.degrees(flight.rates[k])
        us = _stamp(layout, t + 50e-6)
        w.write("RATE", *us, 0.0, r[0], 0.0, 0.0, r[1], 0.0, 0.0, r[2], 0.0, 0.0, 0.0, 0.0)


def _due(track: Track, flight: Flight, k: int) -> list[int]:
    """The track samples logged with the flight's sample k: timed after sample k - 1's
    time, up to k's (so a wrapped log stores each with the records of its time)."""
    after = -math.inf if k == 0 else float(flight.t[k - 1])
    return [int(i) for i in np.flatnonzero((track.t > after) & (track.t <= flight.t[k]))]


def _position_record(w: DataflashWriter, layout: str, track: Track, i: int) -> None:
    """Track sample i as the layout logs position: POS (4.x; Lat/Lng 'L', 1e-7 deg
    integers), else a GPS 3D fix (Copter 3.x: altitudes in cm, 3.3's T its boot time)."""
    t = float(track.t[i])
    lat, lon = round(track.lat[i] * 1e7), round(track.lon[i] * 1e7)
    alt, rel = float(track.alt_amsl[i]), float(-track.ned[i, 2])
    if layout.startswith("4"):
        w.write("POS", *_stamp(layout, t), lat, lon, alt, rel, rel)
        return
    cm = [round(rel * 100), round(alt * 100), 0, 0]
    fields = [3, GPS_WEEK_MS + round(t * 1e3), 1850, 9, 80, lat, lon, *cm]
    w.write("GPS", *fields, *([0.0, round(t * 1e3)] if layout == "3.3" else []))


def write_bin(
    path: str | Path,
    flight: Flight,
    *,
    track: Track | None = None,
    modes: Iterable[tuple[float, int]] = (),
    params: Mapping[str, float] | None = None,
    float_att: bool = False,
    rate: bool = True,
    layout: Layout = "4",
    wrap_at: float | None = None,
) -> Path:
    """A DataFlash log of ``flight``: MSG, PARM, MODE, ATT and RATE (and GPS, timed by GPS
    week time, in the 3.x layouts), in time order. ``layout``: 4.0-4.4 (centidegree ints,
    TimeUS), 4.5 (floats; or ``float_att``), 4.6 and later (the flight in ANG, ATT at its
    10 Hz only), 3.3 (TimeMS), 3.1 (TimeMS, RollIn/PitchIn/
    NavYaw, a MODE without time, no RATE). ``wrap_at``: stored as a circular log's copy
    is, the records from that time on first, then the older ones (the clock jumps back).
    ``track``: where the vehicle was, each sample stored with the attitude records of its
    time (POS in 4.x, GPS fixes in 3.x; none after the last attitude)."""
    lay = "4.5" if float_att else layout
    w = DataflashWriter()
    for name, (fmt, cols) in _LAYOUTS[lay].items():
        w.define(name, fmt, cols)
    head = _stamp(lay, 0.0) if lay.startswith("4") else ()
    w.write("MSG", *head, f"{_FIRMWARE.get(lay, 'ArduCopter V3.1.5')} (synthetic)".encode())
    for name, value in (params or {}).items():
        extra = [float(value)] if lay.startswith("4") else []
        w.write("PARM", *head, name.encode(), float(value), *extra)
    order = list(range(flight.t.shape[0]))
    if wrap_at is not None:
        order = [k for k in order if flight.t[k] >= wrap_at] + [
            k for k in order if flight.t[k] < wrap_at
        ]
    pending = sorted(modes)
    for k in order:
        # a mode change is stored with the records of its time (in a wrapped log too)
        due = [
            m for m in pending if m[0] <= flight.t[k] + 1e-9 and (k == 0 or m[0] > flight.t[k - 1])
        ]
        if track is not None:
            for i in _due(track, flight, k):
                _position_record(w, lay, track, i)
        _records(w, lay, flight, k, due, rate)
    p = Path(path)
    p.write_bytes(bytes(w.data))
    return p


class TlogWriter:
    """A tlog in memory: messages packed by pymavlink, each after its receive time."""

    def __init__(self, sysid: int = 1, compid: int = 1) -> None:
        self.mav = ardupilotmega.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self.data = bytearray()

    def write(self, msg: Any, receive_time: float) -> None:
        usec = int(receive_time * 1e6) & ~3
        self.data += struct.pack(">Q", usec) + bytes(msg.pack(self.mav))


PositionMessage = Literal["GLOBAL_POSITION_INT", "LOCAL_POSITION_NED"]


def _tlog_position(
    w: TlogWriter, track: Track, i: int, message: PositionMessage, recv: float
) -> None:
    ms = round(float(track.t[i]) * 1000)
    n, e, d = (float(v) for v in track.ned[i])
    if message == "LOCAL_POSITION_NED":
        w.write(w.mav.local_position_ned_encode(ms, n, e, d, 0.0, 0.0, 0.0), recv)
        return
    lat, lon = round(track.lat[i] * 1e7), round(track.lon[i] * 1e7)
    alt_mm, rel_mm = round(track.alt_amsl[i] * 1000), round(-d * 1000)
    w.write(w.mav.global_position_int_encode(ms, lat, lon, alt_mm, rel_mm, 0, 0, 0, 0), recv)


def _tlog_flight(
    w: TlogWriter,
    flight: Flight,
    desired: str | None,
    modes: Iterable[tuple[float, int]],
    wall0: float,
    latency: float,
    track: tuple[Track, PositionMessage] | None = None,
) -> None:
    m = w.mav
    mode_list = sorted(modes)
    next_beat = float(flight.t[0])
    for k in range(flight.t.shape[0]):
        t = float(flight.t[k])
        ms = round(t * 1000)
        recv = wall0 + ms / 1000 + latency
        if track is not None:
            for i in _due(track[0], flight, k):
                _tlog_position(w, track[0], i, track[1], recv + 0.0002)
        if t >= next_beat:
            mode = next((n for tm, n in reversed(mode_list) if tm <= t), 0)
            w.write(m.heartbeat_encode(2, 3, 217, mode, 4, 3), recv)
            next_beat += 1.0
        x, r, d = flight.actual[k], flight.rates[k], flight.desired[k]
        yaw = math.remainder(float(x[2]), 2 * math.pi)
        w.write(m.attitude_encode(ms, x[0], x[1], yaw, r[0], r[1], r[2]), recv)
        if desired == "ATTITUDE_TARGET":
            q = list(from_euler(float(d[0]), float(d[1]), float(d[2])))
            w.write(m.attitude_target_encode(ms, 0, q, 0.0, 0.0, 0.0, 0.5), recv + 0.0001)
        elif desired == "NAV_CONTROLLER_OUTPUT":
            dd = np.degrees(d)
            bearing = int(math.fmod(dd[2], 360.0))  # ArduCopter: int16 of the float, truncated
            msg = m.nav_controller_output_encode(dd[0], dd[1], bearing, 0, 0, 0.0, 0.0, 0.0)
            w.write(msg, recv + 0.0001)


def write_tlog(
    path: str | Path,
    flight: Flight | Sequence[Flight],
    *,
    desired: str | None = "ATTITUDE_TARGET",
    modes: Iterable[tuple[float, int]] = (),
    params: Mapping[str, float] | None = None,
    wall0: float = 1.7e9,
    latency: float = 0.004,
    reboot_s: float = 20.0,
    track: Track | Sequence[Track] | None = None,
    position: PositionMessage = "GLOBAL_POSITION_INT",
) -> Path:
    """A tlog of ``flight`` as a ground station records it: HEARTBEAT at 1 Hz (custom_mode
    from ``modes``), ATTITUDE and the ``desired`` message (ATTITUDE_TARGET,
    NAV_CONTROLLER_OUTPUT or None) per sample, PARAM_VALUE once; received ``latency`` s
    after the vehicle's time, on a wall clock starting at ``wall0``. Several flights are
    boots of the vehicle, one after the other, the log open across the reboots: each
    flight's times are since its own boot, the wall clock runs on (``reboot_s`` between
    one boot's last message and the next's first), ``modes`` apply to every boot. ``track``:
    where the vehicle was (one for every boot, or one per boot), as ``position`` messages
    sent with the ATTITUDE of their time (none after the last)."""
    w = TlogWriter()
    flights = [flight] if isinstance(flight, Flight) else list(flight)
    mode_list = sorted(modes)
    for name, value in (params or {}).items():
        w.write(w.mav.param_value_encode(name.encode(), value, 9, 1, 0), wall0 + flights[0].t[0])
    tracks = [track] * len(flights) if track is None or isinstance(track, Track) else track
    end: float | None = None
    for f, tr in zip(flights, tracks, strict=True):
        if end is not None:
            wall0 = end + reboot_s - float(f.t[0])
        _tlog_flight(
            w, f, desired, mode_list, wall0, latency, None if tr is None else (tr, position)
        )
        end = wall0 + float(f.t[-1])
    p = Path(path)
    p.write_bytes(bytes(w.data))
    return p


def paper_learner(
    mission: MissionReference, config: SoloConfig, inertia_scale: float = 1.2
) -> IlsmcLearner:
    """ILSMC over the paper's cascade as ``fly_logged_pass`` flies it: the config's PID,
    an inertia estimate ``inertia_scale`` times the true one (eq. (64)), gains gentle
    enough for dt = 0.02 s (c = 20, 20, 10; mu = 10; lambda = 0.9), 20 deg lean limit."""
    il = config.inner_loop
    i = config.vehicle.inertia
    s = inertia_scale
    model = PaperCascadeModel(
        PidGains(il.kp, il.ki, il.kd), (s * i[0], s * i[1], s * i[2]), mission.dt
    )
    return IlsmcLearner(
        gains=IlsmcGains(c=(20.0, 20.0, 10.0), mu=10.0, lam=0.9),
        model=model,
        reference=mission.reference,
        u_ilc_limit=math.radians(30),
        lean_limit=math.radians(20),
    )


@dataclass
class LoggedPass:
    """A pass flown by ``fly_logged_pass``: its log, and what the law saw (x1, x2, valid on
    the pass grid) so the online learning step can be checked against replay."""

    path: Path
    x1: FloatArray
    x2: FloatArray
    valid: BoolArray


def fly_logged_pass(
    path: Path,
    mission: MissionReference,
    learner: IlsmcLearner,
    feedforward: Feedforward,
    config: SoloConfig,
    *,
    drop: frozenset[int] = frozenset(),
    stop_after: int | None = None,
    crash: bool = False,
    boot_ms: int = 60_000,
    target_delay_ms: Mapping[int, int] | None = None,
) -> LoggedPass:
    """Fly pass ``feedforward.iteration`` against the paper's plant and PID (``config``'s
    vehicle and inner loop), logging every sample through real pymavlink frames. Samples
    in ``drop`` are lost; ``stop_after`` ends the pass early: aborted (the pilot took over),
    or with ``crash`` the log left open as a killed process leaves it. ``target_delay_ms``
    (by sample): the vehicle's TIMESYNC answer to the probe fly sends with each target
    says it arrived this late (logged as fly logs it; the plant still gets it at once)."""
    dt = mission.dt
    vehicle = ardupilotmega.MAVLink(None, srcSystem=1, srcComponent=1)
    gcs = ardupilotmega.MAVLink(None, srcSystem=255, srcComponent=191)
    rx = ardupilotmega.MAVLink(None)
    il = config.inner_loop
    gains = PidGains(il.kp, il.ki, il.kd)
    plant = AttitudePlant(config.vehicle.inertia, dt)
    j = feedforward.iteration
    header = PassHeader(
        run="synthetic",
        iteration=j,
        mission=mission,
        learner=learner,
        feedforward=feedforward,
        config={"controller": {"dt": dt}},
        vehicle={"sysid": 1},
    )
    n = mission.n
    x1s, x2s = np.full((n, 3), np.nan), np.full((n, 3), np.nan)
    valid = np.zeros(n, dtype=np.bool_)
    start = mission.reference.x1d[0]
    x1 = (float(start[0]), float(start[1]), float(start[2]))
    x2 = (0.0, 0.0, 0.0)
    u_hold = x1
    mem = PidMemory()
    step_ms = round(dt * 1000)
    log = IterationLogWriter(path, header, now=boot_ms / 1000)
    law = learner.law()
    log.event("pass_start", f"pass {j} starts", boot_ms / 1000, time_boot_ms=boot_ms, k=0)
    for k in range(n if stop_after is None else stop_after):
        t_ms = boot_ms + k * step_ms
        now = t_ms / 1000
        if k not in drop:
            yaw = math.remainder(x1[2], 2 * math.pi)
            att = vehicle.attitude_encode(t_ms, x1[0], x1[1], yaw, *x2)
            msg = rx.parse_char(bytes(att.pack(vehicle)))
            m1 = (msg.roll, msg.pitch, msg.yaw)
            m2 = (msg.rollspeed, msg.pitchspeed, msg.yawspeed)
            s = law.step(k, m1, m2)
            out = gcs.set_attitude_target_encode(
                t_ms, 1, 1, 0b111, list(from_euler(*s.u_hat)), 0, 0, 0, 0.5
            )
            out.pack(gcs)
            log.mavlink("in", msg, now)
            log.mavlink("out", out, now)
            if target_delay_ms is not None:  # the answer to fly's probe: ts1 the sample's
                arrived_ns = (t_ms + target_delay_ms.get(k, 0)) * 1_000_000
                answer = vehicle.timesync_encode(arrived_ns, t_ms * 1_000_000)
                log.mavlink("in", rx.parse_char(bytes(answer.pack(vehicle))), now)
            log.sample(s, m1, m2, time_boot_ms=t_ms, thrust=0.5, now=now)
            x1s[k], x2s[k], valid[k] = m1, m2, True
            u_hold = s.u_hat
        # the vehicle holds the last target through a lost sample, as ArduCopter does
        e_hat = (
            u_hold[0] - x1[0],
            u_hold[1] - x1[1],
            math.remainder(u_hold[2] - x1[2], 2 * math.pi),
        )
        mem_next = mem.advance(e_hat)
        x1, x2 = plant.step(x1, x2, pid_output(gains, mem, e_hat, dt), (0.0, 0.0, 0.0))
        mem = mem_next
    if crash:
        return LoggedPass(path, x1s, x2s, valid)
    flown = n if stop_after is None else stop_after
    end_ms = boot_ms + flown * step_ms
    log.event("pass_stop", f"pass {j} ends", end_ms / 1000, time_boot_ms=end_ms, k=flown - 1)
    if stop_after is None:
        log.finish("completed", "all samples flown")
    else:
        log.event("mode_change", "the pilot switched to LOITER", end_ms / 1000, k=flown - 1)
        log.finish("aborted", "mode change to LOITER (pilot takeover)")
    log.close()
    return LoggedPass(path, x1s, x2s, valid)


def fly_logged_run(
    run_dir: Path,
    mission: MissionReference,
    learner: IlsmcLearner,
    config: SoloConfig,
    passes: int,
    *,
    drop: frozenset[int] = frozenset(),
    target_delay_ms: Mapping[int, int] | None = None,
) -> list[LoggedPass]:
    """``passes`` passes into ``run_dir`` as the pass runner keeps a run: pass j's log
    ``iter-NNNN.mcap`` flies ``feedforward-NNNN.npz``; after each pass the learner learns
    online from what the law saw (with ``target_delay_ms``, at the samples the log's
    TIMESYNC answers say each target arrived, as fly learns), and the next feedforward is
    stored."""
    from solo_ilc.log import controller_digest, read_iteration_log  # noqa: PLC0415
    from solo_ilc.log.learning_record import learning_gain_record  # noqa: PLC0415

    digest = controller_digest(learner)
    ff = Feedforward.zeros(mission.reference, mission.digest, controller_sha256=digest)
    save_feedforward(run_dir, ff)
    flown = []
    for j in range(passes):
        p = fly_logged_pass(
            run_dir / f"iter-{j:04d}.mcap", mission, learner, ff, config, drop=drop,
            target_delay_ms=target_delay_ms,
        )  # fmt: skip
        flown.append(p)
        delay = None if target_delay_ms is None else read_iteration_log(p.path).learning_delay()
        u, S = learner.next_feedforward(p.x1, p.x2, p.valid, delay)
        meta = {"learning_gain": learning_gain_record(learner, S)}  # as fly records it
        learner.u_ilc, learner.S_previous = u, S
        learner.iteration += 1
        ff = Feedforward(
            learner.iteration,
            mission.dt,
            learner.u_ilc,
            mission.digest,
            digest,
            source_log=p.path.name,
            S=S,
            meta=meta,
        )
        save_feedforward(run_dir, ff)
    return flown
