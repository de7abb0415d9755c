"""The parameter table: ArduCopter names and defaults, plus the simulator's own SIM_*.

Defaults are ArduCopter 4's with the 3DR Solo's frame file on top
(Tools/Frame_params/Solo_Copter-4.param in ArduPilot). The stock Solo firmware (3.3-dev)
names some of them differently (STB_RLL_P, RATE_RLL_P ...) and lacks others (ATC_INPUT_TC,
GUID_*): a parameter it lacks still drives the simulator but is not on its wire. The
simulated loop is ArduCopter 4's in both profiles; only the names differ.

Values are held as float, and as ArduPilot does, integer types are cast on set.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink

INT8 = mavlink.MAV_PARAM_TYPE_INT8
INT16 = mavlink.MAV_PARAM_TYPE_INT16
INT32 = mavlink.MAV_PARAM_TYPE_INT32
REAL32 = mavlink.MAV_PARAM_TYPE_REAL32
_INT_RANGE = {INT8: (-128, 127), INT16: (-32768, 32767), INT32: (-(2**31), 2**31 - 1)}

ABSENT = ""  # a name_33 of ABSENT: the stock Solo firmware has no such parameter


@dataclass(frozen=True)
class ParamSpec:
    name: str  # ArduCopter 4 name; also the key the simulator reads it by
    default: float
    ptype: int = REAL32
    lo: float = -math.inf
    hi: float = math.inf
    name_33: str | None = None  # None: same name on 3.3; ABSENT: not on 3.3
    read_only: bool = False
    doc: str = ""

    def wire_name(self, firmware: str) -> str | None:
        if firmware != "solo-3.3" or self.name_33 is None:
            return self.name
        return self.name_33 or None


def _axis_gains() -> list[ParamSpec]:
    # (4.x axis, 3.3 axis, angle P, rate P, I, D, IMAX, FLTE, FLTD)
    solo = (
        ("RLL", "RLL", 9.5, 0.091, 0.091, 0.0065, 0.666, 0.0, 20.0),
        ("PIT", "PIT", 8.0, 0.103, 0.103, 0.0088, 0.666, 0.0, 20.0),
        ("YAW", "YAW", 7.0, 0.5949, 0.0594, 0.0, 0.222, 7.6, 0.0),
    )
    out: list[ParamSpec] = []
    for ax, ax33, ang_p, p, i, d, imax, flte, fltd in solo:
        out += [
            ParamSpec(f"ATC_ANG_{ax}_P", ang_p, lo=0, name_33=f"STB_{ax33}_P"),
            ParamSpec(f"ATC_RAT_{ax}_P", p, lo=0, name_33=f"RATE_{ax33}_P"),
            ParamSpec(f"ATC_RAT_{ax}_I", i, lo=0, name_33=f"RATE_{ax33}_I"),
            ParamSpec(f"ATC_RAT_{ax}_D", d, lo=0, name_33=f"RATE_{ax33}_D"),
            ParamSpec(f"ATC_RAT_{ax}_IMAX", imax, lo=0, hi=1, name_33=f"RATE_{ax33}_IMAX"),
            ParamSpec(f"ATC_RAT_{ax}_FF", 0.0, lo=0, name_33=ABSENT),
            ParamSpec(f"ATC_RAT_{ax}_FLTT", 20.0, lo=0, name_33=ABSENT, doc="Hz, 0 = off"),
            ParamSpec(f"ATC_RAT_{ax}_FLTE", flte, lo=0, name_33=ABSENT, doc="Hz, 0 = off"),
            ParamSpec(f"ATC_RAT_{ax}_FLTD", fltd, lo=0, name_33=ABSENT, doc="Hz, 0 = off"),
        ]
    return out


def _sim_pid(
    kp: tuple[float, float, float], ki: tuple[float, float, float], kd: tuple[float, float, float]
) -> list[ParamSpec]:
    out: list[ParamSpec] = []
    for i, ax in enumerate(("RLL", "PIT", "YAW")):
        out += [
            ParamSpec(f"SIM_PID_{ax}_P", kp[i], lo=0, doc="eq. (53) Kp, N m/rad"),
            ParamSpec(f"SIM_PID_{ax}_I", ki[i], lo=0, doc="eq. (53) Ki, N m/(rad s)"),
            ParamSpec(f"SIM_PID_{ax}_D", kd[i], lo=0, doc="eq. (53) Kd, N m s/rad"),
        ]
    return out


def param_table(
    *,
    sysid: int,
    sim_dt: float,
    pid: tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]],
    hover_throttle: float,
    lockstep: bool,
    speedup: float,
    inner_loop: int,
) -> list[ParamSpec]:
    """Every parameter, in the order PARAM_REQUEST_LIST sends them."""
    table = [
        ParamSpec(
            "SYSID_THISMAV",
            sysid,
            INT16,
            1,
            255,
            read_only=True,
            doc="set with --sysid; ArduPilot applies it after a reboot",
        ),
        ParamSpec("SYSID_MYGCS", 255, INT16, 1, 255),
        ParamSpec("FRAME_CLASS", 1, INT8, name_33=ABSENT, read_only=True),
        ParamSpec("FRAME_TYPE", 1, INT8, name_33=ABSENT, read_only=True),
        ParamSpec(
            "SCHED_LOOP_RATE",
            400,
            INT16,
            50,
            2000,
            name_33=ABSENT,
            doc="Hz of the arducopter inner loop",
        ),
        ParamSpec("ANGLE_MAX", 2000, INT16, 1000, 8000, doc="centidegrees"),
        ParamSpec("ATC_INPUT_TC", 0.25, lo=0, hi=1, name_33=ABSENT, doc="s"),
        ParamSpec("ATC_RATE_FF_ENAB", 1, INT8, 0, 1),
        ParamSpec(
            "ATC_ACCEL_R_MAX",
            36000,
            lo=0,
            hi=180000,
            name_33="ATC_ACCEL_RP_MAX",
            doc="centideg/s^2",
        ),
        ParamSpec("ATC_ACCEL_P_MAX", 36000, lo=0, hi=180000, name_33=ABSENT, doc="centideg/s^2"),
        ParamSpec("ATC_ACCEL_Y_MAX", 7000, lo=0, hi=72000, doc="centideg/s^2"),
        ParamSpec("ATC_RATE_R_MAX", 0, lo=0, hi=1080, name_33=ABSENT, doc="deg/s, 0 = none"),
        ParamSpec("ATC_RATE_P_MAX", 0, lo=0, hi=1080, name_33=ABSENT, doc="deg/s, 0 = none"),
        ParamSpec("ATC_RATE_Y_MAX", 0, lo=0, hi=1080, name_33=ABSENT, doc="deg/s, 0 = none"),
        *_axis_gains(),
        ParamSpec(
            "GUID_TIMEOUT",
            3.0,
            lo=0.1,
            hi=5,
            name_33=ABSENT,
            doc="s without an attitude target before GUIDED levels out",
        ),
        ParamSpec(
            "GUID_OPTIONS",
            0,
            INT32,
            0,
            2**31 - 1,
            name_33=ABSENT,
            doc="bit 3 (8): SET_ATTITUDE_TARGET thrust is collective, not climb rate",
        ),
        ParamSpec(
            "DISARM_DELAY", 10, INT8, 0, 127, name_33=ABSENT, doc="s landed before auto-disarm"
        ),
        ParamSpec(
            "MOT_THST_HOVER", hover_throttle, lo=0.125, hi=0.6875, name_33=ABSENT, read_only=True
        ),
        ParamSpec("PILOT_SPEED_UP", 133, INT16, 50, 500, name_33="PILOT_VELZ_MAX"),
        ParamSpec("PILOT_TKOFF_ALT", 214, lo=0, hi=1000),
        ParamSpec("WPNAV_SPEED", 300, lo=20, hi=2000, doc="cm/s"),
        ParamSpec("WPNAV_SPEED_UP", 320, lo=10, hi=1000, doc="cm/s"),
        ParamSpec("WPNAV_SPEED_DN", 240, lo=10, hi=500, doc="cm/s"),
        ParamSpec("WPNAV_RADIUS", 200, lo=5, hi=1000, doc="cm"),
        ParamSpec("WPNAV_ACCEL", 250, lo=50, hi=500, doc="cm/s^2"),
        ParamSpec("WP_YAW_BEHAVIOR", 3, INT8, 0, 3, doc="0 = never face the next waypoint"),
        ParamSpec("LOIT_ANG_MAX", 30, lo=0, hi=45, name_33=ABSENT, doc="deg"),
        ParamSpec("PSC_POSXY_P", 1.0, lo=0, name_33="POS_XY_P"),
        ParamSpec("PSC_VELXY_P", 1.41, lo=0, name_33="VEL_XY_P"),
        ParamSpec("PSC_VELXY_I", 0.51, lo=0, name_33="VEL_XY_I"),
        ParamSpec("PSC_POSZ_P", 1.0, lo=0, name_33="POS_Z_P"),
        ParamSpec("PSC_VELZ_P", 5.0, lo=0, name_33="VEL_Z_P"),
        ParamSpec("RTL_ALT", 4500, lo=0, hi=300000, doc="cm"),
        ParamSpec("RTL_CLIMB_MIN", 1000, lo=0, hi=3000, doc="cm"),
        ParamSpec("RTL_SPEED", 800, lo=0, hi=2000, doc="cm/s, 0 = WPNAV_SPEED"),
        ParamSpec("RTL_LOIT_TIME", 5000, INT32, 0, 60000, doc="ms"),
        ParamSpec("LAND_SPEED", 45, INT16, 30, 200, doc="cm/s"),
        ParamSpec("LAND_SPEED_HIGH", 220, INT16, 0, 500, name_33=ABSENT, doc="cm/s"),
        ParamSpec("LAND_ALT_LOW", 600, INT16, 100, 10000, name_33=ABSENT, doc="cm"),
        ParamSpec(
            "SIM_INNER_LOOP",
            inner_loop,
            INT8,
            0,
            1,
            doc="0 = the paper's PID (53) at SIM_DT; 1 = ArduCopter's cascade",
        ),
        ParamSpec("SIM_DT", sim_dt, lo=0.001, hi=0.1, doc="s, the paper loop's sample time"),
        *_sim_pid(*pid),
        ParamSpec("SIM_LOCKSTEP", 1 if lockstep else 0, INT8, 0, 1, read_only=True),
        # docs/link.md's SIM_LOCKSTEP_WAIT: a param_id holds 16 characters. 2 s: a busy
        # laptop (two lockstep runs on two cores, a formation's three simulators on one
        # service) stalls its service for a few hundred ms now and then; waited 0.25 s,
        # such a stall let the vehicle fly on without targets and cost a pass
        ParamSpec(
            "SIM_LSTEP_WAIT",
            2.0,
            lo=0.0,
            hi=10.0,
            doc="wall s to wait for the answer to a sample",
        ),
        ParamSpec(
            "SIM_LSTEP_IDLE",
            0.002,
            lo=0.0,
            hi=1.0,
            doc="wall s per sample while no client answers",
        ),
        ParamSpec(
            "SIM_SPEEDUP",
            speedup,
            lo=0.01,
            hi=1000.0,
            doc="real-time clock: vehicle seconds per wall second",
        ),
    ]
    names = [n for p in table for n in (p.name, p.name_33) if n]
    assert len({p.name for p in table}) == len(table), "duplicate parameter name"
    assert all(len(n) <= 16 for n in names), "PARAM_VALUE.param_id holds 16 characters"
    return table


class ParamError(ValueError):
    """A parameter set was refused; the message says why."""


class ParamStore:
    """Parameter values by ArduCopter 4 name, and the firmware's view of them on the wire."""

    def __init__(self, table: Iterable[ParamSpec], firmware: str) -> None:
        self._specs = {p.name: p for p in table}
        self._values = {p.name: float(p.default) for p in self._specs.values()}
        self._wire: list[tuple[str, ParamSpec]] = []
        for p in self._specs.values():
            wire = p.wire_name(firmware)
            if wire is not None:
                self._wire.append((wire, p))
        self._by_wire = {w: p for w, p in self._wire}
        self._index = {w: i for i, (w, _) in enumerate(self._wire)}
        self._listeners: list[Callable[[str, float], str | None]] = []

    def __getitem__(self, name: str) -> float:
        return self._values[name]

    def __contains__(self, name: str) -> bool:
        return name in self._specs

    def spec(self, name: str) -> ParamSpec:
        return self._specs[name]

    def as_dict(self) -> dict[str, float]:
        """Every value by name (a copy)."""
        return dict(self._values)

    @property
    def count(self) -> int:
        return len(self._wire)

    def wire(self, index: int) -> tuple[str, ParamSpec]:
        return self._wire[index]

    def lookup_wire(self, wire_name: str) -> tuple[int, ParamSpec] | None:
        p = self._by_wire.get(wire_name)
        return None if p is None else (self._index[wire_name], p)

    def add_listener(self, listener: Callable[[str, float], str | None]) -> None:
        """``listener(name, value)`` returns a reason to refuse the change, or None."""
        self._listeners.append(listener)

    def coerce(self, name: str, value: float) -> float:
        p = self._specs[name]
        if not math.isfinite(value):
            raise ParamError(f"{name}: value must be finite")
        if p.ptype in _INT_RANGE:
            lo, hi = _INT_RANGE[p.ptype]
            value = float(max(lo, min(hi, int(value))))
        if not p.lo <= value <= p.hi:
            raise ParamError(f"{name}: {value:g} outside [{p.lo:g}, {p.hi:g}]")
        return value

    def set(self, name: str, value: float, *, force: bool = False) -> float:
        """Set by ArduCopter 4 name; ``force`` is for the simulator's own start-up values."""
        p = self._specs.get(name)
        if p is None:
            raise ParamError(f"{name}: no such parameter")
        if p.read_only and not force:
            raise ParamError(f"{name}: read-only")
        value = self.coerce(name, value)
        for listener in self._listeners:
            reason = listener(name, value)
            if reason is not None:
                raise ParamError(f"{name}: {reason}")
        self._values[name] = value
        return value
