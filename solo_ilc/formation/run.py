"""``solo-ilc fly --formation FILE``: every member of a formation flies the mission from its
own slot, each its own run (link, preflight, identification, learner, pass logs and
feedforward store in ``RUN/vehicle-NAME``), all in one asyncio service, passes together.

    formation file -> plans' separation (refused before anything starts) -> per member:
    simulator (unless connect; booted under its slot) -> the run of ``service.runner`` with
    the formation as its ``FleetMember`` -> per pass: every member settled, fly, the
    formation's error -> RUN/formation.json (atomically, after every pass)
"""

from __future__ import annotations

import asyncio
import dataclasses
import datetime
import json
import math
import signal
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from solo_ilc.config import load_config
from solo_ilc.configio import ConfigError, load_yaml_file
from solo_ilc.formation.coordinator import Coordinator, FormationPass, planned_positions
from solo_ilc.formation.geometry import check_separation, moved
from solo_ilc.formation.spec import Formation, Member, merged_scenario
from solo_ilc.log.atomic import atomic_write
from solo_ilc.mission import load_mission
from solo_ilc.mission.limits import MissionLimits
from solo_ilc.service.run_report import Console, RunReport
from solo_ilc.service.runner import FlyOptions, Run, RunHooks, prepare

FORMAT = "solo-ilc formation v1"
# where a simulated formation is when neither the file nor the mission says (the bundled
# simulator's default home)
SIM_HOME = (-35.363261, 149.165230)


class MemberConsole(Console):
    """A member's words, each line led by its name."""

    def __init__(self, name: str, parent: Console) -> None:
        super().__init__(stream=parent.stream)
        self.name = name

    def say(self, text: str) -> None:
        super().say(f"[{self.name}] {text}")

    def warn(self, text: str) -> None:
        super().warn(f"[{self.name}] {text}")


@dataclass
class FormationReport:
    run_dir: Path
    members: dict[str, RunReport] = field(default_factory=dict)
    passes: list[FormationPass] = field(default_factory=list)
    closest_planned_m: float = math.nan
    min_separation_m: float = math.nan
    stopped: str = ""
    exit_code: int = 0
    refused: dict[str, str] = field(default_factory=dict)  # member: why it never flew
    earlier: list[dict[str, Any]] = field(default_factory=list)  # a resumed run's, as saved

    def pass_json(self, p: FormationPass) -> dict[str, Any]:
        vehicles: dict[str, Any] = {}
        for name, end in p.ends.items():
            mine = self.members[name].passes
            r = mine[p.index] if p.index < len(mine) else None
            vehicles[name] = {
                "iteration": None if r is None else r.iteration,
                "outcome": end.outcome,
                "kind": end.kind,
                "reason": end.reason,
                "itae": None if r is None else r.itae,
                "path": None if r is None else r.path,
            }
        first = p.first_abort()
        return {
            "seq": p.seq,
            "outcome": p.outcome,
            "reason": None if first is None else f"{first[0]}: {first[1].reason}",
            "formation": None if p.errors is None else p.errors.as_mapping(),
            "closest_m": None if not math.isfinite(p.closest_m) else p.closest_m,
            "vehicles": vehicles,
        }

    def as_json(self) -> dict[str, Any]:
        done = [p for p in self.passes if p.outcome == "completed" and p.errors is not None]
        summary: dict[str, Any] = {
            "min_separation_m": self.min_separation_m,
            "closest_planned_m": self.closest_planned_m,
            "first": None if not done else done[0].errors.as_mapping(),  # type: ignore[union-attr]
            "last": None if not done else done[-1].errors.as_mapping(),  # type: ignore[union-attr]
        }
        return {
            "run": str(self.run_dir),
            "passes": self.earlier + [self.pass_json(p) for p in self.passes],
            "formation": summary,
            "vehicles": {n: r.as_json() for n, r in self.members.items()},
            "refused": self.refused,
            "stopped": self.stopped,
            "exit_code": self.exit_code,
        }


@dataclass(frozen=True)
class FormationOptions:
    formation: Formation
    fly: FlyOptions  # what every member shares (its mission, config, connect are replaced)
    warm_start: dict[str, Path] = field(default_factory=dict)


def default_run_dir(formation: Formation) -> Path:
    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    return Path("runs") / f"formation-{formation.file.stem}-{stamp}"


class FormationRun:
    def __init__(self, options: FormationOptions, console: Console) -> None:
        self.o = options
        self.f = options.formation
        self.console = console
        self.rdir = options.fly.run_dir or default_run_dir(self.f)
        self.mission_file = self.f.mission or options.fly.mission
        self.report = FormationReport(self.rdir, min_separation_m=self.f.min_separation_m)
        self.runs: dict[str, Run] = {}
        self.refused_code = 0  # a member that never got to fly: 3 refused, 1 no link

    # -- before anything starts --------------------------------------------------------

    def check(self) -> tuple[float, float]:
        """The formation's reference point; refuses (ConfigError) plans that come too close,
        and a real fleet with nowhere to meet."""
        dt = load_config(self.o.fly.config).controller.dt
        mission = load_mission(self.mission_file, dt, MissionLimits.unchecked(89.0))
        reference: tuple[float, float] | None = None
        if self.f.spec.origin is not None:
            reference = (self.f.spec.origin.lat, self.f.spec.origin.lon)
        elif mission.home is not None:
            reference = (mission.home.lat, mission.home.lon)
        elif any(m.connect is not None for m in self.f.members):
            raise ConfigError(
                self.f.file, "origin", "required: the mission has no home to meet at and "
                "the vehicles' frames must be placed in one (lat, lon of the reference point)",
            )  # fmt: skip
        plans = {}
        for m in self.f.members:
            o = m.offset
            slot = mission.anchored(math.radians(self.f.spec.heading)).shifted(
                o.north, o.east, o.up, o.heading_rad
            )
            plans[m.name] = planned_positions(slot)
        try:
            closest = check_separation(plans, self.f.min_separation_m, mission.dt)
        except ValueError as exc:
            raise ConfigError(self.f.file, "vehicles", f"refused before flight: {exc}") from exc
        self.report.closest_planned_m = closest
        return reference or SIM_HOME

    # -- the formation ------------------------------------------------------------------

    async def main(self) -> FormationReport:
        reference = self.check()
        self.rdir.mkdir(parents=True, exist_ok=True)
        self._load_passes()
        coord = Coordinator(
            self.f.members, reference, math.radians(self.f.spec.heading),
            self.f.min_separation_m, self._on_pass, seq0=len(self.report.earlier),
        )  # fmt: skip
        self.coord = coord
        for m in self.f.members:
            self.runs[m.name] = self._member_run(m, coord, reference)
        loop = asyncio.get_running_loop()
        loop.add_signal_handler(signal.SIGINT, self._on_sigint)
        try:
            await asyncio.gather(*(self._fly(name, run) for name, run in self.runs.items()))
        finally:
            loop.remove_signal_handler(signal.SIGINT)
        self._conclude()
        return self.report

    def _member_run(self, m: Member, coord: Coordinator, reference: tuple[float, float]) -> Run:
        base = self.o.fly
        mdir = self.rdir / f"vehicle-{m.name}"
        mdir.mkdir(parents=True, exist_ok=True)
        config = self.f.configs[m.name] or base.config
        sim = base.simulator
        if m.connect is None:
            scenario = self._scenario_file(m, mdir, reference)
            sim = dataclasses.replace(
                sim, scenario=str(scenario), sysid=m.sysid,
                inner_loop=m.simulator.inner_loop or sim.inner_loop, config=str(config),
                events=str(mdir / "simulator-events.jsonl"),
            )  # fmt: skip
        options = dataclasses.replace(
            base, mission=self.mission_file, run_dir=mdir, config=config, connect=m.connect,
            simulator=sim, target_sysid=m.sysid, handle_sigint=False, progress=False,
            live=None, warm_start=self.o.warm_start.get(m.name, base.warm_start),
        )  # fmt: skip
        hooks = RunHooks(member=coord.slot(m.name))
        return prepare(options, MemberConsole(m.name, self.console), hooks)

    def _scenario_file(self, m: Member, mdir: Path, reference: tuple[float, float]) -> Path:
        """The member's simulated world: the scenario, its overrides, booted under its slot."""
        from sitl.scenario import scenario_path  # noqa: PLC0415 (the simulator's files)

        name = m.simulator.scenario or self.o.fly.simulator.scenario
        src = scenario_path(name)
        base = load_yaml_file(src) or {}
        merged = merged_scenario(base, m.simulator.overrides)
        o = m.offset
        home = dict(merged.get("home") or {})
        home["lat"], home["lon"] = moved(reference, o.north, o.east)
        home["heading"] = self.f.spec.heading + o.heading
        merged["home"] = home
        merged["description"] = f"{src.name} for formation member {m.name}"
        path = mdir / "scenario.yaml"
        atomic_write(path, yaml.safe_dump(merged, sort_keys=True).encode(), overwrite=True)
        return path

    async def _fly(self, name: str, run: Run) -> None:
        from solo_ilc.link.errors import LinkError  # noqa: PLC0415
        from solo_ilc.service.preflight import PreflightError  # noqa: PLC0415
        from solo_ilc.service.simulator import SimulatorError  # noqa: PLC0415

        self.report.members[name] = run.report
        try:
            r = await run.main()
            reason, code = r.stopped, r.exit_code
        except PreflightError as exc:
            reason, code = f"refused: {exc}", 3
        except (LinkError, SimulatorError) as exc:
            reason, code = str(exc), 1
        if code and run.report.exit_code == 0:
            self.refused_code = self.refused_code or code
            self.report.refused[name] = reason
        self.coord.member_done(name, reason, code)

    def _on_sigint(self) -> None:
        for run in self.runs.values():
            run.on_sigint()

    # -- what the formation flew ------------------------------------------------------

    def _on_pass(self, p: FormationPass) -> None:
        self.report.passes.append(p)
        e = p.errors
        first = next((x.errors for x in self.report.passes if x.errors is not None), None)
        text = f"formation pass {p.seq}: {p.outcome}"
        if e is not None:
            worst = max(e.pairs.items(), key=lambda kv: kv[1].max_m)[0]
            ratio = ""
            if first is not None and e.rms_m > 0:
                ratio = f", first/this {first.rms_m / e.rms_m:.3g}"
            text += f", error RMS {e.rms_m:.3f} m, max {e.max_m:.3f} m (worst {worst}){ratio}"
        if math.isfinite(p.closest_m):
            text += f", closest {p.closest_m:.2f} m"
        abort = p.first_abort()
        if abort is not None:
            text += f"; ended by {abort[0]}: {abort[1].kind}: {abort[1].reason}"
        self.console.say(text)
        self._save()

    def _save(self) -> None:
        doc = {"format": FORMAT, **self.report.as_json()}
        data = (json.dumps(doc, indent=1, allow_nan=False, default=str) + "\n").encode()
        atomic_write(self.rdir / "formation.json", data, overwrite=True)

    def _load_passes(self) -> None:
        """A resumed formation keeps the record of the passes it flew before."""
        path = self.rdir / "formation.json"
        if not path.exists():
            return
        try:
            doc = json.loads(path.read_bytes())
            if doc.get("format") != FORMAT or not isinstance(doc.get("passes"), list):
                raise ValueError(f"not a {FORMAT!r} record")
        except (ValueError, AttributeError) as exc:
            raise ConfigError(path, "", f"unreadable formation record: {exc}") from exc
        self.report.earlier = list(doc["passes"])

    def _conclude(self) -> None:
        r = self.report
        codes = [m.exit_code for m in r.members.values()]
        r.exit_code = self.refused_code or next((c for c in codes if c != 0), 0)
        over = self.coord.over
        if r.exit_code != 0 and over is not None:
            r.stopped = over[0]
        else:
            r.stopped = next((m.stopped for m in r.members.values() if m.stopped), "")
        self._save()
