"""The timing rows of the conformance table (docs/conformance.md), measured on any MAVLink
endpoint by a plain pymavlink ground station: what ATTITUDE arrives at by default and at
the rates fly asks for, how fast a mode change, an arm and a take-off are acknowledged and
a mode change shows in HEARTBEAT, how long after boot the vehicle first arms and what it
says until then, and what GUIDED does when attitude targets stop (GUID_TIMEOUT).

One flight, in this order: connect, listen (default rates), ask for fly's streams, GUIDED
disarmed, arm as soon as it will, take off to 10 m; hovering, measure ATTITUDE at each
rate asked for, change modes, fly attitude targets and stop them. Times are vehicle time
(``mavclient``), so the numbers compare between ArduPilot's real-time SITL and the bundled
simulator in lockstep; wall-clock latencies are kept beside them (``*_wall_ms``),
meaningful in real time only.

``python -m sitl.conformance.timing tcp:127.0.0.1:5760 --out FILE``, or ``solo-sitl`` as
the endpoint to start one (``main``).
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import shlex
import statistics
from pathlib import Path
from typing import Any

from sitl.conformance.mavclient import Client, M, Received, Sent, TimingError
from sitl.conformance.ours import DEFAULT_ARGS as DEFAULT_SOLO_SITL
from sitl.conformance.ours import solo_sitl
from sitl.conformance.timing_rows import load_sitl, markdown, timing_rows
from solo_ilc.link.quaternion import from_euler

DEFAULT_WINDOW_HEARTBEATS = 2
RATE_SETTLE_MS = 500
RATE_WINDOW_MS = 3000
# what fly asks for (config/solo.yaml: controller.dt 0.01, fly.position_rate_hz,
# preflight.status_rate_hz), and what a dt of 0.02 and the REQUEST_DATA_STREAM fallback
# (firmware without SET_MESSAGE_INTERVAL) ask for
FLY_STREAMS = {
    "SYS_STATUS": 2.0,
    "GPS_RAW_INT": 2.0,
    "EKF_STATUS_REPORT": 2.0,
    "GLOBAL_POSITION_INT": 10.0,
    "LOCAL_POSITION_NED": 10.0,
}
ATTITUDE_REQUESTS = (("interval", 100), ("interval", 50), ("data_stream", 100))
MODE_CHANGES = 3  # rounds of SET_MODE and DO_SET_MODE, each LOITER then GUIDED
SET_MODE_ACK_WAIT_S = 0.5
ARM_RETRY_MS = 500
ARM_TIMEOUT_S = 180.0
TAKEOFF_M = 10.0
TIMEOUT_LEVEL_MS = 1000
TIMEOUT_HELD_MS = 1500
TIMEOUT_ROLL_DEG = 5.0
TIMEOUT_AFTER_MS = 3000  # watched past GUID_TIMEOUT
_HOLD_ALTITUDE = 0.5  # SET_ATTITUDE_TARGET thrust: climb rate 0, as fly sends it
_IGNORE_BODY_RATES = 7
_PREARM_BIT = M.MAV_SYS_STATUS_PREARM_CHECK
_ARM_PREFIXES = ("PreArm: ", "Arm: ")


def _latency(sent: Sent, got: Received) -> dict[str, float]:
    return {
        "ms": float(got.vehicle_ms - sent.vehicle_ms),
        "wall_ms": (got.wall - sent.wall) * 1e3,
    }


def _summary(values: list[float]) -> dict[str, float]:
    return {"median": statistics.median(values), "max": max(values), "min": min(values)}


# ---- streams -------------------------------------------------------------------------------


def default_rates(c: Client) -> dict[str, float]:
    """Messages per vehicle second before anything is asked for, heartbeats as the clock."""
    start = len(c.log)
    for _ in range(DEFAULT_WINDOW_HEARTBEATS + 1):
        c.wait("HEARTBEAT", timeout_s=5.0)
    window = c.log[start:]
    beats = [i for i, r in enumerate(window) if r.msg.get_type() == "HEARTBEAT"]
    counts: dict[str, int] = {}
    for r in window[beats[0] + 1 : beats[-1] + 1]:
        counts[r.msg.get_type()] = counts.get(r.msg.get_type(), 0) + 1
    return {k: n / DEFAULT_WINDOW_HEARTBEATS for k, n in sorted(counts.items())}


def _arrivals(c: Client, since: int, kind: str) -> list[int]:
    got = c.since(since, kind)
    if kind == "ATTITUDE":
        return [int(r.msg.time_boot_ms) for r in got]
    return [r.vehicle_ms for r in got]


def stream_window(c: Client, names: tuple[str, ...], nominal_hz: float) -> dict[str, Any]:
    """ATTITUDE over RATE_WINDOW_MS after RATE_SETTLE_MS: its rate on its own clock and
    its spacing; the other ``names`` per vehicle second."""
    c.run_until_vehicle_ms(c.vehicle_ms + RATE_SETTLE_MS)
    since, t0 = len(c.log), c.vehicle_ms
    c.run_until_vehicle_ms(t0 + RATE_WINDOW_MS)
    span_s = (c.vehicle_ms - t0) / 1e3
    att = _arrivals(c, since, "ATTITUDE")
    out: dict[str, Any] = {"requested_hz": nominal_hz}
    if len(att) >= 2:
        gaps = [b - a for a, b in itertools.pairwise(att)]
        nominal_ms = 1e3 / nominal_hz
        out["hz"] = (len(att) - 1) / ((att[-1] - att[0]) / 1e3)
        out["interval_ms"] = _summary([float(g) for g in gaps])
        out["off_nominal_pct"] = 100.0 * sum(abs(g - nominal_ms) > 1.0 for g in gaps) / len(gaps)
    else:
        out["hz"] = len(att) / span_s
    out["others_hz"] = {n: len(_arrivals(c, since, n)) / span_s for n in names}
    return out


def fly_streams(c: Client) -> None:
    """What fly's preflight asks for, ATTITUDE at 100 Hz the clock of everything after."""
    for name, hz in FLY_STREAMS.items():
        c.message_interval(name, hz)
    c.message_interval("ATTITUDE", 100.0)
    c.message_interval("ATTITUDE_TARGET", 50.0)


def attitude_rates(c: Client) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for how, hz in ATTITUDE_REQUESTS:
        if how == "interval":
            c.message_interval("ATTITUDE", hz)
        else:
            c.data_stream(M.MAV_DATA_STREAM_EXTRA1, hz)
        out[f"{how} {hz}"] = stream_window(c, tuple(FLY_STREAMS), hz)
    c.message_interval("ATTITUDE", 100.0)
    return out


# ---- modes, arming, take-off ---------------------------------------------------------------


def _mode_heartbeat(mode: int) -> Any:
    return lambda m: m.get_srcComponent() == 1 and m.custom_mode == mode


def change_mode(c: Client, how: str, mode: int) -> dict[str, float]:
    """One change, sent just after an ATTITUDE: vehicle (and wall) ms to its ack and to
    the first HEARTBEAT that shows the new mode."""
    c.next_sample()
    since = len(c.log)
    if how == "SET_MODE":
        sent, cmd = c.set_mode(mode), M.MAVLINK_MSG_ID_SET_MODE
    else:
        cmd = M.MAV_CMD_DO_SET_MODE
        sent = c.command_long(cmd, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode)
    shows = _mode_heartbeat(mode)
    beat = c.wait("HEARTBEAT", shows, timeout_s=5.0)
    ack = _ack_since(c, since, cmd)
    if ack is not None and ack.msg.result != M.MAV_RESULT_ACCEPTED:
        raise TimingError(f"{how} {mode} refused: result {ack.msg.result}")
    out = {f"heartbeat_{k}": v for k, v in _latency(sent, beat).items()}
    if ack is not None:
        out |= {f"ack_{k}": v for k, v in _latency(sent, ack).items()}
    return out


def _ack_since(c: Client, since: int, command: int) -> Received | None:
    """The ack of ``command`` after log entry ``since``, waiting SET_MODE_ACK_WAIT_S more
    for it: ArduPilot stopped acking the SET_MODE message in 2024 (commit 3f2c82d)."""
    acks = [r for r in c.since(since, "COMMAND_ACK") if r.msg.command == command]
    if acks:
        return acks[0]
    try:
        return c.ack(command, timeout_s=SET_MODE_ACK_WAIT_S)
    except TimingError:
        return None


def mode_changes(c: Client) -> dict[str, Any]:
    """SET_MODE and COMMAND_LONG DO_SET_MODE, hovering in GUIDED: LOITER and back."""
    got: dict[str, dict[str, list[float]]] = {}
    for _ in range(MODE_CHANGES):
        for how in ("SET_MODE", "DO_SET_MODE"):
            for mode in (M.COPTER_MODE_LOITER, M.COPTER_MODE_GUIDED):
                row = got.setdefault(how, {})
                for k, v in change_mode(c, how, mode).items():
                    row.setdefault(k, []).append(v)
    out: dict[str, Any] = {}
    for how, row in got.items():
        out[how] = {k: _summary(v) for k, v in row.items()}
        out[how]["acked"] = len(row.get("ack_ms", []))
        out[how]["changes"] = len(row["heartbeat_ms"])
    return out


def _armed_heartbeat(m: Any) -> bool:
    return m.get_srcComponent() == 1 and bool(m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)


def _prearm_healthy(m: Any) -> bool:
    return m.get_type() == "SYS_STATUS" and bool(m.onboard_control_sensors_health & _PREARM_BIT)


def arm_when_ready(c: Client) -> dict[str, Any]:
    """In GUIDED, an arm every ARM_RETRY_MS and at once when SYS_STATUS says pre-arm
    checks pass, until one is accepted."""
    healthy_ms: int | None = None
    attempts: list[tuple[int, dict[str, float]]] = []
    guided_again = 0
    next_try = c.vehicle_ms
    deadline_ms = c.vehicle_ms + round(ARM_TIMEOUT_S * 1e3)
    while True:
        r = c.poll(0.2)
        if r is not None and healthy_ms is None and _prearm_healthy(r.msg):
            healthy_ms, next_try = r.vehicle_ms, c.vehicle_ms
        if c.vehicle_ms < next_try:
            continue
        if c.vehicle_ms > deadline_ms:
            raise TimingError(f"not armed {ARM_TIMEOUT_S:g} s after boot")
        beat = c.last("HEARTBEAT")
        if beat is not None and beat.msg.custom_mode != M.COPTER_MODE_GUIDED:
            # ArduPilot's SITL: its RC comes up at about 2.6 s and the mode switch
            # selects its mode then, as a pilot's would; back to GUIDED, as a pilot would
            change_mode(c, "SET_MODE", M.COPTER_MODE_GUIDED)
            guided_again += 1
        sent = c.command_long(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        ack = c.ack(M.MAV_CMD_COMPONENT_ARM_DISARM)
        attempts.append((int(ack.msg.result), _latency(sent, ack)))
        if ack.msg.result == M.MAV_RESULT_ACCEPTED:
            armed_ms = ack.vehicle_ms
            # as fly does, the take-off waits for the HEARTBEAT that says armed
            beat = c.wait("HEARTBEAT", _armed_heartbeat, timeout_s=5.0)
            armed_beat = _latency(sent, beat)
            break
        next_try = c.vehicle_ms + ARM_RETRY_MS
    refused = [lat for res, lat in attempts if res != M.MAV_RESULT_ACCEPTED]
    return {
        "prearm_healthy_s": None if healthy_ms is None else healthy_ms / 1e3,
        "first_arm_s": armed_ms / 1e3,
        "attempts": len(attempts),
        "guided_again": guided_again,
        "arm_ack_ms": attempts[-1][1]["ms"],
        "arm_ack_wall_ms": attempts[-1][1]["wall_ms"],
        "arm_heartbeat_ms": armed_beat["ms"],
        "arm_heartbeat_wall_ms": armed_beat["wall_ms"],
        "refused_ack_ms": _summary([x["ms"] for x in refused]) if refused else None,
        "refused_ack_wall_ms": _summary([x["wall_ms"] for x in refused]) if refused else None,
    }


def statustexts(c: Client) -> dict[str, Any]:
    """Every text seen, with the vehicle time it was first and last seen; the pre-arm
    reasons by themselves, without the PreArm: / Arm: prefix."""
    seen: dict[str, list[float]] = {}
    reasons: dict[str, list[float]] = {}
    for r in c.log:
        if r.msg.get_type() != "STATUSTEXT":
            continue
        text, t = str(r.msg.text), max(r.vehicle_ms, 0) / 1e3
        seen.setdefault(text, [t, t])[1] = t
        for p in _ARM_PREFIXES:
            if text.startswith(p):
                reasons.setdefault(text.removeprefix(p), [t, t])[1] = t
    modes: list[list[float]] = []
    for r in c.log:
        if r.msg.get_type() == "HEARTBEAT" and r.msg.get_srcComponent() == 1:
            mode = [float(r.msg.custom_mode), float(r.msg.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)]
            if not modes or modes[-1][1:] != mode:
                modes.append([max(r.vehicle_ms, 0) / 1e3, *mode])
    return {
        "modes": modes,  # [vehicle s, custom_mode, armed flag] at each change
        "reasons": {k: {"first_s": a, "last_s": b} for k, (a, b) in reasons.items()},
        "texts": {k: {"first_s": a, "last_s": b} for k, (a, b) in seen.items()},
    }


def take_off(c: Client) -> dict[str, float]:
    sent = c.command_long(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, TAKEOFF_M)
    ack = c.ack(M.MAV_CMD_NAV_TAKEOFF)
    if ack.msg.result != M.MAV_RESULT_ACCEPTED:
        raise TimingError(f"take-off refused: result {ack.msg.result}")
    up = c.wait(
        "GLOBAL_POSITION_INT", lambda m: m.relative_alt >= (TAKEOFF_M - 0.5) * 1e3, timeout_s=60.0
    )
    lat = _latency(sent, ack)
    return {
        "ack_ms": lat["ms"],
        "ack_wall_ms": lat["wall_ms"],
        "to_9_5_m_s": (up.vehicle_ms - ack.vehicle_ms) / 1e3,
    }


# ---- GUID_TIMEOUT ----------------------------------------------------------------------------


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


# ---- the whole flight ------------------------------------------------------------------------


def record(endpoint: str, echo: bool = False) -> dict[str, Any]:
    """Every timing measurement, on one flight of the vehicle at ``endpoint``."""
    c = Client(endpoint, echo=echo)
    try:
        out: dict[str, Any] = {"default_rates_hz": default_rates(c)}
        fly_streams(c)
        out["guided_disarmed"] = change_mode(c, "SET_MODE", M.COPTER_MODE_GUIDED)
        out["arming"] = arm_when_ready(c)
        out["takeoff"] = take_off(c)
        out["attitude_rates"] = attitude_rates(c)
        out["mode_changes"] = mode_changes(c)
        out["guided_timeout"] = guided_timeout(c)
        out["statustext"] = statustexts(c)
        return out
    except TimingError as exc:
        raise TimingError(f"{exc}; seen: {statustexts(c)}") from exc
    finally:
        c.close()


def main() -> None:
    ap = argparse.ArgumentParser(prog="python -m sitl.conformance.timing", description=__doc__)
    ap.add_argument("endpoint", help="tcp:HOST:PORT, udpin:..., or 'solo-sitl' to start one")
    ap.add_argument("--out", type=Path, help="write the measurements here as JSON")
    ap.add_argument("-v", "--verbose", action="store_true", help="print STATUSTEXTs")
    ap.add_argument(
        "--sitl-args",
        default=shlex.join(DEFAULT_SOLO_SITL),
        help="solo-sitl's arguments, for the endpoint 'solo-sitl' (default: %(default)s)",
    )
    ap.add_argument(
        "--table",
        action="store_true",
        help="print the conformance rows against the SITL's recorded numbers, not the JSON",
    )
    a = ap.parse_args()
    if a.endpoint == "solo-sitl":
        with solo_sitl(shlex.split(a.sitl_args)) as endpoint:
            got = record(endpoint, a.verbose)
    else:
        got = record(a.endpoint, a.verbose)
    text = json.dumps(got, indent=1, sort_keys=True)
    if a.out:
        a.out.write_text(text + "\n")
    print(markdown(timing_rows(load_sitl(), got)) if a.table else text)


if __name__ == "__main__":
    main()
