"""``solo-ilc sweep FILE --out DIR`` and ``solo-ilc sweep report DIR``.

The first runs every point of the sweep file not yet in DIR (the fast path, embedded:
a process pool as wide as the machine, or ``--workers N``; ``--ray`` on a local Ray
instance, ``--ray-address ADDRESS`` on a cluster) and writes DIR/results.parquet;
the second turns DIR into DIR/report.html and its PNGs. Exit 0 when every point has a
result, 1 when some failed after their retries (listed), 2 for a bad sweep file.

``sweep FILE --points`` lists the points with their index; ``sweep FILE --mavlink POINT
--out DIR`` flies one of them (its index, or its id as in results.parquet's ``point``)
through a lockstep ``solo-sitl`` and ``fly`` over MAVLink, and its fast path, and prints
and records (DIR/mavlink/ID.json, fly's run in DIR/mavlink/ID/run) their ITAE per pass
and axis side by side: exit 0 when every pass agrees within ``lockstep.AGREE_REL``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("file", help="the sweep file (YAML), or 'report' to report on DIR")
    p.add_argument("dir", nargs="?", type=Path, help="with 'report': the sweep directory")
    p.add_argument("--out", type=Path, help="the sweep directory (resumable)")
    p.add_argument("--workers", type=int, default=None, help="processes (default: every core)")
    p.add_argument("--ray", action="store_true", help="run the points on a local Ray instance")
    p.add_argument("--ray-address", help="run the points on the Ray cluster at ADDRESS")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.add_argument("--points", action="store_true", help="list the points with their index")
    p.add_argument(
        "--mavlink",
        metavar="POINT",
        help="fly this point (index from --points, or its id) over the lockstep MAVLink "
        "link too and compare its ITAE per pass with the fast path's",
    )
    p.add_argument("--x", help="report: the heat map's x axis (default: the sweep file's)")
    p.add_argument("--y", help="report: the heat map's y axis")


def run(args: argparse.Namespace) -> int:
    from solo_ilc.configio import ConfigError  # noqa: PLC0415

    if args.file == "report":
        from solo_ilc.sweep.report import write_report  # noqa: PLC0415

        if args.dir is None:
            raise ConfigError("sweep report", "", "give the sweep directory: sweep report DIR")
        rep = write_report(args.dir, x=args.x, y=args.y)
        print(rep.summary)
        print(f"report: {rep.html}")
        if rep.false_accepts:
            print(
                f"BUG: the margin check accepted {rep.false_accepts} setting(s) that diverged "
                "in the sweep (see the report)",
                file=sys.stderr,
            )
        return 0
    from solo_ilc.sweep.execute import run_sweep  # noqa: PLC0415
    from solo_ilc.sweep.spec import load_sweep  # noqa: PLC0415

    sweep = load_sweep(args.file)
    if args.points:
        for i, point in enumerate(sweep.points()):
            print(f"{i:>5} {point.id} {json.dumps(dict(point.settings))} seed {point.seed}")
        return 0
    if args.out is None:
        raise ConfigError("--out", "", "give the sweep directory: sweep FILE --out DIR")
    if args.mavlink is not None:
        from solo_ilc.sweep.lockstep import spot_check  # noqa: PLC0415

        check = spot_check(sweep, args.mavlink, args.out)
        print(check.text)
        print(f"recorded: {check.record}")
        return 0 if check.agrees else 1
    if args.workers is not None and args.workers < 1:
        raise ConfigError("--workers", "", "must be at least 1")
    runner = None
    if args.ray or args.ray_address:
        from solo_ilc.sweep.ray_runner import ray_runner  # noqa: PLC0415

        runner = ray_runner(args.ray_address, args.workers)
    s = run_sweep(
        sweep, args.out, workers=args.workers, progress=not args.no_progress, runner=runner
    )
    print(
        f"{s.points} points: {s.skipped} already done, {s.done} run, {len(s.failed)} failed "
        f"in {s.wall_s:.1f} s; results: {args.out / 'results.parquet'}"
    )
    for point, error in s.failed:
        print(f"FAILED {point.id} {dict(point.settings)} seed {point.seed}: {error}")
    return 1 if s.failed else 0
