"""Bench section ``path``: how close the flown path comes to the plan, pass by pass.

Every figure is from real lockstep ``fly`` runs on the bundled simulator (its position is
ground truth; ``fly`` learns from what LOCAL_POSITION_NED told it):

- figure-eight and circle-climb over ArduCopter's loop in still air, 9 passes: path RMS
  and max of the last pass against the first's (the baseline in the same run), and the
  passes to 10x and 100x lower path RMS beside the attitude ITAE's;
- the same figure-eight with ``fly.learn_path`` off (the attitude alone learns): where the
  path is after as many passes;
- under ``gusts`` (a steady wind, a field over the ground that repeats every pass, gusts
  that do not): the learning run's last pass against the floor the random part alone
  leaves. The floor: the terms learned in the same world without its random part, flown
  frozen (``--frozen``) at the same pass index and seed, so under the very same gusts;
- figure-eight over the paper's inner loop (``--inner-loop paper``).
"""

from __future__ import annotations

import asyncio
import dataclasses
import io
import math
import shutil
import tempfile
from pathlib import Path

import yaml

from solo_ilc.bench.registry import BenchOptions, BenchRow, register
from solo_ilc.config import REPO_ROOT
from solo_ilc.service.run_report import Console, RunReport
from solo_ilc.service.runner import FlyOptions, fly
from solo_ilc.service.simulator import SimulatorSpec

MISSIONS = REPO_ROOT / "missions"
SCENARIOS = REPO_ROOT / "config" / "scenarios"
RMS_TARGET_M = 0.10  # issue: by pass 8, in still air
MAX_TARGET_M = 0.30
FLOOR_RATIO_TARGET = 1.5  # under gusts: within 1.5x of what the random part alone leaves


def _fly(
    directory: Path,
    mission: str,
    passes: int,
    spec: SimulatorSpec,
    *,
    config: Path | None = None,
    run: str = "run",
    frozen: bool = False,
) -> RunReport:
    opts = FlyOptions(
        mission=MISSIONS / mission,
        iterations=passes,
        run_dir=directory / run,
        config=REPO_ROOT / "config" / "solo.yaml" if config is None else config,
        simulator=spec,
        plot=False,
        handle_sigint=False,
        frozen=frozen,
    )
    report = asyncio.run(fly(opts, Console(stream=io.StringIO())))
    if report.exit_code != 0 or any(p.outcome != "completed" for p in report.passes):
        raise RuntimeError(f"the bench run {mission} did not fly every pass: {report.stopped}")
    return report


def _series(report: RunReport, key: str) -> list[float]:
    return [p.path[key] for p in report.passes]  # type: ignore[index]


def _itae(report: RunReport) -> list[float]:
    return [p.itae["roll"] + p.itae["pitch"] for p in report.passes]  # type: ignore[index]


def passes_to(values: list[float], factor: float) -> float:
    """The first pass whose value is ``factor`` times below pass 0's (NaN: none is)."""
    return next((float(j) for j, v in enumerate(values) if v * factor <= values[0]), math.nan)


def _convergence_rows(name: str, r: RunReport) -> list[BenchRow]:
    rms, mx, itae = _series(r, "rms_m"), _series(r, "max_m"), _itae(r)
    last = len(rms) - 1
    base = "pass 0, same run"
    return [
        BenchRow("path", f"{name}: path RMS, pass {last}", rms[-1], "m", rms[0], base,
                 RMS_TARGET_M),
        BenchRow("path", f"{name}: path max, pass {last}", mx[-1], "m", mx[0], base,
                 MAX_TARGET_M),
        BenchRow("path", f"{name}: passes to 10x / 100x lower path RMS", passes_to(rms, 10),
                 "passes", note=f"100x: {passes_to(rms, 100):g}"),
        BenchRow("path", f"{name}: passes to 10x / 100x lower roll+pitch ITAE",
                 passes_to(itae, 10), "passes",
                 note=f"100x: {passes_to(itae, 100):g}; ITAE {itae[0]:.3g} -> {itae[-1]:.3g}"),
        BenchRow("path", f"{name}: vertical RMS, pass {last}", r.passes[-1].path["vertical_rms_m"],  # type: ignore[index]
                 "m", r.passes[0].path["vertical_rms_m"], base),  # type: ignore[index]
    ]  # fmt: skip


def _config(directory: Path, **replace: str) -> Path:
    """config/solo.yaml with text replaced (each must be there once), in ``directory``."""
    text = (REPO_ROOT / "config" / "solo.yaml").read_text()
    for old, new in replace.items():
        if text.count(old) != 1:
            raise RuntimeError(f"config/solo.yaml: {old!r} is not there exactly once")
        text = text.replace(old, new)
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / "solo.yaml"
    path.write_text(text)
    return path


def _calm_gusts(directory: Path) -> Path:
    """The gusts scenario without what does not repeat (torque gusts, wind gusts)."""
    doc = yaml.safe_load((SCENARIOS / "gusts.yaml").read_text())
    doc.pop("gusts", None)
    doc["wind"] = {**doc["wind"], "gust_std": 0.0}
    doc["description"] = "gusts.yaml without its random part"
    path = directory / "gusts-calm.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def _gust_rows(directory: Path, passes: int) -> list[BenchRow]:
    ardu = SimulatorSpec(scenario="gusts", inner_loop="arducopter", lockstep=True)
    calm = dataclasses.replace(ardu, scenario=str(_calm_gusts(directory)))
    # holding the start in a steady 1.1 m/s wind takes about 1.6 deg of lean, and the
    # unlearned pass 0 drifts downwind past the default 20 m stray bound (20.0 m at 13.6 s)
    windy = _config(
        directory,
        **{
            "settle_lean_deg: 0.1": "settle_lean_deg: 3.0",
            "max_path_error_m: 20.0": "max_path_error_m: 60.0",
        },
    )
    mission = "figure-eight.waypoints"
    learning = _fly(directory, mission, passes + 1, ardu, config=windy, run="gusts")
    prepared = _fly(directory, mission, passes, calm, config=windy, run="calm")
    shutil.copytree(prepared.run_dir, directory / "floor")
    floor = _fly(directory, mission, 1, ardu, config=windy, run="floor", frozen=True)
    (flown,) = floor.passes
    last = learning.passes[-1]
    assert flown.path is not None and last.path is not None
    return [
        BenchRow("path", f"gusts: path RMS, pass {last.iteration}", last.path["rms_m"], "m",
                 flown.path["rms_m"], "random part alone (frozen, same gusts)",
                 FLOOR_RATIO_TARGET * flown.path["rms_m"],
                 note=f"pass 0: {learning.passes[0].path['rms_m']:.3g} m"),  # type: ignore[index]
    ]  # fmt: skip


@register("path")
def section(options: BenchOptions) -> list[BenchRow]:
    """The ``solo-ilc bench`` section (``solo_ilc.service.path_bench`` in SECTION_MODULES)."""
    passes = 4 if options.quick else 9
    still = SimulatorSpec(scenario="nominal", inner_loop="arducopter", lockstep=True)
    rows: list[BenchRow] = []
    with tempfile.TemporaryDirectory(prefix="solo-ilc-bench-path-") as tmp:
        d = Path(tmp)
        f8 = _fly(d / "f8", "figure-eight.waypoints", passes, still)
        rows += _convergence_rows("figure-eight", f8)
        cc = _fly(d / "cc", "circle-climb.waypoints", passes, still)
        rows += _convergence_rows("circle-climb", cc)
        off = d / "off"
        config = _config(off, **{"learn_path: true ": "learn_path: false"})
        att = _fly(off, "figure-eight.waypoints", passes, still, config=config)
        rows.append(
            BenchRow("path", f"figure-eight, attitude only: path RMS, pass {passes - 1}",
                     _series(att, "rms_m")[-1], "m", _series(f8, "rms_m")[-1],
                     "the path learned, same passes",
                     note=f"ITAE {_itae(att)[0]:.3g} -> {_itae(att)[-1]:.3g}")
        )  # fmt: skip
        paper = dataclasses.replace(still, inner_loop="paper")
        on_paper = _fly(d / "p", "figure-eight.waypoints", passes, paper)
        rows += _convergence_rows("figure-eight, paper loop", on_paper)
        g = d / "gusts"
        g.mkdir()
        rows += _gust_rows(g, passes)
    return rows
