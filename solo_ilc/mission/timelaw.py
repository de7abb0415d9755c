"""Speed along a curve in time: from rest to rest within speed and acceleration limits, then
shaped so acceleration and jerk are continuous.

1. The largest speed v(s) under the local caps with |dv/dt| <= a, starting and ending at
   rest: the classic forward/backward pass, v(s + ds)^2 <= v(s)^2 + 2 a ds.
2. v sampled in time on the pass grid and averaged by two moving boxes of T1 and T2
   seconds. Averaging keeps the distance flown (the boxes sum to one), keeps the ends at
   rest, bounds acceleration by a and jerk by about a / T1, and makes the jerk continuous,
   which is what keeps the attitude rate of the flat outputs continuous. The path gets
   T1 + T2 longer in time.
3. Averaging fills a narrow dip of the caps (a rounded corner: the speed falls to the
   corner's cap within a metre or two and rises again) with the faster speed around it, so
   the shaped speed can pass the cap there (a 90 deg corner of 2 m: 1.5 m/s through a
   1.0 m/s cap). Where it does, the caps are lowered by the ratio and steps 1-2 redone,
   until the shaped speed is within ``CAP_SLACK`` of the caps everywhere (8-10 rounds for
   the surveys and the figure-eight; after ``CAP_ROUNDS`` the planner's lean check, which
   replans with lower caps, sees what is left).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
CAP_SLACK = 0.01
CAP_ROUNDS = 20


def max_speed_profile(s: FloatArray, v_cap: FloatArray, accel: FloatArray) -> FloatArray:
    """v(s) on the grid ``s``: <= v_cap, |dv/dt| <= accel (per sample), 0 at both ends."""
    v = np.array(v_cap, dtype=np.float64)
    v[0] = v[-1] = 0.0
    ds = np.diff(s)
    for i in range(len(s) - 1):
        v[i + 1] = min(v[i + 1], np.sqrt(v[i] ** 2 + 2.0 * accel[i] * ds[i]))
    for i in range(len(s) - 2, -1, -1):
        v[i] = min(v[i], np.sqrt(v[i + 1] ** 2 + 2.0 * accel[i] * ds[i]))
    return v


def time_of(s: FloatArray, v: FloatArray) -> FloatArray:
    """t(s) for the speed profile v(s): each interval at its mean speed."""
    dt = 2.0 * np.diff(s) / (v[1:] + v[:-1])
    return np.concatenate(([0.0], np.cumsum(dt)))


def box_shaped_speed(t: FloatArray, v: FloatArray, dt: float, t1: float, t2: float) -> FloatArray:
    """ds/dt on the grid k dt, box-averaged over ``t1`` then ``t2`` seconds; starts and ends
    with zero samples so the motion starts and ends at rest."""
    n = int(np.ceil(t[-1] / dt)) + 1
    grid = np.arange(n) * dt
    vs = np.interp(grid, t, v, right=0.0)
    for width in (t1, t2):
        w = max(1, round(width / dt))
        vs = np.convolve(vs, np.full(w, 1.0 / w))
    return np.concatenate(([0.0], vs, [0.0]))


def distance_of(sdot: FloatArray, dt: float, length: float) -> tuple[FloatArray, FloatArray]:
    """(s, ds/dt) on the grid with s(0) = 0 and s(end) = ``length`` exactly: the trapezoid
    integral of ``sdot``, the small gridding error removed by scaling both."""
    s = np.concatenate(([0.0], np.cumsum(0.5 * (sdot[1:] + sdot[:-1]) * dt)))
    scale = length / s[-1]
    return s * scale, sdot * scale


def speed_within_caps(
    s: FloatArray, v_cap: FloatArray, accel: FloatArray, dt: float, t1: float, t2: float
) -> FloatArray:
    """Distance along the curve (the grid ``s``) at each k dt: steps 1-3 above."""
    limit = np.array(v_cap, dtype=np.float64)
    for _ in range(CAP_ROUNDS):
        v = max_speed_profile(s, limit, accel)
        sdot = box_shaped_speed(time_of(s, v), v, dt, t1, t2)
        flown, sdot = distance_of(sdot, dt, float(s[-1]))
        over = sdot / np.interp(flown, s, v_cap)
        if np.max(over) <= 1.0 + CAP_SLACK:
            break
        moving = np.diff(flown, prepend=-1.0) > 0.0  # at rest s repeats; interp needs it rising
        limit = limit / np.maximum(np.interp(s, flown[moving], over[moving]), 1.0)
    return flown
