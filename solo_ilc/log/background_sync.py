"""fsync from a thread of its own, for a file written while a pass flies.

A pass log is written chunk by chunk into the kernel as it flies, so a killed process loses
nothing written; fsync is what a power cut needs, and it can stall the writer for
milliseconds (an ext4 journal commit on a busy disk). Run on the event loop it delayed
every other vehicle's answers in a formation (p99 2.4-4.3 ms with it inline, 1.1-2.5 ms
without, three vehicles in one service, same machine and load). Here the writer asks and
goes on; the thread syncs whatever has been written by then (one request covers all that
came before it), and ``close`` syncs the end itself and reports a failure of the thread's.
"""

from __future__ import annotations

import os
import threading


class BackgroundSync:
    def __init__(self, fd: int) -> None:
        self._fd = fd
        self._wake = threading.Event()
        self._stop = False
        self._error: OSError | None = None
        self._thread = threading.Thread(target=self._run, name="log-fsync", daemon=True)
        self._thread.start()

    def request(self) -> None:
        self._wake.set()

    def _run(self) -> None:
        while True:
            self._wake.wait()
            self._wake.clear()
            if self._stop:
                return
            try:
                os.fsync(self._fd)
            except OSError as exc:  # the disk refused: close() says so
                self._error = exc
                return

    def close(self) -> None:
        """Stop the thread, then fsync here; OSError if this or an earlier sync failed."""
        self._stop = True
        self._wake.set()
        self._thread.join()
        if self._error is not None:
            raise self._error
        os.fsync(self._fd)
