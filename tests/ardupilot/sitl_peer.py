"""ArduPilot's own SITL as the vehicle: an ``arducopter`` binary (``ARDUPILOT_SITL``) and
``solo-ilc fly`` started together in a network namespace of their own.

ArduPilot's SITL binds its TCP ports on every interface, so it runs only where loopback is
the sole network: ``unshare -n`` (root, or ``unshare -rn`` where user namespaces are
allowed), loopback brought up inside, the SITL and the client in the same namespace. The
test reads what they left in the work directory (fly's ``--json``, its run directory, the
SITL's DataFlash logs). The SITL flies its generic quad with ArduPilot's stock copter
defaults plus the bundled simulator's Solo attitude tune (the ``ATC_*``, ``ANGLE_MAX`` and
``GUID_*`` of ``sitl.params``, the set shared/conformance was recorded with).
"""

from __future__ import annotations

import json
import os
import shlex
import shutil
import signal
import subprocess
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from sitl.params import param_table
from sitl.vehicle.vehicle import ARDUCOPTER

SITL = os.environ.get("ARDUPILOT_SITL", "")
SKIP_REASON = (
    "ARDUPILOT_SITL is not set: these tests fly ArduPilot's own SITL (build arducopter from "
    "ArduPilot's source outside this repository and point ARDUPILOT_SITL at it; README, "
    "'Flying ArduPilot's SITL')"
)
HOME = "-35.363261,149.165230,584,0"  # ArduPilot's CMAC, heading north
_SHARED = ("ATC_", "ANGLE_MAX", "GUID_")


def needs_sitl() -> pytest.MarkDecorator:
    return pytest.mark.skipif(not SITL, reason=SKIP_REASON)


def copter_defaults() -> Path:
    """ArduPilot's stock SITL copter defaults, beside the binary's source tree
    (build/sitl/bin/arducopter), or ``ARDUPILOT_DEFAULTS``."""
    given = os.environ.get("ARDUPILOT_DEFAULTS")
    if given:
        return Path(given)
    return Path(SITL).resolve().parents[3] / "Tools" / "autotest" / "default_params" / "copter.parm"


def solo_tune(path: Path) -> Path:
    """The bundled simulator's Solo attitude parameters as an ArduPilot .parm file."""
    table = param_table(
        sysid=1, sim_dt=0.01, pid=((0.0,) * 3,) * 3, hover_throttle=0.5, lockstep=False,
        speedup=1.0, inner_loop=ARDUCOPTER,
    )  # fmt: skip
    lines = [f"{p.name} {p.default:g}" for p in table if p.name.startswith(_SHARED)]
    path.write_text("\n".join(lines) + "\n")
    return path


@dataclass
class SitlFlight:
    returncode: int
    doc: dict[str, Any] | None  # fly --json, None when it printed none
    run: Path
    work: Path
    stderr: str

    def dataflash_logs(self) -> list[Path]:
        return sorted((self.work / "logs").glob("*.BIN"))


def fly_on_sitl(
    tmp: Path,
    mission: Path,
    iterations: int,
    *args: str,
    solo: bool = True,
    timeout_s: float = 1800.0,
    connect: str = "tcp:127.0.0.1:5760",
    beside: Sequence[str] = (),
    defaults: Sequence[Path] = (),
) -> SitlFlight:
    """``solo-ilc fly --connect CONNECT`` against a freshly wiped SITL (its stock copter
    defaults, with the Solo attitude tune on top unless not ``solo``). ``beside``: a
    command started in the same namespace once the SITL is, before fly (its output in
    ``beside.out``), and waited for after fly has exited: a second client of the SITL,
    or something in fly's path (``connect``). ``defaults``: more .parm files, loaded
    last. Past ``timeout_s`` every process of the namespace is killed."""
    if shutil.which("unshare") is None:
        pytest.fail("ARDUPILOT_SITL is set but unshare(1) is missing: the SITL may not run here")
    work = tmp / "sitl"
    work.mkdir()
    files = [str(copter_defaults())]
    if solo:
        files.append(str(solo_tune(work / "solo-tune.parm")))
    files += [str(d) for d in defaults]
    run = tmp / "run"
    fly = [
        sys.executable, "-m", "solo_ilc.cli", "fly", "--connect", connect,
        "--mission", str(mission), "--iterations", str(iterations), "--run", str(run),
        "--json", "--no-progress", "--no-plot", *args,
    ]  # fmt: skip
    sitl = [SITL, "--model", "quad", "--speedup", "1", "-I0", "--wipe",
            "--defaults", ",".join(files), "--home", HOME]  # fmt: skip
    side = (shlex.join(beside) + " > beside.out 2>&1 & side=$!; ") if beside else ""
    script = (
        "set -u; ip link set lo up; cd " + shlex.quote(str(work)) + "; "
        + shlex.join(sitl) + " > sitl.out 2>&1 & sitl=$!; " + side
        + shlex.join(fly) + " > fly.json 2> fly.err; rc=$?; "
        + ("wait $side; " if beside else "")
        + "kill $sitl 2>/dev/null; wait $sitl 2>/dev/null; exit $rc"
    )  # fmt: skip
    returncode = _in_namespace(script, timeout_s)
    out = (work / "fly.json").read_text() if (work / "fly.json").exists() else ""
    err = (work / "fly.err").read_text() if (work / "fly.err").exists() else ""
    return SitlFlight(returncode, json.loads(out) if out.strip() else None, run, work, err)


def run_beside_sitl(
    tmp: Path, client: list[str], *, solo: bool = True, timeout_s: float = 600.0
) -> tuple[int, Path]:
    """``client`` (an argv) run in the SITL's network namespace against a freshly wiped
    SITL, from the repository root; its return code and the work directory (the SITL's
    output in ``sitl.out``, the client's in ``client.out`` / ``client.err``)."""
    if shutil.which("unshare") is None:
        pytest.fail("ARDUPILOT_SITL is set but unshare(1) is missing: the SITL may not run here")
    work = tmp / "sitl"
    work.mkdir()
    defaults = str(copter_defaults())
    if solo:
        defaults += f",{solo_tune(work / 'solo-tune.parm')}"
    sitl = [SITL, "--model", "quad", "--speedup", "1", "-I0", "--wipe", "--defaults", defaults,
            "--home", HOME]  # fmt: skip
    out, repo = shlex.quote(str(work)), shlex.quote(str(Path(__file__).resolve().parents[2]))
    script = (
        f"set -u; ip link set lo up; cd {out}; "
        + shlex.join(sitl) + " > sitl.out 2>&1 & sitl=$!; "
        + f"cd {repo}; " + shlex.join(client)
        + f" > {out}/client.out 2> {out}/client.err; rc=$?; "
        "kill $sitl 2>/dev/null; wait $sitl 2>/dev/null; exit $rc"
    )  # fmt: skip
    return _in_namespace(script, timeout_s), work


def _in_namespace(script: str, timeout_s: float) -> int:
    """``sh -c script`` in a network namespace of its own; its exit status. In a session of
    its own too: unshare execs sh, whose children (the SITL, fly, a client) share its
    process group, so a timeout, or pytest-timeout interrupting, kills them all, not sh
    alone (which left the SITL and fly running)."""
    unshare = ["unshare", "-n"] if os.geteuid() == 0 else ["unshare", "-rn"]
    proc = subprocess.Popen([*unshare, "sh", "-c", script], start_new_session=True)
    try:
        return proc.wait(timeout=timeout_s)
    except BaseException:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        raise
