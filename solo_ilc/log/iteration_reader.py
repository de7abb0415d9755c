"""Reading a pass log back into arrays, saying plainly when the file is not whole.

Records are walked in file order with the mcap library's ``StreamReader``; before each
record its header is checked against the file size, so a file cut short (the writer
killed, the disk full) yields every complete record before the cut and ``complete=False``
with the byte offset and why. Damage inside the file (a chunk whose CRC or compression
fails, a payload that is not JSON, a data-section CRC or summary that disagrees with the
data) raises ``CorruptLogError`` naming the file and the offset: a damaged log is never used
in part without saying so.
"""

from __future__ import annotations

import json
import os
import struct
import zlib
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Generic, Literal, TypeVar, cast

import numpy as np
import zstandard
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    Channel,
    Chunk,
    DataEnd,
    Footer,
    Message,
    Metadata,
    Schema,
    Statistics,
)
from mcap.stream_reader import CRCValidationError, StreamReader, breakup_chunk
from mcap.writer import MCAP0_MAGIC
from numpy.typing import NDArray
from pymavlink.dialects.v20 import ardupilotmega

from solo_ilc.configio import ConfigError
from solo_ilc.control.applied import delay_samples, learning_offsets
from solo_ilc.control.iteration import IlsmcLearner
from solo_ilc.control.reference import Reference
from solo_ilc.log import names
from solo_ilc.log.channel_decoding import Corrupt, LoggedMessage, columns, decoded
from solo_ilc.log.feedforward import Feedforward
from solo_ilc.log.learning_record import learner_from_mapping
from solo_ilc.log.npz import npz_arrays
from solo_ilc.log.schemas import PATH_FIELDS, SAMPLE_FIELDS, SAMPLE_OPTIONAL
from solo_ilc.mission.mission_reference import StartState, reference_digest

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]
ArrayT = TypeVar("ArrayT")
TIMESYNC_IN = names.mavlink_topic("in", "TIMESYNC")  # the vehicle's answers to fly's probes
MAGIC_LEN = 8
HEADER_LEN = 9  # opcode (1) + length (8)
# The writer's chunks are at most its 64 MiB chunk size and its attachments a few MB: a
# record header claiming more than 4 GiB is a damaged one (8 random bytes claim more with
# probability 1 - 2^-32), however far past the file's end it points.
MAX_RECORD = 1 << 32


class CorruptLogError(ConfigError):
    """A log is damaged; ``str()`` names the file and the byte offset."""


class IncompleteLogError(ConfigError):
    """A truncated log lacks what was asked for (its metadata, an attachment)."""


@dataclass(frozen=True)
class ChannelInfo:
    topic: str
    message_encoding: str
    schema_name: str
    schema_encoding: str
    schema: bytes = field(repr=False)


class _Column(Generic[ArrayT]):
    """One column of ``Samples``; a column the reader was not asked for is an error, never
    an array of stand-in values."""

    name = ""

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name

    def __get__(self, obj: Samples, owner: type | None = None) -> ArrayT:
        try:
            return cast(ArrayT, obj.columns[self.name])
        except KeyError:
            raise AttributeError(
                f"{names.TOPIC_SAMPLE}.{self.name} was not read (read with a Selection "
                f"that names it; this one read {sorted(obj.columns)})"
            ) from None


class Samples:
    """Per-sample controller state, one row per logged sample (in logging order); vectors
    are (N, 3) in rad / rad/s, ``S_prev`` NaN where it was null; ``log_time`` in s. Holds
    the fields the reader's ``Selection`` asked for (``log_time`` and ``k`` always)."""

    log_time = _Column[FloatArray]()
    k = _Column[IntArray]()
    t = _Column[FloatArray]()
    time_boot_ms = _Column[IntArray]()
    x1 = _Column[FloatArray]()
    x2 = _Column[FloatArray]()
    x_d = _Column[FloatArray]()
    x2d = _Column[FloatArray]()
    e1 = _Column[FloatArray]()
    e2 = _Column[FloatArray]()
    sigma = _Column[FloatArray]()
    S_prev = _Column[FloatArray]()
    u_eq = _Column[FloatArray]()
    u_ilc = _Column[FloatArray]()
    u_hat = _Column[FloatArray]()
    e_hat = _Column[FloatArray]()
    saturated = _Column[BoolArray]()
    thrust = _Column[FloatArray]()
    climb_rate = _Column[FloatArray]()
    ahead = _Column[IntArray]()  # the target was sample k + ahead's (0 in logs from before)

    def __init__(self, columns: dict[str, Any]) -> None:
        self.columns = columns

    def __len__(self) -> int:
        return int(self.k.shape[0])


@dataclass(frozen=True)
class Selection:
    """What a reader decodes: the /ilc/sample fields, the decoded MAVLink channels, the raw
    frames. Metadata, attachments, /ilc/event and /ilc/path are always read."""

    sample_fields: tuple[str, ...] = tuple(SAMPLE_FIELDS)
    mavlink: bool = True
    raw: bool = True
    # Decoded MAVLink channels read even without ``mavlink``. By default the vehicle's
    # TIMESYNC answers: ``learning_delay`` learns from them, so every reader that learns
    # (fly's, replay's, the report's) must see the same ones; one small message a sample.
    mavlink_topics: tuple[str, ...] = (TIMESYNC_IN,)

    def reads(self, topic: str) -> bool:
        """Whether the decoded MAVLink channel ``topic`` is read."""
        return self.mavlink or topic in self.mavlink_topics

    def __post_init__(self) -> None:
        unknown = set(self.sample_fields) - set(SAMPLE_FIELDS)
        if unknown or "k" not in self.sample_fields:
            raise ValueError(f"sample fields must include 'k' and be of {list(SAMPLE_FIELDS)}")


@dataclass(frozen=True)
class PathTrack:
    """The /ilc/path channel: each position sample of the pass (m of them)."""

    log_time: FloatArray
    k: FloatArray  # place on the pass grid, a fraction
    time_boot_ms: IntArray
    position: FloatArray  # (m, 3) NED, m
    velocity: FloatArray  # (m, 3) NED, m/s
    planned: FloatArray  # (m, 3)
    error_m: FloatArray

    def __len__(self) -> int:
        return int(self.k.shape[0])


@dataclass(frozen=True)
class Event:
    log_time: float
    kind: str
    message: str
    time_boot_ms: int | None
    k: int | None
    data: dict[str, Any]


@dataclass(frozen=True)
class MavlinkRecord:
    """A decoded MAVLink message as logged: fields by name, plus ``_header``."""

    direction: str
    log_time: float
    msg_type: str
    fields: dict[str, Any]


@dataclass(frozen=True)
class RawFrame:
    direction: str
    log_time: float
    data: bytes


@dataclass(frozen=True)
class IterationLog:
    """Everything read from one pass log. ``complete`` is False for a file that ends early
    (``reason`` says where); its contents are then what precedes the last complete record."""

    path: Path
    complete: bool
    reason: str
    readable_bytes: int
    size: int
    metadata: dict[str, dict[str, Any]]
    attachments: dict[str, bytes] = field(repr=False)
    channels: dict[str, ChannelInfo] = field(repr=False)
    samples: Samples = field(repr=False)
    events: tuple[Event, ...] = field(repr=False)
    mavlink: tuple[MavlinkRecord, ...] = field(repr=False)
    raw: tuple[RawFrame, ...] = field(repr=False)
    path_track: PathTrack | None = field(default=None, repr=False)  # None: no such channel
    message_counts: dict[str, int] = field(default_factory=dict, repr=False)  # by topic
    read_by: Literal["linear", "index"] = "linear"  # which reader vouched for the file
    selection: Selection = field(default_factory=Selection, repr=False)  # what was decoded

    def meta(self, name: str) -> dict[str, Any]:
        if name not in self.metadata:
            raise IncompleteLogError(
                self.path, name, f"metadata missing ({self.reason or 'absent'})"
            )
        return self.metadata[name]

    @property
    def iteration(self) -> int:
        return int(self.meta(names.META_PASS)["iteration"])

    @property
    def baseline(self) -> bool:
        """The reference flown straight as the target (``fly --baseline-pass``), not a pass
        of the learning chain; a log from before baselines is a pass, and so is one cut
        before it could say (its other refusals say why it cannot be used)."""
        return bool(self.metadata.get(names.META_PASS, {}).get("baseline", False))

    @property
    def outcome(self) -> dict[str, Any] | None:
        """{"outcome": "completed"|"aborted", "reason", ...}; None if the file was cut
        before the writer could say (treat as aborted)."""
        return self.metadata.get(names.META_OUTCOME)

    def attachment(self, name: str) -> bytes:
        if name not in self.attachments:
            raise IncompleteLogError(
                self.path, name, f"attachment missing ({self.reason or 'absent'})"
            )
        return self.attachments[name]

    @property
    def feedforward(self) -> Feedforward:
        """The u_ilc_j this pass flew."""
        return Feedforward.from_bytes(self.attachment(names.ATTACH_FEEDFORWARD), self.path)

    def reference(self) -> tuple[Reference, FloatArray, StartState]:
        """The pass's reference, climb profile and start state, checked against the digest
        the mission metadata recorded."""
        where = f"{self.path} [{names.ATTACH_REFERENCE}]"
        data = self.attachment(names.ATTACH_REFERENCE)
        recorded = self.meta(names.META_MISSION)["reference_sha256"]
        try:
            z = npz_arrays(data)
            ref = Reference(dt=float(z["dt"][()]), x1d=np.asarray(z["x1d"], dtype=np.float64))
            climb = np.asarray(z["climb_rate"], dtype=np.float64)
            s = z["start"]
            start = StartState(
                float(s[0]), float(s[1]), float(s[2]), float(s[3]), bool(z["yaw_relative"][()])
            )
        except (ValueError, KeyError, IndexError) as exc:
            raise CorruptLogError(where, "", f"unreadable reference: {exc}") from exc
        if reference_digest(ref, climb, start) != recorded:
            raise CorruptLogError(where, "", "reference does not match the digest in the metadata")
        return ref, climb, start

    def pass_grid(self) -> tuple[FloatArray, FloatArray, BoolArray]:
        """(x1, x2, valid) on the pass grid k = 0 .. n - 1: the measured states where a sample
        was logged, NaN and valid=False in the gaps (lost samples are never renumbered)."""
        n = self.reference()[0].n
        k = self.samples.k
        if np.any((k < 0) | (k >= n)):
            raise CorruptLogError(
                self.path, names.TOPIC_SAMPLE, f"sample index outside 0 .. {n - 1}"
            )
        if len(np.unique(k)) != len(k):
            raise CorruptLogError(self.path, names.TOPIC_SAMPLE, "a sample index appears twice")
        x1 = np.full((n, 3), np.nan)
        x2 = np.full((n, 3), np.nan)
        valid = np.zeros(n, dtype=np.bool_)
        x1[k], x2[k], valid[k] = self.samples.x1, self.samples.x2, True
        return x1, x2, valid

    def applied_delay_ms(self) -> FloatArray:
        """(n,) vehicle ms from each sample to its target's arrival, from the vehicle's
        answers (tc1) to the TIMESYNC sent after each target (ts1 = the sample's
        time_boot_ms in ns) among the messages the link accepted (a frame it refused, an
        unsigned one under signing, is nobody's answer); NaN where none came (a log from
        before the probes: NaN throughout)."""
        if not self.selection.reads(TIMESYNC_IN):
            # NaN throughout would learn as if every target had arrived at once
            raise ValueError(
                f"{self.path}: {TIMESYNC_IN} was not read (read with a Selection "
                "whose mavlink_topics names it)"
            )
        n = self.reference()[0].n
        out = np.full(n, np.nan)
        s = self.samples
        if len(s.k) == 0:
            return out
        dt_ms = float(self.meta(names.META_MISSION)["dt"]) * 1000.0
        t0 = float(s.time_boot_ms[0]) - float(s.k[0]) * dt_ms
        answered = set(s.k.tolist())
        for m in self.mavlink:
            if m.direction != "in" or m.msg_type != "TIMESYNC":
                continue
            tc1, ts1 = m.fields.get("tc1"), m.fields.get("ts1")
            if not (type(tc1) is int and type(ts1) is int):
                raise CorruptLogError(self.path, TIMESYNC_IN, f"malformed TIMESYNC {m.fields}")
            if not tc1 or ts1 % 1_000_000:
                continue  # the vehicle's own request, or an answer to another probe
            tb = ts1 // 1_000_000
            k = round((tb - t0) / dt_ms)
            if k in answered:
                out[k] = tc1 / 1e6 - tb
        return out

    def learning_delay(self) -> IntArray:
        """(n,) the ``delay`` of ``learner().next_feedforward``: per index of u_ilc, the
        samples past it at which it reached the vehicle (``control.applied``), from the
        samples' ``ahead`` and the vehicle's TIMESYNC answers; zero in older logs."""
        _, _, valid = self.pass_grid()
        n = valid.shape[0]
        ahead = np.zeros(n, np.int64)
        ahead[self.samples.k] = self.samples.ahead
        dt = float(self.meta(names.META_MISSION)["dt"])
        return learning_offsets(ahead, delay_samples(self.applied_delay_ms(), valid, dt), valid)

    def planned_path(self) -> tuple[FloatArray, FloatArray] | None:
        """(position (n, 3), acceleration (n + 2, 3)) the pass planned, from the reference
        attachment; None for a mission without a path (or a log from before paths)."""
        try:
            z = npz_arrays(self.attachment(names.ATTACH_REFERENCE))
        except ValueError as exc:
            where = f"{self.path} [{names.ATTACH_REFERENCE}]"
            raise CorruptLogError(where, "", f"unreadable reference: {exc}") from exc
        if "position" not in z or "acceleration" not in z:
            return None
        return np.asarray(z["position"], np.float64), np.asarray(z["acceleration"], np.float64)

    def learner(self) -> IlsmcLearner:
        """The learner of this pass (its u_ilc_j, gains, model and options), so that
        ``learner().next_feedforward(*log.pass_grid())`` recomputes u_ilc_{j+1}."""
        learning = self.meta(names.META_LEARNING)
        ref = self.reference()[0]
        ff = self.feedforward
        return learner_from_mapping(learning, ref, ff.u_ilc, self.path, ff.S)


def read_iteration_log(path: str | Path, *, decode_mavlink: bool = True) -> IterationLog:
    """Read one pass log. Raises ``CorruptLogError`` for damage, returns ``complete=False`` for a
    file that stops early; ``decode_mavlink=False`` skips the decoded MAVLink channels."""
    return read_linear(path, Selection(mavlink=decode_mavlink))


def read_linear(path: str | Path, selection: Selection) -> IterationLog:
    """Every record in file order (see the module docstring), decoding what ``selection``
    asks for."""
    p = Path(path)
    try:
        f = open(p, "rb")  # noqa: SIM115 - closed below
    except OSError as exc:
        raise CorruptLogError(p, "", f"cannot read: {exc.strerror or exc}") from exc
    with f:
        return _Walk(p, f, selection).run()


class _Walk:
    def __init__(self, path: Path, f: Any, selection: Selection) -> None:
        self.path = path
        self.f = f
        self.size = os.fstat(f.fileno()).st_size
        self.selection = selection
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        self.messages: dict[int, list[LoggedMessage]] = {}  # channel -> (t, data, at)
        self.metadata: dict[str, dict[str, Any]] = {}
        self.attachments: dict[str, bytes] = {}
        self.stats: Statistics | None = None
        self.footer: tuple[Footer, int] | None = None  # and where it starts
        self.counts = {"messages": 0, "chunks": 0, "attachments": 0, "metadata": 0}

    def corrupt(self, at: int, what: str) -> CorruptLogError:
        return CorruptLogError(self.path, f"byte {at}", what)

    def run(self) -> IterationLog:
        complete, reason, readable = self._records()
        return self._result(complete, reason, readable)

    def _records(self) -> tuple[bool, str, int]:
        if self.size < MAGIC_LEN:
            return False, f"truncated: {self.size} bytes, shorter than the MCAP magic", 0
        if os.pread(self.f.fileno(), MAGIC_LEN, 0) != MCAP0_MAGIC:
            raise self.corrupt(0, "not an MCAP file (no MCAP magic)")
        reader = StreamReader(
            self.f, emit_chunks=True, validate_crcs=True, record_size_limit=self.size
        )
        it: Iterator[Any] = reader.records
        pos = 0
        footer_seen = False
        while True:
            if not footer_seen:
                cut = self._cut_at(max(pos, MAGIC_LEN))
                if cut:
                    return False, cut, max(pos, MAGIC_LEN)
            try:
                record = next(it)
            except StopIteration:
                return True, "", self.f.tell()
            except CRCValidationError as exc:
                raise self.corrupt(pos, f"data section {exc}") from exc
            except (McapError, struct.error, UnicodeDecodeError, ValueError) as exc:
                if footer_seen:
                    return False, "truncated: the closing magic after the footer is missing", pos
                raise self.corrupt(pos, f"unreadable record: {exc}") from exc
            self._take(record, pos)
            footer_seen = footer_seen or isinstance(record, Footer)
            pos = self.f.tell()

    def _cut_at(self, pos: int) -> str:
        """Why the file ends inside (or right at) the record at ``pos``; '' if it does not."""
        if pos >= self.size:
            return (
                f"truncated: the file ends at byte {pos} without the summary and footer "
                "(the writer did not finish)"
            )
        head = os.pread(self.f.fileno(), HEADER_LEN, pos)
        if len(head) < HEADER_LEN:
            return f"truncated: the file ends inside the record header at byte {pos}"
        opcode, length = struct.unpack("<BQ", head)
        if pos + HEADER_LEN + length > self.size:
            try:
                name = Opcode(opcode).name
            except ValueError:
                # no MCAP record starts with this byte: damage (an overwritten block), not a
                # file that ends early, however long the length after it claims to be
                return ""
            if length > MAX_RECORD:
                return ""  # no record of ours is that long: damage, not a cut
            return (
                f"truncated: the {name} record at byte {pos} needs {HEADER_LEN + length} bytes, "
                f"the file has {self.size - pos} left"
            )
        return ""

    def _take(self, record: Any, pos: int) -> None:
        if isinstance(record, Chunk):
            self.counts["chunks"] += 1
            try:
                inner = breakup_chunk(record, validate_crc=True)
            except (CRCValidationError, zstandard.ZstdError, struct.error, McapError) as exc:
                raise self.corrupt(pos, f"chunk: {exc}") from exc
            for r in inner:
                self._take_inner(r, pos)
        elif isinstance(record, Schema | Channel | Message):
            self._take_inner(record, pos)
        elif isinstance(record, Metadata):
            self.counts["metadata"] += 1
            try:
                self.metadata[record.name] = {k: json.loads(v) for k, v in record.metadata.items()}
            except json.JSONDecodeError as exc:
                raise self.corrupt(pos, f"metadata {record.name!r}: not JSON: {exc}") from exc
        elif isinstance(record, Attachment):
            self.counts["attachments"] += 1
            self.attachments[record.name] = bytes(record.data)
        elif isinstance(record, Statistics):
            self.stats = record
        elif isinstance(record, Footer):
            self.footer = (record, pos)
        elif isinstance(record, DataEnd):
            pass

    def _check_summary_crc(self) -> None:
        """The summary section (indexes, statistics) against the footer's CRC of it: the
        stream reader checks only the data section's."""
        if self.footer is None:
            raise self.corrupt(self.size, "finished file without a footer")
        footer, pos = self.footer
        if footer.summary_crc == 0:
            return  # the writer did not compute one
        start = footer.summary_start or pos
        end = pos + HEADER_LEN + 16  # through the footer's summary_offset_start field
        if not MAGIC_LEN <= start <= pos:
            raise self.corrupt(pos, f"footer: summary start {start} is outside the file")
        crc = zlib.crc32(os.pread(self.f.fileno(), end - start, start))
        if crc != footer.summary_crc:
            raise self.corrupt(
                start,
                f"summary section crc validation failed in Footer, expected: "
                f"{footer.summary_crc}, calculated: {crc}",
            )

    def _take_inner(self, r: Any, pos: int) -> None:
        if isinstance(r, Schema):
            self.schemas[r.id] = r
        elif isinstance(r, Channel):
            if r.schema_id not in self.schemas:
                raise self.corrupt(
                    pos, f"channel {r.topic!r} refers to unknown schema {r.schema_id}"
                )
            self.channels.setdefault(r.id, r)
        elif isinstance(r, Message):
            if r.channel_id not in self.channels:
                raise self.corrupt(pos, f"message on unknown channel {r.channel_id}")
            self.counts["messages"] += 1
            self.messages.setdefault(r.channel_id, []).append((r.log_time, bytes(r.data), pos))

    def _check_summary(self) -> None:
        s = self.stats
        if s is None:
            raise self.corrupt(self.size, "finished file without a statistics record")
        seen = (
            self.counts["messages"],
            self.counts["chunks"],
            self.counts["attachments"],
            self.counts["metadata"],
        )
        said = (s.message_count, s.chunk_count, s.attachment_count, s.metadata_count)
        if seen != said:
            raise self.corrupt(
                self.size,
                f"summary statistics (messages, chunks, attachments, metadata) = "
                f"{said} disagree with the data {seen}",
            )

    def _result(self, complete: bool, reason: str, readable: int) -> IterationLog:
        if complete:
            self._check_summary()
            self._check_summary_crc()
        by_topic = {ch.topic: cid for cid, ch in self.channels.items()}
        infos = channel_infos(self.channels, self.schemas)
        samples = samples_of(
            self.messages.get(by_topic.get(names.TOPIC_SAMPLE, -1), []),
            self.selection,
            self.corrupt,
        )
        events = events_of(self.messages.get(by_topic.get(names.TOPIC_EVENT, -1), []), self.corrupt)
        path_id = by_topic.get(names.TOPIC_PATH)
        track = None if path_id is None else path_track_of(self.messages[path_id], self.corrupt)
        raw: list[tuple[int, RawFrame]] = []
        for cid, ch in self.channels.items():
            if self.selection.raw and _is_raw(ch):
                direction = ch.topic.split("/")[2]
                msgs = self.messages.get(cid, [])
                raw.extend((t, RawFrame(direction, t / 1e9, data)) for t, data, _ in msgs)
        raw.sort(key=lambda r: r[0])  # stable: frames of one time keep their order
        return IterationLog(
            path=self.path,
            complete=complete,
            reason=reason,
            readable_bytes=readable,
            size=self.size,
            metadata=self.metadata,
            attachments=self.attachments,
            channels=infos,
            samples=samples,
            events=events,
            mavlink=mavlink_of(self.channels, self.messages, self.selection, self.corrupt),
            raw=tuple(r for _, r in raw),
            path_track=track,
            message_counts={
                ch.topic: len(self.messages.get(cid, [])) for cid, ch in self.channels.items()
            },
            selection=self.selection,
        )


def channel_infos(
    channels: dict[int, Channel], schemas: dict[int, Schema]
) -> dict[str, ChannelInfo]:
    """Each channel by topic with its schema (every channel's schema is known)."""
    return {
        ch.topic: ChannelInfo(
            ch.topic,
            ch.message_encoding,
            schemas[ch.schema_id].name,
            schemas[ch.schema_id].encoding,
            bytes(schemas[ch.schema_id].data),
        )
        for ch in channels.values()
    }


def samples_of(msgs: list[LoggedMessage], selection: Selection, corrupt: Corrupt) -> Samples:
    """The /ilc/sample channel's messages as the columns ``selection`` asks for."""
    return Samples(
        columns(
            msgs,
            names.TOPIC_SAMPLE,
            SAMPLE_FIELDS,
            "sample",
            selection.sample_fields,
            corrupt,
            defaults=SAMPLE_OPTIONAL,
        )
    )


def _mavlink_parts(ch: Channel) -> list[str] | None:
    """["", "mavlink", dir, TYPE|raw] of a MAVLink channel; None for any other."""
    parts = ch.topic.split("/")
    return parts if len(parts) == 4 and parts[1] == "mavlink" else None


def _is_raw(ch: Channel) -> bool:
    parts = _mavlink_parts(ch)
    return parts is not None and parts[3] == "raw" and ch.message_encoding == names.RAW_ENCODING


def decoded_mavlink_ids(channels: dict[int, Channel], selection: Selection) -> list[int]:
    """The decoded MAVLink channels (/mavlink/<dir>/<TYPE>) ``selection`` reads, in channel
    order (messages of one log time keep it)."""
    return [
        cid
        for cid, ch in channels.items()
        if _mavlink_parts(ch) is not None and not _is_raw(ch) and selection.reads(ch.topic)
    ]


def mavlink_of(
    channels: dict[int, Channel],
    messages: dict[int, list[LoggedMessage]],
    selection: Selection,
    corrupt: Corrupt,
) -> tuple[MavlinkRecord, ...]:
    """The decoded MAVLink messages of the channels ``selection`` reads, by log time."""
    mav: list[MavlinkRecord] = []
    for cid in decoded_mavlink_ids(channels, selection):
        _, _, direction, msg_type = channels[cid].topic.split("/")
        mav.extend(
            MavlinkRecord(direction, t / 1e9, msg_type, d)
            for t, d in decoded(messages.get(cid, []), channels[cid].topic, corrupt)
        )
    mav.sort(key=lambda m: m.log_time)
    return tuple(mav)


def events_of(msgs: list[LoggedMessage], corrupt: Corrupt) -> tuple[Event, ...]:
    """The /ilc/event channel's messages as events."""
    try:
        return tuple(
            Event(t / 1e9, d["kind"], d["message"], d["time_boot_ms"], d["k"], d["data"])
            for t, d in decoded(msgs, names.TOPIC_EVENT, corrupt)
        )
    except (KeyError, TypeError) as exc:
        raise corrupt(msgs[0][2], f"{names.TOPIC_EVENT}: malformed event ({exc!r})") from exc


def path_track_of(msgs: list[LoggedMessage], corrupt: Corrupt) -> PathTrack:
    """The /ilc/path channel's messages as a track."""
    cols = columns(msgs, names.TOPIC_PATH, PATH_FIELDS, "path sample", tuple(PATH_FIELDS), corrupt)
    return PathTrack(**cols)


def parse_raw_frames(frames: tuple[RawFrame, ...] | list[RawFrame]) -> list[Any]:
    """Re-parse logged frames with pymavlink (ardupilotmega, MAVLink 1 and 2), in order:
    exactly the messages the link saw. Frames that do not parse come back as BAD_DATA."""
    parser = ardupilotmega.MAVLink(None)
    parser.robust_parsing = True
    out: list[Any] = []
    for fr in frames:
        out.extend(parser.parse_buffer(fr.data) or [])
    return out
