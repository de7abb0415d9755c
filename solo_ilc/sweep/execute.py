"""Running a sweep's points: each a task, each result one file, resumable, with a bar.

A point's result is ``DIR/points/ID.json``, written atomically once the run is over, so a
sweep killed at any moment loses only its running points and a second run skips what is
there. A task that raises is run again up to ``retries`` times, then its last error is
written to ``DIR/points/ID.error.json`` and reported (a later run tries it again); nothing
is dropped. ``DIR/results.parquet`` is rebuilt from every point file at the end.

Embedded execution is a local process pool as wide as the machine (``os.cpu_count()``);
``workers=1`` runs the points in this process, one after the other.
"""

from __future__ import annotations

import functools
import json
import math
import multiprocessing
import os
import sys
import time
import traceback
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO, TypeVar

from solo_ilc.log.atomic import atomic_write
from solo_ilc.sweep.fastpath import FastPathError, FastRun, FastSetup, fly_fast
from solo_ilc.sweep.spec import Point, Sweep, load_sweep

H = TypeVar("H")  # a running task's handle: a Future, a Ray ObjectRef
POINTS_DIR = "points"
SWEEP_META = "sweep.json"  # the axes in order and the report's x and y, for the report
Result = dict[str, Any]
Runner = Callable[[Sweep, list[Point], Callable[[Point, Result | None, str | None], None]], None]


@functools.lru_cache(maxsize=4)
def _sweep(path: str) -> Sweep:
    return load_sweep(path)


def point_setup(sweep: Sweep, point: Point) -> FastSetup:
    """What ``point`` flies: the sweep's base with the point's settings and seed."""
    cfg, scenario, params = sweep.setup(point)
    return FastSetup(
        cfg, scenario, sweep.mission(cfg), sweep.spec.base.inner_loop, seed=point.seed,
        params=params, scenario_source=sweep.scenario_file,
    )  # fmt: skip


def run_point(sweep_file: str, point: Point) -> Result:
    """One point's fast-path run as plain data (a worker's task: picklable in and out)."""
    sweep = _sweep(sweep_file)
    setup = point_setup(sweep, point)
    t0 = time.perf_counter()
    try:
        run: FastRun | None = fly_fast(setup, sweep.spec.passes)
        unflown = None
    except FastPathError as exc:  # the setting itself could not fly: a result, not a failure
        run, unflown = None, str(exc)
    wall = time.perf_counter() - t0
    return point_result(sweep, point, run, unflown, wall)


def point_result(
    sweep: Sweep, point: Point, run: FastRun | None, unflown: str | None, wall_s: float
) -> Result:
    margin = None if run is None else run.margin
    rec = set(sweep.spec.record)
    passes = []
    for p in [] if run is None else run.passes:
        row: dict[str, Any] = {"pass": p.iteration, "outcome": p.outcome, "reason": p.reason}
        m = p.metrics
        if m is not None:
            for name, values in (
                ("itae", m.itae), ("rms", m.rms), ("max", m.max_abs), ("effort", m.u_peak),
                ("effort_total", m.u_total), ("chattering", m.chattering),
            ):  # fmt: skip
                if name.partition("_")[0] in rec:
                    row[name] = values
        if "path" in rec and p.path is not None:
            row["path"] = p.path.as_mapping()
        passes.append(row)
    return {
        "id": point.id,
        "settings": [[k, v] for k, v in point.settings],
        "seed": point.seed,
        "inner_loop": sweep.spec.base.inner_loop,
        "unflown": unflown,
        "margin_ok": None if margin is None else margin.ok,
        "margin_factor": None if margin is None else max(a.factor for a in margin.axes),
        "passes": passes,
        "wall_s": wall_s,
    }


@dataclass
class Summary:
    points: int
    skipped: int  # already finished before this run
    done: int
    failed: list[tuple[Point, str]]
    wall_s: float


class Progress:
    """``sweep [#####.....] 12/40 points  3.1/s  ETA 9 s`` on stderr, redrawn on a terminal
    at most every ``interval_s``; elsewhere one line per tenth of the points."""

    def __init__(
        self, total: int, skipped: int, stream: TextIO = sys.stderr, interval_s: float = 0.2
    ) -> None:
        self.total = total
        self.skipped = skipped  # finished before: not in the rate
        self.stream = stream
        self.tty = stream.isatty()
        self.interval_s = interval_s
        self.t0 = time.monotonic()
        self.done = 0
        self._next = 0.0
        self._step = max(1, total // 10)

    def update(self, done: int) -> None:
        self.done = done
        now = time.monotonic()
        if self.tty and now < self._next and done < self.total:
            return
        if not self.tty and done % self._step and done < self.total:
            return
        self._next = now + self.interval_s
        rate = (done - self.skipped) / max(now - self.t0, 1e-9)
        eta = (self.total - done) / rate if rate > 0 else math.inf
        width = 30
        bar = "#" * int(width * done / max(self.total, 1))
        line = f"sweep [{bar:.<{width}}] {done}/{self.total} points  {rate:.2f}/s  ETA {eta:.0f} s"
        self.stream.write(("\r" + line) if self.tty else line + "\n")
        self.stream.flush()

    def close(self) -> None:
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()


def result_path(out: Path, point: Point) -> Path:
    return out / POINTS_DIR / f"{point.id}.json"


def finished(out: Path) -> Iterator[Result]:
    for path in sorted((out / POINTS_DIR).glob("*.json")):
        if not path.name.endswith(".error.json"):
            yield json.loads(path.read_text())


def run_sweep(
    sweep: Sweep,
    out: Path,
    *,
    workers: int | None = None,
    progress: bool = True,
    runner: Runner | None = None,
) -> Summary:
    """Every point of ``sweep`` not yet in ``out``; then ``out/results.parquet``."""
    from solo_ilc.sweep.results import write_parquet  # noqa: PLC0415

    t0 = time.monotonic()
    (out / POINTS_DIR).mkdir(parents=True, exist_ok=True)
    sf = sweep.spec
    meta = {"file": str(sweep.file), "axes": [a.key for a in sf.axes], "x": sf.report.x,
            "y": sf.report.y}  # fmt: skip
    atomic_write(out / SWEEP_META, json.dumps(meta).encode(), overwrite=True)
    points = sweep.points()
    todo = [p for p in points if not result_path(out, p).exists()]
    skipped = len(points) - len(todo)
    bar = Progress(len(points), skipped) if progress else None
    failed: list[tuple[Point, str]] = []
    count = [skipped]

    def on_done(point: Point, result: Result | None, error: str | None) -> None:
        err_file = out / POINTS_DIR / f"{point.id}.error.json"
        if result is not None:
            data = json.dumps(result).encode()
            atomic_write(result_path(out, point), data, overwrite=True)
            err_file.unlink(missing_ok=True)
        else:
            assert error is not None
            failed.append((point, error))
            text = json.dumps({"settings": point.settings, "seed": point.seed, "error": error})
            atomic_write(err_file, text.encode(), overwrite=True)
        count[0] += 1
        if bar is not None:
            bar.update(count[0])

    if bar is not None:
        bar.update(skipped)
    if todo:
        if runner is not None:
            runner(sweep, todo, on_done)
        elif (workers or os.cpu_count() or 1) == 1:
            _inline(sweep, todo, on_done)
        else:
            _pool(sweep, todo, on_done, workers or os.cpu_count() or 1)
    if bar is not None:
        bar.close()
    write_parquet(out)
    return Summary(len(points), skipped, len(todo) - len(failed), failed, time.monotonic() - t0)


def _inline(
    sweep: Sweep, todo: list[Point], on_done: Callable[[Point, Result | None, str | None], None]
) -> None:
    for point in todo:
        error = ""
        for _ in range(sweep.spec.retries + 1):
            try:
                result = run_point(str(sweep.file), point)
            except Exception:
                error = traceback.format_exc(limit=5)
                continue
            on_done(point, result, None)
            break
        else:
            on_done(point, None, error)


def _pool(
    sweep: Sweep,
    todo: list[Point],
    on_done: Callable[[Point, Result | None, str | None], None],
    workers: int,
) -> None:
    """``todo`` on a process pool. A worker that dies (killed, out of memory) breaks the
    whole pool: the points without a result then run on a new pool, ``retries`` times at
    most, and are reported as failed after that."""
    # spawn, not fork: a worker starts from a clean interpreter on every platform (the cost,
    # about a second per worker, is paid once per pool)
    ctx = multiprocessing.get_context("spawn")
    file = str(sweep.file)
    finished: set[str] = set()

    def done(point: Point, result: Result | None, error: str | None) -> None:
        finished.add(point.id)
        on_done(point, result, error)

    left, why = todo, ""
    for _ in range(sweep.spec.retries + 1):
        try:
            with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:

                def submit(p: Point) -> Future[Result]:
                    return pool.submit(run_point, file, p)

                def ready(fs: list[Future[Result]]) -> list[Future[Result]]:
                    return list(wait(fs, return_when=FIRST_COMPLETED)[0])

                schedule(left, sweep.spec.retries, done, submit=submit, ready=ready,
                         result=lambda f: f.result(), fatal=(BrokenProcessPool,))  # fmt: skip
            return
        except BrokenProcessPool as exc:
            why = f"a worker process died ({exc})"
            left = [p for p in left if p.id not in finished]
    for p in left:
        on_done(p, None, why)


def schedule(
    todo: list[Point],
    retries: int,
    on_done: Callable[[Point, Result | None, str | None], None],
    *,
    submit: Callable[[Point], H],
    ready: Callable[[list[H]], list[H]],
    result: Callable[[H], Result],
    fatal: tuple[type[Exception], ...] = (),
) -> None:
    """Every point as a task (``submit``), each failure submitted again up to ``retries``
    times and then reported; ``ready`` waits for at least one of the running tasks. An
    exception of a ``fatal`` type is the executor's, not the task's: it is raised."""
    running: dict[H, tuple[Point, int]] = {submit(p): (p, 0) for p in todo}
    while running:
        for task in ready(list(running)):
            point, attempt = running.pop(task)
            try:
                res = result(task)
            except Exception as exc:
                if isinstance(exc, fatal):
                    raise
                if attempt < retries:
                    running[submit(point)] = (point, attempt + 1)
                else:
                    on_done(point, None, f"{type(exc).__name__}: {exc}")
                continue
            on_done(point, res, None)
