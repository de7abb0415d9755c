"""The two real flight logs of ../shared/logs/ (a Copter 3.3-dev DataFlash log from a
Pixhawk 2 with a Solo's parameters; a quad's tlog across reboots, desired attitude only in
NAV_CONTROLLER_OUTPUT) through the real CLI entry: each gives a finite feedforward through
--model auto by the parameters path, and says so; the tlog's boots are listed and each is
replayable."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from shared_logs import BIN, TLOG, shared_log

from solo_ilc.cli import main
from solo_ilc.log import load_feedforward


def run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, dict]:
    rc = main(argv)
    captured = capsys.readouterr()
    assert not captured.err or rc != 0, captured.err
    return rc, json.loads(captured.out)


def replayed(path: Path, options: list[str], out: Path, capsys: pytest.CaptureFixture[str]) -> dict:
    """One replay through the CLI with --model auto: the parameters path, a finite term."""
    rc, res = run(
        ["replay", str(path), *options, "--model", "auto", "--json", "--out", str(out)], capsys
    )
    assert rc == 0, res
    model = res["model"]
    assert model["source"] == "parameters", model
    assert "STB_*/RATE_* (Copter 3.1-3.3)" in model["reason"]
    assert "the window does not identify the loop" in model["reason"]
    assert model["params_used"]["STB_RLL_P"] > 0 and all(f < 1.0 for f in model["margin"]["factor"])
    ff = load_feedforward(out)
    assert np.all(np.isfinite(ff.u_ilc)) and np.max(np.abs(ff.u_ilc)) > 0
    peak = res["feedforward"]["max_abs_deg"]
    np.testing.assert_allclose(
        [peak[a] for a in ("roll", "pitch", "yaw")], np.degrees(np.max(np.abs(ff.u_ilc), axis=0))
    )
    with capsys.disabled():
        print(f"\n{path.name} {' '.join(options)}: u_ilc peak {peak} deg, {ff.n} samples")
    return res


def test_the_dataflash_log_lists_one_segment_and_replays_its_loiter(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = shared_log(BIN)
    rc, doc = run(["replay", "--list", "--json", str(path)], capsys)
    assert rc == 0
    assert doc["firmware"].startswith("APM:Copter V3.3-dev") and doc["vehicle"] == "QUAD"
    assert doc["attitude_loop"]["model_from_params"].startswith("STB_*/RATE_*")
    [seg] = doc["segments"]
    assert seg["begins"] == "start" and 0 < seg["start"] < seg["end"]
    assert seg["attitude"]["rate_hz"] == pytest.approx(10.0, rel=0.05)
    assert {p["stream"] for p in seg["positions"]} >= {"GPS", "NTUN"}
    # LOITER was set twice in a row (MODE records at 11.5 s and 74.6 s): one stretch
    assert [m["mode"] for m in seg["modes"]] == ["LOITER", "ACRO"]
    assert all(w["replayable"] for w in seg["windows"])
    res = replayed(path, ["--mode", "LOITER"], tmp_path / "loiter.npz", capsys)
    assert res["segment"]["segment"] == 1 and "segment 1 of 1" in res["window"]["how"]
    assert res["resampling"]["effective_bandwidth_hz"] == pytest.approx(5.0, rel=0.05)


def test_the_tlog_lists_its_boots_and_each_replays(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = shared_log(TLOG)
    rc, doc = run(["replay", "--list", "--json", str(path)], capsys)
    assert rc == 0
    assert doc["vehicle"] == "MAV_TYPE_QUADROTOR, MAV_AUTOPILOT_ARDUPILOTMEGA"
    assert doc["sources"]["desired"].startswith("NAV_CONTROLLER_OUTPUT")
    assert [s["begins"] for s in doc["segments"]] == ["start", "reboot"]
    for s in doc["segments"]:
        assert 0 <= s["start"] < s["end"]
        assert s["desired"]["rate_hz"] == pytest.approx(2.9, rel=0.1)
        for m in s["modes"]:  # on the segment's own clock: none negative or reversed
            assert s["start"] <= m["start"] <= m["end"] <= s["end"], m
    with_windows = [s for s in doc["segments"] if any(w["replayable"] for w in s["windows"])]
    assert len(with_windows) == 2
    for s in with_windows:
        w = next(w for w in s["windows"] if w["replayable"])
        out = tmp_path / f"boot{s['segment']}.npz"
        res = replayed(path, w["replay_with"].split(), out, capsys)
        assert res["segment"]["segment"] == s["segment"]
        assert f"segment {s['segment']} of 2" in res["window"]["how"]
        assert res["window"]["start"] == pytest.approx(w["start"])
        said = " ".join(res["warnings"])
        assert "nav_bearing, which ArduCopter sends in whole degrees" in said
        assert "the logged streams carry nothing above 1.4" in said
