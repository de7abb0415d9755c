"""Tiny sweeps: a 3 s attitude sine over the paper loop (section 5.2's world), 3 passes."""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest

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
