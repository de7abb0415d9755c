"""The stream rows' measurements (``timing``): what comes when nothing is asked for, and
what ATTITUDE and fly's other streams arrive at when asked as fly asks."""

from __future__ import annotations

import itertools
from typing import Any

from sitl.conformance.mavclient import Client, M, summary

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
        out["interval_ms"] = summary([float(g) for g in gaps])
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
    # the GUID_TIMEOUT let-go is read off it: at 100 Hz to the ATTITUDE's 10 ms
    c.message_interval("ATTITUDE_TARGET", 100.0)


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
