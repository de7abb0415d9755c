"""The timing rows of docs/conformance.md: one ``timing.record`` of ArduCopter 4.7's SITL
(``arducopter_timing.json`` beside this module) against one of ours, each row held to a
tolerance or marked explained (the text says why, docs/conformance.md says more).

Latencies are vehicle time read off the 100 Hz ATTITUDE, so one sample (10 ms) is their
resolution and the tolerance of every latency row.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

SITL_TIMING = Path(__file__).with_name("arducopter_timing.json")
SAMPLE_MS = 10.0  # the vehicle-time resolution of a latency
HEARTBEAT_MS = 1000.0  # both send HEARTBEAT at 1 Hz (and at once only on a mode change)
BOOT_S = 1.0  # the arm retry (0.5 s) and the SITL's own run-to-run spread (docs)
RATE_REL = 0.01  # ATTITUDE's rate: both schedule it on the loop, exactly
SPACING_MS = 2.0  # the SITL's ATTITUDE comes 8-12 ms apart now and then (shared README)
SLOW_STREAM_HZ = 0.34  # one message more or fewer in the 3 s window
TIMEOUT_MS = 20.0  # two 10 ms samples (the last target's, the let-go's), T of the attitude rows
LEVEL_DEG = 0.1
ALT_HOLD_M = 0.1


def load_sitl(run: int = 0) -> dict[str, Any]:
    """One of the SITL's recorded runs (0: the one the rows compare with; the others are
    its repeats)."""
    doc: dict[str, Any] = json.loads(SITL_TIMING.read_text())["runs"][run]
    return doc


def sitl_runs() -> int:
    return len(json.loads(SITL_TIMING.read_text())["runs"])


@dataclass(frozen=True)
class TimingRow:
    key: str
    sitl: Any
    ours: Any
    rule: str  # the tolerance, or "explained: ..." for a row that is not held
    ok: bool  # always True for an explained row

    @property
    def held(self) -> bool:
        return not self.rule.startswith("explained")


def _get(doc: dict[str, Any], path: str) -> Any:
    node: Any = doc
    for part in path.split("/"):
        node = node.get(part) if isinstance(node, dict) else None
        if node is None:
            return None
    return node


class _Rows:
    def __init__(self, sitl: dict[str, Any], ours: dict[str, Any]) -> None:
        self.sitl, self.ours = sitl, ours
        self.out: list[TimingRow] = []

    def add(
        self, key: str, path: str, rule: str, within: Callable[[Any, Any], bool] | None
    ) -> None:
        a, b = _get(self.sitl, path), _get(self.ours, path)
        ok = True if within is None else (a is not None and b is not None and within(a, b))
        self.out.append(TimingRow(key, a, b, rule, ok))

    def value(self, key: str, sitl: Any, ours: Any, rule: str, ok: bool) -> None:
        self.out.append(TimingRow(key, sitl, ours, rule, ok))


def _abs(tol: float) -> Callable[[Any, Any], bool]:
    return lambda a, b: abs(float(b) - float(a)) <= tol


def _at_most_plus(tol: float) -> Callable[[Any, Any], bool]:
    return lambda a, b: float(b) <= float(a) + tol


def _reasons(doc: dict[str, Any]) -> dict[str, dict[str, float]]:
    got: dict[str, dict[str, float]] = doc["statustext"]["reasons"]
    return got


def _startup(r: _Rows) -> None:
    r.add("first arm in GUIDED, s after boot", "arming/first_arm_s", "within 1 s", _abs(BOOT_S))
    r.add(
        "SYS_STATUS pre-arm bit healthy, s", "arming/prearm_healthy_s",
        "explained: the SITL's bit is its 1 Hz pre-arm run's; the arm retried every "
        "0.5 s got in first (P)", None,
    )  # fmt: skip
    sitl, ours = _reasons(r.sitl), _reasons(r.ours)
    r.value(
        "pre-arm reasons in GUIDED (Arm:/PreArm:)", ", ".join(sorted(sitl)),
        ", ".join(sorted(ours)), "the same", set(ours) == set(sitl),
    )  # fmt: skip
    for reason in sorted(sitl):
        for edge in ("first_s", "last_s"):
            a, b = sitl[reason][edge], ours.get(reason, {}).get(edge)
            ok = b is not None and abs(b - a) <= BOOT_S
            r.value(f"'{reason}' {edge.split('_')[0]} seen, s", a, b, "within 1 s", ok)
    for text in ("EKF3 IMU0 initialised", "EKF3 IMU0 tilt alignment complete",
                 "EKF3 IMU0 origin set", "EKF3 IMU0 is using GPS"):  # fmt: skip
        r.add(f"'{text}', s", f"statustext/texts/{text}/first_s", "within 1 s", _abs(BOOT_S))


def _streams(r: _Rows) -> None:
    # a message that never came is not in the record: 0 Hz
    a, b = (d["default_rates_hz"].get("ATTITUDE", 0.0) for d in (r.sitl, r.ours))
    r.value("ATTITUDE by default (nothing asked), Hz", a, b, "equal (a client must ask)", a == b)
    r.add(
        "all messages by default, per s", "default_rates_hz",
        "explained: the SITL also sends PARAM_VALUE (3/s) and more STATUSTEXT at boot (D)",
        None,
    )  # fmt: skip
    for req in ("interval 100", "interval 50", "data_stream 100"):
        base = f"attitude_rates/{req}"
        r.add(f"ATTITUDE asked {req} Hz: Hz", f"{base}/hz", "within 1 %",
              lambda a, b: abs(b - a) <= RATE_REL * a)  # fmt: skip
        r.add(f"ATTITUDE asked {req} Hz: median spacing ms", f"{base}/interval_ms/median",
              "equal", lambda a, b: a == b)  # fmt: skip
        r.add(f"ATTITUDE asked {req} Hz: max spacing ms", f"{base}/interval_ms/max",
              f"at most the SITL's + {SPACING_MS:g} ms (its own jitter)",
              lambda a, b: b <= a + SPACING_MS)  # fmt: skip
    for name in ("SYS_STATUS", "GPS_RAW_INT", "EKF_STATUS_REPORT", "GLOBAL_POSITION_INT",
                 "LOCAL_POSITION_NED"):  # fmt: skip
        r.add(f"{name} as fly asks, Hz", f"attitude_rates/interval 100/others_hz/{name}",
              "within 0.34 Hz (one message in 3 s)", _abs(SLOW_STREAM_HZ))  # fmt: skip


def _acks(r: _Rows) -> None:
    lat = f"at most the SITL's + {SAMPLE_MS:g} ms"
    r.add("SET_MODE GUIDED (disarmed) to HEARTBEAT, ms", "guided_disarmed/heartbeat_ms", lat,
          _at_most_plus(SAMPLE_MS))  # fmt: skip
    r.add(
        "SET_MODE acked (of changes)", "mode_changes/SET_MODE/acked",
        "explained: 4.7 sends no ack for the SET_MODE message (ArduPilot 3f2c82d, 2024); "
        "ours answers as 4.5.7 (its banner) does; fly confirms a mode by HEARTBEAT (M)", None,
    )  # fmt: skip
    for name, path in (
        ("SET_MODE to HEARTBEAT", "mode_changes/SET_MODE/heartbeat_ms"),
        ("DO_SET_MODE to HEARTBEAT", "mode_changes/DO_SET_MODE/heartbeat_ms"),
        ("DO_SET_MODE to COMMAND_ACK", "mode_changes/DO_SET_MODE/ack_ms"),
        ("arm refused: COMMAND_ACK", "arming/refused_ack_ms"),
    ):
        r.add(f"{name}, median ms", f"{path}/median", lat, _at_most_plus(SAMPLE_MS))
        # the SITL runs in real time: a busy machine delays one now and then (docs, L)
        r.add(f"{name}, max ms", f"{path}/max", "explained: the SITL's machine's load (L)", None)
    r.add("arm accepted: COMMAND_ACK, ms", "arming/arm_ack_ms", lat, _at_most_plus(SAMPLE_MS))
    r.add(
        "arm accepted: HEARTBEAT armed, ms", "arming/arm_heartbeat_ms",
        f"at most 1 s + {SAMPLE_MS:g} ms (no HEARTBEAT at the arm: the next 1 Hz one)",
        lambda a, b: 0 <= b <= HEARTBEAT_MS + SAMPLE_MS,
    )  # fmt: skip
    r.add("NAV_TAKEOFF: COMMAND_ACK, ms", "takeoff/ack_ms", lat, _at_most_plus(SAMPLE_MS))
    r.add(
        "take-off to 9.5 m, s after the ack", "takeoff/to_9_5_m_s",
        "explained: ours ramps its altitude target at WPNAV_SPEED_UP, without the "
        "SITL's spool-up and acceleration limits; fly waits for the altitude (K)", None,
    )  # fmt: skip


def _guided_timeout(r: _Rows) -> None:
    g = "guided_timeout"
    r.add("GUID_TIMEOUT, s", f"{g}/GUID_TIMEOUT_s", "equal", lambda a, b: a == b)
    r.add("targets stop: shaped target lets go, ms after the last", f"{g}/target_lets_go_ms",
          "within 20 ms", _abs(TIMEOUT_MS))  # fmt: skip
    r.add("targets stop: roll 10 % back to level, ms", f"{g}/attitude_t10_ms", "within 20 ms",
          _abs(TIMEOUT_MS))  # fmt: skip
    r.add("targets stop: modes after", f"{g}/modes_after", "equal (GUIDED: no failsafe)",
          lambda a, b: a == b)  # fmt: skip
    r.add("targets stop: still armed", f"{g}/armed_after", "equal", lambda a, b: a == b)
    for axis in ("roll", "pitch"):
        r.add(f"targets stop: {axis} at the end, deg", f"{g}/{axis}_end_deg",
              "level: within 0.1 deg of 0", lambda a, b: abs(b) <= LEVEL_DEG)  # fmt: skip
    r.add("targets stop: yaw at the end from the held, deg", f"{g}/yaw_end_deg",
          "held: within 0.1 deg", lambda a, b: abs(b) <= LEVEL_DEG)  # fmt: skip
    r.add("targets stop: largest altitude change, m", f"{g}/alt_change_m",
          "climb rate 0: within 0.1 m", lambda a, b: b <= ALT_HOLD_M)  # fmt: skip


def timing_rows(sitl: dict[str, Any], ours: dict[str, Any]) -> list[TimingRow]:
    r = _Rows(sitl, ours)
    _startup(r)
    _streams(r)
    _acks(r)
    _guided_timeout(r)
    return r.out


def _cell(v: Any) -> str:
    if isinstance(v, float):
        return "-" if math.isnan(v) else f"{v:.4g}"
    return "-" if v is None else str(v)


def markdown(rows: list[TimingRow]) -> str:
    lines = ["| metric | SITL | ours | tolerance or explanation |", "|---|---|---|---|"]
    for row in rows:
        flag = "" if row.ok else " **(off)**"
        lines.append(f"| {row.key} | {_cell(row.sitl)} | {_cell(row.ours)} | {row.rule}{flag} |")
    return "\n".join(lines)
