"""The /ilc/sample_block channel: a pass's controller samples again, as fixed-layout rows.

/ilc/sample holds one JSON document per sample, which every viewer plots (Foxglove,
PlotJuggler, ``mcap cat``); reading it back is a JSON parse of every field of every sample.
For a 10-minute pass at 100 Hz that parse (pyarrow's, already the fastest we found) was
0.35 s of replay's 0.78 s, where issue 12 asks replay to be 3x faster than pymavlink's
1.68 s parse of the same pass's frames. So the writer also keeps each sample as a row of
``ROW`` (little-endian, packed, the fields of /ilc/sample in its order, ``log_time_ns``
first, a null ``S_prev`` as NaN, ``saturated`` one byte) and writes the rows gathered since
the last one as one message whenever it closes a chunk, and at the end. The indexed reader
takes the samples from these rows when they account for every /ilc/sample message the
file's indexes list, at the same log times; otherwise, and always for a cut or doubtful
log, the JSON is read (the linear walk's reference). Both give the same arrays
(tests/log/test_sample_block.py).

The schema record names the layout (``layout()``: JSON, numpy's dtype description); a
reader that finds another layout reads the JSON instead.
"""

from __future__ import annotations

import json
import struct
from typing import Any

import numpy as np

from solo_ilc.log.schemas import SAMPLE_FIELDS

MESSAGE_ENCODING = "x-solo-ilc-rows"
SCHEMA_ENCODING = "x-solo-ilc-layout"

# per kind of /ilc/sample field: its numpy field (type, shape) and its struct code
_KINDS: dict[str, tuple[str, tuple[int, ...], str]] = {
    "int": ("<i8", (), "q"),
    "float": ("<f8", (), "d"),
    "bool": ("u1", (), "B"),
    "vec": ("<f8", (3,), "3d"),
}
_FIELDS = [("log_time_ns", "int"), *((n, kind) for n, (kind, _) in SAMPLE_FIELDS.items())]
ROW = np.dtype([(n, _KINDS[kind][0], _KINDS[kind][1]) for n, kind in _FIELDS])
# The same layout packed a row at a time as each sample is logged: a few microseconds after
# its target has gone out, where building the block as a numpy array at the chunk's end
# took 0.5 ms of the event loop once a second, in the way of the next sample's target.
_PACK = struct.Struct("<" + "".join(_KINDS[kind][2] for _, kind in _FIELDS))
_VEC = tuple((n, kind == "vec") for n, (kind, _) in SAMPLE_FIELDS.items())
_NAN3 = (float("nan"),) * 3
assert _PACK.size == ROW.itemsize


def layout() -> bytes:
    """The schema record's data: the row layout, as numpy describes it."""
    return json.dumps({"byte_order": "little", "row": ROW.descr}).encode()


def layout_matches(data: bytes) -> bool:
    try:
        doc = json.loads(data)
        return bool(np.dtype([tuple(f) for f in doc["row"]]) == ROW)
    except (ValueError, TypeError, KeyError):
        return False


class BlockBuffer:
    """The rows of the samples logged since the last block was taken."""

    def __init__(self) -> None:
        self._rows = bytearray()
        self._last_ns = 0

    def add(self, log_time_ns: int, rec: dict[str, Any]) -> None:
        """One /ilc/sample record (its fields by name, as the JSON has them; a null
        vector, ``S_prev`` after a gap, as NaN)."""
        flat: list[Any] = [log_time_ns]
        for name, vec in _VEC:
            v = rec[name]
            if vec:
                flat.extend(_NAN3 if v is None else v)
            else:
                flat.append(v)
        self._rows += _PACK.pack(*flat)
        self._last_ns = log_time_ns

    @property
    def pending(self) -> bool:
        return bool(self._rows)

    def take(self) -> bytes:
        """The rows gathered so far (``pending``) as one message's payload; forgets them."""
        payload = bytes(self._rows)
        self._rows = bytearray()
        return payload

    @property
    def last_log_time_ns(self) -> int:
        return self._last_ns


def rows_of(payloads: list[bytes]) -> np.ndarray | None:
    """The rows of these block messages, in order; None if one is not whole rows."""
    if any(len(p) % ROW.itemsize for p in payloads):
        return None
    return np.frombuffer(b"".join(payloads), dtype=ROW)


def columns_of(rows: np.ndarray, wanted: tuple[str, ...]) -> dict[str, Any]:
    """The columns ``Samples`` holds (``log_time`` in s, each wanted field), as the JSON
    reader builds them."""
    cols: dict[str, Any] = {"log_time": rows["log_time_ns"] / 1e9}
    for name in wanted:
        kind = SAMPLE_FIELDS[name][0]
        col = rows[name]
        cols[name] = col.astype(bool) if kind == "bool" else np.array(col, dtype=col.dtype.base)
    return cols
