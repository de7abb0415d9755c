"""Before anything flies: who the vehicle is, what its firmware can do, its attitude loop,
the streams a pass needs, measured, and those that say whether it is ready to arm
(waited for in ``service.readiness``).

Every refusal here happens on the ground (or before the first pass, if already airborne)
and says why: a vehicle that is not an ArduCopter quad, firmware that cannot take attitude
targets (stock 3DR Solo 3.3: naming the capability and the firmware that has it), a
mission beyond the vehicle's limits.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from solo_ilc.config import SoloConfig
from solo_ilc.link.capabilities import Capabilities
from solo_ilc.link.errors import CapabilityMissingError, LinkError
from solo_ilc.link.streams import RateReport
from solo_ilc.link.targets import TargetLimits
from solo_ilc.link.vehicle import Vehicle
from solo_ilc.link.vehicle_status import VehicleIdentity
from solo_ilc.mission import MissionLimits

# Read besides ATTITUDE_LOOP_PARAMS and SIM_PARAMS: the mission limits (formats.md 1.3),
# the climb-rate scale of the thrust field, hover throttle (collective thrust), SIM_DT.
EXTRA_PARAMS: tuple[str, ...] = (
    "ATC_RATE_R_MAX",
    "ATC_RATE_P_MAX",
    "ATC_RATE_Y_MAX",
    "ATC_ACCEL_R_MAX",
    "ATC_ACCEL_P_MAX",
    "ATC_ACCEL_Y_MAX",
    "WPNAV_SPEED_UP",
    "WPNAV_SPEED_DN",
    "MOT_THST_HOVER",
    "SIM_DT",
)
POSITION_STREAMS = ("LOCAL_POSITION_NED", "GLOBAL_POSITION_INT")
# What the vehicle says of its readiness to arm (link.readiness); EKF_STATUS_REPORT only
# by message interval: REQUEST_DATA_STREAM would move SYSTEM_TIME's rate with it
STATUS_STREAMS = ("SYS_STATUS", "GPS_RAW_INT")


class PreflightError(Exception):
    """The service will not fly this vehicle (or this mission on it); the text says why."""


@dataclass(frozen=True)
class VehicleFacts:
    """What preflight learned, for the logs and the pass runner."""

    identity: VehicleIdentity
    capabilities: Capabilities
    params: dict[str, float]
    target_limits: TargetLimits
    mission_limits: MissionLimits
    attitude_rate: RateReport | None
    warnings: tuple[str, ...]

    def as_mapping(self) -> dict[str, object]:
        """JSON-ready, for the log's ``solo_ilc.vehicle`` metadata."""
        c, i = self.capabilities, self.identity
        return {
            "identity": {
                "sysid": i.sysid,
                "compid": i.compid,
                "type": i.type_name,
                "mavlink2": i.mavlink2,
            },
            "capabilities": {
                "firmware": None if c.firmware is None else str(c.firmware),
                "capability_bits": c.capability_names,
                "set_message_interval": c.set_message_interval,
                "do_set_mode": c.do_set_mode,
            },
            "parameters": dict(sorted(self.params.items())),
            "lean_limit_deg": math.degrees(self.target_limits.lean_limit),
            "thrust_is_collective": self.target_limits.thrust_is_collective,
            "attitude_hz": None if self.attitude_rate is None else self.attitude_rate.measured_hz,
            "warnings": list(self.warnings),
        }


def _lean_limit(cfg: SoloConfig) -> float | None:
    lim = cfg.safety.lean_limit_deg
    return None if lim is None else math.radians(lim)


async def preflight(
    v: Vehicle, cfg: SoloConfig, warn: Callable[[str], None] = lambda s: None
) -> VehicleFacts:
    """Identify, read, request, measure. Raises PreflightError before anything flies."""
    ident = v.identity
    assert ident is not None, "connect first (Vehicle.connect waits for the heartbeat)"
    if not ident.is_quad:
        raise PreflightError(
            f"vehicle {ident.sysid}/{ident.compid} is a {ident.type_name}, not a quadrotor: "
            "the attitude model (eqs. 29-32) and the tuning are a quad's"
        )
    caps = await v.detect_capabilities()
    try:
        caps.require_attitude_streaming()
    except CapabilityMissingError as exc:
        raise PreflightError(str(exc)) from exc
    warnings = list(caps.notes())
    params = await v.read_attitude_params(lean_limit=_lean_limit(cfg))
    params |= await v.read_params((), optional=EXTRA_PARAMS)
    limits = v.session.target_limits
    assert limits is not None  # read_attitude_params sets it
    guid_timeout = params.get("GUID_TIMEOUT", 3.0)
    if guid_timeout < 5 * cfg.controller.dt:
        warnings.append(f"GUID_TIMEOUT is {guid_timeout:g} s: a few lost samples stop the pass")
    mission_limits = MissionLimits.from_params(params)
    lean_deg = math.degrees(limits.lean_limit)
    if lean_deg < mission_limits.lean_max:
        mission_limits = MissionLimits(
            lean_deg,
            mission_limits.rate_max,
            mission_limits.accel_max,
            mission_limits.climb_max,
            mission_limits.descent_max,
        )
    for name in POSITION_STREAMS:
        await v.request_rate(name, cfg.fly.position_rate_hz)
    if cfg.fly.heartbeat_rate_hz > 0 and v.capabilities.set_message_interval:
        try:  # a disarm is told in the next heartbeat only (a mode change at once)
            await v.request_rate("HEARTBEAT", cfg.fly.heartbeat_rate_hz)
        except LinkError as exc:
            warnings.append(f"HEARTBEAT stays at the vehicle's rate: {exc}")
    status: tuple[str, ...] = STATUS_STREAMS
    if v.capabilities.set_message_interval:
        status += ("EKF_STATUS_REPORT",)
    for name in status:
        try:
            await v.request_rate(name, cfg.preflight.status_rate_hz)
        except LinkError as exc:  # the arm refusals still say why
            warnings.append(f"{name} not streamed: {exc}")
    dt = cfg.controller.dt
    await v.request_attitude(dt)
    await v.sleep(cfg.fly.rate_check_s)
    v.drain_attitude()
    rate = v.rate_report().get("ATTITUDE")
    want = 1.0 / dt
    if rate is None or rate.measured_hz < 0.5 * want:
        got = 0.0 if rate is None else rate.measured_hz
        raise PreflightError(
            f"ATTITUDE arrives at {got:.1f} Hz, asked for {want:g} Hz (controller.dt = {dt:g} s): "
            "the link or the firmware cannot carry the control rate"
        )
    if abs(rate.measured_hz - want) > cfg.link.rate_tolerance * want:
        warnings.append(
            f"ATTITUDE arrives at {rate.measured_hz:.1f} Hz, asked for {want:g} Hz: samples "
            "will be missing (gaps) or something else sets the rate (MAVProxy: --streamrate -1)"
        )
    for text in warnings:
        warn(text)
    return VehicleFacts(ident, caps, params, limits, mission_limits, rate, tuple(warnings))
