"""/ilc/sample_block: the samples as binary rows, which the indexed reader takes instead of
the JSON when they account for every sample, and the JSON (the reference) otherwise."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from pass_fixture import (
    FlownPass,
    fly_sine_pass,
)
from test_indexed_reader import rewrite

from solo_ilc.log import Selection, names, read_selected
from solo_ilc.log.iteration_reader import read_linear
from solo_ilc.log.sample_block import ROW, columns_of, layout_matches, rows_of
from solo_ilc.log.schemas import SAMPLE_FIELDS
from solo_ilc.replay.mcap_replay import REPLAY_READ


@pytest.fixture(scope="module")
def flown(tmp_path_factory: pytest.TempPathFactory) -> FlownPass:
    return fly_sine_pass(tmp_path_factory.mktemp("run"), frozenset({5, 6, 90}))


def _blocks(path: Path) -> list[bytes]:
    with open(path, "rb") as f:
        return [m.data for _, _, m in make_reader(f).iter_messages([names.TOPIC_SAMPLE_BLOCK])]


def test_the_rows_hold_what_the_json_holds_field_for_field(flown: FlownPass) -> None:
    blocks = _blocks(flown.path)
    assert len(blocks) >= 19  # one a chunk: a second of a 20 s pass each
    rows = rows_of(blocks)
    assert rows is not None
    fields = tuple(SAMPLE_FIELDS)
    rowcols = columns_of(rows, fields)
    read = read_linear(flown.path, Selection(sample_fields=fields, mavlink=False, raw=False))
    assert set(rowcols) == set(read.samples.columns)
    for name, col in read.samples.columns.items():
        got = rowcols[name]
        assert got.dtype == col.dtype and got.shape == col.shape, name
        np.testing.assert_array_equal(got, col, err_msg=name)
    assert np.isnan(rowcols["S_prev"]).any()  # after the dropped samples: null in the JSON


def test_the_indexed_reader_takes_the_rows(flown: FlownPass, tmp_path: Path) -> None:
    """A copy whose rows say another target than its JSON: what the indexed reader returns
    is the rows' (and the linear walk's the JSON's)."""

    def edit(topic: str, data: bytes) -> bytes:
        if topic != names.TOPIC_SAMPLE_BLOCK:
            return data
        rows = np.frombuffer(data, ROW).copy()
        rows["u_hat"] += 0.25
        return rows.tobytes()

    p = rewrite(flown.path, tmp_path / "edited.mcap", {}, edit)
    fast, slow = read_selected(p, REPLAY_READ), read_linear(p, REPLAY_READ)
    assert fast.read_by == "index"
    np.testing.assert_allclose(fast.samples.u_hat, slow.samples.u_hat + 0.25)


@pytest.mark.parametrize("damage", ["a block dropped", "a row cut", "a log time moved"])
def test_rows_that_do_not_account_for_the_samples_are_not_used(
    flown: FlownPass, tmp_path: Path, damage: str
) -> None:
    seen = {"blocks": 0}

    def edit(topic: str, data: bytes) -> bytes | None:
        if topic != names.TOPIC_SAMPLE_BLOCK:
            return data
        seen["blocks"] += 1
        if seen["blocks"] != 3:
            return data
        if damage == "a block dropped":
            return None
        if damage == "a row cut":
            return data[: -ROW.itemsize]
        rows = np.frombuffer(data, ROW).copy()
        rows["log_time_ns"][0] += 1
        return rows.tobytes()

    p = rewrite(flown.path, tmp_path / "damaged.mcap", {}, edit)
    fast, slow = read_selected(p, REPLAY_READ), read_linear(p, REPLAY_READ)
    assert fast.read_by == "linear"
    assert len(fast.samples) == int(flown.valid.sum())
    np.testing.assert_array_equal(fast.samples.x1, flown.x1[flown.valid])
    np.testing.assert_array_equal(fast.samples.u_hat, slow.samples.u_hat)


def test_another_layout_is_not_read_as_this_one() -> None:
    assert layout_matches(json.dumps({"byte_order": "little", "row": ROW.descr}).encode())
    fewer = np.dtype(ROW.descr[:-1])  # a layout without the last field
    assert not layout_matches(json.dumps({"byte_order": "little", "row": fewer.descr}).encode())
    assert not layout_matches(b"not json")
