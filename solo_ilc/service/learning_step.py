"""Between passes: the pass's TPI, and u_ilc_{j+1} learned from the pass's own log file.

The update reads the MCAP log back and runs ``log.learner().next_feedforward(*log.pass_grid())``
(eqs. (9) and (60)), so what is stored is exactly what an offline replay of that file
computes, and a log that cannot say everything needed to recompute it fails here, at once,
rather than at replay time. The grid read back must equal the one the pass flew.

A waypoint run that learns its path (``fly.learn_path``) also learns the next pass's path
correction from the same log (``log.path_record.PathLearning``: its /ilc/path channel
against the planned path in its reference attachment); both go into one feedforward file.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from solo_ilc.configio import ConfigError
from solo_ilc.control.ilsmc import tracking_errors
from solo_ilc.control.metrics import TrackingMetrics, itae, tracking_metrics
from solo_ilc.log import Feedforward, controller_digest, read_iteration_log
from solo_ilc.log.learning_record import learning_gain_record
from solo_ilc.log.path_record import PathLearning
from solo_ilc.mission import MissionReference
from solo_ilc.service.pass_loop import PassData

FloatArray = NDArray[np.float64]


class LearningError(RuntimeError):
    """The log of a pass does not reproduce the pass: nothing is learned from it."""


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
    u_next, S = learner.next_feedforward(x1, x2, valid, log.learning_delay())
    meta = {**meta, "learning_gain": learning_gain_record(learner, S)}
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
