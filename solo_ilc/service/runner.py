"""A run of ``solo-ilc fly``: passes of one mission, one ILC iteration each (paper section
4.3, steps 2-6), with the reset between them, learning after each, and resuming later.

    config + mission (syntax) -> run directory (resume? same setup?) -> simulator (unless
    --connect) -> connect -> preflight -> mission limits -> inner loop -> airborne ->
    heading anchor -> [ArduCopter: excitation, fit, margin] -> learner -> manifest ->
    pass j: reset, settle, fly, hold, log, TPI, learn u_ilc_{j+1} -> ... -> hand over

An aborted pass is logged and marked, and not learned from unless ``fly.learn_aborted``;
the next attempt at pass j flies the same feedforward (``iter-j-retryN.mcap``). A pass
ended by someone else (mode change, disarm), by a fault of our own (a refused target) or by
the operator (Ctrl-C) ends the run; a link loss ends the pass and, once the link is back,
the run continues after the safe mode has been commanded.
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import datetime
import math
import signal
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from solo_ilc.config import DEFAULT_CONFIG, SoloConfig, load_config
from solo_ilc.configio import ConfigError, to_mapping
from solo_ilc.control.identification import IdentificationError
from solo_ilc.control.ilsmc import ReferenceLaw
from solo_ilc.control.inner_model import InnerLoopModel
from solo_ilc.control.iteration import IlsmcLearner
from solo_ilc.control.path_learning import PathRefusedError, attitude_lag
from solo_ilc.control.warm_start import WarmStartError
from solo_ilc.link.copter_modes import GUIDED, mode_number
from solo_ilc.link.errors import SigningKeyError
from solo_ilc.link.signing import load_key_file
from solo_ilc.link.telemetry import AttitudeSample
from solo_ilc.link.vehicle import Vehicle
from solo_ilc.log import (
    Feedforward,
    FeedforwardError,
    IterationLogWriter,
    PassHeader,
    controller_digest,
    feedforward_path,
    latest_feedforward,
    log_path,
    save_feedforward,
)
from solo_ilc.log.learning_record import model_from_mapping
from solo_ilc.log.path_record import PathLearning
from solo_ilc.mission import (
    MissionLimits,
    MissionReference,
    ReferenceLimitError,
    load_mission,
    validate_reference,
)
from solo_ilc.service import identification, run_dir, warm_start
from solo_ilc.service.aftermath import Aftermath, RunStoppedError, hold_here
from solo_ilc.service.attitude_watch import AttitudeWatch
from solo_ilc.service.fleet import FleetMember
from solo_ilc.service.inner_loop import (
    LoopChoice,
    choose_inner_loop,
    controller_for,
    learn_axes,
    make_learner,
    still_axes,
)
from solo_ilc.service.learning_step import (
    first_pass_itae,
    learn_from_log,
    pass_errors_deg,
    pass_metrics,
)
from solo_ilc.service.live import LiveAddress, LiveServer
from solo_ilc.service.pass_loop import EndKind, PassData, PassEnd, PassFlight, PassLaw
from solo_ilc.service.plots import learning_plot
from solo_ilc.service.preflight import PreflightError, VehicleFacts, preflight
from solo_ilc.service.progress import ProgressBar, TableRow, header, row
from solo_ilc.service.readiness import ReadyWait
from solo_ilc.service.recorder import Recorder
from solo_ilc.service.reset import Reset, ResetAbortedError, StartPoint
from solo_ilc.service.run_report import Console, PassReport, RunReport
from solo_ilc.service.settings import FlyConfig
from solo_ilc.service.simulator import EmbeddedSimulator, SimulatorSpec
from solo_ilc.service.thrust import ClimbRateThrust, CollectiveThrust, Thrust

# The mission is parsed before connecting (a typo costs no flight) with only the lean
# limit nobody can exceed; the vehicle's own limits are checked once they are read.
_SYNTAX_ONLY = MissionLimits.unchecked(89.0)
AXES = ("roll", "pitch", "yaw")
# Ends after which the run continues (after the safe mode, once the link is back).
_RECOVERABLE: frozenset[EndKind] = frozenset({"link_lost", "rate", "formation"})


@dataclass(frozen=True)
class FlyOptions:
    mission: Path
    iterations: int = 10
    run_dir: Path | None = None
    config: Path = DEFAULT_CONFIG
    connect: str | None = None  # None: start the bundled simulator
    simulator: SimulatorSpec = field(default_factory=SimulatorSpec)
    signing_key_file: str | None = None
    sysid: int | None = None  # ours
    compid: int | None = None
    target_sysid: int | None = None
    learn_aborted: bool | None = None  # None: fly.learn_aborted
    frozen: bool = False  # fly the latest feedforward as it is, learn nothing
    baseline_pass: bool = False  # first fly the reference straight as the target (baseline)
    lam: float | None = None  # None: controller.lambda
    heartbeat_timeout_s: float = 30.0
    # The vehicle is a lockstep simulator (default: when the bundled one is started so):
    # it waits for our answers, so a silent link is judged on the wall clock rather than
    # extrapolated at the speed the simulator runs while we answer.
    lockstep_clock: bool | None = None
    progress: bool = False
    plot: bool = True
    handle_sigint: bool = True
    live: LiveAddress | None = None  # serve the run to Foxglove (``service.live``)
    warm_start: Path | None = None  # a run directory whose learned term seeds pass 0


@dataclass
class RunHooks:
    """For tests and benchmarks: see and steer a run without mocking any part of it."""

    on_connected: Callable[[Vehicle, EmbeddedSimulator | None], None] | None = None
    on_sample: Callable[[int, int, AttitudeSample], None] | None = None  # (j, k, sample)
    wrap_law: Callable[[int, PassLaw], PassLaw] | None = None
    on_pass: Callable[[PassReport], None] | None = None
    on_live: Callable[[LiveServer], None] | None = None  # the server is up, before connecting
    member: FleetMember | None = None  # the run is one vehicle of a formation


def learning_diverges(fly_cfg: FlyConfig, total: float, base: float) -> bool:
    """A pass's total ITAE beyond ``fly.divergence_ratio`` times the unlearned pass's, and
    above ``fly.divergence_floor`` (below it a ratio of tiny numbers means nothing)."""
    return total > fly_cfg.divergence_ratio * base and total > fly_cfg.divergence_floor


def default_run_dir(mission: MissionReference) -> Path:
    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    return Path("runs") / f"{mission.name}-{stamp}"


def apply_options(cfg: SoloConfig, o: FlyOptions) -> SoloConfig:
    link = cfg.link
    changes: dict[str, Any] = {}
    lockstep = o.lockstep_clock
    if lockstep is None:
        lockstep = o.connect is None and o.simulator.lockstep
    if lockstep:
        clock = link.clock
        changes["clock"] = dataclasses.replace(
            clock, max_ratio=min(clock.max_ratio, 1.0), min_ratio=min(clock.min_ratio, 0.5)
        )
    if o.signing_key_file is not None:
        changes["signing_key_file"] = o.signing_key_file
    if o.sysid is not None:
        changes["sysid"] = o.sysid
    if o.compid is not None:
        changes["compid"] = o.compid
    if o.target_sysid is not None:
        changes["target_sysid"] = o.target_sysid
    fly = cfg.fly
    if o.learn_aborted is not None:
        fly = dataclasses.replace(fly, learn_aborted=o.learn_aborted)
    controller = cfg.controller
    if o.lam is not None:
        controller = dataclasses.replace(controller, lam=o.lam)
    return dataclasses.replace(
        cfg, link=dataclasses.replace(link, **changes), fly=fly, controller=controller
    )


async def fly(options: FlyOptions, console: Console, hooks: RunHooks | None = None) -> RunReport:
    """Fly a run; ConfigError for bad input, PreflightError when the vehicle is refused."""
    return await prepare(options, console, hooks).main()


def prepare(options: FlyOptions, console: Console, hooks: RunHooks | None = None) -> Run:
    """A run ready to fly: config, mission syntax, signing key and run directory checked
    (ConfigError, before anything starts or connects)."""
    if options.baseline_pass and hooks is not None and hooks.member is not None:
        # a formation flies its passes together, numbered by its coordinator: one member's
        # baseline pass would be taken for the formation's first pass
        raise ConfigError(
            "--baseline-pass", "", "not for a formation: fly the member alone for its baseline"
        )
    cfg = apply_options(load_config(options.config), options)
    mission0 = load_mission(options.mission, cfg.controller.dt, _SYNTAX_ONLY)
    key_file = cfg.link.signing_key_file
    if key_file is not None:  # before the run directory or the simulator exist
        try:
            load_key_file(key_file)
        except SigningKeyError as exc:
            if options.signing_key_file:
                raise ConfigError("--signing-key", "", str(exc)) from exc
            raise ConfigError(options.config, "link.signing_key_file", str(exc)) from exc
    rdir = options.run_dir or default_run_dir(mission0)
    stored = _open_run_dir(rdir, mission0, cfg)
    return Run(options, cfg, console, hooks or RunHooks(), rdir, mission0, stored)


def _identify_help(
    exc: IdentificationError, own: identification.VehicleLoop, still: tuple[bool, ...]
) -> str:
    """What would let an axis the run needs identify (or be modelled)."""
    axis = str(exc).split(":", 1)[0]
    if axis not in AXES:
        return "fly the excitation in calmer air, over a better link"
    key = "excitation_yaw_deg" if axis == "yaw" else "excitation_lean_deg"
    more = f"raise arducopter.{key} or excitation_s, fly it in calmer air or over a better link"
    if still[AXES.index(axis)]:
        return (
            f"the mission holds {axis}, but the vehicle's parameters give no model of it to "
            f"fall back on ({own.why_not or 'the cascade they describe cannot be fitted'}): "
            f"{more}"
        )
    return f"the mission moves {axis}, so it must be identified: {more}"


def _open_run_dir(
    rdir: Path, mission: MissionReference, cfg: SoloConfig
) -> run_dir.RunManifest | None:
    rdir.mkdir(parents=True, exist_ok=True)
    stored = run_dir.load_manifest(rdir)
    if stored is None:
        leftovers = sorted(p.name for p in rdir.glob("*.mcap")) + sorted(
            p.name for p in rdir.glob("feedforward-*.npz")
        )
        if leftovers:
            raise run_dir.RunDirError(
                rdir, "", f"has pass files ({', '.join(leftovers[:3])}, ...) but no run.json"
            )
        return None
    diffs = run_dir.check_mission(
        stored, mission.name, mission.source, mission.source_sha256, cfg.controller.dt
    )
    now = run_dir.learning_config(to_mapping(cfg))
    if "path" not in stored.learning_config:
        del now["path"]  # a run from before path learning: its path learns from here on
    diffs += run_dir.mapping_differences("config", stored.learning_config, now)
    run_dir.refuse(rdir, diffs)
    # a damaged store is refused before the simulator starts and writes beside it; whether
    # it fits the reference is checked once the vehicle's heading anchors the reference
    latest_feedforward(rdir)
    return stored


class Run:
    def __init__(
        self,
        options: FlyOptions,
        cfg: SoloConfig,
        console: Console,
        hooks: RunHooks,
        rdir: Path,
        mission: MissionReference,
        stored: run_dir.RunManifest | None,
    ) -> None:
        self.o = options
        self.cfg = cfg
        self.console = console
        self.hooks = hooks
        self.rdir = rdir
        self.mission = mission
        self.stored = stored
        self.report = RunReport(rdir)
        self.sim: EmbeddedSimulator | None = None
        self._v: Vehicle | None = None
        self._aftermath: Aftermath | None = None
        self.recorder: Recorder | None = None
        self.facts: VehicleFacts | None = None
        self._learner: IlsmcLearner | None = None
        self.choice: LoopChoice | None = None
        self.start: StartPoint | None = None
        self.yaw0 = 0.0
        self.phase: Any = None  # what Ctrl-C interrupts (a reset or a stream)
        self.interrupted = False
        self._task: asyncio.Task[Any] | None = None
        self.rows: list[TableRow] = []
        self.first_errors: tuple[int, np.ndarray[Any, Any]] | None = None
        self.last_errors: tuple[int, np.ndarray[Any, Any]] | None = None
        self.first_track: tuple[int, np.ndarray[Any, Any]] | None = None  # flown (N, 3)
        self.last_track: tuple[int, np.ndarray[Any, Any]] | None = None
        self.pass_mode = mode_number(cfg.fly.pass_mode)
        self.baseline: tuple[int, float] | None = None  # (pass, total ITAE) learning began at
        self.path: PathLearning | None = None  # a waypoint run that learns its path
        self.live: LiveServer | None = None

    @property
    def v(self) -> Vehicle:
        assert self._v is not None
        return self._v

    @property
    def learner(self) -> IlsmcLearner:
        assert self._learner is not None
        return self._learner

    # -- the whole run -----------------------------------------------------------------

    async def main(self) -> RunReport:
        loop = asyncio.get_running_loop()
        self._task = asyncio.current_task()
        if self.o.handle_sigint:
            loop.add_signal_handler(signal.SIGINT, self.on_sigint)
        try:
            async with contextlib.AsyncExitStack() as stack:
                if self.o.live is not None:
                    self._serve_live(self.o.live)
                    stack.callback(self._stop_live)
                connection = self.o.connect
                if connection is None:
                    spec = dataclasses.replace(
                        self.o.simulator,
                        config=self.o.simulator.config or str(self.o.config),
                        signing_key_file=self.o.signing_key_file,
                    )
                    self.sim = EmbeddedSimulator(spec, self.rdir / "simulator.log")
                    await stack.enter_async_context(self.sim)
                    connection = self.sim.connection
                    self.console.say(f"simulator: {' '.join(spec.argv()[3:])} on {connection}")
                self._v = await Vehicle.connect(
                    connection, self.cfg.link, heartbeat_timeout_s=self.o.heartbeat_timeout_s
                )
                stack.push_async_callback(self.v.close)
                self.recorder = Recorder(self.v)
                self._aftermath = Aftermath(self.v, self.cfg.safety, self.pass_mode, self._warn)
                if self.hooks.on_connected is not None:
                    self.hooks.on_connected(self.v, self.sim)
                try:
                    await self._fly_run()
                except RunStoppedError as exc:
                    self.report.stopped, self.report.exit_code = exc.reason, exc.exit_code
                except asyncio.CancelledError:
                    if not self.interrupted:
                        raise
                    self.report.stopped = "interrupted by the operator (Ctrl-C)"
                    self.report.exit_code = 130
                    await self._hand_over()
                self._against_baseline()
                self._plot()
        finally:
            if self.o.handle_sigint:
                loop.remove_signal_handler(signal.SIGINT)
        return self.report

    def _serve_live(self, address: LiveAddress) -> None:
        self.live = live = LiveServer(address)
        self.console.say(
            f"live: {live.url} (Foxglove: Open connection, Foxglove WebSocket; "
            "layout docs/foxglove-layout.json)"
        )
        if self.hooks.on_live is not None:
            self.hooks.on_live(live)

    def _stop_live(self) -> None:
        assert self.live is not None
        self.live.close()

    def on_sigint(self) -> None:
        if self.interrupted or self.phase is None:
            self.interrupted = True
            if self._task is not None:
                self._task.cancel()
            return
        self.interrupted = True
        self.console.warn("Ctrl-C: ending the pass safely (again to stop waiting)")
        self.phase.interrupt()

    async def _fly_run(self) -> None:
        v, cfg = self.v, self.cfg
        self.facts = facts = await preflight(v, cfg, self._warn)
        validate_reference(self.mission, facts.mission_limits)
        self.choice = choice = choose_inner_loop(facts.params, cfg)
        self.report.inner_loop = choice.kind
        self.console.say(f"inner loop: {choice.kind} ({choice.reason})")
        if self.stored is not None and self.stored.inner_loop != choice.kind:
            run_dir.refuse(
                self.rdir,
                [f"inner loop: the run learned over {self.stored.inner_loop}, this vehicle "
                 f"runs {choice.kind}"],
            )  # fmt: skip
        try:
            await self._airborne()
            if self.hooks.member is not None:
                self.yaw0, self.mission = await self.hooks.member.place(v, self.mission)
            else:
                att = v.latest_attitude
                stored = self.stored
                self.yaw0 = stored.yaw0 if stored is not None else (att.yaw if att else 0.0)
                self.mission = self.mission.anchored(self.yaw0)
            s = self.mission.start
            self.start = StartPoint(s.north, s.east, -s.altitude, s.yaw)
            model = await self._model(choice)
            self._learner = make_learner(
                choice.kind, model, cfg, self.mission, facts.target_limits.lean_limit
            )
            if cfg.fly.learn_path and self.mission.acceleration is not None:
                c = controller_for(choice.kind, cfg).c
                self.path = PathLearning(cfg.path, attitude_lag(model, c), cfg.vehicle.gravity)
            ff = self._open_store(model, controller_digest(self.learner))
            if self.path is not None:
                self.path.restore(ff.meta, self.mission.dt)
            self.console.say(header(self.mission.position is not None))
            if self.o.baseline_pass:
                await self._baseline_pass(ff)
            await self._passes(ff)
        finally:  # whatever ended the run, an armed vehicle is handed to its safe mode
            await self._hand_over()

    def _warn(self, text: str) -> None:
        self.report.warnings.append(text)
        self.console.warn(text)

    async def _airborne(self) -> None:
        v, fly_cfg = self.v, self.cfg.fly
        st = v.status
        alt = fly_cfg.takeoff_altitude or self.mission.start.altitude
        # a vehicle just booted is not ready for a while: wait as a pilot would
        ready = ReadyWait(v, self.cfg.preflight, self.console)
        if st is not None and st.armed and v.relative_altitude() > 0.5:
            self.console.say(f"airborne at {v.relative_altitude():.1f} m in {st.mode}")
            if st.custom_mode != GUIDED:
                await ready.set_mode("GUIDED")
            return
        await ready.set_mode("GUIDED")
        await ready.arm()
        self.console.say(f"taking off to {alt:g} m")
        # A lost ack is not resent once HEARTBEAT shows the vehicle off the ground
        # (link.commands.TakeoffOp): a refusal here is a real one, unless it clears.
        await ready.takeoff(alt)
        await v.wait_for(
            lambda: abs(v.relative_altitude() - alt) <= 0.3,
            fly_cfg.takeoff_timeout_s,
            f"climb to {alt:g} m",
        )

    # -- the model and the store --------------------------------------------------------

    async def _model(self, choice: LoopChoice) -> InnerLoopModel:
        if choice.model is not None:
            return choice.model
        if self.stored is not None:
            return model_from_mapping(self.stored.model, self.rdir / run_dir.MANIFEST)
        return await self._identify()

    async def _identify(self) -> InnerLoopModel:
        v, cfg = self.v, self.cfg
        dt = cfg.controller.dt
        assert self.start is not None
        await self._reset_to_start()
        start_att = (0.0, 0.0, self.start.yaw)
        assert self.facts is not None
        own = identification.vehicle_loop(self.facts.params, cfg)
        step = own.max_step(dt)
        targets = identification.excitation_targets(cfg, start_att, step)
        flight = identification.ExcitationFlight(v, targets, mode=self.pass_mode, dt=dt)
        caps = "/".join(f"{math.degrees(s) / dt:.3g}" for s in step)
        whose = own.params.names if own.params is not None else f"a Solo's ({own.why_not})"
        self.console.say(
            f"identifying the attitude loop: {targets.shape[0] * dt:g} s multisine, target "
            f"rate capped at {caps} deg/s roll/pitch/yaw from {whose}"
        )
        end = await self._stream(flight)
        await self._after(end, None)
        if end.outcome != "completed":
            raise RunStoppedError(f"identification aborted: {end.reason}")
        identification.save(self.rdir, flight, dt)
        # the mission's still axes need not identify: they fall back on the vehicle's own
        try:
            # off the event loop (seconds of fitting): other vehicles of a formation, and
            # this one's hold, are still answered meanwhile
            result = await asyncio.to_thread(
                identification.check_for_mission,
                identification.recorded(flight.data, dt), cfg, self.mission, own,
            )  # fmt: skip
        except IdentificationError as exc:
            help_ = _identify_help(exc, own, still_axes(self.mission.reference.x1d))
            raise PreflightError(
                f"the attitude loop could not be identified: {exc}; {help_}"
            ) from exc
        self.report.identification = result.summary()
        self._say_unidentified(result.fit.axes, learn_axes("arducopter", cfg, self.mission))
        m = result.fit.second_order
        self.console.say(
            "identified: wn " + ", ".join(f"{w:.2f}" for w in m.wn) + " rad/s, zeta "
            + ", ".join(f"{z:.2f}" for z in m.zeta) + f"; {result.margin.message}"
        )  # fmt: skip
        if not result.margin.ok:
            raise PreflightError(
                f"refusing to learn with these gains: {result.margin.message}; {result.advice}"
            )
        return m

    def _say_unidentified(self, fits: Any, axes: tuple[bool, ...]) -> None:
        """Which held axis was not identified, what models it, and whether it learns."""
        gently = self.cfg.arducopter.learn_axes == "filtered"
        for i, a in enumerate(fits):
            if not a.not_identified:
                continue
            how = "frozen (arducopter.learn_axes: moving)"
            if axes[i]:
                how = f"learning gently (still_lambda {self.cfg.arducopter.still_lambda:g})"
                how = how if gently else "learning like the others (arducopter.learn_axes: all)"
            self.console.say(
                f"{a.axis}: not identified ({a.not_identified}); the mission holds it: its "
                f"model is the vehicle's parameters' (wn {a.wn:.2f} rad/s, zeta "
                f"{a.zeta:.2f}), {how}"
            )

    def _open_store(self, model: InnerLoopModel, digest: str) -> Feedforward:
        assert self.choice is not None
        mission = self.mission
        manifest = run_dir.RunManifest(
            mission_name=mission.name,
            mission_file=str(mission.source),
            mission_sha256=mission.source_sha256,
            reference_sha256=mission.digest,
            yaw0=self.yaw0,
            dt=mission.dt,
            inner_loop=self.choice.kind,
            model={"kind": type(model).__name__, "params": to_mapping(model)},
            controller_sha256=digest,
            learning_config=run_dir.learning_config(to_mapping(self.cfg)),
        )
        if self.stored is None:
            run_dir.create_manifest(self.rdir, manifest)
        else:
            s = self.stored
            diffs = run_dir.mapping_differences("model", s.model, manifest.model)
            if s.reference_sha256 != manifest.reference_sha256:
                diffs.append("reference: the anchored reference differs (heading or start)")
            if s.controller_sha256 != digest and not diffs:
                diffs.append("controller: the learning setup's digest differs")
            run_dir.refuse(self.rdir, diffs)
        found = latest_feedforward(self.rdir, mission.reference, mission.digest, digest)
        if found is None:  # a new run (or one that stopped between manifest and store)
            ff = self._first_feedforward(model, digest)
            path = save_feedforward(self.rdir, ff)
        else:
            path, ff = found
        if self.stored is not None:
            self.console.say(f"resuming {self.rdir} at pass {ff.iteration} ({path.name})")
            self.baseline = first_pass_itae(self.rdir, mission)
        return ff

    def _first_feedforward(self, model: InnerLoopModel, digest: str) -> Feedforward:
        """Nothing learned (u_ilc_0 = 0), or, with ``--warm-start``, another run's term."""
        meta = {"yaw0": self.yaw0}
        if self.o.warm_start is None:
            m = self.mission
            return Feedforward.zeros(m.reference, m.digest, controller_sha256=digest, meta=meta)
        try:
            ff, summary = warm_start.seed(
                self.o.warm_start, self.learner, model, self.mission, self.path, meta, digest
            )
        except (WarmStartError, FeedforwardError, ConfigError) as exc:
            raise PreflightError(str(exc)) from exc
        self.console.say(summary)
        return ff

    # -- passes ------------------------------------------------------------------------

    async def _passes(self, ff: Feedforward) -> None:
        fly_cfg = self.cfg.fly
        attempt = 0
        for _ in range(self.o.iterations):
            j = ff.iteration
            report, end, data, stop = await self._fly_pass(j, attempt, ff)
            if self.live is not None:
                report.live_dropped = self.live.take_dropped()
                self.live.pass_metrics(report.as_json(), round(self._now() * 1e9))
            self.report.passes.append(report)
            self._show(report)
            if self.hooks.on_pass is not None:
                self.hooks.on_pass(report)
            if stop is not None:
                raise stop
            if self.hooks.member is not None:
                await self.hooks.member.all_ended(len(self.report.passes) - 1)
            flown = end.outcome == "completed" or (fly_cfg.learn_aborted and data.samples > 0)
            learn = flown and not self.o.frozen
            if end.outcome == "completed":
                verdict = self._verdict(report)
                if verdict is not None:
                    raise verdict
            if learn:
                # Off the event loop: the link keeps answering (holding position) meanwhile,
                # so its vehicle clock, heartbeat watch and rate checks see no stall.
                first_fit = self.path is not None and self.path.drag is None
                try:
                    # the flown file's meta goes on (the heading anchor, where a warm start
                    # came from), as replay carries it from the log
                    ff = await asyncio.to_thread(
                        learn_from_log, Path(report.log), data, dict(ff.meta), self.path
                    )
                except PathRefusedError as exc:
                    raise RunStoppedError(str(exc), 3) from exc
                if first_fit and self.path is not None and self.path.drag is not None:
                    assert self.path.margin is not None
                    self.console.say(
                        f"path: {self.path.drag.summary()}; {self.path.margin.message}"
                    )
                path = save_feedforward(self.rdir, ff)
                report.learned = str(path)
                report.learning_gain = ff.meta.get("learning_gain")
                attempt = 0
            else:
                attempt += 1
            if end.outcome != "completed" and end.kind not in _RECOVERABLE:
                code = 130 if end.kind == "interrupted" else 1
                raise RunStoppedError(f"pass {j} aborted: {end.reason}", code)
        last = self.report.passes[-1] if self.report.passes else None
        if last is not None and last.outcome != "completed":
            # a link loss or a rate change lets the run go on, but a run that ends on one
            # has not flown what was asked: exit 1, as for any other aborted pass
            raise RunStoppedError(
                f"{self.o.iterations} pass(es) flown, the last aborted ({last.kind}): "
                f"{last.reason}",
                1,
            )
        self.report.stopped = f"{self.o.iterations} pass(es) flown"

    async def _baseline_pass(self, ff: Feedforward) -> None:
        """The reference flown straight as ArduCopter's target before the passes: what the
        vehicle does alone, the row every learned pass is compared with. Its safety is a
        pass's; it ends the run as an aborted pass would, and a link loss (the run goes on
        to the passes once the link is back) leaves the run without a baseline."""
        report, end, _, stop = await self._fly_pass(ff.iteration, 0, ff, baseline=True)
        self.report.baseline = report
        self._show(report)
        if stop is not None:
            raise stop
        if end.outcome != "completed" and end.kind not in _RECOVERABLE:
            code = 130 if end.kind == "interrupted" else 1
            raise RunStoppedError(f"the baseline pass aborted: {end.reason}", code)

    def _against_baseline(self) -> None:
        """The learned last pass's total ITAE against the baseline's, once the run is over."""
        base = self.report.baseline
        done = [p for p in self.report.passes if p.outcome == "completed" and p.itae]
        if base is None or base.itae is None or base.outcome != "completed" or not done:
            return
        last = done[-1]
        assert last.itae is not None
        b, t = sum(base.itae.values()), sum(last.itae.values())
        ratio = b / t if t > 0 else math.inf
        self.report.against_baseline = {"pass": last.iteration, "ratio": ratio}
        self.console.say(
            f"against the baseline (ArduCopter alone): pass {last.iteration}'s ITAE {t:.4g} "
            f"deg s^2, the baseline's {b:.4g}: {ratio:.3g}x lower"
        )

    def _verdict(self, r: PassReport) -> RunStoppedError | None:
        """After a completed pass: stop learning when the TPI is met (Remark 2), or when
        learning makes things worse (the total ITAE beyond ``fly.divergence_ratio`` times
        the run's first completed pass's, unlearned): no more is learned either way."""
        assert r.itae is not None
        fly_cfg = self.cfg.fly
        if fly_cfg.stop_itae is not None and all(
            r.itae[a] <= t for a, t in zip(AXES, fly_cfg.stop_itae, strict=True)
        ):
            return RunStoppedError(
                f"TPI met after pass {r.iteration} (ITAE <= {list(fly_cfg.stop_itae)}): "
                "learning stopped (Remark 2)",
                0,
            )
        total = sum(r.itae.values())
        if self.baseline is None:
            self.baseline = (r.iteration, total)
        first, base = self.baseline
        if first != r.iteration and learning_diverges(fly_cfg, total, base):
            lost = r.missing / max(1, r.samples + r.missing)
            return RunStoppedError(
                f"learning diverges: pass {r.iteration}'s ITAE {total:.4g} deg s^2 is "
                f"{total / base:.2f} times pass {first}'s {base:.4g} (limit "
                f"{fly_cfg.divergence_ratio:g}); stopped without learning from it. Lower "
                f"lambda or add a Q-filter ({100 * lost:.0f} % of this pass's samples were "
                "missing: a lossy, late link adds lag the model does not have)"
            )
        return None

    async def _fly_pass(
        self, j: int, attempt: int, ff: Feedforward, *, baseline: bool = False
    ) -> tuple[PassReport, PassEnd, PassData, RunStoppedError | None]:
        """Reset, fly, make safe, log; the report, how it ended, what flew, and why the run
        cannot go on (None: it can). ``baseline``: fly the reference itself as the target
        (``ReferenceLaw``) instead of the learner's law, into ``baseline.mcap``."""
        v, cfg, learner = self.v, self.cfg, self.learner
        assert self.recorder is not None and self.facts is not None
        mission = self._pass_mission(ff)
        learner.reference = mission.reference
        learner.u_ilc = np.array(ff.u_ilc)
        learner.iteration = j
        path = log_path(self.rdir, j, baseline=baseline)
        vehicle_map = {
            **self.facts.as_mapping(),
            "inner_loop": self.report.inner_loop,
            "identification": self.report.identification,
            "yaw0": self.yaw0,
        }
        header_ = PassHeader(
            run=self.rdir.name,
            iteration=j,
            mission=mission,
            learner=learner,
            feedforward=ff,
            config=to_mapping(cfg),
            vehicle=vehicle_map,
            baseline=baseline,
        )
        writer = IterationLogWriter(
            path,
            header_,
            max(0.0, v.link_time()),
            flush_interval=cfg.fly.flush_interval_s,
            tap=self.live,
        )
        flight: PassFlight | None = None
        reset_s: float | None = None
        try:
            self.recorder.open(writer)
            if self.hooks.member is not None:
                await self.hooks.member.before_reset(len(self.report.passes))
            writer.event("reset", f"to the start of pass {j}", self._now())
            try:
                rep = await self._reset_to_start()
            except ResetAbortedError as exc:
                end = PassEnd("aborted", exc.kind, exc.reason, v.link_time(), None)
                writer.event("abort", exc.reason, self._now(), end=exc.kind)
            else:
                reset_s = rep.took_s
                writer.event(
                    "settled", f"settled after {rep.took_s:.2f} s", self._now(),
                    distance_m=rep.distance_m, lean_deg=rep.lean_deg,
                    yaw_error_deg=rep.yaw_error_deg,
                )  # fmt: skip
                end, flight = await self._fly_reference(j, attempt, mission, writer, baseline)
            if self.hooks.member is not None:
                self.hooks.member.ended(len(self.report.passes), end, flight)
            decision = await self._after(end, writer)
            writer.finish(end.outcome, end.reason)
        finally:
            self.recorder.close()
            writer.close()
        data = flight.data if flight is not None else None
        report = self._pass_report(mission, j, attempt, end, path, ff, data, reset_s)
        if flight is not None:
            errors = flight.watch.errors(None if end.outcome == "completed" else end.k)
            report.path = None if errors is None else errors.as_mapping()
        if data is not None and end.outcome == "completed" and not baseline:
            errs = pass_errors_deg(mission, data)
            if self.first_errors is None:
                self.first_errors = (j, errs)
            self.last_errors = (j, errs)
            if flight is not None and report.path is not None:
                pos, _, ok = flight.watch.grid()
                pos[~ok] = np.nan
                self.first_track = self.first_track or (j, pos)
                self.last_track = (j, pos)
        if decision is None and self.recorder.error is not None:
            what = "the baseline pass" if baseline else f"pass {j}"
            decision = RunStoppedError(f"{what}: the log is incomplete ({self.recorder.error})")
        return report, end, data or PassData.empty(self.mission.n), decision

    async def _fly_reference(
        self,
        j: int,
        attempt: int,
        mission: MissionReference,
        writer: IterationLogWriter,
        baseline: bool = False,
    ) -> tuple[PassEnd, PassFlight | None]:
        """From the start point, settled: the pass itself (in a formation, once every
        member is settled at its own, and not at all when another could not).
        ``baseline``: the reference itself as the target (``ReferenceLaw``), not the
        learner's law."""
        v, cfg = self.v, self.cfg
        member = self.hooks.member
        if member is not None:
            abort = await member.before_pass(len(self.report.passes))
            if abort is not None:
                writer.event("abort", abort, self._now(), end="formation")
                return PassEnd("aborted", "formation", abort, v.link_time(), None), None
        if self.pass_mode != GUIDED:
            await v.set_mode(self.pass_mode)
        law: PassLaw
        if baseline:
            learner = self.learner
            law = ReferenceLaw(mission.reference, learner.gains.c, learner.lean_limit)
        else:
            law = self.learner.law()
            if self.hooks.wrap_law is not None:
                law = self.hooks.wrap_law(j, law)
        label = "base" if baseline else f"pass {j:>3}"
        bar = ProgressBar(sys.stderr, label, enabled=self.console.progress)
        hook = self.hooks.on_sample
        flight = PassFlight(
            v, law, mission, j, self._thrust(mission), writer, mode=self.pass_mode,
            progress=bar.update,
            hook=None if hook is None else (lambda k, s: hook(j, k, s)),
            max_path_error_m=cfg.safety.max_path_error_m,
            min_altitude_m=cfg.safety.min_altitude_m,
            attitude_watch=AttitudeWatch(
                cfg.safety.max_attitude_error_deg, cfg.safety.max_attitude_error_s, mission.dt
            ),
            predict=self.report.inner_loop == "arducopter" and cfg.arducopter.predict_delay,
        )  # fmt: skip
        what = "the baseline pass" if baseline else f"pass {j}"
        writer.event("pass_start", f"{what} (attempt {attempt})", self._now())
        if member is not None:
            member.flying(flight)
        try:
            return await self._stream(flight), flight
        finally:
            bar.close()

    def _pass_mission(self, ff: Feedforward) -> MissionReference:
        """The mission pass ``ff.iteration`` flies: the run's, with the path correction
        learned so far; a correction that would take the reference past the vehicle's
        limits ends the run (exit 3) before anything flies."""
        if self.path is None or ff.path_accel is None or ff.path_climb is None:
            return self.mission
        m = self.mission.with_path(ff.path_accel, ff.path_climb)
        assert self.facts is not None
        try:
            validate_reference(m, self.facts.mission_limits)
        except ReferenceLimitError as exc:
            raise RunStoppedError(
                f"pass {ff.iteration}: the learned path correction takes the reference past "
                f"the vehicle's limits: {exc}; lower path.accel_limit or path.lambda",
                3,
            ) from exc
        return m

    def _thrust(self, m: MissionReference) -> Thrust:
        assert self.facts is not None
        if self.facts.target_limits.thrust_is_collective:

            def altitude() -> tuple[float, float]:
                local = self.v.latest_local
                return self.v.relative_altitude(), math.nan if local is None else -local.vz

            params = self.facts.params
            return CollectiveThrust(m.climb_rate, m.start.altitude, m.dt, params, altitude)
        return ClimbRateThrust(m.climb_rate, self.facts.params)

    def _now(self) -> float:
        return max(0.0, self.v.link_time())

    async def _stream(self, flight: Any) -> PassEnd:
        """Install ``flight`` on the link, wait for its end, then hold where it ended."""
        v = self.v
        v.drain_attitude()
        v.add_listener(flight.on_event)
        v.add_frame_tap(flight.on_frame)
        v.set_attitude_callback(flight.on_sample)
        self.phase = flight
        try:
            end: PassEnd = await flight.fly(self.cfg.safety.link_loss_s)
        finally:
            self.phase = None
            v.set_attitude_callback(None)
            v.remove_frame_tap(flight.on_frame)
            v.remove_listener(flight.on_event)
        hold_here(self.v)
        return end

    async def _reset_to_start(self) -> Any:
        v = self.v
        assert self.start is not None
        st = v.status
        if st is not None and st.custom_mode != GUIDED:
            await v.set_mode("GUIDED")
        reset = Reset(v, self.start, self.cfg.fly)
        v.add_listener(reset.on_event)
        v.set_attitude_callback(reset.on_sample)
        self.phase = reset
        try:
            return await reset.run()  # settled: it holds the start point
        except BaseException:
            hold_here(self.v)
            raise
        finally:
            self.phase = None
            v.remove_listener(reset.on_event)

    async def _after(
        self, end: PassEnd, writer: IterationLogWriter | None
    ) -> RunStoppedError | None:
        def note(text: str) -> None:
            self.console.say(text)
            if writer is not None:
                writer.event("info", text, self._now())

        assert self._aftermath is not None
        return await self._aftermath.after(end, note)

    async def _hand_over(self) -> None:
        if self._aftermath is not None:
            await self._aftermath.hand_over(self.console.say)

    # -- reporting -----------------------------------------------------------------------

    def _pass_report(
        self,
        mission: MissionReference,
        j: int,
        attempt: int,
        end: PassEnd,
        path: Path,
        ff: Feedforward,
        data: Any,
        reset_s: float | None,
    ) -> PassReport:
        m = None if data is None or data.samples == 0 else pass_metrics(mission, data)
        samples = 0 if data is None else data.samples
        if end.outcome == "completed":  # a lost tail is missing too
            span = self.mission.n
        else:
            span = 0 if data is None or end.k is None or end.k < 0 else end.k + 1
        return PassReport(
            iteration=j,
            attempt=attempt,
            outcome=end.outcome,
            kind=end.kind,
            reason=end.reason,
            itae=None if m is None else m.itae,
            rms=None if m is None else m.rms,
            max_abs=None if m is None else m.max_abs,
            samples=samples,
            missing=max(0, span - samples),
            log=str(path),
            feedforward=str(feedforward_path(self.rdir, ff.iteration)),
            reset_s=reset_s,
            latency_ms=None if data is None else data.timing_ms(self.mission.dt),
        )

    def _show(self, r: PassReport) -> None:
        nan3 = dict.fromkeys(("roll", "pitch", "yaw"), math.nan)
        base = self.report.baseline is r
        tr = TableRow(
            r.iteration, r.outcome, r.itae or nan3, r.rms or nan3, r.max_abs or nan3, r.path,
            label="base" if base else None,
        )  # fmt: skip
        if not base:  # the plot and the first/this ratio are the learning passes'
            self.rows.append(tr)
        first = next((x for x in self.rows if x.outcome == "completed"), None)
        self.console.say(row(tr, first, self.mission.position is not None))
        if r.outcome != "completed":
            self.console.say(f"      {r.kind}: {r.reason}")
        if r.live_dropped is not None:
            self.console.say(f"      live: {r.live_dropped} message(s) dropped by the queue")

    def _plot(self) -> None:
        if not self.o.plot or not any(r.outcome == "completed" for r in self.rows):
            return
        path = learning_plot(
            self.rows,
            self.first_errors,
            self.last_errors,
            self.mission.dt,
            self.rdir / "learning.png",
            f"{self.mission.name}: ITAE per pass ({self.report.inner_loop} inner loop)",
            None
            if self.mission.position is None
            else (self.mission.position, self.first_track, self.last_track),
        )
        self.report.plot = path
        self.console.say(f"plot: {path}")
