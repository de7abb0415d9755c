"""``solo-ilc sweep report DIR``: DIR/report.html with its PNGs, from DIR/results.parquet.

Over two chosen axes (the sweep file's ``report.x``/``report.y``, else its first two; a
one-axis sweep is a single row), each cell the mean over seeds and the other axes' values:

- ``final-itae.png``: the last pass's total ITAE (deg s^2, log colour scale);
- ``passes-10x.png`` / ``passes-100x.png``: the first pass whose total ITAE is 10x / 100x
  below pass 0's (blank: never within the sweep's passes);
- ``boundary.png``: per cell, whether learning contracted (every pass flown, no
  divergence, the last pass below the first) against what the identification's margin
  check predicted (ArduCopter's loop; the paper loop has no check).

- ``pareto.png``: each run's last pass, total ITAE against total effort (sum over the
  axes of the integral of |u_hat|, rad s) and against chattering (sum over the axes of
  u_hat's total variation per second, rad/s); the runs no other run beats on all three
  (lower or equal in each, lower in one) are the Pareto front, marked and listed in
  the page. Only runs that flew every pass to the end are on it: a pass cut short by a
  refusal or a divergence has less effort because it is shorter, not better.

A setting the check accepted and that did not contract is a false accept: the check said
it is safe to fly and it is not. The report lists each of them at the top in red, and the
command says so on stderr. A false refusal (refused, yet it contracted) is conservatism.
"""

from __future__ import annotations

import html
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from solo_ilc.configio import ConfigError
from solo_ilc.sweep.execute import SWEEP_META
from solo_ilc.sweep.results import AXES, read_results


@dataclass(frozen=True)
class RunVerdict:
    """One point: its settings, whether it contracted, what the check said."""

    settings: dict[str, Any]
    seed: int
    contracted: bool
    margin_ok: bool | None
    itae: list[float]  # total per pass flown
    flown: bool = False  # every pass completed (none diverged, refused or unsettled)
    effort: float | None = None  # the last pass's total effort, summed over the axes
    chattering: float | None = None  # the last pass's, summed over the axes


@dataclass(frozen=True)
class SweepReport:
    html: Path
    runs: int
    false_accepts: int
    false_refusals: int
    summary: str
    front: list[RunVerdict]  # the Pareto front of final ITAE, effort and chattering


def verdicts(rows: list[dict[str, Any]], keys: list[str]) -> list[RunVerdict]:
    by_point: dict[str, list[dict[str, Any]]] = {}
    for r in rows:
        by_point.setdefault(r["point"], []).append(r)
    out = []
    for passes in by_point.values():
        passes.sort(key=lambda r: r["pass"])
        first = passes[0]
        itae = [r["itae_total"] for r in passes if r.get("itae_total") is not None]
        ok = all(r["outcome"] == "completed" for r in passes) and first["pass"] == 0
        contracted = ok and len(itae) >= 2 and itae[-1] < itae[0]
        out.append(
            RunVerdict(
                {k: first.get(k) for k in keys}, first.get("seed", 0), contracted,
                first.get("margin_ok"), itae, ok,
                _axes_sum(passes[-1], "effort_total"), _axes_sum(passes[-1], "chattering"),
            )
        )  # fmt: skip
    return out


def _axes_sum(row: dict[str, Any], column: str) -> float | None:
    values = [row.get(f"{column}_{a}") for a in AXES]
    return float(sum(v for v in values if v is not None)) if None not in values else None


def pareto_front(objectives: np.ndarray[Any, Any]) -> np.ndarray[Any, Any]:
    """Which rows of ``objectives`` (one run a row, every column to be minimised) no other
    row dominates: lower or equal in every column and lower in one."""
    obj = np.asarray(objectives, dtype=float)
    keep = np.ones(len(obj), dtype=bool)
    for i, row in enumerate(obj):
        dominated = np.all(obj <= row, axis=1) & np.any(obj < row, axis=1)
        keep[i] = not dominated.any()
    return keep


def tradeoff(runs: list[RunVerdict]) -> tuple[list[RunVerdict], np.ndarray[Any, Any]]:
    """The runs that flew every pass with effort and chattering recorded, and which of them
    are on the front of (final total ITAE, total effort, chattering)."""
    cand = [r for r in runs if r.flown and r.itae and None not in (r.effort, r.chattering)]
    obj = np.array([[r.itae[-1], r.effort, r.chattering] for r in cand], dtype=float)
    return cand, pareto_front(obj.reshape(len(cand), 3))


def _passes_to(itae: list[float], factor: float) -> float:
    for j, v in enumerate(itae):
        if v <= itae[0] / factor:
            return float(j)
    return math.nan


def _grid(
    runs: list[RunVerdict], x: str, y: str | None, value: Any
) -> tuple[list[Any], list[Any], np.ndarray[Any, Any]]:
    xs = sorted({r.settings[x] for r in runs}, key=str if not _numeric(runs, x) else float)
    ys = [None] if y is None else sorted({r.settings[y] for r in runs}, key=_sort_key(runs, y))
    cells: dict[tuple[Any, Any], list[float]] = {}
    for r in runs:
        cells.setdefault((r.settings[x], None if y is None else r.settings[y]), []).append(value(r))
    grid = np.full((len(ys), len(xs)), np.nan)
    for (cx, cy), vals in cells.items():
        finite = [v for v in vals if math.isfinite(v)]
        grid[ys.index(cy), xs.index(cx)] = np.mean(finite) if finite else np.nan
    return xs, ys, grid


def _numeric(runs: list[RunVerdict], key: str) -> bool:
    return all(isinstance(r.settings[key], int | float) for r in runs)


def _sort_key(runs: list[RunVerdict], key: str) -> Any:
    return float if _numeric(runs, key) else str


def _heat(path: Path, title: str, xs: list[Any], ys: list[Any], grid: Any, x: str, y: str | None,
          *, log: bool = False, marks: Any = None, boundary: Any = None) -> None:  # fmt: skip
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415
    from matplotlib.colors import LogNorm  # noqa: PLC0415

    fig, ax = plt.subplots(figsize=(1.2 + 0.9 * len(xs), 1.6 + 0.6 * len(ys)))
    finite = grid[np.isfinite(grid)]
    norm = LogNorm() if log and finite.size and finite.min() > 0 else None
    lo, hi = (None, None) if boundary is None else (0.0, 1.0)  # a fraction contracted
    im = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis", norm=norm, vmin=lo, vmax=hi)
    if boundary is not None and np.nanmin(boundary) < 0.5 < np.nanmax(boundary):
        # where the margin check's verdict changes: its predicted boundary
        ax.contour(boundary, levels=[0.5], colors="red", linewidths=2)
    fig.colorbar(im, ax=ax)
    ax.set_xticks(range(len(xs)), [f"{v:g}" if isinstance(v, float) else str(v) for v in xs])
    ax.set_yticks(range(len(ys)), [f"{v:g}" if isinstance(v, float) else str(v) for v in ys])
    ax.set_xlabel(x)
    ax.set_ylabel(y or "")
    for (i, j), text in np.ndenumerate(marks if marks is not None else np.full(grid.shape, "")):
        if text:
            ax.text(j, i, text, ha="center", va="center", color="black", fontsize=8,
                    backgroundcolor="white")  # fmt: skip
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _boundary_marks(
    runs: list[RunVerdict], x: str, y: str | None
) -> tuple[Any, Any, Any, Any, Any]:
    xs, ys, contracted = _grid(runs, x, y, lambda r: 1.0 if r.contracted else 0.0)
    _, _, predicted = _grid(
        runs, x, y, lambda r: math.nan if r.margin_ok is None else float(r.margin_ok)
    )
    marks = np.full(contracted.shape, "", dtype=object)
    for (i, j), c in np.ndenumerate(contracted):
        p = predicted[i, j]
        marks[i, j] = ("C" if c == 1 else "D" if c == 0 else "?") + (
            "" if math.isnan(p) else ("/ok" if p == 1 else "/no" if p == 0 else "/mixed")
        )
    return xs, ys, contracted, marks, predicted


def write_report(out: Path, *, x: str | None = None, y: str | None = None) -> SweepReport:
    table = read_results(out)
    rows = table.to_pylist()
    meta = _sweep_meta(out)
    keys = meta.get("axes") or [c for c in table.column_names if "." in c]
    if not keys:
        raise ConfigError(out, "", "the sweep has no axes to report over")
    for k in (x, y):
        if k is not None and k not in keys:
            raise ConfigError(out, "", f"{k!r} is not one of the axes {keys}")
    x = x or meta.get("x") or keys[0]
    y = y or meta.get("y") or next((k for k in keys if k != x), None)
    runs = verdicts(rows, keys)
    fa = [r for r in runs if r.margin_ok is True and not r.contracted]
    fr = [r for r in runs if r.margin_ok is False and r.contracted]
    figs = []
    xs, ys, g = _grid(runs, x, y, lambda r: r.itae[-1] if r.itae else math.nan)
    _heat(out / "final-itae.png", "final pass total ITAE (deg s^2)", xs, ys, g, x, y, log=True)
    figs.append("final-itae.png")
    for f in (10, 100):
        xs, ys, g = _grid(runs, x, y, lambda r, f=f: _passes_to(r.itae, f) if r.itae else math.nan)
        _heat(out / f"passes-{f}x.png", f"passes to {f}x below pass 0", xs, ys, g, x, y)
        figs.append(f"passes-{f}x.png")
    xs, ys, c, marks, predicted = _boundary_marks(runs, x, y)
    _heat(out / "boundary.png", "contracted: C yes, D no / margin check: ok, no (red line)",
          xs, ys, c, x, y, marks=marks, boundary=predicted)  # fmt: skip
    figs.append("boundary.png")
    cand, front = tradeoff(runs)
    if cand:
        _pareto(out / "pareto.png", cand, front)
        figs.append("pareto.png")
    checked = sum(r.margin_ok is not None for r in runs)
    summary = (
        f"{len(runs)} runs, {sum(r.contracted for r in runs)} contracted; margin check on "
        f"{checked}: {len(fa)} false accept(s), {len(fr)} false refusal(s)"
    )
    on_front = [r for r, f in zip(cand, front, strict=True) if f]
    page = _html(out.name, summary, fa, fr, figs, on_front, len(cand))
    path = out / "report.html"
    path.write_text(page)
    return SweepReport(path, len(runs), len(fa), len(fr), summary, on_front)


def _pareto(path: Path, cand: list[RunVerdict], front: np.ndarray[Any, Any]) -> None:
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    itae = np.array([r.itae[-1] for r in cand])
    fig, axes = plt.subplots(1, 2, figsize=(9.0, 3.8), sharey=True)
    for ax, (label, values) in zip(axes, (
        ("total effort, last pass (rad s)", [r.effort for r in cand]),
        ("chattering, last pass (rad/s)", [r.chattering for r in cand]),
    ), strict=True):  # fmt: skip
        v = np.array(values, dtype=float)
        ax.scatter(v[~front], itae[~front], s=14, color="0.6", label="dominated")
        ax.scatter(v[front], itae[front], s=30, color="red", label="Pareto front")
        ax.set_xlabel(label)
        if itae.min() > 0:
            ax.set_yscale("log")
    axes[0].set_ylabel("final pass total ITAE (deg s^2)")
    axes[0].legend(fontsize=8)
    fig.suptitle("tracking error against effort and chattering (front over all three)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _sweep_meta(out: Path) -> dict[str, Any]:
    """The axis keys in the sweep file's order and its report.x / report.y (sweep.json)."""
    f = out / SWEEP_META
    return dict(json.loads(f.read_text())) if f.exists() else {}


def _html(name: str, summary: str, fa: list[RunVerdict], fr: list[RunVerdict],
          figs: list[str], front: list[RunVerdict], candidates: int) -> str:  # fmt: skip
    def items(runs: list[RunVerdict]) -> str:
        return "".join(
            f"<li>{html.escape(json.dumps(r.settings), quote=False)} seed {r.seed}: ITAE per pass "
            f"{', '.join(f'{v:.3g}' for v in r.itae)}</li>"
            for r in runs
        )

    alarm = (
        f'<div style="color:#b00;font-weight:bold">BUG: {len(fa)} setting(s) the margin check '
        f"accepted did not contract:<ul>{items(fa)}</ul></div>"
        if fa
        else ""
    )
    refusals = f"<details><summary>false refusals</summary><ul>{items(fr)}</ul></details>"
    images = "".join(f'<p><img src="{f}" alt="{f}"></p>' for f in figs)
    return (
        f"<!doctype html><html><head><meta charset='utf-8'><title>sweep {html.escape(name)}"
        f"</title></head><body><h1>sweep {html.escape(name)}</h1>{alarm}"
        f"<p>{html.escape(summary)}</p>{refusals}{_front_table(front, candidates)}{images}"
        "</body></html>"
    )


def _front_table(front: list[RunVerdict], candidates: int) -> str:
    if not candidates:
        return "<p>Pareto front: no run flew every pass with effort and chattering recorded</p>"
    # six digits: across gains the effort is mostly the reference's own and differs late
    cells = "".join(
        f"<tr><td>{html.escape(json.dumps(r.settings), quote=False)}</td><td>{r.seed}</td>"
        f"<td>{r.itae[-1]:.6g}</td><td>{r.effort:.6g}</td><td>{r.chattering:.6g}</td></tr>"
        for r in sorted(front, key=lambda r: r.itae[-1])
    )
    return (
        f"<h2>Pareto front</h2><p>{len(front)} of {candidates} runs that flew every pass: "
        "none of the others is at least as good in all three and better in one.</p>"
        '<table id="pareto" border="1" cellpadding="3"><tr><th>setting</th><th>seed</th>'
        "<th>final ITAE (deg s^2)</th><th>total effort (rad s)</th>"
        f"<th>chattering (rad/s)</th></tr>{cells}</table>"
    )
