"""``solo-ilc replay --list LOG``: what a .bin/.tlog holds, before choosing a pass from it.

Per segment (``segments``): its span on its own clock, the modes flown in it, the attitude
and desired-attitude streams with their sample rates, the position streams, and the
windows that can be replayed: each mode stretch where both the actual and the desired
attitude are logged, at least ``MIN_WINDOW_S`` long, with the options that replay it. Over
the log: firmware and vehicle type as the log says them, the attitude loop's parameters,
and which model ``--model auto`` could fall back on (``param_model``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from solo_ilc.replay.flight import FlightLog, ModeSpan
from solo_ilc.replay.param_model import ParamsMissingError, loop_params
from solo_ilc.replay.series import Series

MIN_WINDOW_S = 1.0  # shorter stretches hold too few samples of a 3-10 Hz log to learn from
LOOP_PARAMS = ("ATC_", "STB_", "RATE_", "ANGLE_MAX", "RC_FEEL_RP", "FRAME", "SCHED_LOOP_RATE")


def _rate(s: Series) -> dict[str, Any]:
    """Samples and median rate of a (one-segment) stream."""
    step = np.diff(np.sort(s.t))
    median = float(np.median(step)) if step.size else 0.0
    return {
        "stream": s.name,
        "samples": len(s),
        "rate_hz": 1.0 / median if median > 0 else None,
        "span": None if s.span is None else list(s.span),
    }


def _window(one: FlightLog, m: ModeSpan, nth: int, of: int) -> dict[str, Any]:
    a, d = one.attitude.span, one.desired.span
    start, end = m.start, m.end
    if a is not None and d is not None:
        start, end = max(start, a[0], d[0]), min(end, a[1], d[1])
    both = (
        int(np.count_nonzero((one.attitude.t >= start) & (one.attitude.t <= end))),
        int(np.count_nonzero((one.desired.t >= start) & (one.desired.t <= end))),
    )
    why = ""
    if a is None or d is None or not start < end:
        why = "no attitude and desired attitude logged with it"
    elif min(both) < 3:
        why = f"only {both[0]} attitude and {both[1]} desired samples in it"
    elif end - start < MIN_WINDOW_S:
        why = f"{end - start:.2f} s is shorter than {MIN_WINDOW_S:g} s"
    option = f"--mode {m.name}:{nth}" if of > 1 else f"--mode {m.name}"
    return {
        "mode": m.name,
        "start": start if not why else m.start,
        "end": end if not why else m.end,
        "duration": (end - start) if not why else m.end - m.start,
        "samples": {"attitude": both[0], "desired": both[1]},
        "replayable": not why,
        "why_not": why,
        "replay_with": option,
    }


def _model(log: FlightLog) -> dict[str, Any]:
    found = {k: log.params[k] for k in sorted(log.params) if k.startswith(LOOP_PARAMS)}
    try:
        lp = loop_params(log.params, (1.0, 1.0, 1.0))
    except ParamsMissingError as exc:
        return {"found": found, "model_from_params": None, "missing": str(exc)}
    return {"found": found, "model_from_params": lp.names, "assumed": list(lp.assumed)}


def inventory(log: FlightLog) -> dict[str, Any]:
    """The listing as one JSON-able document."""
    segments = []
    nth: dict[str, int] = {}
    total = {
        name: sum(1 for m in log.modes if m.name == name) for name in {m.name for m in log.modes}
    }
    for seg in log.segments:
        one = log.only(seg.number)
        windows = []
        for m in one.modes:
            nth[m.name] = nth.get(m.name, 0) + 1
            windows.append(_window(one, m, nth[m.name], total[m.name]))
        duration = max(seg.end - seg.start, 1e-9)
        positions = []
        for name, at in log.positions.items():
            n = int(np.count_nonzero(seg.holds(at)))
            if n:
                positions.append({"stream": name, "samples": n, "rate_hz": n / duration})
        segments.append(
            seg.as_dict()
            | {
                "attitude": _rate(one.attitude),
                "desired": _rate(one.desired),
                "positions": positions,
                "modes": [m.as_dict() for m in one.modes],
                "windows": windows,
                "replay_segment_with": f"--segment {seg.number}",
            }
        )
    return {
        "path": str(log.path),
        "format": log.format,
        "size": log.size,
        "firmware": log.firmware or None,
        "vehicle": log.vehicle or None,
        "sources": dict(log.sources),
        "segments": segments,
        "attitude_loop": _model(log),
        "damage": [d.as_dict() for d in log.damage],
        "notes": list(log.notes),
    }


def _hz(r: dict[str, Any]) -> str:
    return "no samples" if r["rate_hz"] is None else f"{r['samples']} at {r['rate_hz']:.1f} Hz"


def render(doc: dict[str, Any]) -> list[str]:
    """The listing as text lines."""
    lines = [
        f"{doc['path']} ({doc['format']}, {doc['size']} bytes)",
        f"firmware: {doc['firmware'] or 'not logged'}; vehicle: {doc['vehicle'] or 'not logged'}",
        f"attitude: {doc['sources'].get('attitude', '')}",
        f"desired attitude: {doc['sources'].get('desired', '')}",
    ]
    loop = doc["attitude_loop"]
    names = ", ".join(f"{k} {v:g}" for k, v in loop["found"].items()) or "none"
    lines.append(f"attitude-loop parameters: {names}")
    if loop["model_from_params"]:
        lines.append(f"model from parameters: {loop['model_from_params']}")
    else:
        lines.append(f"model from parameters: none ({loop['missing']})")
    for s in doc["segments"]:
        lines.append(
            f"segment {s['segment']} ({s['begins']}): {s['start']:.2f} .. {s['end']:.2f} s "
            f"({s['duration']:.1f} s); {s['replay_segment_with']}"
        )
        lines.append(f"  attitude {_hz(s['attitude'])}; desired {_hz(s['desired'])}")
        pos = "; ".join(
            f"{p['stream']} {p['samples']} at {p['rate_hz']:.1f} Hz" for p in s["positions"]
        )
        lines.append(f"  position: {pos or 'none'}")
        for w in s["windows"]:
            state = w["replay_with"] if w["replayable"] else f"not replayable: {w['why_not']}"
            lines.append(
                f"  {w['mode']:<10} {w['start']:9.2f} .. {w['end']:9.2f} s "
                f"({w['duration']:7.1f} s)  {state}"
            )
    lines += [
        f"damage: {d['kind']} at bytes {d['start_byte']}..{d['end_byte']}" for d in doc["damage"]
    ]
    lines += [f"note: {n}" for n in doc["notes"]]
    return lines
