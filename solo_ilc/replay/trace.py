"""One pass on its grid, whatever log it came from: what the report plots and the TPI is
computed from."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from solo_ilc.control.metrics import AXES, TrackingMetrics, tracking_metrics
from solo_ilc.control.path_metrics import PathErrors, path_errors

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


def runs(mask: BoolArray) -> list[tuple[int, int]]:
    """[first, last] index pairs of the runs of True in ``mask``."""
    m = np.concatenate(([False], mask, [False])).astype(np.int8)
    d = np.diff(m)
    return [
        (int(a), int(b) - 1)
        for a, b in zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1), strict=True)
    ]


@dataclass(frozen=True)
class PassTrace:
    """A pass on the grid t = k dt (k = 0 .. n - 1, ``t0`` the log time of k = 0):
    measured angles x1 and rates x2, the reference x_d, the wrapped error e1 (rad, (n, 3)),
    the target sent u_hat (for a third-party log: the desired attitude the vehicle's loop
    was given; NaN where not logged) and the learned term flown u_ilc; ``valid`` marks the
    samples that were logged (or resampled) and count."""

    label: str
    source: Path
    format: str
    iteration: int | None
    outcome: str
    reason: str
    dt: float
    t0: float
    x1: FloatArray = field(repr=False)
    x2: FloatArray = field(repr=False)
    x_d: FloatArray = field(repr=False)
    e1: FloatArray = field(repr=False)
    u_hat: FloatArray = field(repr=False)
    u_ilc: FloatArray = field(repr=False)
    valid: BoolArray = field(repr=False)
    expected: int | None = None
    # the planned and flown position (n, 3) NED m, where the log has them (NaN: not flown)
    planned: FloatArray | None = field(default=None, repr=False)
    flown: FloatArray | None = field(default=None, repr=False)

    @property
    def n(self) -> int:
        return int(self.valid.shape[0])

    @property
    def t(self) -> FloatArray:
        return np.arange(self.n, dtype=np.float64) * self.dt

    def metrics(self) -> TrackingMetrics:
        """ITAE from the pass start (t = k dt), RMS and max over the valid samples."""
        u = np.where(np.isfinite(self.u_hat), self.u_hat, 0.0)
        return tracking_metrics(self.e1, u, self.dt, self.valid)

    def gaps(self) -> list[dict[str, Any]]:
        return [
            {"k_start": a, "k_end": b, "samples": b - a + 1, "t_start": a * self.dt}
            for a, b in runs(~self.valid)
        ]

    def path_errors(self) -> PathErrors | None:
        """Horizontal RMS, max, final and vertical RMS against the plan; None without one."""
        if self.planned is None or self.flown is None:
            return None
        return path_errors(self.planned, self.flown, np.all(np.isfinite(self.flown), axis=1))

    def tpi(self) -> dict[str, dict[str, float]]:
        m = self.metrics()
        return {"itae": m.itae, "rms": m.rms, "max": m.max_abs}

    def summary(self) -> dict[str, Any]:
        gaps = self.gaps()
        return {
            "label": self.label,
            "source": str(self.source),
            "format": self.format,
            "iteration": self.iteration,
            "outcome": self.outcome,
            "reason": self.reason,
            **self.tpi(),
            "samples": int(np.count_nonzero(self.valid)),
            "grid": self.n,
            "expected": self.expected if self.expected is not None else self.n,
            "gaps": len(gaps),
            "missing": int(self.n - np.count_nonzero(self.valid)),
            "dt": self.dt,
            "t0": self.t0,
            "path": None if (pe := self.path_errors()) is None else pe.as_mapping(),
            "u_ilc_max_deg": {
                a: float(np.degrees(np.max(np.abs(self.u_ilc[:, i])))) for i, a in enumerate(AXES)
            },
        }
