"""What a compiled mission hands to the pass runner: the iteration-invariant reference and
everything about the pass that is not attitude (vertical profile, start state, provenance).
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from solo_ilc.control.reference import Reference
from solo_ilc.mission.flatness import roll_pitch_from_acceleration

FloatArray = NDArray[np.float64]
MissionKind = Literal["waypoints", "attitude-profile"]


@dataclass(frozen=True)
class GeoPoint:
    """WGS84 latitude and longitude in degrees, altitude above mean sea level in metres."""

    lat: float
    lon: float
    alt_amsl: float


@dataclass(frozen=True)
class StartState:
    """Where the reset between passes must bring the vehicle and leave it settled at hover
    (zero lean, zero rates): metres from home (north, east, altitude up) and the heading.

    With ``yaw_relative`` the heading is 0 = whatever heading the vehicle holds when the run
    starts; ``MissionReference.anchored`` fixes it for the run.
    """

    north: float
    east: float
    altitude: float
    yaw: float  # rad
    yaw_relative: bool


@dataclass(frozen=True)
class Phase:
    """A named stretch of the pass, so a refusal or a plot can say where t falls."""

    label: str
    t_start: float
    t_end: float
    line: int | None = None


@dataclass(frozen=True)
class MissionReference:
    """A compiled mission: ``reference`` is the core's x_d (radians, t = k dt, n + 2 samples);
    ``climb_rate`` is the vertical demand per sample (m/s, up positive, n samples) that the
    pass runner turns into the thrust field; ``position`` is the planned path (n, 3) in metres
    north/east/down from home, and ``corridor`` its farthest distance (m) from the straight
    legs between the waypoints, both None for attitude profiles; ``acceleration`` the
    planned acceleration (n + 2, 3) x1d is the flatness of (``with_path`` re-derives it).

    ``run_sha256``: the digest of the mission as compiled, when this is that mission with
    a learned path correction (``with_path``); ``digest`` is always what this pass flies."""

    name: str
    kind: MissionKind
    source: str
    source_bytes: bytes = dataclasses.field(repr=False)
    source_sha256: str
    reference: Reference
    climb_rate: FloatArray = dataclasses.field(repr=False)
    start: StartState
    phases: tuple[Phase, ...]
    takeoff_altitude: float
    home: GeoPoint | None = None
    position: FloatArray | None = dataclasses.field(default=None, repr=False)
    corridor: float | None = None
    acceleration: FloatArray | None = dataclasses.field(default=None, repr=False)
    gravity: float = 9.81
    run_sha256: str | None = None

    def __post_init__(self) -> None:
        n = self.reference.n
        climb = np.array(self.climb_rate, dtype=np.float64)
        if climb.shape != (n,) or not np.all(np.isfinite(climb)):
            raise ValueError(f"climb_rate must be ({n},) and finite, got {climb.shape}")
        climb.setflags(write=False)
        object.__setattr__(self, "climb_rate", climb)
        if self.position is not None:
            pos = np.array(self.position, dtype=np.float64)
            if pos.shape != (n, 3) or not np.all(np.isfinite(pos)):
                raise ValueError(f"position must be ({n}, 3) and finite, got {pos.shape}")
            pos.setflags(write=False)
            object.__setattr__(self, "position", pos)
        if self.acceleration is not None:
            acc = np.array(self.acceleration, dtype=np.float64)
            if acc.shape != (n + 2, 3) or not np.all(np.isfinite(acc)):
                raise ValueError(f"acceleration must be ({n + 2}, 3) and finite, got {acc.shape}")
            acc.setflags(write=False)
            object.__setattr__(self, "acceleration", acc)

    @property
    def dt(self) -> float:
        return self.reference.dt

    @property
    def n(self) -> int:
        return self.reference.n

    @property
    def duration(self) -> float:
        return self.reference.duration

    @property
    def digest(self) -> str:
        """sha256 of what a pass flies (dt, x_d, climb profile, start state): the feedforward
        learned on one reference is refused on another."""
        return reference_digest(self.reference, self.climb_rate, self.start)

    @property
    def run_digest(self) -> str:
        """The digest of the mission the run flies, before any learned path correction:
        what the feedforward store and the run directory are keyed on."""
        return self.digest if self.run_sha256 is None else self.run_sha256

    @property
    def planned_velocity(self) -> FloatArray | None:
        """(n, 3) NED m/s along ``position``: the central difference, at rest at both ends
        (the plan's own, as ``waypoints`` differentiates it)."""
        return None if self.position is None else planned_velocity(self.position, self.dt)

    def with_path(self, accel: FloatArray, climb: FloatArray) -> MissionReference:
        """This mission with ``accel`` (n, 2) m/s^2 north, east added to the planned
        acceleration and ``climb`` (n,) m/s to the climb rate: roll and pitch re-derived by
        flatness, heading, position plan and start state unchanged. Zero corrections give
        this very mission."""
        if self.acceleration is None:
            raise ValueError(f"{self.name}: no planned acceleration to correct (not a path)")
        n = self.n
        accel = np.asarray(accel, dtype=np.float64)
        climb = np.asarray(climb, dtype=np.float64)
        if accel.shape != (n, 2) or climb.shape != (n,):
            raise ValueError(f"corrections must be ({n}, 2) and ({n},), got {accel.shape}")
        if not (np.any(accel) or np.any(climb)):
            return self
        acc = np.array(self.acceleration)
        acc[:n, :2] += accel
        acc[n:, :2] += accel[-1]  # held past the end: the law's x2d(n) must not see a step
        yaw = self.reference.x1d[:, 2]
        roll, pitch = roll_pitch_from_acceleration(acc, yaw, self.gravity)
        x1d = np.column_stack([roll, pitch, yaw])
        return dataclasses.replace(
            self,
            reference=Reference(dt=self.dt, x1d=x1d),
            climb_rate=self.climb_rate + climb,
            run_sha256=self.run_digest,
        )

    def shifted(self, north: float, east: float, up: float, heading: float) -> MissionReference:
        """This (anchored) mission flown ``north``, ``east``, ``up`` m away with the heading
        turned by ``heading`` rad: a formation member's slot. The path keeps its shape in
        NED (a rigid translation, not rotated with the path); roll and pitch are re-derived
        by flatness for the new heading, as they depend on it. Zeros give this mission."""
        if self.start.yaw_relative:
            raise ValueError(f"{self.name}: anchor the heading before shifting the mission")
        if not all(math.isfinite(x) for x in (north, east, up, heading)):
            raise ValueError(f"a formation offset must be finite, got {(north, east, up, heading)}")
        if north == 0.0 and east == 0.0 and up == 0.0 and heading == 0.0:
            return self
        x1d = np.array(self.reference.x1d)
        x1d[:, 2] += heading
        if self.acceleration is not None and heading != 0.0:
            x1d[:, 0], x1d[:, 1] = roll_pitch_from_acceleration(
                self.acceleration, x1d[:, 2], self.gravity
            )
        position = None
        if self.position is not None:
            position = self.position + np.array([north, east, -up])
        s = self.start
        start = dataclasses.replace(
            s, north=s.north + north, east=s.east + east, altitude=s.altitude + up,
            yaw=s.yaw + heading,
        )  # fmt: skip
        return dataclasses.replace(
            self,
            reference=Reference(dt=self.dt, x1d=x1d),
            start=start,
            takeoff_altitude=self.takeoff_altitude + up,
            position=position,
            run_sha256=None,
        )

    def phase_at(self, t: float) -> Phase | None:
        for p in self.phases:
            if p.t_start <= t <= p.t_end:
                return p
        return None

    def anchored(self, yaw0: float) -> MissionReference:
        """The same mission with a relative heading fixed to ``yaw0`` (rad): call once per run
        with the heading the vehicle settled at, and keep using the result, so every pass of
        the run flies the same x_d. A mission with an absolute heading is returned unchanged."""
        if not self.start.yaw_relative:
            return self
        if not math.isfinite(yaw0):
            raise ValueError(f"yaw0 must be finite, got {yaw0}")
        x1d = np.array(self.reference.x1d)
        x1d[:, 2] += yaw0
        return dataclasses.replace(
            self,
            reference=Reference(dt=self.dt, x1d=x1d),
            start=dataclasses.replace(self.start, yaw=self.start.yaw + yaw0, yaw_relative=False),
        )


def planned_velocity(position: FloatArray, dt: float) -> FloatArray:
    """Velocity (n, 3) along a planned ``position`` (n, 3): the central difference, at rest
    at both ends, as ``waypoints`` differentiates the plan."""
    padded = np.concatenate([position[:1], position, position[-1:]])
    return np.asarray((padded[2:] - padded[:-2]) / (2.0 * dt), dtype=np.float64)


def reference_digest(reference: Reference, climb_rate: FloatArray, start: StartState) -> str:
    """``MissionReference.digest``, from its parts (as a log stores them)."""
    h = hashlib.sha256(b"solo-ilc reference v1\0")
    h.update(np.float64(reference.dt).tobytes())
    h.update(np.ascontiguousarray(reference.x1d, dtype="<f8").tobytes())
    h.update(np.ascontiguousarray(climb_rate, dtype="<f8").tobytes())
    s = start
    h.update(np.array([s.north, s.east, s.altitude, s.yaw], dtype="<f8").tobytes())
    h.update(b"relative" if s.yaw_relative else b"absolute")
    return h.hexdigest()
