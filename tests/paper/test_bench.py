"""The benchmark registry and its control section (numbers, not timing assertions)."""

from __future__ import annotations

import contextlib
import io
import json

import numpy as np
import pytest

from solo_ilc.bench.numpy_law import NumpyIlsmcLaw
from solo_ilc.bench.registry import SECTIONS, BenchRow, percentile, register
from solo_ilc.cli import main
from solo_ilc.config import load_config
from solo_ilc.control.closed_loop import simulate_pass
from solo_ilc.control.ilsmc import NonFiniteInputError
from solo_ilc.paper.controllers import build
from solo_ilc.paper.scenarios import PaperSettings, tracking


def test_row_met_and_ratio() -> None:
    r = BenchRow("s", "n", 30.0, "us", baseline=10.0, baseline_name="b", target=20.0)
    assert r.ratio == pytest.approx(3.0)
    assert r.met is False
    assert BenchRow("s", "n", 1.0, "us").met is None
    assert BenchRow("s", "n", 20.0, "us", target=20.0).met is True


def test_percentile_nearest_rank() -> None:
    xs = [float(i) for i in range(1, 101)]
    assert percentile(xs, 99) == 99.0
    assert percentile(xs, 50) == 50.0
    with pytest.raises(ValueError):
        percentile([], 50)


def test_a_section_cannot_be_registered_twice() -> None:
    def a(opts: object) -> list[BenchRow]:
        return []

    register("test-only")(a)  # type: ignore[arg-type]
    try:
        with pytest.raises(ValueError, match="twice"):
            register("test-only")(lambda o: [])
    finally:
        del SECTIONS["test-only"]


def test_numpy_law_gives_the_same_targets_as_ilsmc_law() -> None:
    cfg = load_config()
    sc = tracking(cfg, PaperSettings(duration=3.0))
    ctrl = build("ILSMC", sc, cfg)
    log = simulate_pass(sc.setup, ctrl)
    learner = ctrl.learner  # type: ignore[attr-defined]
    plain = learner.law()
    vec = NumpyIlsmcLaw(learner.gains, learner.model, sc.reference, learner.u_ilc)
    for k in range(sc.reference.n):
        x1, x2 = tuple(log.x1[k]), tuple(log.x2[k])
        a = plain.step(k, x1, x2)
        u, sigma, s_prev = vec.step(k, x1, x2)
        np.testing.assert_allclose(u, a.u_hat, rtol=1e-12, atol=1e-13)
        np.testing.assert_allclose(sigma, a.sigma, rtol=1e-12, atol=1e-13)
        if k:
            np.testing.assert_allclose(s_prev, a.S_prev, rtol=1e-9, atol=1e-9)
    with pytest.raises(NonFiniteInputError):
        vec.step(0, (float("nan"), 0.0, 0.0), (0.0, 0.0, 0.0))


def test_bench_command_json_reports_every_target() -> None:
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(["bench", "--section", "control", "--quick", "--json"]) == 0
    doc = json.loads(buf.getvalue())
    names = [r["name"] for r in doc["rows"]]
    assert any("plain floats (median)" in n for n in names)
    assert any("numpy 3-vectors (median)" in n for n in names)
    assert any("N=2,000" in n for n in names) and any("N=200,000" in n for n in names)
    assert any("full 20 s simulated pass" in n for n in names)
    # iterations to converge, beside PD-ILC's: Table 2's lambda 0.9 gains tenfold per pass
    converge = [r for r in doc["rows"] if r["name"].startswith("passes to ")]
    assert [r["name"].split(" ")[2] for r in converge] == ["10x", "100x"]
    assert 1 <= converge[0]["value"] <= converge[1]["value"] <= 4, converge
    assert all(r["baseline_name"] == "PD-ILC" and r["baseline"] >= 1 for r in converge)
    for r in doc["rows"]:
        assert r["value"] > 0 and r["unit"]
        if r["target"] is not None:
            assert r["met"] == (r["value"] <= r["target"])
    assert doc["missed"] == [r["name"] for r in doc["rows"] if r["met"] is False]
    numpy_row = next(r for r in doc["rows"] if "numpy 3-vectors (median)" in r["name"])
    assert numpy_row["baseline_name"] == "plain floats" and numpy_row["ratio"] > 0


def test_unknown_section_is_refused(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "--section", "nope"]) == 2
    assert "nope" in capsys.readouterr().err
