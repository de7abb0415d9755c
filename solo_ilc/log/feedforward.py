"""The feedforward store: ``RUN/feedforward-NNNN.npz`` is the learned term u_ilc to fly on
pass NNNN (``feedforward-0000.npz`` is all zeros, eq. (60)'s u_ilc_0).

Arrays (see docs/formats.md): ``format``, ``iteration``, ``dt``, ``t`` (N), ``u_ilc``
(N, 3, rad), ``reference_sha256`` (``MissionReference.digest`` of the reference it belongs
to), ``controller_sha256`` (``learning_record.controller_digest`` of the learning setup),
``source_log`` (the pass log it was learned from, '' for pass 0), ``S`` (N, 3: the S_{j-1}
the update used, NaN where unknown; absent for pass 0), ``meta_json`` (free JSON) and, for
a run that learns its path, ``path_accel`` (N, 2: m/s^2 north, east added to the planned
acceleration) with ``path_climb`` (N: m/s added to the climb rate): one file, so the
attitude term and the path correction flown with it are written (or not) together.

Files are written atomically (``atomic``) and never replaced; loading checks every array
and refuses a file that does not fit the run's reference, naming the file and the array.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from solo_ilc.configio import ConfigError
from solo_ilc.control.reference import Reference
from solo_ilc.log.atomic import atomic_write
from solo_ilc.log.npz import npz_arrays, npz_bytes

FloatArray = NDArray[np.float64]
FORMAT = "solo-ilc feedforward v1"
_NAME = re.compile(r"^feedforward-(\d{4,})\.npz$")


class FeedforwardError(ConfigError):
    """A feedforward file was refused; ``str()`` names the file and the array."""


@dataclass(frozen=True)
class Feedforward:
    iteration: int
    dt: float
    u_ilc: FloatArray
    reference_sha256: str
    controller_sha256: str = ""
    source_log: str = ""
    S: FloatArray | None = None
    meta: Mapping[str, Any] = field(default_factory=dict)
    path_accel: FloatArray | None = None
    path_climb: FloatArray | None = None

    def __post_init__(self) -> None:
        u = np.array(self.u_ilc, dtype=np.float64)
        if u.ndim != 2 or u.shape[1] != 3 or u.shape[0] < 1:
            raise ValueError(f"u_ilc: must be (N, 3) with N >= 1, got {u.shape}")
        if not np.all(np.isfinite(u)):
            raise ValueError("u_ilc: contains non-finite values")
        if not (math.isfinite(self.dt) and self.dt > 0):
            raise ValueError(f"dt: must be positive and finite, got {self.dt}")
        if self.iteration < 0:
            raise ValueError(f"iteration: must be >= 0, got {self.iteration}")
        u.setflags(write=False)
        object.__setattr__(self, "u_ilc", u)
        if self.S is not None:
            s = np.array(self.S, dtype=np.float64)
            if s.shape != u.shape or np.any(np.isinf(s)):
                raise ValueError(f"S: must be {u.shape} with no infinities, got {s.shape}")
            s.setflags(write=False)
            object.__setattr__(self, "S", s)
        json.dumps(self.meta, allow_nan=False)  # refuse what the file could not hold
        if (self.path_accel is None) != (self.path_climb is None):
            raise ValueError("path_accel: path_accel and path_climb come together")
        for key, shape in (("path_accel", (u.shape[0], 2)), ("path_climb", (u.shape[0],))):
            a = getattr(self, key)
            if a is None:
                continue
            a = np.array(a, dtype=np.float64)
            if a.shape != shape or not np.all(np.isfinite(a)):
                raise ValueError(f"{key}: must be {shape} and finite, got {a.shape}")
            a.setflags(write=False)
            object.__setattr__(self, key, a)

    @property
    def n(self) -> int:
        return int(self.u_ilc.shape[0])

    @property
    def t(self) -> FloatArray:
        return np.arange(self.n, dtype=np.float64) * self.dt

    @classmethod
    def zeros(cls, reference: Reference, reference_sha256: str, **kw: Any) -> Feedforward:
        """u_ilc_0 = 0 for the first pass of a run."""
        return cls(0, reference.dt, np.zeros((reference.n, 3)), reference_sha256, **kw)

    def to_bytes(self) -> bytes:
        arrays: dict[str, Any] = {
            "format": np.array(FORMAT),
            "iteration": np.array(self.iteration, dtype=np.int64),
            "dt": np.array(self.dt, dtype=np.float64),
            "t": self.t,
            "u_ilc": self.u_ilc,
            "reference_sha256": np.array(self.reference_sha256),
            "controller_sha256": np.array(self.controller_sha256),
            "source_log": np.array(self.source_log),
            "meta_json": np.array(json.dumps(self.meta, sort_keys=True, allow_nan=False)),
        }
        if self.S is not None:
            arrays["S"] = self.S
        if self.path_accel is not None:
            arrays["path_accel"] = self.path_accel
            arrays["path_climb"] = self.path_climb
        return npz_bytes(arrays)

    @classmethod
    def from_bytes(cls, data: bytes, name: str | Path = "<bytes>") -> Feedforward:
        """Parse and check every array; FeedforwardError names ``name`` and the array."""
        try:
            z = npz_arrays(data)
        except ValueError as exc:
            raise FeedforwardError(name, "", str(exc)) from exc
        return _from_arrays(z, str(name))


def _from_arrays(z: Mapping[str, NDArray[Any]], name: str) -> Feedforward:
    def get(key: str, kind: str, ndim: int) -> NDArray[Any]:
        if key not in z:
            raise FeedforwardError(name, key, "array missing")
        a = z[key]
        if a.dtype.kind != kind or a.ndim != ndim:
            raise FeedforwardError(
                name, key, f"must be a {ndim}-d array of kind {kind!r}, got {a.dtype} {a.shape}"
            )
        return a

    def text(key: str) -> str:
        return str(get(key, "U", 0)[()])

    if text("format") != FORMAT:
        raise FeedforwardError(name, "format", f"expected {FORMAT!r}, got {text('format')!r}")
    u = get("u_ilc", "f", 2)
    dt = float(get("dt", "f", 0)[()])
    t = get("t", "f", 1)
    s = get("S", "f", 2) if "S" in z else None
    try:
        meta = json.loads(text("meta_json"))
    except json.JSONDecodeError as exc:
        raise FeedforwardError(name, "meta_json", f"not JSON: {exc}") from exc
    fields: dict[str, Any] = {
        "iteration": int(get("iteration", "i", 0)[()]),
        "dt": dt,
        "u_ilc": u,
        "reference_sha256": text("reference_sha256"),
        "controller_sha256": text("controller_sha256"),
        "source_log": text("source_log"),
        "S": s,
        "meta": meta,
        "path_accel": get("path_accel", "f", 2) if "path_accel" in z else None,
        "path_climb": get("path_climb", "f", 1) if "path_climb" in z else None,
    }
    try:
        ff = Feedforward(**fields)
    except ValueError as exc:  # the dataclass's own checks: "key: message"
        key, _, msg = str(exc).partition(": ")
        raise FeedforwardError(name, key, msg) from exc
    if t.shape != (ff.n,) or not np.allclose(t, ff.t, rtol=0.0, atol=1e-9 * max(1.0, ff.n * dt)):
        raise FeedforwardError(name, "t", f"must be k * dt for k = 0 .. {ff.n - 1}")
    return ff


def check_fits(
    ff: Feedforward,
    name: str | Path,
    reference: Reference | None = None,
    reference_sha256: str | None = None,
    controller_sha256: str | None = None,
) -> None:
    """Refuse a feedforward that is not for this reference (or controller), naming ``name``."""
    if reference is not None:
        if ff.n != reference.n:
            raise FeedforwardError(
                name, "u_ilc", f"has {ff.n} samples, the run's reference has {reference.n}"
            )
        if not math.isclose(ff.dt, reference.dt, rel_tol=1e-12):
            raise FeedforwardError(name, "dt", f"is {ff.dt:g} s, the run's is {reference.dt:g} s")
    if reference_sha256 is not None and ff.reference_sha256 != reference_sha256:
        raise FeedforwardError(
            name,
            "reference_sha256",
            f"was learned on reference {ff.reference_sha256[:12]}..., "
            f"this run flies {reference_sha256[:12]}... (a different mission, dt or start)",
        )
    if controller_sha256 is not None and ff.controller_sha256 != controller_sha256:
        raise FeedforwardError(
            name,
            "controller_sha256",
            f"was learned with controller {ff.controller_sha256[:12]}"
            f"..., this run uses {controller_sha256[:12]}... (gains, model or learning changed)",
        )


def feedforward_path(run_dir: str | Path, iteration: int) -> Path:
    return Path(run_dir) / f"feedforward-{iteration:04d}.npz"


def save_feedforward(run_dir: str | Path, ff: Feedforward) -> Path:
    """Store ``ff`` as ``RUN/feedforward-NNNN.npz`` atomically; an existing file is refused."""
    return atomic_write(feedforward_path(run_dir, ff.iteration), ff.to_bytes())


def write_feedforward(path: str | Path, ff: Feedforward, *, overwrite: bool = False) -> Path:
    """Store ``ff`` at any ``path`` (e.g. replay's ``--out``) atomically."""
    return atomic_write(path, ff.to_bytes(), overwrite=overwrite)


def load_feedforward(
    path: str | Path,
    reference: Reference | None = None,
    reference_sha256: str | None = None,
    controller_sha256: str | None = None,
) -> Feedforward:
    """Load and check a feedforward file (and that it fits the run, when told the run's)."""
    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise FeedforwardError(p, "", f"cannot read: {exc.strerror or exc}") from exc
    ff = Feedforward.from_bytes(data, p)
    check_fits(ff, p, reference, reference_sha256, controller_sha256)
    return ff


def latest_feedforward(
    run_dir: str | Path,
    reference: Reference | None = None,
    reference_sha256: str | None = None,
    controller_sha256: str | None = None,
) -> tuple[Path, Feedforward] | None:
    """The highest-numbered ``feedforward-NNNN.npz`` of a run, checked; None if there is none.

    Temp files of an interrupted write never match the name and are ignored. A damaged
    final file is refused, not skipped: resuming silently from an older pass would hide it.
    """
    found = sorted(
        (int(m.group(1)), p)
        for p in Path(run_dir).iterdir()
        if (m := _NAME.match(p.name)) is not None
    )
    if not found:
        return None
    number, path = found[-1]
    ff = load_feedforward(path, reference, reference_sha256, controller_sha256)
    if ff.iteration != number:
        raise FeedforwardError(path, "iteration", f"is {ff.iteration}, the name says {number}")
    return path, ff
