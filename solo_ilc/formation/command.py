"""``solo-ilc fly --formation FILE``: the formation's words and its ``--json``.

Exit codes as ``fly``'s: 0 every member flew its passes, 1 a pass ended the formation early
(or a member's link failed), 2 bad input (the formation file, a member's config, plans that
come closer than ``min_separation_m``), 3 a member was refused before learning, 130 Ctrl-C.
"""

from __future__ import annotations

import argparse
import asyncio
import dataclasses
import json
import sys
from pathlib import Path

from solo_ilc.configio import ConfigError
from solo_ilc.formation.run import FormationOptions, FormationReport, FormationRun
from solo_ilc.formation.spec import Formation, load_formation
from solo_ilc.service.run_report import Console
from solo_ilc.service.runner import FlyOptions


def warm_starts(formation: Formation, given: list[str]) -> dict[str, Path]:
    """``--warm-start [NAME=]DIR`` per member; ConfigError naming an unknown member."""
    names = [m.name for m in formation.members]
    out: dict[str, Path] = {}
    for text in given:
        name, sep, path = text.partition("=")
        if not sep:
            out.update(dict.fromkeys(names, Path(text)))
        elif name in names:
            out[name] = Path(path)
        else:
            raise ConfigError("--warm-start", name, f"no such member (members: {names})")
    return out


def with_connections(formation: Formation, connect: list[str] | None) -> Formation:
    """The members' links from ``--connect``, once per member in the file's order (none
    given: the file's own); ConfigError when the count does not match."""
    if not connect:
        return formation
    members = formation.members
    if len(connect) != len(members):
        raise ConfigError(
            "--connect", "", f"{len(connect)} given for the formation's {len(members)} members"
        )
    linked = tuple(dataclasses.replace(m, connect=c) for m, c in zip(members, connect, strict=True))
    try:
        spec = dataclasses.replace(formation.spec, vehicles=linked)
    except ValueError as exc:  # two members on one vehicle
        raise ConfigError("--connect", "", str(exc)) from exc
    return dataclasses.replace(formation, spec=spec)


def fly_formation(
    formation: Formation, options: FlyOptions, warm: dict[str, Path], console: Console
) -> FormationReport:
    base = dataclasses.replace(options, warm_start=None, connect=None)
    run = FormationRun(FormationOptions(formation, base, warm), console)
    return asyncio.run(run.main())


def run_formation(args: argparse.Namespace, options: FlyOptions) -> int:
    if options.iterations < 1:
        print("solo-ilc fly: --iterations must be >= 1", file=sys.stderr)
        return 2
    formation = with_connections(load_formation(args.formation), args.connect)
    warm = warm_starts(formation, args.warm_start)
    console = Console(json_output=args.json)
    report = fly_formation(formation, options, warm, console)
    console.say(f"formation {report.run_dir}: {report.stopped}")
    if args.json:
        json.dump(report.as_json(), sys.stdout, indent=1)
        sys.stdout.write("\n")
    return report.exit_code
