"""The bundled simulator as a child process, for ``fly`` without ``--connect``.

``solo-sitl`` is started on 127.0.0.1 with a free TCP port (port 0) and no other endpoint;
it prints ``solo-sitl ready tcpin:127.0.0.1:PORT`` once bound, and the service connects to
that port. Its stderr goes to a file (the run directory's ``simulator.log``) so a failure
to start is reported with the simulator's own words. Stopping is SIGTERM (the simulator
shuts down cleanly on it), then SIGKILL if it has not exited within a few seconds.

The child runs in its own session, so a Ctrl-C in the terminal reaches only the service
(which ends the pass safely, then stops the simulator); on Linux it is also told to die
with its parent (PR_SET_PDEATHSIG), so a service killed with -9 leaves no simulator behind.
"""

from __future__ import annotations

import asyncio
import contextlib
import ctypes
import os
import signal
import sys
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType

READY_PREFIX = "solo-sitl ready "
_STOP_WAIT_S = 5.0
_PR_SET_PDEATHSIG = 1


def _die_with_parent() -> None:
    """In the child, before exec: SIGTERM when the parent exits (Linux; elsewhere a no-op)."""
    if not sys.platform.startswith("linux"):
        return
    libc = ctypes.CDLL(None, use_errno=True)
    libc.prctl(_PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)


class SimulatorError(RuntimeError):
    """The simulator did not start; the message carries what it printed."""


@dataclass(frozen=True)
class SimulatorSpec:
    """How to run the embedded simulator (``solo-sitl`` options)."""

    scenario: str = "paper-5.2"
    inner_loop: str | None = None  # None: the scenario's
    firmware: str | None = None  # None: the scenario's
    seed: int = 0
    lockstep: bool = True
    speedup: float = 1.0
    config: str | None = None  # the vehicle config (solo.yaml) it simulates
    sysid: int = 1
    signing_key_file: str | None = None
    params: tuple[tuple[str, float], ...] = ()  # --param NAME=VALUE at start
    events: str | None = None  # --log FILE: what the simulator saw and did, as JSON lines

    def argv(self) -> list[str]:
        args = [
            sys.executable,
            "-m",
            "sitl.cli",
            "--no-default-links",
            "--link",
            "tcpin:127.0.0.1:0",
            "--scenario",
            self.scenario,
            "--seed",
            str(self.seed),
            "--sysid",
            str(self.sysid),
        ]
        args += ["--lockstep"] if self.lockstep else ["--speedup", f"{self.speedup:g}"]
        if self.inner_loop is not None:
            args += ["--inner-loop", self.inner_loop]
        if self.firmware is not None:
            args += ["--firmware", self.firmware]
        if self.config is not None:
            args += ["--config", self.config]
        if self.signing_key_file is not None:
            args += ["--signing-key", self.signing_key_file]
        for name, value in self.params:
            # repr, not :g: a swept gain keeps every digit (:g keeps six)
            args += ["--param", f"{name}={value!r}"]
        if self.events is not None:
            args += ["--log", self.events]
        return args


class EmbeddedSimulator:
    """``async with EmbeddedSimulator(spec, log_path) as sim: connect(sim.connection)``."""

    def __init__(self, spec: SimulatorSpec, log_path: Path, start_timeout_s: float = 30.0):
        self.spec = spec
        self.log_path = log_path
        self.start_timeout_s = start_timeout_s
        self.process: asyncio.subprocess.Process | None = None
        self.endpoints: list[str] = []

    @property
    def pid(self) -> int:
        assert self.process is not None, "start() first"
        return self.process.pid

    @property
    def connection(self) -> str:
        """The service side of the simulator's TCP endpoint: ``tcp:127.0.0.1:PORT``."""
        for ep in self.endpoints:
            kind, _, rest = ep.partition(":")
            if kind == "tcpin":
                return f"tcp:{rest}"
        raise SimulatorError(f"the simulator serves no TCP endpoint ({self.endpoints})")

    async def start(self) -> None:
        self.log_path.parent.mkdir(parents=True, exist_ok=True)
        with open(self.log_path, "ab") as log:
            # The child keeps its own copy of the descriptor.
            self.process = await asyncio.create_subprocess_exec(
                *self.spec.argv(),
                stdin=asyncio.subprocess.DEVNULL,
                stdout=asyncio.subprocess.PIPE,
                stderr=log,
                start_new_session=True,  # a Ctrl-C in the terminal reaches the service only
                preexec_fn=_die_with_parent,  # runs before any thread of ours exists
            )
        assert self.process.stdout is not None
        try:
            line = await asyncio.wait_for(self.process.stdout.readline(), self.start_timeout_s)
        except TimeoutError:
            await self.stop()
            raise SimulatorError(
                f"the simulator printed no ready line within {self.start_timeout_s:g} s "
                f"(see {self.log_path})"
            ) from None
        text = line.decode("utf-8", "replace").strip()
        if not text.startswith(READY_PREFIX):
            await self.stop()
            said = self._tail_of_log()
            raise SimulatorError(
                f"the simulator did not start: {said or text or 'it exited'} (log: {self.log_path})"
            )
        self.endpoints = text.removeprefix(READY_PREFIX).split()

    def _tail_of_log(self, lines: int = 3) -> str:
        try:
            text = self.log_path.read_text("utf-8", "replace").strip().splitlines()
        except OSError:
            return ""
        return " | ".join(text[-lines:])

    async def stop(self) -> int | None:
        """SIGTERM, then SIGKILL; returns the exit code (None if it never started)."""
        p = self.process
        if p is None:
            return None
        if p.returncode is None:
            with contextlib.suppress(ProcessLookupError):
                p.send_signal(signal.SIGTERM)
                # a stopped (SIGSTOP) child must run to act on SIGTERM
                os.kill(p.pid, signal.SIGCONT)
            try:
                await asyncio.wait_for(p.wait(), _STOP_WAIT_S)
            except TimeoutError:
                with contextlib.suppress(ProcessLookupError):
                    p.kill()
                await p.wait()
        return p.returncode

    async def __aenter__(self) -> EmbeddedSimulator:
        await self.start()
        return self

    async def __aexit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        await self.stop()
