"""The body of ``solo-ilc report`` (arguments: ``solo_ilc.report.command``)."""

from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from solo_ilc.configio import ConfigError
from solo_ilc.log.atomic import atomic_write
from solo_ilc.replay.main import flight_options, print_json
from solo_ilc.report.collect import Entry, collect
from solo_ilc.report.figures import itae_figure, pass_figure, path_figure
from solo_ilc.report.formation_page import is_formation, write_formation_report
from solo_ilc.report.page import render

HTML_NAME = "report.html"


@dataclass(frozen=True)
class Report:
    html: Path
    figures: dict[str, Path]
    itae: Path | None
    entries: list[Entry]
    path: Path | None = None  # ground track and path error per pass (waypoint missions)

    def as_json(self) -> dict[str, Any]:
        return {
            "html": str(self.html),
            "passes": [e.summary() for e in self.entries],
            "figures": {
                "itae": None if self.itae is None else str(self.itae),
                "path": None if self.path is None else str(self.path),
                "passes": {k: str(v) for k, v in self.figures.items()},
            },
        }


def default_out(inputs: Sequence[Path]) -> Path:
    first = inputs[0]
    return first / "report" if first.is_dir() else first.with_name(f"{first.stem}-report")


def _slug(label: str, i: int) -> str:
    return f"pass-{i:03d}-" + re.sub(r"[^A-Za-z0-9]+", "-", label).strip("-")[:40] + ".png"


def make_report(entries: list[Entry], out: Path, title: str) -> Report:
    out.mkdir(parents=True, exist_ok=True)
    figures: dict[str, Path] = {}
    traces = [e.trace for e in entries if e.trace is not None]
    for i, trace in enumerate(traces):
        figures[trace.label] = pass_figure(trace, out / _slug(trace.label, i))
    itae = itae_figure(traces, out / "itae.png") if traces else None
    track = path_figure(traces, out / "path.png")
    page = render(title, entries, figures, itae, track)
    html_path = atomic_write(out / HTML_NAME, page.encode("utf-8"), overwrite=True)
    html_path.chmod(0o644)  # readable like the PNGs beside it (the temp file was 0600)
    return Report(html_path, figures, itae, entries, track)


def _formation(args: argparse.Namespace) -> int:
    """A formation's run folder: its page, and an ordinary report per member."""
    run_dir = args.inputs[0]

    def member(member_dir: Path, out: Path) -> Path:
        entries = collect([member_dir])
        return make_report(entries, out, f"solo-ilc report: {member_dir}").html

    try:
        page, doc = write_formation_report(run_dir, args.out or default_out(args.inputs), member)
    except ConfigError as exc:
        print(f"solo-ilc report: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print_json({"html": str(page), "passes": doc["passes"], "formation": doc.get("formation")})
    else:
        for p in doc["passes"]:
            f = p.get("formation") or {}
            err = "" if not f else f", error RMS {f['rms_m']:.3g} m, max {f['max_m']:.3g} m"
            print(f"formation pass {p['seq']}: {p['outcome']}{err}")
        print(f"wrote {page}")
    return 0


def run(args: argparse.Namespace) -> int:
    if len(args.inputs) == 1 and is_formation(args.inputs[0]):
        return _formation(args)
    options = flight_options(args, partial=True)
    try:
        entries = collect(
            args.inputs,
            options,
            config_path=args.config,
            mission_path=args.mission,
            feedforward_path=args.feedforward,
        )
    except ConfigError as exc:
        print(f"solo-ilc report: {exc}", file=sys.stderr)
        return 2
    if not any(e.trace is not None for e in entries):
        # a page of nothing but refusals says less than the refusals: say them, write nothing
        for e in entries:
            print(f"solo-ilc report: {e.error}", file=sys.stderr)
        return 2
    out = args.out or default_out(args.inputs)
    title = "solo-ilc report: " + ", ".join(str(p) for p in args.inputs)
    report = make_report(entries, out, title)
    if args.json:
        print_json(report.as_json())
    else:
        for e in entries:
            s = e.summary()
            if e.trace is None:
                print(f"{s['label']}: unreadable: {s['error']}")
            else:
                itae = ", ".join(f"{a} {v:.4g}" for a, v in s["itae"].items())
                path = "" if s["path"] is None else f", path RMS {s['path']['rms_m']:.3g} m"
                print(
                    f"{s['label']}: {s['outcome']}, ITAE {itae} deg s^2{path}, "
                    f"{s['samples']} samples"
                )
        pngs = len(report.figures) + (report.itae is not None) + (report.path is not None)
        print(f"wrote {report.html} and {pngs} PNGs")
    return 0
