"""Link fault injection, sans-IO: frames in with the vehicle time, frames out when due.

Each frame's fate (drop, corruption, delay, jitter, reordering, duplication) is a hash of
the seed, the direction, the link and the frame's position in that link's stream, so a
lockstep run with the same seed and the same client suffers exactly the same faults. A
reordered frame is held back ``reorder_ms`` so the ones behind it overtake. A ``latency``
(a Wi-Fi link) is a function of the time a frame is sent, not of the frame: it wanders and
stalls, and no frame is due before the one sent ahead of it on its link. Delays are in
vehicle time: speed-up and lockstep scale them with everything else. Inbound corruption
flips a byte of a received chunk before it is parsed, so the vehicle's own parser meets it.
"""

from __future__ import annotations

import hashlib
import heapq
import struct
from collections import Counter
from typing import Generic, TypeVar

from sitl.scenario import FaultConfig

T = TypeVar("T")
_KEY = struct.Struct("<qqqqq")
_PURPOSES = {
    "blackout": 0,
    "drop": 1,
    "corrupt": 2,
    "corrupt_at": 3,
    "jitter": 4,
    "reorder": 5,
    "duplicate": 6,
    "latency": 7,
    "burst": 8,
}


class _Schedule(Generic[T]):
    def __init__(self) -> None:
        self._heap: list[tuple[int, int, int, T]] = []
        self._order = 0

    def push(self, due_us: int, link: int, item: T) -> None:
        self._order += 1
        heapq.heappush(self._heap, (due_us, self._order, link, item))

    def due(self, now_us: int) -> list[tuple[int, T]]:
        out = []
        heap = self._heap
        while heap and heap[0][0] <= now_us:
            _, _, link, item = heapq.heappop(heap)
            out.append((link, item))
        return out

    def __len__(self) -> int:
        return len(self._heap)


class LinkFaults(Generic[T]):
    """Faults for one direction; ``T`` is what travels (bytes out, messages in)."""

    def __init__(self, cfg: FaultConfig, seed: int, direction: str) -> None:
        self.cfg = cfg
        self.seed = seed
        self.direction = 0 if direction == "out" else 1
        self.enabled = cfg.active and cfg.direction in ("both", direction)
        self.names = frozenset(cfg.messages)
        self.counts: Counter[str] = Counter()
        self._position: Counter[int] = Counter()
        self._schedule: _Schedule[T] = _Schedule()
        self._last_due: Counter[int] = Counter()  # per link, for an in-order latency

    def _uniform(self, link: int, position: int, purpose: str) -> float:
        key = _KEY.pack(self.seed, self.direction, link, position, _PURPOSES[purpose])
        digest = hashlib.blake2b(key, digest_size=8).digest()
        return int.from_bytes(digest, "little") / 2.0**64

    def in_blackout(self, now_us: int, pass_time: float | None) -> bool:
        b = self.cfg.blackout
        if b is None:
            return False
        t = now_us * 1e-6 if b.clock == "boot" else pass_time
        return t is not None and b.start <= t < b.start + b.duration

    def affects(self, name: str) -> bool:
        return self.enabled and (not self.names or name in self.names)

    def apply(
        self,
        link: int,
        name: str,
        item: T,
        now_us: int,
        pass_time: float | None,
        corrupt: bool = False,
    ) -> list[T]:
        """What to deliver now; the rest is scheduled (see ``due``) or lost."""
        if not self.affects(name):
            return [item]
        pos = self._position[link]
        self._position[link] = pos + 1
        cfg = self.cfg
        if self.in_blackout(now_us, pass_time):
            self.counts["blackout"] += 1
            return []
        u = self._uniform
        if cfg.drop_pct and u(link, pos, "drop") * 100.0 < cfg.drop_pct:
            self.counts["dropped"] += 1
            return []
        if (
            corrupt
            and isinstance(item, bytes | bytearray)
            and cfg.corrupt_pct
            and (u(link, pos, "corrupt") * 100.0 < cfg.corrupt_pct)
        ):
            self.counts["corrupted"] += 1
            item = flip_byte(bytes(item), u(link, pos, "corrupt_at"))  # type: ignore[assignment]
        delay = cfg.delay_ms + cfg.jitter_ms * u(link, pos, "jitter")
        if cfg.latency is not None:
            delay += self.latency_ms(link, now_us)
        if cfg.reorder_pct and u(link, pos, "reorder") * 100.0 < cfg.reorder_pct:
            self.counts["reordered"] += 1
            delay += cfg.reorder_ms
        copies = 1
        if cfg.duplicate_pct and u(link, pos, "duplicate") * 100.0 < cfg.duplicate_pct:
            self.counts["duplicated"] += 1
            copies = 2
        if delay <= 0.0:
            return [item] * copies
        self.counts["delayed"] += 1
        due = now_us + int(delay * 1000.0)
        if cfg.latency is not None:  # in order: never before the frame ahead of it
            due = max(due, self._last_due[link])
            self._last_due[link] = due
        for _ in range(copies):
            self._schedule.push(due, link, item)
        return []

    def latency_ms(self, link: int, now_us: int) -> float:
        """The in-order latency of a frame sent at ``now_us``: between the values of this
        slot and the next (a slot is ``change_s``), plus what is left of a stall."""
        lat = self.cfg.latency
        assert lat is not None
        slot_us = lat.change_s * 1e6
        i = int(now_us // slot_us)
        into = now_us / slot_us - i
        a, b = self._uniform(link, i, "latency"), self._uniform(link, i + 1, "latency")
        ms = lat.min_ms + (lat.max_ms - lat.min_ms) * (a + (b - a) * into)
        stalled_ms = lat.burst_ms - into * lat.change_s * 1000.0
        if stalled_ms > 0 and self._uniform(link, i, "burst") * 100.0 < lat.burst_pct:
            self.counts["stalled"] += 1
            ms += stalled_ms
        return ms

    def corrupt_chunk(self, link: int, data: bytes) -> bytes:
        """Inbound corruption of a received chunk, before parsing."""
        if not (self.enabled and self.cfg.corrupt_pct):
            return data
        pos = self._position[-1 - link]
        self._position[-1 - link] = pos + 1
        if self._uniform(-1 - link, pos, "corrupt") * 100.0 >= self.cfg.corrupt_pct:
            return data
        self.counts["corrupted"] += 1
        return flip_byte(data, self._uniform(-1 - link, pos, "corrupt_at"))

    def due(self, now_us: int) -> list[tuple[int, T]]:
        return self._schedule.due(now_us)

    @property
    def pending(self) -> int:
        return len(self._schedule)


def flip_byte(data: bytes, u: float) -> bytes:
    """Invert one byte (never the first, so the frame still starts like one)."""
    if len(data) < 2:
        return data
    i = 1 + int(u * (len(data) - 1))
    return data[:i] + bytes([data[i] ^ 0xFF]) + data[i + 1 :]
