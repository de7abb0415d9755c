"""Issue 11 part 6: learning reaches part 4's numbers under what ArduPilot's SITL adds, on
the simulator. The `noise` scenario is the SITL's ATTITUDE stream at the floor
(tests/sitl/test_noise_stream.py holds it there); ``fly --baseline-pass --iterations 10``
on solo-sine over the ArduCopter loop, lockstep, judged as tests/ardupilot judges the
SITL's run (tests/learning_targets.py)."""

from __future__ import annotations

from pathlib import Path

import pytest
from service_harness import fly_run, options

from tests.learning_targets import judge

pytestmark = pytest.mark.slow
REPO = Path(__file__).resolve().parents[2]
PASSES = 10


def test_under_the_sitls_noise_learning_reaches_3x_and_100x_below_arducopter_alone(
    tmp_path: Path,
) -> None:
    report = fly_run(
        options(tmp_path, REPO / "missions" / "solo-sine.yaml", scenario="noise",
                inner_loop="arducopter", iterations=PASSES, baseline_pass=True)
    )  # fmt: skip
    assert report.exit_code == 0, report.stopped
    doc = report.as_json()
    assert judge(doc, PASSES) == []
    # the noise-adaptive gain: the first update in full, less once at the floor
    gains = [p["learning_gain"]["roll"] for p in doc["passes"]]
    assert gains[0] == pytest.approx(0.7) and max(gains[-4:]) < 0.7 * 0.6, gains
