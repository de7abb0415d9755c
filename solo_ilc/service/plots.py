"""The run's picture, ``RUN/learning.png``: ITAE per axis pass by pass (log scale, the
paper's Figure 7 for this run), and the tracking error of the first and the last pass;
for a waypoint mission also the path error per pass (RMS and max, metres) beside the ITAE."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from numpy.typing import NDArray

from solo_ilc.service.progress import AXES, TableRow

COLOURS = ("tab:red", "tab:green", "tab:blue")


Track = tuple[int, NDArray[np.float64]]  # (iteration, flown position (N, 3) NED m, NaN gaps)


def learning_plot(
    rows: Sequence[TableRow],
    first: tuple[int, NDArray[np.float64]] | None,
    last: tuple[int, NDArray[np.float64]] | None,
    dt: float,
    path: Path,
    title: str,
    tracks: tuple[NDArray[np.float64], Track | None, Track | None] | None = None,
) -> Path:
    """``first``/``last``: (iteration, errors (N, 3) deg) of two completed passes;
    ``tracks``: the planned position and the first and last pass flown (waypoints)."""
    done = [r for r in rows if r.outcome == "completed"]
    with_path = [r for r in done if r.path is not None]
    if with_path:
        fig, axes = plt.subplots(2, 2, figsize=(14, 8), gridspec_kw={"width_ratios": [3, 2]})
        top, bottom = axes[0, 0], axes[1, 0]
        _path_panel(axes[0, 1], with_path)
        if tracks is None:
            axes[1, 1].axis("off")
        else:
            _track_panel(axes[1, 1], *tracks)
    else:
        fig, (top, bottom) = plt.subplots(2, 1, figsize=(9, 8))
    for i, axis in enumerate(AXES):
        js = [r.iteration for r in done]
        ys = [max(r.itae[axis], 1e-12) for r in done]
        top.semilogy(js, ys, "o-", color=COLOURS[i], label=axis)
    top.set_xlabel("pass j")
    top.set_ylabel("ITAE (deg s^2)")
    top.set_title(title)
    top.grid(True, which="both", alpha=0.3)
    top.legend()
    for trace, style in ((first, ":"), (last, "-")):
        if trace is None:
            continue
        j, e = trace
        t = np.arange(e.shape[0]) * dt
        for i, axis in enumerate(AXES):
            bottom.plot(t, e[:, i], style, color=COLOURS[i], lw=1, label=f"pass {j} {axis}")
    bottom.set_xlabel("t (s)")
    bottom.set_ylabel("tracking error e1 (deg)")
    bottom.grid(True, alpha=0.3)
    bottom.legend(ncol=2, fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _path_panel(ax: Axes, rows: Sequence[TableRow]) -> None:
    js = [r.iteration for r in rows]
    for key, style, label in (("rms_m", "o-", "RMS"), ("max_m", "s--", "max")):
        ys = [max(r.path[key], 1e-6) for r in rows]  # type: ignore[index]
        ax.semilogy(js, ys, style, color="tab:purple", label=f"horizontal {label}")
    vertical = [r.path["vertical_rms_m"] for r in rows]  # type: ignore[index]
    if max(vertical) >= 1e-3:  # a level path held to the millimetre has nothing to show
        ys = [max(v, 1e-4) for v in vertical]
        ax.semilogy(js, ys, "^:", color="tab:gray", label="vertical RMS")
    ax.set_xlabel("pass j")
    ax.set_ylabel("path error (m)")
    ax.set_title("flown path against the plan")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()


def _track_panel(
    ax: Axes, planned: NDArray[np.float64], first: Track | None, last: Track | None
) -> None:
    ax.plot(planned[:, 1], planned[:, 0], "k--", lw=1.2, label="planned")
    for track, colour in ((first, "tab:red"), (last, "tab:blue")):
        if track is not None:
            j, pos = track
            ax.plot(pos[:, 1], pos[:, 0], color=colour, lw=1, label=f"pass {j} flown")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title("ground track")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
