"""From file names to a replay: which reader a log needs, and the one entry point
``replay_logs`` that ``solo-ilc replay`` (and the report, for a third-party flight) uses."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Literal

from solo_ilc.config import DEFAULT_CONFIG, load_config
from solo_ilc.configio import ConfigError
from solo_ilc.log import load_feedforward, read_iteration_log
from solo_ilc.mission import MissionLimits, load_mission
from solo_ilc.replay.dataflash import read_dataflash
from solo_ilc.replay.flight import FlightLog
from solo_ilc.replay.flight_replay import FlightOptions, Start, replay_flight
from solo_ilc.replay.mcap_replay import replay_mcap
from solo_ilc.replay.result import ReplayResult
from solo_ilc.replay.tlog import read_tlog

LogKind = Literal["mcap", "dataflash", "tlog"]
SUFFIXES: dict[str, LogKind] = {".mcap": "mcap", ".bin": "dataflash", ".tlog": "tlog"}
FLIGHT_ONLY = "applies to .bin/.tlog flights only: an MCAP pass log holds its own window (the "
"pass events), reference, learning setup and the feedforward it flew"


def log_kind(path: Path) -> LogKind:
    if path.is_dir():
        raise ConfigError(path, "", "is a folder: give its iter-NNNN.mcap logs, in pass order")
    kind = SUFFIXES.get(path.suffix.lower())
    if kind is None:
        known = ", ".join(SUFFIXES)
        raise ConfigError(path, "", f"unknown log type {path.suffix!r} (known: {known})")
    if not path.is_file():
        raise ConfigError(path, "", "no such file")
    return kind


def read_flight(path: Path) -> FlightLog:
    return read_dataflash(path) if log_kind(path) == "dataflash" else read_tlog(path)


def replay_logs(
    paths: Sequence[Path],
    *,
    options: FlightOptions | None = None,
    config_path: Path | None = None,
    mission_path: Path | None = None,
    feedforward_path: Path | None = None,
    learning_path: Path | None = None,
) -> ReplayResult:
    """Our MCAP logs of one run (in iteration order), or one .bin/.tlog flight
    (``learning_path``: a fly pass log whose learning setup to learn it with)."""
    if not paths:
        raise ConfigError("LOG", "", "give at least one log")
    kinds = [log_kind(p) for p in paths]
    opts = options or FlightOptions()
    if all(k == "mcap" for k in kinds):
        flight_options = {
            "--window": opts.window,
            "--mode": opts.mode,
            "--segment": opts.segment,
            "--max-gap": opts.max_gap,
            "--config": config_path,
            "--mission": mission_path,
            "--feedforward": feedforward_path,
            "--learning-from": learning_path,
            "--model": None if opts.model == "auto" else opts.model,
        }
        for name, value in flight_options.items():
            if value is not None:
                raise ConfigError(name, "", FLIGHT_ONLY)
        return replay_mcap(paths, partial=opts.partial)
    if len(paths) != 1:
        raise ConfigError(
            "LOG",
            "",
            "several logs must all be MCAP pass logs of one run; replay one .bin/.tlog flight "
            "at a time (chain flights with --feedforward, the previous replay's --out)",
        )
    config = load_config(config_path or DEFAULT_CONFIG)
    log = read_flight(paths[0])
    feedforward = None
    if feedforward_path is not None:
        feedforward = (feedforward_path, load_feedforward(feedforward_path))
    learning = None
    if learning_path is not None:
        if log_kind(learning_path) != "mcap":
            raise ConfigError(learning_path, "--learning-from", "takes a fly pass log (.mcap)")
        if opts.model != "auto":
            raise ConfigError("--model", "", "the model is the pass log's with --learning-from")
        learning = (learning_path, read_iteration_log(learning_path, decode_mavlink=False))
    start = None
    if mission_path is not None:
        mission = load_mission(
            mission_path, config.controller.dt, MissionLimits.from_params(log.params)
        )
        anchor = None if feedforward is None else feedforward[1].meta.get("yaw0")
        if learning is not None and mission.start.yaw_relative:
            anchor = learning[1].reference()[2].yaw  # the heading that pass was anchored at
        start = Start(mission, None if anchor is None else float(anchor))
    return replay_flight(log, config, opts, start=start, feedforward=feedforward, learning=learning)
