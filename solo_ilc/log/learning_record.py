"""The learning setup of a pass as plain JSON, and back: what replay needs, besides the
measured states and the reference, to recompute u_ilc_{j+1} exactly as the pass runner did.

The inner-loop model is stored by class name and fields; only the classes in ``MODELS``
can be rebuilt, and the rebuilt model must give the same gain G as recorded. ``rates``
(which rates S is computed from, ``ilsmc.Rates``) came later: a record without it was
learned from the measured rates, and the digest of a "measured" setup leaves it out, so
feedforward files stored before it still fit their runs. ``axis_lambda`` and
``axis_qfilter_hz`` (the per-axis gain and Q cutoff, ``IlsmcLearner.axis_lam`` and
``axis_qfilter_hz``) and ``qfilter_edges`` came later still, the same way: absent or null,
every axis learned with ``lambda`` and ``qfilter_hz`` through a Q odd-extended at the ends,
and a setup without them digests as before. So did ``noise_gain`` (absent: false); the
S_{j-1} it reads is the S of the feedforward file the pass flew, attached to its log.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, TypeVar, get_args

import numpy as np

from solo_ilc.configio import ConfigError, from_mapping, to_mapping
from solo_ilc.control.ilsmc import IlsmcGains, Rates
from solo_ilc.control.inner_model import InnerLoopModel, PaperCascadeModel, SecondOrderLoopModel
from solo_ilc.control.iteration import IlsmcLearner
from solo_ilc.control.learning import QEdges
from solo_ilc.control.reference import Reference

T = TypeVar("T")
RATES: tuple[Rates, ...] = ("measured", "difference")
QEDGES: tuple[QEdges, ...] = get_args(QEdges)
MODELS: dict[str, type[Any]] = {
    "PaperCascadeModel": PaperCascadeModel,
    "SecondOrderLoopModel": SecondOrderLoopModel,
}


def _finite_or_none(x: float) -> float | None:
    return x if math.isfinite(x) else None


def learning_mapping(learner: IlsmcLearner) -> dict[str, Any]:
    """Everything ``IlsmcLearner.next_feedforward`` depends on, except u_ilc and the
    reference; JSON-ready (an unlimited limit is null)."""
    kind = type(learner.model).__name__
    if kind not in MODELS:
        raise ValueError(f"inner-loop model {kind} cannot be recorded (known: {sorted(MODELS)})")
    return {
        "c": list(learner.gains.c),
        "mu": learner.gains.mu,
        "lambda": learner.gains.lam,
        "model": {"kind": kind, "params": to_mapping(learner.model)},
        "model_gain": list(learner.model.gain()),
        "u_ilc_limit": _finite_or_none(learner.u_ilc_limit),
        "lead": learner.lead,
        "learn_axes": list(learner.learn_axes),
        "qfilter_hz": learner.qfilter_hz,
        "lean_limit": _finite_or_none(learner.lean_limit),
        "rates": learner.rates,
        "axis_lambda": None if learner.axis_lam is None else list(learner.axis_lam),
        "axis_qfilter_hz": None
        if learner.axis_qfilter_hz is None
        else list(learner.axis_qfilter_hz),
        "qfilter_edges": learner.qfilter_edges,
        "noise_gain": learner.noise_gain,
        "iteration": learner.iteration,
    }


def learning_gain_record(learner: IlsmcLearner, S: np.ndarray[Any, Any]) -> dict[str, float]:
    """Eq. (60)'s gain per axis in the update from S (``IlsmcLearner.learning_gains``), as
    the feedforward file's meta records it: fly and replay write the same."""
    return dict(zip(("roll", "pitch", "yaw"), learner.learning_gains(S), strict=True))


def controller_digest(learner: IlsmcLearner) -> str:
    """sha256 of the learning setup (not the iteration): a feedforward learned under one
    setup is refused under another unless the caller says otherwise."""
    m = learning_mapping(learner)
    del m["iteration"]
    if m["rates"] == "measured":
        del m["rates"]
    for key in ("axis_lambda", "axis_qfilter_hz"):
        if m[key] is None:
            del m[key]
    if m["qfilter_edges"] == "odd":
        del m["qfilter_edges"]
    if not m["noise_gain"]:
        del m["noise_gain"]
    return hashlib.sha256(json.dumps(m, sort_keys=True).encode()).hexdigest()


def _flag(v: Any, file: str | Path, key: str) -> bool:
    if not isinstance(v, bool):
        raise ConfigError(file, f"learning.{key}", f"expected true or false, got {v!r}")
    return v


def _three(v: Any, conv: Callable[[Any], T], file: str | Path, key: str) -> tuple[T, T, T]:
    if not isinstance(v, list) or len(v) != 3:
        raise ConfigError(file, f"learning.{key}", f"expected a list of 3 per axis, got {v!r}")
    return (conv(v[0]), conv(v[1]), conv(v[2]))


def model_from_mapping(m: Mapping[str, Any], file: str | Path) -> InnerLoopModel:
    kind = m.get("kind")
    cls = MODELS.get(str(kind))
    if cls is None:
        raise ConfigError(file, "learning.model.kind", f"unknown model {kind!r}")
    model: InnerLoopModel = from_mapping(cls, m.get("params"), file=file, path="learning.model")
    return model


def learner_from_mapping(
    m: Mapping[str, Any],
    reference: Reference,
    u_ilc: np.ndarray[Any, Any],
    file: str | Path,
    S_previous: np.ndarray[Any, Any] | None = None,
) -> IlsmcLearner:
    """The learner of a recorded pass, holding its u_ilc_j (and the S_{j-1} it was learned
    from, which ``noise_gain`` reads), ready for ``next_feedforward``."""
    try:
        model = model_from_mapping(m["model"], file)
        gain = tuple(float(g) for g in m["model_gain"])
        if model.gain() != gain:
            raise ConfigError(
                file,
                "learning.model_gain",
                f"the rebuilt model gives {model.gain()}, the log recorded {gain}",
            )
        c = tuple(float(x) for x in m["c"])
        axes = tuple(bool(x) for x in m["learn_axes"])
        limit, lean = m["u_ilc_limit"], m["lean_limit"]
        rates = m.get("rates", "measured")
        if rates not in RATES:
            raise ConfigError(file, "learning.rates", f"unknown rates {rates!r} (known: {RATES})")
        edges = m.get("qfilter_edges", "odd")
        if edges not in QEDGES:
            raise ConfigError(
                file, "learning.qfilter_edges", f"unknown Q-filter ends {edges!r} (known: {QEDGES})"
            )
        axis_lam, axis_q = m.get("axis_lambda"), m.get("axis_qfilter_hz")
        if axis_lam is not None:
            axis_lam = _three(axis_lam, float, file, "axis_lambda")
        if axis_q is not None:
            axis_q = _three(
                axis_q, lambda q: None if q is None else float(q), file, "axis_qfilter_hz"
            )
        return IlsmcLearner(
            gains=IlsmcGains(c=(c[0], c[1], c[2]), mu=float(m["mu"]), lam=float(m["lambda"])),
            model=model,
            reference=reference,
            u_ilc_limit=math.inf if limit is None else float(limit),
            lead=int(m["lead"]),
            learn_axes=(axes[0], axes[1], axes[2]),
            qfilter_hz=None if m["qfilter_hz"] is None else float(m["qfilter_hz"]),
            lean_limit=math.inf if lean is None else float(lean),
            rates=rates,
            axis_lam=axis_lam,
            axis_qfilter_hz=axis_q,
            qfilter_edges=edges,
            noise_gain=_flag(m.get("noise_gain", False), file, "noise_gain"),
            S_previous=S_previous,
            iteration=int(m["iteration"]),
            u_ilc=np.array(u_ilc, dtype=np.float64),
        )
    except (KeyError, TypeError, IndexError, ValueError) as exc:
        if isinstance(exc, ConfigError):
            raise
        raise ConfigError(file, "learning", f"incomplete learning record: {exc!r}") from exc
