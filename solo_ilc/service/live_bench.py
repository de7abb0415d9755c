"""Bench section ``live``: what serving a run to Foxglove costs the control loop.

The same real-time pass as the ``service`` section (the full runner, 100 Hz, TCP loopback)
flown in pairs in one bench run: without ``--live``, then with it and a viewer connected
(``live_viewer`` in a process of its own, as the Foxglove app would be, subscribed to
every channel and reading everything). The row to read is the ATTITUDE ->
SET_ATTITUDE_TARGET p99 with the viewer against without: issue 15 asks for it within
0.1 ms. On a shared 2-core machine one pass's p99 moves by milliseconds with the other
processes' load, so the pairs alternate and each figure is the median over the rounds.
Beside it, what the viewer received and what the live queue dropped.
"""

from __future__ import annotations

import json
import subprocess
import sys

from solo_ilc.bench.registry import BenchOptions, BenchRow, median, register
from solo_ilc.service.bench import runner_timing
from solo_ilc.service.live import LiveAddress, LiveServer
from solo_ilc.service.runner import RunHooks

P99_MARGIN_MS = 0.1  # issue 15: with a viewer, within 0.1 ms of the run without one


class ViewerProcess:
    """``python -m solo_ilc.service.live_viewer URL``, started once the server is up."""

    def __init__(self) -> None:
        self.proc: subprocess.Popen[str] | None = None

    def start(self, server: LiveServer) -> None:
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "solo_ilc.service.live_viewer", server.url],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
        )

    def counts(self) -> dict[str, int]:
        """Stop it (its stdin closed) and read what it received, by topic."""
        if self.proc is None:
            raise RuntimeError("the live server never started: no viewer")
        out, _ = self.proc.communicate(timeout=30)
        if self.proc.returncode != 0:
            raise RuntimeError(f"the viewer failed (exit {self.proc.returncode})")
        return {str(k): int(v) for k, v in json.loads(out.strip().splitlines()[-1]).items()}


@register("live")
def section(options: BenchOptions) -> list[BenchRow]:
    """The ``solo-ilc bench`` section (``solo_ilc.service.live_bench`` in SECTION_MODULES)."""
    seconds = 6.0 if options.quick else 20.0
    rounds = options.reps(3, 1)
    bases, viewed, received = [], [], []
    for _ in range(rounds):
        bases.append(runner_timing(seconds))
        viewer = ViewerProcess()
        try:
            viewed.append(
                runner_timing(seconds, LiveAddress(port=0), RunHooks(on_live=viewer.start))
            )
        finally:
            received.append(viewer.counts())
    base = {k: median([b[k] for b in bases]) for k in bases[0]}
    ours = {k: median([v[k] for v in viewed]) for k in viewed[0]}
    ours["dropped"] = sum(v["dropped"] for v in viewed)
    got = sum(sum(r.values()) for r in received)
    samples = sum(r.get("/ilc/sample", 0) for r in received)
    flown = sum(v["samples"] for v in viewed)
    note = (
        f"median of {rounds} pass pair(s), {ours['samples']:.0f} samples each, real time, "
        "TCP loopback"
    )
    return [
        BenchRow("live", "ATTITUDE->target p50 @100 Hz, viewer connected", ours["p50"], "ms",
                 base["p50"], "no --live, same bench run", note=note),
        BenchRow("live", "ATTITUDE->target p99 @100 Hz, viewer connected", ours["p99"], "ms",
                 base["p99"], "no --live, same bench run", base["p99"] + P99_MARGIN_MS, note),
        BenchRow("live", "send period jitter p99, viewer connected", ours["jitter_p99"], "ms",
                 base["jitter_p99"], "no --live, same bench run", note="|period - dt|"),
        BenchRow("live", "live queue drops, all viewed passes", ours["dropped"], "messages",
                 note=f"the viewers received {got} messages, {samples} /ilc/sample of "
                 f"{flown:.0f} flown"),
    ]  # fmt: skip
