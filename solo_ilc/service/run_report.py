"""What a run tells people and programs: one ``PassReport`` per pass (the JSON rows of
``fly --json``), the ``RunReport`` around them, and the ``Console`` the words go to."""

from __future__ import annotations

import dataclasses
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO


@dataclass
class PassReport:
    iteration: int
    attempt: int
    outcome: str
    kind: str
    reason: str
    itae: dict[str, float] | None
    rms: dict[str, float] | None
    max_abs: dict[str, float] | None
    samples: int
    missing: int
    log: str
    feedforward: str  # the file flown
    learned: str | None = None  # the file learned from this pass, if any
    reset_s: float | None = None
    latency_ms: dict[str, float] | None = None  # p50, p99, jitter_p99 (PassData.timing_ms)
    # rms_m, max_m, end_m, vertical_rms_m against the planned path; None without one
    path: dict[str, float] | None = None
    # fly --live: payloads its queue dropped during this pass (None: not live)
    live_dropped: int | None = None
    # eq. (60)'s gain per axis in the update from this pass (``IlsmcLearner.learning_gains``)
    learning_gain: dict[str, float] | None = None

    def as_json(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["max"] = d.pop("max_abs")
        return d

    def baseline_json(self) -> dict[str, Any]:
        """``"baseline"`` of ``fly --json``: itae, rms, max and path are its contract."""
        d = self.as_json()
        keep = ("itae", "rms", "max", "path", "outcome", "kind", "reason", "samples", "log")
        return {k: d[k] for k in keep}


@dataclass
class RunReport:
    run_dir: Path
    inner_loop: str = ""
    passes: list[PassReport] = field(default_factory=list)
    stopped: str = ""
    exit_code: int = 0
    plot: Path | None = None
    warnings: list[str] = field(default_factory=list)
    identification: dict[str, Any] | None = None
    baseline: PassReport | None = None  # fly --baseline-pass: the reference flown alone
    against_baseline: dict[str, float] | None = None  # {pass, ratio}: baseline / last ITAE

    def as_json(self) -> dict[str, Any]:
        return {
            "run": str(self.run_dir),
            "inner_loop": self.inner_loop,
            "passes": [p.as_json() for p in self.passes],
            "stopped": self.stopped,
            "exit_code": self.exit_code,
            "plot": None if self.plot is None else str(self.plot),
            "warnings": self.warnings,
            "identification": self.identification,
            "baseline": None if self.baseline is None else self.baseline.baseline_json(),
            "against_baseline": self.against_baseline,
        }


class Console:
    """Words for people: stdout, or stderr when stdout carries JSON."""

    def __init__(
        self, *, json_output: bool = False, progress: bool = False, stream: TextIO | None = None
    ) -> None:
        self.stream: TextIO = stream or (sys.stderr if json_output else sys.stdout)
        self.progress = progress

    def say(self, text: str) -> None:
        print(text, file=self.stream, flush=True)

    def warn(self, text: str) -> None:
        print(f"warning: {text}", file=sys.stderr, flush=True)
