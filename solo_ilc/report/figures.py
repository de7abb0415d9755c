"""The report's PNGs (matplotlib, Agg backend: no display needed)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from solo_ilc.control.angles import wrap_pi_array
from solo_ilc.control.metrics import AXES
from solo_ilc.replay import PassTrace

DPI = 90


def _save(fig: Figure, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def pass_figure(trace: PassTrace, path: Path) -> Path:
    """One row per axis: the angle against the reference, the error, and the control
    effort (the target sent u_hat and the learned term u_ilc), in degrees against t = k dt.
    Angles are drawn about the reference (x_d + wrapped error), so yaw reads continuously."""
    t = trace.t
    nan = ~trace.valid
    fig, axs = plt.subplots(3, 3, figsize=(13, 7.5), sharex=True)
    for i, axis in enumerate(AXES):
        xd = np.degrees(trace.x_d[:, i])
        e1 = np.degrees(np.where(nan, np.nan, trace.e1[:, i]))
        target = trace.x_d[:, i] + wrap_pi_array(trace.u_hat[:, i] - trace.x_d[:, i])
        a, b, c = axs[i]
        a.plot(t, xd, "k--", lw=1, label="reference x_d")
        a.plot(t, xd + e1, "r", lw=1, label="measured x1")
        a.set_ylabel(f"{axis} (deg)")
        b.plot(t, e1, "r", lw=0.8)
        b.axhline(0.0, color="0.6", lw=0.5)
        b.set_ylabel(f"{axis} error e1 (deg)")
        c.plot(t, np.degrees(target), "b", lw=0.8, label="target u_hat")
        c.plot(t, np.degrees(trace.u_ilc[:, i]), "g", lw=1, label="learned u_ilc")
        c.set_ylabel(f"{axis} effort (deg)")
    axs[0, 0].legend(fontsize=8, loc="best")
    axs[0, 2].legend(fontsize=8, loc="best")
    axs[0, 0].set_title("tracking")
    axs[0, 1].set_title("error")
    axs[0, 2].set_title("control effort")
    for ax in axs[-1]:
        ax.set_xlabel("t (s)")
    fig.suptitle(f"{trace.label} ({trace.outcome})", fontsize=11)
    return _save(fig, path)


def itae_figure(traces: Sequence[PassTrace], path: Path) -> Path:
    """ITAE per pass and axis (the paper's Figure 7 analogue); passes that were not
    completed are drawn hollow."""
    fig, ax = plt.subplots(figsize=(8, 4.5))
    x = np.arange(len(traces))
    values = np.array([[t.tpi()["itae"][a] for a in AXES] for t in traces], dtype=np.float64)
    whole = np.array([t.outcome in ("completed", "flown") for t in traces])
    for i, (axis, colour) in enumerate(zip(AXES, ("r", "b", "g"), strict=True)):
        ax.plot(x, values[:, i], "-", color=colour, lw=1, label=axis)
        ax.plot(x[whole], values[whole, i], "o", color=colour)
        ax.plot(x[~whole], values[~whole, i], "o", mfc="none", color=colour)
    positive = values[np.isfinite(values)]
    if positive.size and np.all(positive > 0):
        ax.set_yscale("log")
    ax.set_xticks(x, [t.label for t in traces], rotation=30 if len(traces) > 6 else 0, ha="right")
    ax.set_ylabel("ITAE (deg s^2)")
    ax.set_title("ITAE per pass (hollow: not completed)")
    ax.legend()
    ax.grid(alpha=0.3)
    return _save(fig, path)


def path_figure(traces: Sequence[PassTrace], path: Path) -> Path | None:
    """The ground track (planned, the first and the last pass flown, north up) and the path
    error per pass; None when no pass has a planned path."""
    flown = [t for t in traces if t.planned is not None and t.flown is not None]
    if not flown:
        return None
    fig, (track, errors) = plt.subplots(1, 2, figsize=(13, 5.5))
    plan = flown[0].planned
    assert plan is not None
    track.plot(plan[:, 1], plan[:, 0], "k--", lw=1.2, label="planned")
    ends = [(flown[0], "tab:red")] + ([(flown[-1], "tab:blue")] if len(flown) > 1 else [])
    for t, colour in ends:
        assert t.flown is not None
        track.plot(t.flown[:, 1], t.flown[:, 0], color=colour, lw=1, label=f"{t.label} flown")
    track.set_xlabel("east (m)")
    track.set_ylabel("north (m)")
    track.set_aspect("equal", adjustable="datalim")
    track.set_title("ground track")
    track.legend(fontsize=8)
    track.grid(alpha=0.3)
    x = np.arange(len(flown))
    errs = [t.path_errors() for t in flown]
    for key, style in (("rms_m", "o-"), ("max_m", "s--"), ("vertical_rms_m", "^:")):
        ys = [np.nan if e is None else max(e.as_mapping()[key], 1e-6) for e in errs]
        errors.semilogy(x, ys, style, label=key.replace("_m", "").replace("_", " "))
    errors.set_xticks(x, [t.label for t in flown], rotation=30 if len(flown) > 6 else 0, ha="right")
    errors.set_ylabel("path error (m)")
    errors.set_title("path error per pass")
    errors.legend()
    errors.grid(alpha=0.3, which="both")
    return _save(fig, path)
