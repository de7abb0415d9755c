"""Tiny sweeps: a 3 s attitude sine over the paper loop (section 5.2's world), 3 passes."""

from __future__ import annotations

import json
import textwrap
from pathlib import Path
from typing import Any

import pytest

from solo_ilc.sweep.results import write_parquet
from solo_ilc.sweep.spec import Point

MISSION = """\
name: tiny-sine
duration: 3.0
ramp_in: 0.5
ramp_out: 0.5
altitude: 10.0
roll:
  sines: [{amplitude: 6.0, hz: 0.5}]
pitch:
  sines: [{amplitude: 6.0, hz: 0.5, phase: 90.0}]
yaw: {}
"""


def write_sweep(directory: Path, body: str, name: str = "tiny") -> Path:
    (directory / "tiny-sine.yaml").write_text(MISSION)
    path = directory / f"{name}.yaml"
    path.write_text(textwrap.dedent(body))
    return path


@pytest.fixture
def paper_sweep(tmp_path: Path) -> Path:
    return write_sweep(
        tmp_path,
        """\
        name: tiny
        base: {mission: tiny-sine.yaml, scenario: paper-5.2, inner_loop: paper}
        axes:
          - {key: config.controller.lambda, values: [0.5, 0.9]}
        seeds: [0]
        passes: 3
        """,
    )


def made_result(
    lam: float,
    mu: float,
    margin_ok: bool | None,
    itae: list[float],
    *,
    effort: float | None = None,
    chattering: float | None = None,
) -> dict[str, Any]:
    """A point's result as ``run_point`` writes it, with made-up numbers: roll carries the
    ITAE (and the effort and chattering, when given), the other axes 0; the last pass
    diverged when its ITAE is past twice pass 0's."""
    point = Point((("config.arducopter.lambda", lam), ("config.arducopter.mu", mu)), 0)
    outcome = ["completed"] * len(itae)
    if itae[-1] > 2 * itae[0]:
        outcome[-1] = "diverged"

    def per_axis(v: float) -> dict[str, float]:
        return {"roll": v, "pitch": 0.0, "yaw": 0.0}

    passes = []
    for j, (v, o) in enumerate(zip(itae, outcome, strict=True)):
        row: dict[str, Any] = {"pass": j, "outcome": o, "reason": "", "itae": per_axis(v)}
        if effort is not None:
            row["effort_total"] = per_axis(effort)
        if chattering is not None:
            row["chattering"] = per_axis(chattering)
        passes.append(row)
    return {
        "id": point.id, "settings": [list(s) for s in point.settings], "seed": 0,
        "inner_loop": "arducopter", "unflown": None, "margin_ok": margin_ok,
        "margin_factor": 0.5, "wall_s": 0.1, "passes": passes,
    }  # fmt: skip


def write_results(out: Path, results: list[dict[str, Any]]) -> None:
    """A sweep directory holding ``results`` (over lambda and mu), with its results.parquet."""
    (out / "points").mkdir(parents=True)
    for r in results:
        (out / "points" / f"{r['id']}.json").write_text(json.dumps(r))
    (out / "sweep.json").write_text(
        json.dumps({"axes": ["config.arducopter.lambda", "config.arducopter.mu"]})
    )
    write_parquet(out)
