"""What ends a pass, and that it ends at once and safely, proved on the wire: every frame
the service's link received and sent, in order (``WireTap``), against the real simulator
process, with a second ground station on the same simulator where someone else acts."""

from __future__ import annotations

import dataclasses
import math
import os
import signal
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from service_harness import (
    M,
    WireTap,
    fly_run,
    options,
    second_gcs,
    sine_mission,
    unit,
    vehicle_heartbeat,
    with_simulator,
)

from solo_ilc.control.ilsmc import LawSample
from solo_ilc.link.copter_modes import mode_number
from solo_ilc.log import load_feedforward, parse_raw_frames, read_iteration_log
from solo_ilc.service.pass_loop import PassLaw
from solo_ilc.service.preflight import PreflightError
from solo_ilc.service.run_report import Console, RunReport
from solo_ilc.service.runner import RunHooks, fly
from solo_ilc.service.simulator import EmbeddedSimulator, SimulatorSpec

pytestmark = pytest.mark.slow
TRIGGER_K = 150  # the sample at which something happens, 1.5 s into the pass
PAPER_SIM = SimulatorSpec(scenario="paper-5.2", inner_loop="paper")
LEAN_LIMIT = math.radians(45.0)  # paper-5.2's ANGLE_MAX 4500
FORCE_DISARM = 21196


def _fly_beside(
    tmp_path: Path,
    act: Callable[[EmbeddedSimulator, Any], None],
    *,
    iterations: int = 1,
    tap: WireTap,
    **kw: Any,
) -> RunReport:
    """Fly a short pass on a simulator a second GCS is also connected to; ``act(sim, gcs)``
    runs once, inside the pass, at sample TRIGGER_K."""
    mission = sine_mission(tmp_path, 5.0)

    async def body(sim: EmbeddedSimulator) -> RunReport:
        gcs = second_gcs(sim)
        fired: list[int] = []

        def on_sample(j: int, k: int, s: Any) -> None:
            if k == TRIGGER_K and not fired:
                fired.append(k)
                act(sim, gcs)

        hooks = RunHooks(on_connected=lambda v, _: tap.attach(v), on_sample=on_sample)
        opts = options(
            tmp_path,
            mission,
            iterations=iterations,
            connect=sim.connection,
            lockstep_clock=True,
            **kw,
        )
        try:
            return await fly(opts, Console(json_output=True), hooks)
        finally:
            gcs.close()

    report: RunReport = with_simulator(PAPER_SIM, tmp_path / "simulator.log", body)
    return report


def _pass_start(tap: WireTap) -> int:
    return tap.index(lambda f: f.msg_type == "NAMED_VALUE_INT" and f.msg.value >= 0)


def _ends_in_the_same_read(tap: WireTap, i: int) -> bool:
    """The end marker went out before anything that arrived after frame ``i``'s read (the
    frames of one read share its arrival time), and no target went out before it."""
    end = tap.index(lambda f: f.msg_type == "NAMED_VALUE_INT" and f.msg.value == -1, i)
    between = tap.frames[i:end]
    return all(
        f.wall_time == tap.frames[i].wall_time for f in between if f.direction == "rx"
    ) and not any(f.msg_type == "SET_ATTITUDE_TARGET" for f in between)


def _modes_commanded(tap: WireTap, start: int) -> list[int]:
    return [
        int(m.param2)
        for m in tap.sent("COMMAND_LONG", start)
        if int(m.command) == M.MAV_CMD_DO_SET_MODE
    ]


def test_stock_solo_firmware_is_refused_before_takeoff_naming_the_capability(
    tmp_path: Path,
) -> None:
    tap = WireTap()
    hooks = RunHooks(on_connected=lambda v, _: tap.attach(v))
    opts = options(tmp_path, sine_mission(tmp_path, 5.0), firmware="solo-3.3")
    with pytest.raises(PreflightError) as err:
        fly_run(opts, hooks)
    text = str(err.value)
    assert "stock 3DR Solo firmware" in text
    assert "MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET" in text
    assert "ArduCopter >= 3.7" in text
    commands = {int(m.command) for m in tap.sent("COMMAND_LONG")}
    assert M.MAV_CMD_COMPONENT_ARM_DISARM not in commands
    assert M.MAV_CMD_NAV_TAKEOFF not in commands
    assert not tap.sent("SET_ATTITUDE_TARGET") and not tap.sent("SET_MODE")


@pytest.mark.parametrize(
    ("mode", "service_commands"), [("ALT_HOLD", None), ("GUIDED_NOGPS", "LOITER")]
)
def test_a_mode_change_from_a_second_gcs_ends_the_pass_at_once(
    tmp_path: Path, mode: str, service_commands: str | None
) -> None:
    tap = WireTap()
    number = mode_number(mode)

    def act(sim: EmbeddedSimulator, gcs: Any) -> None:
        gcs.mav.set_mode_send(1, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, number)

    report = _fly_beside(tmp_path, act, tap=tap)
    (p,) = report.passes
    assert (p.outcome, p.kind) == ("aborted", "mode_change") and mode in p.reason
    assert report.exit_code == 1 and "aborted" in report.stopped
    i = tap.index(
        lambda f: vehicle_heartbeat(f) and int(f.msg.custom_mode) == number, _pass_start(tap)
    )
    assert not tap.sent("SET_ATTITUDE_TARGET", i), "a target went out after the mode changed"
    assert _ends_in_the_same_read(tap, i), "the end marker at once"
    commanded = _modes_commanded(tap, i)
    if service_commands is None:
        assert commanded == [], "the service must leave a hands-off mode to whoever chose it"
    else:
        assert commanded[:1] == [mode_number(service_commands)]
    log = read_iteration_log(p.log, decode_mavlink=False)
    assert log.outcome is not None and log.outcome["outcome"] == "aborted"
    aborts = [e for e in log.events if e.kind == "abort"]
    assert len(aborts) == 1 and aborts[0].data["end"] == "mode_change"
    assert any(e.kind == "mode_change" for e in log.events)


def test_a_disarm_from_a_second_gcs_ends_the_pass_at_once(tmp_path: Path) -> None:
    tap = WireTap()

    def act(sim: EmbeddedSimulator, gcs: Any) -> None:
        gcs.mav.command_long_send(
            1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, FORCE_DISARM, 0, 0, 0, 0, 0
        )

    report = _fly_beside(tmp_path, act, tap=tap)
    (p,) = report.passes
    assert (p.outcome, p.kind) == ("aborted", "disarmed")
    # ArduCopter tells a disarm only in its next heartbeat, which fly asks for at 10 Hz
    # (fly.heartbeat_rate_hz; at the vehicle's own 1 Hz this pass flew 176 samples)
    assert p.samples <= TRIGGER_K + 1 + 10, "ended within a heartbeat period, 0.1 s"
    armed = M.MAV_MODE_FLAG_SAFETY_ARMED
    i = tap.index(
        lambda f: vehicle_heartbeat(f) and not int(f.msg.base_mode) & armed, _pass_start(tap)
    )
    assert not tap.sent("SET_ATTITUDE_TARGET", i)
    assert _ends_in_the_same_read(tap, i), "the end marker at once"
    assert _modes_commanded(tap, i) == [], "nothing to command on a disarmed vehicle"
    assert not any(
        int(m.command) == M.MAV_CMD_COMPONENT_ARM_DISARM for m in tap.sent("COMMAND_LONG", i)
    )


def _stop_vehicle_for(seconds: float, timers: list[threading.Timer]) -> Callable[..., None]:
    def act(sim: EmbeddedSimulator, gcs: Any) -> None:
        os.kill(sim.pid, signal.SIGSTOP)  # the vehicle goes silent mid-pass
        t = threading.Timer(seconds, os.kill, (sim.pid, signal.SIGCONT))
        t.start()
        timers.append(t)

    return act


def test_link_loss_mid_pass_ends_it_then_the_run_goes_on_once_the_link_is_back(
    tmp_path: Path,
) -> None:
    tap = WireTap()
    resumed: list[threading.Timer] = []
    try:
        report = _fly_beside(tmp_path, _stop_vehicle_for(1.5, resumed), iterations=2, tap=tap)
    finally:
        for t in resumed:
            t.join()
    first, second = report.passes
    assert (first.outcome, first.kind) == ("aborted", "link_lost")
    assert "no ATTITUDE for" in first.reason
    # samples 0 .. TRIGGER_K, and whatever was already on its way when the vehicle stopped
    assert TRIGGER_K + 1 <= first.samples <= TRIGGER_K + 3
    assert (second.outcome, second.iteration) == ("completed", first.iteration)
    assert second.log.endswith("-retry1.mcap") and second.learned is not None
    assert first.learned is None, "an aborted pass is not learned from"
    end = tap.index(lambda f: f.msg_type == "NAMED_VALUE_INT" and f.msg.value == -1)
    silence = max(
        i
        for i in range(end)
        if tap.frames[i].direction == "rx" and tap.frames[i].msg_type == "ATTITUDE"
    )
    # the watchdog waits link_loss_s (0.3 s) of silence, not less
    assert tap.frames[end].wall_time - tap.frames[silence].wall_time >= 0.3
    restart = tap.index(lambda f: f.msg_type == "NAMED_VALUE_INT" and f.msg.value >= 0, end)
    assert not tap.sent("SET_ATTITUDE_TARGET", end, restart), "targets between the passes"
    assert _modes_commanded(tap, end)[:1] == [mode_number("LOITER")], "safe mode once back"
    log = read_iteration_log(first.log, decode_mavlink=False)
    assert [e.data.get("end") for e in log.events if e.kind == "abort"] == ["link_lost"]


class _Corrupted:
    """The real law, with one target replaced: what the guard must keep off the wire."""

    def __init__(self, law: PassLaw, k: int, u: tuple[float, float, float]) -> None:
        self.law, self.k, self.u = law, k, u

    def step(
        self, k: int, x1: tuple[float, float, float], x2: tuple[float, float, float], ahead: int = 0
    ) -> LawSample:
        out = self.law.step(k, x1, x2, ahead)
        return dataclasses.replace(out, u_hat=self.u) if k == self.k else out


@pytest.mark.parametrize(
    ("bad", "why"),
    [
        ((math.nan, 0.0, 0.0), "not finite"),
        ((0.0, 0.0, math.inf), "not finite"),
        ((LEAN_LIMIT + math.radians(0.5), 0.0, 0.0), "beyond the lean limit"),
        ((0.0, -LEAN_LIMIT - 1e-6, 0.0), "beyond the lean limit"),
    ],
)
def test_non_finite_or_out_of_limit_targets_never_reach_the_wire(
    tmp_path: Path, bad: tuple[float, float, float], why: str
) -> None:
    tap = WireTap()
    hooks = RunHooks(
        on_connected=lambda v, _: tap.attach(v),
        wrap_law=lambda j, law: _Corrupted(law, TRIGGER_K, bad),
    )
    report = fly_run(options(tmp_path, sine_mission(tmp_path, 5.0)), hooks)
    (p,) = report.passes
    assert (p.outcome, p.kind) == ("aborted", "refused") and why in p.reason
    sent = tap.targets()
    assert len(sent) == TRIGGER_K, "targets 0 .. k-1 flew, the bad one and none after"
    for roll, pitch, yaw, thrust in sent:
        assert all(math.isfinite(x) for x in (roll, pitch, yaw, thrust))
        assert abs(roll) <= LEAN_LIMIT and abs(pitch) <= LEAN_LIMIT and 0 <= thrust <= 1
    assert tap.markers()[-1] == -1
    # the pass log's raw frames, re-parsed, say the same
    log = read_iteration_log(p.log)
    out = [m for m in parse_raw_frames([r for r in log.raw if r.direction == "out"])]
    targets = [m for m in out if m.get_type() == "SET_ATTITUDE_TARGET"]
    assert len(targets) == TRIGGER_K
    assert all(unit(tuple(float(x) for x in m.q)) for m in targets)  # type: ignore[arg-type]


def test_ctrl_c_ends_the_pass_safely(tmp_path: Path) -> None:
    tap = WireTap()

    def on_sample(j: int, k: int, s: Any) -> None:
        if k == TRIGGER_K:
            os.kill(os.getpid(), signal.SIGINT)

    hooks = RunHooks(on_connected=lambda v, _: tap.attach(v), on_sample=on_sample)
    opts = dataclasses.replace(
        options(tmp_path, sine_mission(tmp_path, 5.0), iterations=3), handle_sigint=True
    )
    report = fly_run(opts, hooks)
    (p,) = report.passes
    assert (p.outcome, p.kind) == ("aborted", "interrupted")
    assert report.exit_code == 130
    end = tap.index(lambda f: f.msg_type == "NAMED_VALUE_INT" and f.msg.value == -1)
    assert not tap.sent("SET_ATTITUDE_TARGET", end)
    assert _modes_commanded(tap, end)[:1] == [mode_number("LOITER")]
    # the signal is handled at the event loop's next turn: a few samples at most
    assert TRIGGER_K + 1 <= len(tap.targets()) <= TRIGGER_K + 5


def test_with_guid_options_bit_3_thrust_is_collective_and_holds_the_altitude(
    tmp_path: Path,
) -> None:
    opts = options(tmp_path, sine_mission(tmp_path, 5.0))
    spec = dataclasses.replace(opts.simulator, params=(("GUID_OPTIONS", 8.0),))
    report = fly_run(dataclasses.replace(opts, simulator=spec))
    (p,) = report.passes
    assert p.outcome == "completed", p.reason
    log = read_iteration_log(p.log)
    assert log.meta("solo_ilc.vehicle")["thrust_is_collective"] is True
    thrust = log.samples.thrust
    assert np.all((thrust > 0.0) & (thrust < 1.0)) and np.ptp(thrust) > 0.0
    start = log.samples.log_time[0]
    alt = [
        m.fields["relative_alt"] / 1000.0
        for m in log.mavlink
        if m.msg_type == "GLOBAL_POSITION_INT" and m.log_time >= start
    ]
    assert alt and max(abs(a - 10.0) for a in alt) < 0.5, "collective thrust held 10 m"


def test_with_a_signing_key_every_frame_both_ways_is_signed(tmp_path: Path) -> None:
    key = tmp_path / "signing.key"
    key.write_text("a passphrase, as MAVProxy's signing setup takes it\n")
    opts = options(tmp_path, sine_mission(tmp_path, 5.0), signing_key_file=str(key))
    report = fly_run(opts)  # the bundled simulator is started with the same key
    (p,) = report.passes
    assert p.outcome == "completed", p.reason
    log = read_iteration_log(p.log)
    assert log.raw and all(r.data[0] == 0xFD and r.data[2] & 0x01 for r in log.raw), (
        "an unsigned frame crossed the link"
    )
    # the decoded records say what the raw frames show, in both directions
    decoded = [m for m in log.mavlink if "_header" in m.fields]
    assert {m.direction for m in decoded} == {"in", "out"}
    unsigned = [(m.direction, m.msg_type) for m in decoded if not m.fields["_header"]["signed"]]
    assert not unsigned, f"logged as unsigned: {unsigned[:5]}"


def test_with_learn_aborted_the_flown_part_of_an_aborted_pass_is_learned(tmp_path: Path) -> None:
    resumed: list[threading.Timer] = []
    try:
        report = _fly_beside(
            tmp_path, _stop_vehicle_for(1.0, resumed), iterations=2, tap=WireTap(),
            learn_aborted=True,
        )  # fmt: skip
    finally:
        for t in resumed:
            t.join()
    first, second = report.passes
    assert (first.outcome, first.kind) == ("aborted", "link_lost")
    assert first.learned is not None and second.iteration == first.iteration + 1
    learned = load_feedforward(first.learned)
    assert learned.source_log == Path(first.log).name
    # learned where it flew, held (unchanged: zero) past the sample it stopped at
    assert np.any(learned.u_ilc[: TRIGGER_K - 5] != 0.0)
    assert np.all(learned.u_ilc[TRIGGER_K + 10 :] == 0.0)


def test_learning_stops_once_the_configured_tpi_is_met(tmp_path: Path) -> None:
    config = tmp_path / "solo.yaml"
    text = (Path(__file__).resolve().parents[2] / "config" / "solo.yaml").read_text()
    config.write_text(text.replace("  stop_itae: null ", "  stop_itae: [1000.0, 1000.0, 1000.0] "))
    report = fly_run(options(tmp_path, sine_mission(tmp_path, 5.0), iterations=3, config=config))
    assert report.exit_code == 0 and "TPI met after pass 0" in report.stopped
    (p,) = report.passes
    assert p.outcome == "completed" and p.learned is None, "Remark 2: no more learning"
    assert not (report.run_dir / "feedforward-0001.npz").exists()


def test_passes_can_fly_in_guided_nogps_with_the_reset_in_guided(tmp_path: Path) -> None:
    config = tmp_path / "solo.yaml"
    text = (Path(__file__).resolve().parents[2] / "config" / "solo.yaml").read_text()
    config.write_text(text.replace("  pass_mode: GUIDED ", "  pass_mode: GUIDED_NOGPS "))
    tap = WireTap()
    hooks = RunHooks(on_connected=lambda v, _: tap.attach(v))
    opts = options(tmp_path, sine_mission(tmp_path, 5.0), iterations=2, config=config)
    report = fly_run(opts, hooks)
    assert [p.outcome for p in report.passes] == ["completed", "completed"]
    nogps, guided = mode_number("GUIDED_NOGPS"), mode_number("GUIDED")
    # takeoff in GUIDED; each pass: GUIDED_NOGPS for the pass, GUIDED for the hold and the
    # next reset; at the end the safe mode
    loiter = mode_number("LOITER")
    assert _modes_commanded(tap, 0) == [guided, nogps, guided, nogps, guided, loiter]
    start = _pass_start(tap)
    before = [f for f in tap.frames[:start] if vehicle_heartbeat(f)]
    assert int(before[-1].msg.custom_mode) == nogps, "the pass starts in GUIDED_NOGPS"


class _Biased:
    """The real law flying a few degrees off: a pass made worse, as a diverging term would."""

    def __init__(self, law: PassLaw, roll: float) -> None:
        self.law, self.roll = law, roll

    def step(
        self, k: int, x1: tuple[float, float, float], x2: tuple[float, float, float], ahead: int = 0
    ) -> LawSample:
        out = self.law.step(k, x1, x2, ahead)
        u = out.u_hat
        return dataclasses.replace(out, u_hat=(u[0] + self.roll, u[1], u[2]))


def test_a_pass_worse_than_the_first_stops_learning_and_the_run(tmp_path: Path) -> None:
    hooks = RunHooks(wrap_law=lambda j, law: _Biased(law, math.radians(3.0)) if j == 1 else law)
    report = fly_run(options(tmp_path, sine_mission(tmp_path, 5.0), iterations=4), hooks)
    assert report.exit_code == 1 and report.stopped.startswith("learning diverges: pass 1")
    first, second = report.passes
    assert first.learned is not None and second.learned is None
    assert second.itae is not None and first.itae is not None
    assert sum(second.itae.values()) > 1.5 * sum(first.itae.values())
    assert not (report.run_dir / "feedforward-0002.npz").exists()
