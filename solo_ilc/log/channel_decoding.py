"""The JSON payloads of a pass log's own channels into arrays and events.

Both readers (the linear walk and the indexed one) hand their messages here as
``(log_time_ns, payload, at)``, ``at`` being the byte offset of the record that holds the
message (its chunk): what a damage message names.

Columns are parsed by pyarrow's JSON reader (one C++ pass over the text, only the fields
asked for) and, whenever it refuses the text or finds what the stdlib path treats in its
own way (a null, a vector that is not three numbers), by ``json`` again: that path is the
reference, so the result, or the error naming the record, is the same either way. Both
read a float's repr back to the same float64 (tests/log/test_channel_decoding.py).
"""

from __future__ import annotations

import io
import json
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.json as pa_json

from solo_ilc.configio import ConfigError

LoggedMessage = tuple[int, bytes, int]  # log time (ns), payload, offset of its record
Fields = dict[str, tuple[str, dict[str, Any]]]  # name: (kind, JSON schema), schemas.py
Corrupt = Callable[[int, str], ConfigError]  # (byte offset, what) -> the error to raise

_ARROW_TYPES = {
    "int": pa.int64(),
    "float": pa.float64(),
    "bool": pa.bool_(),
    "vec": pa.list_(pa.float64()),
}
_NUMPY_TYPES = {"int": np.int64, "float": np.float64, "bool": np.bool_}
_MAX_BLOCK = (1 << 31) - 1  # pyarrow's block size is an int32


def decoded(msgs: Sequence[LoggedMessage], topic: str, corrupt: Corrupt) -> list[tuple[int, Any]]:
    """(log time, document) of each message; a payload that is not JSON is damage."""
    try:
        docs = json.loads(b"[" + b",".join(d for _, d, _ in msgs) + b"]")
    except (json.JSONDecodeError, UnicodeDecodeError):
        for _, d, at in msgs:  # find the culprit to name its chunk
            try:
                json.loads(d)
            except (json.JSONDecodeError, UnicodeDecodeError) as exc:
                raise corrupt(at, f"{topic}: a message is not JSON: {exc}") from exc
        raise
    return [(t, doc) for (t, _, _), doc in zip(msgs, docs, strict=True)]


def columns(
    msgs: Sequence[LoggedMessage],
    topic: str,
    fields: Fields,
    what: str,
    wanted: Sequence[str],
    corrupt: Corrupt,
    *,
    defaults: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """``log_time`` (s) and each ``wanted`` field as a numpy column ("vec": (N, 3), a null
    vector NaN); a record without a wanted field or with a field of the wrong type is
    damage, named by its record's offset. A field of ``defaults`` (one logs written before
    it lack) takes its default where a record lacks it."""
    defaults = defaults or {}
    ns = np.fromiter((t for t, _, _ in msgs), dtype=np.int64, count=len(msgs))
    cols: dict[str, Any] = {"log_time": ns / 1e9}
    fast = _arrow_columns(msgs, fields, wanted, defaults)
    if fast is not None:
        return cols | fast
    docs = decoded(msgs, topic, corrupt)
    try:
        for name in wanted:
            kind = fields[name][0]
            if name in defaults:
                values = [d.get(name, defaults[name]) for _, d in docs]
            else:
                values = [d[name] for _, d in docs]
            if kind == "vec":
                nan3 = [np.nan] * 3
                arr = np.array([nan3 if v is None else v for v in values], dtype=np.float64)
                cols[name] = arr.reshape(len(values), 3)
            elif kind == "int":
                cols[name] = np.array(values, dtype=np.int64)
            elif kind == "bool":
                cols[name] = np.array(values, dtype=np.bool_)
            else:
                cols[name] = np.array(values, dtype=np.float64)
    except (KeyError, TypeError, ValueError) as exc:
        at = msgs[0][2] if msgs else 0
        raise corrupt(at, f"{topic}: malformed {what} ({exc!r})") from exc
    return cols


def _arrow_columns(
    msgs: Sequence[LoggedMessage],
    fields: Fields,
    wanted: Sequence[str],
    defaults: Mapping[str, Any] | None = None,
) -> dict[str, Any] | None:
    """The columns through pyarrow, or None where the stdlib path must decide: text it
    refuses, a row count that is not the message count, a null anywhere but a whole vector,
    a vector that is not three numbers, a field of ``defaults`` that some records have."""
    defaults = defaults or {}
    if not msgs:
        return None
    text = b"\n".join(d for _, d, _ in msgs)
    if text.count(b"\n") != len(msgs) - 1:
        return None  # one message per line is what the reader splits on
    schema = pa.schema([(name, _ARROW_TYPES[fields[name][0]]) for name in wanted])
    try:
        table = pa_json.read_json(
            io.BytesIO(text),
            read_options=pa_json.ReadOptions(
                use_threads=False, block_size=min(len(text) + 1, _MAX_BLOCK)
            ),
            parse_options=pa_json.ParseOptions(
                explicit_schema=schema, unexpected_field_behavior="ignore"
            ),
        )
    except (pa.ArrowException, ValueError):
        return None
    if table.num_rows != len(msgs):
        return None
    out: dict[str, Any] = {}
    for name in wanted:
        col = table.column(name).combine_chunks()
        if name in defaults and col.null_count:
            # pyarrow reads an absent field and a null alike. Absent from every record (no
            # key in the text, none escaped) is an older log: its default. Anything else,
            # the stdlib path decides which records lack it and which are damage.
            if col.null_count != len(col) or f'"{name}"'.encode() in text or b"\\" in text:
                return None
            kind = fields[name][0]
            out[name] = np.full(len(col), defaults[name], dtype=_NUMPY_TYPES[kind])
            continue
        if fields[name][0] != "vec":
            if col.null_count:
                return None
            out[name] = col.to_numpy(zero_copy_only=False)
            continue
        lengths = col.value_lengths().fill_null(3).to_numpy(zero_copy_only=False)
        values = col.flatten()
        if np.any(lengths != 3) or values.null_count:
            return None
        values = values.to_numpy(zero_copy_only=False)
        arr = np.full((len(col), 3), np.nan)
        present = ~col.is_null().to_numpy(zero_copy_only=False)
        arr[present] = values.reshape(-1, 3)
        out[name] = arr
    return out
