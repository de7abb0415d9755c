"""Issue 11's targets for a run of ten passes with a baseline pass (``fly --json``), the
same on ArduPilot's SITL (tests/ardupilot) and on the simulator's `noise` scenario
(tests/service/test_noise_runs.py): roll and pitch ITAE at the last pass at least 3x below
the first pass's and 100x below ArduCopter flying the reference alone, and not rising at
the floor (within 1.5x of the best of the three passes before it)."""

from __future__ import annotations

from typing import Any

FIRST_OVER_LAST = 3.0
BASELINE_OVER_LAST = 100.0
FLOOR_RISE = 1.5


def judge(doc: dict[str, Any], passes: int) -> list[str]:
    """What misses the targets, one line each (empty: every target met)."""
    runs = doc["passes"]
    if [p["outcome"] for p in runs] != ["completed"] * passes:
        return [f"pass {p['iteration']} {p['outcome']}: {p['reason']}" for p in runs]
    base = doc["baseline"]["itae"]
    missed = []
    for axis in ("roll", "pitch"):
        itae = [float(p["itae"][axis]) for p in runs]
        first, last, floor = itae[0], itae[-1], min(itae[-4:-1])
        if last > first / FIRST_OVER_LAST:
            missed.append(f"{axis}: pass 0 {first:.3g} / last {last:.3g} < {FIRST_OVER_LAST:g}x")
        if last > base[axis] / BASELINE_OVER_LAST:
            missed.append(
                f"{axis}: baseline {base[axis]:.4g} / last {last:.3g} < {BASELINE_OVER_LAST:g}x"
            )
        if last > FLOOR_RISE * floor:
            missed.append(f"{axis}: last {last:.3g} > {FLOOR_RISE:g} x the floor {floor:.3g}")
    return missed
