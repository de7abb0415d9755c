"""What a vehicle's ATTITUDE stream looks like while learning sits at its floor, per axis:
the tracking error that differs from pass to pass (the part no feedforward can learn),
and the angles' and the gyro's content above 20 Hz, as band RMS in degrees (deg/s).

The same numbers come from ArduPilot's SITL (``python -m sitl.conformance.stream RUN``
over a ``solo-ilc fly`` run directory flown against it) and from the simulator, so the
``noise`` scenario can be held to what the real firmware showed
(``attitude_stream.json``, tests/sitl/test_noise_stream.py).

The non-repeating error of pass j is its error less the mean over the last passes (the
repeating part, still being learned, is common to them); with m passes the residuals
carry (m - 1) / m of the noise's power, which ``pass_to_pass`` puts back.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
AXES = ("roll", "pitch", "yaw")
LATE_PASSES = 5  # the last passes of a 10-pass run: at the floor
ERROR_BANDS = ((0.0, 1.0), (1.0, 5.0))  # Hz
HIGH_BAND = (20.0, 50.0)  # Hz: above the loops, below the 100 Hz stream's Nyquist
REFERENCE = Path(__file__).with_name("attitude_stream.json")


@dataclass(frozen=True)
class StreamStats:
    """Per axis (roll, pitch, yaw): RMS in each band."""

    error_0_1hz: tuple[float, float, float]  # deg, non-repeating
    error_1_5hz: tuple[float, float, float]
    angle_20_50hz: tuple[float, float, float]  # deg
    gyro_20_50hz: tuple[float, float, float]  # deg/s


def band_rms(x: FloatArray, dt: float, lo: float, hi: float) -> FloatArray:
    """RMS of each row of ``x`` (..., n) in [lo, hi) Hz, its mean taken out."""
    n = x.shape[-1]
    spec = np.fft.rfft(x - x.mean(axis=-1, keepdims=True), axis=-1)
    f = np.fft.rfftfreq(n, dt)
    power = 2.0 * np.abs(spec[..., (f >= lo) & (f < hi)]) ** 2 / n**2
    return np.asarray(np.sqrt(power.sum(axis=-1)), dtype=np.float64)


def _three(v: FloatArray) -> tuple[float, float, float]:
    return (float(v[0]), float(v[1]), float(v[2]))


def stream_stats(e1: FloatArray, x1: FloatArray, x2: FloatArray, dt: float) -> StreamStats:
    """From the last passes' errors, angles (deg) and rates (deg/s), (passes, n, 3) each."""
    if e1.ndim != 3 or e1.shape[0] < 2 or e1.shape[2] != 3:
        raise ValueError(f"errors must be (passes >= 2, n, 3), got {e1.shape}")
    m = e1.shape[0]
    residual = np.moveaxis(e1 - e1.mean(axis=0), 2, 1)  # (passes, 3, n)

    def pass_to_pass(lo: float, hi: float) -> tuple[float, float, float]:
        r = band_rms(residual, dt, lo, hi)  # (passes, 3)
        return _three(np.sqrt(np.mean(r**2, axis=0) * m / (m - 1)))

    def high(x: FloatArray) -> tuple[float, float, float]:
        return _three(np.sqrt(np.mean(band_rms(np.moveaxis(x, 2, 1), dt, *HIGH_BAND) ** 2, 0)))

    return StreamStats(
        error_0_1hz=pass_to_pass(*ERROR_BANDS[0]),
        error_1_5hz=pass_to_pass(*ERROR_BANDS[1]),
        angle_20_50hz=high(x1),
        gyro_20_50hz=high(x2),
    )


def run_stats(run: Path, passes: int = LATE_PASSES) -> StreamStats:
    """``stream_stats`` of the last ``passes`` completed pass logs of a fly run directory."""
    from solo_ilc.log.iteration_reader import read_iteration_log  # noqa: PLC0415

    logs = []
    for path in sorted(run.glob("iter-[0-9][0-9][0-9][0-9].mcap")):
        log = read_iteration_log(path, decode_mavlink=False)
        if log.outcome is not None and log.outcome["outcome"] == "completed":
            logs.append(log)
    if len(logs) < passes:
        raise ValueError(f"{run}: {len(logs)} completed passes, {passes} needed")
    grids = [lg.pass_grid() for lg in logs[-passes:]]
    for lg, (_, _, valid) in zip(logs[-passes:], grids, strict=True):
        if not np.all(valid):
            raise ValueError(f"{lg.path}: {np.count_nonzero(~valid)} samples missing")
    n = min(g[0].shape[0] for g in grids)
    dt = float(logs[-1].meta("solo_ilc.mission")["dt"])
    ref = logs[-1].reference()[0].x1d[:n]
    x1 = np.stack([np.degrees(g[0][:n]) for g in grids])
    x2 = np.stack([np.degrees(g[1][:n]) for g in grids])
    return stream_stats(np.degrees(ref) - x1, x1, x2, dt)


def main() -> None:
    ap = argparse.ArgumentParser(prog="python -m sitl.conformance.stream", description=__doc__)
    ap.add_argument("run", type=Path, help="a solo-ilc fly run directory (10 passes or more)")
    a = ap.parse_args()
    try:
        stats = run_stats(a.run)
    except ValueError as exc:
        sys.exit(f"error: {exc}")
    print(json.dumps(asdict(stats), indent=2))


if __name__ == "__main__":
    main()
