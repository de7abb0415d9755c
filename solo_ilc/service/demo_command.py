"""``solo-ilc demo`` (``make demo``): the main job, on the bundled simulator.

``fly`` with the paper's section 5.2 world (``paper-5.2``: the disturbance of eq. (63),
-0.2 N m on every axis from t = 10 s, and the inertia error of eq. (64)), the paper's
inner loop (PID (53)), Table 2's c and mu, over ``missions/solo-sine.yaml`` (roll and
pitch 8 deg at 0.4 Hz, inside even a Solo's 20 deg lean limit), for 10 passes. It prints
the TPI table pass by pass and saves ``learning.png`` in the run directory.

Then the path, which is what a user flies for: ``missions/figure-eight.waypoints`` over
ArduCopter's own loop (identified first) in still air, 8 passes, the attitude and the
flown path learning together: the table's path columns, and its own ``learning.png``
(``--no-path`` skips it). ``--json`` prints {"attitude": run, "path": run}.

lambda is 0.5, not Table 2's 0.9: at 0.9 each pass divides the error by ten and the fifth
pass already reaches the floor left by the float32 quaternion of SET_ATTITUDE_TARGET and
the settled start state, where the last passes only wander; at 0.5 the error halves pass
after pass for all ten (``solo-ilc fly --scenario paper-5.2 --inner-loop paper`` flies
0.9).
"""

from __future__ import annotations

import argparse
import datetime
import sys
from pathlib import Path

from solo_ilc.config import DEFAULT_CONFIG, REPO_ROOT

DEMO_MISSION = REPO_ROOT / "missions" / "solo-sine.yaml"
DEMO_SCENARIO = "paper-5.2"
DEMO_LAMBDA = 0.5
PATH_MISSION = REPO_ROOT / "missions" / "figure-eight.waypoints"
PATH_PASSES = 8


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", type=Path, default=Path("out") / "demo", help="where runs go")
    p.add_argument("--iterations", type=int, default=10, help="passes (default 10)")
    p.add_argument("--config", type=Path, default=DEFAULT_CONFIG, help="solo.yaml")
    p.add_argument("--json", action="store_true", help="print the runs as JSON on stdout")
    p.add_argument("--no-path", action="store_true", help="only the attitude demo")


def run(args: argparse.Namespace) -> int:
    import json  # noqa: PLC0415

    from solo_ilc.service.fly_command import fly_report  # noqa: PLC0415
    from solo_ilc.service.runner import FlyOptions  # noqa: PLC0415
    from solo_ilc.service.simulator import SimulatorSpec  # noqa: PLC0415

    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    say = sys.stderr if args.json else sys.stdout
    options = FlyOptions(
        mission=DEMO_MISSION,
        iterations=args.iterations,
        run_dir=args.out / f"run-{stamp}",
        config=args.config,
        simulator=SimulatorSpec(scenario=DEMO_SCENARIO, inner_loop="paper", lockstep=True),
        lam=DEMO_LAMBDA,
        progress=True,
    )
    print(
        f"solo-ilc demo: {args.iterations} passes of {DEMO_MISSION.name} on the bundled "
        f"simulator ({DEMO_SCENARIO}: eq. (63) disturbance from t = 10 s, eq. (64) inertia "
        f"error; the paper's PID (53) inner loop; c, mu of Table 2, lambda {DEMO_LAMBDA:g})",
        file=say,
        flush=True,
    )
    code, attitude = fly_report(options, args.json, "demo")
    runs = {"attitude": None if attitude is None else attitude.as_json()}
    if code == 0 and not args.no_path:
        print(
            f"\nsolo-ilc demo, the path: {PATH_PASSES} passes of {PATH_MISSION.name} over "
            "ArduCopter's own attitude loop (identified first), still air; the flown path "
            "learns beside the attitude",
            file=say,
            flush=True,
        )
        path_options = FlyOptions(
            mission=PATH_MISSION,
            iterations=PATH_PASSES,
            run_dir=args.out / f"path-{stamp}",
            config=args.config,
            simulator=SimulatorSpec(scenario="nominal", inner_loop="arducopter", lockstep=True),
            progress=True,
        )
        code, path = fly_report(path_options, args.json, "demo")
        runs["path"] = None if path is None else path.as_json()
    if args.json:
        json.dump(runs, sys.stdout, indent=1)
        sys.stdout.write("\n")
    return code
