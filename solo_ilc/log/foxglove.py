"""Foxglove's well-known message schemas, JSON-encoded, built from what a pass sees: the
vehicle's pose (``foxglove.FrameTransform``), the planned and flown path
(``foxglove.PosesInFrame``), its location (``foxglove.LocationFix``) and the events
(``foxglove.Log``). Foxglove's 3D, map and log panels recognise them by schema name, so a
pass log and ``fly --live`` show the same scene with nothing to configure.

Frames: ``map`` is ENU (x east, y north, z up) in metres from home, because Foxglove's 3D
panel draws its grid z-up; NED positions are converted here. ``vehicle`` is the body, FLU.

The JSON Schemas below describe exactly the fields written (a subset of Foxglove's own;
tests/service/test_live.py validates every message against Foxglove's published schemas).
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping
from typing import Any

from solo_ilc.link.quaternion import from_euler

FRAME_MAP = "map"
FRAME_VEHICLE = "vehicle"
LOG_NAME = "solo-ilc"
# foxglove.LogLevel
INFO, WARNING, ERROR = 2, 3, 4
_LEVELS = {"abort": ERROR, "warning": WARNING, "link_lost": WARNING, "rate": WARNING,
           "gap": WARNING}  # fmt: skip

Vec3 = tuple[float, float, float]


def stamp(now: float) -> dict[str, int]:
    ns = round(now * 1e9)
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def enu(ned: Iterable[float]) -> dict[str, float]:
    n, e, d = ned
    return {"x": float(e), "y": float(n), "z": -float(d)}


def vehicle_rotation(roll: float, pitch: float, yaw: float) -> dict[str, float]:
    """The body (FLU) in the map (ENU) from NED Euler angles: R_enu_flu = Rz(pi/2 - yaw)
    Ry(-pitch) Rx(roll), the NED-to-ENU swap on both sides of R_ned_frd."""
    w, x, y, z = from_euler(roll, -pitch, math.pi / 2.0 - yaw)
    return {"x": x, "y": y, "z": z, "w": w}


_IDENTITY = {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}


def frame_transform(now: float, attitude: Vec3, position_ned: Vec3) -> dict[str, Any]:
    return {
        "timestamp": stamp(now),
        "parent_frame_id": FRAME_MAP,
        "child_frame_id": FRAME_VEHICLE,
        "translation": enu(position_ned),
        "rotation": vehicle_rotation(*attitude),
    }


def poses_in_frame(now: float, positions_ned: Iterable[Iterable[float]]) -> dict[str, Any]:
    return {
        "timestamp": stamp(now),
        "frame_id": FRAME_MAP,
        "poses": [{"position": enu(p), "orientation": _IDENTITY} for p in positions_ned],
    }


def location_fix(now: float, lat: float, lon: float, alt_amsl: float) -> dict[str, Any]:
    return {
        "timestamp": stamp(now),
        "frame_id": FRAME_VEHICLE,
        "latitude": lat,
        "longitude": lon,
        "altitude": alt_amsl,
        "position_covariance": [0.0] * 9,
        "position_covariance_type": 0,  # UNKNOWN: GLOBAL_POSITION_INT carries none
    }


def log_entry(now: float, kind: str, message: str) -> dict[str, Any]:
    return {
        "timestamp": stamp(now),
        "level": _LEVELS.get(kind, INFO),
        "message": f"{kind}: {message}",
        "name": LOG_NAME,
        "file": "",
        "line": 0,
    }


# -- the schemas (what is written, as Foxglove names it) ----------------------------------

_NUMBER = {"type": "number"}
_TIME = {
    "type": "object",
    "properties": {
        "sec": {"type": "integer", "minimum": 0},
        "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999},
    },
    "required": ["sec", "nsec"],
}


def _xyz(*names: str) -> dict[str, Any]:
    return {"type": "object", "properties": dict.fromkeys(names, _NUMBER), "required": [*names]}


_VEC3 = _xyz("x", "y", "z")
_QUAT = _xyz("x", "y", "z", "w")
_STRING = {"type": "string"}


def _schema(name: str, props: Mapping[str, Any]) -> tuple[str, bytes]:
    doc = {"title": name, "type": "object", "properties": props, "required": list(props)}
    return name, json.dumps(doc, sort_keys=True).encode()


FRAME_TRANSFORM = _schema(
    "foxglove.FrameTransform",
    {"timestamp": _TIME, "parent_frame_id": _STRING, "child_frame_id": _STRING,
     "translation": _VEC3, "rotation": _QUAT},
)  # fmt: skip
POSES_IN_FRAME = _schema(
    "foxglove.PosesInFrame",
    {"timestamp": _TIME, "frame_id": _STRING,
     "poses": {"type": "array", "items": {
         "type": "object", "properties": {"position": _VEC3, "orientation": _QUAT},
         "required": ["position", "orientation"]}}},
)  # fmt: skip
LOCATION_FIX = _schema(
    "foxglove.LocationFix",
    {"timestamp": _TIME, "frame_id": _STRING, "latitude": _NUMBER, "longitude": _NUMBER,
     "altitude": _NUMBER,
     "position_covariance": {"type": "array", "items": _NUMBER, "minItems": 9, "maxItems": 9},
     "position_covariance_type": {"type": "integer", "minimum": 0, "maximum": 3}},
)  # fmt: skip
LOG = _schema(
    "foxglove.Log",
    {"timestamp": _TIME, "level": {"type": "integer", "minimum": 0, "maximum": 5},
     "message": _STRING, "name": _STRING, "file": _STRING,
     "line": {"type": "integer", "minimum": 0}},
)  # fmt: skip
