"""The report as one HTML file: inline CSS, the PNGs embedded as data: URIs (the same
images are written beside it), no scripts and no external resource, so a browser opens it
from file:// with nothing else."""

from __future__ import annotations

import base64
import html
import math
from collections.abc import Sequence
from pathlib import Path

from solo_ilc.control.metrics import AXES
from solo_ilc.report.collect import Entry

CSS = """
body { font-family: sans-serif; margin: 1.5em auto; max-width: 1200px; color: #222; }
h1 { font-size: 1.5em; } h2 { font-size: 1.2em; margin-top: 1.6em; }
table { border-collapse: collapse; font-size: 0.9em; }
th, td { border: 1px solid #bbb; padding: 0.25em 0.5em; text-align: right; }
th { background: #eee; } td.l { text-align: left; }
tr.bad td { background: #fde8e8; } tr.part td { background: #fff6dd; }
img { max-width: 100%; border: 1px solid #ddd; }
.note { color: #555; font-size: 0.9em; } .err { color: #a00; }
"""


def _num(x: float, digits: int = 4) -> str:
    return "" if not math.isfinite(x) else f"{x:.{digits}g}"


def _img(path: Path, alt: str) -> str:
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    return f'<img alt="{html.escape(alt)}" src="data:image/png;base64,{data}">'


PATH_KEYS = ("rms_m", "max_m", "end_m", "vertical_rms_m")


def _row(e: Entry, path: bool) -> str:
    if e.trace is None:
        span = 11 + (len(PATH_KEYS) if path else 0)
        return (
            f'<tr class="bad"><td class="l">{html.escape(e.label)}</td><td class="l">unreadable'
            f'</td><td class="l err" colspan="{span}">{html.escape(e.error)}</td></tr>'
        )
    s = e.trace.summary()
    cls = "" if s["outcome"] in ("completed", "flown") and not s["reason"] else ' class="part"'
    cells = [f'<td class="l">{html.escape(s["label"])}</td>', f'<td class="l">{s["outcome"]}</td>']
    cells += [f"<td>{_num(s['itae'][a])}</td>" for a in AXES]
    cells += [f"<td>{_num(s['rms'][a], 3)}</td>" for a in AXES]
    cells += [f"<td>{_num(s['max'][a], 3)}</td>" for a in AXES]
    cells += [f"<td>{s['samples']} / {s['expected']}</td>", f"<td>{s['gaps']}</td>"]
    if path:
        p = s["path"] or {}
        cells += [f"<td>{_num(p.get(k, math.nan), 3)}</td>" for k in PATH_KEYS]
    return f"<tr{cls}>{''.join(cells)}</tr>"


def render(
    title: str,
    entries: Sequence[Entry],
    figures: dict[str, Path],
    itae: Path | None,
    track: Path | None = None,
) -> str:
    path = track is not None
    head = "".join(f"<th>{h} {a}</th>" for h in ("ITAE", "RMS", "max") for a in AXES)
    tail = "".join(f"<th>path {k[:-2].replace('_', ' ')} (m)</th>" for k in PATH_KEYS)
    head_end = "<th>samples</th><th>gaps</th>" + (tail if path else "")
    rows = "\n".join(_row(e, path) for e in entries)
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        f"<title>{html.escape(title)}</title><style>{CSS}</style></head><body>",
        f"<h1>{html.escape(title)}</h1>",
        '<p class="note">ITAE = sum of t |e| dt from the pass start (deg s<sup>2</sup>); RMS and '
        "max error in degrees over the samples that count; samples = valid / on the grid; "
        "gaps = stretches of missing samples.</p>",
        "<h2>Summary</h2>",
        f"<table><tr><th>pass</th><th>outcome</th>{head}{head_end}</tr>",
        rows,
        "</table>",
    ]
    notes = [
        (e.label, t)
        for e in entries
        for t in ((e.trace.reason,) if e.trace else ()) + e.warnings
        if t
    ]
    if notes:
        parts.append("<h2>Notes</h2><ul>")
        parts += [f"<li><b>{html.escape(a)}</b>: {html.escape(b)}</li>" for a, b in notes]
        parts.append("</ul>")
    if itae is not None:
        parts += ["<h2>ITAE per pass</h2>", _img(itae, "ITAE per pass")]
    if track is not None:
        parts += [
            "<h2>Path</h2>",
            '<p class="note">The ground track: planned, and the first and last pass flown '
            "(LOCAL_POSITION_NED as the vehicle reported it); path error = horizontal distance "
            "from the planned position at the same time, in metres.</p>",
            _img(track, "ground track and path error per pass"),
        ]
    for e in entries:
        if e.trace is not None and e.label in figures:
            parts += [f"<h2>{html.escape(e.label)}</h2>", _img(figures[e.label], e.label)]
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"
