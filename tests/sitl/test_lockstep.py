"""Lockstep: a client answering every sample gets the same run, bit for bit, every time."""

from __future__ import annotations

import math
import struct

from sitl_harness import M, connect, running_sim, wait_for

from sitl import SimOptions
from solo_ilc.link.quaternion import from_euler

TYPE_MASK = 0b0000_0111
_F = struct.Struct("<6f")


def scripted_flight(seed: int, scenario: str = "noise") -> list[bytes]:
    """Arm in GUIDED_NOGPS, climb, fly a pass, every message sent in answer to a sample;
    returns the pass's ATTITUDE payloads as raw float32 bytes."""
    options = SimOptions(
        scenario=scenario, lockstep=True, seed=seed, params={"SIM_LSTEP_WAIT": 5.0}
    )
    with running_sim(options) as sim:
        c = connect(sim.tcp_port)
        mav = c.mav
        # the set-up in one write, read while time stands still for the first message: a
        # keyed target (this client answers every sample from the first one) and the
        # ATTITUDE rate. Sent apart, the second would land after however many idle waits
        # (SIM_LSTEP_IDLE, wall time) the machine's load allowed, and shift the stream.
        setup = [
            mav.set_attitude_target_encode(1, 1, 1, TYPE_MASK, [1, 0, 0, 0], 0, 0, 0, 0.5),
            mav.command_long_encode(
                1,
                1,
                M.MAV_CMD_SET_MESSAGE_INTERVAL,
                0,
                M.MAVLINK_MSG_ID_ATTITUDE,
                10_000,
                0,
                0,
                0,
                0,
                0,
            ),
        ]
        frames = b""
        for m in setup:
            frames += m.pack(mav)
            mav.seq = (mav.seq + 1) % 256  # as MAVLink.send does after packing
        c.write(frames)
        script = {
            1: lambda: mav.set_mode_send(
                1, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, M.COPTER_MODE_GUIDED_NOGPS
            ),
            2: lambda: mav.command_long_send(
                1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0
            ),
        }
        k = 0
        recorded = []
        while k < 800:
            a = wait_for(c, "ATTITUDE")
            k += 1
            if k in script:
                script[k]()
            # climb on thrust (a climb-rate demand) for 3 s, hold, then fly the pass
            thrust = 0.75 if 3 <= k < 300 else 0.5
            roll = math.radians(5.0 * math.sin(0.02 * k)) if k > 500 else 0.0
            if k == 501:
                mav.named_value_int_send(a.time_boot_ms, b"ILC_PASS", 0)
            mav.set_attitude_target_send(
                a.time_boot_ms, 1, 1, TYPE_MASK, list(from_euler(roll, 0.0, 0.0)), 0, 0, 0, thrust
            )
            if k > 500:
                recorded.append(
                    _F.pack(a.roll, a.pitch, a.yaw, a.rollspeed, a.pitchspeed, a.yawspeed)
                    + struct.pack("<I", a.time_boot_ms)
                )
        assert sim.stats()["lockstep_misses"] == 0
    return recorded


def test_same_seed_gives_bit_identical_attitude_streams() -> None:
    a, b = scripted_flight(seed=7), scripted_flight(seed=7)
    assert len(a) == len(b) == 300
    assert a == b
    other = scripted_flight(seed=8)
    assert other != a  # the noise is the seed's
    roll_a = [struct.unpack("<6fI", x)[0] for x in a]
    assert max(abs(r) for r in roll_a) > math.radians(3.0)  # it really flew the pass
