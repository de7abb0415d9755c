"""The GUID_TIMEOUT rows' measurement (``timing``): attitude targets in GUIDED, then none,
and what the vehicle does after how long."""

from __future__ import annotations

import math
import statistics
from typing import Any

from sitl.conformance.mavclient import Client, M
from solo_ilc.link.quaternion import from_euler

TIMEOUT_LEVEL_MS = 1000
TIMEOUT_HELD_MS = 1500
TIMEOUT_ROLL_DEG = 5.0
TIMEOUT_AFTER_MS = 3000  # watched past GUID_TIMEOUT
_HOLD_ALTITUDE = 0.5  # SET_ATTITUDE_TARGET thrust: climb rate 0, as fly sends it
_IGNORE_BODY_RATES = 7


def _send_target(c: Client, key_ms: int, roll: float, yaw: float, *, last: bool) -> None:
    # time_boot_ms = the sample answered: the bundled simulator's lockstep key, ignored
    # by ArduCopter; the pass-end marker, in the same write, tells the simulator the
    # answers stop on purpose (ArduCopter ignores it)
    target = M.MAVLink_set_attitude_target_message(
        key_ms, *c.target, _IGNORE_BODY_RATES, from_euler(roll, 0.0, yaw), 0, 0, 0,
        _HOLD_ALTITUDE,
    )  # fmt: skip
    if last:
        c.send_together(target, M.MAVLink_named_value_int_message(key_ms, b"ILC_PASS", -1))
    else:
        c.send_together(target)


def _euler_of_target(m: Any) -> tuple[float, float]:
    w, x, y, z = m.q
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return math.degrees(roll), math.degrees(yaw)


def guided_timeout(c: Client) -> dict[str, Any]:
    """Level targets, then a held roll, then none: when and how GUIDED lets go."""
    guid_timeout_s = c.param("GUID_TIMEOUT")
    yaw0 = float(c.next_sample().msg.yaw)
    start_ms = c.vehicle_ms
    held_from = start_ms + TIMEOUT_LEVEL_MS
    stop_ms = held_from + TIMEOUT_HELD_MS
    while True:
        s = c.next_sample()
        key = int(s.msg.time_boot_ms)
        roll = math.radians(TIMEOUT_ROLL_DEG) if key >= held_from else 0.0
        last = key >= stop_ms
        _send_target(c, key, roll, yaw0, last=last)
        if last:
            break
    since = len(c.log)
    c.run_until_vehicle_ms(key + round(guid_timeout_s * 1e3) + TIMEOUT_AFTER_MS)
    before = [r for r in c.log[:since] if r.msg.get_type() == "ATTITUDE"]
    held = statistics.fmean(
        math.degrees(r.msg.roll) for r in before if r.msg.time_boot_ms >= key - 300
    )
    atts = c.since(since, "ATTITUDE")
    back = next(
        r for r in atts if r.msg.time_boot_ms > key + 500 and math.degrees(r.msg.roll) < 0.9 * held
    )
    targets = [r.msg for r in c.log if r.msg.get_type() == "ATTITUDE_TARGET"]
    held_target = _euler_of_target(
        [m for m in targets if m.time_boot_ms <= key][-1]
    )[0]  # fmt: skip
    moved = next(
        m
        for m in targets
        if m.time_boot_ms > key + 500 and abs(_euler_of_target(m)[0] - held_target) > 0.05
    )
    beats = c.since(since, "HEARTBEAT")
    alts = [r.msg.relative_alt / 1e3 for r in c.since(since, "GLOBAL_POSITION_INT")]
    end = [r.msg for r in atts if r.msg.time_boot_ms >= atts[-1].msg.time_boot_ms - 500]
    yaw_end = math.degrees(math.remainder(end[-1].yaw - yaw0, math.tau))
    return {
        "GUID_TIMEOUT_s": guid_timeout_s,
        "held_roll_deg": held,
        "target_lets_go_ms": float(moved.time_boot_ms - key),
        "attitude_t10_ms": float(back.msg.time_boot_ms - key),
        "modes_after": sorted({int(r.msg.custom_mode) for r in beats}),
        "armed_after": all(r.msg.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED for r in beats),
        "roll_end_deg": statistics.fmean(math.degrees(m.roll) for m in end),
        "pitch_end_deg": statistics.fmean(math.degrees(m.pitch) for m in end),
        "yaw_end_deg": yaw_end,
        "alt_change_m": max(abs(a - alts[0]) for a in alts),
    }
