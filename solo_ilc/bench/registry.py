"""The benchmark section registry and the row every section returns.

A section is a function ``(BenchOptions) -> list[BenchRow]`` registered under a name
with ``@register("name")``; its module is listed in ``SECTION_MODULES`` so that
``solo-ilc bench`` imports it (later sections — link latency, simulator speed, replay
throughput — add one line there).
"""

from __future__ import annotations

import importlib
import math
import statistics
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass

SECTION_MODULES: list[str] = [
    "solo_ilc.bench.control",
    "solo_ilc.link.bench",
    "sitl.bench",
    "solo_ilc.replay.bench",
    "solo_ilc.service.bench",
    "solo_ilc.service.path_bench",
    "solo_ilc.service.live_bench",
    "solo_ilc.sweep.bench",
    "solo_ilc.formation.bench",
]


@dataclass(frozen=True)
class BenchOptions:
    """How hard to measure: ``quick`` cuts repetitions for smoke runs (numbers noisier)."""

    quick: bool = False

    def reps(self, full: int, quick: int) -> int:
        return quick if self.quick else full


@dataclass(frozen=True)
class BenchRow:
    """One measured figure. ``target`` is an upper bound on ``value`` (same unit);
    ``ratio`` = value / baseline when a baseline was measured in the same run."""

    section: str
    name: str
    value: float
    unit: str
    baseline: float | None = None
    baseline_name: str | None = None
    target: float | None = None
    note: str = ""

    @property
    def ratio(self) -> float | None:
        if self.baseline is None or self.baseline == 0:
            return None
        return self.value / self.baseline

    @property
    def met(self) -> bool | None:
        """True/False against the target; None when the row has no target."""
        return None if self.target is None else self.value <= self.target

    def as_dict(self) -> dict[str, object]:
        return asdict(self) | {"ratio": self.ratio, "met": self.met}


Section = Callable[[BenchOptions], list[BenchRow]]
SECTIONS: dict[str, Section] = {}


def register(name: str) -> Callable[[Section], Section]:
    def deco(fn: Section) -> Section:
        if name in SECTIONS and SECTIONS[name] is not fn:
            raise ValueError(f"bench section {name!r} registered twice")
        SECTIONS[name] = fn
        return fn

    return deco


def load_sections() -> dict[str, Section]:
    for module in SECTION_MODULES:
        importlib.import_module(module)
    return SECTIONS


def percentile(samples: list[float], q: float) -> float:
    """The q-th percentile (0..100) by nearest rank."""
    if not samples:
        raise ValueError("no samples")
    s = sorted(samples)
    return s[min(len(s) - 1, max(0, math.ceil(q / 100.0 * len(s)) - 1))]


def median(samples: list[float]) -> float:
    return statistics.median(samples)


def time_once(fn: Callable[[], object]) -> float:
    """Seconds one call of ``fn`` takes."""
    t0 = time.perf_counter_ns()
    fn()
    return (time.perf_counter_ns() - t0) * 1e-9


def time_repeated(fn: Callable[[], object], repeats: int, warmup: int = 1) -> list[float]:
    for _ in range(warmup):
        fn()
    return [time_once(fn) for _ in range(repeats)]
