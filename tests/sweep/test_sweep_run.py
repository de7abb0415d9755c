"""A tiny sweep end to end: the Parquet rows, resuming, retries, the pool, the report."""

from __future__ import annotations

import multiprocessing
import os
import signal
import threading
import time
from pathlib import Path
from typing import Any

import pyarrow.parquet as pq
import pytest
from conftest import made_result, write_results

from solo_ilc.cli import main
from solo_ilc.sweep import execute
from solo_ilc.sweep.execute import run_point, run_sweep
from solo_ilc.sweep.fastpath import FastSetup, fly_fast
from solo_ilc.sweep.report import write_report
from solo_ilc.sweep.spec import Point, load_sweep

LAM = "config.controller.lambda"


def test_rows_per_run_and_pass_match_the_fast_path_run(paper_sweep: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    s = run_sweep(load_sweep(paper_sweep), out, workers=1, progress=False)
    assert (s.points, s.skipped, s.done, s.failed) == (2, 0, 2, [])
    rows = pq.read_table(out / "results.parquet").to_pylist()
    assert len(rows) == 2 * 3
    assert {(r[LAM], r["pass"]) for r in rows} == {(lam, j) for lam in (0.5, 0.9) for j in range(3)}
    assert all(r["outcome"] == "completed" and r["margin_ok"] is None for r in rows)
    for key in ("itae", "rms", "max", "effort_peak", "effort_total", "chattering"):
        assert all(r[f"{key}_roll"] > 0 for r in rows), key
    # the same point flown directly: the same numbers
    sweep = load_sweep(paper_sweep)
    point = next(p for p in sweep.points() if dict(p.settings)[LAM] == 0.9)
    cfg, scen, params = sweep.setup(point)
    run = fly_fast(FastSetup(cfg, scen, sweep.mission(cfg), "paper", params=params), 3)
    got = sorted((r for r in rows if r[LAM] == 0.9), key=lambda r: r["pass"])
    for r, p in zip(got, run.passes, strict=True):
        assert p.metrics is not None
        assert r["itae_roll"] == p.metrics.itae["roll"]
        assert r["itae_total"] == pytest.approx(sum(p.metrics.itae.values()), rel=1e-12)
    # learning: 0.9 falls faster than 0.5 (Figure 7's message, on three passes)
    last = {r[LAM]: r["itae_total"] for r in rows if r["pass"] == 2}
    first = {r[LAM]: r["itae_total"] for r in rows if r["pass"] == 0}
    assert first[0.5] == first[0.9] and last[0.9] < last[0.5] < first[0.5]


def test_a_finished_point_is_skipped_and_a_killed_sweep_loses_only_running_points(
    paper_sweep: Path, tmp_path: Path
) -> None:
    out = tmp_path / "out"
    sweep = load_sweep(paper_sweep)
    ran: list[str] = []

    def killed_after_one(sw: Any, todo: list[Point], on_done: Any) -> None:
        on_done(todo[0], run_point(str(sw.file), todo[0]), None)
        ran.append(todo[0].id)
        raise KeyboardInterrupt  # the second point was running

    with pytest.raises(KeyboardInterrupt):
        run_sweep(sweep, out, runner=killed_after_one, progress=False)
    assert [p.name for p in (out / "points").iterdir()] == [f"{ran[0]}.json"]
    s = run_sweep(sweep, out, workers=1, progress=False)
    assert (s.skipped, s.done) == (1, 1)
    again = run_sweep(sweep, out, workers=1, progress=False)
    assert (again.skipped, again.done) == (2, 0)
    assert pq.read_table(out / "results.parquet").num_rows == 6
    # another base (here: fewer passes) is other points, not these results
    paper_sweep.write_text(paper_sweep.read_text().replace("passes: 3", "passes: 2"))
    other = run_sweep(load_sweep(paper_sweep), out, workers=1, progress=False)
    assert (other.skipped, other.done) == (0, 2)


def test_a_failing_task_is_retried_then_reported_never_dropped(
    paper_sweep: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:  # fmt: skip
    calls: dict[float, int] = {}
    real = execute.run_point

    def flaky(file: str, point: Point) -> dict[str, Any]:
        lam = dict(point.settings)[LAM]
        calls[lam] = calls.get(lam, 0) + 1
        if lam == 0.9 or calls[lam] == 1:  # 0.5 fails once, 0.9 always
            raise RuntimeError(f"worker fault at lambda {lam}")
        return real(file, point)

    monkeypatch.setattr(execute, "run_point", flaky)
    out = tmp_path / "out"
    code = main(["sweep", str(paper_sweep), "--out", str(out), "--workers", "1", "--no-progress"])
    assert code == 1
    assert calls == {0.5: 2, 0.9: 2}  # retries: 1 (the default)
    printed = capsys.readouterr().out
    assert "1 failed" in printed and "FAILED" in printed and "worker fault at lambda 0.9" in printed
    rows = pq.read_table(out / "results.parquet").to_pylist()
    errors = [r for r in rows if r["outcome"] == "error"]
    assert len(errors) == 1 and errors[0][LAM] == 0.9 and "worker fault" in errors[0]["reason"]
    monkeypatch.setattr(execute, "run_point", real)
    s = run_sweep(load_sweep(paper_sweep), out, workers=1, progress=False)
    assert (s.skipped, s.done, s.failed) == (1, 1, [])  # tried again, and now done
    assert not list((out / "points").glob("*.error.json"))


def test_the_report_counts_false_accepts_and_refusals(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    write_results(out, [
        made_result(0.5, 1.0, True, [10.0, 1.0, 0.05]),  # accepted, contracts
        made_result(1.5, 1.0, True, [10.0, 30.0]),  # accepted, diverges: a false accept
        made_result(0.5, 2.0, False, [10.0, 5.0, 2.0]),  # refused, contracts: a false refusal
        made_result(1.5, 2.0, False, [10.0, 40.0]),  # refused, diverges
    ])  # fmt: skip
    rep = write_report(out)
    assert (rep.runs, rep.false_accepts, rep.false_refusals) == (4, 1, 1)
    page = rep.html.read_text()
    assert "BUG: 1 setting(s)" in page and '"config.arducopter.lambda": 1.5' in page
    for png in ("final-itae.png", "passes-10x.png", "passes-100x.png", "boundary.png"):
        assert (out / png).stat().st_size > 1000
    assert main(["sweep", "report", str(out)]) == 0
    assert "BUG: the margin check accepted 1 setting(s)" in capsys.readouterr().err


def test_a_killed_worker_process_costs_only_its_points_a_rerun(
    paper_sweep: Path, tmp_path: Path
) -> None:
    """SIGKILL one pool worker mid-sweep: the pool breaks, the points without a result run
    again on a new pool, and every point ends with its result, the inline run's."""
    sweep = load_sweep(paper_sweep)
    killed: list[int] = []

    def kill_a_worker() -> None:
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline and not killed:
            workers = multiprocessing.active_children()
            if len(workers) >= 2:
                time.sleep(1.0)  # started, importing or flying
                os.kill(workers[0].pid or 0, signal.SIGKILL)
                killed.append(workers[0].pid or 0)
            time.sleep(0.05)

    t = threading.Thread(target=kill_a_worker)
    t.start()
    s = run_sweep(sweep, tmp_path / "out", workers=2, progress=False)
    t.join()
    assert killed, "no worker to kill"
    assert (s.done, s.failed) == (2, [])
    run_sweep(sweep, tmp_path / "inline", workers=1, progress=False)

    def table(d: Path) -> list[tuple[Any, ...]]:
        rows = pq.read_table(d / "results.parquet").to_pylist()
        assert all(r["outcome"] == "completed" for r in rows)
        return sorted((r[LAM], r["pass"], r["itae_roll"], r["chattering_yaw"]) for r in rows)

    assert len(table(tmp_path / "out")) == 6
    assert table(tmp_path / "out") == table(tmp_path / "inline")


def test_schedule_retries_each_failing_task_then_reports_it() -> None:
    """The pool's and Ray's loop: a task is submitted again ``retries`` times, then its
    last error is reported; a task that succeeds on a retry is a result."""
    points = [Point((("k", float(i)),), 0) for i in range(3)]
    attempts: dict[str, int] = {}
    fails = {points[0].id: 99, points[1].id: 1, points[2].id: 0}  # attempts that raise

    def submit(p: Point) -> tuple[Point, int]:
        attempts[p.id] = attempts.get(p.id, 0) + 1
        return p, attempts[p.id]

    def result(task: tuple[Point, int]) -> dict[str, Any]:
        p, n = task
        if n <= fails[p.id]:
            raise RuntimeError(f"attempt {n} of {p.id}")
        return {"id": p.id}

    done: list[tuple[str, dict[str, Any] | None, str | None]] = []
    execute.schedule(points, 2, lambda p, r, e: done.append((p.id, r, e)),
                     submit=submit, ready=lambda ts: ts[:1], result=result)  # fmt: skip
    assert attempts == {points[0].id: 3, points[1].id: 2, points[2].id: 1}
    got = {pid: (r, e) for pid, r, e in done}
    assert len(done) == 3
    assert got[points[0].id] == (None, f"RuntimeError: attempt 3 of {points[0].id}")
    assert got[points[1].id] == ({"id": points[1].id}, None)
    assert got[points[2].id] == ({"id": points[2].id}, None)
