"""Parameters by name: PARAM_REQUEST_READ with retries, PARAM_SET checked against its echo.

ArduPilot does not answer a name it does not know (neither read nor set), so a missing
parameter shows up as silence after the last attempt. It answers a set with the value it
actually stored (cast to the parameter's type, or the old value when the parameter is
read-only), so the echo is compared with what we asked for after float32 rounding.
"""

from __future__ import annotations

import struct
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from solo_ilc.link.codec import MavMessage
from solo_ilc.link.errors import CommandRefusedError, LinkError
from solo_ilc.link.operations import OpContext, Operation

# The attitude loop in the way of the outer loop (DESIGN.md), the lean limit, and the
# GUIDED target semantics: everything `fly` needs before the first pass.
ATTITUDE_LOOP_PARAMS: tuple[str, ...] = (
    "ATC_ANG_RLL_P",
    "ATC_ANG_PIT_P",
    "ATC_ANG_YAW_P",
    *(f"ATC_RAT_{axis}_{term}" for axis in ("RLL", "PIT", "YAW") for term in ("P", "I", "D")),
    "ATC_INPUT_TC",
    "ANGLE_MAX",
    "GUID_TIMEOUT",
    "GUID_OPTIONS",
)
# The rest of ArduCopter's cascade (replay.param_model): the identification's step caps
# and the model a held axis falls back on; read where present.
LOOP_MODEL_PARAMS: tuple[str, ...] = (
    *(f"ATC_RAT_{axis}_{term}" for axis in ("RLL", "PIT", "YAW")
      for term in ("IMAX", "FF", "FLTT", "FLTE", "FLTD")),
    *(f"ATC_{kind}_{axis}_MAX" for kind in ("ACCEL", "RATE") for axis in "RPY"),
    "ATC_RATE_FF_ENAB",
    "SCHED_LOOP_RATE",
    "FRAME",
)  # fmt: skip
# The bundled simulator's own settings; a real vehicle has none of them.
SIM_PARAMS: tuple[str, ...] = (
    "SIM_INNER_LOOP",
    *(f"SIM_PID_{axis}_{term}" for axis in ("RLL", "PIT", "YAW") for term in ("P", "I", "D")),
)
NAME_MAX = 16
REAL32 = int(mavlink2.MAV_PARAM_TYPE_REAL32)


def float32(x: float) -> float:
    return float(struct.unpack("<f", struct.pack("<f", x))[0])


@dataclass(frozen=True)
class ParamValue:
    name: str
    value: float
    param_type: int
    index: int
    count: int


class ParamError(LinkError):
    """Parameters the vehicle did not return; ``found`` holds the ones it did."""

    def __init__(self, message: str, missing: tuple[str, ...], found: Mapping[str, ParamValue]):
        self.missing = missing
        self.found = dict(found)
        super().__init__(message)


def check_name(name: str) -> str:
    if not name or len(name) > NAME_MAX or not name.isascii():
        raise ValueError(f"parameter name {name!r} must be 1..{NAME_MAX} ASCII characters")
    return name


def param_value(msg: MavMessage) -> ParamValue:
    return ParamValue(
        str(msg.param_id),
        float(msg.param_value),
        int(msg.param_type),
        int(msg.param_index),
        int(msg.param_count),
    )


class ParamReadOp(Operation):
    """Read names; ``optional`` ones may be missing without failing the read."""

    kind = "param_read"

    def __init__(self, names: Iterable[str], optional: Iterable[str] = ()) -> None:
        super().__init__()
        self.optional = frozenset(optional)
        self._queue = [check_name(n) for n in dict.fromkeys([*names, *self.optional])]
        self._in_flight: dict[str, tuple[int, float]] = {}  # name -> (attempts, deadline)
        self._found: dict[str, ParamValue] = {}
        self._missing: list[str] = []

    def begin(self, ctx: OpContext, t: float) -> None:
        self._fill(ctx, t)
        self._update(ctx)

    def _request(self, ctx: OpContext, name: str, attempts: int, t: float) -> None:
        ctx.send(
            "PARAM_REQUEST_READ",
            target_system=ctx.target[0],
            target_component=ctx.target[1],
            param_id=name.encode("ascii"),
            param_index=-1,
        )
        self._in_flight[name] = (attempts + 1, t + ctx.config.param_timeout_s)

    def _fill(self, ctx: OpContext, t: float) -> None:
        while self._queue and len(self._in_flight) < ctx.config.params_in_flight:
            self._request(ctx, self._queue.pop(0), 0, t)

    def on_message(self, ctx: OpContext, msg: MavMessage, t: float) -> None:
        if msg.get_type() != "PARAM_VALUE":
            return
        value = param_value(msg)
        if self._in_flight.pop(value.name, None) is None:
            return
        self._found[value.name] = value
        self._fill(ctx, t)
        self._update(ctx)

    def on_timer(self, ctx: OpContext, t: float) -> None:
        for name, (attempts, deadline) in list(self._in_flight.items()):
            if deadline > t:
                continue
            if attempts < ctx.config.param_attempts:
                self._request(ctx, name, attempts, t)
            else:
                del self._in_flight[name]
                self._missing.append(name)
        self._fill(ctx, t)
        self._update(ctx)

    def _update(self, ctx: OpContext) -> None:
        if self._in_flight:
            self.deadline = min(d for _, d in self._in_flight.values())
            return
        required = tuple(n for n in self._missing if n not in self.optional)
        if required:
            attempts = ctx.config.param_attempts
            self.fail(
                ParamError(
                    f"vehicle did not return {', '.join(required)} after {attempts} "
                    "PARAM_REQUEST_READ attempt(s) each (ArduPilot ignores names it does not "
                    "have)",
                    required,
                    self._found,
                )
            )
        else:
            self.succeed(dict(self._found))


class ParamSetOp(Operation):
    kind = "param_set"

    def __init__(self, name: str, value: float, param_type: int = REAL32) -> None:
        super().__init__()
        self.name = check_name(name)
        self.value = float(value)
        self.param_type = param_type
        self._attempts = 0
        self._echo: ParamValue | None = None  # the last echo that did not match

    def begin(self, ctx: OpContext, t: float) -> None:
        self._send(ctx, t)

    def _send(self, ctx: OpContext, t: float) -> None:
        ctx.send(
            "PARAM_SET",
            target_system=ctx.target[0],
            target_component=ctx.target[1],
            param_id=self.name.encode("ascii"),
            param_value=self.value,
            param_type=self.param_type,
        )
        self._attempts += 1
        self.deadline = t + ctx.config.param_timeout_s

    def on_message(self, ctx: OpContext, msg: MavMessage, t: float) -> None:
        if msg.get_type() != "PARAM_VALUE" or str(msg.param_id) != self.name:
            return
        echo = param_value(msg)
        if float32(echo.value) == float32(self.value):
            self.succeed(echo)
            return
        # Maybe a PARAM_VALUE another GCS's list request had queued before our set: give
        # the real echo a moment before calling it a refusal.
        self._echo = echo
        assert self.deadline is not None
        self.deadline = min(self.deadline, t + ctx.config.statustext_grace_s)

    def on_timer(self, ctx: OpContext, t: float) -> None:
        what = f"set {self.name} = {self.value:g}"
        texts = ctx.statustext_since(self.started_at)
        if self._echo is not None:
            reason = f"vehicle kept {self.name} = {self._echo.value:g}"
            self.fail(CommandRefusedError(what, reason, statustext=texts))
        elif self._attempts < ctx.config.param_attempts:
            self._send(ctx, t)
        else:
            self.fail(
                ParamError(
                    f"{what}: no PARAM_VALUE echo after {self._attempts} attempt(s) (ArduPilot "
                    "ignores names it does not have)",
                    (self.name,),
                    {},
                )
            )
