"""The indexed reader: what replay reads of a whole log, through the summary, equals what
the linear walk reads; any log it cannot vouch for (cut, damaged anywhere, rewritten
without message indexes or data CRC) gets the linear walk's verdict, word for word."""

from __future__ import annotations

import random
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.records import Chunk
from mcap.writer import CompressionType, IndexType, Writer
from pass_fixture import (
    FlownPass,
    first_feedforward,
    fly_pass,
    fly_sine_pass,
    make_learner,
    solo_sine,
)
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from test_damaged_log import flipped, record_map

from solo_ilc.log import (
    CorruptLogError,
    IterationLog,
    IterationLogWriter,
    PassHeader,
    Selection,
    names,
    read_iteration_log,
    read_selected,
)
from solo_ilc.log.iteration_reader import read_linear
from solo_ilc.replay.mcap_replay import REPLAY_READ


@pytest.fixture(scope="module")
def flown(tmp_path_factory: pytest.TempPathFactory) -> FlownPass:
    return fly_sine_pass(tmp_path_factory.mktemp("run"), frozenset({5, 6, 90}))


def same(a: IterationLog, b: IterationLog, fields: tuple[str, ...]) -> None:
    assert (a.complete, a.reason, a.readable_bytes, a.size) == (
        b.complete,
        b.reason,
        b.readable_bytes,
        b.size,
    )
    assert a.metadata == b.metadata and a.attachments == b.attachments
    assert a.events == b.events and a.channels == b.channels
    assert a.message_counts == b.message_counts
    for name in ("log_time", *fields):
        x, y = getattr(a.samples, name), getattr(b.samples, name)
        assert x.dtype == y.dtype and x.tobytes() == y.tobytes(), name


def test_a_whole_log_is_read_through_its_indexes_as_the_linear_walk_reads_it(
    flown: FlownPass,
) -> None:
    fast = read_selected(flown.path, REPLAY_READ)
    slow = read_linear(flown.path, REPLAY_READ)
    assert (fast.read_by, slow.read_by) == ("index", "linear")
    same(fast, slow, REPLAY_READ.sample_fields)
    np.testing.assert_array_equal(fast.samples.x1, flown.x1[flown.valid])
    full = read_iteration_log(flown.path)
    assert fast.message_counts[names.raw_topic("in")] == len(flown.received)
    assert fast.message_counts == {t: n for t, n in full.message_counts.items()}
    assert len(full.raw) == 2 * len(flown.received)


def test_replay_decodes_no_channel_and_no_field_it_does_not_need(flown: FlownPass) -> None:
    log = read_selected(flown.path, REPLAY_READ)
    assert log.read_by == "index"
    # the MAVLink channels are in the file, and counted, but not one of them decoded (the
    # TIMESYNC answers would be: this pass has none)
    assert log.message_counts[names.mavlink_topic("in", "ATTITUDE")] == len(flown.received)
    assert log.raw == () and log.mavlink == ()
    with pytest.raises(AttributeError, match=r"/ilc/sample\.x_d was not read"):
        _ = log.samples.x_d
    everything = read_selected(flown.path, Selection())  # asked for: read, linearly
    assert everything.read_by == "linear" and len(everything.raw) == 2 * len(flown.received)


def test_the_timesync_answers_learning_is_timed_by_are_read_through_the_indexes(
    tmp_path: Path,
) -> None:
    mission = solo_sine()
    learner = make_learner(mission)
    ff = first_feedforward(mission, learner)
    p = fly_pass(tmp_path / "iter-0000.mcap", mission, learner, ff, answer_ms=40).path
    fast, slow = read_selected(p, REPLAY_READ), read_iteration_log(p, decode_mavlink=False)
    assert fast.read_by == "index" and {m.msg_type for m in fast.mavlink} == {"TIMESYNC"}
    everything = read_iteration_log(p)
    np.testing.assert_array_equal(fast.applied_delay_ms(), everything.applied_delay_ms())
    np.testing.assert_array_equal(fast.applied_delay_ms(), slow.applied_delay_ms())
    assert np.all(fast.applied_delay_ms() == 40.0)  # every sample answered
    np.testing.assert_array_equal(fast.learning_delay(), everything.learning_delay())
    assert np.all(fast.learning_delay() == 2)  # 40 ms at dt 0.02 s, nothing aimed ahead
    # a log read without them cannot say when its targets arrived: refused, not guessed
    bare = read_selected(p, Selection(mavlink=False, raw=False, mavlink_topics=()))
    assert bare.mavlink == ()
    with pytest.raises(ValueError, match="TIMESYNC was not read"):
        bare.learning_delay()


def test_a_cut_log_has_no_summary_and_gets_the_linear_walk(
    flown: FlownPass, tmp_path: Path
) -> None:
    data = flown.path.read_bytes()
    rng = random.Random(8)
    for cut in sorted(
        {len(data) - 1, len(data) - 8, len(data) - 40, len(data) // 2}
        | {rng.randrange(8, len(data)) for _ in range(4)}
    ):
        p = tmp_path / f"cut-{cut}.mcap"
        p.write_bytes(data[:cut])
        fast, slow = read_selected(p, REPLAY_READ), read_linear(p, REPLAY_READ)
        assert fast.read_by == "linear" and not fast.complete, cut
        same(fast, slow, REPLAY_READ.sample_fields)


def errors(p: Path) -> tuple[str, str]:
    out = []
    for read in (lambda: read_selected(p, REPLAY_READ), lambda: read_iteration_log(p)):
        with pytest.raises(CorruptLogError) as err:
            read()
        out.append(str(err.value))
    return out[0], out[1]


def test_damage_anywhere_is_refused_as_the_linear_walk_refuses_it(
    flown: FlownPass, tmp_path: Path
) -> None:
    data = flown.path.read_bytes()
    records = record_map(flown.path)
    chunks = [(s, e) for s, e, r, _ in records if isinstance(r, Chunk)]
    summary = next(s for s, _, r, _ in records if type(r).__name__ == "Statistics")
    attachment = next(s for s, _, r, _ in records if type(r).__name__ == "Attachment")
    rng = random.Random(2)
    places = {"magic": 1, "summary": summary + 12, "footer": len(data) - 12}
    places |= {f"chunk {i}": rng.randrange(s + 60, e) for i, (s, e) in enumerate(chunks[:4])}
    places |= {"message index": chunks[2][1] + 20, "attachment": attachment + 30}
    for name, at in places.items():
        p = tmp_path / f"{name}.mcap"
        p.write_bytes(flipped(data, at))
        fast, slow = errors(p)
        assert fast == slow, name
        assert fast.startswith(f"{p}: byte "), fast


def heartbeat(seq: int) -> mavlink.MAVLink_heartbeat_message:
    msg = mavlink.MAVLink_heartbeat_message(2, 3, 81, 4, 4, 3)
    msg.pack(mavlink.MAVLink(None, srcSystem=1, srcComponent=1))
    return msg


def test_a_damaged_chunk_of_only_channels_replay_skips_refuses_the_log(tmp_path: Path) -> None:
    """The choice: a log damaged anywhere is refused, even where replay would not look.
    The damage says the storage or the copy is bad; finding it costs one CRC pass (the
    chunk is not decompressed), and the linear walk names the byte."""
    mission = solo_sine()
    learner = make_learner(mission)
    ff = first_feedforward(mission, learner)
    path = tmp_path / "iter-0000.mcap"
    header = PassHeader("test-run", 0, mission, learner, ff)
    with IterationLogWriter(path, header, now=60.0) as log:
        law = learner.law()
        for k in range(20):
            s = law.step(k, (0.0, 0.0, 0.25), (0.0, 0.0, 0.0))
            t = 60.0 + 0.02 * k
            log.sample(s, s.u_hat, (0.0, 0.0, 0.0), time_boot_ms=round(t * 1000), thrust=0.5, now=t)
        for i in range(40):  # 2 s of heartbeats alone: chunks of MAVLink channels only
            log.mavlink("in", heartbeat(i), 61.0 + 0.05 * i)
        log.finish("completed")
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    sample_id = next(c for c, ch in summary.channels.items() if ch.topic == names.TOPIC_SAMPLE)
    skipped = [c for c in summary.chunk_indexes if sample_id not in c.message_index_offsets]
    assert skipped and all(
        summary.channels[cid].topic.startswith("/mavlink/")
        for c in skipped
        for cid in c.message_index_offsets
    )
    whole = read_selected(path, REPLAY_READ)
    assert whole.read_by == "index" and len(whole.samples) == 20
    chunk = skipped[-1]
    p = tmp_path / "damaged.mcap"
    p.write_bytes(flipped(path.read_bytes(), chunk.chunk_start_offset + chunk.chunk_length - 5))
    fast, slow = errors(p)
    assert fast == slow and fast.startswith(f"{p}: byte {chunk.chunk_start_offset}: chunk"), fast


Edit = Callable[[str, bytes], "bytes | None"]  # (topic, payload) -> payload, None: dropped


def rewrite(src_path: Path, p: Path, options: dict[str, object], edit: Edit | None = None) -> Path:
    """``src_path`` copied record by record through the mcap library's Writer (each
    message's payload through ``edit``)."""
    with open(src_path, "rb") as src, open(p, "wb") as out:
        reader = make_reader(src)
        w = Writer(out, **{"enable_data_crcs": True, **options})  # type: ignore[arg-type]
        w.start()
        schema_ids: dict[int, int] = {}
        channel_ids: dict[int, int] = {}
        for schema, channel, msg in reader.iter_messages(log_time_order=False):
            if channel.id not in channel_ids:
                assert schema is not None
                if schema.id not in schema_ids:
                    schema_ids[schema.id] = w.register_schema(
                        schema.name, schema.encoding, schema.data
                    )
                channel_ids[channel.id] = w.register_channel(
                    channel.topic, channel.message_encoding, schema_ids[schema.id]
                )
            data = msg.data if edit is None else edit(channel.topic, msg.data)
            if data is not None:
                w.add_message(channel_ids[channel.id], msg.log_time, data, msg.publish_time)
        for m in reader.iter_metadata():
            w.add_metadata(m.name, m.metadata)
        for a in reader.iter_attachments():
            w.add_attachment(a.log_time, a.create_time, a.name, a.media_type, a.data)
        w.finish()
    return p


@pytest.mark.parametrize(
    ("why", "options"),
    [
        ("no message indexes", {"index_types": IndexType.ALL & ~IndexType.MESSAGE}),
        ("no data CRC", {"enable_data_crcs": False}),
        ("no summary CRC", {"enable_crcs": False}),
        ("unchunked", {"use_chunking": False}),
    ],
)
def test_a_log_rewritten_without_what_the_index_needs_is_read_linearly(
    flown: FlownPass, tmp_path: Path, why: str, options: dict[str, object]
) -> None:
    """Another tool's copy of a log (the mcap library's Writer, other options): the index
    cannot vouch for it, so it is read the linear way, and reads the same."""
    p = rewrite(flown.path, tmp_path / "rewritten.mcap", options)
    fast, slow = read_selected(p, REPLAY_READ), read_linear(p, REPLAY_READ)
    assert fast.read_by == "linear", why
    assert fast.complete and len(fast.samples) == int(flown.valid.sum())
    np.testing.assert_array_equal(fast.samples.x1, flown.x1[flown.valid])
    assert fast.metadata == slow.metadata and fast.attachments == slow.attachments


def test_uncompressed_chunks_are_read_through_the_index(flown: FlownPass, tmp_path: Path) -> None:
    p = rewrite(flown.path, tmp_path / "plain.mcap", {"compression": CompressionType.NONE})
    fast, slow = read_selected(p, REPLAY_READ), read_linear(p, REPLAY_READ)
    assert fast.read_by == "index"
    same(fast, slow, REPLAY_READ.sample_fields)
    np.testing.assert_array_equal(fast.samples.x1, flown.x1[flown.valid])
