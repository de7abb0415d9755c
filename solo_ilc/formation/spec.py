"""The formation file: which vehicles fly the mission together, and where each flies.

    mission: figure-eight.waypoints      # relative to this file
    min_separation_m: 4.0
    vehicles:
      - name: A
        sysid: 1
        offset: {north: 0, east: -6, up: 0, heading: 0}
      - name: B
        sysid: 2
        connect: tcp:10.0.0.12:5760       # absent: the bundled simulator is started for it
        config: ../config/solo-b.yaml      # its own solo.yaml (default: fly's --config)
        simulator: {overrides: {airframe: {drag: 0.3}}}

Every member flies the formation's mission shifted by its ``offset`` (m north, east, up and
deg of heading from the formation's reference point): a rigid translation in NED, not turned
with the path, so a filming or inspection crew's spacing is the same all along the move.
The reference point is ``origin`` (lat/lon) or, without one, the mission's home; each
vehicle's own frame is placed in it from the EKF origin it reports (HOME_POSITION), so real
vehicles that armed wherever they stood share one frame. Loading refuses, naming the file
and the key, anything that does not fit: a repeated name or system id, a member of a real
fleet without ``origin`` when the mission has no home, a scenario override the simulator
would refuse.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from solo_ilc.configio import ConfigError, from_mapping, load_yaml_file, spec

_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_-]{0,31}")


@dataclass(frozen=True)
class Offset:
    """A member's slot relative to the formation's reference point."""

    north: float = field(default=0.0, metadata=spec(ge=-1000, le=1000, doc="m"))
    east: float = field(default=0.0, metadata=spec(ge=-1000, le=1000, doc="m"))
    up: float = field(default=0.0, metadata=spec(ge=-100, le=100, doc="m"))
    heading: float = field(default=0.0, metadata=spec(ge=-180, le=180, doc="deg"))

    @property
    def heading_rad(self) -> float:
        return math.radians(self.heading)


@dataclass(frozen=True)
class Origin:
    lat: float = field(metadata=spec(ge=-90, le=90, doc="deg"))
    lon: float = field(metadata=spec(ge=-180, le=180, doc="deg"))


@dataclass(frozen=True)
class MemberSimulator:
    """The bundled simulator started for a member without ``connect``: so members differ."""

    scenario: str | None = None  # None: the formation's (fly --scenario)
    inner_loop: Literal["paper", "arducopter"] | None = None
    # deep-merged into the scenario (its keys: airframe, params, noise, ...); ``home`` is
    # the member's slot on the ground, set by the formation
    overrides: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Member:
    name: str
    sysid: int = field(default=1, metadata=spec(ge=1, le=255))
    offset: Offset = field(default_factory=Offset)
    connect: str | None = None
    config: str | None = None  # its own solo.yaml, relative to the formation file
    simulator: MemberSimulator = field(default_factory=MemberSimulator)

    def __post_init__(self) -> None:
        if not _NAME.fullmatch(self.name):
            raise ValueError(
                f"name: {self.name!r} must be 1-32 letters, digits, '-' or '_' (it names "
                "the member's run directory)"
            )


@dataclass(frozen=True)
class FormationFile:
    vehicles: tuple[Member, ...]
    mission: str | None = None  # relative to this file; None: fly's --mission
    min_separation_m: float = field(default=3.0, metadata=spec(gt=0, le=1000))
    origin: Origin | None = None
    heading: float = field(
        default=0.0,
        metadata=spec(ge=-180, le=180, doc="deg: what a relative-heading mission is anchored to"),
    )

    def __post_init__(self) -> None:
        if not self.vehicles:
            raise ValueError("vehicles: a formation needs at least one vehicle")
        names = [m.name for m in self.vehicles]
        for i, m in enumerate(self.vehicles):
            if names.index(m.name) != i:
                raise ValueError(f"vehicles[{i}].name: {m.name!r} is used twice")
        ids = [(m.connect, m.sysid) for m in self.vehicles]
        for i, key in enumerate(ids):
            if ids.index(key) != i and key[0] is not None:
                raise ValueError(
                    f"vehicles[{i}].sysid: {key[1]} on {key[0]} is another member's vehicle"
                )


@dataclass(frozen=True)
class Formation:
    """A loaded formation file, its paths resolved."""

    file: Path
    spec: FormationFile
    mission: Path | None
    configs: dict[str, Path | None]  # member name: its own solo.yaml

    @property
    def members(self) -> tuple[Member, ...]:
        return self.spec.vehicles

    @property
    def min_separation_m(self) -> float:
        return self.spec.min_separation_m


def load_formation(path: str | Path) -> Formation:
    """Load and validate a formation file; ConfigError naming the file and key."""
    p = Path(path)
    data = load_yaml_file(p)
    spec_ = from_mapping(FormationFile, data, file=p)
    base = p.parent
    mission = None if spec_.mission is None else base / spec_.mission
    if mission is not None and not mission.is_file():
        raise ConfigError(p, "mission", f"{mission}: no such file")
    configs: dict[str, Path | None] = {}
    for i, m in enumerate(spec_.vehicles):
        cfg = None if m.config is None else base / m.config
        if cfg is not None and not cfg.is_file():
            raise ConfigError(p, f"vehicles[{i}].config", f"{cfg}: no such file")
        configs[m.name] = cfg
        if m.connect is None:
            _check_overrides(p, i, m.simulator)
    return Formation(p, spec_, mission, configs)


def merged_scenario(base: dict[str, Any], overrides: dict[str, Any]) -> dict[str, Any]:
    """``base`` with ``overrides`` merged in, mapping by mapping (lists and values replace)."""
    out = dict(base)
    for key, value in overrides.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = merged_scenario(out[key], value)
        else:
            out[key] = value
    return out


def _check_overrides(file: Path, i: int, sim: MemberSimulator) -> None:
    """Refuse at load what the member's simulator would refuse at start, naming this file."""
    from sitl.scenario import Scenario, scenario_path  # noqa: PLC0415 (the simulator's schema)

    where = f"vehicles[{i}].simulator.overrides"
    if "home" in sim.overrides:
        raise ConfigError(file, f"{where}.home", "set by the formation (the member's slot)")
    base = {} if sim.scenario is None else load_yaml_file(scenario_path(sim.scenario)) or {}
    from_mapping(Scenario, merged_scenario(base, sim.overrides), file=file, path=where)
