"""Building waypoint files for the tests."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
MISSIONS = REPO / "missions"
HOME = (-35.363261, 149.165230, 584.0)
M_PER_DEG = 111318.84502145034

Row = tuple[int, int, Sequence[float], float, float, float]  # frame, command, params, lat, lon, alt


def latlon(north: float, east: float) -> tuple[float, float]:
    lat = HOME[0] + north / M_PER_DEG
    lon = HOME[1] + east / (M_PER_DEG * math.cos(math.radians(HOME[0])))
    return lat, lon


def wpl_text(rows: Sequence[Row]) -> str:
    """A QGC WPL 110 file: home, then ``rows``."""
    out = [
        "QGC WPL 110",
        f"0\t1\t0\t16\t0\t0\t0\t0\t{HOME[0]:.8f}\t{HOME[1]:.8f}\t{HOME[2]:.6f}\t1",
    ]
    for i, (frame, cmd, params, lat, lon, alt) in enumerate(rows, start=1):
        p = "\t".join(f"{x:.6f}" for x in params)
        out.append(f"{i}\t0\t{frame}\t{cmd}\t{p}\t{lat:.8f}\t{lon:.8f}\t{alt:.6f}\t1")
    return "\n".join(out) + "\n"


def wp(north: float, east: float, alt: float, hold: float = 0.0) -> Row:
    lat, lon = latlon(north, east)
    return (3, 16, (hold, 0, 0, 0), lat, lon, alt)


def speed(v: float, kind: int = 1) -> Row:
    return (3, 178, (kind, v, -1, 0), 0.0, 0.0, 0.0)


def yaw_hold(deg: float) -> Row:
    return (3, 115, (deg, 0, 0, 0), 0.0, 0.0, 0.0)


def spline_wp(north: float, east: float, alt: float, hold: float = 0.0) -> Row:
    lat, lon = latlon(north, east)
    return (3, 82, (hold, 0, 0, 0), lat, lon, alt)
