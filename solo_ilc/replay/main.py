"""The body of ``solo-ilc replay`` (arguments: ``solo_ilc.replay.command``)."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from solo_ilc.configio import ConfigError
from solo_ilc.control.metrics import AXES
from solo_ilc.log import write_feedforward
from solo_ilc.log.json_records import dumps
from solo_ilc.replay.errors import ReplayError
from solo_ilc.replay.flight_replay import FlightOptions
from solo_ilc.replay.inputs import log_kind, read_flight, replay_logs
from solo_ilc.replay.listing import inventory, render
from solo_ilc.replay.result import ReplayResult


def flight_options(args: argparse.Namespace, partial: bool = False) -> FlightOptions:
    return FlightOptions(
        window=args.window,
        mode=args.mode,
        max_gap=args.max_gap,
        partial=partial,
        model=args.model,
        segment=args.segment,
    )


def _print_text(result: ReplayResult, written: str | None) -> None:
    for r in result.read:
        span = r.get("time_span")
        when = "" if not span else f", {span[0]:.2f} .. {span[1]:.2f} s"
        print(f"read {r['path']} ({r['format']}, {r['size']} bytes{when})")
    w = result.details.get("window", {})
    if "how" in w:
        print(f"window: {w['how']}: {w['start']:.3f} .. {w['grid_end']:.3f} s")
    m = result.details.get("model")
    if m and "reason" in m:
        print(f"model: {m['source']} ({m['kind']}): {m['reason']}")
    for w_ in result.warnings:
        print(f"warning: {w_}")
    print(f"{'pass':<28} {'axis':<6} {'ITAE deg s^2':>13} {'RMS deg':>9} {'max deg':>9}")
    for p in result.passes:
        tpi = p.tpi()
        for a in AXES:
            print(
                f"{p.label:<28} {a:<6} {tpi['itae'][a]:>13.4g} {tpi['rms'][a]:>9.4g} "
                f"{tpi['max'][a]:>9.4g}"
            )
    for p in result.passes:
        if (pe := p.path_errors()) is not None:
            print(
                f"path {p.label}: horizontal RMS {pe.rms_m:.3f} m, max {pe.max_m:.3f} m, "
                f"end {pe.end_m:.3f} m; vertical RMS {pe.vertical_rms_m:.3f} m"
            )
    if (why := result.details.get("path", {}).get("why")) is not None:
        print(f"path: none ({why})")
    ff = result.feedforward
    where = f"written to {written}" if written else "not written (no --out)"
    print(f"u_ilc_{ff.iteration}: {ff.n} samples at dt {ff.dt:g} s, {where}")


def print_json(doc: dict[str, Any]) -> None:
    """Indented JSON on stdout; JSON has no NaN, so an index without samples is null (the
    log's own encoder decides that)."""
    json.dump(json.loads(dumps(doc)), sys.stdout, indent=1)
    sys.stdout.write("\n")


def _refusal(exc: ConfigError, as_json: bool) -> int:
    print(f"solo-ilc replay: {exc}", file=sys.stderr)
    if as_json:
        doc: dict[str, Any] = {"error": str(exc), "written": None}
        if isinstance(exc, ReplayError) and exc.read:
            doc["read"] = exc.read
        print_json(doc)
    return 2


def _list(args: argparse.Namespace) -> int:
    """``--list``: what one .bin/.tlog holds; nothing is learned or written."""
    try:
        if len(args.logs) != 1 or log_kind(args.logs[0]) == "mcap":
            raise ConfigError("--list", "", "lists one .bin or .tlog flight log")
        for name in ("out", "window", "mode", "segment", "mission", "feedforward", "learning_from"):
            if getattr(args, name) is not None:
                raise ConfigError("--list", "", f"takes no --{name}: it only lists the log")
        doc = inventory(read_flight(args.logs[0]))
    except ConfigError as exc:
        return _refusal(exc, args.json)
    if args.json:
        print_json(doc)
    else:
        print("\n".join(render(doc)))
    return 0


def run(args: argparse.Namespace) -> int:
    if args.list:
        return _list(args)
    try:
        result = replay_logs(
            args.logs,
            options=flight_options(args, partial=args.partial == "learn"),
            config_path=args.config,
            mission_path=args.mission,
            feedforward_path=args.feedforward,
            learning_path=getattr(args, "learning_from", None),
        )
        written = None
        if args.out is not None:
            if args.out.exists() and not args.force:
                raise ConfigError(args.out, "", "exists; --force replaces it (atomically)")
            try:
                written = write_feedforward(args.out, result.feedforward, overwrite=args.force)
            except OSError as exc:
                raise ConfigError(args.out, "", f"cannot write: {exc.strerror or exc}") from exc
    except ConfigError as exc:
        return _refusal(exc, args.json)
    if args.json:
        print_json(result.as_json(written))
    else:
        _print_text(result, None if written is None else str(written))
    return 0
