"""The replay bench section's contract (its numbers are printed, not asserted)."""

from __future__ import annotations

import math
from pathlib import Path

from solo_ilc.bench import registry
from solo_ilc.replay import bench


def test_the_section_is_registered_under_replay() -> None:
    registry.load_sections()
    assert "solo_ilc.replay.bench" in registry.SECTION_MODULES
    assert registry.SECTIONS["replay"] is bench.replay_section


def test_rows_measure_both_formats_beside_pymavlink(tmp_path: Path) -> None:
    rows = bench._mcap_rows(tmp_path, 6.0, 1, "6 s") + bench._bin_rows(tmp_path, 6.0, 1, "6 s")
    assert [r.unit for r in rows] == ["s", "s", "s", "samples/s", "s", "records/s"]
    assert all(math.isfinite(r.value) and r.value > 0 for r in rows)
    mcap, reading, linear, _, dataflash, _ = rows
    assert mcap.baseline_name == "pymavlink parse of its 1200 frames" and mcap.ratio is not None
    assert mcap.baseline is not None and mcap.target == mcap.baseline / 3.0  # issue 12: 3x
    assert f"{mcap.baseline / mcap.value:.2f}x faster" in mcap.note
    assert reading.baseline == mcap.value and reading.baseline_name == "the whole replay"
    assert linear.baseline == reading.value and linear.baseline_name == "through the indexes"
    assert dataflash.baseline_name == "DFReader recv_match of its 1202 ATT/RATE records"
    assert dataflash.ratio is not None and dataflash.ratio > 0
