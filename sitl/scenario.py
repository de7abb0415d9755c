"""Scenarios: what the simulated world does to the vehicle, selectable by name.

A scenario is ``config/scenarios/NAME.yaml`` (or any path), loaded into the frozen
dataclasses below with ``solo_ilc.configio.from_mapping``, so a mistyped key is refused
with the file and the dotted key. Times marked "pass" count from the ``ILC_PASS`` marker
of docs/link.md; the pass index and the seed make non-repeating effects (gusts) differ
from pass to pass and repeat exactly from run to run.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from solo_ilc.config import REPO_ROOT
from solo_ilc.configio import ConfigError, from_mapping, load_yaml_file, spec

Vec3 = tuple[float, float, float]
SCENARIO_DIR = REPO_ROOT / "config" / "scenarios"
InnerLoopName = Literal["paper", "arducopter"]
FirmwareName = Literal["4.x", "solo-3.3"]


@dataclass(frozen=True)
class HomeConfig:
    """Where the vehicle boots: its EKF origin and first home."""

    lat: float = field(default=-35.363261, metadata=spec(ge=-90, le=90, doc="deg"))
    lon: float = field(default=149.165230, metadata=spec(ge=-180, le=180, doc="deg"))
    alt: float = field(default=584.0, metadata=spec(doc="m above mean sea level"))
    heading: float = field(default=0.0, metadata=spec(ge=-360, le=360, doc="initial yaw, deg"))


@dataclass(frozen=True)
class AirframeConfig:
    """How the simulated airframe differs from config/solo.yaml, which the controller uses."""

    inertia_mismatch: Vec3 = field(
        default=(1.0, 1.0, 1.0),
        metadata=spec(
            gt=0,
            doc="I_hat / I seen by a controller configured with Table 1: the simulated "
            "inertia is Table 1 divided by this (the paper's eq. (64) is 1.2)",
        ),
    )
    drag: float = field(default=0.25, metadata=spec(ge=0, doc="linear drag, 1/s"))
    paper_torque_limit: bool = field(
        default=False,
        metadata=spec(
            doc="saturate the paper PID's torque to the motors' limits (the paper's "
            "simulation has none; saturation breaks the cascade equations)"
        ),
    )


@dataclass(frozen=True)
class StepDisturbance:
    """A constant torque from ``start`` (to ``end``) of pass time, eq. (63)."""

    torque: Vec3 = field(metadata=spec(doc="N m per axis"))
    start: float = field(default=0.0, metadata=spec(ge=0, doc="s of pass time"))
    end: float | None = field(default=None, metadata=spec(gt=0, doc="s of pass time"))

    def __post_init__(self) -> None:
        if self.end is not None and self.end <= self.start:
            raise ValueError("end: must be after start")


@dataclass(frozen=True)
class GustConfig:
    """A torque gust during passes: first-order filtered white noise, a new draw each pass."""

    torque_std: Vec3 = field(metadata=spec(ge=0, doc="N m, stationary standard deviation"))
    tau: float = field(default=0.5, metadata=spec(gt=0, doc="correlation time, s"))


@dataclass(frozen=True)
class WindConfig:
    """The air the vehicle flies in (drag acts on the airspeed): a steady wind, a field
    that varies over the ground and is the same at the same place every pass (what path
    learning can learn), and gusts that differ every pass (what it cannot)."""

    mean: Vec3 = field(default=(0.0, 0.0, 0.0), metadata=spec(doc="m/s north, east, down"))
    field_amplitude: float = field(
        default=0.0, metadata=spec(ge=0, le=20, doc="m/s, horizontal, varying with position")
    )
    field_wavelength: float = field(default=30.0, metadata=spec(gt=0, doc="m"))
    gust_std: float = field(
        default=0.0, metadata=spec(ge=0, le=20, doc="m/s per horizontal axis, stationary")
    )
    gust_tau: float = field(default=2.0, metadata=spec(gt=0, doc="correlation time, s"))


@dataclass(frozen=True)
class NoiseConfig:
    """Sensor noise: the vehicle's own loops and its telemetry see the same measurement."""

    attitude_deg: float | Vec3 = field(
        default=0.0, metadata=spec(ge=0, doc="std per angle, or [roll, pitch, yaw]")
    )
    rate_dps: float | Vec3 = field(
        default=0.0, metadata=spec(ge=0, doc="std per rate, deg/s, or [roll, pitch, yaw]")
    )
    position_m: float = field(default=0.0, metadata=spec(ge=0, doc="std per axis"))
    velocity_ms: float = field(default=0.0, metadata=spec(ge=0, doc="std per axis"))


@dataclass(frozen=True)
class BlackoutConfig:
    """Every frame in both directions lost for ``duration`` s from ``start``."""

    start: float = field(metadata=spec(ge=0, doc="s"))
    duration: float = field(metadata=spec(gt=0, doc="s"))
    clock: Literal["pass", "boot"] = "pass"


@dataclass(frozen=True)
class LatencyConfig:
    """A latency that varies with time, frames kept in order: a Wi-Fi link (a Solo's
    ground link is UDP through the controller's Wi-Fi). It wanders between ``min_ms`` and
    ``max_ms``, heading linearly for a new value every ``change_s``; a stall
    (retransmissions) starts a slot with ``burst_pct`` chance and holds every frame until
    ``burst_ms`` into it, after which they come together, in order."""

    min_ms: float = field(default=5.0, metadata=spec(ge=0, le=10000))
    max_ms: float = field(default=40.0, metadata=spec(ge=0, le=10000))
    change_s: float = field(default=0.2, metadata=spec(gt=0, le=60, doc="s per new value"))
    burst_pct: float = field(default=0.0, metadata=spec(ge=0, le=100, doc="per change_s"))
    burst_ms: float = field(default=30.0, metadata=spec(gt=0, le=10000))

    def __post_init__(self) -> None:
        if self.max_ms < self.min_ms:
            raise ValueError("max_ms: must be at least min_ms")
        if self.burst_ms > 1000.0 * self.change_s:
            raise ValueError("burst_ms: a stall must fit in its change_s slot")


@dataclass(frozen=True)
class FaultConfig:
    """Link faults, decided per frame from the seed (see sitl.faults)."""

    direction: Literal["both", "in", "out"] = "both"
    drop_pct: float = field(default=0.0, metadata=spec(ge=0, le=100))
    delay_ms: float = field(default=0.0, metadata=spec(ge=0, le=10000))
    jitter_ms: float = field(default=0.0, metadata=spec(ge=0, le=10000))
    duplicate_pct: float = field(default=0.0, metadata=spec(ge=0, le=100))
    reorder_pct: float = field(default=0.0, metadata=spec(ge=0, le=100))
    reorder_ms: float = field(
        default=20.0, metadata=spec(gt=0, le=10000, doc="how far a reordered frame is held back")
    )
    corrupt_pct: float = field(default=0.0, metadata=spec(ge=0, le=100))
    messages: tuple[str, ...] = field(
        default=(), metadata=spec(doc="message names affected; empty = all")
    )
    blackout: BlackoutConfig | None = None
    # in order, varying with time (Wi-Fi), beside the independent per-frame delay_ms + jitter
    latency: LatencyConfig | None = None

    def __post_init__(self) -> None:
        if self.latency is not None and (self.jitter_ms or self.reorder_pct):
            raise ValueError(
                "latency: keeps frames in order; jitter_ms and reorder_pct (which reorder "
                "them) must be 0 beside it"
            )

    @property
    def active(self) -> bool:
        return (
            self.blackout is not None
            or self.latency is not None
            or any(
                v > 0
                for v in (
                    self.drop_pct,
                    self.delay_ms,
                    self.jitter_ms,
                    self.duplicate_pct,
                    self.reorder_pct,
                    self.corrupt_pct,
                )
            )
        )


@dataclass(frozen=True)
class BootConfig:
    """ArduCopter's start-up (sitl.vehicle.boot): arming is refused until it is over."""

    ready_s: float = field(
        default=0.0,
        metadata=spec(
            ge=0,
            le=600,
            doc="s of vehicle time from boot until the EKF uses GPS (ArduCopter 4.7's "
            "SITL: 41.6 s; home is set at 0.48 of it); 0: ready at once",
        ),
    )
    throttle_high: bool = field(
        default=False, metadata=spec(doc="the pilot holds the throttle up: arming is refused")
    )
    safety_switch: bool = field(
        default=False,
        metadata=spec(doc="the hardware safety switch was never pushed: pre-arm fails"),
    )


@dataclass(frozen=True)
class Scenario:
    """One simulated world. ``params`` override parameter defaults (ArduCopter names)."""

    description: str = ""
    inner_loop: InnerLoopName = "arducopter"
    firmware: FirmwareName = "4.x"
    home: HomeConfig = field(default_factory=HomeConfig)
    airframe: AirframeConfig = field(default_factory=AirframeConfig)
    disturbance: StepDisturbance | None = None
    gusts: GustConfig | None = None
    wind: WindConfig | None = None
    noise: NoiseConfig = field(default_factory=NoiseConfig)
    faults: FaultConfig = field(default_factory=FaultConfig)
    boot: BootConfig = field(default_factory=BootConfig)
    params: dict[str, float] = field(default_factory=dict)


def scenario_names() -> list[str]:
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.yaml"))


def scenario_path(name_or_path: str | Path) -> Path:
    """A bundled scenario by name, or a YAML file by path."""
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml") or p.exists():
        return p
    candidate = SCENARIO_DIR / f"{name_or_path}.yaml"
    if not candidate.exists():
        known = ", ".join(scenario_names())
        raise ConfigError(candidate, "", f"no scenario named {name_or_path!r} (known: {known})")
    return candidate


def load_scenario(name_or_path: str | Path) -> Scenario:
    path = scenario_path(name_or_path)
    return from_mapping(Scenario, load_yaml_file(path), file=path)
