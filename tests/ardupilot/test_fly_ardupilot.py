"""``solo-ilc fly`` against ArduPilot's own ArduCopter SITL (issue 11, part 4): every pass
flown, roll and pitch learned well below the first pass and far below ArduCopter flying
the reference alone (the baseline pass), not rising at the floor.

Runs only with ``ARDUPILOT_SITL`` naming an ``arducopter`` binary (CI has none: skipped,
saying so). Real time: about 8 minutes a mission.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from sitl_peer import fly_on_sitl, needs_sitl

from solo_ilc.config import REPO_ROOT

# 10 passes in real time, 11 min a mission: pyproject's pytest timeout (300 s) would kill it
pytestmark = [needs_sitl(), pytest.mark.slow, pytest.mark.timeout(1800)]
PASSES = 10


def _itae(p: dict[str, Any], axis: str) -> float:
    return float(p["itae"][axis])


@pytest.mark.parametrize("mission", ["solo-sine.yaml", "figure-eight.waypoints"])
def test_every_pass_flies_and_learns_below_arducopter_alone(tmp_path: Path, mission: str) -> None:
    flight = fly_on_sitl(tmp_path, REPO_ROOT / "missions" / mission, PASSES, "--baseline-pass")
    assert flight.returncode == 0, flight.stderr[-3000:]
    doc = flight.doc
    assert doc is not None
    passes = doc["passes"]
    assert [p["outcome"] for p in passes] == ["completed"] * PASSES
    base = doc["baseline"]["itae"]
    for axis in ("roll", "pitch"):
        first, last = _itae(passes[0], axis), _itae(passes[-1], axis)
        floor = min(_itae(p, axis) for p in passes[PASSES - 4 : PASSES - 1])
        assert last <= first / 3.0, (axis, first, last)
        assert last <= base[axis] / 100.0, (axis, base[axis], last)
        assert last <= 1.5 * floor, (axis, floor, last)  # not rising at the floor
