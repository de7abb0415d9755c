"""Time as real logs have it: one file, several clocks.

A log's attitude samples, in the order they are stored, run on the vehicle's clock (time
since boot). That clock restarts at a reboot (a tlog that stayed open across power
cycles), and a circular log (the Solo's companion copy) stores its newest records before
its oldest, so its clock jumps back once where the buffer wrapped; a logging pause makes it
jump forward. Each stretch of stored records over which the clock runs on is a segment:
segments are cut where the attitude clock steps back by more than ``RESTART_S`` or forward
by more than ``JUMP_S``, and are byte ranges of the file, so every other record (modes,
rates, the desired attitude) belongs to the segment it is stored in and is timed by that
segment's clock. Within a segment, smaller steps back are arrivals out of order, sorted
later (``series.clean``).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from solo_ilc.replay.series import RESTART_S

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
# A forward step longer than this is not a gap in one recording but another stretch of
# time: no window may span it, and the gap rule would refuse to interpolate across it.
JUMP_S = 30.0
Begins = Literal["start", "reboot", "time back", "time forward"]


@dataclass(frozen=True)
class Segment:
    """Records stored in bytes [first_byte, end_byte), their attitude clock spanning
    [start, end] s; ``begins`` says why the segment starts where it does. A segment runs
    from just after the previous one's last attitude sample to just after its own."""

    number: int  # from 1, in file order
    first_byte: int
    end_byte: int
    start: float
    end: float
    samples: int
    begins: Begins

    def holds(self, at: IntArray) -> NDArray[np.bool_]:
        return (at >= self.first_byte) & (at < self.end_byte)

    def describe(self) -> str:
        return (
            f"segment {self.number} ({self.begins}): {self.start:.2f} .. {self.end:.2f} s, "
            f"{self.samples} attitude samples"
        )

    def as_dict(self) -> dict[str, Any]:
        return {
            "segment": self.number,
            "begins": self.begins,
            "start": self.start,
            "end": self.end,
            "duration": self.end - self.start,
            "samples": self.samples,
            "first_byte": self.first_byte,
            "end_byte": self.end_byte,
        }


def split_segments(
    t: FloatArray, at: IntArray, size: int, reboots: NDArray[np.bool_] | None = None
) -> tuple[Segment, ...]:
    """Segments of a log whose attitude samples (in file order) have times ``t`` (s) and
    byte offsets ``at``; ``reboots`` marks the samples (by index) known to start a new boot
    (a tlog's receive clock says so), which are cut even where the clock runs on."""
    finite = np.isfinite(t)
    t, at = t[finite], at[finite]
    if t.size == 0:
        return ()
    step = np.diff(t)
    cut = np.zeros(t.size, dtype=np.bool_)
    cut[1:] = (step < -RESTART_S) | (step > JUMP_S)
    boot = np.zeros(t.size, dtype=np.bool_)
    if reboots is not None:
        boot = reboots[finite]
        boot[0] = False
        cut |= boot
    starts = np.flatnonzero(cut)
    bounds = [0, *starts.tolist(), t.size]
    out = []
    for n, (a, b) in enumerate(itertools.pairwise(bounds)):
        begins: Begins = "start"
        if a > 0:
            begins = "reboot" if boot[a] else ("time back" if t[a] < t[a - 1] else "time forward")
        # the records stored after a segment's last attitude sample belong to the next
        # segment (a new boot's first heartbeats and parameters come before its ATTITUDE)
        first = 0 if a == 0 else int(at[a - 1]) + 1
        end = size if b == t.size else int(at[b - 1]) + 1
        # order by the segment's own clock: a reordered sample may sit at either end
        out.append(
            Segment(n + 1, first, end, float(np.min(t[a:b])), float(np.max(t[a:b])), b - a, begins)
        )
    return tuple(out)
