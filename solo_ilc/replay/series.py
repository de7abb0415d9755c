"""Asynchronous logged streams, cleaned and put on the pass grid t0 + k dt.

The rules, in the order they apply:

- a sample with a value or a time that is not finite is dropped and counted;
- time may not run back by more than ``RESTART_S``: that is a reboot or a second time base,
  which ``segments`` splits the log at, so a stream still holding one is refused at that
  sample; smaller steps back are arrivals out of order, sorted (stably) and counted;
- samples with the same time: identical values are duplicates (dropped, counted);
  different values are conflicts (the first is kept, the count reported);
- angles are unwrapped along time before interpolating, so yaw crossing 180 deg
  interpolates the short way;
- a grid time is interpolated linearly between the samples on either side of it, never
  across an interval longer than ``max_gap``: grid times in such a gap, or outside the
  stream, are invalid (NaN), never filled (a grid time that is a sample's time is that
  sample).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from solo_ilc.replay.errors import ReplayError

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int64]
RESTART_S = 1.0


@dataclass(frozen=True)
class Series:
    """One logged vector quantity: times on the log's clock (s) and values (M, 3) in SI
    units (rad, rad/s); ``name`` says which messages and fields it came from; ``at`` the
    byte offset each sample is stored at (which segment of the log it belongs to)."""

    name: str
    t: FloatArray
    v: FloatArray
    angle: bool
    at: IntArray | None = None

    def __len__(self) -> int:
        return int(self.t.shape[0])

    @property
    def span(self) -> tuple[float, float] | None:
        return None if len(self) == 0 else (float(np.min(self.t)), float(np.max(self.t)))

    def where(self, keep: BoolArray) -> Series:
        at = None if self.at is None else self.at[keep]
        return Series(self.name, self.t[keep], self.v[keep], self.angle, at)

    def stored_in(self, first_byte: int, end_byte: int) -> Series:
        """The samples stored in bytes [first_byte, end_byte) (all, without offsets)."""
        if self.at is None:
            return self
        return self.where((self.at >= first_byte) & (self.at < end_byte))


@dataclass(frozen=True)
class Cleaning:
    """What ``clean`` did to a stream."""

    received: int
    kept: int
    non_finite: int
    reordered: int
    duplicates: int
    conflicts: int

    def as_dict(self) -> dict[str, int]:
        return {
            "received": self.received,
            "kept": self.kept,
            "non_finite": self.non_finite,
            "reordered": self.reordered,
            "duplicates": self.duplicates,
            "conflicts": self.conflicts,
        }


@dataclass(frozen=True)
class Gap:
    """An interval of the window with no usable samples: from the last sample before it
    (or the window start) to the first after it (or the window end)."""

    start: float
    end: float

    @property
    def duration(self) -> float:
        return self.end - self.start

    def as_dict(self) -> dict[str, float]:
        return {"start": self.start, "end": self.end, "duration": self.duration}


def clean(series: Series, file: str | Path) -> tuple[Series, Cleaning]:
    """The stream sorted in time with one sample per time; refuses a time base restart."""
    t, v = series.t, series.v
    received = len(series)
    finite = np.isfinite(t) & np.all(np.isfinite(v), axis=1)
    t, v = t[finite], v[finite]
    at = None if series.at is None else series.at[finite]
    step = np.diff(t)
    back = np.flatnonzero(step < -RESTART_S)
    if back.size:
        i = int(back[0])
        raise ReplayError(
            file,
            series.name,
            f"time goes back from {t[i]:.3f} s to {t[i + 1]:.3f} s at sample {i + 1} (a "
            "reboot or a second time base): split the log at that point and replay one part",
        )
    reordered = int(np.count_nonzero(step < 0))
    if reordered:
        order = np.argsort(t, kind="stable")
        t, v = t[order], v[order]
        at = None if at is None else at[order]
    same_t = np.diff(t) == 0
    same_v = np.all(v[1:] == v[:-1], axis=1)
    drop = np.concatenate(([False], same_t))
    out = Series(series.name, t[~drop], v[~drop], series.angle, None if at is None else at[~drop])
    return out, Cleaning(
        received=received,
        kept=len(out),
        non_finite=received - int(t.shape[0]),
        reordered=reordered,
        duplicates=int(np.count_nonzero(same_t & same_v)),
        conflicts=int(np.count_nonzero(same_t & ~same_v)),
    )


def resample(series: Series, grid: FloatArray, max_gap: float) -> tuple[FloatArray, BoolArray]:
    """Values (N, 3) of a cleaned stream at the grid times and which are valid; angles come
    back unwrapped (continuous), invalid rows are NaN."""
    n = grid.shape[0]
    out = np.full((n, 3), np.nan)
    ok = np.zeros(n, dtype=np.bool_)
    m = len(series)
    if m == 0:
        return out, ok
    ts = series.t
    vs = np.unwrap(series.v, axis=0) if series.angle else series.v
    exact_last = grid == ts[-1]
    out[exact_last], ok[exact_last] = vs[-1], True
    if m == 1:
        return out, ok
    i = np.searchsorted(ts, grid, side="right") - 1  # ts[i] <= grid < ts[i + 1]
    inside = (i >= 0) & (i < m - 1)
    j = np.clip(i, 0, m - 2)
    span = ts[j + 1] - ts[j]
    use = inside & (span <= max_gap)
    w = (grid[use] - ts[j[use]]) / span[use]
    lo, hi = vs[j[use]], vs[j[use] + 1]
    out[use] = lo + w[:, None] * (hi - lo)
    ok[use] = True
    # a grid time that is a sample time is that sample, even at the edge of a gap
    hit = inside & (ts[j] == grid)
    out[hit], ok[hit] = vs[j[hit]], True
    return out, ok


def gaps(series: Series, start: float, end: float, max_gap: float) -> list[Gap]:
    """The intervals of [start, end] that ``resample`` leaves invalid."""
    ts = series.t
    if len(series) == 0:
        return [Gap(start, end)]
    found: list[Gap] = []
    if ts[0] > start:
        found.append(Gap(start, float(min(ts[0], end))))
    step = np.diff(ts)
    for i in np.flatnonzero(step > max_gap):
        a, b = float(ts[i]), float(ts[i + 1])
        if b > start and a < end:
            found.append(Gap(a, b))
    if ts[-1] < end:
        found.append(Gap(float(max(ts[-1], start)), end))
    return found


def forward_difference(x: FloatArray, valid: BoolArray, dt: float) -> tuple[FloatArray, BoolArray]:
    """Rates from angles on the grid, x2(k) = (x1(k + 1) - x1(k)) / dt, as the discrete model
    (50) defines them; valid where both samples are, NaN elsewhere and at the last row."""
    n = x.shape[0]
    rate = np.full_like(x, np.nan)
    ok = np.zeros(n, dtype=np.bool_)
    ok[:-1] = valid[:-1] & valid[1:]
    rate[:-1] = (x[1:] - x[:-1]) / dt
    rate[~ok] = np.nan
    return rate, ok


def fill_for_reference(x: FloatArray, valid: BoolArray) -> FloatArray:
    """A finite copy of grid values for the reference (which may not hold NaN): invalid
    rows linearly interpolated between valid ones, held at the ends. Those rows stay
    invalid for learning; the fill only keeps the reference's differences defined."""
    k = np.flatnonzero(valid)
    if k.size == 0:
        raise ValueError("no valid samples to fill from")
    idx = np.arange(x.shape[0], dtype=np.float64)
    return np.column_stack([np.interp(idx, k, x[k, i]) for i in range(x.shape[1])])
