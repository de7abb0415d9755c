"""ATTITUDE_TARGET on request, TIMESYNC, thrust as collective (GUID_OPTIONS bit 3), the
udpout link, and SETUP_SIGNING over the link."""

from __future__ import annotations

import math
import socket
import time

from pymavlink.dialects.v20 import ardupilotmega as mavlink2
from sitl_harness import M, command, connect, running_sim, set_mode, take_off, wait_for

from sitl import SimOptions
from solo_ilc.link.quaternion import from_euler, to_euler


def test_attitude_target_reports_the_controllers_target_and_thrust() -> None:
    with running_sim() as sim:
        c = connect(sim.tcp_port)
        take_off(c, 5.0)
        set_mode(c, M.COPTER_MODE_GUIDED_NOGPS)
        command(c, M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE, 10_000)
        command(c, M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE_TARGET, 10_000)
        q = list(from_euler(math.radians(6.0), 0.0, 0.0))
        for _ in range(200):
            a = wait_for(c, "ATTITUDE")
            c.mav.set_attitude_target_send(a.time_boot_ms, 1, 1, 7, q, 0, 0, 0, 0.5)
        t = wait_for(c, "ATTITUDE_TARGET")
        assert t.type_mask == 0  # ArduCopter sends everything
        assert abs(math.degrees(to_euler(tuple(t.q))[0]) - 6.0) < 0.05
        assert 0.35 < t.thrust < 0.55  # about hover throttle
        c.mav.timesync_send(0, 123456789)
        ts = wait_for(c, "TIMESYNC", lambda m: m.ts1 == 123456789)
        assert ts.tc1 > 0


def test_thrust_is_collective_with_guid_options_bit_3() -> None:
    with running_sim(SimOptions(lockstep=True, params={"GUID_OPTIONS": 8})) as sim:
        c = connect(sim.tcp_port)
        take_off(c, 10.0)
        set_mode(c, M.COPTER_MODE_GUIDED_NOGPS)
        command(c, M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE, 10_000)
        command(c, M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_VFR_HUD, 100_000)
        level = list(from_euler(0.0, 0.0, 0.0))
        for _ in range(150):  # 1.5 s at 70 % collective: well above hover, it climbs
            a = wait_for(c, "ATTITUDE")
            c.mav.set_attitude_target_send(a.time_boot_ms, 1, 1, 7, level, 0, 0, 0, 0.7)
        hud = wait_for(c, "VFR_HUD")
        assert hud.climb > 2.0 and hud.throttle == 70


def test_udpout_sends_to_its_destination_and_answers_there() -> None:
    gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    gcs.bind(("127.0.0.1", 0))
    gcs.settimeout(5)
    port = gcs.getsockname()[1]
    with running_sim(SimOptions(lockstep=True), (f"udpout:127.0.0.1:{port}",)):
        parser = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)
        data, sim_addr = gcs.recvfrom(65536)
        assert any(m.get_type() == "HEARTBEAT" for m in parser.parse_buffer(data) or [])
        gcs.sendto(
            mavlink2.MAVLink_command_long_message(
                1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0
            ).pack(parser),
            sim_addr,
        )
        deadline = time.monotonic() + 5
        acks = []
        while not acks and time.monotonic() < deadline:
            data, _ = gcs.recvfrom(65536)
            acks = [m for m in parser.parse_buffer(data) or [] if m.get_type() == "COMMAND_ACK"]
        assert acks and acks[0].result == M.MAV_RESULT_ACCEPTED
    gcs.close()


def test_setup_signing_over_the_link_locks_out_unsigned_frames() -> None:
    key = bytes(range(32))
    with running_sim() as sim:
        c = connect(sim.tcp_port)
        c.mav.setup_signing_send(1, 1, list(key), 0)
        c.setup_signing(key, sign_outgoing=True)
        assert set_mode(c, M.COPTER_MODE_LOITER).result == M.MAV_RESULT_ACCEPTED
        plain = connect(sim.tcp_port, sysid=250)
        plain.mav.command_long_send(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
        assert plain.recv_match(type="COMMAND_ACK", blocking=True, timeout=1) is None
        assert sim.stats()["refused_unsigned"] >= 1


def _heartbeats_per_clock_tick(c: object, ticks: int) -> float:
    """Heartbeats from the vehicle per SYSTEM_TIME (asked at 10 Hz), over ``ticks``."""
    seen = beats = 0
    while seen < ticks:
        m = wait_for(c, ["SYSTEM_TIME", "HEARTBEAT"])
        if m.get_type() == "SYSTEM_TIME":
            seen += 1
        elif m.get_srcSystem() == 1:
            beats += 1
    return beats / ticks


def test_a_link_may_ask_for_the_heartbeat_at_another_rate_as_arducopter_4_lets_it() -> None:
    """ArduPilot 4.x schedules HEARTBEAT like any message (1 Hz by default): a link's
    SET_MESSAGE_INTERVAL changes it there and nowhere else; 0 restores 1 Hz."""
    with running_sim() as sim:
        ours, theirs = connect(sim.tcp_port), connect(sim.tcp_port, sysid=250, compid=190)
        for c in (ours, theirs):
            command(c, M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_SYSTEM_TIME, 100_000)
        ack = command(ours, M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_HEARTBEAT, 100_000)
        assert ack.result == M.MAV_RESULT_ACCEPTED
        assert _heartbeats_per_clock_tick(ours, 30) == 1.0
        assert _heartbeats_per_clock_tick(theirs, 30) <= 0.15
        command(ours, M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_HEARTBEAT, 0)
        assert _heartbeats_per_clock_tick(ours, 30) <= 0.15
