"""The conformance table: every metric of every test, ArduCopter 4.7's SITL beside the
bundled vehicle replaying the same targets (``python -m sitl.conformance FOLDER``)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from sitl.conformance.metrics import (
    frequency_response,
    off_axis_max,
    second_order_fit,
    sine_fit,
    step_edges,
)
from sitl.conformance.recordings import AXES, BUNDLED, SITL, TESTS, Recording, read_recording
from sitl.conformance.replay import ReplayOptions, replay

SINES = {"roll_sine": ("roll", 0.4), "pitch_sine": ("pitch", 0.4), "yaw_sine": ("yaw", 0.2)}
SINE_START_S = 3.0


@dataclass(frozen=True)
class Row:
    """One metric: ``key`` names it ("yaw_step 0->10 overshoot_pct"), as the tests do."""

    key: str
    sitl: float
    ours: float


def excited_axis(test: str) -> int | None:
    """The one axis a single-axis test moves (None: the multisine moves all three)."""
    name = test.split("_", maxsplit=1)[0]
    return AXES.index(name) if name in AXES else None


def measure(rec: Recording, freqs: list[list[float]]) -> dict[str, float]:
    """Every metric of one recording, keyed as ``Row.key``."""
    test, out = rec.test, {}
    ax = excited_axis(test)
    if test.endswith("_step") and ax is not None:
        for e in step_edges(rec.t, rec.target[:, ax], rec.response[:, ax]):
            edge = f"{test} {e.frm:g}->{e.to:g}"
            out[f"{edge} t10_ms"] = e.t10_ms
            out[f"{edge} rise_ms"] = e.rise_ms
            out[f"{edge} overshoot_pct"] = e.overshoot_pct
            out[f"{edge} settle_ms"] = e.settle_ms
            out[f"{edge} steady_err_deg"] = e.steady_err_deg
    elif test in SINES:
        axis, f = SINES[test]
        i = AXES.index(axis)
        s = sine_fit(rec.t, rec.target[:, i], rec.response[:, i], f, SINE_START_S)
        out[f"{test} ratio"] = s.ratio
        out[f"{test} lag_ms"] = s.lag_ms
    else:
        for i, axis in enumerate(AXES):
            fit = second_order_fit(rec.t, rec.target[:, i], rec.response[:, i])
            out[f"{test} {axis} wn"] = fit.wn
            out[f"{test} {axis} zeta"] = fit.zeta
            out[f"{test} {axis} delay_ms"] = fit.delay_ms
            out[f"{test} {axis} nrmse"] = fit.nrmse
            for p in frequency_response(rec.t, rec.target[:, i], rec.response[:, i], freqs[i]):
                out[f"{test} {axis} {p.f_hz:g}Hz gain"] = p.gain
                out[f"{test} {axis} {p.f_hz:g}Hz phase_deg"] = p.phase_deg
    if ax is not None:
        for i, axis in enumerate(AXES):
            if i != ax:
                out[f"{test} off_axis_{axis}_deg"] = off_axis_max(
                    rec.target[:, i], rec.response[:, i]
                )
    return out


def multisine_freqs(folder: Path) -> list[list[float]]:
    with (folder / "metrics.json").open() as f:
        design = json.load(f)["multisine_design"]
    return [[float(x) for x in axis] for axis in design["freqs_hz"]]


def compare(
    folder: Path, tests: tuple[str, ...] = TESTS, options: ReplayOptions | None = None
) -> list[Row]:
    """Each test's targets (as sent to the bundled simulator, on its exact 10 ms grid)
    replayed in-process, measured beside the SITL's recording of the same test."""
    freqs = multisine_freqs(folder)
    rows: list[Row] = []
    for test in tests:
        sitl = measure(read_recording(folder, SITL, test), freqs)
        sent = read_recording(folder, BUNDLED, test)
        flown = replay(sent.target, options).recording
        ours = measure(Recording(test, flown.t, flown.target, flown.response, flown.rates), freqs)
        rows.extend(Row(key, sitl[key], ours[key]) for key in sitl)
    return rows
