"""JSON Schemas of the log's channels, for viewers (Foxglove reads ``jsonschema``; PlotJuggler
skips any channel without a schema record, so the raw ones get one too)."""

from __future__ import annotations

import json
from typing import Any

import pymavlink

VEC3: dict[str, Any] = {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3}


def _vec(doc: str) -> dict[str, Any]:
    return {**VEC3, "description": doc}


# fields a log written before them lacks, and the value they had then (the writer writes
# every field; the reader fills these in for older logs)
SAMPLE_OPTIONAL: dict[str, Any] = {"ahead": 0}
SAMPLE_FIELDS: dict[str, tuple[str, dict[str, Any]]] = {
    # name: (kind, schema); kind "vec" fields become (N, 3) arrays on reading
    "k": ("int", {"type": "integer", "description": "sample index, k = round((t_boot - t0)/dt)"}),
    "t": ("float", {"type": "number", "description": "pass time k dt, s"}),
    "time_boot_ms": ("int", {"type": "integer", "description": "vehicle time of the ATTITUDE"}),
    "x1": ("vec", _vec("measured roll, pitch, yaw, rad")),
    "x2": ("vec", _vec("measured roll, pitch, yaw rates, rad/s")),
    "x_d": ("vec", _vec("reference x1d(k), rad")),
    "x2d": ("vec", _vec("reference rate x2d(k) (forward difference), rad/s")),
    "e1": ("vec", _vec("e1 = x1 - x_d wrapped, eq. (2), rad")),
    "e2": ("vec", _vec("e2 = x2 - x2d, eq. (2), rad/s")),
    "sigma": ("vec", _vec("sigma = e2 + c e1, eq. (3)")),
    "S_prev": (
        "vec",
        {
            "type": ["array", "null"],
            "items": {"type": "number"},
            "description": "S(k - 1), eqs. (4)/(9), known once sample k arrived; null after a gap",
        },
    ),
    "u_eq": ("vec", _vec("equivalent control as an angle target, eq. (59), rad")),
    "u_ilc": ("vec", _vec("learned term u_ilc_j(k), eq. (60), rad")),
    "u_hat": ("vec", _vec("target sent, eq. (61), after the lean limit, rad")),
    "e_hat": ("vec", _vec("u_hat - x1, the inner loop's error, eq. (54), rad")),
    "saturated": ("bool", {"type": "boolean", "description": "the lean limit cut u_hat"}),
    "thrust": ("float", {"type": "number", "description": "SET_ATTITUDE_TARGET.thrust sent"}),
    "climb_rate": ("float", {"type": "number", "description": "climb demand, m/s up"}),
    "ahead": (
        "int",
        {
            "type": "integer",
            "description": "the target is sample k + ahead's (clamped to the pass): how many "
            "samples late targets were measured to reach the vehicle; absent in older logs: 0",
        },
    ),
}


PATH_FIELDS: dict[str, tuple[str, dict[str, Any]]] = {
    "k": (
        "float",
        {
            "type": "number",
            "description": "place on the pass grid, (time_boot_ms - t0) / dt: a fraction",
        },
    ),
    "time_boot_ms": ("int", {"type": "integer", "description": "vehicle time of the sample"}),
    "position": ("vec", _vec("flown position, LOCAL_POSITION_NED north, east, down, m")),
    "velocity": ("vec", _vec("flown velocity, north, east, down, m/s")),
    "planned": ("vec", _vec("planned position at this time, north, east, down, m")),
    "error_m": ("float", {"type": "number", "description": "horizontal distance from plan, m"}),
}


def _object(title: str, props: dict[str, Any], required: list[str]) -> bytes:
    doc = {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": title,
        "type": "object",
        "properties": props,
        "required": required,
    }
    return json.dumps(doc, sort_keys=True).encode()


def sample_schema() -> bytes:
    props = {name: schema for name, (_, schema) in SAMPLE_FIELDS.items()}
    return _object("solo-ilc controller sample", props, list(SAMPLE_FIELDS))


def path_schema() -> bytes:
    props = {name: schema for name, (_, schema) in PATH_FIELDS.items()}
    return _object("solo-ilc path sample", props, list(PATH_FIELDS))


def event_schema() -> bytes:
    props = {
        "kind": {"type": "string"},
        "message": {"type": "string"},
        "time_boot_ms": {"type": ["integer", "null"]},
        "k": {"type": ["integer", "null"]},
        "data": {"type": "object"},
    }
    return _object("solo-ilc event", props, ["kind", "message", "time_boot_ms", "k", "data"])


def raw_schema() -> bytes:
    """Not a JSON Schema: a note saying how to read the frames (schema encoding 'mavlink')."""
    note = {
        "wire": "one MAVLink v1 or v2 frame per message, bytes exactly as received or sent, "
        "signature included",
        "dialect": "ardupilotmega",
        "codec": f"pymavlink {pymavlink.__version__}",
    }
    return json.dumps(note, sort_keys=True).encode()


_INT = {"int8_t", "uint8_t", "int16_t", "uint16_t", "int32_t", "uint32_t", "int64_t", "uint64_t"}
_HEADER = {
    "type": "object",
    "properties": {k: {"type": "integer"} for k in ("msgid", "sysid", "compid", "seq")}
    | {"signed": {"type": "boolean"}},
}


def is_opaque(msg_class: type[Any]) -> bool:
    """pymavlink's BAD_DATA and UNKNOWN_<id> messages carry bytes, not fields."""
    return not getattr(msg_class, "fieldtypes", None)


def mavlink_schema(msg_class: type[Any], msg_type: str) -> bytes:
    """The JSON Schema of one pymavlink message class as ``mavlink_json`` writes it."""
    if is_opaque(msg_class):
        props: dict[str, Any] = {"reason": {"type": "string"}, "data": {"type": "string"}}
        return _object(f"MAVLink {msg_type} (frame bytes as hex)", props, list(props))
    lengths = dict(zip(msg_class.ordered_fieldnames, msg_class.array_lengths, strict=True))
    units = getattr(msg_class, "fieldunits_by_name", {})
    props = {"_header": _HEADER}
    for name, ftype in zip(msg_class.fieldnames, msg_class.fieldtypes, strict=True):
        if ftype == "char":
            item: dict[str, Any] = {"type": "string"}
        elif ftype in _INT:
            item = {"type": "integer"}
        else:  # float, double: NaN (MAVLink's "unset") is written as null
            item = {"type": ["number", "null"]}
        if lengths.get(name, 0) and ftype != "char":
            item = {"type": "array", "items": item}
        if name in units:
            item["description"] = units[name]
        props[name] = item
    return _object(f"MAVLink {msg_type}", props, ["_header", *msg_class.fieldnames])
