"""``solo-ilc report RUN`` of a formation (``RUN/formation.json``): a page for the formation
(its error per pass, the table of passes, which member ended a pass) linking one ordinary
report per member (``vehicle-NAME/report.html``: that member's passes, as any run's)."""

from __future__ import annotations

import html
import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from solo_ilc.configio import ConfigError
from solo_ilc.log.atomic import atomic_write
from solo_ilc.report.page import CSS, _img, _num

RECORD = "formation.json"
FORMAT = "solo-ilc formation v1"


def is_formation(path: Path) -> bool:
    return path.is_dir() and (path / RECORD).is_file()


def load_record(run: Path) -> dict[str, Any]:
    path = run / RECORD
    try:
        doc = json.loads(path.read_bytes())
    except ValueError as exc:
        raise ConfigError(path, "", f"not JSON: {exc}") from exc
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise ConfigError(path, "format", f"not a {FORMAT!r} record")
    if not isinstance(doc.get("passes"), list):
        raise ConfigError(path, "passes", "missing")
    return doc


def _figure(passes: list[dict[str, Any]], path: Path) -> Path | None:
    done = [(p["seq"], p["formation"]) for p in passes if p.get("formation")]
    if not done:
        return None
    fig, ax = plt.subplots(figsize=(8, 4))
    seq = [s for s, _ in done]
    ax.plot(seq, [f["rms_m"] for _, f in done], "o-", label="RMS")
    ax.plot(seq, [f["max_m"] for _, f in done], "s--", label="max")
    if all(f["max_m"] > 0 for _, f in done):
        ax.set_yscale("log")
    ax.set_xlabel("formation pass")
    ax.set_ylabel("formation error (m)")
    ax.set_title("each pair's relative position against the plan")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _row(p: dict[str, Any]) -> str:
    f = p.get("formation") or {}
    pairs = f.get("pairs") or {}
    worst = max(pairs, key=lambda k: pairs[k]["max_m"]) if pairs else ""
    closest = p.get("closest_m")
    cls = "" if p["outcome"] == "completed" else ' class="part"'
    cells = [
        str(p["seq"]),
        html.escape(p["outcome"]),
        _num(f.get("rms_m", math.nan), 3),
        _num(f.get("max_m", math.nan), 3),
        html.escape(worst),
        _num(math.nan if closest is None else closest, 3),
        html.escape(p.get("reason") or ""),
    ]
    return f"<tr{cls}>" + "".join(f"<td>{c}</td>" for c in cells) + "</tr>"


def write_formation_report(
    run: Path, out: Path, member_report: Callable[[Path, Path], Path]
) -> tuple[Path, dict[str, Any]]:
    """The formation's page in ``out`` and each member's report beside it
    (``member_report(member_dir, member_out)`` writes one); the page and the record."""
    doc = load_record(run)
    out.mkdir(parents=True, exist_ok=True)
    members = sorted(p for p in run.glob("vehicle-*") if p.is_dir())
    links = []
    for m in members:
        page = member_report(m, out / m.name)
        links.append(f'<li><a href="{m.name}/{page.name}">{html.escape(m.name)}</a></li>')
    figure = _figure(doc["passes"], out / "formation.png")
    head = "".join(
        f"<th>{h}</th>"
        for h in ("pass", "outcome", "error RMS (m)", "max (m)", "worst pair", "closest (m)",
                  "ended by")
    )  # fmt: skip
    summary = doc.get("formation") or {}
    minimum = _num(summary.get("min_separation_m", math.nan))
    planned = _num(summary.get("closest_planned_m", math.nan), 3)
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        f"<title>formation {html.escape(run.name)}</title><style>{CSS}</style></head><body>",
        f"<h1>solo-ilc report: formation {html.escape(str(run))}</h1>",
        '<p class="note">Formation error: the distance between each pair\'s relative position '
        "and the plan's, over the samples where both are known (m); closest: the nearest two "
        f"members came in flight; minimum separation {minimum} m, closest planned {planned} m."
        "</p>",
        f"<h2>Passes</h2><table><tr>{head}</tr>",
        *(_row(p) for p in doc["passes"]),
        "</table>",
    ]
    if figure is not None:
        parts += ["<h2>Formation error per pass</h2>", _img(figure, "formation error per pass")]
    parts += ["<h2>Members</h2><ul>", *links, "</ul></body></html>"]
    page = atomic_write(out / "report.html", ("\n".join(parts) + "\n").encode(), overwrite=True)
    page.chmod(0o644)
    return page, doc
