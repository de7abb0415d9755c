"""The bundled simulator's ArduCopter loop against ArduCopter 4.7's own SITL, flying the same
attitude targets with the same ATC_* parameters (docs/conformance.md).

The SITL's recordings are kept outside the project, at ../shared/conformance/ beside the
clone as CI has them (SOLO_ILC_SHARED_CONFORMANCE names another folder); a test that needs
them and does not find them fails naming the path. Each test's targets are replayed
in-process through the vehicle ``solo-sitl --inner-loop arducopter`` runs, with its
defaults (the set the SITL was given).

Tolerances (why each, docs/conformance.md "Tolerances"): what the controller alone decides
is held tightly; what the two airframes decide is held to the shape ArduCopter's loop
gives on any airframe, not to the SITL's generic quad's numbers.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from sitl.conformance.compare import SINES, excited_axis, measure, multisine_freqs
from sitl.conformance.metrics import shaped_rms
from sitl.conformance.recordings import (
    AXES,
    BUNDLED,
    SITL,
    TESTS,
    Recording,
    read_recording,
    read_shaped_target,
)
from sitl.conformance.replay import Replayed, replay

REPO = Path(__file__).resolve().parents[2]
REFERENCE = json.loads((Path(__file__).with_name("conformance_reference.json")).read_text())
STEPS = ("roll_step", "pitch_step", "yaw_step")

# shaped target vs the SITL's ATTITUDE_TARGET, deg RMS: the shaping is ArduCopter's own
# code on both, so only the SITL's take-up jitter is left (7.5-8.5 ms; 14 ms in its
# pitch_step, which a 5 deg step's shaped rate turns into about 0.02 deg)
SHAPED_RMS_DEG = {"pitch_step": 0.03}
SHAPED_RMS_DEFAULT_DEG = 0.01
T10_MS = 20.0  # the SITL's take-up jitter (6.5 ms) and its 8-12 ms ATTITUDE spacing
LOW_F_GAIN = 0.03  # at each axis's lowest multisine frequency the shaping dominates
LOW_F_PHASE_DEG = 3.0
RP_OVERSHOOT_PCT = 1.0  # square-root shaping does not overshoot, on any airframe
STEADY_DEG = 0.1  # the 2 % band of a 5 deg step: both loops integrate the error out


def conformance_folder() -> Path:
    folder = Path(
        os.environ.get("SOLO_ILC_SHARED_CONFORMANCE") or REPO.parent / "shared" / "conformance"
    )
    if not (folder / "metrics.json").is_file():
        pytest.fail(
            f"{folder}: the ArduCopter 4.7 SITL recordings this test needs are not there "
            "(kept at ../shared/conformance/ beside the project; SOLO_ILC_SHARED_CONFORMANCE "
            "names another folder)"
        )
    return folder


@pytest.fixture(scope="module")
def folder() -> Path:
    return conformance_folder()


@pytest.fixture(scope="module")
def flown(folder: Path) -> dict[str, Replayed]:
    """Every test's targets, as sent to the bundled simulator, flown in-process."""
    return {test: replay(read_recording(folder, BUNDLED, test).target) for test in TESTS}


@pytest.fixture(scope="module")
def ours(folder: Path, flown: dict[str, Replayed]) -> dict[str, float]:
    freqs = multisine_freqs(folder)
    out: dict[str, float] = {}
    for test, r in flown.items():
        rec = r.recording
        out.update(measure(Recording(test, rec.t, rec.target, rec.response, rec.rates), freqs))
    return out


def test_the_metrics_give_the_recordings_own_numbers_on_the_sitls_flight(folder: Path) -> None:
    """Our metric code on the SITL's CSVs reproduces the numbers published beside them."""
    freqs = multisine_freqs(folder)
    got: dict[str, float] = {}
    for test in TESTS:
        got.update(measure(read_recording(folder, SITL, test), freqs))
    for key, want in REFERENCE["metrics"].items():
        assert got[key] == pytest.approx(want, rel=1e-3, abs=1e-3), key


@pytest.mark.parametrize("test", TESTS)
def test_the_shaped_target_is_the_sitls_at_the_same_time(
    folder: Path, flown: dict[str, Replayed], test: str
) -> None:
    """Input shaping and the take-up latency: the vehicle's own ATTITUDE_TARGET."""
    t_sitl, shaped_sitl = read_shaped_target(folder, SITL, test)
    r = flown[test]
    rms = shaped_rms(r.recording.t, r.shaped, t_sitl, shaped_sitl, edge_s=0.5)
    bound = SHAPED_RMS_DEG.get(test, SHAPED_RMS_DEFAULT_DEG)
    assert max(rms) <= bound, dict(zip(AXES, rms.round(4).tolist(), strict=True))


@pytest.mark.parametrize("test", STEPS)
def test_a_step_starts_when_the_sitls_does_and_settles_on_the_target(
    ours: dict[str, float], test: str
) -> None:
    sitl = REFERENCE["metrics"]
    edges = [k.removesuffix(" t10_ms") for k in sitl if k.startswith(test) and "t10" in k]
    assert len(edges) == 2
    for edge in edges:
        assert abs(ours[f"{edge} t10_ms"] - sitl[f"{edge} t10_ms"]) <= T10_MS, edge
        assert abs(ours[f"{edge} steady_err_deg"]) <= STEADY_DEG, edge
        if excited_axis(test) != AXES.index("yaw"):
            assert ours[f"{edge} overshoot_pct"] <= RP_OVERSHOOT_PCT, edge
            assert sitl[f"{edge} overshoot_pct"] <= RP_OVERSHOOT_PCT, edge


@pytest.mark.parametrize("axis", AXES)
def test_the_multisine_at_its_lowest_frequency_is_the_sitls(
    folder: Path, ours: dict[str, float], axis: str
) -> None:
    f = min(multisine_freqs(folder)[AXES.index(axis)])
    key = f"multisine {axis} {f:g}Hz"
    sitl = REFERENCE["metrics"]
    assert abs(ours[f"{key} gain"] - sitl[f"{key} gain"]) <= LOW_F_GAIN
    assert abs(ours[f"{key} phase_deg"] - sitl[f"{key} phase_deg"]) <= LOW_F_PHASE_DEG


@pytest.mark.parametrize("test", sorted(SINES))
def test_a_sine_lags_as_the_sitls_less_what_its_airframe_adds(
    ours: dict[str, float], test: str
) -> None:
    """Both lag the reference by the shaping's delay and more; ours never leads it and,
    on roll and pitch, keeps within the 7.5 ms take-up and the airframe's rate loop."""
    sitl = REFERENCE["metrics"]
    assert 0.0 < ours[f"{test} lag_ms"] <= sitl[f"{test} lag_ms"] + T10_MS
    if test != "yaw_sine":
        assert abs(ours[f"{test} lag_ms"] - sitl[f"{test} lag_ms"]) <= T10_MS
    assert ours[f"{test} ratio"] <= 1.0
