"""Bench section ``formation``: three vehicles on the figure-eight formation, learning
together, and the head start one vehicle's learning gives another.

- missions/formation-figure-eight.yaml in still air over ArduCopter's loop, 10 passes (9
  updates), three members that differ (B heavier in inertia and draggier, C a softer tune):
  each member's path RMS and the formation's error, pass 0 against pass 9 (the baseline in
  the same run);
- ATTITUDE -> SET_ATTITUDE_TARGET latency p99 per member with three vehicles in one service,
  against one vehicle flying the same mission alone in the same run;
- warm start: B's vehicle flown again, alone, seeded from A's run, against B's own cold
  start in the formation: first-pass path RMS and ITAE, and the passes the seeded vehicle
  needs to reach the cold one's pass-9 path RMS.
"""

from __future__ import annotations

import asyncio
import io
import math
import tempfile
from pathlib import Path

import yaml

from solo_ilc.bench.registry import BenchOptions, BenchRow, register
from solo_ilc.config import REPO_ROOT
from solo_ilc.formation.run import FormationOptions, FormationReport, FormationRun
from solo_ilc.formation.spec import load_formation
from solo_ilc.service.run_report import Console, PassReport, RunReport
from solo_ilc.service.runner import FlyOptions, fly
from solo_ilc.service.simulator import SimulatorSpec

FORMATION = REPO_ROOT / "missions" / "formation-figure-eight.yaml"
MISSION = REPO_ROOT / "missions" / "figure-eight.waypoints"
IMPROVEMENT_TARGET = 20.0  # issue: >= 20x lower by pass 9, still air
LATENCY_P99_TARGET_MS = 1.0
WARM_TARGET = 0.30  # the seeded first pass at most 30 % of the cold one (>= 70 % lower)


def _options(
    directory: Path, passes: int, scenario: str = "nominal", warm: Path | None = None
) -> FlyOptions:
    return FlyOptions(
        mission=MISSION, iterations=passes, run_dir=directory,
        simulator=SimulatorSpec(scenario=scenario, lockstep=True),
        plot=False, handle_sigint=False, warm_start=warm,
    )  # fmt: skip


def _formation(directory: Path, passes: int) -> FormationReport:
    run = FormationRun(
        FormationOptions(load_formation(FORMATION), _options(directory, passes)),
        Console(stream=io.StringIO()),
    )
    report = asyncio.run(run.main())
    if report.exit_code != 0 or any(p.outcome != "completed" for p in report.passes):
        raise RuntimeError(f"the bench formation did not fly every pass: {report.stopped}")
    return report


def _single(directory: Path, passes: int, scenario: str, warm: Path | None) -> RunReport:
    report = asyncio.run(
        fly(_options(directory, passes, scenario, warm), Console(stream=io.StringIO()))
    )
    if report.exit_code != 0:
        raise RuntimeError(f"the bench run did not fly every pass: {report.stopped}")
    return report


def _path(passes: list[PassReport]) -> list[float]:
    return [p.path["rms_m"] for p in passes]  # type: ignore[index]


def _itae(p: PassReport) -> float:
    assert p.itae is not None
    return p.itae["roll"] + p.itae["pitch"]


def _p99(passes: list[PassReport]) -> float:
    return max(p.latency_ms["p99"] for p in passes if p.latency_ms is not None)


def _learning_rows(f: FormationReport, last: int) -> list[BenchRow]:
    rows = []
    for name, r in f.members.items():
        rms = _path(r.passes)
        rows.append(BenchRow(
            "formation", f"member {name}: path RMS, pass {last}", rms[last], "m", rms[0],
            "its pass 0", target=rms[0] / IMPROVEMENT_TARGET,
            note=f"{rms[0] / rms[last]:.0f}x lower",
        ))  # fmt: skip
    errs = [p.errors.rms_m for p in f.passes if p.errors is not None]
    rows.append(BenchRow(
        "formation", f"formation error RMS, pass {last}", errs[last], "m", errs[0], "pass 0",
        target=errs[0] / IMPROVEMENT_TARGET, note=f"{errs[0] / errs[last]:.0f}x lower",
    ))  # fmt: skip
    return rows


@register("formation")
def section(options: BenchOptions) -> list[BenchRow]:
    """The ``solo-ilc bench`` section (``solo_ilc.formation.bench`` in SECTION_MODULES)."""
    passes = 4 if options.quick else 10
    last = passes - 1
    rows: list[BenchRow] = []
    with tempfile.TemporaryDirectory(prefix="solo-ilc-bench-formation-") as tmp:
        d = Path(tmp)
        f = _formation(d / "formation", passes)
        rows += _learning_rows(f, last)
        alone = _single(d / "alone", 1, "nominal", None)
        base = _p99(alone.passes)
        for name, r in f.members.items():
            rows.append(BenchRow(
                "formation", f"member {name}: ATTITUDE -> target p99, 3 vehicles",
                _p99(r.passes), "ms", base, "one vehicle alone", target=LATENCY_P99_TARGET_MS,
            ))  # fmt: skip
        b_scenario = d / "formation" / "vehicle-B" / "scenario.yaml"
        b_home = yaml.safe_load(b_scenario.read_text())
        b_home.pop("home")  # alone, B boots where the mission's home is
        alone_b = d / "b.yaml"
        alone_b.write_text(yaml.safe_dump(b_home))
        warm = _single(d / "warm", passes, str(alone_b), d / "formation" / "vehicle-A")
        cold = f.members["B"].passes
        w, c = _path(warm.passes), _path(cold)
        reach = next((j for j, v in enumerate(w) if v <= c[last]), math.nan)
        rows.append(BenchRow(
            "formation", "warm start: B's first-pass path RMS", w[0], "m", c[0],
            "B's cold first pass", target=WARM_TARGET * c[0],
            note=f"{100 * (1 - w[0] / c[0]):.0f} % lower; seeded from A's pass {last + 1}",
        ))  # fmt: skip
        rows.append(BenchRow(
            "formation", "warm start: B's first-pass ITAE roll+pitch", _itae(warm.passes[0]),
            "deg s^2", _itae(cold[0]), "B's cold first pass",
        ))  # fmt: skip
        rows.append(BenchRow(
            "formation", f"warm start: passes to B's cold pass-{last} path RMS", float(reach),
            "passes", float(last), "cold", note=f"cold pass {last}: {c[last]:.3g} m",
        ))  # fmt: skip
    return rows
