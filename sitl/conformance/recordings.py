"""The attitude-target conformance recordings (shared/conformance/, kept outside the project):
one CSV per vehicle and test, one row per ATTITUDE sample with the target sent in answer.

Layout and column meanings: shared/conformance/README.md. Angles here are degrees as the
CSVs hold them; yaw is taken relative to the yaw held at the test start (the first row's
target), and unwrapped, so the two vehicles' different home headings drop out.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

Array = npt.NDArray[np.float64]
SITL = "arducopter-4.7-sitl"
BUNDLED = "solo-sitl"
TESTS = ("roll_step", "pitch_step", "yaw_step", "roll_sine", "pitch_sine", "yaw_sine", "multisine")
AXES = ("roll", "pitch", "yaw")


@dataclass(frozen=True)
class Recording:
    """One test on one vehicle: t (s from the test start), target, response, rates (n x 3)."""

    test: str
    t: Array
    target: Array  # deg, yaw relative to the start
    response: Array  # deg, yaw relative to the start
    rates: Array  # deg/s, body


def _relative_yaw(yaw: Array, start: float) -> Array:
    return np.degrees(np.unwrap(np.radians(yaw - start)))


def read_recording(folder: Path, vehicle: str, test: str) -> Recording:
    path = folder / vehicle / f"{test}.csv"
    with path.open(newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise ValueError(f"{path}: no samples")

    def col(name: str) -> Array:
        return np.array([float(r[name]) for r in rows])

    target = np.column_stack([col(f"target_{a}_deg") for a in AXES])
    response = np.column_stack([col(f"{a}_deg") for a in AXES])
    start = target[0, 2]
    target[:, 2] = _relative_yaw(target[:, 2], start)
    response[:, 2] = _relative_yaw(response[:, 2], start)
    rates = np.column_stack([col(f"{a}speed_dps") for a in AXES])
    return Recording(test, col("t_s"), target, response, rates)


def read_shaped_target(folder: Path, vehicle: str, test: str) -> tuple[Array, Array]:
    """The vehicle's own shaped target (ATTITUDE_TARGET, 50 Hz) during a test: t and
    roll, pitch, yaw in deg, yaw relative to the yaw the test held at its start."""
    path = folder / vehicle / "attitude_target" / f"{test}.csv"
    with path.open(newline="") as f:
        rows = list(csv.DictReader(f))
    with (folder / vehicle / f"{test}.csv").open(newline="") as f:
        held = float(next(csv.DictReader(f))["target_yaw_deg"])
    shaped = np.array([[float(r[f"shaped_{a}_deg"]) for a in AXES] for r in rows])
    shaped[:, 2] = _relative_yaw(shaped[:, 2], held)
    return np.array([float(r["t_s"]) for r in rows]), shaped
