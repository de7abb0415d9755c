"""Where the real ArduCopter logs are (kept outside the project: ../shared/logs/ beside
the clone, as CI has it; SOLO_ILC_SHARED_LOGS overrides). A test that needs them and does
not find them fails naming the path: CI has them, so missing logs are a broken setup."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
BIN = "copter-3.3-dev_pixhawk2_log171.bin"
TLOG = "copter-3.2-era_quad_flight.tlog"


def shared_log(name: str) -> Path:
    folder = Path(os.environ.get("SOLO_ILC_SHARED_LOGS") or REPO.parent / "shared" / "logs")
    path = folder / name
    if not path.is_file():
        pytest.fail(
            f"{path}: the real flight log this test needs is not there (the shared logs are "
            "kept at ../shared/logs/ beside the project; SOLO_ILC_SHARED_LOGS names another "
            "folder)"
        )
    return path
