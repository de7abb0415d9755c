"""Logs cut short or damaged: a cut file yields exactly what precedes the cut, marked
incomplete; damage raises an error naming the file and the byte; a writer killed with
SIGKILL leaves a file readable up to its last flush."""

from __future__ import annotations

import json
import random
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from killing import run_and_kill
from mcap.records import Attachment, Channel, Chunk, Message, Metadata
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.writer import Writer
from pass_fixture import FlownPass, first_feedforward, fly_pass, make_learner, solo_sine

from solo_ilc.log import CorruptLogError, IncompleteLogError, names, read_iteration_log

HERE = Path(__file__).resolve().parent


@pytest.fixture(scope="module")
def flown(tmp_path_factory: pytest.TempPathFactory) -> FlownPass:
    run = tmp_path_factory.mktemp("run")
    mission = solo_sine()
    learner = make_learner(mission)
    return fly_pass(run / "iter-0000.mcap", mission, learner, first_feedforward(mission, learner))


def record_map(path: Path) -> list[tuple[int, int, Any, int]]:
    """(start, end, record, samples in it) of every top-level record, from the mcap
    library's own reader: the independent account of what a cut at a byte leaves."""
    with open(path, "rb") as f:
        reader = StreamReader(f, emit_chunks=True)
        out = []
        start = 8
        sample_channel = None
        for rec in reader.records:
            end = f.tell()
            samples = 0
            if isinstance(rec, Chunk):
                for r in breakup_chunk(rec):
                    if isinstance(r, Channel) and r.topic == names.TOPIC_SAMPLE:
                        sample_channel = r.id
                    if isinstance(r, Message) and r.channel_id == sample_channel:
                        samples += 1
            out.append((start, end, rec, samples))
            start = end
        return out


def test_cut_at_many_offsets_gives_the_prefix_and_says_so(flown: FlownPass, tmp_path: Path) -> None:
    data = flown.path.read_bytes()
    records = record_map(flown.path)
    chunks = [(s, e) for s, e, r, _ in records if isinstance(r, Chunk)]
    rng = random.Random(5)
    offsets = {0, 3, 8, 12, len(data) - 1, len(data) - 8, len(data) - 30}
    offsets |= {s for s, _ in chunks[:3]} | {e for _, e in chunks[-3:]}
    offsets |= {rng.randrange(s + 1, e) for s, e in rng.sample(chunks, 6)}
    offsets |= {rng.randrange(8, len(data)) for _ in range(10)}
    for cut in sorted(offsets):
        p = tmp_path / f"cut-{cut}.mcap"
        p.write_bytes(data[:cut])
        log = read_iteration_log(p)
        assert not log.complete, cut
        assert log.reason.startswith("truncated"), log.reason
        whole = [(s, e, r, k) for s, e, r, k in records if e <= cut]
        assert len(log.samples) == sum(k for *_, k in whole), cut
        assert set(log.metadata) == {r.name for *_, r, _ in whole if isinstance(r, Metadata)}
        assert set(log.attachments) == {r.name for *_, r, _ in whole if isinstance(r, Attachment)}
        # Whatever was read is a clean prefix of the pass: k = 0, 1, 2, ...
        np.testing.assert_array_equal(log.samples.k, np.arange(len(log.samples)))
        if len(log.samples):
            np.testing.assert_array_equal(log.samples.x1, flown.x1[: len(log.samples)])
    print(f"{len(offsets)} cuts, {len(chunks)} chunks in a {len(data)}-byte file")


def test_a_cut_log_cannot_be_learned_from_by_accident(flown: FlownPass, tmp_path: Path) -> None:
    p = tmp_path / "early.mcap"
    p.write_bytes(flown.path.read_bytes()[:200])
    log = read_iteration_log(p)
    assert not log.complete and log.outcome is None
    with pytest.raises(IncompleteLogError, match=rf"{p}: {names.META_LEARNING}: metadata missing"):
        log.learner()


def flipped(data: bytes, at: int) -> bytes:
    b = bytearray(data)
    b[at] ^= 0x5A
    return bytes(b)


def test_damage_is_an_error_naming_the_file_and_the_byte(flown: FlownPass, tmp_path: Path) -> None:
    data = flown.path.read_bytes()
    records = record_map(flown.path)
    chunk_start, chunk_end = next((s, e) for s, e, r, _ in records if isinstance(r, Chunk))
    meta_start, meta_end = next((s, e) for s, e, r, _ in records if isinstance(r, Metadata))
    cases = {
        "magic": (1, "not an MCAP file"),
        "chunk": ((chunk_start + chunk_end) // 2, f"byte {chunk_start}: chunk"),
        "metadata": (meta_end - 3, "data section crc validation failed"),
    }
    for name, (at, message) in cases.items():
        p = tmp_path / f"{name}.mcap"
        p.write_bytes(flipped(data, at))
        with pytest.raises(CorruptLogError) as err:
            read_iteration_log(p)
        assert str(err.value).startswith(f"{p}: byte "), str(err.value)
        assert message in str(err.value), str(err.value)
    del meta_start


def test_a_summary_that_disagrees_with_the_data_is_an_error(
    flown: FlownPass, tmp_path: Path
) -> None:
    data = flown.path.read_bytes()
    stats_at = next(s for s, _, r, _ in record_map(flown.path) if type(r).__name__ == "Statistics")
    p = tmp_path / "stats.mcap"
    p.write_bytes(flipped(data, stats_at + 9))  # the low byte of message_count
    with pytest.raises(CorruptLogError, match="summary statistics"):
        read_iteration_log(p)


def test_a_sample_that_is_not_json_is_an_error(flown: FlownPass, tmp_path: Path) -> None:
    # A broken payload written with the mcap library's Writer, as a buggy writer would.
    p = tmp_path / "badjson.mcap"
    with open(p, "wb") as f:
        w = Writer(f)
        w.start()
        sid = w.register_schema(names.SCHEMA_SAMPLE, "jsonschema", b"{}")
        ch = w.register_channel(names.TOPIC_SAMPLE, "json", sid)
        w.add_message(ch, 1, b'{"k": 0,', 1)
        w.finish()
    with pytest.raises(CorruptLogError, match=r"byte \d+: /ilc/sample: a message is not JSON"):
        read_iteration_log(p)


CHILD = """
import sys, time
sys.path.insert(0, {here!r})
from pathlib import Path
import pass_fixture as pf
from solo_ilc.log import IterationLogWriter
mission = pf.solo_sine()
learner = pf.make_learner(mission)
ff = pf.first_feedforward(mission, learner)
orig_sample, orig_flush = IterationLogWriter.sample, IterationLogWriter.maybe_flush
def slow(self, *a, **kw):
    orig_sample(self, *a, **kw)
    time.sleep(0.002)
def reporting(self, now):
    done = orig_flush(self, now)
    if done:
        print("flushed", self._samples, flush=True)
    return done
IterationLogWriter.sample = slow
IterationLogWriter.maybe_flush = reporting
print("ready", flush=True)
pf.fly_pass(Path(sys.argv[1]), mission, learner, ff, flush_interval=0.2)
print("finished", flush=True)
"""


def test_kill_9_mid_pass_leaves_a_file_readable_to_its_last_flush(tmp_path: Path) -> None:
    rng = random.Random(11)
    seen = []
    for attempt in range(3):
        path = tmp_path / f"iter-{attempt:04d}.mcap"
        printed = run_and_kill(CHILD.format(here=str(HERE)), [str(path)], rng.uniform(0.2, 1.2))
        flushed = [int(x.split()[1]) for x in printed.split("\n") if x.startswith("flushed")]
        log = read_iteration_log(path)
        assert not log.complete and log.reason.startswith("truncated")
        assert log.outcome is None
        assert names.META_LEARNING in log.metadata and names.ATTACH_FEEDFORWARD in log.attachments
        np.testing.assert_array_equal(log.samples.k, np.arange(len(log.samples)))
        # Everything written before the last flush (every 0.2 s of vehicle time, 10
        # samples at 50 Hz) survived; at most what came after it was lost.
        last_flush = flushed[-1] if flushed else 0
        assert last_flush <= len(log.samples) <= last_flush + 11
        seen.append(len(log.samples))
        json.dumps(log.metadata)  # the metadata read back is plain JSON data
    print(f"samples readable after each kill: {seen}")
    assert max(seen) > 0


@pytest.mark.parametrize("kind", ["opcode", "length"])
def test_a_record_header_overwritten_mid_file_is_damage_not_a_cut(
    flown: FlownPass, tmp_path: Path, kind: str
) -> None:
    """A block written over a record header claims a length far past the file's end; the
    file did not end early, so it is damage naming the byte, not 'truncated'."""
    data = bytearray(flown.path.read_bytes())
    start = next(s for s, _, r, _ in record_map(flown.path) if isinstance(r, Metadata))
    if kind == "opcode":
        data[start] = 0x37  # no MCAP record has this opcode
    data[start + 1 : start + 9] = b"\xfe" * 8  # 1.8e19 bytes
    p = tmp_path / "overwritten.mcap"
    p.write_bytes(bytes(data))
    with pytest.raises(CorruptLogError) as err:
        read_iteration_log(p)
    assert str(err.value).startswith(f"{p}: byte {start}: "), str(err.value)
    assert "truncated" not in str(err.value)
