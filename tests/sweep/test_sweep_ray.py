"""--ray: a local Ray instance runs the tiny sweep, and its rows equal the embedded run's.

Ray is the optional extra ``solo-ilc[ray]``: without it this test is skipped, saying so."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pyarrow.parquet as pq
import pytest

from solo_ilc.cli import main

pytest.importorskip("ray", reason="Ray is an optional extra: pip install 'solo-ilc[ray]'")

DROP = {"wall_s"}  # wall time differs between any two runs


def _rows(out: Path) -> list[dict[str, Any]]:
    rows = pq.read_table(out / "results.parquet").to_pylist()
    return sorted(
        ({k: v for k, v in r.items() if k not in DROP} for r in rows),
        key=lambda r: (r["point"], r["pass"]),
    )


def test_a_local_ray_instance_gives_the_embedded_results(paper_sweep: Path, tmp_path: Path) -> None:
    embedded, on_ray = tmp_path / "embedded", tmp_path / "ray"
    args = ["sweep", str(paper_sweep), "--workers", "1", "--no-progress"]
    assert main([*args, "--out", str(embedded)]) == 0
    assert main([*args, "--out", str(on_ray), "--ray"]) == 0
    assert _rows(on_ray) == _rows(embedded)
    assert len(_rows(on_ray)) == 6


def test_a_task_failing_on_ray_is_reported_never_dropped_then_resumed(
    paper_sweep: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The workers read the sweep file by path: with it gone every task fails in its worker
    (a real failure on Ray, no patching); each is reported with its error (after its
    retries: ``schedule``, counted in test_sweep_run), and a run once the file is back
    flies exactly those points, to the embedded run's results."""
    from solo_ilc.sweep.execute import run_sweep  # noqa: PLC0415
    from solo_ilc.sweep.ray_runner import ray_runner  # noqa: PLC0415
    from solo_ilc.sweep.spec import load_sweep  # noqa: PLC0415

    out = tmp_path / "out"
    sweep = load_sweep(paper_sweep)
    text = paper_sweep.read_text()
    paper_sweep.unlink()
    s = run_sweep(sweep, out, progress=False, runner=ray_runner(None, 2))
    assert (s.points, s.done, len(s.failed)) == (2, 0, 2)
    assert all(str(paper_sweep) in error for _, error in s.failed)
    rows = pq.read_table(out / "results.parquet").to_pylist()
    assert sorted(r["outcome"] for r in rows) == ["error", "error"]
    assert len(list((out / "points").glob("*.error.json"))) == 2
    paper_sweep.write_text(text)
    assert main(["sweep", str(paper_sweep), "--out", str(out), "--ray", "--no-progress"]) == 0
    assert "0 already done, 2 run, 0 failed" in capsys.readouterr().out
    embedded = tmp_path / "embedded"
    args = ["sweep", str(paper_sweep), "--out", str(embedded), "--workers", "1", "--no-progress"]
    assert main(args) == 0
    assert _rows(out) == _rows(embedded)
