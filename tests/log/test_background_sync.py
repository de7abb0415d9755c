"""The pass log's fsync, from a thread of its own: every request is honoured, close syncs
the end itself, and a failing disk is reported at close, not lost."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from solo_ilc.log.background_sync import BackgroundSync


def test_requests_sync_in_the_background_and_close_syncs_the_end(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    synced: list[int] = []
    real = os.fsync
    monkeypatch.setattr(os, "fsync", lambda fd: (synced.append(fd), real(fd))[1])
    with (tmp_path / "f").open("wb") as f:
        s = BackgroundSync(f.fileno())
        f.write(b"x")
        f.flush()
        s.request()
        s.close()
        assert synced and set(synced) == {f.fileno()}
        assert synced.count(f.fileno()) <= 2  # a request, and the end in close


def test_a_sync_the_disk_refused_is_raised_at_close(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    def refuse(fd: int) -> None:
        raise OSError(5, "Input/output error")

    with (tmp_path / "f").open("wb") as f:
        s = BackgroundSync(f.fileno())
        monkeypatch.setattr(os, "fsync", refuse)
        s.request()
        with pytest.raises(OSError, match="Input/output"):
            s.close()
