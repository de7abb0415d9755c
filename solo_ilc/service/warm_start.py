"""``fly --warm-start DIR``: the first pass of a new run flies what another vehicle's run
(``DIR``, e.g. ``RUN/vehicle-A``) learned, mapped onto this vehicle (``control.warm_start``),
instead of nothing. Refused (exit 3, before anything flies) when ``DIR`` has nothing to give
(no run, nothing learned yet, another mission) or when this vehicle could not learn from
there safely: the path margin over this vehicle's attitude loop with the source's drag.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from solo_ilc.control.inner_model import InnerLoopModel
from solo_ilc.control.iteration import IlsmcLearner
from solo_ilc.control.path_learning import AttitudeLag, path_margin
from solo_ilc.control.warm_start import WarmStartError, attitude_response, map_term
from solo_ilc.log import Feedforward, latest_feedforward
from solo_ilc.log.learning_record import model_from_mapping
from solo_ilc.log.path_record import PathLearning, drag_of, lag_of
from solo_ilc.mission import MissionReference
from solo_ilc.service import run_dir


def _source(src: Path) -> tuple[InnerLoopModel, Feedforward]:
    manifest = run_dir.load_manifest(src)
    if manifest is None:
        raise WarmStartError(f"--warm-start {src}: not a run directory (no {run_dir.MANIFEST})")
    found = latest_feedforward(src)
    if found is None or found[1].iteration == 0:
        raise WarmStartError(f"--warm-start {src}: the run has learned nothing yet")
    return model_from_mapping(manifest.model, src / run_dir.MANIFEST), found[1]


def _source_path(src: Path, ff: Feedforward) -> tuple[AttitudeLag, float] | None:
    """The source's path loop (its attitude lag and identified drag), None if it learned no
    path."""
    if ff.path_accel is None or not isinstance(ff.meta.get("path"), Mapping):
        return None
    try:
        lag, fit = lag_of(ff.meta), drag_of(ff.meta)
    except (KeyError, TypeError, ValueError) as exc:
        raise WarmStartError(f"--warm-start {src}: its path record is incomplete ({exc})") from exc
    if lag is None or fit is None:
        raise WarmStartError(f"--warm-start {src}: its path record is incomplete (no drag or lag)")
    return lag, fit.drag


def seed(
    src: Path,
    learner: IlsmcLearner,
    model: InnerLoopModel,
    mission: MissionReference,
    path: PathLearning | None,
    meta: Mapping[str, Any],
    controller_sha256: str,
) -> tuple[Feedforward, str]:
    """The first pass's feedforward for this vehicle from the run in ``src``, and what was
    done, in a sentence; WarmStartError when it cannot be."""
    src_model, ff = _source(src)
    n, dt = mission.n, mission.dt
    if ff.u_ilc.shape[0] != n or not np.isclose(ff.dt, dt):
        raise WarmStartError(
            f"--warm-start {src}: learned on {ff.u_ilc.shape[0]} samples of {ff.dt:g} s, "
            f"this mission has {n} of {dt:g} s (another mission)"
        )
    q = learner.axis_qfilter_hz or (learner.qfilter_hz,) * 3
    u = map_term(
        ff.u_ilc, dt, [attitude_response(src_model, i) for i in range(3)],
        [attitude_response(model, i) for i in range(3)], list(q),
    )  # fmt: skip
    u[:, ~np.array(learner.learn_axes)] = 0.0
    u = np.clip(u, -learner.u_ilc_limit, learner.u_ilc_limit)
    said = [f"attitude term of pass {ff.iteration} mapped through both loop models"]
    record: dict[str, Any] = {"source": str(src), "iteration": ff.iteration}
    accel = climb = None
    source_path = _source_path(src, ff)
    if path is not None and source_path is not None:
        lag, drag = source_path
        margin = path_margin(path.cfg, path.lag, drag, dt)
        if not margin.ok:
            raise WarmStartError(
                f"refusing the warm start from {src}: over this vehicle's attitude loop and "
                f"the source's drag {drag:.3f} 1/s, {margin.message}"
            )
        assert ff.path_accel is not None and ff.path_climb is not None
        hz = path.cfg.qfilter_hz
        accel = map_term(ff.path_accel, dt, [lag.response] * 2, [path.lag.response] * 2, [hz, hz])
        lim = path.cfg.accel_limit
        scale = np.maximum(1.0, np.hypot(accel[:, 0], accel[:, 1]) / lim)
        accel = accel / scale[:, None]
        climb = np.clip(ff.path_climb, -path.cfg.climb_limit, path.cfg.climb_limit)
        said.append(
            f"path correction mapped through both attitude lags (the source's drag "
            f"{drag:.3f} 1/s for both; climb copied), path margin {margin.value:.2f}"
        )
        record["path_margin"] = margin.value
    summary = f"warm start from {src}: " + "; ".join(said)
    record["summary"] = summary
    seeded = Feedforward(
        0, dt, u, mission.digest, controller_sha256=controller_sha256,
        meta={**meta, "warm_start": record}, path_accel=accel, path_climb=climb,
    )  # fmt: skip
    return seeded, summary
