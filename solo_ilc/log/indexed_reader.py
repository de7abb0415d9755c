"""Reading a whole pass log through its summary: only the chunks and messages asked for.

A finished log ends with a summary section (schemas, channels, chunk, metadata and
attachment indexes, statistics) and a footer, and each chunk is followed by one message
index per channel giving where that channel's messages sit in the decompressed chunk. The
indexed reader uses them to reach the metadata, the attachments and the messages of the
channels a ``Selection`` needs (replay: /ilc/sample, /ilc/event, /ilc/path and the
vehicle's TIMESYNC answers the learning times its targets by), without parsing the records
of any other channel (the rest of the decoded and the raw MAVLink, the Foxglove scene):
those are for viewers, and are most of the file.

It reads only a file it can vouch for, and hands any other to the linear walk
(``read_linear``), whose verdict stands: the file is read from its complete records, or
refused naming the byte. It vouches when

- the footer is where the file ends and its summary CRC holds over the summary section;
- the data section's CRC (DataEnd) holds over every byte before it: any damage anywhere in
  the data, in a chunk of a channel it skips too, sends the file to the linear walk, which
  refuses it as it always has (a damaged log is never used in part, and checking costs one
  crc32 pass, not the decompression of the chunks skipped);
- the statistics agree with the indexes: chunk, metadata and attachment counts, and per
  channel the messages listed in the message indexes;
- every message it takes is, at its indexed offset, a message record of that channel and
  that log time.

A cut log has no summary (the writer did not finish): it always goes to the linear walk,
which returns its complete records with ``complete=False``.
"""

from __future__ import annotations

import io
import json
import mmap
import os
import struct
import zlib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import zstandard
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    AttachmentIndex,
    Channel,
    ChunkIndex,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
)
from mcap.stream_reader import StreamReader
from mcap.writer import MCAP0_MAGIC

from solo_ilc.log import names, sample_block
from solo_ilc.log.channel_decoding import LoggedMessage
from solo_ilc.log.iteration_reader import (
    HEADER_LEN,
    MAGIC_LEN,
    CorruptLogError,
    IterationLog,
    Samples,
    Selection,
    channel_infos,
    decoded_mavlink_ids,
    events_of,
    mavlink_of,
    path_track_of,
    read_linear,
    samples_of,
)

FOOTER_LEN = HEADER_LEN + 20  # summary_start (8), summary_offset_start (8), summary_crc (4)
DATA_END_LEN = HEADER_LEN + 4  # data_section_crc
# A message record inside a chunk: opcode, length, then channel id (2), sequence (4), log
# time (8) and publish time (8) before the payload.
MESSAGE_HEAD = HEADER_LEN + 22
_OWN_TOPICS = (names.TOPIC_SAMPLE, names.TOPIC_EVENT, names.TOPIC_PATH)


class _UnvouchedError(Exception):
    """The summary or an index is missing or disagrees: the linear walk decides."""


def read_selected(path: str | Path, selection: Selection) -> IterationLog:
    """The log at ``path``, decoding what ``selection`` asks for: through the indexes when
    the file is whole and they agree with it (see the module docstring), else the linear
    walk. The result says which (``read_by``)."""
    p = Path(path)
    if selection.mavlink or selection.raw:
        return read_linear(p, selection)  # everything is wanted: no index saves anything
    try:
        f = open(p, "rb")  # noqa: SIM115 - closed below
    except OSError as exc:
        raise CorruptLogError(p, "", f"cannot read: {exc.strerror or exc}") from exc
    with f:
        size = os.fstat(f.fileno()).st_size
        if size < 2 * MAGIC_LEN + FOOTER_LEN + DATA_END_LEN:
            return read_linear(p, selection)
        with mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as buf:
            try:
                return _Indexed(p, buf, selection).run()
            except _UnvouchedError:
                pass
    return read_linear(p, selection)


def _records(data: bytes) -> Iterator[Any]:
    """The records in ``data`` (no magic before them), with the mcap library's parser."""
    reader = StreamReader(io.BytesIO(data), skip_magic=True, record_size_limit=len(data))
    it = reader.records
    while True:
        try:
            yield next(it)
        except StopIteration:
            return
        except (McapError, struct.error, UnicodeDecodeError, ValueError, EOFError) as exc:
            raise _UnvouchedError(f"unreadable record: {exc}") from exc


def _one(data: bytes, kind: type) -> Any:
    """The single record in ``data``, which must be a ``kind``."""
    rec = next(_records(data), None)
    if not isinstance(rec, kind):
        raise _UnvouchedError(f"not a {kind.__name__} record")
    return rec


class _Indexed:
    def __init__(self, path: Path, buf: mmap.mmap, selection: Selection) -> None:
        self.path = path
        self.buf = buf
        self.size = len(buf)
        self.selection = selection
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        self.chunks: list[ChunkIndex] = []
        self.meta_index: list[MetadataIndex] = []
        self.attach_index: list[AttachmentIndex] = []
        self.stats: Statistics | None = None
        self._indexes: dict[int, dict[int, np.ndarray]] = {}  # by chunk offset

    def corrupt(self, at: int, what: str) -> CorruptLogError:
        return CorruptLogError(self.path, f"byte {at}", what)

    def run(self) -> IterationLog:
        self._check_crcs()
        counts = self._check_counts()
        topic_ids = {ch.topic: cid for cid, ch in self.channels.items()}
        wanted = {topic_ids[t] for t in _OWN_TOPICS if t in topic_ids}
        wanted |= set(decoded_mavlink_ids(self.channels, self.selection))
        sample_id = topic_ids.get(names.TOPIC_SAMPLE, -1)
        block_id = self._block_channel(topic_ids)
        if block_id is not None:
            wanted = (wanted - {sample_id}) | {block_id}
        msgs = self._messages(wanted)
        if block_id is None:
            samples = samples_of(msgs.get(sample_id, []), self.selection, self.corrupt)
        else:
            samples = self._block_samples(msgs[block_id], sample_id)
        path_id = topic_ids.get(names.TOPIC_PATH)
        return IterationLog(
            path=self.path,
            complete=True,
            reason="",
            readable_bytes=self.size,
            size=self.size,
            metadata=self._metadata(),
            attachments=self._attachments(),
            channels=channel_infos(self.channels, self.schemas),
            samples=samples,
            events=events_of(msgs.get(topic_ids.get(names.TOPIC_EVENT, -1), []), self.corrupt),
            mavlink=mavlink_of(self.channels, msgs, self.selection, self.corrupt),
            raw=(),
            path_track=None if path_id is None else path_track_of(msgs[path_id], self.corrupt),
            message_counts={ch.topic: counts.get(cid, 0) for cid, ch in self.channels.items()},
            read_by="index",
            selection=self.selection,
        )

    def _block_channel(self, topic_ids: dict[str, int]) -> int | None:
        """/ilc/sample_block's channel, if the file has one of the layout this reader knows."""
        cid = topic_ids.get(names.TOPIC_SAMPLE_BLOCK)
        if cid is None:
            return None
        schema = self.schemas[self.channels[cid].schema_id]
        if (
            self.channels[cid].message_encoding != sample_block.MESSAGE_ENCODING
            or schema.encoding != sample_block.SCHEMA_ENCODING
            or not sample_block.layout_matches(bytes(schema.data))
        ):
            return None
        return cid

    def _block_samples(self, blocks: list[LoggedMessage], sample_id: int) -> Samples:
        """The samples from their rows, which must be one for each /ilc/sample message the
        indexes list, at its log time, in file order (else the JSON is read after all)."""
        rows = sample_block.rows_of([payload for _, payload, _ in blocks])
        listed = self._indexed_times(sample_id)
        if rows is None or not np.array_equal(rows["log_time_ns"], listed):
            raise _UnvouchedError("the sample rows do not account for the samples")
        return Samples(sample_block.columns_of(rows, self.selection.sample_fields))

    def _indexed_times(self, cid: int) -> np.ndarray:
        """The log times of ``cid``'s messages in file order, from the message indexes."""
        times = []
        for chunk in self.chunks:
            e = self._message_indexes(chunk).get(cid)
            if e is not None and len(e):
                times.append(e[np.argsort(e[:, 1], kind="stable"), 0])
        return np.concatenate(times).astype(np.int64) if times else np.zeros(0, np.int64)

    def _check_crcs(self) -> None:
        """The footer, the summary under its CRC, the data section under its CRC."""
        buf, size = self.buf, self.size
        if buf[:MAGIC_LEN] != MCAP0_MAGIC or buf[size - MAGIC_LEN :] != MCAP0_MAGIC:
            raise _UnvouchedError("no magic at both ends")
        at = size - MAGIC_LEN - FOOTER_LEN
        opcode, length, start, _, summary_crc = struct.unpack_from("<BQQQI", buf, at)
        if opcode != Opcode.FOOTER or length != FOOTER_LEN - HEADER_LEN:
            raise _UnvouchedError("no footer where the file ends")
        if summary_crc == 0 or not MAGIC_LEN + DATA_END_LEN <= start < at:
            raise _UnvouchedError("no summary, or one without a CRC")
        # The summary CRC runs through the footer's summary_offset_start field.
        if zlib.crc32(buf[start : at + HEADER_LEN + 16]) != summary_crc:
            raise _UnvouchedError("summary CRC mismatch")
        end = start - DATA_END_LEN
        opcode, length, data_crc = struct.unpack_from("<BQI", buf, end)
        if opcode != Opcode.DATA_END or length != 4 or data_crc == 0:
            raise _UnvouchedError("no data-end record with a CRC before the summary")
        if zlib.crc32(buf[:end]) != data_crc:
            raise _UnvouchedError("data section CRC mismatch")
        for rec in _records(buf[start:]):
            if isinstance(rec, Schema):
                self.schemas[rec.id] = rec
            elif isinstance(rec, Channel):
                self.channels[rec.id] = rec
            elif isinstance(rec, ChunkIndex):
                self.chunks.append(rec)
            elif isinstance(rec, MetadataIndex):
                self.meta_index.append(rec)
            elif isinstance(rec, AttachmentIndex):
                self.attach_index.append(rec)
            elif isinstance(rec, Statistics):
                self.stats = rec
        self.chunks.sort(key=lambda c: c.chunk_start_offset)

    def _check_counts(self) -> dict[int, int]:
        """Messages per channel in the message indexes, which must be the statistics'."""
        s = self.stats
        if s is None:
            raise _UnvouchedError("no statistics")
        indexed = (len(self.chunks), len(self.meta_index), len(self.attach_index))
        if indexed != (s.chunk_count, s.metadata_count, s.attachment_count):
            raise _UnvouchedError("the indexes do not list what the statistics count")
        if any(ch.schema_id not in self.schemas for ch in self.channels.values()):
            raise _UnvouchedError("a channel of an unknown schema")
        counts: dict[int, int] = {}
        for chunk in self.chunks:
            for cid, entries in self._message_indexes(chunk).items():
                counts[cid] = counts.get(cid, 0) + len(entries)
        listed = {cid: n for cid, n in counts.items() if n}
        said = {cid: n for cid, n in s.channel_message_counts.items() if n}
        if listed != said or sum(listed.values()) != s.message_count:
            raise _UnvouchedError("the message indexes do not list what the statistics count")
        return counts

    def _message_indexes(self, chunk: ChunkIndex) -> dict[int, np.ndarray]:
        """(log time, offset) pairs per channel of one chunk, from its message indexes
        (parsed once: the counts, the messages and the sample rows' check all ask)."""
        known = self._indexes.get(chunk.chunk_start_offset)
        if known is None:
            known = self._indexes[chunk.chunk_start_offset] = self._parse_indexes(chunk)
        return known

    def _parse_indexes(self, chunk: ChunkIndex) -> dict[int, np.ndarray]:
        out: dict[int, np.ndarray] = {}
        for cid, at in chunk.message_index_offsets.items():
            if cid not in self.channels or not 0 < at <= self.size - HEADER_LEN - 6:
                raise _UnvouchedError("a message index of an unknown channel or outside the file")
            opcode, length, channel, n = struct.unpack_from("<BQHI", self.buf, at)
            body = at + HEADER_LEN + 6
            if opcode != Opcode.MESSAGE_INDEX or channel != cid or n % 16 or length != 6 + n:
                raise _UnvouchedError("a message index that is not one")
            if body + n > self.size:
                raise _UnvouchedError("a message index past the end of the file")
            # a copy: a view would hold the mmap open past the read
            out[cid] = np.frombuffer(self.buf, "<u8", n // 8, body).reshape(-1, 2).copy()
        return out

    def _messages(self, wanted: set[int]) -> dict[int, list[LoggedMessage]]:
        """The messages of the ``wanted`` channels in file order; chunks holding none of
        them are not decompressed."""
        out: dict[int, list[LoggedMessage]] = {cid: [] for cid in wanted}
        zstd = zstandard.ZstdDecompressor()
        for chunk in self.chunks:
            entries = {
                cid: e
                for cid, e in self._message_indexes(chunk).items()
                if cid in wanted and len(e)
            }
            if not entries:
                continue
            data = self._chunk_records(chunk, zstd)
            for cid, e in entries.items():
                out[cid].extend(self._payloads(data, cid, e, chunk.chunk_start_offset))
        return out

    def _chunk_records(self, chunk: ChunkIndex, zstd: zstandard.ZstdDecompressor) -> bytes:
        at, end = chunk.chunk_start_offset, chunk.chunk_start_offset + chunk.chunk_length
        if not MAGIC_LEN <= at < end <= self.size:
            raise _UnvouchedError("a chunk outside the file")
        opcode, length = struct.unpack_from("<BQ", self.buf, at)
        if opcode != Opcode.CHUNK or HEADER_LEN + length != chunk.chunk_length:
            raise _UnvouchedError("a chunk index that does not point at its chunk")
        # start time, end time, uncompressed size, uncompressed CRC, compression string
        size, _, name_len = struct.unpack_from("<QII", self.buf, at + HEADER_LEN + 16)
        pos = at + HEADER_LEN + 16 + 16
        compression = bytes(self.buf[pos : pos + name_len])
        pos += name_len
        (records_len,) = struct.unpack_from("<Q", self.buf, pos)
        pos += 8
        if pos + records_len != end or size != chunk.uncompressed_size:
            raise _UnvouchedError("a chunk whose lengths disagree with its index")
        raw = self.buf[pos:end]
        if compression == b"":
            data = raw
        elif compression == b"zstd":
            try:
                data = zstd.decompress(raw, max_output_size=size)
            except zstandard.ZstdError as exc:
                raise _UnvouchedError(f"zstd: {exc}") from exc
        else:
            raise _UnvouchedError(f"compression {compression!r}: the linear walk reads it")
        if len(data) != size:
            raise _UnvouchedError("a chunk that does not decompress to its size")
        return data

    def _payloads(self, data: bytes, cid: int, entries: np.ndarray, at: int) -> list[LoggedMessage]:
        """The messages the index lists, each checked to be a message record of ``cid`` at
        the log time the index gives."""
        order = np.argsort(entries[:, 1], kind="stable")  # file order, as the linear walk
        times, offsets = entries[order, 0], entries[order, 1].astype(np.int64)
        if offsets[-1] > len(data) - MESSAGE_HEAD:
            raise _UnvouchedError("a message offset past its chunk")
        u8 = np.frombuffer(data, np.uint8)
        head = u8[offsets[:, None] + np.arange(MESSAGE_HEAD - 8)]  # through the log time
        opcode = head[:, 0]
        length = np.ascontiguousarray(head[:, 1:9]).view("<u8")[:, 0]
        channel = np.ascontiguousarray(head[:, 9:11]).view("<u2")[:, 0]
        log_time = np.ascontiguousarray(head[:, 15:23]).view("<u8")[:, 0]
        ends = offsets + HEADER_LEN + length.astype(np.int64)
        if (
            np.any(opcode != Opcode.MESSAGE)
            or np.any(channel != cid)
            or np.any(log_time != times)
            or np.any(length < MESSAGE_HEAD - HEADER_LEN)
            or np.any(ends > len(data))
        ):
            raise _UnvouchedError("a message index that does not point at that channel's messages")
        starts = (offsets + MESSAGE_HEAD).tolist()
        return [
            (t, data[a:b], at)
            for t, a, b in zip(log_time.tolist(), starts, ends.tolist(), strict=True)
        ]

    def _metadata(self) -> dict[str, dict[str, Any]]:
        out: dict[str, dict[str, Any]] = {}
        for ix in self.meta_index:
            rec = _one(self._span(ix.offset, ix.length), Metadata)
            if rec.name != ix.name:
                raise _UnvouchedError("a metadata index that names another record")
            try:
                out[rec.name] = {k: json.loads(v) for k, v in rec.metadata.items()}
            except json.JSONDecodeError as exc:
                raise self.corrupt(ix.offset, f"metadata {rec.name!r}: not JSON: {exc}") from exc
        return out

    def _attachments(self) -> dict[str, bytes]:
        out: dict[str, bytes] = {}
        for ix in self.attach_index:
            rec = _one(self._span(ix.offset, ix.length), Attachment)
            if rec.name != ix.name:
                raise _UnvouchedError("an attachment index that names another record")
            out[rec.name] = bytes(rec.data)
        return out

    def _span(self, at: int, length: int) -> bytes:
        if not MAGIC_LEN <= at < at + length <= self.size:
            raise _UnvouchedError("an index entry outside the file")
        return self.buf[at : at + length]
