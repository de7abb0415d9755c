"""How far the aircraft flew from its planned path, and position samples put on the pass grid.

Position arrives at its own rate (LOCAL_POSITION_NED, 10 Hz by default), stamped with the
vehicle's clock like ATTITUDE; a sample's place on the pass grid is a fraction of dt. The
grid gets the linear interpolation of the two samples around each k, and nothing where
they are further apart than ``max_gap`` samples (a lost stretch is a gap, not a line).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
# Two position samples further apart than this (in pass samples) leave a gap between them
# rather than a straight line: at 10 Hz and dt 0.01 s, three samples lost in a row.
MAX_GAP_SAMPLES = 40


@dataclass(frozen=True)
class PathErrors:
    """Against the planned position, metres: horizontal RMS, max and at the last sample
    measured, and vertical RMS."""

    rms_m: float
    max_m: float
    end_m: float
    vertical_rms_m: float

    def as_mapping(self) -> dict[str, float]:
        return {
            "rms_m": self.rms_m,
            "max_m": self.max_m,
            "end_m": self.end_m,
            "vertical_rms_m": self.vertical_rms_m,
        }


def on_grid(
    k: FloatArray, values: FloatArray, n: int, max_gap: float
) -> tuple[FloatArray, BoolArray]:
    """``values`` (m, c) measured at fractional grid positions ``k`` (m,), on k = 0 .. n - 1:
    (n, c) interpolated, NaN where not ``valid``. Samples need not be sorted; a repeated k
    keeps the first."""
    k = np.asarray(k, dtype=np.float64)
    values = np.asarray(values, dtype=np.float64)
    out = np.full((n, values.shape[1]), np.nan)
    valid = np.zeros(n, dtype=np.bool_)
    keep = np.isfinite(k) & np.all(np.isfinite(values), axis=1)
    k, values = k[keep], values[keep]
    if len(k) < 2:
        return out, valid
    order = np.argsort(k, kind="stable")
    k, values = k[order], values[order]
    first = np.concatenate(([True], np.diff(k) > 0))
    k, values = k[first], values[first]
    grid = np.arange(n, dtype=np.float64)
    right = np.searchsorted(k, grid, side="right")  # the first sample after k
    left = right - 1  # the last one at or before it
    has_left = left >= 0
    at = has_left & (k[np.maximum(left, 0)] == grid)
    between = has_left & (right < len(k))
    span = k[np.minimum(right, len(k) - 1)] - k[np.maximum(left, 0)]
    valid = at | (between & (span <= max_gap))
    for c in range(values.shape[1]):
        out[valid, c] = np.interp(grid[valid], k, values[:, c])
    return out, valid


def path_errors(planned: FloatArray, flown: FloatArray, valid: BoolArray) -> PathErrors | None:
    """Errors over the samples ``valid`` (planned and flown (n, 3) NED, m); None if none."""
    ok = np.asarray(valid, dtype=np.bool_) & np.all(np.isfinite(flown), axis=1)
    if not np.any(ok):
        return None
    d = planned[ok] - flown[ok]
    horizontal = np.hypot(d[:, 0], d[:, 1])
    return PathErrors(
        rms_m=float(np.sqrt(np.mean(horizontal**2))),
        max_m=float(np.max(horizontal)),
        end_m=float(horizontal[-1]),
        vertical_rms_m=float(np.sqrt(np.mean(d[:, 2] ** 2))),
    )


def grid_of(
    k: FloatArray, position: FloatArray, velocity: FloatArray, n: int
) -> tuple[FloatArray, FloatArray, BoolArray]:
    """Position and velocity samples at grid places ``k`` onto k = 0 .. n - 1, with the gap
    rule of ``MAX_GAP_SAMPLES``: what the pass loop and a replay of its log both use."""
    if len(k) == 0:
        nan = np.full((n, 3), np.nan)
        return nan, nan.copy(), np.zeros(n, dtype=np.bool_)
    both, valid = on_grid(k, np.hstack([position, velocity]), n, MAX_GAP_SAMPLES)
    return both[:, :3], both[:, 3:], valid
