"""Replaying our own pass logs: the learning step of eq. (60) recomputed from the files.

A log holds the feedforward it flew, the reference, the learning setup and every sample,
so ``log.learner().next_feedforward(*log.pass_grid())`` is the step the pass runner took
online, bit for bit. Several logs of one run, in iteration order, are replayed
successively: each pass's learned term must be the one the next log says it flew.

A log that is cut short, has no outcome (the writer died) or records an aborted pass is
refused, saying what was readable, unless the caller asks to learn from partial passes.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from solo_ilc.configio import ConfigError
from solo_ilc.control.ilsmc import tracking_errors
from solo_ilc.control.path_learning import PathCorrection, PathRefusedError
from solo_ilc.control.path_metrics import grid_of
from solo_ilc.log import Feedforward, IterationLog, Selection, controller_digest, read_selected
from solo_ilc.log import names as log_names
from solo_ilc.log.learning_record import learning_gain_record
from solo_ilc.log.path_record import path_learning_of
from solo_ilc.replay.errors import ReplayError
from solo_ilc.replay.result import ReplayResult
from solo_ilc.replay.trace import PassTrace

FloatArray = NDArray[np.float64]

CHAIN_ATOL = 1e-9  # rad: replay is exact; anything above this is another computation
LOG_NAME = re.compile(r"^iter-(\d{4,})(?:-retry(\d+))?\.mcap$")
BASELINE_NAME = re.compile(r"^(baseline)(?:-retry(\d+))?\.mcap$")
# What replay (and the report) read of a pass log: the learning needs k, x1 and x2, and
# where each target reached the vehicle (ahead, with Selection's default TIMESYNC
# answers); the trace u_hat and the pass's start time. The other MAVLink channels are for
# viewers.
REPLAY_READ = Selection(
    sample_fields=("k", "time_boot_ms", "x1", "x2", "u_hat", "ahead"), mavlink=False, raw=False
)
_WINDOW_EVENTS = ("pass_start", "pass_stop", "abort", "mode_change", "link_lost", "disarmed")


def expected_samples(log: IterationLog) -> int | None:
    mission = log.metadata.get(log_names.META_MISSION)
    return None if mission is None else int(mission["n"])


def incomplete(log: IterationLog) -> str:
    """Why the pass in ``log`` is not whole ('' if it is)."""
    n = expected_samples(log)
    have = len(log.samples)
    of = f"{have} of {n}" if n is not None else f"{have}"
    if not log.complete:
        return (
            f"{log.reason} (readable up to byte {log.readable_bytes} of {log.size}): "
            f"{of} samples readable"
        )
    outcome = log.outcome
    if outcome is None:
        return f"the log has no outcome record (the writer did not finish): {of} samples"
    if outcome.get("outcome") != "completed":
        return f"the pass was aborted ({outcome.get('reason') or 'no reason given'}): {of} samples"
    return ""


def read_summary(log: IterationLog, trace: PassTrace | None) -> dict[str, Any]:
    s = log.samples
    pass_meta = log.metadata.get(log_names.META_PASS, {})
    span = None if len(s) == 0 else [float(s.log_time[0]), float(s.log_time[-1])]
    return {
        "path": str(log.path),
        "format": "mcap",
        "size": log.size,
        "complete": log.complete,
        "reason": log.reason,
        "readable_bytes": log.readable_bytes,
        "run": pass_meta.get("run"),
        "iteration": pass_meta.get("iteration"),
        "outcome": log.outcome,
        "samples": len(s),
        "expected_samples": expected_samples(log),
        "events": [
            {"kind": e.kind, "k": e.k, "time_boot_ms": e.time_boot_ms, "message": e.message}
            for e in log.events
            if e.kind in _WINDOW_EVENTS
        ],
        "raw_frames": {d: log.message_counts.get(log_names.raw_topic(d), 0) for d in ("in", "out")},
        "time_span": span,
        "gaps": [] if trace is None else trace.gaps(),
        "window": "the pass's samples k = 0 .. n - 1 (k counted from the first sample, "
        "between the pass_start and pass_stop events)",
    }


def mcap_trace(log: IterationLog) -> PassTrace:
    """The pass of ``log`` on its grid; raises ``IncompleteLogError`` if the log lacks the
    reference or the feedforward it flew."""
    ref = log.reference()[0]
    x1, x2, valid = log.pass_grid()
    e1 = tracking_errors(x1, x2, ref)[0]
    s = log.samples
    u_hat = np.full((ref.n, 3), np.nan)
    u_hat[s.k] = s.u_hat
    outcome = log.outcome
    j = log.iteration
    name = LOG_NAME.match(log.path.name)
    if log.baseline:
        label = "baseline"
    elif name is not None and int(name.group(1)) == j:
        label = f"pass {j}" + (f" (retry {name.group(2)})" if name.group(2) else "")
    else:  # a log whose name does not say its pass: show both
        label = f"pass {j} ({log.path.name})"
    t0 = float(s.time_boot_ms[0]) / 1000.0 - float(s.k[0]) * ref.dt if len(s) else 0.0
    planned, flown = _path_of(log, ref.n)
    return PassTrace(
        label=label,
        source=log.path,
        format="mcap",
        iteration=j,
        outcome="incomplete" if outcome is None else str(outcome.get("outcome")),
        reason=incomplete(log),
        dt=ref.dt,
        t0=t0,
        x1=x1,
        x2=x2,
        x_d=np.array(ref.x1d[: ref.n]),
        e1=e1,
        u_hat=u_hat,
        u_ilc=np.array(log.feedforward.u_ilc),
        valid=valid,
        expected=expected_samples(log),
        planned=planned,
        flown=flown,
    )


def _flown_path(log: IterationLog) -> PathCorrection:
    ff = log.feedforward
    if ff.path_accel is None or ff.path_climb is None:
        return PathCorrection.zeros(ff.n)
    return PathCorrection(np.array(ff.path_accel), np.array(ff.path_climb))


def _path_difference(log: IterationLog, replayed: PathCorrection) -> float:
    """How far the path correction ``log``'s pass flew is from the one replayed before it
    (m/s^2 and m/s alike: both are zero for an exact chain)."""
    flown = _flown_path(log)
    if flown.n != replayed.n:
        raise ReplayError(log.path, "feedforward", "flew a path correction of another length")
    return float(
        max(
            np.max(np.abs(flown.accel - replayed.accel)),
            np.max(np.abs(flown.climb - replayed.climb)),
        )
    )


def _path_of(log: IterationLog, n: int) -> tuple[FloatArray | None, FloatArray | None]:
    """The planned and flown position on the grid (NaN where not flown), when the log has
    a planned path and its /ilc/path channel (logs from before paths have neither)."""
    planned = log.planned_path()
    track = log.path_track
    if planned is None or track is None:
        return None, None
    pos, _, ok = grid_of(track.k, track.position, track.velocity, n)
    pos[~ok] = np.nan
    return planned[0], pos


def _load(path: Path, partial: bool) -> tuple[IterationLog, PassTrace]:
    log = read_selected(path, REPLAY_READ)
    if log.baseline:  # it flew x_d, not u_eq + u_ilc: the update does not apply to it
        raise ReplayError(
            path,
            "",
            "the baseline pass (the reference flown alone): not a pass of the learning "
            "chain, nothing to learn from; give the iter-NNNN.mcap logs",
        )
    why = incomplete(log)
    try:
        trace = mcap_trace(log)
    except ConfigError as exc:  # IncompleteLogError, or a reference that fails its digest
        raise ReplayError(
            path,
            "",
            f"{why or 'the log'}; not used: nothing to learn from ({exc})",
            read_summary(log, None),
        ) from exc
    if why and not partial:
        raise ReplayError(
            path,
            "",
            f"{why}; not used: pass incomplete (--partial learn learns from the samples there are)",
            read_summary(log, trace),
        )
    return log, trace


def run_reference(log: IterationLog) -> str:
    """The digest of the run's mission as compiled (a pass that flew a learned path
    correction flew another reference; a log from before paths has only the one)."""
    m = log.meta(log_names.META_MISSION)
    return str(m.get("run_reference_sha256", m["reference_sha256"]))


def _check_chain(logs: list[IterationLog]) -> None:
    first = logs[0]
    run = first.meta(log_names.META_PASS)["run"]
    ref = run_reference(first)
    ctrl = controller_digest(first.learner())
    seen: dict[int, Path] = {}
    for prev, log in zip([None, *logs[:-1]], logs, strict=True):
        j = log.iteration
        if j in seen:
            raise ReplayError(
                log.path, "", f"a second log of pass {j} (the first: {seen[j]}): give one per pass"
            )
        seen[j] = log.path
        if log.meta(log_names.META_PASS)["run"] != run:
            raise ReplayError(log.path, "run", f"belongs to another run than {first.path} ({run})")
        if run_reference(log) != ref:
            raise ReplayError(log.path, "reference", f"flies another reference than {first.path}")
        if controller_digest(log.learner()) != ctrl:
            raise ReplayError(log.path, "learning", f"has another learning setup than {first.path}")
        if prev is not None and j != prev.iteration + 1:
            raise ReplayError(
                log.path,
                "iteration",
                f"is pass {j}, the log before it ({prev.path}) pass {prev.iteration}: "
                "give the logs in iteration order, without gaps",
            )


def replay_mcap(paths: Sequence[str | Path], *, partial: bool = False) -> ReplayResult:
    """u_ilc_{j+1} from the logs of passes i .. j of one run, applied successively."""
    loaded = [_load(Path(p), partial) for p in paths]
    logs = [lg for lg, _ in loaded]
    _check_chain(logs)
    u = np.array(logs[0].feedforward.u_ilc)
    chain: list[dict[str, Any]] = []
    S = np.zeros_like(u)
    learner = logs[0].learner()
    path = path_learning_of(logs[0])
    corr = None if path is None else _flown_path(logs[0])
    for log, trace in loaded:
        learner = log.learner()
        diff = float(np.max(np.abs(learner.u_ilc - u)))
        if corr is not None:
            diff = max(diff, _path_difference(log, corr))
        if diff > CHAIN_ATOL:
            raise ReplayError(
                log.path,
                "feedforward",
                f"flew a learned term that differs from the one replayed from the log before "
                f"it by {diff:.3g} (rad, or m/s^2 of path): the logs are not one run learned "
                "pass by pass",
            )
        chain.append({"log": str(log.path), "iteration": log.iteration, "max_abs_diff": diff})
        learner.u_ilc = u
        u, S = learner.next_feedforward(trace.x1, trace.x2, trace.valid, log.learning_delay())
        if path is not None:
            try:
                corr = path.next(log)
            except PathRefusedError as exc:
                raise ReplayError(log.path, "path", str(exc)) from exc
    if not np.all(np.isfinite(u)):
        raise ReplayError(logs[-1].path, "u_ilc", "the learned term is not finite: not written")
    last = logs[-1]
    meta = dict(last.feedforward.meta)
    meta["learning_gain"] = learning_gain_record(learner, S)
    if path is not None:
        meta["path"] = path.meta()
    ff = Feedforward(
        last.iteration + 1,
        learner.reference.dt,
        u,
        run_reference(last),
        controller_digest(learner),
        source_log=last.path.name,
        S=S,
        meta=meta,
        path_accel=None if corr is None else corr.accel,
        path_climb=None if corr is None else corr.climb,
    )
    warnings = tuple(
        f"{t.source}: {t.reason}; learned from anyway (--partial learn)"
        for _, t in loaded
        if t.reason
    )
    return ReplayResult(
        feedforward=ff,
        passes=tuple(t for _, t in loaded),
        read=tuple(read_summary(lg, t) for lg, t in loaded),
        details={
            "window": {"source": "pass events", "k": [0, ff.n - 1]},
            "chain": chain,
            "model": {"source": "the log's learning record", **last.meta(log_names.META_LEARNING)},
        },
        warnings=warnings,
    )
