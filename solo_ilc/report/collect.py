"""The passes a report shows: every pass log of a run folder (in iteration order, retries
included), single pass logs, or a .bin/.tlog flight read as one pass.

A log that cannot be read is a row that says why, not a reason to stop: the report is
where a damaged or cut pass should be seen. A cut log shows what was readable.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from solo_ilc.configio import ConfigError
from solo_ilc.log import read_selected
from solo_ilc.replay import FlightOptions, PassTrace, mcap_trace, replay_logs
from solo_ilc.replay.inputs import log_kind
from solo_ilc.replay.mcap_replay import BASELINE_NAME, LOG_NAME, REPLAY_READ, read_summary


@dataclass(frozen=True)
class Entry:
    """One row of the report: a pass (``trace``), or a file that could not be read."""

    source: Path
    trace: PassTrace | None
    error: str = ""
    read: dict[str, Any] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()

    @property
    def label(self) -> str:
        return self.trace.label if self.trace is not None else self.source.name

    def summary(self) -> dict[str, Any]:
        if self.trace is None:
            return {"label": self.label, "source": str(self.source), "error": self.error}
        return self.trace.summary() | {"warnings": list(self.warnings)}


def run_logs(run_dir: Path) -> list[Path]:
    """``iter-NNNN[-retryM].mcap`` of a run, by pass and attempt, after the baseline pass
    (``baseline[-retryM].mcap``, fly --baseline-pass) if it flew one."""
    found = []
    for p in run_dir.iterdir():
        m = LOG_NAME.match(p.name) or BASELINE_NAME.match(p.name)
        if m is not None:
            j = -1 if m.re is BASELINE_NAME else int(m.group(1))
            found.append((j, int(m.group(2) or 0), p))
    if not found:
        raise ConfigError(run_dir, "", "no pass logs (iter-NNNN.mcap) in this folder")
    return [p for _, _, p in sorted(found)]


def _mcap_entry(path: Path) -> Entry:
    try:
        log = read_selected(path, REPLAY_READ)
    except ConfigError as exc:
        return Entry(path, None, str(exc))
    try:
        trace = mcap_trace(log)
    except ConfigError as exc:
        return Entry(path, None, str(exc), read_summary(log, None))
    return Entry(path, trace, "", read_summary(log, trace))


def _flight_entry(
    path: Path,
    options: FlightOptions,
    config_path: Path | None,
    mission_path: Path | None,
    feedforward_path: Path | None,
) -> Entry:
    try:
        result = replay_logs(
            [path],
            options=options,
            config_path=config_path,
            mission_path=mission_path,
            feedforward_path=feedforward_path,
        )
    except ConfigError as exc:
        read = getattr(exc, "read", {})
        return Entry(path, None, str(exc), dict(read))
    return Entry(path, result.passes[0], "", result.read[0], result.warnings)


def collect(
    inputs: Sequence[Path],
    options: FlightOptions | None = None,
    *,
    config_path: Path | None = None,
    mission_path: Path | None = None,
    feedforward_path: Path | None = None,
) -> list[Entry]:
    entries: list[Entry] = []
    for item in inputs:
        if item.is_dir():
            entries += [_mcap_entry(p) for p in run_logs(item)]
        elif log_kind(item) == "mcap":
            entries.append(_mcap_entry(item))
        else:
            entries.append(
                _flight_entry(
                    item, options or FlightOptions(), config_path, mission_path, feedforward_path
                )
            )
    return entries
