"""``DIR/results.parquet``: a row per run and pass, rebuilt from the point files.

Columns: ``point`` (its id), one column per axis key (its value; a vector as JSON text),
``seed``, ``inner_loop``, ``pass`` (-1 for a point that never reached a pass, with
``outcome`` unflown or error), ``outcome`` (completed, diverged, refused, nonfinite,
unsettled, unflown, error), ``reason``, per axis ``itae_*`` (deg s^2), ``rms_*``, ``max_*``
(deg), ``effort_peak_*`` and ``effort_total_*`` (|u_hat| rad, rad s), ``chattering_*``
(total variation of u_hat per second, rad/s), ``itae_total``, ``path_rms_m`` and
``path_max_m`` (waypoint missions), ``margin_ok`` and ``margin_factor`` (the
identification's check over ArduCopter's loop; null over the paper loop), ``wall_s``.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from solo_ilc.sweep.execute import POINTS_DIR, Result, finished

RESULTS = "results.parquet"
AXES = ("roll", "pitch", "yaw")
_PER_AXIS = {
    "itae": "itae",
    "rms": "rms",
    "max": "max",
    "effort": "effort_peak",
    "effort_total": "effort_total",
    "chattering": "chattering",
}


def _value(v: Any) -> Any:
    return json.dumps(v) if isinstance(v, list) else v


def rows_of(result: Result) -> list[dict[str, Any]]:
    base: dict[str, Any] = {"point": result["id"]}
    base |= {k: _value(v) for k, v in result["settings"]}
    base |= {
        "seed": result["seed"],
        "inner_loop": result["inner_loop"],
        "margin_ok": result["margin_ok"],
        "margin_factor": result["margin_factor"],
        "wall_s": result["wall_s"],
    }
    if not result["passes"]:
        return [base | {"pass": -1, "outcome": "unflown", "reason": result["unflown"] or ""}]
    out = []
    for p in result["passes"]:
        row = base | {"pass": p["pass"], "outcome": p["outcome"], "reason": p["reason"]}
        for key, column in _PER_AXIS.items():
            if key in p:
                row |= {f"{column}_{a}": p[key][a] for a in AXES}
        if "itae" in p:
            row["itae_total"] = sum(p["itae"][a] for a in AXES)
        if "path" in p:
            row["path_rms_m"] = p["path"]["rms_m"]
            row["path_max_m"] = p["path"]["max_m"]
        out.append(row)
    return out


def _error_rows(out: Path) -> list[dict[str, Any]]:
    rows = []
    for path in sorted((out / POINTS_DIR).glob("*.error.json")):
        e = json.loads(path.read_text())
        row: dict[str, Any] = {"point": path.name.removesuffix(".error.json")}
        row |= {k: _value(v) for k, v in e["settings"]}
        row |= {"seed": e["seed"], "pass": -1, "outcome": "error", "reason": e["error"]}
        rows.append(row)
    return rows


def write_parquet(out: Path) -> Path:
    rows = [r for result in finished(out) for r in rows_of(result)] + _error_rows(out)
    keys = list(dict.fromkeys(k for r in rows for k in r))  # every row's, in first-seen order
    columns = {k: [r.get(k) for r in rows] for k in keys}
    table = pa.table(columns or {"point": pa.array([], pa.string())})
    path = out / RESULTS
    tmp = out / f".{RESULTS}.tmp"
    pq.write_table(table, tmp)
    os.replace(tmp, path)
    return path


def read_results(out: Path) -> pa.Table:
    return pq.read_table(out / RESULTS)
