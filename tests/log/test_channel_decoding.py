"""The column decoder: pyarrow's JSON reader and the stdlib path give the same float64 bits,
and wherever the two could differ (nulls, short vectors, wrong types) the stdlib path
decides."""

from __future__ import annotations

import json
import math
import random
import struct
from typing import Any

import numpy as np
import pytest

from solo_ilc.configio import ConfigError
from solo_ilc.log.channel_decoding import LoggedMessage, _arrow_columns, columns
from solo_ilc.log.schemas import SAMPLE_FIELDS

WANTED = ("k", "time_boot_ms", "x1", "u_hat", "saturated", "thrust")


class DamageError(ConfigError):
    pass


def corrupt(at: int, what: str) -> ConfigError:
    return DamageError("log", f"byte {at}", what)


def tricky_floats(rng: random.Random, n: int) -> list[float]:
    edge = [0.0, -0.0, 5e-324, -5e-324, 2.2250738585072014e-308, 1.7976931348623157e308]
    edge += [0.1, 1 / 3, 2.0**-1074 * 3, 9007199254740993.0, 1e23, 8.98846567431158e307]
    out = edge * (n // len(edge))
    while len(out) < n:  # any bit pattern that is a finite double
        (v,) = struct.unpack("<d", rng.getrandbits(64).to_bytes(8, "little"))
        if math.isfinite(v):
            out.append(v)
    return out


def messages(docs: list[dict[str, Any]]) -> list[LoggedMessage]:
    return [
        (i * 10_000_000, json.dumps(d, separators=(",", ":")).encode(), 100 + i)
        for i, d in enumerate(docs)
    ]


def bits(a: np.ndarray) -> bytes:
    return np.ascontiguousarray(a).tobytes()


def test_the_fast_path_reads_every_double_back_to_its_bits() -> None:
    rng = random.Random(3)
    v = tricky_floats(rng, 6000)
    docs = [
        {
            "k": i,
            "time_boot_ms": 60_000 + 10 * i,
            "x1": v[6 * i % len(v) : 6 * i % len(v) + 3] or [1.0, 2.0, 3.0],
            "u_hat": [v[(7 * i) % len(v)], v[(7 * i + 1) % len(v)], v[(7 * i + 2) % len(v)]],
            "saturated": bool(i % 2),
            "thrust": v[(11 * i) % len(v)],
            "x2": [0.0, 0.0, 0.0],  # not asked for: skipped
        }
        for i in range(1500)
    ]
    for d in docs:
        d["x1"] = (d["x1"] + [0.5, 0.5, 0.5])[:3]
    fast = _arrow_columns(messages(docs), SAMPLE_FIELDS, WANTED)
    assert fast is not None  # pyarrow read it: this is its exactness on trial
    got = columns(messages(docs), "/ilc/sample", SAMPLE_FIELDS, "sample", WANTED, corrupt)
    assert set(got) == {"log_time", *WANTED}
    for name in WANTED:
        assert bits(fast[name]) == bits(got[name])
    assert got["k"].dtype == np.int64 and got["saturated"].dtype == np.bool_
    for name in WANTED:
        want = np.array([d[name] for d in docs])
        assert bits(got[name].astype(want.dtype)) == bits(want), name
    # the sign of zero survives (byte-for-byte feedforwards depend on it)
    assert np.signbit(got["thrust"][[i for i, d in enumerate(docs) if d["thrust"] == 0]]).any()


def stdlib(docs: list[dict[str, Any]], name: str) -> np.ndarray:
    """The reference semantics: what the linear reader always did."""
    values = [d[name] for d in docs]
    kind = SAMPLE_FIELDS[name][0]
    if kind == "vec":
        return np.array([[np.nan] * 3 if x is None else x for x in values], np.float64)
    return np.array(values, {"int": np.int64, "bool": np.bool_, "float": np.float64}[kind])


@pytest.mark.parametrize(
    "odd",
    [
        {"x1": None},  # a whole vector null: NaN, on both paths
        {"x1": [1.0, None, 2.0]},  # an element null: NaN
        {"thrust": None},  # a float null: NaN
        {"saturated": None},  # numpy's bool of None
        {"k": 4.0},  # an integral float for an int
        {"thrust": 1},  # an int for a float
    ],
)
def test_what_arrow_would_read_its_own_way_is_read_as_the_stdlib_path_reads_it(
    odd: dict[str, Any],
) -> None:
    base = {"k": 4, "time_boot_ms": 1, "x1": [0.1, 0.2, 0.3], "u_hat": [1.0, 2.0, 3.0]}
    base |= {"saturated": False, "thrust": 0.5}
    docs = [dict(base, k=i) for i in range(4)] + [base | odd]
    got = columns(messages(docs), "/ilc/sample", SAMPLE_FIELDS, "sample", WANTED, corrupt)
    for name in WANTED:
        want = stdlib(docs, name)
        assert got[name].dtype == want.dtype and bits(got[name]) == bits(want), name


@pytest.mark.parametrize(
    ("payload", "what"),
    [
        (b'{"k":1,"time_boot_ms":2,"x1":[1,2],"u_hat":[1,2,3],"saturated":false,"thrust":1}', ""),
        (b'{"time_boot_ms":2,"x1":[1,2,3],"u_hat":[1,2,3],"saturated":false,"thrust":1}', "'k'"),
        (b'{"k":1,"time_boot_ms":2,"x1":[1,2,3],"u_hat":"x","saturated":false,"thrust":1}', ""),
        (
            b'{"k":1,"time_boot_ms":2,\n"x1":[1,2,3],"u_hat":[1,2,3],"saturated":1,"thrust":1',
            "JSON",
        ),
    ],
)
def test_a_malformed_record_is_damage_named_by_its_offset(payload: bytes, what: str) -> None:
    good = b'{"k":0,"time_boot_ms":2,"x1":[1,2,3],"u_hat":[1,2,3],"saturated":false,"thrust":1}'
    msgs = [(0, good, 50), (1, payload, 80)]
    with pytest.raises(DamageError, match=r"byte (50|80): /ilc/sample: ") as err:
        columns(msgs, "/ilc/sample", SAMPLE_FIELDS, "sample", WANTED, corrupt)
    assert what in str(err.value)


def test_a_field_older_logs_lack_takes_its_default_and_a_null_one_is_damage() -> None:
    base = {"k": 0, "time_boot_ms": 1, "x1": [0.1, 0.2, 0.3], "u_hat": [1.0, 2.0, 3.0]}
    base |= {"saturated": False, "thrust": 0.5}
    wanted = (*WANTED, "ahead")
    old = messages([dict(base, k=i) for i in range(5)])  # a log from before "ahead"
    fast = _arrow_columns(old, SAMPLE_FIELDS, wanted, {"ahead": 0})
    assert fast is not None and fast["ahead"].dtype == np.int64 and not fast["ahead"].any()
    got = columns(
        old, "/ilc/sample", SAMPLE_FIELDS, "sample", wanted, corrupt, defaults={"ahead": 0}
    )
    assert bits(got["ahead"]) == bits(np.zeros(5, np.int64))
    # some records have it, one lacks it: the stdlib path fills that one in
    mixed = messages([dict(base, k=i, ahead=2) for i in range(4)] + [dict(base, k=4)])
    assert _arrow_columns(mixed, SAMPLE_FIELDS, wanted, {"ahead": 0}) is None
    got = columns(
        mixed, "/ilc/sample", SAMPLE_FIELDS, "sample", wanted, corrupt, defaults={"ahead": 0}
    )
    assert got["ahead"].tolist() == [2, 2, 2, 2, 0]
    # a record that says null is not one that lacks it
    null = messages([dict(base, k=i, ahead=None) for i in range(3)])
    with pytest.raises(DamageError, match="malformed sample"):
        columns(
            null, "/ilc/sample", SAMPLE_FIELDS, "sample", wanted, corrupt, defaults={"ahead": 0}
        )
    # without defaults, a record lacking a wanted field is damage as before
    with pytest.raises(DamageError, match="'ahead'"):
        columns(old, "/ilc/sample", SAMPLE_FIELDS, "sample", wanted, corrupt)
