"""``solo-ilc bench --section sweep``: the fast path per pass against the lockstep link's
pass in the same run, a small embedded sweep's throughput, and (with Ray installed) a
sweep on a local Ray instance of 1 and of 2 workers, and Ray's per-task overhead.

The fast-path pass is a 20 s pass of missions/solo-sine-like sines over ArduCopter's
400 Hz cascade (8000 vehicle ticks, 2000 law samples), with eq. (60)'s update after it,
from a vehicle already airborne and identified; the baseline is ``sitl.bench``'s lockstep
pass of the same length, a lean MAVLink client answering every sample over TCP.
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path
from typing import Any

from sitl.bench import lockstep_pass
from sitl.scenario import load_scenario
from solo_ilc.bench.registry import BenchOptions, BenchRow, median, register
from solo_ilc.config import DEFAULT_CONFIG, load_config
from solo_ilc.mission import MissionLimits, load_mission
from solo_ilc.service.bench import sine_profile
from solo_ilc.service.inner_loop import LoopKind, choose_inner_loop, make_learner
from solo_ilc.service.thrust import ClimbRateThrust
from solo_ilc.sweep.execute import Runner, run_sweep
from solo_ilc.sweep.fastpath import FastPath, FastSetup
from solo_ilc.sweep.spec import load_sweep

PASS_S = 20.0
FAST_TARGET_MS = 20.0  # issue 13: >= 1000x real time for a 20 s pass
SWEEP_TARGET_S = 600.0  # issue 13: 1,000 runs x 10 passes in 10 minutes, embedded


def fast_pass_s(kind: LoopKind, scenario: str, repeats: int) -> list[float]:
    """Wall seconds per pass (flight and learning update), ``repeats`` passes of one run."""
    cfg = load_config(DEFAULT_CONFIG)
    with tempfile.TemporaryDirectory() as tmp:
        path = sine_profile(Path(tmp), PASS_S)
        mission = load_mission(path, cfg.controller.dt, MissionLimits.unchecked(89.0))
    fp = FastPath(FastSetup(cfg, load_scenario(scenario), mission, kind))
    fp.airborne()
    choice = choose_inner_loop(fp.params, cfg)
    model = choice.model if choice.model is not None else fp.identify()[0]
    learner = make_learner(choice.kind, model, cfg, fp.mission, fp.limits.lean_limit)
    thrust = ClimbRateThrust(fp.mission.climb_rate, fp.params)
    out = []
    for j in range(repeats):
        fp.reset()
        t0 = time.perf_counter()
        data, _ = fp.fly_pass(j, learner.law(), thrust)
        learner.learn(data.x1, data.x2, data.valid)
        out.append(time.perf_counter() - t0)
    return out


_SWEEP = """\
name: bench
base: {{mission: sine.yaml, scenario: nominal, inner_loop: arducopter}}
axes:
  - {{key: config.arducopter.lambda, values: {lambdas}}}
seeds: [0]
passes: 10
"""
SMALL = [0.5, 0.7, 0.9, 1.1]
# Ray's sweep: two runs per lambda of the small one's range, four per worker at 2 workers,
# so the last round's imbalance (runs differ by a few %) is a small part of the whole
RAY_SWEEP = [0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.1]
RAY_SPEEDUP_TARGET = 1.8  # issue 13: 2 workers >= 1.8x one worker on the same sweep


def _timed_sweep(
    d: Path, quick: bool, lambdas: list[float], runner: Runner | None = None
) -> tuple[float, int, int]:
    """(wall s, runs, passes) of a len(lambdas)-run x 10-pass sweep of ArduCopter passes
    (20 s, or 6 s when quick) in ``d``; a failed point is an error, not a faster sweep."""
    sine_profile(d, 6.0 if quick else PASS_S, "sine")
    (d / "bench.yaml").write_text(_SWEEP.format(lambdas=lambdas))
    t0 = time.perf_counter()
    s = run_sweep(load_sweep(d / "bench.yaml"), d / "out", progress=False, runner=runner)
    wall = time.perf_counter() - t0
    if s.failed:
        raise RuntimeError(f"bench sweep: {len(s.failed)} point(s) failed: {s.failed[0][1]}")
    return wall, s.done, s.done * 10


def small_sweep(quick: bool) -> tuple[float, int, int]:
    """(wall s, runs, passes) of a 4-run x 10-pass embedded sweep of 20 s ArduCopter passes."""
    with tempfile.TemporaryDirectory() as tmp:
        return _timed_sweep(Path(tmp), quick, SMALL)


def _warm() -> None:
    """A worker's first task: the imports every point needs; held a moment so that each of
    the instance's workers takes one (a finished worker would take the next)."""
    import solo_ilc.sweep.execute  # noqa: F401, PLC0415

    time.sleep(1.0)


def ray_sweep_s(quick: bool, workers: int) -> tuple[float, int] | None:
    """(wall s, runs) of the RAY_SWEEP sweep on a local Ray instance of ``workers`` CPUs,
    its workers started and warm (the instance's start is not the sweep's); None without
    Ray (the optional extra)."""
    try:
        import ray  # noqa: PLC0415
    except ImportError:
        return None
    from solo_ilc.sweep.ray_runner import ray_runner  # noqa: PLC0415

    ray.init(num_cpus=workers, include_dashboard=False)
    try:
        warm: Any = ray.remote(num_cpus=1)(_warm)
        ray.get([warm.remote() for _ in range(workers)])
        with tempfile.TemporaryDirectory() as tmp:
            wall, runs, _ = _timed_sweep(Path(tmp), quick, RAY_SWEEP, ray_runner(None, workers))
        return wall, runs
    finally:
        ray.shutdown()


def ray_task_overhead_ms(tasks: int) -> float | None:
    """Mean wall ms per no-op Ray task on a local instance, submitted all at once and
    gathered; None without Ray (the optional extra)."""
    try:
        import ray  # noqa: PLC0415
    except ImportError:
        return None
    ray.init(num_cpus=os.cpu_count(), include_dashboard=False)
    try:
        noop: Any = ray.remote(lambda: None)
        ray.get([noop.remote() for _ in range(10)])  # workers up
        t0 = time.perf_counter()
        ray.get([noop.remote() for _ in range(tasks)])
        return (time.perf_counter() - t0) / tasks * 1e3
    finally:
        ray.shutdown()


@register("sweep")
def section(options: BenchOptions) -> list[BenchRow]:
    reps = options.reps(5, 2)
    ardu = median(fast_pass_s("arducopter", "nominal", reps)) * 1e3
    paper = median(fast_pass_s("paper", "paper-5.2", reps)) * 1e3
    lock = lockstep_pass("arducopter", PASS_S) * 1e3
    wall, runs, passes = small_sweep(options.quick)
    workers = os.cpu_count() or 1
    per_pass = wall / max(passes, 1)
    projected = 1000 * 10 * per_pass
    rows = [
        BenchRow("sweep", "fast path: 20 s pass, ArduCopter 400 Hz, + learning", ardu, "ms",
                 lock, "lockstep pass over MAVLink", FAST_TARGET_MS,
                 "one core; per-tick Python: the vehicle's 8000 steps dominate"),
        BenchRow("sweep", "fast path: 20 s pass, paper loop 100 Hz, + learning", paper, "ms",
                 note="one core"),
        BenchRow("sweep", f"embedded sweep: {runs} runs x 10 passes", wall, "s",
                 note=f"{workers} workers; take-off and identification included"),
        BenchRow("sweep", "1,000 runs x 10 passes, projected from that", projected, "s",
                 target=SWEEP_TARGET_S, note=f"{per_pass * 1e3:.0f} ms per pass, all in"),
    ]  # fmt: skip
    one, two = ray_sweep_s(options.quick, 1), ray_sweep_s(options.quick, 2)
    if one is not None and two is not None:
        (t1, n), (t2, _) = one, two
        label = f"Ray: {n} runs x 10 passes"
        rows += [
            BenchRow("sweep", f"{label}, 1 worker", t1, "s",
                     note="local instance, its worker started and warm"),
            # the target as an upper bound on the 2-worker wall: 1 worker's / 1.8
            BenchRow("sweep", f"{label}, 2 workers", t2, "s", t1, "1 worker",
                     t1 / RAY_SPEEDUP_TARGET, "a point a task"),
            BenchRow("sweep", "Ray: speed-up, 2 workers over 1", t1 / t2, "x",
                     note=f"target >= {RAY_SPEEDUP_TARGET:g}x: the 2-worker row's target"),
        ]  # fmt: skip
    overhead = ray_task_overhead_ms(options.reps(500, 100))
    if overhead is not None:
        rows.append(BenchRow("sweep", "Ray: per-task overhead, local instance", overhead, "ms",
                             note="a no-op task, submitted in bulk"))  # fmt: skip
    return rows
