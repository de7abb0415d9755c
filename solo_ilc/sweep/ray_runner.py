"""Points as Ray tasks (``solo-ilc sweep --ray`` / ``--ray-address ADDRESS``; the optional
extra ``pip install solo-ilc[ray]``).

Each point is one ``run_point`` task, retried and reported by the same ``schedule`` as
the embedded pool (Ray's own retries are off, so a failure is counted once here). The
workers read the sweep file, its config, scenario and mission by path: on a cluster these
must be at the same path on every node (a shared file system, or Ray's working_dir). The
results come back to this process, which writes each point's file as it arrives.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any

from solo_ilc.configio import ConfigError
from solo_ilc.sweep.execute import Result, Runner, run_point, schedule
from solo_ilc.sweep.spec import Point, Sweep


def ray_runner(address: str | None, workers: int | None = None) -> Runner:
    """A runner on an existing cluster at ``address``, or (None) a local Ray instance with
    ``workers`` CPUs (default: the machine's)."""
    try:
        import ray  # noqa: PLC0415
    except ImportError:
        raise ConfigError(
            "--ray", "", "Ray is not installed: pip install 'solo-ilc[ray]'"
        ) from None

    def run(
        sweep: Sweep, todo: list[Point], on_done: Callable[[Point, Result | None, str | None], None]
    ) -> None:
        started = not ray.is_initialized()
        if started:
            if address is None:
                ray.init(num_cpus=workers or os.cpu_count(), include_dashboard=False)
            else:
                ray.init(address=address)
        task: Any = ray.remote(num_cpus=1, max_retries=0)(run_point)
        file = str(sweep.file)
        try:
            schedule(
                todo, sweep.spec.retries, on_done,
                submit=lambda p: task.remote(file, p),
                ready=lambda refs: list(ray.wait(refs, num_returns=1)[0]),
                result=ray.get,
            )  # fmt: skip
        finally:
            if started:
                ray.shutdown()

    return run
