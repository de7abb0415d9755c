"""A third-party flight log (.bin or .tlog) as read: the streams replay needs, the modes
flown, the parameters logged, and an account of the bytes that were not readable."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from solo_ilc.replay.position import LoggedPosition
from solo_ilc.replay.segments import Segment
from solo_ilc.replay.series import RESTART_S, Series

IntArray = NDArray[np.int64]
FlightFormat = Literal["dataflash", "tlog"]
# Block-based DataFlash logs end with up to a page (256 bytes, less a header) of padding;
# pymavlink uses 528 bytes as the end-of-file garbage allowance. Anything after the last
# record within that is not damage.
TAIL_ALLOWANCE = 528


@dataclass(frozen=True)
class ModeSpan:
    """A stretch flown in one mode, in log seconds of its segment's clock."""

    name: str
    number: int
    start: float
    end: float
    segment: int = 1

    def as_dict(self) -> dict[str, Any]:
        return {
            "mode": self.name,
            "number": self.number,
            "start": self.start,
            "end": self.end,
            "segment": self.segment,
        }


@dataclass(frozen=True)
class ModeChange:
    """A mode reported (a MODE record, a HEARTBEAT) at time t s, stored at byte ``at``."""

    t: float
    number: int
    at: int


def mode_spans(
    changes: Sequence[ModeChange],
    segments: tuple[Segment, ...],
    names: Mapping[int, str],
    *,
    held: bool,
) -> tuple[ModeSpan, ...]:
    """The stretches flown per segment. ``held``: a change holds until the next one or the
    segment's end (DataFlash MODE records); else a stretch runs from the first to the last
    report in the mode (heartbeats), so it is certainly inside the mode. A mode reported
    again, set twice in a row, continues its stretch. A segment after a logging pause
    (time forward) starts in the mode set last before it; after a reboot or a circular
    log's wrap (time back) the mode in force is unknown until one is recorded."""
    spans: list[ModeSpan] = []
    for seg in segments:
        mine = [c for c in changes if seg.first_byte <= c.at < seg.end_byte]
        prior = [c for c in changes if c.at < seg.first_byte]
        if held and prior and seg.begins == "time forward" and (not mine or mine[0].t > seg.start):
            mine = [ModeChange(seg.start, prior[-1].number, seg.first_byte), *mine]
        own: list[ModeSpan] = []
        for c in mine:
            t = min(max(c.t, seg.start), seg.end)
            if own and own[-1].number == c.number:
                if not held:
                    own[-1] = replace(own[-1], end=max(own[-1].end, t))
                continue
            if own and held:
                own[-1] = replace(own[-1], end=max(own[-1].start, t))
            own.append(ModeSpan(names.get(c.number, f"MODE{c.number}"), c.number, t, t, seg.number))
        if own and held:
            own[-1] = replace(own[-1], end=max(own[-1].start, seg.end))
        spans += own
    return tuple(spans)


@dataclass(frozen=True)
class Damage:
    """Bytes [start, end) of the file that are not a readable record, and the attitude
    samples on either side (log seconds; None at the file's ends)."""

    start: int
    end: int
    kind: str
    t_before: float | None
    t_after: float | None

    def overlaps(self, t0: float, t1: float) -> bool:
        lo = -np.inf if self.t_before is None else self.t_before
        hi = np.inf if self.t_after is None else self.t_after
        return bool(lo < t1 and hi > t0)

    def describe(self) -> str:
        where = f"bytes {self.start}..{self.end} ({self.end - self.start} bytes)"
        when = ", ".join(
            s
            for s in (
                None if self.t_before is None else f"after t = {self.t_before:.3f} s",
                None if self.t_after is None else f"before t = {self.t_after:.3f} s",
            )
            if s
        )
        return f"{self.kind} at {where}" + (f", {when}" if when else "")

    def as_dict(self) -> dict[str, Any]:
        return {
            "start_byte": self.start,
            "end_byte": self.end,
            "kind": self.kind,
            "t_before": self.t_before,
            "t_after": self.t_after,
        }


@dataclass(frozen=True)
class FlightLog:
    """What a reader found. ``attitude`` and ``desired`` are angles (rad) in the ZYX
    convention, ``rates`` body rates (rad/s) or None, all on the log's clock in seconds
    since the vehicle booted; ``sources`` says which messages and fields fed each."""

    path: Path
    format: FlightFormat
    size: int
    attitude: Series
    desired: Series
    rates: Series | None
    modes: tuple[ModeSpan, ...]
    params: Mapping[str, float]
    counts: Mapping[str, int]
    sources: Mapping[str, str]
    damage: tuple[Damage, ...] = ()
    notes: tuple[str, ...] = field(default=())
    segments: tuple[Segment, ...] = ()
    # what the log says it is: firmware, vehicle type ('' when it does not say)
    firmware: str = ""
    vehicle: str = ""
    # message name -> byte offsets of its records, for the position streams --list shows
    positions: Mapping[str, IntArray] = field(default_factory=dict)
    # where the vehicle was (the stream the path error is computed from), None: not logged
    position: LoggedPosition | None = None

    def only(self, number: int) -> FlightLog:
        """The log as segment ``number`` has it: its samples, modes and damage only. A
        sample stored in the segment's bytes but timed off its clock (a record of the
        previous clock written after that clock's last attitude) is not the segment's."""
        seg = self.segments[number - 1]
        a, b = seg.first_byte, seg.end_byte

        def mine(s: Series) -> Series:
            s = s.stored_in(a, b)
            return s.where((s.t >= seg.start - RESTART_S) & (s.t <= seg.end + RESTART_S))

        return replace(
            self,
            attitude=mine(self.attitude),
            desired=mine(self.desired),
            rates=None if self.rates is None else mine(self.rates),
            position=None
            if self.position is None
            else replace(self.position, series=mine(self.position.series)),
            modes=tuple(m for m in self.modes if m.segment == number),
            damage=tuple(d for d in self.damage if d.start < b and d.end > a),
            segments=(seg,),
        )

    def read_summary(self) -> dict[str, Any]:
        span = self.attitude.span
        return {
            "path": str(self.path),
            "format": self.format,
            "size": self.size,
            "messages": dict(sorted(self.counts.items())),
            "time_span": None if span is None else list(span),
            "segments": [s.as_dict() for s in self.segments],
            "sources": dict(self.sources),
            "modes": [m.as_dict() for m in self.modes],
            "params": {k: self.params[k] for k in sorted(self.params) if k.startswith("ATC_")}
            | ({"ANGLE_MAX": self.params["ANGLE_MAX"]} if "ANGLE_MAX" in self.params else {}),
            "damage": [d.as_dict() for d in self.damage],
            "notes": list(self.notes),
        }


def uncovered(
    starts: IntArray, lengths: IntArray, size: int
) -> tuple[list[tuple[int, int]], int | None]:
    """Byte ranges no record covers, and the start of a last record the file cuts short
    (None if the last record is whole)."""
    order = np.argsort(starts, kind="stable")
    s, n = starts[order], lengths[order]
    ends = s + n
    holes: list[tuple[int, int]] = []
    if s.size == 0:
        return ([(0, size)] if size else []), None
    if s[0] > 0:
        holes.append((0, int(s[0])))
    for i in np.flatnonzero(s[1:] > ends[:-1]):
        holes.append((int(ends[i]), int(s[i + 1])))
    cut = int(s[-1]) if ends[-1] > size else None
    if cut is None and ends[-1] < size:
        holes.append((int(ends[-1]), size))
    return holes, cut


def locate(
    byte: int, offsets: IntArray, times: NDArray[np.float64]
) -> tuple[float | None, float | None]:
    """Times of the attitude samples stored just before and just after ``byte``."""
    i = int(np.searchsorted(offsets, byte))
    before = float(times[i - 1]) if i > 0 else None
    after = float(times[i]) if i < offsets.size else None
    return before, after


def damage_from_holes(
    holes: list[tuple[int, int]],
    cut: int | None,
    size: int,
    att_offsets: IntArray,
    att_times: NDArray[np.float64],
) -> tuple[tuple[Damage, ...], tuple[str, ...]]:
    """Damage records for the holes (a short tail after the last record is a note, not
    damage) and for a last record cut short."""
    damage: list[Damage] = []
    notes: list[str] = []
    for a, b in holes:
        if b == size and b - a < TAIL_ALLOWANCE:
            notes.append(f"{b - a} bytes after the last record (padding, or logging stopped)")
            continue
        before, after = locate(a, att_offsets, att_times)
        damage.append(Damage(a, b, "unreadable bytes", before, after))
    if cut is not None:
        notes.append(
            f"the last record (at byte {cut}) is cut short by the end of the file "
            "(logging stopped mid-record); the records before it are whole"
        )
    return tuple(damage), tuple(notes)
