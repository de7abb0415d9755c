"""Everything the link sees, into the open pass log: every frame in and out (decoded and
raw, in wire order, including frames the codec refused), the link's events, and the
vehicle's position for the log's Foxglove scene (``IterationLogWriter.position``,
``location``).

One ``Recorder`` per run, attached to the vehicle once; ``open(writer)`` points it at the
log of the pass being flown (the reset before it included), ``close()`` detaches. The
tap runs after the hot path (``Vehicle._pump``), so a log flush never delays a target.
Log time is vehicle time, so lockstep runs plot on the vehicle's timeline.
"""

from __future__ import annotations

from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from solo_ilc.link.codec import Frame
from solo_ilc.link.events import (
    ArmedChanged,
    Event,
    GlobalPositionReceived,
    LinkWarning,
    LocalPositionReceived,
    ModeChanged,
    RateOverridden,
    RateRestored,
    StatusTextReceived,
    VehicleLost,
    VehicleRebooted,
    VehicleRegained,
)
from solo_ilc.link.vehicle import Vehicle
from solo_ilc.log import IterationLogWriter


def event_record(ev: Event) -> tuple[str, str, dict[str, Any]] | None:
    """(kind, message, data) for the log's /ilc/event channel, or None: not logged."""
    if isinstance(ev, ModeChanged):
        return "mode_change", f"mode {ev.previous} -> {ev.mode}", {"mode": ev.mode}
    if isinstance(ev, ArmedChanged):
        return ("armed", "armed", {}) if ev.armed else ("disarmed", "disarmed", {})
    if isinstance(ev, VehicleLost):
        return "link_lost", f"no heartbeat for {ev.silent_s:.2f} s", {"silent_s": ev.silent_s}
    if isinstance(ev, VehicleRegained):
        return "link_restored", f"heartbeat again after {ev.silent_s:.2f} s", {}
    if isinstance(ev, VehicleRebooted):
        return "warning", f"vehicle rebooted (time_boot_ms {ev.time_boot_ms})", {}
    if isinstance(ev, RateOverridden):
        return (
            "rate",
            f"{ev.message} arrives at {ev.measured_hz:.1f} Hz, asked {ev.requested_hz:g} Hz",
            {"stream": ev.message, "measured_hz": ev.measured_hz, "requested_hz": ev.requested_hz},
        )
    if isinstance(ev, RateRestored):
        return "rate", f"{ev.message} back at {ev.measured_hz:.1f} Hz", {"stream": ev.message}
    if isinstance(ev, LinkWarning):
        return "warning", ev.text, {"warning": ev.kind}
    if isinstance(ev, StatusTextReceived):
        return "info", f"vehicle says: {ev.text}", {"severity": ev.severity}
    return None


class Recorder:
    """The link calls it inside its read callback, where an exception would take the
    transport down: a failure to log is kept (``error``) and logging of that pass stops,
    the flight goes on (the runner reports it when the pass ends)."""

    def __init__(self, vehicle: Vehicle) -> None:
        self.vehicle = vehicle
        self.writer: IterationLogWriter | None = None
        self.frames = 0
        self.error: str | None = None
        vehicle.add_frame_tap(self._frame)
        vehicle.add_listener(self._event)

    def open(self, writer: IterationLogWriter) -> None:
        self.writer = writer
        self.error = None

    def close(self) -> None:
        self.writer = None

    def now(self) -> float:
        return max(0.0, self.vehicle.link_time())

    def _frame(self, frame: Frame) -> None:
        w = self.writer
        if w is None:
            return
        try:
            self._log_frame(w, frame)
        except Exception as exc:
            self._failed(exc)

    def _failed(self, exc: Exception) -> None:
        self.error = f"logging stopped: {type(exc).__name__}: {exc}"
        self.writer = None

    def _log_frame(self, w: IterationLogWriter, frame: Frame) -> None:
        msg = frame.message
        if msg is None:  # refused by the codec: kept as BAD_DATA with its bytes and reason
            msg = mavlink2.MAVLink_bad_data(bytearray(frame.raw), frame.refused or "refused")
        t = max(0.0, self.vehicle.session.link_time(frame.wall_time))
        w.mavlink("in" if frame.direction == "rx" else "out", msg, t)
        self.frames += 1

    def _event(self, ev: Event) -> None:
        w = self.writer
        if w is None:
            return
        try:
            if isinstance(ev, LocalPositionReceived):
                s = ev.sample
                w.position((s.x, s.y, s.z), s.time_boot_ms / 1000.0)
            elif isinstance(ev, GlobalPositionReceived):
                g = ev.sample
                w.location(g.lat, g.lon, g.alt, g.time_boot_ms / 1000.0)
            elif (rec := event_record(ev)) is not None:
                kind, message, data = rec
                w.event(kind, message, self.now(), **data)
        except Exception as exc:
            self._failed(exc)
