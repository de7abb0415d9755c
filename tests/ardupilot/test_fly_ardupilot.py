"""``solo-ilc fly`` against ArduPilot's own ArduCopter SITL (issue 11, part 4): every pass
flown, roll and pitch learned well below the first pass and far below ArduCopter flying
the reference alone (the baseline pass), not rising at the floor (tests/learning_targets.py,
the same judge as the simulator's `noise` scenario gets).

Runs only with ``ARDUPILOT_SITL`` naming an ``arducopter`` binary (CI has none: skipped,
saying so). Real time: about 8 minutes a mission.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from sitl_peer import fly_on_sitl, needs_sitl

from solo_ilc.config import REPO_ROOT
from tests.learning_targets import judge

# 10 passes in real time, 11 min a mission: pyproject's pytest timeout (300 s) would kill it
pytestmark = [needs_sitl(), pytest.mark.slow, pytest.mark.timeout(1800)]
PASSES = 10


@pytest.mark.parametrize("mission", ["solo-sine.yaml", "figure-eight.waypoints"])
def test_every_pass_flies_and_learns_below_arducopter_alone(tmp_path: Path, mission: str) -> None:
    # ArduPilot's stock copter defaults, as a new user's SITL has them (with the simulator's
    # Solo tune on the SITL's generic quad the margin check refuses pitch: README)
    flight = fly_on_sitl(
        tmp_path, REPO_ROOT / "missions" / mission, PASSES, "--baseline-pass", solo=False
    )
    assert flight.returncode == 0, flight.stderr[-3000:]
    assert flight.doc is not None
    assert judge(flight.doc, PASSES) == []
