"""What a person watching ``fly`` sees: a live bar per pass and the TPI table, pass by pass.

The bar redraws at most every ``interval_s`` of wall time, only on a terminal; the table
prints one row per pass under a header, with the ratio of the first pass's total ITAE to
this one's (how many times better learning made it).
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TextIO

AXES = ("roll", "pitch", "yaw")


@dataclass(frozen=True)
class TableRow:
    iteration: int
    outcome: str
    itae: dict[str, float]
    rms: dict[str, float]
    max_abs: dict[str, float]
    path: dict[str, float] | None = None  # PathErrors.as_mapping(); None: no planned path
    label: str | None = None  # instead of the pass number ("base": the baseline pass)


class ProgressBar:
    def __init__(self, stream: TextIO, label: str, *, enabled: bool, interval_s: float = 0.2):
        self.stream = stream
        self.label = label
        self.enabled = enabled
        self.interval_s = interval_s
        self._next = 0.0
        self._drawn = False

    def update(self, k: int, n: int, err_deg: float) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        if now < self._next:
            return
        self._next = now + self.interval_s
        width = 30
        done = int(width * (k + 1) / n)
        bar = "#" * done + "." * (width - done)
        self.stream.write(
            f"\r{self.label} [{bar}] {100 * (k + 1) / n:5.1f}% k={k + 1}/{n} |e| {err_deg:6.2f} deg"
        )
        self.stream.flush()
        self._drawn = True

    def close(self) -> None:
        if self._drawn:
            self.stream.write("\r\x1b[2K")
            self.stream.flush()
            self._drawn = False


def _f(x: float) -> str:
    return f"{x:10.4g}" if math.isfinite(x) else f"{'-':>10}"


PATH_COLS = ("rms_m", "max_m", "end_m")


def header(path: bool = False) -> str:
    cols = "".join(f"{a:>10}" for a in AXES)
    line = (
        f"{'pass':>4}  {'outcome':<9}  ITAE deg s^2{cols}  |  RMS deg{cols}  |  max deg{cols}"
        f"  | first/this"
    )
    if path:
        line += "  |  path m" + "".join(f"{c[:-2]:>10}" for c in PATH_COLS)
    return line


def row(r: TableRow, first: TableRow | None, path: bool = False) -> str:
    itae = "".join(_f(r.itae.get(a, math.nan)) for a in AXES)
    rms = "".join(_f(r.rms.get(a, math.nan)) for a in AXES)
    mx = "".join(_f(r.max_abs.get(a, math.nan)) for a in AXES)
    ratio = math.nan
    if first is not None:
        this, base = sum(r.itae.values()), sum(first.itae.values())
        ratio = base / this if this > 0 else math.nan
    name = str(r.iteration) if r.label is None else r.label
    line = f"{name:>4}  {r.outcome:<9}  {'':12}{itae}  |  {'':7}{rms}  |  {'':7}{mx}  | {_f(ratio)}"
    if path:
        p = r.path or {}
        line += f"  |  {'':6}" + "".join(_f(p.get(c, math.nan)) for c in PATH_COLS)
    return line


def table(rows: Sequence[TableRow], path: bool = False) -> str:
    first = next((r for r in rows if r.outcome == "completed"), None)
    return "\n".join([header(path), *(row(r, first, path) for r in rows)])


def stderr_is_terminal() -> bool:
    return sys.stderr.isatty()
