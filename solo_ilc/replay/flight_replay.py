"""Replaying a flight the vehicle's own controller flew (.bin, .tlog) into a feedforward.

The pass is the chosen window put on the grid t_k = start + k dt (dt: the configuration's
control period, or the mission's). The reference is the logged desired attitude (or, with
``--mission``, the mission's reference from the window's start); the learning needs
x1, x2 and x_d per sample (``series`` says how they are resampled; rates come from RATE or
ATTITUDE where logged, else the forward difference of the resampled angles, as eq. (50)
defines them). The learner is ILSMC with the model and gains ``loop_model`` chooses (as
``fly`` would for the loop the log shows), holding u_ilc_j (zero, or ``--feedforward``).

A sample counts where the actual attitude, the rate and the desired attitude at k and
k + 1 (the reference's rate at k is their difference) are all valid. The grid runs two
samples past the pass, because the reference at the last sample needs x_d(k + 2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from solo_ilc.config import SoloConfig
from solo_ilc.control.ilsmc import tracking_errors
from solo_ilc.control.iteration import IlsmcLearner
from solo_ilc.control.reference import Reference
from solo_ilc.log import Feedforward, IterationLog, controller_digest, names
from solo_ilc.log.feedforward import check_fits
from solo_ilc.log.learning_record import learner_from_mapping
from solo_ilc.mission import MissionReference, StartState
from solo_ilc.mission.mission_reference import reference_digest
from solo_ilc.replay.errors import ReplayError
from solo_ilc.replay.flight import FlightLog
from solo_ilc.replay.loop_model import (
    LoopChoice,
    ModelChoice,
    PassArrays,
    check_gain,
    choose_model,
)
from solo_ilc.replay.result import ReplayResult
from solo_ilc.replay.series import (
    Series,
    clean,
    fill_for_reference,
    forward_difference,
    gaps,
    resample,
)
from solo_ilc.replay.trace import PassTrace
from solo_ilc.replay.window import Window, choose_window

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
GAP_FACTOR = 2.5  # default max gap: this many median sample intervals of the stream


@dataclass(frozen=True)
class FlightOptions:
    window: str | None = None
    mode: str | None = None
    max_gap: float | None = None  # s; None: GAP_FACTOR x the stream's median interval
    partial: bool = False
    model: ModelChoice = "auto"
    segment: int | None = None  # None: the one segment the window or mode falls in


@dataclass(frozen=True)
class Start:
    """The mission's reference where the flight has none of its own."""

    mission: MissionReference
    yaw_anchor: float | None  # rad, for a relative-yaw mission


def _max_gap(s: Series, fixed: float | None, dt: float) -> float:
    if fixed is not None:
        return fixed
    step = np.diff(s.t)
    median = float(np.median(step)) if step.size else dt
    return max(GAP_FACTOR * median, dt)


def _on_grid(
    s: Series, grid: FloatArray, start: float, end: float, max_gap: float, file: Path
) -> tuple[FloatArray, BoolArray, dict[str, Any]]:
    cleaned, report = clean(s, file)
    values, ok = resample(cleaned, grid, max_gap)
    found = gaps(cleaned, start, end, max_gap)
    return (
        values,
        ok,
        {
            "stream": s.name,
            **report.as_dict(),
            "max_gap": max_gap,
            "median_interval": float(np.median(np.diff(cleaned.t))) if len(cleaned) > 1 else None,
            "gaps": [g.as_dict() for g in found],
        },
    )


def _bandwidth(*streams: dict[str, Any]) -> dict[str, Any]:
    """What the resampled pass can hold: the Nyquist frequency of the sparsest logged stream
    (linear interpolation adds nothing the samples did not have)."""
    worst = max(
        (r for r in streams if r.get("median_interval")),
        key=lambda r: r["median_interval"],
        default=None,
    )
    if worst is None:
        return {"hz": None, "why": "no stream with two samples"}
    hz = 0.5 / worst["median_interval"]
    return {"hz": hz, "why": f"half the {1 / worst['median_interval']:.2f} Hz of {worst['stream']}"}


def _reference(
    log: FlightLog, xd: FloatArray, xd_ok: BoolArray, dt: float, start: Start | None
) -> tuple[Reference, str, float | None]:
    if start is None:
        if not np.any(xd_ok):
            raise ReplayError(log.path, "desired", "no desired attitude inside the window")
        ref = Reference(dt=dt, x1d=fill_for_reference(xd, xd_ok))
        state = StartState(0.0, 0.0, 0.0, float(ref.x1d[0, 2]), False)
        digest = reference_digest(ref, np.zeros(ref.n), state)
        return ref, digest, None
    m = start.mission
    anchor = start.yaw_anchor
    if m.start.yaw_relative:
        if anchor is None:
            k0 = int(np.argmax(xd_ok))
            anchor = math.remainder(float(xd[k0, 2]), 2 * math.pi)
        m = m.anchored(anchor)
    return m.reference, m.digest, anchor


def _pass_length(window: Window, dt: float, start: Start | None, file: Path) -> tuple[int, int]:
    """(pass samples n, grid samples n + 2): the mission's length, or the window's."""
    if start is not None:
        n = start.mission.n
        if window.start + (n + 1) * dt > window.end + 1e-9:
            raise ReplayError(
                file,
                "window",
                f"the mission needs {n} samples ({(n + 1) * dt:.2f} s with the reference's "
                f"two more) from {window.start:.3f} s, the window ends at {window.end:.3f} s",
            )
        return n, n + 2
    grid_n = math.floor((window.end - window.start) / dt + 1e-9) + 1
    if grid_n - 2 < 3:
        raise ReplayError(file, "window", f"{window.end - window.start:.3f} s is too short")
    return grid_n - 2, grid_n


def _learner(choice: LoopChoice, ref: Reference, angle_max: float | None) -> IlsmcLearner:
    """ILSMC with the chosen model and gains, as fly would learn over this loop."""
    c = choice.controller
    return IlsmcLearner(
        gains=choice.gains,
        model=choice.model,
        reference=ref,
        u_ilc_limit=c.u_ilc_limit,
        lead=c.learning_lead,
        learn_axes=choice.learn_axes,
        qfilter_hz=c.qfilter_hz,
        lean_limit=math.inf if angle_max is None else math.radians(angle_max / 100.0),
        rates=choice.rates,
        axis_lam=choice.axis.axis_lam,
        axis_qfilter_hz=choice.axis.axis_qfilter_hz,
        qfilter_edges=choice.qfilter_edges,
        noise_gain=choice.noise_gain,
    )


def _stream_warnings(
    log: FlightLog, bandwidth: dict[str, Any], qfilter_hz: float | None
) -> list[str]:
    """What the logged streams cannot carry: frequencies above their Nyquist, and the
    whole-degree yaw of nav_bearing."""
    out = []
    hz = bandwidth["hz"]
    if hz is not None and qfilter_hz is not None and hz < qfilter_hz:
        out.append(
            f"the logged streams carry nothing above {hz:.2f} Hz ({bandwidth['why']}), below "
            f"the Q-filter's {qfilter_hz:g} Hz: the learned term between them comes from "
            "interpolation, not from the flight"
        )
    if log.desired.name.startswith("NAV_CONTROLLER_OUTPUT"):
        out.append(
            "desired yaw from NAV_CONTROLLER_OUTPUT.nav_bearing, which ArduCopter sends in "
            "whole degrees: the yaw reference steps by up to 1 deg"
        )
    return out


def _learning(learner: IlsmcLearner, j: int) -> dict[str, Any]:
    g = learner.gains
    return {
        "c": list(g.c),
        "mu": g.mu,
        "lambda": g.lam,
        "u_ilc_limit": learner.u_ilc_limit,
        "lead": learner.lead,
        "qfilter_hz": learner.qfilter_hz,
        "axis_lambda": learner.axis_lam,
        "axis_qfilter_hz": learner.axis_qfilter_hz,
        "qfilter_edges": learner.qfilter_edges,
        "noise_gain": learner.noise_gain,
        "rates": learner.rates,
        "from_iteration": j,
    }


def _on_attitude_clock(log: FlightLog) -> FlightLog:
    """The log's streams timed as MAVLink's ATTITUDE stamps them: by the millisecond each
    record's loop started in (time_boot_ms; ArduPilot's ATTITUDE carries the AHRS angles
    of the loop that started in the millisecond of its stamp, the record ANG logs at that
    loop's start). On fly's grid, whole milliseconds from its first ATTITUDE, each grid
    time is then the very record fly's sample carried, not an interpolation between two."""

    def ms(s: Series) -> Series:
        return replace(s, t=np.floor(s.t * 1000.0 + 1e-6) / 1000.0)

    rates = None if log.rates is None else ms(log.rates)
    return replace(log, attitude=ms(log.attitude), desired=ms(log.desired), rates=rates)


def _recorded_learner(
    learning: tuple[Path, IterationLog], ref: Reference, digest: str, start: Start | None
) -> tuple[IlsmcLearner, dict[str, Any]]:
    """The learner a fly pass log recorded (its model, gains and filters, as fly learned
    after that pass), over this replay's reference, which must be the one it flew."""
    path, rec = learning
    if start is None:
        raise ReplayError(
            path, "--learning-from", "needs --mission: the pass log's setup learns against "
            "the reference it flew, the mission's, not the log's desired attitude",
        )  # fmt: skip
    flown = str(rec.meta(names.META_MISSION).get("reference_sha256", ""))
    if flown != digest:
        raise ReplayError(
            path,
            "--learning-from",
            f"flew another reference (sha256 {flown[:12]}) than {start.mission.name} from "
            f"this window (sha256 {digest[:12]}): another mission, or another yaw anchor",
        )
    learner = learner_from_mapping(rec.meta(names.META_LEARNING), ref, rec.feedforward.u_ilc, path)
    model = {
        "source": "pass log",
        "reason": f"the learning setup fly recorded in {path.name} (--learning-from)",
        "kind": type(learner.model).__name__,
        "gain": list(learner.model.gain()),
        "learn_axes": list(learner.learn_axes),
        "rates": learner.rates,
    }
    return learner, model


def _resume(
    learner: IlsmcLearner,
    feedforward: tuple[Path, Feedforward],
    ref: Reference,
    digest: str,
    warnings: list[str],
) -> int:
    """Hold the feedforward flown (u_ilc_j) in the learner; returns j."""
    ff_path, ff_in = feedforward
    check_fits(ff_in, ff_path, ref, digest)
    if ff_in.controller_sha256 and ff_in.controller_sha256 != controller_digest(learner):
        warnings.append(
            f"{ff_path}: learned with another learning setup (controller_sha256 differs)"
        )
    learner.u_ilc = np.array(ff_in.u_ilc)
    learner.S_previous = ff_in.S  # the S_{j-1} it was learned from, for noise_gain
    learner.iteration = ff_in.iteration
    return int(ff_in.iteration)


Grid = tuple[FloatArray, BoolArray]


def _resampling(
    dt: float,
    grid_n: int,
    valid: BoolArray,
    reports: tuple[dict[str, Any], dict[str, Any], dict[str, Any]],
    bandwidth: dict[str, Any],
) -> dict[str, Any]:
    return {
        "dt": dt,
        "grid_samples": grid_n,
        "pass_samples": int(valid.shape[0]),
        "valid": int(np.count_nonzero(valid)),
        "rule": "linear between the samples on either side of each grid time, angles "
        "unwrapped first; no interpolation across a gap longer than max_gap",
        "attitude": reports[0],
        "desired": reports[1],
        "rates": reports[2],
        "effective_bandwidth_hz": bandwidth["hz"],
        "effective_bandwidth": bandwidth["why"],
    }


def _streams(
    log: FlightLog, grid: FloatArray, start: float, end: float, max_gap: float | None, dt: float
) -> tuple[Grid, Grid, Grid, tuple[dict[str, Any], ...]]:
    """Attitude, desired attitude and rates on the grid (values, valid), and what each
    stream's resampling did."""
    x1, ok1, r_att = _on_grid(
        log.attitude, grid, start, end, _max_gap(log.attitude, max_gap, dt), log.path
    )
    xd, okd, r_des = _on_grid(
        log.desired, grid, start, end, _max_gap(log.desired, max_gap, dt), log.path
    )
    if log.rates is not None:
        x2, ok2, r_rate = _on_grid(
            log.rates, grid, start, end, _max_gap(log.rates, max_gap, dt), log.path
        )
    else:
        x2, ok2 = forward_difference(x1, ok1, dt)
        r_rate = {"stream": "forward difference of the resampled angles"}
    return (x1, ok1), (xd, okd), (x2, ok2), (r_att, r_des, r_rate)


def _path(
    log: FlightLog, grid: FloatArray, n: int, options: FlightOptions, start: Start | None
) -> tuple[FloatArray | None, FloatArray | None, dict[str, Any]]:
    """The planned and the flown position on the pass grid (n, 3), north/east/down metres
    from the mission's home (flown NaN where the gap rule leaves no sample), and what was
    used; (None, None, why) where there is no path to compare."""
    if start is None:
        return None, None, {"why": "no --mission: the log's desired attitude is no planned path"}
    mission = start.mission
    if mission.position is None or mission.home is None:
        return None, None, {"why": f"{mission.name} is an attitude profile: no planned path"}
    if log.position is None:
        return None, None, {"why": f"the log has no position: {log.sources['position']}"}
    home = mission.home
    ned = log.position.ned_from(home)
    gap = _max_gap(ned, options.max_gap, mission.dt)
    flown, ok, report = _on_grid(ned, grid, float(grid[0]), float(grid[-1]), gap, log.path)
    if not np.any(ok[:n]):
        return None, None, {"why": "no position sample inside the window", "resampling": report}
    flown = flown[:n]
    flown[~ok[:n]] = np.nan
    return (
        np.array(mission.position),
        flown,
        {
            "why": None,
            "source": log.position.source,
            "home": {"lat": home.lat, "lon": home.lon, "alt_amsl": home.alt_amsl},
            "frame": "north, east, down m from the mission's home (flat earth, as the "
            "mission's waypoints are placed); the grid from the window start",
            "resampling": report,
        },
    )


def replay_flight(
    log: FlightLog,
    config: SoloConfig,
    options: FlightOptions,
    *,
    start: Start | None = None,
    feedforward: tuple[Path, Feedforward] | None = None,
    learning: tuple[Path, IterationLog] | None = None,
) -> ReplayResult:
    """u_ilc_{j+1} from one flight; refuses (``ReplayError``) rather than learn from a window
    that is damaged (unless ``options.partial``), empty, or would diverge. ``learning``: a
    fly pass log whose recorded learning setup to learn with (fly's model and gains, for a
    .bin of the same flight), in place of a model chosen from the log, with the delay
    each of its targets reached the vehicle at; a .bin's records are then timed as fly's
    ATTITUDE was (``_on_attitude_clock``)."""
    dt = config.controller.dt if start is None else start.mission.dt
    if learning is not None and log.format == "dataflash":
        log = _on_attitude_clock(log)
    full = log
    log, window = choose_window(log, options.window, options.mode, options.segment)
    segment = log.segments[0]
    n, grid_n = _pass_length(window, dt, start, log.path)
    grid = window.start + np.arange(grid_n, dtype=np.float64) * dt
    end = float(grid[-1])
    damaged = [d for d in log.damage if d.overlaps(window.start, end)]
    if damaged and not options.partial:
        raise ReplayError(
            log.path,
            "window",
            "the window crosses damage in the file ("
            + "; ".join(d.describe() for d in damaged)
            + "); not used: pass incomplete (--partial learn treats it as a gap)",
            read=log.read_summary(),
        )
    (x1, ok1), (xd, okd), (x2, ok2), (r_att, r_des, r_rate) = _streams(
        log, grid, window.start, end, options.max_gap, dt
    )
    ref, digest, anchor = _reference(log, xd, okd, dt, start)
    valid = ok1[:n] & ok2[:n]
    if start is None:
        valid &= okd[:n] & okd[1 : n + 1]
    if not np.any(valid):
        raise ReplayError(log.path, "window", "no sample in the window has every stream valid")
    u_filled = fill_for_reference(xd, okd) if np.any(okd) else np.array(ref.x1d)
    bandwidth = _bandwidth(r_att, r_des)
    if learning is None:
        arrays = PassArrays(
            ref.x1d, u_filled[:n], x1[:n], x2[:n], dt, valid & okd[:n], bandwidth["hz"]
        )
        choice = choose_model(options.model, log.params, config, arrays, log.path)
        check_gain(choice, log.path)
        learner = _learner(choice, ref, log.params.get("ANGLE_MAX"))
        warnings = list(choice.warnings)
        model_details = choice.as_dict()
    else:
        learner, model_details = _recorded_learner(learning, ref, digest, start)
        warnings = []
        if feedforward is None:  # u_ilc_j: the one the pass log flew
            feedforward = (learning[0], learning[1].feedforward)
    warnings += _stream_warnings(log, bandwidth, learner.qfilter_hz)
    j = 0 if feedforward is None else _resume(learner, feedforward, ref, digest, warnings)
    # fly learned each target at the sample it reached the vehicle (TIMESYNC, its pass
    # log): no DataFlash record says when a target arrived
    delay = None if learning is None else learning[1].learning_delay()
    u_next, S = learner.next_feedforward(x1[:n], x2[:n], valid, delay)
    if not np.all(np.isfinite(u_next)):
        raise ReplayError(log.path, "u_ilc", "the learned term is not finite: not written")
    if damaged:
        warnings.append(
            "learned across damage in the file (--partial learn): "
            + "; ".join(d.describe() for d in damaged)
        )
    planned, flown, path = _path(log, grid, n, options, start)
    if start is not None and start.mission.position is not None and flown is None:
        warnings.append(f"no path error: {path['why']}")
    meta: dict[str, Any] = {
        "replayed_from": log.format,
        "log": str(log.path),
        "window": [window.start, end],
        "segment": segment.number,
    }
    if anchor is not None:
        meta["yaw0"] = anchor
    ff = Feedforward(
        j + 1,
        dt,
        u_next,
        digest,
        controller_digest(learner),
        source_log=log.path.name,
        S=S,
        meta=meta,
    )
    trace = PassTrace(
        label=f"{log.path.name} {window.start:.1f}..{end:.1f} s"
        + (f" (segment {segment.number})" if len(full.segments) > 1 else ""),
        source=log.path,
        format=log.format,
        iteration=j,
        outcome="flown",
        reason="; ".join(d.describe() for d in damaged),
        dt=dt,
        t0=window.start,
        x1=x1[:n],
        x2=x2[:n],
        x_d=np.array(ref.x1d[:n]),
        e1=tracking_errors(x1[:n], x2[:n], ref)[0],
        u_hat=np.where(okd[:n, None], xd[:n], np.nan),
        u_ilc=np.array(learner.u_ilc),
        valid=valid,
        planned=planned,
        flown=flown,
    )
    details = {
        "window": window.as_dict() | {"grid_end": end, "segment": segment.number},
        "segment": segment.as_dict() | {"of": len(full.segments)},
        "resampling": _resampling(dt, grid_n, valid, (r_att, r_des, r_rate), bandwidth)
        | {"clock": "the records' milliseconds, as ATTITUDE's time_boot_ms (--learning-from)"}
        if learning is not None and log.format == "dataflash"
        else _resampling(dt, grid_n, valid, (r_att, r_des, r_rate), bandwidth),
        "path": path,
        "reference": "the mission's, from the window start"
        if start is not None
        else "the logged desired attitude",
        "model": model_details,
        "learning": _learning(learner, j),
    }
    return ReplayResult(
        feedforward=ff,
        passes=(trace,),
        read=(full.read_summary(),),
        details=details,
        warnings=tuple(warnings),
    )
