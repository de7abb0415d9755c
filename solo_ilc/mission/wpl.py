"""Mission Planner / QGroundControl ``QGC WPL 110`` files, checked line by line, then parsed
with pymavlink's ``mavwp``.

mavwp stops at the first thing it cannot convert with a bare ``ValueError`` and no line, and
accepts NaN, infinities and out-of-range coordinates. So every line is checked here first,
with the same tokenising as mavwp (``#`` comment lines, blank lines skipped, whitespace
separated fields), and each refusal names the line, the column and the field.
"""

from __future__ import annotations

import contextlib
import math
import os
import re
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from pymavlink import mavutil, mavwp

from solo_ilc.mission.errors import MissionError, at_line

HEADER = "QGC WPL 110"
FIELDS = (
    "index", "current", "frame", "command", "param1", "param2", "param3", "param4",
    "latitude", "longitude", "altitude", "autocontinue",
)  # fmt: skip
INT_FIELDS = frozenset({0, 1, 2, 3, 11})
# Magnitudes beyond these are typos or overflow, not missions.
BOUNDS = {8: 90.0, 9: 180.0, 10: 100_000.0}
PARAM_BOUND = 1e7
_NEWLINE = re.compile(r"\r\n|\r|\n")  # what text-mode files split on, as mavwp reads them
_TOKEN = re.compile(r"\S+")


@dataclass(frozen=True)
class WplItem:
    """One mission item as mavwp parsed it, with the line it came from."""

    line: int
    seq: int
    current: int
    frame: int
    command: int
    params: tuple[float, float, float, float]
    lat: float
    lon: float
    alt: float
    autocontinue: int


@contextlib.contextmanager
def _mavwp_consistent() -> Iterator[None]:
    """mavwp builds its MISSION_ITEMs with the dialect mavutil has loaded but picks their
    arguments by the MAVLINK20 environment variable: a module that sets the variable after
    mavutil loaded MAVLink 1 (a MAVLink 2 client in the same process) makes every item one
    argument too many. Here the variable says what the loaded dialect is, then goes back."""
    env = os.environ.get("MAVLINK20")
    if mavutil.mavlink.WIRE_PROTOCOL_VERSION == "2.0":
        os.environ["MAVLINK20"] = "1"
    else:
        os.environ.pop("MAVLINK20", None)
    try:
        yield
    finally:
        if env is None:
            os.environ.pop("MAVLINK20", None)
        else:
            os.environ["MAVLINK20"] = env


def read_wpl(path: str | Path, data: bytes) -> tuple[WplItem, ...]:
    """Validate ``data`` (the bytes of ``path``) and parse it with mavwp."""
    lines = _validated_lines(path, data)
    loader = mavwp.MAVWPLoader()
    try:
        with _mavwp_consistent():
            loader.load(str(path))
    except (OSError, ValueError, mavwp.MAVWPError) as exc:  # our checks should make this rare
        raise MissionError(path, "", f"pymavlink mavwp could not parse it: {exc}") from exc
    if loader.count() != len(lines):
        raise MissionError(
            path,
            "",
            f"mavwp read {loader.count()} items, the file has {len(lines)} item lines "
            "(was it changed while being read?)",
        )
    return tuple(
        WplItem(
            line=line,
            seq=int(w.seq),
            current=int(w.current),
            frame=int(w.frame),
            command=int(w.command),
            params=(float(w.param1), float(w.param2), float(w.param3), float(w.param4)),
            lat=float(w.x),
            lon=float(w.y),
            alt=float(w.z),
            autocontinue=int(w.autocontinue),
        )
        for line, w in zip(lines, loader.wpoints, strict=True)
    )


def _validated_lines(path: str | Path, data: bytes) -> list[int]:
    """Line numbers of the item lines, after checking every field of every line."""
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise at_line(path, line, f"not UTF-8 text (byte {exc.start} of the file)") from exc
    rows = _NEWLINE.split(text)
    if not rows or rows[0].strip() != HEADER:
        got = rows[0].strip()[:40] if rows else ""
        raise at_line(path, 1, f"expected the header {HEADER!r}, got {got!r}")
    item_lines: list[int] = []
    for number, raw in enumerate(rows[1:], start=2):
        if raw.startswith("#") or not raw.strip():
            continue
        tokens = list(_TOKEN.finditer(raw))
        if len(tokens) != len(FIELDS):
            raise at_line(
                path,
                number,
                f"expected {len(FIELDS)} tab-separated fields "
                f"({' '.join(FIELDS)}), got {len(tokens)}",
            )
        for i, tok in enumerate(tokens):
            _check_field(path, number, i, tok)
        seq = int(tokens[0].group())
        if seq != len(item_lines):
            raise at_line(
                path,
                number,
                f"items must be numbered 0, 1, 2, ...: expected {len(item_lines)}, got {seq}",
                column=tokens[0].start() + 1,
                field="field 1, index",
            )
        item_lines.append(number)
    if not item_lines:
        raise at_line(path, 1, "no mission items after the header (item 0 must be home)")
    return item_lines


def _check_field(path: str | Path, line: int, i: int, tok: re.Match[str]) -> None:
    text = tok.group()

    def refuse(message: str) -> MissionError:
        return at_line(
            path, line, message, column=tok.start() + 1, field=f"field {i + 1}, {FIELDS[i]}"
        )

    if i in INT_FIELDS:
        try:
            number = int(text)
        except ValueError:
            raise refuse(f"not an integer: {text!r}") from None
        if i in (1, 11) and number not in (0, 1):
            raise refuse(f"must be 0 or 1, got {text}")
        if not 0 <= number <= 65535:
            raise refuse(f"out of range 0..65535: {text}")
        return
    try:
        value = float(text)
    except ValueError:
        raise refuse(f"not a number: {text!r}") from None
    if not math.isfinite(value):
        raise refuse(f"must be finite, got {text!r}")
    bound = BOUNDS.get(i, PARAM_BOUND)
    if abs(value) > bound:
        raise refuse(f"out of range -{bound:g}..{bound:g}: {text}")
