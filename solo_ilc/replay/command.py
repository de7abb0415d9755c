"""``solo-ilc replay``: logged flights in, the next feedforward u_ilc_{j+1} (eq. (60)) out.

Inputs: our MCAP pass logs (one or several of one run, in iteration order: eq. (60) is
applied successively and must reproduce what each next log flew), or one ArduPilot
DataFlash (.bin) or telemetry (.tlog) flight. ``--out`` writes the result in the
feedforward store's format (atomically; an existing file only with ``--force``); ``--json``
prints the pass's TPI and what was read. A refusal says why, writes nothing and exits 2.
``--list`` only says what a .bin/.tlog holds (``solo_ilc.replay.listing``).
"""

from __future__ import annotations

import argparse
from pathlib import Path


def add_flight_arguments(p: argparse.ArgumentParser, *, learning_from: bool = False) -> None:
    """The options that say how to read a .bin/.tlog flight (shared with ``report``; replay's
    own: ``--learning-from``)."""
    g = p.add_argument_group(".bin/.tlog flights")
    where = g.add_mutually_exclusive_group()
    where.add_argument("--window", metavar="START:END", help="the pass, in log seconds (boot)")
    where.add_argument(
        "--mode", metavar="NAME[:N]", help="the pass is the (N-th) stretch flown in this mode"
    )
    g.add_argument(
        "--segment",
        "--boot",
        type=int,
        metavar="N",
        help="the pass is in this segment of the log (its clock restarts or jumps between "
        "segments; --list shows them); default: the one the window or mode falls in",
    )
    g.add_argument("--mission", type=Path, help="learn against this mission's reference")
    g.add_argument("--config", type=Path, help="solo.yaml (default: the bundled one)")
    g.add_argument(
        "--feedforward", type=Path, metavar="IN.npz", help="u_ilc_j flown (default: zero)"
    )
    g.add_argument(
        "--max-gap",
        type=float,
        metavar="S",
        help="never interpolate across a gap longer than this (default: 2.5 median intervals)",
    )
    g.add_argument(
        "--model",
        choices=("auto", "config", "params", "identify"),
        default="auto",
        help="the inner-loop model (default auto: identified from the window where it excites "
        "the loop, else ArduCopter's cascade from the log's parameters)",
    )
    if learning_from:
        g.add_argument(
            "--learning-from",
            type=Path,
            metavar="PASS.mcap",
            help="learn with the model, gains and filters this fly pass log recorded (the same "
            "pass, in the vehicle's own log) instead of a model chosen from the flight; needs "
            "--mission; u_ilc_j defaults to the one that pass flew",
        )


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("logs", nargs="+", type=Path, metavar="LOG", help=".mcap, .bin or .tlog")
    p.add_argument("--out", type=Path, metavar="FILE.npz", help="write u_ilc_{j+1} here")
    p.add_argument("--force", action="store_true", help="replace an existing --out file")
    p.add_argument(
        "--partial",
        choices=("refuse", "learn"),
        default="refuse",
        help="a pass cut short, aborted or damaged: refuse (default), or learn from what is there",
    )
    p.add_argument("--json", action="store_true", help="print one JSON document")
    p.add_argument(
        "--list",
        action="store_true",
        help="list a .bin/.tlog's segments, modes, streams, loop parameters and replayable "
        "windows instead of replaying it",
    )
    add_flight_arguments(p, learning_from=True)


def run(args: argparse.Namespace) -> int:
    # numpy, pymavlink and mcap load only when the command runs.
    from solo_ilc.replay import main  # noqa: PLC0415

    return main.run(args)
