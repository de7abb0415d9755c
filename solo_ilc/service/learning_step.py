"""Between passes: the pass's TPI, and u_ilc_{j+1} learned from the pass's own log file.

The update reads the MCAP log back and runs ``log.learner().next_feedforward(*log.pass_grid())``
(eqs. (9) and (60)), so what is stored is exactly what an offline replay of that file
computes, and a log that cannot say everything needed to recompute it fails here, at once,
rather than at replay time. The grid read back must equal the one the pass flew.

A waypoint run that learns its path (``fly.learn_path``) also learns the next pass's path
correction from the same log (``PathLearning``: its /ilc/path channel against the planned
path in its reference attachment); both go into one feedforward file.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from solo_ilc.configio import ConfigError
from solo_ilc.control.ilsmc import tracking_errors
from solo_ilc.control.inner_model import InnerLoopModel, SecondOrderLoopModel
from solo_ilc.control.metrics import TrackingMetrics, itae, tracking_metrics
from solo_ilc.control.path_learning import (
    AttitudeLag,
    DragFit,
    PathCorrection,
    PathLearningConfig,
    PathMargin,
    identify_drag,
    next_path_correction,
    path_margin,
)
from solo_ilc.control.path_metrics import grid_of
from solo_ilc.log import Feedforward, controller_digest, read_iteration_log
from solo_ilc.log.iteration_reader import IterationLog
from solo_ilc.mission import MissionReference
from solo_ilc.mission.mission_reference import planned_velocity
from solo_ilc.service.pass_loop import PassData

FloatArray = NDArray[np.float64]


class LearningError(RuntimeError):
    """The log of a pass does not reproduce the pass: nothing is learned from it."""


class PathRefusedError(RuntimeError):
    """The path cannot be learned safely from this run (the numbers say why)."""


def attitude_lag(model: InnerLoopModel, c: tuple[float, float, float]) -> AttitudeLag:
    """The attitude loop as the path sees it: ArduCopter's identified loop (the slower of
    roll and pitch), or, over the paper's modelled loop, the sliding surface's own first
    order e' = -c e, critically damped at c, which is what ILSMC leaves of it."""
    if isinstance(model, SecondOrderLoopModel):
        axis = 0 if model.wn[0] <= model.wn[1] else 1
        return AttitudeLag(model.wn[axis], model.zeta[axis])
    return AttitudeLag(min(c[0], c[1]), 1.0)


@dataclass
class PathLearning:
    """The run's path learner: the config, the attitude loop's lag, and the drag, which is
    identified from the first pass learned from and kept for the run (the learning operator
    must not change pass to pass, as the attitude model does not)."""

    cfg: PathLearningConfig
    lag: AttitudeLag
    gravity: float
    drag: DragFit | None = None
    margin: PathMargin | None = None

    def meta(self) -> dict[str, Any]:
        assert self.drag is not None and self.margin is not None
        return {
            "drag": dataclasses.asdict(self.drag),
            "margin": self.margin.value,
            "lag": dataclasses.asdict(self.lag),
        }

    def restore(self, meta: Mapping[str, Any], dt: float) -> None:
        """The drag a resumed run identified before (from its latest feedforward's meta)."""
        d = meta.get("path", {}).get("drag")
        if isinstance(d, dict):
            self.drag = DragFit(
                float(d["drag"]), (float(d["bias"][0]), float(d["bias"][1])),
                float(d["r2"]), int(d["samples"]), float(d["peak_speed"]),
            )  # fmt: skip
            self.margin = path_margin(self.cfg, self.lag, self.drag.drag, dt)

    def next(self, log: IterationLog) -> PathCorrection:
        """The correction for the pass after ``log``'s; PathRefusedError when it cannot be
        learned safely (too slow to show drag, a margin over 1)."""
        planned = log.planned_path()
        track = log.path_track
        if planned is None or track is None:
            raise LearningError(f"{log.path}: no planned path or /ilc/path channel to learn from")
        ref = log.reference()[0]
        n, dt = ref.n, ref.dt
        _, vel, valid = grid_of(track.k, track.position, track.velocity, n)
        flown = log.feedforward
        corr = (
            PathCorrection.zeros(n)
            if flown.path_accel is None or flown.path_climb is None
            else PathCorrection(np.array(flown.path_accel), np.array(flown.path_climb))
        )
        if self.drag is None:
            x1, _, att_valid = log.pass_grid()
            fit = identify_drag(x1, vel, valid & att_valid, dt, self.gravity)
            if fit.peak_speed < self.cfg.min_speed:
                raise PathRefusedError(
                    f"the path cannot be learned: the pass flew at most {fit.peak_speed:.2f} "
                    f"m/s (< path.min_speed {self.cfg.min_speed:g}), too slow to identify "
                    "drag; set fly.learn_path: false to learn the attitude only"
                )
            if fit.drag < 0.0:
                raise PathRefusedError(
                    f"the path cannot be learned: {fit.summary()} is not a drag "
                    "(negative); set fly.learn_path: false to learn the attitude only"
                )
            margin = path_margin(self.cfg, self.lag, fit.drag, dt)
            if not margin.ok:
                raise PathRefusedError(f"refusing to learn the path: {margin.message}")
            self.drag, self.margin = fit, margin
        return next_path_correction(
            corr, planned_velocity(planned[0], dt), vel, valid, self.drag.drag, self.cfg, dt
        )


def pass_metrics(mission: MissionReference, data: PassData) -> TrackingMetrics:
    """ITAE (deg s^2), RMS and max error (deg) per axis over the samples flown."""
    e1, _ = tracking_errors(data.x1, data.x2, mission.reference)
    return tracking_metrics(e1, np.nan_to_num(data.u_hat), mission.dt, data.valid)


def pass_errors_deg(mission: MissionReference, data: PassData) -> FloatArray:
    e1, _ = tracking_errors(data.x1, data.x2, mission.reference)
    return np.degrees(e1)


def first_pass_itae(run_dir: Path, mission: MissionReference) -> tuple[int, float] | None:
    """(iteration, total ITAE) of the run's first completed pass, read from its log: the
    unlearned baseline a resumed session compares with. None if no log says so."""
    for path in sorted(run_dir.glob("iter-*.mcap")):
        try:
            log = read_iteration_log(path, decode_mavlink=False)
            outcome = log.outcome
            if outcome is None or outcome["outcome"] != "completed":
                continue
            x1, x2, valid = log.pass_grid()
        except ConfigError:
            continue
        e1, _ = tracking_errors(x1, x2, mission.reference)
        return log.iteration, float(np.sum(itae(e1, mission.dt, valid)))
    return None


def learn_from_log(
    log_path: Path, data: PassData, meta: dict[str, object], path: PathLearning | None = None
) -> Feedforward:
    """u_ilc_{j+1} from pass j's log (``meta`` goes into the feedforward file), and with
    ``path`` the next pass's path correction too."""
    log = read_iteration_log(log_path, decode_mavlink=False)
    x1, x2, valid = log.pass_grid()
    if not (
        np.array_equal(valid, data.valid)
        and np.array_equal(x1[valid], data.x1[valid])
        and np.array_equal(x2[valid], data.x2[valid])
    ):
        raise LearningError(f"{log_path}: the samples read back differ from the samples flown")
    learner = log.learner()
    u_next, S = learner.next_feedforward(x1, x2, valid)
    mission_meta = log.meta("solo_ilc.mission")
    corr = None if path is None else path.next(log)
    if path is not None:
        meta = {**meta, "path": path.meta()}
    return Feedforward(
        iteration=log.iteration + 1,
        dt=learner.reference.dt,
        u_ilc=u_next,
        # the run's reference, before any path correction (a log from before paths: the same)
        reference_sha256=str(
            mission_meta.get("run_reference_sha256", mission_meta["reference_sha256"])
        ),
        controller_sha256=controller_digest(learner),
        source_log=log_path.name,
        S=S,
        meta=meta,
        path_accel=None if corr is None else corr.accel,
        path_climb=None if corr is None else corr.climb,
    )
