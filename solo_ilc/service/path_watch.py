"""During a pass, each LOCAL_POSITION_NED against the plan: logged on ``/ilc/path`` beside
the planned position at its time, kept for the pass's path error and the next pass's path
learning, and the pass ended at once when the aircraft strays from its planned path
(``safety.max_path_error_m``) or sinks below ``safety.min_altitude_m``.

Position is open loop during a pass (the attitude reference is fixed within it, as eq.
(60) needs), so what a gust or a wrong model does to it integrates twice: the bound is the
one guard against a path that learning, a gust or a fault has taken somewhere else.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from solo_ilc.control.path_metrics import MAX_GAP_SAMPLES, PathErrors, grid_of, path_errors
from solo_ilc.link.telemetry import LocalPositionSample
from solo_ilc.log import IterationLogWriter

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
Stop = Callable[[str], None]


class PathWatch:
    """Attach to a pass: ``on_position`` for each LOCAL_POSITION_NED once the pass's t0 is
    known; ``errors()`` and ``grid()`` after it."""

    def __init__(
        self,
        planned: FloatArray | None,
        dt: float,
        writer: IterationLogWriter,
        *,
        max_error_m: float,
        min_altitude_m: float,
        stop: Stop,
    ) -> None:
        self.planned = planned
        self.n = 0 if planned is None else len(planned)
        self.dt_ms = dt * 1000.0
        self.writer = writer
        self.max_error_m = max_error_m
        self.min_altitude_m = min_altitude_m
        self.stop = stop
        self.k: list[float] = []
        self.position: list[tuple[float, float, float]] = []
        self.velocity: list[tuple[float, float, float]] = []

    def planned_at(self, k: float) -> tuple[float, float, float]:
        assert self.planned is not None
        kc = min(max(k, 0.0), self.n - 1.0)
        i = min(int(kc), self.n - 2)
        f = kc - i
        a, b = self.planned[i], self.planned[i + 1]
        return (
            float(a[0] + f * (b[0] - a[0])),
            float(a[1] + f * (b[1] - a[1])),
            float(a[2] + f * (b[2] - a[2])),
        )

    def on_position(self, s: LocalPositionSample, t0_ms: int) -> None:
        k = (s.time_boot_ms - t0_ms) / self.dt_ms
        altitude = -s.z
        if altitude < self.min_altitude_m and k >= 0:
            self.stop(
                f"altitude {altitude:.2f} m above home is below safety.min_altitude_m "
                f"{self.min_altitude_m:g} m (t {k * self.dt_ms / 1000.0:.2f} s)"
            )
        # a sample just outside the pass is kept for interpolating its ends, judged never
        if self.planned is None or not -MAX_GAP_SAMPLES <= k <= self.n + MAX_GAP_SAMPLES:
            return
        pos, vel = (s.x, s.y, s.z), (s.vx, s.vy, s.vz)
        plan = self.planned_at(k)
        error = self.writer.path_sample(
            k, pos, vel, plan, time_boot_ms=s.time_boot_ms, now=s.time_boot_ms / 1000.0
        )
        self.k.append(k)
        self.position.append(pos)
        self.velocity.append(vel)
        if error > self.max_error_m and 0 <= k <= self.n - 1:
            self.stop(
                f"{error:.2f} m from the planned path at t {k * self.dt_ms / 1000.0:.2f} s "
                f"(safety.max_path_error_m {self.max_error_m:g} m)"
            )

    def grid(self) -> tuple[FloatArray, FloatArray, BoolArray]:
        """(position, velocity, valid) on the pass grid (``path_metrics.grid_of``)."""
        return grid_of(np.array(self.k), np.array(self.position), np.array(self.velocity), self.n)

    def errors(self, flown_to: int | None = None) -> PathErrors | None:
        """The pass's path errors, up to sample ``flown_to`` (inclusive) when it ended early."""
        if self.planned is None:
            return None
        pos, _, valid = self.grid()
        if flown_to is not None:
            valid[flown_to + 1 :] = False
        return path_errors(self.planned, pos, valid)
