"""The sweep file: what is fixed, what varies, and the points that makes.

    name: lambda-mu
    base:                      # paths relative to this file
      config: ../../config/solo.yaml      # default: the bundled one
      mission: ../solo-sine.yaml
      scenario: nominal                   # a bundled name or a file
      inner_loop: arducopter              # or paper
      set: {config.fly.settle_s: 0.5}     # fixed overrides, keys as the axes'
    axes:                      # the grid is their product
      - {key: config.arducopter.lambda, values: [0.3, 0.6, 0.9]}
      - {key: config.arducopter.qfilter_hz, grid: {start: 1, stop: 4, num: 4}}
      - {key: scenario.noise.attitude_deg, random: {low: 0, high: 0.1, count: 3, seed: 1}}
    seeds: [0, 1]
    passes: 10
    record: [itae, rms, max, effort, chattering, path]
    retries: 1
    report: {x: config.arducopter.lambda, y: config.arducopter.qfilter_hz}

A key is ``config.<dotted key of solo.yaml>``, ``scenario.<dotted key of a scenario
file>`` or ``param.<ArduCopter parameter>`` (what ``solo-sitl --param`` sets: ATC_* gains
of the vehicle's own loop, SIM_* of the paper loop). Every key and every value is checked
when the file loads, by building each axis's first and last value into the config or the
scenario, so a typo is refused naming the sweep file and the axis, before anything runs.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from sitl.scenario import Scenario, load_scenario, scenario_path
from solo_ilc.config import DEFAULT_CONFIG, SoloConfig, load_config
from solo_ilc.configio import ConfigError, from_mapping, load_yaml_file, spec, to_mapping
from solo_ilc.mission import MissionLimits, MissionReference, load_mission

# What a value can be: a flag, a count, a gain, a choice, a vector of gains, or null.
Value = bool | int | float | str | tuple[float, ...] | None
Record = Literal["itae", "rms", "max", "effort", "chattering", "path"]
ALL_RECORDS: tuple[Record, ...] = ("itae", "rms", "max", "effort", "chattering", "path")
_NAMESPACES = ("config", "scenario", "param")


@dataclass(frozen=True)
class Grid:
    start: float
    stop: float
    num: int = field(metadata=spec(ge=1))
    log: bool = False  # geometric spacing (start, stop > 0)

    def values(self) -> list[Value]:
        if self.log:
            if self.start <= 0 or self.stop <= 0:
                raise ValueError("start: a log grid needs start and stop > 0")
            return [float(x) for x in np.geomspace(self.start, self.stop, self.num)]
        return [float(x) for x in np.linspace(self.start, self.stop, self.num)]


@dataclass(frozen=True)
class Draw:
    """``count`` values uniform in [low, high), from their own ``seed``."""

    low: float
    high: float
    count: int = field(metadata=spec(ge=1))
    seed: int = 0

    def values(self) -> list[Value]:
        if not self.high > self.low:
            raise ValueError(f"high: must be > low ({self.low:g}), got {self.high:g}")
        rng = np.random.default_rng(self.seed)
        return [float(x) for x in rng.uniform(self.low, self.high, self.count)]


@dataclass(frozen=True)
class Axis:
    key: str
    values: tuple[Value, ...] | None = None
    grid: Grid | None = None
    random: Draw | None = None

    def __post_init__(self) -> None:
        given = [x is not None for x in (self.values, self.grid, self.random)]
        if sum(given) != 1:
            raise ValueError("key: give exactly one of values, grid or random")
        if self.values is not None and not self.values:
            raise ValueError("values: must not be empty")
        ns = self.key.partition(".")[0]
        if ns not in _NAMESPACES or "." not in self.key:
            raise ValueError(f"key: must start with config., scenario. or param., got {self.key!r}")

    def points(self) -> list[Value]:
        if self.values is not None:
            return list(self.values)
        return self.grid.values() if self.grid is not None else self.random.values()  # type: ignore[union-attr]


@dataclass(frozen=True)
class Base:
    mission: str
    config: str | None = None
    scenario: str = "nominal"
    inner_loop: Literal["paper", "arducopter"] = "arducopter"
    set: dict[str, Value] = field(default_factory=dict)


@dataclass(frozen=True)
class ReportAxes:
    x: str | None = None  # default: the first axis
    y: str | None = None  # default: the second


@dataclass(frozen=True)
class SweepFile:
    name: str
    base: Base
    axes: tuple[Axis, ...] = ()
    seeds: tuple[int, ...] = (0,)
    passes: int = field(default=10, metadata=spec(ge=1, le=1000))
    record: tuple[Record, ...] = ALL_RECORDS
    retries: int = field(default=1, metadata=spec(ge=0, le=10))
    report: ReportAxes = field(default_factory=ReportAxes)

    def __post_init__(self) -> None:
        keys = [a.key for a in self.axes]
        if len(set(keys)) != len(keys):
            raise ValueError("axes: a key appears twice")
        if not self.seeds:
            raise ValueError("seeds: must not be empty")
        for name, k in (("report.x", self.report.x), ("report.y", self.report.y)):
            if k is not None and k not in keys:
                raise ValueError(f"{name}: {k!r} is not one of the axes")


@dataclass(frozen=True)
class Point:
    """One run: a setting of every axis, and a seed; ``context`` is the digest of what
    every point shares (base, passes, record), so a result flown under another base is
    not taken for this point's when a sweep directory is resumed."""

    settings: tuple[tuple[str, Value], ...]
    seed: int
    context: str = ""

    @property
    def id(self) -> str:
        text = json.dumps([list(self.settings), self.seed, self.context], sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class Sweep:
    """A loaded, checked sweep file and everything its points share."""

    file: Path
    spec: SweepFile
    config: SoloConfig
    scenario: Scenario
    scenario_file: Path
    mission_file: Path

    def points(self) -> list[Point]:
        values = [a.points() for a in self.spec.axes]
        keys = [a.key for a in self.spec.axes]
        sf = self.spec
        shared = json.dumps([to_mapping(sf.base), sf.passes, list(sf.record)], sort_keys=True)
        context = hashlib.sha256(shared.encode()).hexdigest()[:16]
        out = []
        for combo in itertools.product(*values):
            for seed in sf.seeds:
                out.append(Point(tuple(zip(keys, combo, strict=True)), seed, context))
        return out

    def setup(self, point: Point) -> tuple[SoloConfig, Scenario, dict[str, float]]:
        """The config, the scenario and the simulator parameters of ``point``."""
        overrides = {**self.spec.base.set, **dict(point.settings)}
        return apply(self.file, self.config, self.scenario, overrides)

    def mission(self, cfg: SoloConfig) -> MissionReference:
        return load_mission(self.mission_file, cfg.controller.dt, MissionLimits.unchecked(89.0))


def _set_dotted(data: dict[str, Any], dotted: str, value: Value) -> None:
    *parents, leaf = dotted.split(".")
    node = data
    for p in parents:
        nxt = node.get(p)
        if nxt is None:
            nxt = node[p] = {}
        if not isinstance(nxt, dict):
            raise KeyError(p)
        node = nxt
    node[leaf] = list(value) if isinstance(value, tuple) else value


def apply(
    file: Path, cfg: SoloConfig, scenario: Scenario, overrides: Mapping[str, Value]
) -> tuple[SoloConfig, Scenario, dict[str, float]]:
    """``overrides`` (namespaced keys) on the base; ConfigError naming ``file`` and the key."""
    c_map: dict[str, Any] = copy.deepcopy(to_mapping(cfg))
    s_map: dict[str, Any] = copy.deepcopy(to_mapping(scenario))
    params: dict[str, float] = {}
    for key, value in overrides.items():
        ns, _, rest = key.partition(".")
        if ns == "param":
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ConfigError(file, key, f"a parameter must be a number, got {value!r}")
            params[rest] = float(value)
            continue
        try:
            _set_dotted(c_map if ns == "config" else s_map, rest, value)
        except KeyError as exc:
            raise ConfigError(file, key, f"{exc.args[0]!r} is not a section") from None
    try:
        new_cfg = from_mapping(SoloConfig, c_map, file=file)
        new_scen = from_mapping(Scenario, s_map, file=file)
    except ConfigError as exc:
        ns = "config" if exc.key in _flat_keys(c_map) else "scenario"
        raise ConfigError(file, f"{ns}.{exc.key}", exc.message) from None
    return new_cfg, new_scen, params


def _flat_keys(data: Any, prefix: str = "") -> set[str]:
    if not isinstance(data, dict):
        return {prefix}
    out = {prefix} if prefix else set()
    for k, v in data.items():
        out |= _flat_keys(v, f"{prefix}.{k}" if prefix else str(k))
    return out


def load_sweep(path: str | Path) -> Sweep:
    """Load and check a sweep file; raises ConfigError naming the file and the key."""
    path = Path(path)
    sf = from_mapping(SweepFile, load_yaml_file(path), file=path)
    here = path.parent
    cfg_file = DEFAULT_CONFIG if sf.base.config is None else here / sf.base.config
    cfg = load_config(cfg_file)
    scen = sf.base.scenario
    scen_file = scenario_path(here / scen if scen.endswith((".yaml", ".yml")) else scen)
    scenario = load_scenario(scen_file)
    mission_file = here / sf.base.mission
    if not mission_file.exists():
        raise ConfigError(path, "base.mission", f"no such file {mission_file}")
    sweep = Sweep(path, sf, cfg, scenario, scen_file, mission_file)
    apply(path, cfg, scenario, sf.base.set)
    for i, axis in enumerate(sf.axes):
        try:
            values = axis.points()
        except ValueError as exc:
            raise ConfigError(path, f"axes[{i}]", str(exc)) from None
        for v in (values[0], values[-1]):
            try:
                apply(path, cfg, scenario, {**sf.base.set, axis.key: v})
            except ConfigError as exc:
                raise ConfigError(path, f"axes[{i}] ({exc.key})", exc.message) from None
    sweep.mission(cfg)  # the mission parses
    return sweep
