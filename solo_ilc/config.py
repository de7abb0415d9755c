"""The vehicle and controller configuration (``config/solo.yaml``), validated at load.

Sections: ``vehicle`` (the paper's Table 1 plus the Solo's motor limits), ``inner_loop``
(the gains of the PID of eq. (53) — the paper gives none, so ours are documented in the
YAML), ``controller`` (Table 2 and the sample time). Theorem 1's conditions and the extra
ones the proof leaves out are checked here, once, so nothing downstream has to.

The service's sections (``link``, ``safety``, ``preflight``, ``fly``, ``arducopter``) are
defined by the link and the service (``solo_ilc.link.config``, ``solo_ilc.service.settings``)
and are optional: a file without them gets their defaults.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path

from solo_ilc.configio import from_mapping, load_yaml_file, spec
from solo_ilc.control.path_learning import PathLearningConfig
from solo_ilc.link.config import LinkConfig
from solo_ilc.service.settings import (
    ArduCopterProfile,
    FlyConfig,
    PreflightConfig,
    SafetyConfig,
)

Vec3 = tuple[float, float, float]

REPO_ROOT = Path(__file__).resolve().parent.parent
DEFAULT_CONFIG = REPO_ROOT / "config" / "solo.yaml"


@dataclass(frozen=True)
class VehicleConfig:
    """Table 1 of the paper and the actuator limits of a 3DR Solo."""

    mass: float = field(metadata=spec(gt=0, doc="kg"))
    arm_length: float = field(metadata=spec(gt=0, doc="m, rotor to CoG (l)"))
    gravity: float = field(metadata=spec(gt=0, doc="m/s^2"))
    inertia: Vec3 = field(metadata=spec(gt=0, doc="Ixx, Iyy, Izz in kg m^2"))
    motor_max_thrust: float = field(metadata=spec(gt=0, doc="N per motor at full throttle"))
    yaw_moment_coefficient: float = field(
        metadata=spec(gt=0, doc="beta of eq. (32), m: yaw torque per newton of thrust")
    )

    def __post_init__(self) -> None:
        if self.hover_thrust_per_motor >= self.motor_max_thrust:
            raise ValueError("motor_max_thrust: cannot hover: mass * gravity / 4 exceeds it")

    @property
    def hover_thrust_per_motor(self) -> float:
        return self.mass * self.gravity / 4.0

    def torque_limits(self) -> Vec3:
        """Largest body torque the motors can make while still carrying the vehicle's weight.

        Differential thrust delta on an opposed pair keeps the collective at hover, so
        delta <= min(F_max - F_hover, F_hover); eq. (32) then gives roll and pitch
        l * 2 delta and yaw beta * 4 delta.
        """
        hover = self.hover_thrust_per_motor
        delta = min(self.motor_max_thrust - hover, hover)
        rp = 2.0 * self.arm_length * delta
        return (rp, rp, 4.0 * self.yaw_moment_coefficient * delta)


@dataclass(frozen=True)
class PidConfig:
    """Gains of the inner-loop PID, eq. (53), per axis (roll, pitch, yaw)."""

    kp: Vec3 = field(metadata=spec(ge=0))
    ki: Vec3 = field(metadata=spec(ge=0))
    kd: Vec3 = field(metadata=spec(ge=0))

    def __post_init__(self) -> None:
        if any(p + d <= 0 for p, d in zip(self.kp, self.kd, strict=True)):
            raise ValueError("kp: kp + kd must be positive on every axis (D of eq. (56) > 0)")


@dataclass(frozen=True)
class ControllerConfig:
    """Table 2 of the paper, the sample time and the learning options."""

    dt: float = field(metadata=spec(gt=0, le=0.1, doc="outer-loop sample time, s"))
    c: Vec3 = field(metadata=spec(gt=0, doc="sliding surface slope, eq. (3), 1/s"))
    mu: float = field(metadata=spec(gt=0, doc="reaching rate of eq. (9), 1/s"))
    lam: float = field(metadata=spec(gt=0, lt=2, key="lambda", doc="learning rate, eq. (60)"))
    inertia_scale: Vec3 = field(
        default=(1.0, 1.0, 1.0),
        metadata=spec(gt=0, doc="the controller's inertia estimate as a multiple of the true"),
    )
    inertia_uncertainty: float = field(
        default=0.0, metadata=spec(ge=0, lt=1, doc="relative error of the estimate to allow for")
    )
    u_ilc_limit: float = field(
        default=math.radians(30.0),
        metadata=spec(gt=0, doc="saturation of the learned term, rad per axis"),
    )
    learning_lead: int = field(
        default=0, metadata=spec(ge=0, le=50, doc="samples of phase lead in the update")
    )
    qfilter_hz: float | None = field(
        default=None, metadata=spec(gt=0, doc="zero-phase Q-filter cutoff on u_ilc, Hz")
    )

    def __post_init__(self) -> None:
        # Theorem 1: 0 < mu < 2/dt makes sigma(k+1) = (1 - mu dt) sigma(k) contract, eq. (19).
        if self.mu >= 2.0 / self.dt:
            raise ValueError(f"mu: must be < 2/dt = {2.0 / self.dt:g} (Theorem 1), got {self.mu:g}")
        # Left out of Theorem 1: e1(k+1) = (1 - c dt) e1(k) + dt sigma(k) needs |1 - c dt| < 1.
        for i, ci in enumerate(self.c):
            if ci * self.dt >= 2.0:
                raise ValueError(
                    f"c[{i}]: c dt must be < 2 for the sliding mode itself to be stable, "
                    f"got c dt = {ci * self.dt:g}"
                )
        if self.qfilter_hz is not None and self.qfilter_hz >= 0.5 / self.dt:
            raise ValueError(
                f"qfilter_hz: must be below the Nyquist rate {0.5 / self.dt:g} Hz, "
                f"got {self.qfilter_hz:g}"
            )

    def learning_gain_range(self) -> tuple[float, float]:
        """Range of lambda * I_hat / I, the per-pass contraction factor's complement."""
        lo = min(self.inertia_scale) / (1.0 + self.inertia_uncertainty)
        hi = max(self.inertia_scale) / (1.0 - self.inertia_uncertainty)
        return self.lam * lo, self.lam * hi

    def warnings(self) -> list[str]:
        out: list[str] = []
        if abs(self.lam - 1.0) < 1e-9:
            out.append(
                "controller.lambda = 1 is deadbeat learning: legal, but every pass's noise is "
                "learned in full; the paper excludes it (Theorem 1)"
            )
        lo, hi = self.learning_gain_range()
        if not (lo > 0.0 and hi < 2.0):
            out.append(
                f"controller.lambda: lambda * I_hat / I spans [{lo:.3f}, {hi:.3f}] for the "
                "configured inertia estimate and uncertainty; outside (0, 2) learning diverges "
                "on sharp components (|1 - lambda I_hat/I| >= 1)"
            )
        return out


@dataclass(frozen=True)
class SoloConfig:
    vehicle: VehicleConfig
    inner_loop: PidConfig
    controller: ControllerConfig
    link: LinkConfig = field(default_factory=LinkConfig)
    safety: SafetyConfig = field(default_factory=SafetyConfig)
    preflight: PreflightConfig = field(default_factory=PreflightConfig)
    fly: FlyConfig = field(default_factory=FlyConfig)
    arducopter: ArduCopterProfile = field(default_factory=ArduCopterProfile)
    path: PathLearningConfig = field(default_factory=PathLearningConfig)

    def __post_init__(self) -> None:
        c = self.arducopter_controller()  # the profile's overrides must make a valid controller
        try:
            self.arducopter.check_still_axes(c.lam, c.qfilter_hz)
        except ValueError as exc:
            raise ValueError(f"arducopter.{exc}") from exc

    def arducopter_controller(self) -> ControllerConfig:
        """``controller`` with the ``arducopter`` profile's overrides, checked the same way."""
        try:
            return dataclasses.replace(self.controller, **self.arducopter.overrides())
        except ValueError as exc:
            raise ValueError(f"arducopter.{exc}") from exc

    @property
    def inertia_estimate(self) -> Vec3:
        i, s = self.vehicle.inertia, self.controller.inertia_scale
        return (i[0] * s[0], i[1] * s[1], i[2] * s[2])

    def warnings(self) -> list[str]:
        return self.controller.warnings()


def load_config(path: str | Path = DEFAULT_CONFIG) -> SoloConfig:
    """Load and validate a solo.yaml; raises ConfigError naming the file and key."""
    return from_mapping(SoloConfig, load_yaml_file(path), file=path)
