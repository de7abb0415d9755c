"""One pass, one MCAP file: ``RUN/iter-NNNN.mcap``, zstd chunks, written as the pass flies.

At creation the file gets its metadata (pass, config, mission, learning, vehicle) and
attachments (the feedforward flown, the reference, the mission file), and is fsynced: a
crash after that point still leaves a file that says what was flown. Records then go
into the current chunk; every ``flush_interval`` seconds of the caller's clock the chunk
is closed and written (a killed process loses at most that much) and fsynced by a thread
of its own (``background_sync``: a power cut, at most one interval more). ``close`` writes the
outcome and the summary section (viewers refuse files without it) and must run in a
``finally`` (or use the writer as a context manager).

Record after sending the target: a flush (zstd of about a second of data) can happen
inside any record call.

Times: ``now`` is the caller's clock in seconds, written as MCAP log time in ns; the pass
runner uses vehicle time (time_boot_ms / 1000), which keeps lockstep runs plottable.

Beside its own channels the log carries Foxglove's well-known scene (``log.foxglove``):
the vehicle's pose with each sample once a position came (``position``), the planned path
at the start, the flown one each second, the location (``location``), each event as a
``foxglove.Log``. A ``tap`` gets every message of these and of the ``/ilc/*`` channels as
written (``fly --live``), never the MAVLink ones.
"""

from __future__ import annotations

import datetime
import hashlib
import math
import os
import platform
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import IO, Any, Literal, Protocol

import mcap
import numpy as np
import pymavlink
from mcap.writer import CompressionType, Writer

from solo_ilc import __version__
from solo_ilc.control.ilsmc import LawSample
from solo_ilc.control.iteration import IlsmcLearner
from solo_ilc.log import foxglove, names, sample_block
from solo_ilc.log.background_sync import BackgroundSync
from solo_ilc.log.feedforward import Feedforward, check_fits
from solo_ilc.log.json_records import dumps, mavlink_json
from solo_ilc.log.learning_record import learning_mapping
from solo_ilc.log.npz import npz_bytes
from solo_ilc.log.schemas import (
    event_schema,
    mavlink_schema,
    path_schema,
    raw_schema,
    sample_schema,
)
from solo_ilc.mission.mission_reference import MissionReference

Vec3 = tuple[float, float, float]
Outcome = Literal["completed", "aborted"]
# Large enough that chunks end only when flushed (by time), never mid-second by size.
CHUNK_SIZE = 64 * 1024 * 1024
# The flown path is the whole track so far in each message: once a second of log time
# keeps a pass's log (and a live viewer's link) linear in the pass's length.
FLOWN_PATH_PERIOD_S = 1.0


class LogTap(Protocol):
    """Gets a copy of the log's own channels (not the MAVLink ones) as they are written:
    ``fly --live`` (``service.live``). ``message`` is called after the target is sent and
    must not block."""

    def channel(self, topic: str, schema_name: str, schema: bytes) -> None: ...

    def message(self, topic: str, payload: bytes, log_time_ns: int) -> None: ...


@dataclass(frozen=True)
class PassHeader:
    """What a pass log must say before the first sample."""

    run: str
    iteration: int
    mission: MissionReference
    learner: IlsmcLearner
    feedforward: Feedforward
    config: Mapping[str, Any] = field(default_factory=dict)
    vehicle: Mapping[str, Any] = field(default_factory=dict)
    # the reference flown straight as the vehicle's target, nothing learned (log_path)
    baseline: bool = False


def _json_values(m: Mapping[str, Any]) -> dict[str, str]:
    return {str(k): dumps(v).decode() for k, v in m.items()}


def _ns(now: float) -> int:
    if not (now >= 0.0 and now < 1.8e10):  # also refuses NaN
        raise ValueError(f"log time must be a finite, non-negative number of seconds, got {now}")
    return round(now * 1e9)


def reference_npz(mission: MissionReference) -> bytes:
    s = mission.start
    arrays: dict[str, Any] = {
        "dt": np.array(mission.dt),
        "x1d": mission.reference.x1d,
        "climb_rate": mission.climb_rate,
        "start": np.array([s.north, s.east, s.altitude, s.yaw]),
        "yaw_relative": np.array(s.yaw_relative),
        "digest": np.array(mission.digest),
        "run_digest": np.array(mission.run_digest),
    }
    if mission.position is not None:
        arrays["position"] = mission.position
    if mission.acceleration is not None:
        arrays["acceleration"] = mission.acceleration
    return npz_bytes(arrays)


def _mission_metadata(m: MissionReference) -> dict[str, Any]:
    s, h = m.start, m.home
    return {
        "name": m.name,
        "kind": m.kind,
        "source": m.source,
        "source_sha256": m.source_sha256,
        "reference_sha256": m.digest,
        "run_reference_sha256": m.run_digest,
        "dt": m.dt,
        "n": m.n,
        "duration": m.duration,
        "start": {
            "north": s.north,
            "east": s.east,
            "altitude": s.altitude,
            "yaw": s.yaw,
            "yaw_relative": s.yaw_relative,
        },
        "home": None if h is None else {"lat": h.lat, "lon": h.lon, "alt_amsl": h.alt_amsl},
        "takeoff_altitude": m.takeoff_altitude,
        "corridor": m.corridor,
        "phases": [
            {"label": p.label, "t_start": p.t_start, "t_end": p.t_end, "line": p.line}
            for p in m.phases
        ],
    }


class IterationLogWriter:
    """The log of one pass; see the module docstring for the life cycle."""

    def __init__(
        self,
        path: str | Path,
        header: PassHeader,
        now: float,
        *,
        flush_interval: float = 1.0,
        tap: LogTap | None = None,
    ) -> None:
        mission, learner, ff = header.mission, header.learner, header.feedforward
        check_fits(ff, "feedforward", mission.reference, mission.run_digest)
        if not np.array_equal(ff.u_ilc, learner.u_ilc):
            raise ValueError("the feedforward logged must be the u_ilc the learner flies")
        if not np.array_equal(learner.reference.x1d, mission.reference.x1d):
            raise ValueError("the learner's reference is not the mission's")
        self.path = Path(path)
        self.header = header
        self.flush_interval = flush_interval
        self._x1d: list[list[float]] = mission.reference.x1d.tolist()
        self._x2d: list[list[float]] = mission.reference.x2d.tolist()
        self._climb: list[float] = mission.climb_rate.tolist()
        # Exclusive create: an earlier pass's file is never opened for writing.
        self._file: IO[bytes] = open(self.path, "xb")  # noqa: SIM115 - closed in close()
        self._closed = False
        self._outcome: tuple[Outcome, str] | None = None
        self._samples = 0
        self._first_k: int | None = None
        self._last_k: int | None = None
        self._tap = tap
        self._block = sample_block.BlockBuffer()
        self._tapped: dict[int, str] = {}  # channel id -> topic, for the tap
        self._position: Vec3 | None = None  # the latest LOCAL_POSITION_NED
        self._flown: list[Vec3] = []
        self._flown_at = -math.inf
        self._flown_written = 0
        self._latest = now  # the latest log time written
        try:
            self._mcap = Writer(
                self._file,
                chunk_size=CHUNK_SIZE,
                compression=CompressionType.ZSTD,
                enable_data_crcs=True,
            )
            self._mcap.start(
                profile=names.PROFILE, library=f"solo-ilc {__version__}; mcap {mcap.__version__}"
            )
            self._sample_ch = self._channel(
                names.TOPIC_SAMPLE, "json", names.SCHEMA_SAMPLE, "jsonschema", sample_schema()
            )
            self._block_ch = self._channel(
                names.TOPIC_SAMPLE_BLOCK, sample_block.MESSAGE_ENCODING,
                names.SCHEMA_SAMPLE_BLOCK, sample_block.SCHEMA_ENCODING, sample_block.layout(),
                tap=False,  # for readers of the file; a viewer plots /ilc/sample
            )  # fmt: skip
            self._event_ch = self._channel(
                names.TOPIC_EVENT, "json", names.SCHEMA_EVENT, "jsonschema", event_schema()
            )
            self._path_ch = (
                None
                if mission.position is None
                else self._channel(
                    names.TOPIC_PATH, "json", names.SCHEMA_PATH, "jsonschema", path_schema()
                )
            )
            raw_schema_id = self._mcap.register_schema(
                names.SCHEMA_RAW, names.RAW_ENCODING, raw_schema()
            )
            self._raw_ch = {
                d: self._mcap.register_channel(
                    names.raw_topic(d), names.RAW_ENCODING, raw_schema_id
                )
                for d in ("in", "out")
            }
            self._decoded_ch: dict[tuple[str, str], int] = {}
            wk = [
                (names.TOPIC_TF, foxglove.FRAME_TRANSFORM),
                (names.TOPIC_PATH_FLOWN, foxglove.POSES_IN_FRAME),
                (names.TOPIC_FIX, foxglove.LOCATION_FIX),
                (names.TOPIC_LOG, foxglove.LOG),
            ]
            if mission.position is not None:
                wk.append((names.TOPIC_PATH_PLANNED, foxglove.POSES_IN_FRAME))
            self._wk = {
                topic: self._channel(topic, "json", name, "jsonschema", schema)
                for topic, (name, schema) in wk
            }
            self._write_preamble(now)
            self._last_flush = now
            if mission.position is not None:
                planned = foxglove.poses_in_frame(now, mission.position.tolist())
                self._write(self._wk[names.TOPIC_PATH_PLANNED], dumps(planned), now)
            self._sync()
            self._syncer = BackgroundSync(self._file.fileno())
        except BaseException:
            # Created a moment ago by us, exclusively: a half-made preamble is not a log.
            self._file.close()
            self.path.unlink(missing_ok=True)
            raise

    def _channel(
        self, topic: str, enc: str, schema: str, schema_enc: str, data: bytes, *, tap: bool = True
    ) -> int:
        sid = self._mcap.register_schema(schema, schema_enc, data)
        cid = self._mcap.register_channel(topic, enc, sid)
        if tap and self._tap is not None:
            self._tap.channel(topic, schema, data)
            self._tapped[cid] = topic
        return cid

    def _write_preamble(self, now: float) -> None:
        h = self.header
        t = _ns(now)
        ff_bytes = h.feedforward.to_bytes()
        created = datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")
        self._mcap.add_metadata(
            names.META_PASS,
            _json_values(
                {
                    "run": h.run,
                    "iteration": h.iteration,
                    "baseline": h.baseline,
                    "format_version": names.FORMAT_VERSION,
                    "software": f"solo-ilc {__version__}",
                    "python": platform.python_version(),
                    "numpy": np.__version__,
                    "pymavlink": pymavlink.__version__,
                    "mcap": mcap.__version__,
                    "created_utc": created,
                    "feedforward_iteration": h.feedforward.iteration,
                    "feedforward_sha256": hashlib.sha256(ff_bytes).hexdigest(),
                    "log_time": "the pass runner's clock (vehicle time), ns",
                }
            ),
        )
        self._mcap.add_metadata(names.META_CONFIG, _json_values(h.config))
        self._mcap.add_metadata(names.META_MISSION, _json_values(_mission_metadata(h.mission)))
        self._mcap.add_metadata(names.META_LEARNING, _json_values(learning_mapping(h.learner)))
        self._mcap.add_metadata(names.META_VEHICLE, _json_values(h.vehicle))
        self._mcap.add_attachment(t, t, names.ATTACH_FEEDFORWARD, "application/x-npz", ff_bytes)
        self._mcap.add_attachment(
            t, t, names.ATTACH_REFERENCE, "application/x-npz", reference_npz(h.mission)
        )
        media = "application/yaml" if h.mission.kind == "attitude-profile" else "text/plain"
        name = names.ATTACH_MISSION_PREFIX + Path(h.mission.source).name
        self._mcap.add_attachment(t, t, name, media, h.mission.source_bytes)

    # -- records ---------------------------------------------------------------------------

    def sample(
        self,
        law: LawSample,
        x1: Vec3,
        x2: Vec3,
        *,
        time_boot_ms: int,
        thrust: float,
        now: float,
        climb_rate: float | None = None,
        ahead: int = 0,
    ) -> None:
        """The controller's state at sample ``law.k``: what it measured and what it sent
        (``ahead``: the target was sample k + ahead's, ``IlsmcLaw.step``)."""
        k = law.k
        rec = {
            "k": k,
            "t": k * self.header.mission.dt,
            "time_boot_ms": time_boot_ms,
            "x1": x1,
            "x2": x2,
            "x_d": self._x1d[k],
            "x2d": self._x2d[k],
            "e1": law.e1,
            "e2": law.e2,
            "sigma": law.sigma,
            "S_prev": law.S_prev,
            "u_eq": law.u_eq,
            "u_ilc": law.u_ilc,
            "u_hat": law.u_hat,
            "e_hat": law.e_hat,
            "saturated": law.saturated,
            "thrust": thrust,
            "climb_rate": self._climb[k] if climb_rate is None else climb_rate,
            "ahead": ahead,
        }
        self._block.add(_ns(now), rec)
        self._write(self._sample_ch, dumps(rec), now)
        if self._position is not None:
            tf = foxglove.frame_transform(now, x1, self._position)
            self._write(self._wk[names.TOPIC_TF], dumps(tf), now)
        self._samples += 1
        self._first_k = k if self._first_k is None else self._first_k
        self._last_k = k

    def path_sample(
        self,
        k: float,
        position: Vec3,
        velocity: Vec3,
        planned: Vec3,
        *,
        time_boot_ms: int,
        now: float,
    ) -> float:
        """A position sample of a waypoint pass beside the plan at its time (``k`` on the
        pass grid, a fraction); returns the horizontal distance between them it logged."""
        if self._path_ch is None:
            raise ValueError(f"{self.path}: the mission has no planned path to log against")
        error = float(np.hypot(planned[0] - position[0], planned[1] - position[1]))
        rec = {
            "k": k,
            "time_boot_ms": time_boot_ms,
            "position": position,
            "velocity": velocity,
            "planned": planned,
            "error_m": error,
        }
        self._write(self._path_ch, dumps(rec), now)
        return error

    def position(self, ned: Vec3, now: float) -> None:
        """LOCAL_POSITION_NED (m from home): where the vehicle's pose is drawn from now on,
        and the flown path (written at most every ``FLOWN_PATH_PERIOD_S``)."""
        self._position = ned
        self._flown.append(ned)
        if now - self._flown_at >= FLOWN_PATH_PERIOD_S:
            self._write_flown(now)

    def _write_flown(self, now: float) -> None:
        self._flown_at = now
        self._flown_written = len(self._flown)
        msg = foxglove.poses_in_frame(now, self._flown)
        self._write(self._wk[names.TOPIC_PATH_FLOWN], dumps(msg), now)

    def location(self, lat: float, lon: float, alt_amsl: float, now: float) -> None:
        """GLOBAL_POSITION_INT, for Foxglove's map panel."""
        msg = foxglove.location_fix(now, lat, lon, alt_amsl)
        self._write(self._wk[names.TOPIC_FIX], dumps(msg), now)

    def mavlink(self, direction: names.Direction, msg: Any, now: float) -> None:
        """A pymavlink message received ("in") or sent ("out"): decoded on
        /mavlink/<dir>/<TYPE>, and its frame bytes on /mavlink/<dir>/raw. A sent message
        must have been packed (its bytes are what went on the wire)."""
        buf = msg.get_msgbuf()
        if not buf:
            raise ValueError(f"{msg.get_type()}: pack it before logging it (no frame bytes)")
        msg_type = msg.get_type()
        key = (direction, msg_type)
        ch = self._decoded_ch.get(key)
        if ch is None:
            ch = self._channel(
                names.mavlink_topic(direction, msg_type),
                "json",
                names.mavlink_schema(msg_type),
                "jsonschema",
                mavlink_schema(type(msg), msg_type),
                tap=False,  # every frame, several hundred a second: the log's, not a viewer's
            )
            self._decoded_ch[key] = ch
        t = _ns(now)
        self._mcap.add_message(ch, t, dumps(mavlink_json(msg)), t)
        self._write(self._raw_ch[direction], bytes(buf), now)

    def event(
        self,
        kind: str,
        message: str,
        now: float,
        *,
        time_boot_ms: int | None = None,
        k: int | None = None,
        **data: Any,
    ) -> None:
        """Mode changes, aborts, warnings, pass start/stop (``names.EVENT_KINDS``)."""
        if kind not in names.EVENT_KINDS:
            raise ValueError(f"unknown event kind {kind!r} (known: {sorted(names.EVENT_KINDS)})")
        rec = {"kind": kind, "message": message, "time_boot_ms": time_boot_ms, "k": k, "data": data}
        self._write(self._event_ch, dumps(rec), now)
        self._write(self._wk[names.TOPIC_LOG], dumps(foxglove.log_entry(now, kind, message)), now)

    def _write(self, channel: int, payload: bytes, now: float) -> None:
        if self._closed:
            raise ValueError(f"{self.path}: the log is closed")
        t = _ns(now)
        self._mcap.add_message(channel, t, payload, t)
        self._latest = max(self._latest, now)
        topic = self._tapped.get(channel)
        if topic is not None:
            assert self._tap is not None
            self._tap.message(topic, payload, t)
        self.maybe_flush(now)

    # -- durability ------------------------------------------------------------------------

    def maybe_flush(self, now: float) -> bool:
        """Close the chunk, write it and fsync, if ``flush_interval`` has passed since the
        last flush; returns whether it did."""
        if now - self._last_flush < self.flush_interval:
            return False
        self._write_block()
        self._mcap.flush()  # type: ignore[no-untyped-call]
        self._file.flush()  # in the kernel: a killed process loses nothing before this
        self._syncer.request()  # on the disk soon, without stalling the pass (a thread's)
        self._last_flush = now
        return True

    def _write_block(self) -> None:
        """The samples since the last block, as one /ilc/sample_block message in the chunk
        that holds them (stamped with the last one's log time)."""
        if not self._block.pending:
            return
        t = self._block.last_log_time_ns
        self._mcap.add_message(self._block_ch, t, self._block.take(), t)

    def _sync(self) -> None:
        self._file.flush()
        os.fsync(self._file.fileno())

    def finish(self, outcome: Outcome, reason: str = "") -> None:
        """Say how the pass ended; written by ``close``."""
        if outcome not in ("completed", "aborted"):
            raise ValueError(f"outcome must be 'completed' or 'aborted', got {outcome!r}")
        self._outcome = (outcome, reason)

    def close(self) -> None:
        """Write the outcome and the summary section, fsync, close. Idempotent."""
        if self._closed:
            return
        if self._flown_written < len(self._flown):  # the track to its end
            self._write_flown(self._latest)
        self._closed = True
        try:
            outcome, reason = self._outcome or (
                "aborted",
                "the log was closed without an outcome (the pass runner stopped)",
            )
            self._write_block()
            span = 0 if self._first_k is None else (self._last_k or 0) - self._first_k + 1
            self._mcap.add_metadata(
                names.META_OUTCOME,
                _json_values(
                    {
                        "outcome": outcome,
                        "reason": reason,
                        "samples": self._samples,
                        "first_k": self._first_k,
                        "last_k": self._last_k,
                        "missing": span - self._samples,
                    }
                ),
            )
            self._mcap.finish()  # type: ignore[no-untyped-call]
            self._file.flush()
        finally:
            try:
                self._syncer.close()  # the end synced here, before the file is closed
            finally:
                self._file.close()

    def __enter__(self) -> IterationLogWriter:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if exc is not None and self._outcome is None:
            self.finish("aborted", f"{type(exc).__name__}: {exc}")
        self.close()


def log_path(run_dir: str | Path, iteration: int, *, baseline: bool = False) -> Path:
    """``RUN/iter-NNNN.mcap``, or ``iter-NNNN-retryM.mcap`` when an earlier attempt at the
    same pass (an interrupted one) already has the name: nothing is ever overwritten. The
    baseline pass is ``RUN/baseline.mcap`` (``baseline-retryM.mcap``): no pass number, so
    neither a person nor a glob for ``iter-*`` takes it for a learning pass."""
    stem = "baseline" if baseline else f"iter-{iteration:04d}"
    base = Path(run_dir) / f"{stem}.mcap"
    attempt = 0
    path = base
    while path.exists():
        attempt += 1
        path = base.with_name(f"{stem}-retry{attempt}.mcap")
    return path
