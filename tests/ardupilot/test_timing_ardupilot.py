"""The timing rows of docs/conformance.md re-measured on ArduPilot's own SITL and held to
the numbers committed from it (``sitl/conformance/arducopter_timing.json``): the record
CI holds the simulator to is still what the SITL does.

Runs only with ``ARDUPILOT_SITL`` naming an ``arducopter`` binary (CI has none: skipped,
saying so). Real time: about 75 s.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from sitl_peer import needs_sitl, run_beside_sitl

from sitl.conformance.timing_rows import load_sitl, timing_rows

pytestmark = [needs_sitl()]


def test_the_sitl_still_gives_the_committed_timing(tmp_path: Path) -> None:
    out = tmp_path / "timing.json"
    client = [sys.executable, "-m", "sitl.conformance.timing", "tcp:127.0.0.1:5760",
              "--out", str(out)]  # fmt: skip
    rc, work = run_beside_sitl(tmp_path, client)
    assert rc == 0, (work / "client.err").read_text()[-3000:]
    bad = [r for r in timing_rows(load_sitl(), json.loads(out.read_text())) if not r.ok]
    assert not bad, [(r.key, r.sitl, r.ours, r.rule) for r in bad]
