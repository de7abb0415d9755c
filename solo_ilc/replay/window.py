"""Which stretch of a flight log is the pass: ``--window START:END`` in log seconds,
``--mode NAME`` (or ``NAME:N`` for its N-th stretch) for the span flown in one mode, or
by default all of the log where both the actual and the desired attitude are logged; and
in which segment (``segments``: each on its own clock). ``--segment N`` names it; else a
window must lie in exactly one segment's clock, a mode's stretches are counted over the
whole log, and a log of several segments has no default window."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from solo_ilc.configio import ConfigError
from solo_ilc.replay.errors import ReplayError
from solo_ilc.replay.flight import FlightLog, ModeSpan


@dataclass(frozen=True)
class Window:
    start: float
    end: float
    how: str

    def as_dict(self) -> dict[str, Any]:
        return {"start": self.start, "end": self.end, "how": self.how}


def parse_window(text: str) -> tuple[float, float]:
    """'START:END' in seconds, START < END, both finite."""
    start, sep, end = text.partition(":")
    try:
        a, b = float(start), float(end)
    except ValueError:
        a = b = math.nan
    if not sep or not (math.isfinite(a) and math.isfinite(b)):
        raise ConfigError("--window", "", f"must be START:END in log seconds, got {text!r}")
    if not a < b:
        raise ConfigError("--window", "", f"START must be before END, got {text!r}")
    return a, b


def parse_mode(text: str) -> tuple[str, int | None]:
    """'NAME' or 'NAME:N' (N counts the stretches flown in that mode from 1)."""
    name, sep, nth = text.partition(":")
    if not name:
        raise ConfigError("--mode", "", f"must be NAME or NAME:N, got {text!r}")
    if not sep:
        return name.upper(), None
    if not nth.isdigit() or int(nth) < 1:
        raise ConfigError("--mode", "", f"N in NAME:N must be 1, 2, ..., got {text!r}")
    return name.upper(), int(nth)


def _spans(spans: list[ModeSpan]) -> str:
    return (
        "; ".join(f"{s.name} {s.start:.2f}..{s.end:.2f} s (segment {s.segment})" for s in spans)
        or "none logged"
    )


def _coverage(log: FlightLog) -> tuple[float, float] | None:
    """Where a (one-segment) log has both actual and desired attitude."""
    a, d = log.attitude.span, log.desired.span
    if a is None or d is None or max(a[0], d[0]) >= min(a[1], d[1]):
        return None
    return max(a[0], d[0]), min(a[1], d[1])


def _segments(log: FlightLog) -> str:
    return "; ".join(s.describe() for s in log.segments)


def _in_segment(log: FlightLog, segment: int | None) -> list[int]:
    """The segment numbers a choice may come from."""
    n = len(log.segments)
    if segment is None:
        return list(range(1, n + 1))
    if not 1 <= segment <= n:
        raise ReplayError(
            log.path, "--segment", f"the log has {n} segment(s), not {segment}: {_segments(log)}"
        )
    return [segment]


def _by_window(log: FlightLog, text: str, numbers: list[int]) -> tuple[FlightLog, Window]:
    start, end = parse_window(text)
    fits, spans = [], []
    for n in numbers:
        one = log.only(n)
        cov = _coverage(one)
        where = "none" if cov is None else f"{cov[0]:.3f} .. {cov[1]:.3f} s"
        spans.append(f"segment {n}: {where}")
        if cov is not None and cov[0] <= start and end <= cov[1]:
            fits.append(one)
    if not fits:
        raise ReplayError(
            log.path,
            "--window",
            f"{start:g}:{end:g} s reaches beyond the logged attitude with both actual and "
            f"desired ({'; '.join(spans)})",
        )
    if len(fits) > 1:
        which = ", ".join(str(f.segments[0].number) for f in fits)
        raise ReplayError(
            log.path,
            "--window",
            f"{start:g}:{end:g} s is in segments {which} (each has its own clock): choose one "
            "with --segment N",
        )
    one = fits[0]
    return one, Window(start, end, f"--window {text} in {_of(log, one)}")


def _of(log: FlightLog, one: FlightLog) -> str:
    return f"segment {one.segments[0].number} of {len(log.segments)}"


def _by_mode(log: FlightLog, text: str, numbers: list[int]) -> tuple[FlightLog, Window]:
    name, nth = parse_mode(text)
    spans = [
        s for s in log.modes if (s.name == name or str(s.number) == name) and s.segment in numbers
    ]
    if not spans:
        raise ReplayError(
            log.path, "--mode", f"no stretch flown in {name}; modes: {_spans(list(log.modes))}"
        )
    if nth is None and len(spans) > 1:
        raise ReplayError(
            log.path,
            "--mode",
            f"{name} was flown {len(spans)} times ({_spans(spans)}): choose one with "
            f"--mode {name}:N or --window START:END",
        )
    if nth is not None and nth > len(spans):
        raise ReplayError(log.path, "--mode", f"{name} was flown {len(spans)} times, not {nth}")
    s = spans[(nth or 1) - 1]
    one = log.only(s.segment)
    cov = _coverage(one)
    start, end = (s.start, s.end) if cov is None else (max(s.start, cov[0]), min(s.end, cov[1]))
    if cov is None or not start < end:
        raise ReplayError(
            log.path,
            "--mode",
            f"{name} {s.start:.2f}..{s.end:.2f} s (segment {s.segment}) has no attitude "
            "logged with it",
        )
    which = f" (stretch {nth} of {len(spans)})" if nth else ""
    how = f"--mode {name}{which}: {s.start:.3f} .. {s.end:.3f} s in {_of(log, one)}"
    return one, Window(start, end, how)


def choose_window(
    log: FlightLog, window: str | None, mode: str | None, segment: int | None = None
) -> tuple[FlightLog, Window]:
    """The segment the pass is in (the log as that segment has it) and the window in it.
    ``--mode NAME:N`` counts the stretches of the chosen segment, or of the whole log."""
    if window is not None and mode is not None:
        raise ConfigError("--window", "", "give --window or --mode, not both")
    if not log.segments or log.attitude.span is None or log.desired.span is None:
        raise ReplayError(log.path, "window", "the log has no attitude samples to replay")
    numbers = _in_segment(log, segment)
    if window is not None:
        return _by_window(log, window, numbers)
    if mode is not None:
        return _by_mode(log, mode, numbers)
    if len(numbers) > 1:
        raise ReplayError(
            log.path,
            "--segment",
            f"the log has {len(numbers)} segments, each on its own clock ({_segments(log)}): "
            "choose one with --segment N, --window or --mode (--list shows them)",
        )
    one = log.only(numbers[0])
    cov = _coverage(one)
    if cov is None:
        raise ReplayError(
            log.path,
            "window",
            f"{_of(log, one)} has no stretch with both actual and desired attitude logged",
        )
    return one, Window(
        cov[0],
        cov[1],
        f"the whole of {_of(log, one)} (where actual and desired attitude are both logged)",
    )
