"""ArduPilot DataFlash logs (.bin), read with pymavlink's DFReader.

pymavlink's ``DFReader_binary`` opens the file: it indexes every record (pymavlink's own
indexer) and builds each message type's format from the FMT/FMTU records (its search for a
GPS clock is skipped: see ``_reader_class``). The few small messages (MODE, PARM, MSG)
are read message by message with ``recv_match``. The bulk streams (ATT, RATE: one record
per loop at up to 400 Hz) are decoded in one go from the offsets DFReader found, with the
struct format and multipliers DFReader derived: the same bytes and the same arithmetic as
``recv_match`` (tests/replay compare every value), at a fraction of the cost of one Python
object per record.

Used: ATT.DesRoll/DesPitch/DesYaw (desired) and Roll/Pitch/Yaw (actual), degrees (the
centidegree ints of older firmware are scaled by DFReader, or here where the format gives
them as plain integers), or ANG's fields of the same names where ANG has more records:
since 4.6 ArduCopter writes ATT at 10 Hz only and the loop-rate attitude (LOG_BITMASK's
ATTITUDE_FAST) as ANG (the AHRS angles and the attitude controller's target, floats in
degrees, timed at the loop's start); Copter 3.1's ATT names the desired roll and pitch
RollIn/PitchIn and the desired heading NavYaw (its YawIn is the pilot's yaw rate, not an
angle); RATE.R/P/Y (body rates, deg/s) where logged; MODE (ModeNum, else Mode) for
``--mode``; PARM for the attitude loop's parameters; MSG for the firmware and frame.
Times: each message's own TimeUS (older logs: TimeMS), seconds since boot; a MODE record
without a time field (Copter 3.1) takes the time of the ATT record stored before it. GPS
records are never a clock (their TimeMS is GPS time of week). The log is split into
segments where the attitude's (ATT's or ANG's) clock jumps (``segments``). Any exception
out of DFReader is a refusal naming the file.
"""

from __future__ import annotations

import contextlib
import functools
import io
import os
import re
import struct
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from solo_ilc.replay.errors import ReplayError
from solo_ilc.replay.flight import (
    FlightLog,
    ModeChange,
    ModeSpan,
    damage_from_holes,
    mode_spans,
    uncovered,
)
from solo_ilc.replay.position import LoggedPosition, has_fix
from solo_ilc.replay.segments import split_segments
from solo_ilc.replay.series import Series

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
ATT_FIELDS = ("Roll", "Pitch", "Yaw")
DES_FIELDS = ("DesRoll", "DesPitch", "DesYaw")
DES_FIELDS_31 = ("RollIn", "PitchIn", "NavYaw")  # Copter 3.1
RATE_FIELDS = ("R", "P", "Y")
POSITION_MESSAGES = ("POS", "GPS", "NTUN", "XKF1", "NKF1", "EKF1", "AHR2")
FMT_TYPE = 0x80
_PLAIN_INTS = "bBhHiI"  # integer format characters DFReader does not scale
_STRUCT_TO_NUMPY = {
    "b": "i1", "B": "u1", "h": "<i2", "H": "<u2", "i": "<i4", "I": "<u4",
    "q": "<i8", "Q": "<u8", "e": "<f2", "f": "<f4", "d": "<f8",
}  # fmt: skip
_STRUCT_ITEM = re.compile(r"(\d*)([a-zA-Z])")


@contextlib.contextmanager
def _quiet_fd2() -> Iterator[None]:
    """pymavlink's indexer (dfindexer, in C) writes every byte it skips straight to file
    descriptor 2, a line per byte; the damage scan reports the same with offsets and
    times instead."""
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 2)
        with contextlib.redirect_stderr(io.StringIO()):
            yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


@functools.cache
def _reader_class() -> Any:
    """DFReader_binary without its clock search: on opening it parses every record to find
    a GPS time base (and Copter 3.1's GPS layout makes it raise AttributeError: TimeMS).
    Replay never uses DFReader's timestamps: each record is timed by its own TimeUS or
    TimeMS, time since boot, and a GPS week time is never a clock."""
    from pymavlink import DFReader  # noqa: PLC0415 - heavy, only when a .bin is read

    class BootClock(DFReader.DFReaderClock):  # type: ignore[misc]
        def set_message_timestamp(self, m: Any) -> None:
            m._timestamp = 0.0

    class Reader(DFReader.DFReader_binary):  # type: ignore[misc]
        def init_clock(self) -> None:
            self.clock = BootClock()
            self._rewind(keep_messages=True)

    return Reader


@contextlib.contextmanager
def _pymavlink_open(path: Path) -> Iterator[Any]:
    """The DFReader for ``path``, closed after use."""
    reader = _reader_class()
    # DFReader prints a damaged format to stdout (where --json goes) before it raises, and
    # each record it cannot parse to stderr: the damage scan reports those with offsets
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        try:
            with _quiet_fd2():
                log = reader(str(path), zero_time_base=True)
        except Exception as exc:  # a bare Exception for a damaged FMT record
            raise ReplayError(path, "", f"not readable as a DataFlash log: {exc}") from exc
        try:
            yield log
        except ReplayError:
            raise
        except Exception as exc:  # DFReader's parsing raises anything on odd records
            what = f"{type(exc).__name__}: {exc}"
            raise ReplayError(path, "", f"not readable as a DataFlash log ({what})") from exc
        finally:
            log.close()


def _numpy_dtype(msg_struct: str, columns: list[str]) -> np.dtype[Any]:
    items = _STRUCT_ITEM.findall(msg_struct.lstrip("<"))
    fields = []
    for (count, code), name in zip(items, columns, strict=True):
        fields.append((name, f"S{count}" if code == "s" else _STRUCT_TO_NUMPY[code]))
    return np.dtype(fields)


def columns(log: Any, name: str, wanted: tuple[str, ...]) -> dict[str, FloatArray]:
    """Every whole record of message ``name`` as float64 columns, scaled as DFReader
    scales them (``v / (1 / mult)`` for multipliers below one, ``v * mult`` otherwise)."""
    tid = log.name_to_id[name]
    fmt = log.formats[tid]
    offs = np.asarray(log.offsets[tid], dtype=np.int64)
    offs = offs[offs + fmt.len <= log.data_len]
    dtype = _numpy_dtype(fmt.msg_struct, fmt.columns)
    buf = np.frombuffer(log.data_map, dtype=np.uint8)
    try:
        body = buf[offs[:, None] + np.arange(3, fmt.len)]
    finally:
        del buf  # the mmap cannot close while a view of it exists
    rec = body.view(dtype).reshape(-1)
    out: dict[str, FloatArray] = {"_offset": offs.astype(np.float64)}
    for col in wanted:
        i = fmt.colhash[col]
        with np.errstate(invalid="ignore"):  # garbage bytes may cast to NaN: counted later
            v = rec[col].astype(np.float64)
        mult = fmt.msg_mults[i]
        if mult is not None:
            v = v / (1 / mult) if 0.0 < mult < 1.0 else v * mult
        out[col] = v
    return out


def _time_column(fmt: Any, name: str, path: Path) -> tuple[str, float]:
    if "TimeUS" in fmt.colhash:
        return "TimeUS", 1e-6
    if "TimeMS" in fmt.colhash:
        return "TimeMS", 1e-3
    raise ReplayError(path, name, f"has no TimeUS or TimeMS column (columns: {fmt.columns})")


def _check_formats(log: Any, path: Path) -> None:
    """Refuse a log that redefines a message type with another layout: the offsets DFReader
    keeps per type would then mix two formats."""
    fmt_fmt = log.formats[FMT_TYPE]
    seen: dict[int, bytes] = {}
    for ofs in log.offsets[FMT_TYPE]:
        body = log.data_map[ofs + 3 : ofs + fmt_fmt.len]
        if len(body) + 3 < fmt_fmt.len:
            continue
        ftype, _, fname, layout, _ = struct.unpack(fmt_fmt.msg_struct, body)
        if ftype in seen and seen[ftype] != layout:
            name = fname.rstrip(b"\0").decode("ascii", "replace")
            raise ReplayError(
                path, name, f"format redefined at byte {ofs} ({seen[ftype]!r} -> {layout!r})"
            )
        seen[ftype] = layout


def _counts(log: Any) -> dict[str, int]:
    return {
        log.formats[t].name: int(log.counts[t])
        for t in range(256)
        if t in log.formats and log.counts[t] and t != FMT_TYPE
    }


def _found(counts: dict[str, int]) -> str:
    top = sorted(counts.items(), key=lambda kv: -kv[1])[:15]
    return ", ".join(f"{k} {v}" for k, v in top) or "no messages at all"


def _time_of(m: Any) -> float | None:
    cols = m.fmt.colhash
    if "TimeUS" in cols:
        return float(m.TimeUS) * 1e-6
    if "TimeMS" in cols:
        return float(m.TimeMS) * 1e-3
    return None


def _read_small(
    log: Any, att_offsets: IntArray, att_t: FloatArray
) -> tuple[list[ModeChange], dict[str, float], list[str]]:
    """MODE changes, PARM values and MSG texts, in file order."""
    log.rewind()
    params: dict[str, float] = {}
    changes: list[ModeChange] = []
    texts: list[str] = []
    while (m := log.recv_match(type=["MODE", "PARM", "MSG"])) is not None:
        kind = m.get_type()
        if kind == "PARM":
            params[str(m.Name)] = float(m.Value)
            continue
        if kind == "MSG":
            texts.append(str(m.Message))
            continue
        cols = m.fmt.colhash
        number = int(m.ModeNum if "ModeNum" in cols else m.Mode)
        at = int(log.offset) - m.fmt.len
        t = _time_of(m)
        if t is None:  # Copter 3.1: no time field; the ATT stored before it
            i = int(np.searchsorted(att_offsets, at)) - 1
            t = float(att_t[i]) if i >= 0 else float(att_t[0]) if att_t.size else 0.0
        changes.append(ModeChange(t, number, at))
    return changes, params, texts


def _firmware(texts: list[str], params: dict[str, float]) -> tuple[str, str]:
    """(firmware, vehicle) as the log's MSG records and parameters say them."""
    firmware = next(
        (t for t in texts if re.search(r"(ArduCopter|APM:Copter|Copter) V\d", t)),
        next((t for t in texts if re.search(r" V\d+\.\d+", t)), ""),
    )
    frame = next((t.split(":", 1)[1].strip() for t in texts if t.startswith("Frame:")), "")
    if not frame and "FRAME_CLASS" in params:
        frame = f"FRAME_CLASS {params['FRAME_CLASS']:g}"
    elif not frame and "FRAME" in params:
        frame = f"FRAME {params['FRAME']:g}"
    return firmware, frame


def _damage(log: Any, att_offsets: NDArray[np.int64], att_t: FloatArray) -> tuple[Any, ...]:
    starts = []
    lengths = []
    for t in range(256):
        if t in log.formats and log.counts[t]:
            o = np.asarray(log.offsets[t], dtype=np.int64)
            starts.append(o)
            lengths.append(np.full(o.shape, log.formats[t].len, dtype=np.int64))
    s = np.concatenate(starts) if starts else np.zeros(0, dtype=np.int64)
    n = np.concatenate(lengths) if lengths else np.zeros(0, dtype=np.int64)
    holes, cut = uncovered(s, n, int(log.data_len))
    return damage_from_holes(holes, cut, int(log.data_len), att_offsets, att_t)


def _angle_columns(log: Any, fmt: Any, names: tuple[str, ...]) -> dict[str, FloatArray]:
    """ATT (or ANG) angle columns in degrees: DFReader scales centidegree 'c'/'C' fields;
    a plain integer field is centidegrees too (ATT never logs whole degrees)."""
    cols = columns(log, fmt.name, names)
    for name in names:
        if fmt.msg_fmts[fmt.colhash[name]] in _PLAIN_INTS and not name.startswith("Time"):
            cols[name] = cols[name] * 0.01
    return cols


def _desired_fields(att_fmt: Any) -> tuple[str, ...] | None:
    for names in (DES_FIELDS, DES_FIELDS_31):
        if all(c in att_fmt.colhash for c in names):
            return names
    return None


def _attitude_message(log: Any) -> str:
    """ATT, or ANG where it carries the attitude and its target in more records (4.6 and
    later with ATTITUDE_FAST: ANG at the loop rate, ATT at 10 Hz)."""
    ang = _usable(log, "ANG", (*ATT_FIELDS, *DES_FIELDS))
    att_id = log.name_to_id.get("ATT")
    att_n = int(log.counts[att_id]) if att_id is not None else 0
    if ang is not None and int(log.counts[log.name_to_id["ANG"]]) > att_n:
        return "ANG"
    return "ATT"


def _offsets(log: Any, name: str) -> IntArray:
    tid = log.name_to_id.get(name)
    if tid is None or not log.counts[tid]:
        return np.zeros(0, dtype=np.int64)
    return np.asarray(log.offsets[tid], dtype=np.int64)


def _usable(log: Any, name: str, wanted: tuple[str, ...]) -> Any:
    """The format of message ``name`` if the log has records of it with ``wanted``."""
    tid = log.name_to_id.get(name)
    if tid is None or not log.counts[tid]:
        return None
    fmt = log.formats[tid]
    return fmt if all(c in fmt.colhash for c in wanted) else None


def _position(
    log: Any, path: Path, att_offsets: IntArray, att_t: FloatArray
) -> LoggedPosition | None:
    """POS (the EKF's position: Lat, Lng, Alt above sea level) where logged, else the GPS
    fixes (Status 3 or better): lat/lon degrees (DFReader scales the 'L' 1e-7 integers),
    altitude AMSL. A GPS record's TimeMS is GPS week time: it is timed by TimeUS (4.x), T
    (Copter 3.3's boot milliseconds) or the ATT stored before it (3.1)."""
    place = ("Lat", "Lng", "Alt")
    fmt = _usable(log, "POS", place)
    if fmt is not None:
        tcol, scale = _time_column(fmt, "POS", path)
        c = columns(log, "POS", (tcol, *place))
        t, keep = c[tcol] * scale, np.ones(c[tcol].shape, dtype=np.bool_)
        source = f"POS.Lat, Lng, Alt (the EKF's position, altitude AMSL), POS.{tcol}"
    elif (fmt := _usable(log, "GPS", ("Status", *place))) is not None:
        clock = next((col for col in ("TimeUS", "T") if col in fmt.colhash), None)
        c = columns(log, "GPS", (*([clock] if clock else []), "Status", *place))
        if clock is None:
            i = np.searchsorted(att_offsets, c["_offset"].astype(np.int64)) - 1
            t = att_t[np.clip(i, 0, att_t.size - 1)] if att_t.size else np.full(i.shape, np.nan)
            when = "the time of the ATT stored before each"
        else:
            t, when = c[clock] * (1e-6 if clock == "TimeUS" else 1e-3), f"GPS.{clock}"
        keep = c["Status"] >= 3
        source = f"GPS.Lat, Lng, Alt (3D fixes; altitude AMSL; no POS records), {when}"
    else:
        return None
    keep &= has_fix(c["Lat"], c["Lng"])
    values = np.column_stack([c[col] for col in place])[keep]
    at = c["_offset"].astype(np.int64)[keep]
    return LoggedPosition(
        Series(f"{fmt.name}.Lat/Lng/Alt", t[keep], values, False, at), "amsl", source
    )


def read_dataflash(path: str | Path) -> FlightLog:
    """Read a .bin; refuses one without ATT or without ATT's desired attitude, naming what
    it lacked and what it found."""
    p = Path(path)
    with _pymavlink_open(p) as log:
        counts = _counts(log)
        refused = {"path": str(p), "format": "dataflash", "messages": counts}
        if "ATT" not in log.name_to_id or not log.counts[log.name_to_id["ATT"]]:
            raise ReplayError(
                p,
                "ATT",
                "no ATT messages, so no actual or desired attitude (ATT.Roll/Pitch/Yaw and "
                f"DesRoll/DesPitch/DesYaw are needed); found: {_found(counts)}",
                read=refused,
            )
        _check_formats(log, p)
        att_name = _attitude_message(log)
        att_fmt = log.formats[log.name_to_id[att_name]]
        des_fields = _desired_fields(att_fmt)
        lacking = [c for c in ATT_FIELDS if c not in att_fmt.colhash]
        if des_fields is None or lacking:
            lacking += [c for c in DES_FIELDS if c not in att_fmt.colhash]
            raise ReplayError(
                p,
                "ATT",
                f"ATT lacks {', '.join(lacking)} (its columns: {', '.join(att_fmt.columns)}; "
                "Copter 3.1's RollIn, PitchIn, NavYaw would do): no desired attitude to learn "
                "against",
                read=refused,
            )
        tcol, scale = _time_column(att_fmt, att_name, p)
        att = _angle_columns(log, att_fmt, (tcol, *ATT_FIELDS, *des_fields))
        t = att[tcol] * scale
        att_offsets = att["_offset"].astype(np.int64)
        actual = Series(
            f"{att_name}.Roll/Pitch/Yaw", t, np.radians(_stack(att, ATT_FIELDS)), True, att_offsets
        )
        desired = Series(
            f"{att_name}." + "/".join(des_fields),
            t,
            np.radians(_stack(att, des_fields)),
            True,
            att_offsets,
        )
        rates = None
        faster = " (more records than ATT: its loop-rate attitude)" if att_name == "ANG" else ""
        sources = {
            "attitude": f"{att_name}.Roll, Pitch, Yaw (deg){faster}",
            "desired": f"{att_name}.{', '.join(des_fields)} (deg): the attitude controller's "
            "target",
            "rates": "forward difference of the resampled angles (no RATE messages)",
            "time": f"{att_name}.{tcol}",
        }
        rid = log.name_to_id.get("RATE")
        if rid is not None and log.counts[rid]:
            rfmt = log.formats[rid]
            if all(c in rfmt.colhash for c in RATE_FIELDS):
                rcol, rscale = _time_column(rfmt, "RATE", p)
                r = columns(log, "RATE", (rcol, *RATE_FIELDS))
                rates = Series(
                    "RATE.R/P/Y",
                    r[rcol] * rscale,
                    np.radians(_stack(r, RATE_FIELDS)),
                    False,
                    r["_offset"].astype(np.int64),
                )
                sources["rates"] = f"RATE.R, P, Y (deg/s, body rates), RATE.{rcol}"
        from pymavlink import mavutil  # noqa: PLC0415

        segments = split_segments(t, att_offsets, int(log.data_len))
        changes, params, texts = _read_small(log, att_offsets, t)
        modes: tuple[ModeSpan, ...] = mode_spans(
            changes, segments, mavutil.mode_mapping_acm, held=True
        )
        firmware, vehicle = _firmware(texts, params)
        damage, notes = _damage(log, att_offsets, t)
        position = _position(log, p, att_offsets, t)
        sources["position"] = (
            "none (no POS, and no GPS with Lat, Lng, Alt)" if position is None else position.source
        )
        return FlightLog(
            path=p,
            format="dataflash",
            size=int(log.data_len),
            attitude=actual,
            desired=desired,
            rates=rates,
            modes=modes,
            params=params,
            counts=counts,
            sources=sources,
            damage=damage,
            notes=notes,
            segments=segments,
            firmware=firmware,
            vehicle=vehicle,
            positions={n: _offsets(log, n) for n in POSITION_MESSAGES if counts.get(n)},
            position=position,
        )


def _stack(cols: dict[str, FloatArray], names: tuple[str, ...]) -> FloatArray:
    return np.column_stack([cols[n] for n in names])
