"""``solo-ilc fly``: fly a mission pass after pass, learning after each (one ILC iteration
per pass), against a vehicle (``--connect``) or the bundled simulator (the default).

Exit codes: 0 the run flew its passes (or met its TPI); 1 a pass ended the run early
(someone took the vehicle, the link stayed down, a target was refused) or the link
failed; 2 bad input (config, mission, run directory); 3 the vehicle or the gains were
refused before learning (a vehicle that says it will not arm, or is not ready within
``preflight.ready_timeout_s``, too); 130 interrupted (Ctrl-C, after ending the pass safely).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from solo_ilc.config import DEFAULT_CONFIG, REPO_ROOT
from solo_ilc.service import live

if TYPE_CHECKING:
    from solo_ilc.service.run_report import RunReport
    from solo_ilc.service.runner import FlyOptions

DEFAULT_MISSION = REPO_ROOT / "missions" / "solo-sine.yaml"
EXIT_REFUSED = 3


def live_address(text: str) -> live.LiveAddress:
    try:
        return live.LiveAddress.parse(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def learning_rate(text: str) -> float:
    try:
        lam = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not 0.0 < lam < 2.0:
        raise argparse.ArgumentTypeError(f"{lam:g}: Theorem 1 needs 0 < lambda < 2")
    return lam


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--connect",
        metavar="CONN",
        action="append",
        help="vehicle link: udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT, tcpin:HOST:PORT "
        "or /dev/ttyUSB0:57600 (default: start the bundled simulator on 127.0.0.1); with "
        "--formation, once per member in the file's order, in place of their connect:",
    )
    p.add_argument("--mission", type=Path, default=DEFAULT_MISSION, help="mission file")
    p.add_argument("--iterations", type=int, default=10, help="passes to fly (default 10)")
    p.add_argument("--run", type=Path, default=None, metavar="DIR", help="run directory "
                   "(resumed if it exists; default runs/MISSION-TIMESTAMP)")  # fmt: skip
    p.add_argument("--config", type=Path, default=DEFAULT_CONFIG, help="solo.yaml")
    p.add_argument("--json", action="store_true", help="print the run as JSON on stdout")
    p.add_argument("--lambda", dest="lam", type=learning_rate, default=None, metavar="L",
                   help="learning rate, overrides controller.lambda (0 < L < 2)")  # fmt: skip
    p.add_argument("--learn-aborted", action="store_true", default=None,
                   help="learn from aborted passes too (their flown part)")  # fmt: skip
    p.add_argument("--frozen", action="store_true",
                   help="fly the run's latest feedforward (attitude and path) as it is, "
                   "learning nothing from the passes")  # fmt: skip
    p.add_argument("--baseline-pass", action="store_true",
                   help="before learning, fly the reference straight as the vehicle's "
                   "attitude target (no model inversion, nothing learned): what it does "
                   "alone, the 'base' row every pass is compared with")  # fmt: skip
    p.add_argument("--signing-key", metavar="FILE", help="MAVLink 2 signing key file")
    p.add_argument("--sysid", type=int, help="our MAVLink system id (default 255)")
    p.add_argument("--compid", type=int, help="our component id (default 191)")
    p.add_argument("--target-sysid", type=int, help="the vehicle's system id (default: first)")
    p.add_argument("--no-plot", action="store_true", help="do not write learning.png")
    p.add_argument("--no-progress", action="store_true", help="no live bar")
    default = live.LiveAddress()  # argparse does not pass a const through ``type``
    p.add_argument("--live", nargs="?", const=default, default=None, metavar="HOST:PORT",
                   type=live_address,
                   help="serve the run to Foxglove over its WebSocket protocol (default "
                   f"{default.host}:{default.port}; needs {live.INSTALL_HINT})")  # fmt: skip
    p.add_argument("--warm-start", action="append", default=[], metavar="[NAME=]DIR",
                   help="seed a new run's first pass from the run in DIR (e.g. "
                   "RUN/vehicle-A), mapped through both vehicles' loop models; with "
                   "--formation, NAME= picks the member (without: every member)")  # fmt: skip
    p.add_argument("--formation", type=Path, metavar="FILE",
                   help="fly a formation (missions/formation-*.yaml): each member its own "
                   "run in RUN/vehicle-NAME, passes together")  # fmt: skip
    sim = p.add_argument_group("the bundled simulator (without --connect)")
    sim.add_argument("--scenario", default="nominal", help="config/scenarios/NAME or a path")
    sim.add_argument("--inner-loop", choices=("paper", "arducopter"), default=None)
    sim.add_argument("--firmware", choices=("4.x", "solo-3.3"), default=None)
    sim.add_argument("--seed", type=int, default=0)
    clock = sim.add_mutually_exclusive_group()
    clock.add_argument("--lockstep", action="store_true", default=None,
                       help="step when the service answers (the default; with --connect: "
                       "the vehicle is a lockstep simulator)")  # fmt: skip
    clock.add_argument("--speedup", type=float, default=None, help="real time times F instead")


def options_from(args: argparse.Namespace) -> FlyOptions:
    from solo_ilc.service.runner import FlyOptions  # noqa: PLC0415
    from solo_ilc.service.simulator import SimulatorSpec  # noqa: PLC0415

    spec = SimulatorSpec(
        scenario=args.scenario,
        inner_loop=args.inner_loop,
        firmware=args.firmware,
        seed=args.seed,
        lockstep=args.speedup is None,
        speedup=1.0 if args.speedup is None else args.speedup,
    )
    return FlyOptions(
        mission=args.mission,
        iterations=args.iterations,
        run_dir=args.run,
        config=args.config,
        connect=args.connect[0] if args.connect else None,
        simulator=spec,
        signing_key_file=args.signing_key,
        sysid=args.sysid,
        compid=args.compid,
        target_sysid=args.target_sysid,
        learn_aborted=args.learn_aborted,
        frozen=args.frozen,
        baseline_pass=args.baseline_pass,
        lam=args.lam,
        lockstep_clock=True if args.lockstep and args.connect else None,
        progress=not args.no_progress,
        plot=not args.no_plot,
        live=args.live,
        warm_start=None if not args.warm_start else Path(args.warm_start[0]),
    )


def execute(options: FlyOptions, json_output: bool, name: str = "fly") -> int:
    """Fly ``options``; the report on stdout (a table, or JSON); the exit code."""
    import json  # noqa: PLC0415
    import sys  # noqa: PLC0415

    code, report = fly_report(options, json_output, name)
    if report is not None and json_output:
        json.dump(report.as_json(), sys.stdout, indent=1)
        sys.stdout.write("\n")
    return code


def fly_report(
    options: FlyOptions, json_output: bool, name: str = "fly"
) -> tuple[int, RunReport | None]:
    """Fly ``options``, the words on the console; (exit code, the run's report or None
    when it was refused or could not start)."""
    import asyncio  # noqa: PLC0415
    import sys  # noqa: PLC0415

    from solo_ilc.link.errors import LinkError  # noqa: PLC0415
    from solo_ilc.service.preflight import PreflightError  # noqa: PLC0415
    from solo_ilc.service.progress import stderr_is_terminal  # noqa: PLC0415
    from solo_ilc.service.run_report import Console  # noqa: PLC0415
    from solo_ilc.service.runner import fly  # noqa: PLC0415
    from solo_ilc.service.simulator import SimulatorError  # noqa: PLC0415

    if options.iterations < 1:
        print(f"solo-ilc {name}: --iterations must be >= 1", file=sys.stderr)
        return 2, None
    if options.live is not None and not live.available():
        print(f"solo-ilc {name}: --live needs the foxglove-sdk package: {live.INSTALL_HINT}",
              file=sys.stderr)  # fmt: skip
        return 2, None
    console = Console(json_output=json_output, progress=options.progress and stderr_is_terminal())
    try:
        report = asyncio.run(fly(options, console))
    except PreflightError as exc:
        print(f"solo-ilc {name}: refused: {exc}", file=sys.stderr)
        return EXIT_REFUSED, None
    except (LinkError, SimulatorError) as exc:
        print(f"solo-ilc {name}: {exc}", file=sys.stderr)
        return 1, None
    console.say(f"run {report.run_dir}: {report.stopped}")
    return report.exit_code, report


def run(args: argparse.Namespace) -> int:
    if args.formation is not None:
        from solo_ilc.formation.command import run_formation  # noqa: PLC0415

        return run_formation(args, options_from(args))
    import sys  # noqa: PLC0415

    if len(args.warm_start) > 1 or any("=" in w for w in args.warm_start):
        print("solo-ilc fly: one --warm-start DIR without NAME= (names are for "
              "--formation members)", file=sys.stderr)  # fmt: skip
        return 2
    if args.connect and len(args.connect) > 1:
        print("solo-ilc fly: one --connect for one vehicle (several are for --formation "
              "members)", file=sys.stderr)  # fmt: skip
        return 2
    return execute(options_from(args), args.json)
