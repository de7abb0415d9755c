"""The simulator boots like ArduCopter: pre-arm checks fail with its own texts until the
IMUs, the EKF, the GPS and home are ready, and SYS_STATUS, EKF_STATUS_REPORT, GPS_RAW_INT
and HOME_POSITION say so as it happens (a pymavlink client on a real socket)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from sitl_harness import M, command, connect, running_sim, set_mode, texts, wait_for

from sitl import SimOptions

READY_S = 10.0
_STREAMED = ("SYS_STATUS", "EKF_STATUS_REPORT", "GPS_RAW_INT", "ATTITUDE")
_EKF_NAVIGATING = M.EKF_ATTITUDE | M.EKF_POS_HORIZ_ABS | M.EKF_PRED_POS_HORIZ_ABS
_PREARM = M.MAV_SYS_STATUS_PREARM_CHECK
# what ArduCopter 4.x says while it boots (AP_Arming.cpp, AP_Arming_Copter.cpp)
BOOT_REASONS = {
    "Need Alt Estimate",
    "Accels inconsistent",
    "Gyros inconsistent",
    "EKF attitude is bad",
    "AHRS: waiting for home",
    "Need Position Estimate",
}


def scenario(tmp_path: Path, **boot: object) -> Path:
    path = tmp_path / "boot.yaml"
    lines = [f"  {k}: {str(v).lower() if isinstance(v, bool) else v}" for k, v in boot.items()]
    path.write_text("boot:\n" + "\n".join(lines) + "\n")
    return path


def stream_status(c: Any) -> None:
    for name in _STREAMED:
        msg_id = getattr(M, f"MAVLINK_MSG_ID_{name}")
        ack = command(c, M.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, 100_000)
        assert ack.result == M.MAV_RESULT_ACCEPTED


def arm(c: Any) -> tuple[int, list[str]]:
    """The arm's result and the texts that came with it (before the ack, as the face
    sends them)."""
    before = len(texts(c))
    result = command(c, M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result
    return result, texts(c)[before:]


def record_until(c: Any, boot_s: float, seen: list[tuple[float, Any]]) -> None:
    """Append (vehicle seconds, message) of the status messages until ``boot_s``."""
    t = seen[-1][0] if seen else 0.0
    while t < boot_s:
        m = wait_for(c, [*_STREAMED, "HOME_POSITION"])
        if m.get_type() == "ATTITUDE":
            t = m.time_boot_ms / 1000
        else:
            seen.append((t, m))


def first_and_last(seen: list[tuple[float, Any]], kind: str, pred: Any) -> tuple[float, float]:
    times = [t for t, m in seen if m.get_type() == kind and pred(m)]
    assert times, f"no {kind} like that"
    return min(times), max(times)


def test_boot_refuses_to_arm_until_ready_and_reports_it(tmp_path: Path) -> None:
    opts = SimOptions(scenario=scenario(tmp_path, ready_s=READY_S), lockstep=True)
    seen: list[tuple[float, Any]] = []
    with running_sim(opts) as sim:
        c = connect(sim.tcp_port)
        stream_status(c)
        # disarmed, ArduCopter changes into any mode: its arming checks stop it
        assert set_mode(c, M.COPTER_MODE_GUIDED).result == M.MAV_RESULT_ACCEPTED
        result, said = arm(c)
        assert result == M.MAV_RESULT_FAILED
        assert said and {t.removeprefix("Arm: ") for t in said} <= BOOT_REASONS
        assert command(c, M.MAV_CMD_GET_HOME_POSITION).result == M.MAV_RESULT_FAILED
        record_until(c, 0.4 * READY_S, seen)
        # EKF aligned, GPS fixed, accelerometers agree: the gyros and home (issue 11's text)
        assert arm(c) == (
            M.MAV_RESULT_FAILED,
            ["Arm: Gyros inconsistent", "Arm: AHRS: waiting for home"],
        )
        record_until(c, 0.6 * READY_S, seen)
        # home set with the EKF's origin; the EKF does not use the GPS yet
        assert arm(c) == (M.MAV_RESULT_FAILED, ["Arm: Need Position Estimate"])
        assert command(c, M.MAV_CMD_RUN_PREARM_CHECKS).result == M.MAV_RESULT_ACCEPTED
        wait_for(c, "STATUSTEXT", lambda m: m.text == "PreArm: Need Position Estimate")
        record_until(c, READY_S + 1.0, seen)
        assert arm(c) == (M.MAV_RESULT_ACCEPTED, [])
    assert all(
        m.onboard_control_sensors_present & _PREARM for _, m in seen if m.get_type() == "SYS_STATUS"
    )
    _, failing = first_and_last(
        seen, "SYS_STATUS", lambda m: not m.onboard_control_sensors_health & _PREARM
    )
    passing, _ = first_and_last(
        seen, "SYS_STATUS", lambda m: m.onboard_control_sensors_health & _PREARM
    )
    _, unaligned = first_and_last(seen, "EKF_STATUS_REPORT", lambda m: not m.flags & M.EKF_ATTITUDE)
    aligned = first_and_last(
        seen,
        "EKF_STATUS_REPORT",
        lambda m: m.flags & M.EKF_ATTITUDE and not m.flags & M.EKF_POS_HORIZ_ABS,
    )
    navigating, _ = first_and_last(
        seen, "EKF_STATUS_REPORT", lambda m: m.flags & _EKF_NAVIGATING == _EKF_NAVIGATING
    )
    _, no_fix = first_and_last(seen, "GPS_RAW_INT", lambda m: m.fix_type < M.GPS_FIX_TYPE_3D_FIX)
    fix, _ = first_and_last(seen, "GPS_RAW_INT", lambda m: m.fix_type >= M.GPS_FIX_TYPE_3D_FIX)
    home, _ = first_and_last(seen, "HOME_POSITION", lambda m: True)
    assert unaligned < aligned[0] <= aligned[1] < navigating
    assert no_fix < fix < navigating
    # home comes with the EKF's origin, about half-way; ready when the EKF navigates: the
    # pre-arm bit and the EKF's flags together
    assert home < failing < passing and failing < navigating
    assert 0.4 * READY_S < home < 0.6 * READY_S
    assert abs(passing - navigating) <= 0.2
    assert navigating <= READY_S + 0.2
    for text in ("EKF3 IMU0 tilt alignment complete", "EKF3 IMU0 is using GPS"):
        assert text in texts(c)


def test_a_boot_of_zero_is_ready_at_once(tmp_path: Path) -> None:
    with running_sim(SimOptions(scenario=scenario(tmp_path, ready_s=0.0), lockstep=True)) as sim:
        c = connect(sim.tcp_port)
        home = command(c, M.MAV_CMD_GET_HOME_POSITION)
        assert home.result == M.MAV_RESULT_ACCEPTED
        wait_for(c, "HOME_POSITION")
        assert set_mode(c, M.COPTER_MODE_GUIDED).result == M.MAV_RESULT_ACCEPTED
        assert arm(c) == (M.MAV_RESULT_ACCEPTED, [])


def test_safety_switch_and_throttle_refuse_for_good(tmp_path: Path) -> None:
    opts = SimOptions(scenario=scenario(tmp_path, safety_switch=True), lockstep=True)
    with running_sim(opts) as sim:
        c = connect(sim.tcp_port)
        stream_status(c)
        status = wait_for(c, "SYS_STATUS")
        assert not status.onboard_control_sensors_health & M.MAV_SYS_STATUS_PREARM_CHECK
        assert command(c, M.MAV_CMD_RUN_PREARM_CHECKS).result == M.MAV_RESULT_ACCEPTED
        wait_for(c, "STATUSTEXT", lambda m: m.text == "PreArm: Hardware safety switch")
        assert set_mode(c, M.COPTER_MODE_GUIDED).result == M.MAV_RESULT_ACCEPTED
        assert arm(c) == (M.MAV_RESULT_FAILED, ["Arm: Hardware safety switch"])
    opts = SimOptions(scenario=scenario(tmp_path, throttle_high=True), lockstep=True)
    with running_sim(opts) as sim:
        c = connect(sim.tcp_port)
        stream_status(c)
        status = wait_for(c, "SYS_STATUS")
        # the throttle is an arming check, not a pre-arm one: the bit says ready
        assert status.onboard_control_sensors_health & M.MAV_SYS_STATUS_PREARM_CHECK
        for mode, text in (
            (M.COPTER_MODE_STABILIZE, "Arm: Throttle too high"),
            (M.COPTER_MODE_GUIDED, "Arm: Throttle (RC3) is not neutral"),
        ):
            assert set_mode(c, mode).result == M.MAV_RESULT_ACCEPTED
            assert arm(c) == (M.MAV_RESULT_FAILED, [text])
