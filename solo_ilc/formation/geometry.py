"""Where the members are against each other: one frame for all, the separation check on the
plans before flight and on the flown positions during a pass, and the formation's error.

All positions here are metres north, east, down from the formation's reference point. A
member's own frame (its LOCAL_POSITION_NED, about its EKF origin) is placed in it by
``frame_shift``; its plan by its offset. Pure numpy: the service feeds positions in.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Mapping
from dataclasses import dataclass
from itertools import combinations

import numpy as np
from numpy.typing import NDArray

from solo_ilc.mission.route import M_PER_DEG

FloatArray = NDArray[np.float64]
Vec3 = tuple[float, float, float]


def frame_shift(reference: tuple[float, float], origin: tuple[float, float]) -> tuple[float, float]:
    """North, east metres from the formation's ``reference`` (lat, lon deg) to a vehicle's
    EKF ``origin``: flat earth about the reference, as missions convert waypoints."""
    north = (origin[0] - reference[0]) * M_PER_DEG
    east = (origin[1] - reference[1]) * M_PER_DEG * math.cos(math.radians(reference[0]))
    return north, east


def moved(point: tuple[float, float], north: float, east: float) -> tuple[float, float]:
    """The (lat, lon) deg ``north``, ``east`` metres from ``point``: ``frame_shift``'s
    inverse, on the same flat earth."""
    lat, lon = point
    return lat + north / M_PER_DEG, lon + east / (M_PER_DEG * math.cos(math.radians(lat)))


def pair_name(a: str, b: str) -> str:
    return f"{a}-{b}"


class SeparationError(ValueError):
    """Two planned paths come closer than the formation allows."""

    def __init__(self, a: str, b: str, t: float, distance: float, minimum: float) -> None:
        self.pair = (a, b)
        self.t = t
        self.distance = distance
        super().__init__(
            f"{a} and {b} are planned {distance:.2f} m apart at t {t:.2f} s "
            f"(formation.min_separation_m {minimum:g} m)"
        )


def check_separation(plans: Mapping[str, FloatArray], minimum: float, dt: float) -> float:
    """Refuse (SeparationError, the pair and the first time) plans (n, 3 each) that bring a
    pair closer than ``minimum`` m at any sample; the closest approach (m) otherwise."""
    closest = math.inf
    for a, b in combinations(plans, 2):
        d = np.linalg.norm(plans[a] - plans[b], axis=1)
        bad = np.flatnonzero(d < minimum)
        if bad.size:
            k = int(bad[0])
            raise SeparationError(a, b, k * dt, float(d[k]), minimum)
        closest = min(closest, float(d.min()))
    return closest


@dataclass
class _Track:
    k: list[float]
    pos: list[FloatArray]
    vel: list[FloatArray]

    def at(self, k: float) -> FloatArray:
        """Where the member was at pass sample ``k`` (within its track): interpolated."""
        i = bisect.bisect_left(self.k, k)
        if i == 0:
            return self.pos[0]
        a, b = self.k[i - 1], self.k[i]
        f = (k - a) / (b - a) if b > a else 1.0
        return self.pos[i - 1] + f * (self.pos[i] - self.pos[i - 1])


class SeparationWatch:
    """During a pass: each member's position as it comes (pass sample ``k``, formation
    frame); ``on_position`` returns why the pass must end, or None.

    The members' links deliver their samples at slightly different moments (in lockstep
    each simulator runs at the pace of its own link, and they drift apart by seconds of pass
    time), so a fix is compared with where each other member was at the same pass time: from
    that member's own track when it is already there, else its latest fix carried forward by
    its velocity, by at most ``horizon_s`` (a member not heard for longer is left to its own
    link watchdog; its next fix is then compared with the others' tracks)."""

    def __init__(self, minimum: float, dt: float, horizon_s: float = 0.5) -> None:
        self.minimum = minimum
        self.dt = dt
        self.horizon = horizon_s / dt
        self.tracks: dict[str, _Track] = {}
        self.closest = math.inf

    def on_position(self, name: str, k: float, pos: Vec3, vel: Vec3) -> str | None:
        here = np.array(pos, dtype=np.float64)
        mine = self.tracks.setdefault(name, _Track([], [], []))
        if mine.k and k <= mine.k[-1]:
            return None  # a fix out of order says nothing new
        mine.k.append(k)
        mine.pos.append(here)
        mine.vel.append(np.array(vel, dtype=np.float64))
        for other, t in self.tracks.items():
            if other == name or not t.k:
                continue
            if t.k[-1] >= k >= t.k[0]:
                there = t.at(k)
            elif 0 <= k - t.k[-1] <= self.horizon:
                there = t.pos[-1] + t.vel[-1] * (k - t.k[-1]) * self.dt
            else:
                continue
            d = float(np.linalg.norm(here - there))
            self.closest = min(self.closest, d)
            if d < self.minimum:
                return (
                    f"{name} and {other} {d:.2f} m apart at t {k * self.dt:.2f} s "
                    f"(formation.min_separation_m {self.minimum:g} m)"
                )
        return None


@dataclass(frozen=True)
class PairError:
    rms_m: float
    max_m: float


@dataclass(frozen=True)
class FormationErrors:
    """How far each pair's relative position is from the plan's, over the samples where
    both members' positions are known: per pair, and over all pairs (the RMS over every
    pair's samples, the largest anywhere)."""

    pairs: dict[str, PairError]
    rms_m: float
    max_m: float

    def as_mapping(self) -> dict[str, object]:
        return {
            "rms_m": self.rms_m,
            "max_m": self.max_m,
            "pairs": {k: {"rms_m": v.rms_m, "max_m": v.max_m} for k, v in self.pairs.items()},
        }


def formation_errors(
    planned: Mapping[str, FloatArray], flown: Mapping[str, FloatArray]
) -> FormationErrors | None:
    """Relative-position errors of every pair; ``flown`` (n, 3) NaN where unknown. None
    with fewer than two members or no sample where a pair is known together."""
    pairs: dict[str, PairError] = {}
    squares: list[FloatArray] = []
    for a, b in combinations(planned, 2):
        err = (flown[a] - flown[b]) - (planned[a] - planned[b])
        d = np.linalg.norm(err, axis=1)
        d = d[np.isfinite(d)]
        if d.size == 0:
            continue
        pairs[pair_name(a, b)] = PairError(float(np.sqrt(np.mean(d * d))), float(d.max()))
        squares.append(d * d)
    if not pairs:
        return None
    all_sq = np.concatenate(squares)
    return FormationErrors(
        pairs,
        float(np.sqrt(np.mean(all_sq))),
        max(p.max_m for p in pairs.values()),
    )
