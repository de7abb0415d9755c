"""The path learning between passes, from a pass log: its /ilc/path channel against the
planned path in its reference attachment, and the correction it flew (its feedforward).

``fly`` keeps one ``PathLearning`` for a run (the drag it identifies from the first pass
learned from stays for the run, as the attitude model does); ``replay`` rebuilds it from a
log's own config and learning records (``path_learning_of``), so both compute the same
correction from the same file, bit for bit.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from solo_ilc.configio import ConfigError, from_mapping
from solo_ilc.control.path_learning import (
    AttitudeLag,
    DragFit,
    PathCorrection,
    PathLearningConfig,
    PathMargin,
    PathRefusedError,
    attitude_lag,
    identify_drag,
    next_path_correction,
    path_margin,
)
from solo_ilc.control.path_metrics import grid_of
from solo_ilc.log import names
from solo_ilc.log.iteration_reader import IncompleteLogError, IterationLog
from solo_ilc.mission.mission_reference import planned_velocity


@dataclass
class PathLearning:
    """A run's path learner: the config, the attitude loop's lag, and the drag (None until
    identified)."""

    cfg: PathLearningConfig
    lag: AttitudeLag
    gravity: float
    drag: DragFit | None = None
    margin: PathMargin | None = None

    def meta(self) -> dict[str, Any]:
        """What the learned feedforward's meta records (``restore`` reads it back)."""
        assert self.drag is not None and self.margin is not None
        return {
            "drag": dataclasses.asdict(self.drag),
            "margin": self.margin.value,
            "lag": dataclasses.asdict(self.lag),
        }

    def restore(self, meta: Mapping[str, Any], dt: float) -> None:
        """The drag identified before (from a feedforward's meta), if it says one."""
        fit = drag_of(meta)
        if fit is not None:
            self.drag = fit
            self.margin = path_margin(self.cfg, self.lag, fit.drag, dt)

    def next(self, log: IterationLog) -> PathCorrection:
        """The correction for the pass after ``log``'s. The first time, the drag is
        identified from this log and the margin checked; PathRefusedError when the path
        cannot be learned safely (too slow to show drag, a margin of 1 or more)."""
        planned = log.planned_path()
        track = log.path_track
        if planned is None or track is None:
            raise IncompleteLogError(
                log.path, names.TOPIC_PATH, "no planned path or path channel to learn from"
            )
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
            self._identify(identify_drag(x1, vel, valid & att_valid, dt, self.gravity), dt)
        assert self.drag is not None
        return next_path_correction(
            corr, planned_velocity(planned[0], dt), vel, valid, self.drag.drag, self.cfg, dt
        )

    def _identify(self, fit: DragFit, dt: float) -> None:
        off = "; set fly.learn_path: false to learn the attitude only"
        if fit.peak_speed < self.cfg.min_speed:
            raise PathRefusedError(
                f"the path cannot be learned: the pass flew at most {fit.peak_speed:.2f} m/s "
                f"(< path.min_speed {self.cfg.min_speed:g}), too slow to identify drag{off}"
            )
        if fit.drag < 0.0:
            raise PathRefusedError(
                f"the path cannot be learned: {fit.summary()} is not a drag{off}"
            )
        margin = path_margin(self.cfg, self.lag, fit.drag, dt)
        if not margin.ok:
            raise PathRefusedError(f"refusing to learn the path: {margin.message}")
        self.drag, self.margin = fit, margin


def drag_of(meta: Mapping[str, Any]) -> DragFit | None:
    """The drag a feedforward's meta records (``PathLearning.meta``), None if none."""
    path = meta.get("path")
    d = path.get("drag") if isinstance(path, Mapping) else None
    if not isinstance(d, Mapping):
        return None
    return DragFit(
        float(d["drag"]), (float(d["bias"][0]), float(d["bias"][1])),
        float(d["r2"]), int(d["samples"]), float(d["peak_speed"]),
    )  # fmt: skip


def lag_of(meta: Mapping[str, Any]) -> AttitudeLag | None:
    """The attitude lag a feedforward's meta records with the drag, None if none."""
    path = meta.get("path")
    lag = path.get("lag") if isinstance(path, Mapping) else None
    if not isinstance(lag, Mapping):
        return None
    return AttitudeLag(float(lag["wn"]), float(lag["zeta"]), float(lag["delay_s"]))


def path_learning_of(log: IterationLog) -> PathLearning | None:
    """The path learner of the run ``log`` belongs to, from its config and learning records
    and the drag its feedforward says was identified; None when the run did not learn its
    path (an attitude profile, ``fly.learn_path`` off, a log from before paths)."""
    config = log.meta(names.META_CONFIG)
    fly = config.get("fly")
    if log.planned_path() is None or not isinstance(fly, Mapping):
        return None
    if not fly.get("learn_path", False) or "path" not in config:
        return None
    where = f"{log.path} [{names.META_CONFIG}]"
    cfg = from_mapping(PathLearningConfig, config["path"], file=where, path="path")
    try:
        gravity = float(config["vehicle"]["gravity"])
    except (KeyError, TypeError, ValueError) as exc:
        raise ConfigError(where, "vehicle.gravity", f"missing or not a number ({exc})") from exc
    learner = log.learner()
    path = PathLearning(cfg, attitude_lag(learner.model, learner.gains.c), gravity)
    path.restore(log.feedforward.meta, learner.reference.dt)
    return path
