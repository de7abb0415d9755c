"""``solo-ilc`` command line: one subcommand per module, imported only when it runs.

Each subcommand module defines ``add_arguments(parser)`` and ``run(args) -> int`` and keeps
its heavy imports (matplotlib, pymavlink, asyncio services) inside ``run``.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from solo_ilc import __version__
from solo_ilc.configio import ConfigError

# name -> (module, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    "paper": ("solo_ilc.paper.command", "reproduce the paper's section 5 (tables, PNGs, --json)"),
    "bench": ("solo_ilc.bench.command", "benchmarks: print figures against their targets"),
    "replay": ("solo_ilc.replay.command", "logs (.mcap, .bin, .tlog) to the next feedforward"),
    "report": ("solo_ilc.report.command", "an HTML report (and PNGs) of a run or a flight"),
    "fly": ("solo_ilc.service.fly_command", "fly a mission pass after pass, learning after each"),
    "sweep": ("solo_ilc.sweep.command", "many in-process learning runs over gains and worlds"),
    "demo": ("solo_ilc.service.demo_command", "the main job: fly, learn and plot on the simulator"),
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="solo-ilc",
        description="Iterative learning sliding mode control for ArduCopter over MAVLink.",
    )
    parser.add_argument("--version", action="version", version=f"solo-ilc {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name, (module, help_text) in COMMANDS.items():
        mod = importlib.import_module(module)
        p = sub.add_parser(name, help=help_text, description=help_text)
        mod.add_arguments(p)
        p.set_defaults(_module=mod)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args._module.run(args))
    except ConfigError as exc:
        print(f"solo-ilc {args.command}: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"solo-ilc {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
