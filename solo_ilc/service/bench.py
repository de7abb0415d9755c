"""Bench section ``service``: the whole pass runner against the bundled simulator.

- Latency, ATTITUDE arrival (the transport's read callback) to SET_ATTITUDE_TARGET
  written, with everything a pass does (the law, the guard, the MCAP log of every frame
  and sample, flushes): a pass flown by ``fly`` against the simulator in real time at
  100 Hz over loopback TCP. Baseline, in the same run and against the same simulator: the
  link alone answering each ATTITUDE with a fixed guarded target (no law, no log), with
  the same streams (ATTITUDE and ATTITUDE_TARGET at 100 Hz). On a shared machine the p99
  of both follows the other processes' load: read the ratio.
- Send-period jitter p99, |period - dt| between consecutive targets: mostly the
  simulator's and the kernel's scheduling, which is why the bare link's is beside it.
- Memory: the service's resident set growth from the first sample of a 10-minute pass to
  its peak (lockstep, so it takes a minute), beside the same for a 1-minute one. The
  pass's grid (a few N x 3 arrays) is allocated before its first sample and the log keeps
  at most a second in memory, so nothing should grow with the pass's length.
"""

from __future__ import annotations

import asyncio
import dataclasses
import io
import itertools
import json
import os
import resource
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

from solo_ilc.bench.registry import BenchOptions, BenchRow, percentile, register
from solo_ilc.link.config import LinkConfig
from solo_ilc.link.telemetry import AttitudeSample
from solo_ilc.link.vehicle import Vehicle
from solo_ilc.service.live import LiveAddress
from solo_ilc.service.run_report import Console
from solo_ilc.service.runner import FlyOptions, RunHooks, fly
from solo_ilc.service.simulator import EmbeddedSimulator, SimulatorSpec

P99_TARGET_MS = 1.0  # issue 4: p99 under 1 ms at 100 Hz on loopback
_REAL_TIME = SimulatorSpec(scenario="paper-5.2", inner_loop="paper", lockstep=False)
_LOCKSTEP = SimulatorSpec(scenario="paper-5.2", inner_loop="paper", lockstep=True)
_PAGE = os.sysconf("SC_PAGE_SIZE") if hasattr(os, "sysconf") else 4096


def sine_profile(directory: Path, duration: float, name: str = "bench-sine") -> Path:
    """A Solo-safe attitude profile of ``duration`` s: roll and pitch 6 deg at 0.4 Hz, a
    quarter period apart, yaw held, blended in and out over 2.5 s."""
    path = directory / f"{name}.yaml"
    path.write_text(
        textwrap.dedent(
            f"""\
            name: {name}
            duration: {duration}
            ramp_in: 2.5
            ramp_out: 2.5
            altitude: 10.0
            roll:
              sines: [{{amplitude: 6.0, hz: 0.4}}]
            pitch:
              sines: [{{amplitude: 6.0, hz: 0.4, phase: 90.0}}]
            yaw: {{}}
            """
        )
    )
    return path


def _quiet() -> Console:
    return Console(stream=io.StringIO())


def rss_bytes() -> int:
    """The process's resident set now (Linux /proc), else its peak so far."""
    try:
        with open("/proc/self/statm", "rb") as f:
            return int(f.read().split()[1]) * _PAGE
    except OSError:
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


def _options(directory: Path, seconds: float, spec: SimulatorSpec) -> FlyOptions:
    return FlyOptions(
        mission=sine_profile(directory, seconds),
        iterations=1,
        run_dir=directory / "run",
        simulator=spec,
        plot=False,
        handle_sigint=False,
    )


def runner_timing(
    seconds: float, live: LiveAddress | None = None, hooks: RunHooks | None = None
) -> dict[str, float]:
    """One real-time pass of ``seconds`` at 100 Hz with everything on (and served live,
    with ``live``): its timing, ms."""
    with tempfile.TemporaryDirectory(prefix="solo-ilc-bench-") as tmp:
        opts = dataclasses.replace(_options(Path(tmp), seconds, _REAL_TIME), live=live)
        report = asyncio.run(fly(opts, _quiet(), hooks))
    (p,) = report.passes
    if p.outcome != "completed" or p.latency_ms is None:
        raise RuntimeError(f"the bench pass did not complete: {p.reason}")
    return {**p.latency_ms, "samples": float(p.samples), "dropped": float(p.live_dropped or 0)}


async def _bare_link(seconds: float, log: Path) -> dict[str, float]:
    async with EmbeddedSimulator(_REAL_TIME, log) as sim:
        v = await Vehicle.connect(sim.connection, LinkConfig())
        try:
            await v.read_attitude_params()
            await v.request_attitude(0.01)  # the same streams as a pass
            lat: list[float] = []
            sent: list[float] = []

            def answer(s: AttitudeSample) -> None:
                v.send_attitude_target(s.time_boot_ms, 0.0, 0.0, s.yaw, 0.5)
                done = time.monotonic()
                lat.append((done - s.wall_time) * 1000.0)
                sent.append(done)

            await v.sleep(1.0)
            v.set_attitude_callback(answer)
            await v.sleep(seconds)
            v.set_attitude_callback(None)
        finally:
            await v.close()
    jitter = [abs(b - a - 0.01) * 1000.0 for a, b in itertools.pairwise(sent)]
    return {
        "p50": percentile(lat, 50),
        "p99": percentile(lat, 99),
        "jitter_p99": percentile(jitter, 99),
        "samples": float(len(lat)),
    }


def bare_link_timing(seconds: float) -> dict[str, float]:
    with tempfile.TemporaryDirectory(prefix="solo-ilc-bench-") as tmp:
        return asyncio.run(_bare_link(seconds, Path(tmp) / "simulator.log"))


def pass_memory_here(seconds: float) -> tuple[float, int]:
    """RSS growth (bytes) from the pass's first sample to its peak, and samples flown."""
    seen: list[int] = []

    def sample(j: int, k: int, s: AttitudeSample) -> None:
        if k % 500 == 0:
            seen.append(rss_bytes())

    with tempfile.TemporaryDirectory(prefix="solo-ilc-bench-") as tmp:
        opts = _options(Path(tmp), seconds, _LOCKSTEP)
        report = asyncio.run(fly(opts, _quiet(), RunHooks(on_sample=sample)))
    (p,) = report.passes
    if p.outcome != "completed":
        raise RuntimeError(f"the bench pass did not complete: {p.reason}")
    return float(max(seen) - seen[0]), p.samples


def pass_memory(seconds: float) -> tuple[float, int]:
    """``pass_memory_here`` in a fresh interpreter: pages freed by an earlier run in this
    process would hide the growth."""
    code = (
        "import json, sys; from solo_ilc.service.bench import pass_memory_here; "
        f"print(json.dumps(pass_memory_here({seconds!r})))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], check=True, capture_output=True, text=True
    ).stdout
    grow, samples = json.loads(out.strip().splitlines()[-1])
    return float(grow), int(samples)


@register("service")
def section(options: BenchOptions) -> list[BenchRow]:
    """The ``solo-ilc bench`` section (``solo_ilc.service.bench`` in SECTION_MODULES)."""
    seconds = 6.0 if options.quick else 20.0
    ours = runner_timing(seconds)
    base = bare_link_timing(seconds)
    note = f"{ours['samples']:.0f} samples, real time, TCP loopback"
    rows = [
        BenchRow("service", "ATTITUDE->target p50 @100 Hz, full runner", ours["p50"], "ms",
                 base["p50"], "link alone, same simulator", note=note),
        BenchRow("service", "ATTITUDE->target p99 @100 Hz, full runner", ours["p99"], "ms",
                 base["p99"], "link alone, same simulator", P99_TARGET_MS, note),
        BenchRow("service", "send period jitter p99 @100 Hz", ours["jitter_p99"], "ms",
                 base["jitter_p99"], "link alone, same simulator", note="|period - dt|"),
    ]  # fmt: skip
    long_s, short_s = (30.0, 10.0) if options.quick else (600.0, 60.0)
    grow_short, _ = pass_memory(short_s)
    grow_long, n_long = pass_memory(long_s)
    grid = n_long * 8 * 3 * 4 + n_long * 8 * 2  # PassData's arrays
    rows.append(
        BenchRow(
            "service",
            f"RSS growth during a {long_s:g} s pass",
            grow_long / 2**20,
            "MiB",
            grow_short / 2**20,
            f"{short_s:g} s pass",
            note=f"from the first sample on; its {grid / 2**20:.1f} MiB grid is made before",
        )
    )
    return rows
