"""A fast-path setup flown the long way: a lockstep ``solo-sitl`` and the real ``fly``.

``solo-ilc sweep FILE --mavlink POINT`` and ``tests/sweep/test_fastpath_agrees.py`` both fly
a ``FastSetup`` through here: its config and scenario written out as YAML (a sweep point's
overrides are in them), its simulator parameters as ``solo-sitl --param``, its seed and
inner loop as the simulator's, so the two paths differ only in what lies between the law
and the vehicle: TCP, MAVLink, the service's link and its reset.

How close they must agree, and why (``AGREE_REL``): float32 on the wire (ATTITUDE, the
target quaternion, PARAM_VALUE) is the same on both sides (the vehicle's ``sense`` rounds,
the fast path rounds its targets), so it explains no difference at all; what differs is
the start of each pass. Both settle through the same GUIDED position controller to
fly.reset_tolerance_m / settle_*, but fly's reset also answers LOCAL_POSITION_NED at its
own rate, so each pass starts a few ticks and a few millimetres apart. Measured on
ArduCopter's cascade in still air (a 6 s sine, 3 passes): pass 0 within 0.21 % per axis,
passes 1-2 within 0.73 % (the learned feedforward carries the start difference on).
Allowed: 2 % per axis and pass. The link's faults (``sitl.faults``, a lossy-link
scenario's) act only on the lockstep side: there a difference is the link's doing.
"""

from __future__ import annotations

import asyncio
import json
import math
import shutil
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from solo_ilc.configio import ConfigError, to_mapping
from solo_ilc.link.errors import LinkError
from solo_ilc.log.atomic import atomic_write
from solo_ilc.service.preflight import PreflightError
from solo_ilc.service.run_report import Console, PassReport, RunReport
from solo_ilc.service.runner import FlyOptions, fly
from solo_ilc.service.simulator import SimulatorError, SimulatorSpec
from solo_ilc.sweep.execute import point_setup
from solo_ilc.sweep.fastpath import FastPathError, FastRun, FastSetup, fly_fast
from solo_ilc.sweep.spec import Point, Sweep

AGREE_REL = 0.02  # per axis and pass; the module's docstring says why
AXES = ("roll", "pitch", "yaw")


def fly_lockstep(
    setup: FastSetup,
    mission_file: Path,
    passes: int,
    work_dir: Path,
    *,
    console: Console | None = None,
    timeout_s: float = 600.0,
) -> RunReport:
    """``passes`` passes of ``setup`` by ``fly`` against a lockstep ``solo-sitl``; the
    run directory is ``work_dir/run``, replaced if it is there (fly would resume it)."""
    work_dir.mkdir(parents=True, exist_ok=True)
    config_file = work_dir / "config.yaml"
    scenario_file = work_dir / "scenario.yaml"
    config_file.write_text(yaml.safe_dump(to_mapping(setup.config), sort_keys=False))
    scenario_file.write_text(yaml.safe_dump(to_mapping(setup.scenario), sort_keys=False))
    run_dir = work_dir / "run"
    shutil.rmtree(run_dir, ignore_errors=True)
    spec = SimulatorSpec(
        scenario=str(scenario_file), inner_loop=setup.inner_loop, seed=setup.seed,
        config=str(config_file), params=tuple(sorted(setup.params.items())),
    )  # fmt: skip
    opts = FlyOptions(
        mission=mission_file, iterations=passes, run_dir=run_dir, config=config_file,
        simulator=spec, plot=False, handle_sigint=False,
    )  # fmt: skip
    said = console or Console(json_output=True)
    return asyncio.run(asyncio.wait_for(fly(opts, said), timeout_s))


def flown_passes(report: RunReport) -> list[PassReport]:
    """Each pass's last attempt, in pass order (a retried pass flies again as attempt 1)."""
    last: dict[int, PassReport] = {}
    for p in report.passes:
        last[p.iteration] = p
    return [last[j] for j in sorted(last)]


@dataclass(frozen=True)
class PassAgreement:
    iteration: int
    fast_outcome: str
    lockstep_outcome: str
    fast: Mapping[str, float] | None  # ITAE per axis, deg s^2
    lockstep: Mapping[str, float] | None

    @property
    def rel(self) -> dict[str, float]:
        """|fast - lockstep| / |lockstep| per axis (inf where one side has no ITAE)."""
        if self.fast is None or self.lockstep is None:
            return {a: math.inf for a in AXES}
        return {a: _rel(self.fast[a], self.lockstep[a]) for a in AXES}

    @property
    def agrees(self) -> bool:
        return all(r <= AGREE_REL for r in self.rel.values())


def _rel(fast: float, lock: float) -> float:
    if fast == lock:
        return 0.0
    return abs(fast - lock) / abs(lock) if lock else math.inf


def agreement(report: RunReport, run: FastRun) -> list[PassAgreement]:
    """Pass by pass, as far as either side flew (a pass one side lacks: outcome 'none')."""
    lock = {p.iteration: p for p in flown_passes(report)}
    fast = {p.iteration: p for p in run.passes}
    out = []
    for j in sorted(lock.keys() | fast.keys()):
        lp, fp = lock.get(j), fast.get(j)
        out.append(
            PassAgreement(
                j, "none" if fp is None else fp.outcome, "none" if lp is None else lp.outcome,
                None if fp is None or fp.metrics is None else dict(fp.metrics.itae),
                None if lp is None or lp.itae is None else dict(lp.itae),
            )
        )  # fmt: skip
    return out


def agreement_table(rows: list[PassAgreement]) -> str:
    """Per pass and axis: the fast path's ITAE, the lockstep fly's, their relative gap."""
    lines = [f"{'pass':>4} {'axis':<5} {'fast path':>12} {'lockstep':>12} {'gap':>8}  outcome"]
    for r in rows:
        rel = r.rel
        for a in AXES:
            f = "-" if r.fast is None else f"{r.fast[a]:.6g}"
            lo = "-" if r.lockstep is None else f"{r.lockstep[a]:.6g}"
            gap = "-" if math.isinf(rel[a]) else f"{rel[a] * 100:.2f} %"
            flag = "" if rel[a] <= AGREE_REL else f"  beyond {AGREE_REL * 100:g} %"
            lines.append(
                f"{r.iteration:>4} {a:<5} {f:>12} {lo:>12} {gap:>8}  "
                f"{r.fast_outcome}/{r.lockstep_outcome}{flag}"
            )
    return "\n".join(lines)


def agreement_json(rows: list[PassAgreement]) -> list[dict[str, Any]]:
    return [
        {
            "pass": r.iteration, "fast_outcome": r.fast_outcome,
            "lockstep_outcome": r.lockstep_outcome, "itae_fast": r.fast,
            "itae_lockstep": r.lockstep,
            "rel": {a: (None if math.isinf(v) else v) for a, v in r.rel.items()},
            "agrees": r.agrees,
        }
        for r in rows
    ]  # fmt: skip


@dataclass(frozen=True)
class SpotCheck:
    point: Point
    rows: list[PassAgreement]
    text: str  # what the command prints
    record: Path  # DIR/mavlink/ID.json

    @property
    def agrees(self) -> bool:
        return bool(self.rows) and all(r.agrees for r in self.rows)


def select_point(sweep: Sweep, which: str) -> tuple[int, Point]:
    """The point ``which`` names: its index in ``sweep.points()`` or its id (a prefix that
    only it has will do)."""
    points = sweep.points()
    if which.isdigit():
        i = int(which)
        if i < len(points):
            return i, points[i]
        raise ConfigError("--mavlink", "", f"no point {i}: the sweep has 0..{len(points) - 1}")
    hits = [(i, p) for i, p in enumerate(points) if p.id.startswith(which)]
    if len(hits) == 1:
        return hits[0]
    why = "no point has that id" if not hits else f"{len(hits)} points' ids start so"
    raise ConfigError("--mavlink", "", f"{which!r}: {why} (sweep FILE --points lists them)")


def spot_check(sweep: Sweep, which: str, out: Path) -> SpotCheck:
    """One point of ``sweep`` on the fast path and over the lockstep link, side by side;
    recorded in ``out/mavlink/ID.json`` (fly's run directory beside it, ``ID/run``)."""
    index, point = select_point(sweep, which)
    setup = point_setup(sweep, point)
    passes = sweep.spec.passes
    try:
        run = fly_fast(setup, passes)
        unflown = None
    except FastPathError as exc:
        run, unflown = FastRun(setup.inner_loop, None, []), str(exc)
    work = out / "mavlink" / point.id
    try:
        report = fly_lockstep(setup, sweep.mission_file, passes, work)
    except (PreflightError, LinkError, SimulatorError, TimeoutError) as exc:
        # no pass over the link: the check is recorded as failed, with why, not a traceback
        report = RunReport(work / "run", stopped=f"{type(exc).__name__}: {exc}", exit_code=1)
    rows = agreement(report, run)
    head = f"point {index} {point.id} {json.dumps(dict(point.settings))} seed {point.seed}"
    notes = [f"fast path: did not fly ({unflown})"] if unflown else []
    if report.exit_code != 0:
        notes.append(f"lockstep fly stopped (exit {report.exit_code}): {report.stopped}")
    agree = bool(rows) and all(r.agrees for r in rows)
    verdict = (
        f"every pass within {AGREE_REL * 100:g} % per axis"
        if agree
        else f"NOT within {AGREE_REL * 100:g} % per axis on every pass"
    )
    text = "\n".join([head, agreement_table(rows), *notes, verdict])
    doc = {
        "point": point.id, "index": index, "settings": [list(s) for s in point.settings],
        "seed": point.seed, "inner_loop": setup.inner_loop, "run_dir": str(work / "run"),
        "fast_unflown": unflown, "lockstep_stopped": report.stopped,
        "lockstep_exit": report.exit_code, "tolerance_rel": AGREE_REL, "agrees": agree,
        "passes": agreement_json(rows),
    }  # fmt: skip
    record = out / "mavlink" / f"{point.id}.json"
    atomic_write(record, json.dumps(doc, indent=1).encode(), overwrite=True)
    return SpotCheck(point, rows, text, record)
