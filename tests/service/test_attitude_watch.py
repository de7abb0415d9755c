"""A pass whose attitude stays away from the reference ends at once ("strayed"): the guard
for an outer loop gone unstable over a loop its model got wrong (service/attitude_watch.py)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from service_harness import fly_run, options

from solo_ilc.link.copter_modes import mode_number
from solo_ilc.log import read_iteration_log
from solo_ilc.service.attitude_watch import AttitudeWatch

REPO = Path(__file__).resolve().parents[2]
DT = 0.01


def _deg(r: float, p: float, y: float) -> tuple[float, float, float]:
    return (math.radians(r), math.radians(p), math.radians(y))


def test_an_error_that_persists_ends_the_pass_naming_the_axis_and_the_key() -> None:
    w = AttitudeWatch((20.0, 20.0, 45.0), 0.2, DT)
    assert all(w.check(k, _deg(1.0, -2.0, 3.0)) is None for k in range(100))
    said = [w.check(k, _deg(0.0, 0.0, 50.0)) for k in range(100, 120)]
    assert said[:19] == [None] * 19  # 0.19 s beyond the limit: not yet
    assert said[19] is not None
    assert (
        "yaw attitude error 50 deg" in said[19] and "safety.max_attitude_error_deg 45" in said[19]
    )


def test_a_step_the_loop_follows_in_time_and_a_wrapped_yaw_do_not_end_a_pass() -> None:
    w = AttitudeWatch((20.0, 20.0, 45.0), 0.2, DT)
    # a 60 deg ideal step in yaw, followed within 0.15 s; then a heading across +-180
    for k in range(15):
        assert w.check(k, _deg(0.0, 0.0, 60.0 - 4.0 * k)) is None
    for k in range(15, 200):
        assert w.check(k, _deg(0.0, 0.0, 359.0 if k % 2 else -359.0)) is None


def test_a_non_finite_error_counts_as_beyond_the_limit() -> None:
    w = AttitudeWatch((20.0, 20.0, 45.0), 0.05, DT)
    said = [w.check(k, (math.nan, 0.0, 0.0)) for k in range(5)]
    assert said[4] is not None and said[4].startswith("roll attitude error nan")


@pytest.mark.slow
def test_in_flight_the_pass_ends_at_the_trip_with_no_target_after_it(tmp_path: Path) -> None:
    # The shipped limits never trip on the shipped missions (pass 0 stays under 0.5 deg);
    # limits under solo-sine's first-pass error make an ordinary pass trip
    text = (REPO / "config" / "solo.yaml").read_text()
    old = "  max_attitude_error_deg: [20.0, 20.0, 45.0]\n  max_attitude_error_s: 0.2\n"
    assert old in text
    config = tmp_path / "solo.yaml"
    config.write_text(
        text.replace(
            old, "  max_attitude_error_deg: [0.05, 0.05, 5.0]\n  max_attitude_error_s: 0.1\n"
        )
    )
    report = fly_run(
        options(tmp_path, REPO / "missions" / "solo-sine.yaml", scenario="nominal",
                inner_loop="arducopter", iterations=2, config=config)
    )  # fmt: skip
    assert report.exit_code == 1, report.stopped
    (p,) = report.passes  # the run stops: a pass that strays is not one to fly again
    assert (p.outcome, p.kind) == ("aborted", "strayed"), (p.kind, p.reason)
    assert "attitude error" in p.reason and "safety.max_attitude_error_deg 0.05" in p.reason
    assert p.learned is None
    log = read_iteration_log(p.log)
    (abort,) = [e for e in log.events if e.kind == "abort"]
    assert abort.data["end"] == "strayed"
    k = abort.k
    assert k is not None
    assert 10 <= k < log.samples.k.size + 10  # tripped within the pass, after 0.1 s of it
    targets = [
        m for m in log.mavlink if m.direction == "out" and m.msg_type == "SET_ATTITUDE_TARGET"
    ]
    # the abort's k is the last sample answered: a target for each up to it, none for the
    # sample that tripped (the next) nor after
    assert f"(sample {k + 1})" in p.reason
    assert len(targets) == k + 1
    assert all(m.log_time <= abort.log_time for m in targets)
    modes = [
        m.fields["custom_mode"]
        for m in log.mavlink
        if m.direction == "in" and m.msg_type == "HEARTBEAT" and m.log_time > abort.log_time
    ]
    assert mode_number("LOITER") in modes  # the safe mode took over
