"""``sweep FILE --mavlink POINT``: one point of a tiny ArduCopter sweep (the 6 s sine the
tolerance was measured on, 2 passes) flown over the lockstep link (a real ``solo-sitl``
child, TCP, pymavlink, the real ``fly``) beside its fast path, agreeing pass by pass
within ``lockstep.AGREE_REL`` (its docstring says why).

The point's setting (lambda) and the base's fixed vehicle parameter (ATC_ANG_RLL_P, a
``--param`` for the simulator) both reach the lockstep side: the run directory's config
holds the lambda, and the parameter changes the roll loop both sides fly, so a lost
parameter would show as a roll ITAE gap."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from conftest import write_sweep

from solo_ilc.cli import main
from solo_ilc.service.bench import sine_profile
from solo_ilc.service.run_dir import load_manifest
from solo_ilc.sweep.execute import run_point
from solo_ilc.sweep.lockstep import AGREE_REL, AXES
from solo_ilc.sweep.spec import load_sweep

LAM = "config.arducopter.lambda"


def test_a_point_over_mavlink_agrees_with_its_fast_path(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    sine_profile(tmp_path, 6.0, "agree-sine")
    path = write_sweep(
        tmp_path,
        """\
        name: tiny-ardu
        base:
          mission: agree-sine.yaml
          scenario: nominal
          inner_loop: arducopter
          set: {param.ATC_ANG_RLL_P: 6.0}
        axes:
          - {key: config.arducopter.lambda, values: [0.5, 0.9]}
        seeds: [0]
        passes: 2
        """,
    )
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--points"]) == 0
    listed = capsys.readouterr().out.splitlines()
    assert len(listed) == 2 and '"config.arducopter.lambda": 0.9' in listed[1]
    assert main(["sweep", str(path), "--mavlink", "2", "--out", str(out)]) == 2
    assert "no point 2: the sweep has 0..1" in capsys.readouterr().err
    code = main(["sweep", str(path), "--mavlink", "1", "--out", str(out)])
    printed = capsys.readouterr().out
    sweep = load_sweep(path)
    point = sweep.points()[1]
    record = json.loads((out / "mavlink" / f"{point.id}.json").read_text())
    assert code == 0, printed
    assert record["agrees"] and record["lockstep_exit"] == 0
    assert f"every pass within {AGREE_REL * 100:g} %" in printed
    manifest = load_manifest(Path(record["run_dir"]))
    assert manifest is not None
    assert manifest.learning_config["arducopter"]["lambda"] == 0.9
    # the sweep's own fast-path result for the point, as `sweep FILE --out DIR` records it
    fast = run_point(str(path), point)
    assert [p["outcome"] for p in fast["passes"]] == ["completed", "completed"]
    assert [p["pass"] for p in record["passes"]] == [0, 1]
    for rec, mine in zip(record["passes"], fast["passes"], strict=True):
        assert rec["lockstep_outcome"] == "completed"
        assert rec["itae_fast"] == mine["itae"]
        for a in AXES:
            assert mine["itae"][a] == pytest.approx(rec["itae_lockstep"][a], rel=AGREE_REL)
