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
