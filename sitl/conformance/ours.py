"""``solo-sitl`` as its own process on a free 127.0.0.1 port, for the timing measurement:
the same program a user runs, reached over a real socket like ArduPilot's SITL."""

from __future__ import annotations

import signal
import subprocess
import sys
from collections.abc import Iterator, Sequence
from contextlib import contextmanager

# ArduCopter's start-up (config/scenarios/boot.yaml) in lockstep: the boot costs vehicle
# time, not the wall time of a real-time run
DEFAULT_ARGS = ("--scenario", "boot", "--lockstep")
_READY = "solo-sitl ready "


@contextmanager
def solo_sitl(args: Sequence[str] = DEFAULT_ARGS) -> Iterator[str]:
    """The tcp endpoint of a running ``solo-sitl ARGS``, stopped (SIGINT) on exit."""
    cmd = [
        sys.executable, "-m", "sitl.cli", "--no-default-links", "--link", "tcpin:127.0.0.1:0",
        *args,
    ]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None
        line = proc.stdout.readline()
        if not line.startswith(_READY):
            raise RuntimeError(f"{' '.join(cmd)}: did not start (said {line!r})")
        endpoint = line.removeprefix(_READY).split()[0]
        yield endpoint.replace("tcpin:", "tcp:", 1)
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
