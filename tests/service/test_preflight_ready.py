"""``fly`` against a vehicle that has just booted (issue 11): it waits as a pilot does, arms
once the vehicle says it can, stops at once on a refusal that will not clear, and gives up
after ``preflight.ready_timeout_s`` naming what the vehicle last said. The real simulator
(a child process, lockstep), the real link on 127.0.0.1."""

from __future__ import annotations

import asyncio
import io
from pathlib import Path

import pytest
from service_harness import RUN_TIMEOUT_S, WireTap, options, sine_mission

from solo_ilc.config import DEFAULT_CONFIG
from solo_ilc.service.fly_command import EXIT_REFUSED, execute
from solo_ilc.service.run_report import Console, RunReport
from solo_ilc.service.runner import RunHooks, fly

BOOT_S = 20.0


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
    # it armed once, after the vehicle said it could: home set, the pre-arm bit healthy
    arms = [
        i
        for i, f in enumerate(tap.frames)
        if f.direction == "tx" and f.msg_type == "COMMAND_LONG" and f.msg.command == 400
    ]
    assert len(arms) == 1
    home = tap.index(lambda f: f.direction == "rx" and f.msg_type == "HOME_POSITION")
    assert home < arms[0]
    last_status = [
        f.msg for f in tap.frames[: arms[0]] if f.direction == "rx" and f.msg_type == "SYS_STATUS"
    ][-1]
    assert last_status.onboard_control_sensors_health & 0x10000000
    boot_ms = [
        f.msg.time_boot_ms
        for f in tap.frames[: arms[0]]
        if f.direction == "rx" and f.msg_type == "ATTITUDE"
    ]
    assert boot_ms[-1] >= BOOT_S * 1000  # it did wait for the boot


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
        tmp_path, mission, scenario=boot_scenario(tmp_path, ready_s=100.0), config=config
    )
    assert execute(opts, json_output=False) == EXIT_REFUSED
    err = capsys.readouterr().err
    assert "not ready within 10 s (preflight.ready_timeout_s)" in err
    # 10 s into a 100 s boot the EKF is not aligned yet, and it said so
    last = err.rsplit("it last said: ", 1)[1]
    assert "PreArm: EKF attitude is bad" in last and "pre-arm failing" in err
