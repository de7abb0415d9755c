"""``fly`` against a vehicle that has just booted (issue 11): it waits as a pilot does, arms
once the vehicle says it can, stops at once on a refusal that will not clear, and gives up
after ``preflight.ready_timeout_s`` naming what the vehicle last said. The real simulator
(a child process, lockstep), the real link on 127.0.0.1."""

from __future__ import annotations

import asyncio
import io
import re
from pathlib import Path

import pytest
from service_harness import (
    RUN_TIMEOUT_S,
    WireTap,
    options,
    sine_mission,
    with_simulator,
)

from solo_ilc.config import DEFAULT_CONFIG, load_config
from solo_ilc.link.readiness import clears_by_itself
from solo_ilc.link.vehicle import Vehicle
from solo_ilc.service.fly_command import EXIT_REFUSED, execute
from solo_ilc.service.preflight import preflight
from solo_ilc.service.readiness import ReadyWait
from solo_ilc.service.run_report import Console, RunReport
from solo_ilc.service.runner import RunHooks, fly
from solo_ilc.service.simulator import EmbeddedSimulator, SimulatorSpec

BOOT_S = 20.0
ARM = 400  # MAV_CMD_COMPONENT_ARM_DISARM


def boot_scenario(tmp_path: Path, **boot: object) -> str:
    path = tmp_path / "boot.yaml"
    lines = [f"  {k}: {str(v).lower() if isinstance(v, bool) else v}" for k, v in boot.items()]
    path.write_text("inner_loop: paper\nboot:\n" + "\n".join(lines) + "\n")
    return str(path)


def test_fly_waits_for_a_booting_vehicle_then_arms_once_and_flies(tmp_path: Path) -> None:
    mission = sine_mission(tmp_path, 6.0)
    opts = options(tmp_path, mission, scenario=boot_scenario(tmp_path, ready_s=BOOT_S))
    tap = WireTap()
    out = io.StringIO()

    async def main() -> RunReport:
        hooks = RunHooks(on_connected=lambda v, sim: tap.attach(v))
        return await asyncio.wait_for(fly(opts, Console(stream=out), hooks), RUN_TIMEOUT_S)

    report = asyncio.run(main())
    assert [p.outcome for p in report.passes] == ["completed"], report.stopped
    said = out.getvalue()
    assert "waiting for the vehicle: pre-arm failing" in said
    assert "PreArm: AHRS: waiting for home" in said  # the reasons, as they came
    assert "vehicle: EKF3 IMU0 is using GPS" in said
    assert said.index("vehicle ready: pre-arm ok") < said.index("taking off")
    # it armed after the vehicle said it could: home set, the pre-arm bit healthy. Whether
    # an arm went before that, on the bit the vehicle reported before the change into
    # GUIDED, depends on how long the preflight took (test_a_stale_bit...): it may not
    # have been accepted, and no other arm was sent.
    accepted = _accepted_arm(tap)
    arms = _arms(tap)
    assert arms[-1] < accepted and all(_arm_refused(tap, i) for i in arms[:-1])
    assert len(arms) <= 2
    home = tap.index(lambda f: f.direction == "rx" and f.msg_type == "HOME_POSITION")
    assert home < arms[-1]
    last_status = [
        f.msg for f in tap.frames[: arms[-1]] if f.direction == "rx" and f.msg_type == "SYS_STATUS"
    ][-1]
    assert last_status.onboard_control_sensors_health & 0x10000000
    boot_ms = [
        f.msg.time_boot_ms
        for f in tap.frames[: arms[-1]]
        if f.direction == "rx" and f.msg_type == "ATTITUDE"
    ]
    assert boot_ms[-1] >= BOOT_S * 1000  # it did wait for the boot


def _arms(tap: WireTap) -> list[int]:
    return [
        i
        for i, f in enumerate(tap.frames)
        if f.direction == "tx" and f.msg_type == "COMMAND_LONG" and f.msg.command == ARM
    ]


def _arm_ack(tap: WireTap, sent: int) -> int:
    return tap.index(
        lambda f: f.direction == "rx" and f.msg_type == "COMMAND_ACK" and f.msg.command == ARM,
        sent,
    )


def _arm_refused(tap: WireTap, sent: int) -> bool:
    return bool(tap.frames[_arm_ack(tap, sent)].msg.result != 0)


def _accepted_arm(tap: WireTap) -> int:
    """The ACK of the one accepted arm."""
    acks = [_arm_ack(tap, i) for i in _arms(tap)]
    accepted = [i for i in acks if tap.frames[i].msg.result == 0]
    assert len(accepted) == 1
    return accepted[0]


def _ready_wait(
    tmp_path: Path, ready_s: float, *, stale: bool = False, firmware: str | None = None
) -> tuple[str, WireTap]:
    """Preflight against a booting simulator, then the change into GUIDED and the arm as
    ``fly`` does them; ``stale``: only once the bit is healthy in the boot's STABILIZE
    (0.56 of the boot, the gyros agree; the checks there want no position, and home is
    set), so the change into GUIDED meets a bit computed for the mode before. A
    ``firmware`` ``fly`` refuses (solo-3.3, no SET_ATTITUDE_TARGET) is asked only its
    capabilities: the wait is what is tried."""
    cfg = load_config(DEFAULT_CONFIG)
    spec = SimulatorSpec(
        scenario=boot_scenario(tmp_path, ready_s=ready_s), inner_loop="paper", firmware=firmware
    )
    out, tap = io.StringIO(), WireTap()

    async def body(sim: EmbeddedSimulator) -> None:
        v = await Vehicle.connect(sim.connection, cfg.link)
        try:
            tap.attach(v)
            state = lambda: v.session.readiness.state  # noqa: E731
            if firmware is None:
                await preflight(v, cfg)
                assert state().prearm_ok is False, "the boot ended before the test began"
            else:
                await v.detect_capabilities()
            if stale:
                await v.wait_for(lambda: state().prearm_ok is True, ready_s, "STABILIZE's bit")
                assert state().home  # with the EKF's origin, before the EKF uses the GPS
            ready = ReadyWait(v, cfg.preflight, Console(stream=out))
            await ready.set_mode("GUIDED")
            await ready.arm()
        finally:
            await v.close()

    with_simulator(spec, tmp_path / "sim.log", body)
    return out.getvalue(), tap


def test_a_failing_bit_is_waited_on_and_its_prearm_texts_shown_until_it_is_healthy(
    tmp_path: Path,
) -> None:
    # a boot long enough that the preflight ends with the bit failing in every mode
    said, tap = _ready_wait(tmp_path, 40.0, stale=False)
    assert "waiting for the vehicle: pre-arm failing" in said
    assert "PreArm: AHRS: waiting for home" in said  # MAV_CMD_RUN_PREARM_CHECKS' answer
    assert re.search(r"\bArm: ", said) is None  # no arm went before the bit said so
    assert "vehicle ready: pre-arm ok, EKF navigating, GPS 3D fix, home set" in said
    assert len(_arms(tap)) == 1
    _accepted_arm(tap)


def test_a_stale_bit_lets_an_arm_through_whose_arm_refusal_is_waited_out_until_ready(
    tmp_path: Path,
) -> None:
    said, tap = _ready_wait(tmp_path, 40.0, stale=True)
    first = _arms(tap)[0]
    assert _arm_refused(tap, first)
    refusal = [
        f.msg.text
        for f in tap.frames[first : _arm_ack(tap, first) + 1]
        if f.direction == "rx" and f.msg_type == "STATUSTEXT"
    ]
    assert refusal == ["Arm: Need Position Estimate"] and clears_by_itself(refusal[0])
    # the arm's own refusal is a reason shown like the pre-arm checks', and then the bit
    # (now computed for GUIDED) is waited on again, not the arm sent every retry_s. Whether
    # the line shows the stale bit or the next SYS_STATUS's is the machine's timing.
    assert re.search(
        r"waiting for the vehicle: pre-arm (ok|failing), EKF aligned, no position, GPS 3D "
        r"fix, home set; Arm: Need Position Estimate \(",
        said,
    ), said
    assert "PreArm: Need Position Estimate" in said
    assert said.count("vehicle ready: ") == 1
    assert said.index("Arm: Need Position Estimate") < said.index("vehicle ready: ")
    assert len(_arms(tap)) == 2
    home = tap.index(lambda f: f.direction == "rx" and f.msg_type == "HOME_POSITION")
    assert home < _arms(tap)[1] < _accepted_arm(tap)


@pytest.mark.parametrize(
    ("boot", "reason", "not_before"),
    [
        # an arming check: ArduCopter reaches it once the pre-arm checks pass
        ({"ready_s": 0.0, "throttle_high": True}, "Arm: Throttle (RC3) is not neutral",
         "waiting for the vehicle"),
        # a pre-arm check: said while the vehicle boots, so it stops before the boot ends
        ({"ready_s": BOOT_S, "safety_switch": True}, "PreArm: Hardware safety switch",
         "vehicle: EKF3 IMU0 is using GPS"),
    ],
)  # fmt: skip
def test_a_refusal_that_will_not_clear_stops_at_once_naming_it(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    boot: dict[str, object],
    reason: str,
    not_before: str,
) -> None:
    mission = sine_mission(tmp_path, 6.0)
    opts = options(tmp_path, mission, scenario=boot_scenario(tmp_path, **boot))
    assert execute(opts, json_output=False) == EXIT_REFUSED
    out, err = capsys.readouterr()
    assert reason in err and "will not clear by itself" in err
    assert "taking off" not in out and not_before not in out


def test_a_boot_longer_than_the_timeout_gives_up_naming_the_last_reasons(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    config = tmp_path / "solo.yaml"
    text = DEFAULT_CONFIG.read_text()
    assert "  ready_timeout_s: 120.0" in text
    config.write_text(text.replace("  ready_timeout_s: 120.0", "  ready_timeout_s: 10.0"))
    mission = sine_mission(tmp_path, 6.0)
    opts = options(
        tmp_path, mission, scenario=boot_scenario(tmp_path, ready_s=200.0), config=config
    )
    assert execute(opts, json_output=False) == EXIT_REFUSED
    err = capsys.readouterr().err
    assert "not ready within 10 s (preflight.ready_timeout_s)" in err
    # 10 s into a 200 s boot the EKF is not aligned yet (at 28 s), and it said so
    last = err.rsplit("it last said: ", 1)[1]
    assert "PreArm: EKF attitude is bad" in last and "pre-arm failing" in err


def test_without_the_bit_each_refused_arm_says_why_and_the_accepted_arm_says_ready(
    tmp_path: Path,
) -> None:
    # solo-3.3 reports no pre-arm bit and has no MAV_CMD_RUN_PREARM_CHECKS: only an arm
    # accepted can tell that the vehicle was ready
    said, tap = _ready_wait(tmp_path, BOOT_S, firmware="solo-3.3")
    arms = _arms(tap)
    assert len(arms) >= 2 and all(_arm_refused(tap, i) for i in arms[:-1])
    assert "; Arm: AHRS: waiting for home (" in said
    assert "PreArm: " not in said  # nothing asked the pre-arm checks
    assert said.count("vehicle ready: ") == 1
    assert said.index("Arm: AHRS") < said.index("vehicle ready: armed (pre-arm ?, ")
    home = tap.index(lambda f: f.direction == "rx" and f.msg_type == "HOME_POSITION")
    assert home < arms[-1] < _accepted_arm(tap)
