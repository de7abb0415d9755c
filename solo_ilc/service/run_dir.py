"""A run's directory: ``run.json`` (what the run is for), the feedforward store and the logs.

``run.json`` is written once, atomically, when the run's first pass is about to fly:
the mission (file, sha256, the reference digest after the yaw anchor), the heading the
run is anchored to, the inner loop and its model, the controller digest, and the config
sections that shape learning. Resuming a run (``fly --run DIR`` again) reads it back and
refuses to continue when the mission, the sample time, the learning config, the inner loop
or its model differ, naming each difference: a feedforward learned for one setup is noise
for another. Everything else (reset tolerances, timeouts) may change between sessions.
"""

from __future__ import annotations

import datetime
import json
import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from solo_ilc.configio import ConfigError, to_mapping
from solo_ilc.log.atomic import atomic_write

MANIFEST = "run.json"
FORMAT = "solo-ilc run v1"
# The config sections a feedforward depends on (the rest may change between sessions).
LEARNING_SECTIONS = ("vehicle", "inner_loop", "controller", "arducopter", "path")


class RunDirError(ConfigError):
    """A run directory that cannot be used for this run; ``str()`` names what differs."""


@dataclass(frozen=True)
class RunManifest:
    mission_name: str
    mission_file: str
    mission_sha256: str
    reference_sha256: str  # after anchoring the heading
    yaw0: float  # rad: the heading a relative-yaw mission is anchored to
    dt: float
    inner_loop: str  # "paper" | "arducopter"
    model: Mapping[str, Any]  # {"kind": class name, "params": fields}
    controller_sha256: str
    learning_config: Mapping[str, Any]
    created_utc: str = ""

    def to_json(self) -> bytes:
        doc = {"format": FORMAT, **to_mapping(self)}
        return (json.dumps(doc, indent=1, sort_keys=True, allow_nan=False) + "\n").encode()

    @classmethod
    def from_json(cls, data: bytes, path: Path) -> RunManifest:
        try:
            doc = json.loads(data)
            if doc.pop("format") != FORMAT:
                raise ValueError(f"not a {FORMAT!r} manifest")
            return cls(**doc)
        except (ValueError, KeyError, TypeError) as exc:
            raise RunDirError(path, "", f"unreadable run manifest: {exc}") from exc


def learning_config(config_mapping: Mapping[str, Any]) -> dict[str, Any]:
    return {k: config_mapping[k] for k in LEARNING_SECTIONS if k in config_mapping}


def load_manifest(run_dir: Path) -> RunManifest | None:
    p = run_dir / MANIFEST
    try:
        data = p.read_bytes()
    except FileNotFoundError:
        return None
    except OSError as exc:
        raise RunDirError(p, "", f"cannot read: {exc.strerror or exc}") from exc
    return RunManifest.from_json(data, p)


def create_manifest(run_dir: Path, manifest: RunManifest) -> Path:
    stamp = datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")
    m = RunManifest(**{**to_mapping(manifest), "created_utc": stamp})
    return atomic_write(run_dir / MANIFEST, m.to_json())


def _flat(prefix: str, v: Any) -> Iterator[tuple[str, Any]]:
    if isinstance(v, Mapping):
        for k in sorted(v):
            yield from _flat(f"{prefix}.{k}" if prefix else str(k), v[k])
    else:
        yield prefix, v


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, float | int) and isinstance(b, float | int):
        return math.isclose(float(a), float(b), rel_tol=1e-12, abs_tol=0.0)
    if isinstance(a, list | tuple) and isinstance(b, list | tuple):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    return bool(a == b)


def mapping_differences(label: str, stored: Mapping[str, Any], now: Mapping[str, Any]) -> list[str]:
    """'label.key: run has X, now Y' for every leaf that differs."""
    a, b = dict(_flat("", stored)), dict(_flat("", now))
    out = []
    for key in sorted(set(a) | set(b)):
        if key not in a:
            out.append(f"{label}.{key}: not in the run, now {b[key]!r}")
        elif key not in b:
            out.append(f"{label}.{key}: run has {a[key]!r}, now absent")
        elif not _same(a[key], b[key]):
            out.append(f"{label}.{key}: run has {a[key]!r}, now {b[key]!r}")
    return out


def check_mission(stored: RunManifest, name: str, file: str, sha256: str, dt: float) -> list[str]:
    out = []
    if stored.mission_sha256 != sha256:
        out.append(
            f"mission: the run flies {stored.mission_name} ({Path(stored.mission_file).name}, "
            f"sha256 {stored.mission_sha256[:12]}...), this is {name} ({Path(file).name}, "
            f"sha256 {sha256[:12]}...)"
        )
    if not math.isclose(stored.dt, dt, rel_tol=1e-12):
        out.append(f"controller.dt: run has {stored.dt:g} s, now {dt:g} s")
    return out


def refuse(run_dir: Path, differences: list[str]) -> None:
    if differences:
        raise RunDirError(
            run_dir / MANIFEST,
            "",
            "this run was made for another setup; start a new run (--run NEW_DIR) or restore "
            "it: " + "; ".join(differences),
        )
