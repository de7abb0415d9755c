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

The streams are measured in ``timing_streams``, GUID_TIMEOUT in ``timing_guided``, the
start-up, modes, arming and take-off here. ``python -m sitl.conformance.timing
tcp:127.0.0.1:5760 --out FILE``, or ``solo-sitl`` as the endpoint to start one (``main``).
"""

from __future__ import annotations

import argparse
import json
import shlex
from collections.abc import Callable
from pathlib import Path
from typing import Any

from sitl.conformance.mavclient import Client, M, Received, TimingError, latency, summary
from sitl.conformance.ours import DEFAULT_ARGS as DEFAULT_SOLO_SITL
from sitl.conformance.ours import solo_sitl
from sitl.conformance.timing_guided import guided_timeout
from sitl.conformance.timing_rows import load_sitl, markdown, timing_rows
from sitl.conformance.timing_streams import attitude_rates, default_rates, fly_streams

MODE_CHANGES = 3  # rounds of SET_MODE and DO_SET_MODE, each LOITER then GUIDED
SET_MODE_ACK_WAIT_S = 0.5
ARM_RETRY_MS = 500
ARM_TIMEOUT_S = 180.0
TAKEOFF_M = 10.0
_PREARM_BIT = M.MAV_SYS_STATUS_PREARM_CHECK
_ARM_PREFIXES = ("PreArm: ", "Arm: ")


# ---- modes, arming, take-off ---------------------------------------------------------------


def _mode_heartbeat(mode: int) -> Callable[[Any], bool]:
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
    out = {f"heartbeat_{k}": v for k, v in latency(sent, beat).items()}
    if ack is not None:
        out |= {f"ack_{k}": v for k, v in latency(sent, ack).items()}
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
        out[how] = {k: summary(v) for k, v in row.items()}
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
        if beat is not None and not _mode_heartbeat(M.COPTER_MODE_GUIDED)(beat.msg):
            # ArduPilot's SITL: its RC comes up at about 2.6 s and the mode switch
            # selects its mode then, as a pilot's would; back to GUIDED, as a pilot would
            change_mode(c, "SET_MODE", M.COPTER_MODE_GUIDED)
            guided_again += 1
        sent = c.command_long(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        ack = c.ack(M.MAV_CMD_COMPONENT_ARM_DISARM)
        attempts.append((int(ack.msg.result), latency(sent, ack)))
        if ack.msg.result == M.MAV_RESULT_ACCEPTED:
            armed_ms = ack.vehicle_ms
            # as fly does, the take-off waits for the HEARTBEAT that says armed
            beat = c.wait("HEARTBEAT", _armed_heartbeat, timeout_s=5.0)
            armed_beat = latency(sent, beat)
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
        "refused_ack_ms": summary([x["ms"] for x in refused]) if refused else None,
        "refused_ack_wall_ms": summary([x["wall_ms"] for x in refused]) if refused else None,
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
    lat = latency(sent, ack)
    return {
        "ack_ms": lat["ms"],
        "ack_wall_ms": lat["wall_ms"],
        "to_9_5_m_s": (up.vehicle_ms - ack.vehicle_ms) / 1e3,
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
